#![no_main]
// Radiance .hdr (our decoder): sizes consistent, and every decoded texel survives an
// encode/decode round trip unchanged (decoded values are exactly representable in RGBE), except
// texels below the encoder's 1e-32 floor (rgbe.c's), which come back black.
use std::path::Path;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(img) = prt_io::probe::hdr::read_hdr_bytes(Path::new("fuzz.hdr"), data) {
        assert_eq!(img.pixels.len(), img.width * img.height);
        if img.pixels.len() <= 1 << 16 {
            let bytes = prt_io::probe::hdr::encode_hdr(&img, true);
            let again = prt_io::probe::hdr::read_hdr_bytes(Path::new("again.hdr"), &bytes).expect("re-encoded image decodes");
            for (a, b) in img.pixels.iter().zip(&again.pixels) {
                if a.iter().cloned().fold(0.0, f32::max) >= 1e-30 {
                    assert_eq!(a, b);
                } else {
                    assert!(b.iter().all(|&c| c <= 1e-30), "{a:?} -> {b:?}");
                }
            }
        }
    }
});
