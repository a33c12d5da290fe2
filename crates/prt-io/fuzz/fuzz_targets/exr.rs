#![no_main]
// OpenEXR through the exr crate (header size limit, then a guarded decode).
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(img) = prt_io::probe::read_exr_bytes(std::path::Path::new("fuzz.exr"), data) {
        assert_eq!(img.pixels.len(), img.width * img.height);
    }
});
