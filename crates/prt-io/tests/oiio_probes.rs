//! Probes read through OpenImageIO (feature `oiio`), checked against independent decoders and
//! writers: a hand-written RGBE decoder for a real Radiance `.hdr`, a hand-written float TIFF,
//! PNG written by the `png` crate, and the `exr` crate for OpenEXR.
#![cfg(feature = "oiio")]

use prt_io::probe::exr::read_exr;
use prt_io::probe::oiio;
use prt_io::probe::{read_probe, MAX_TEXELS};
use prt_io::IoError;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The GPL qtcreator-data probes, fetched by tools/fetch_assets_probes (tools/test runs it; so
/// does this test when the cache is empty). A fetch failure fails the test: CI must run it.
fn hdr_probe(name: &str) -> PathBuf {
    let p = root().join("tests/fixtures/fetched/probes").join(name);
    if !p.exists() {
        let st = std::process::Command::new(root().join("tools/fetch_assets_probes")).status();
        assert!(
            matches!(st, Ok(s) if s.success()),
            "tools/fetch_assets_probes failed: {st:?}"
        );
    }
    assert!(
        p.exists(),
        "{} missing after tools/fetch_assets_probes",
        p.display()
    );
    p
}

/// Radiance RGBE decoder (Ward, Graphics Gems II "Real pixels"; new-style RLE scanlines and flat
/// scanlines), written from the format description: value = mantissa * 2^(e - 136).
fn decode_rgbe(bytes: &[u8]) -> (usize, usize, Vec<[f32; 3]>) {
    let mut pos = 0;
    let mut line = || {
        let start = pos;
        while bytes[pos] != b'\n' {
            pos += 1;
        }
        pos += 1;
        String::from_utf8_lossy(&bytes[start..pos - 1]).into_owned()
    };
    assert!(line().starts_with("#?"));
    while !line().is_empty() {}
    let res = line();
    let f: Vec<&str> = res.split_whitespace().collect();
    assert_eq!((f[0], f[2]), ("-Y", "+X"), "only the standard orientation");
    let (h, w): (usize, usize) = (f[1].parse().unwrap(), f[3].parse().unwrap());
    let mut out = Vec::with_capacity(w * h);
    let mut scan = vec![[0u8; 4]; w];
    for _ in 0..h {
        let b = &bytes[pos..];
        if b[0] == 2 && b[1] == 2 && (usize::from(b[2]) << 8 | usize::from(b[3])) == w {
            pos += 4;
            // One run-length pass per component, over the whole scanline.
            #[allow(clippy::needless_range_loop)]
            for ch in 0..4 {
                let mut x = 0;
                while x < w {
                    let c = usize::from(bytes[pos]);
                    pos += 1;
                    if c > 128 {
                        let v = bytes[pos];
                        pos += 1;
                        for _ in 0..c - 128 {
                            scan[x][ch] = v;
                            x += 1;
                        }
                    } else {
                        for _ in 0..c {
                            scan[x][ch] = bytes[pos];
                            pos += 1;
                            x += 1;
                        }
                    }
                }
            }
        } else {
            for px in scan.iter_mut() {
                px.copy_from_slice(&bytes[pos..pos + 4]);
                pos += 4;
            }
        }
        for px in &scan {
            let e = i32::from(px[3]);
            out.push(if e == 0 {
                [0.0; 3]
            } else {
                let s = 2f32.powi(e - 136);
                [
                    f32::from(px[0]) * s,
                    f32::from(px[1]) * s,
                    f32::from(px[2]) * s,
                ]
            });
        }
    }
    (w, h, out)
}

#[test]
fn radiance_hdr_matches_independent_rgbe_decoder() {
    for name in ["preview_studio.hdr", "preview_landscape.hdr"] {
        let p = hdr_probe(name);
        let img = read_probe(&p).unwrap();
        let (w, h, px) = decode_rgbe(&std::fs::read(&p).unwrap());
        assert_eq!((img.width, img.height), (w, h));
        assert_eq!((w, h), (256, 128), "{name}");
        // Bit-for-bit: mantissa times a power of two is exact in f32 either way.
        let diff = img.pixels.iter().zip(&px).filter(|(a, b)| a != b).count();
        assert_eq!(
            diff, 0,
            "{name}: {diff} texels differ from the RGBE decoder"
        );
        assert!(
            px.iter().any(|p| p[0] > 1.0),
            "{name}: an HDR probe has values above 1"
        );
        let hd = oiio::read_header(&p).unwrap();
        assert_eq!((hd.nchannels, hd.subimages, hd.miplevels), (3, 1, 1));
    }
}

#[test]
fn png_srgb_is_linearised_grey_replicated_alpha_dropped() {
    let dir = tempfile::tempdir().unwrap();
    // RGB: 128 -> ((128/255 + 0.055)/1.055)^2.4 = 0.2158605 (IEC 61966-2-1), 0 -> 0, 255 -> 1,
    // 10 -> 10/255/12.92 (linear segment).
    let write = |name: &str, color: png::ColorType, data: &[u8], w: u32| {
        let p = dir.path().join(name);
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let mut e = png::Encoder::new(f, w, 1);
        e.set_color(color);
        e.set_depth(png::BitDepth::Eight);
        e.write_header().unwrap().write_image_data(data).unwrap();
        p
    };
    let rgb = write(
        "rgb.png",
        png::ColorType::Rgb,
        &[128, 0, 255, 10, 128, 128],
        2,
    );
    assert_eq!(oiio::read_header(&rgb).unwrap().colorspace, "sRGB");
    let img = read_probe(&rgb).unwrap();
    let e10 = (10.0 / 255.0 / 12.92) as f32;
    let want = [[0.2158605f32, 0.0, 1.0], [e10, 0.2158605, 0.2158605]];
    // 1e-7: one f32 ulp near 0.2 is 1.5e-8; OIIO's 8-bit -> float conversion is v/255 in f32.
    for (g, w) in img.pixels.iter().zip(want) {
        assert!((0..3).all(|k| (g[k] - w[k]).abs() < 1e-7), "{g:?} vs {w:?}");
    }
    let grey = write("grey.png", png::ColorType::Grayscale, &[128], 1);
    assert!(read_probe(&grey).unwrap().pixels[0]
        .iter()
        .all(|&c| (c - 0.2158605).abs() < 1e-7));
    let rgba = write("rgba.png", png::ColorType::Rgba, &[255, 128, 0, 7], 1);
    let p = read_probe(&rgba).unwrap().pixels[0];
    assert!(
        (p[0] - 1.0).abs() < 1e-7 && (p[1] - 0.2158605).abs() < 1e-7 && p[2] == 0.0,
        "{p:?}"
    );
    // The f32 input 128/255 is itself rounded (by 1.2e-8 relative), which moves the result by
    // 2.8e-8: 0.21586053, not the f32 nearest 0.2158605. 1e-7 covers it.
    assert!((oiio::srgb_to_linear(128.0 / 255.0) - 0.2158605).abs() < 1e-7);
    assert_eq!(oiio::srgb_to_linear(0.0), 0.0);
    assert_eq!(oiio::srgb_to_linear(1.0), 1.0);
}

/// A baseline uncompressed TIFF, strip per image, 32-bit IEEE float samples (SampleFormat 3),
/// `nch` = 1 (BlackIsZero) or 3 (RGB), little endian (TIFF 6.0 sections 2, 8 and 19).
fn write_float_tiff(path: &Path, w: u32, h: u32, nch: u16, data: &[f32]) {
    let mut b: Vec<u8> = b"II*\0".to_vec();
    b.extend(8u32.to_le_bytes());
    let entries: u16 = 11;
    let ifd_end = 8 + 2 + 12 * u32::from(entries) + 4;
    let (bps_at, fmt_at) = (ifd_end, ifd_end + 8);
    let data_at = ifd_end + 16;
    let bytes = (data.len() * 4) as u32;
    let short_or_at = |v: u16, at: u32| if nch == 1 { u32::from(v) } else { at };
    let tags: [(u16, u16, u32, u32); 11] = [
        (256, 4, 1, w),
        (257, 4, 1, h),
        (258, 3, u32::from(nch), short_or_at(32, bps_at)),
        (259, 3, 1, 1),
        (262, 3, 1, if nch == 1 { 1 } else { 2 }),
        (273, 4, 1, data_at),
        (277, 3, 1, u32::from(nch)),
        (278, 4, 1, h),
        (279, 4, 1, bytes),
        (284, 3, 1, 1),
        (339, 3, u32::from(nch), short_or_at(3, fmt_at)),
    ];
    b.extend(entries.to_le_bytes());
    for (tag, ty, count, val) in tags {
        b.extend(tag.to_le_bytes());
        b.extend(ty.to_le_bytes());
        b.extend(count.to_le_bytes());
        b.extend(val.to_le_bytes());
    }
    b.extend(0u32.to_le_bytes());
    for v in [32u16, 32, 32, 0, 3, 3, 3, 0] {
        b.extend(v.to_le_bytes());
    }
    assert_eq!(b.len() as u32, data_at);
    for v in data {
        b.extend(v.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn float_tiff_reads_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (5u32, 3u32);
    let rgb: Vec<f32> = (0..w * h * 3)
        .map(|i| (i as f32 * 0.37).exp2() - 1.5)
        .collect();
    let p = dir.path().join("rgb.tif");
    write_float_tiff(&p, w, h, 3, &rgb);
    let img = read_probe(&p).unwrap();
    assert_eq!((img.width, img.height), (5, 3));
    // Float data with no colour-space tag: passed through bit for bit (negatives included:
    // the bad-pixel policy, not the reader, deals with them).
    let flat: Vec<f32> = img.pixels.iter().flatten().copied().collect();
    assert_eq!(flat, rgb);
    let grey: Vec<f32> = (0..w * h).map(|i| 1000.0 / (1.0 + i as f32)).collect();
    let p = dir.path().join("grey.tif");
    write_float_tiff(&p, w, h, 1, &grey);
    let img = read_probe(&p).unwrap();
    assert!(img.pixels.iter().zip(&grey).all(|(p, &g)| *p == [g; 3]));
}

/// OpenEXR through OIIO (the OpenEXR library) against the pure-Rust `exr` crate on the shipped
/// DWAB probes. They are not bit-identical: measured, studio.exr has 374 and courtyard.exr 435 of
/// 524288 texels that differ, by at most 0.46% and 1.3% relative (e.g. 94.25 vs 94.6875 in one
/// channel: DWAB is lossy and the two decoders round differently in some bright blocks); every
/// other texel is bit-identical. Asserted: at most 0.1% of the texels differ, each by at most 2%
/// relative, and the probes' channel sums agree to 1e-5 relative.
#[test]
fn exr_through_oiio_matches_exr_crate() {
    for name in ["studio.exr", "courtyard.exr"] {
        let p = root().join("tests/fixtures/assets/probes").join(name);
        let a = oiio::read(&p).unwrap().0;
        let b = read_exr(&p).unwrap();
        assert_eq!((a.width, a.height), (b.width, b.height));
        let diff = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(x, y)| x.map(f32::to_bits) != y.map(f32::to_bits))
            .count();
        let mut worst = 0.0f64;
        let (mut sa, mut sb) = (0.0f64, 0.0f64);
        for (x, y) in a.pixels.iter().zip(&b.pixels) {
            for k in 0..3 {
                let (x, y) = (f64::from(x[k]), f64::from(y[k]));
                sa += x;
                sb += y;
                if x != y {
                    worst = worst.max((x - y).abs() / x.abs().max(y.abs()));
                }
            }
        }
        eprintln!(
            "{name}: {diff} of {} texels differ, worst relative {worst:e}",
            a.pixels.len()
        );
        assert!(
            diff * 1000 <= a.pixels.len(),
            "{name}: {diff} texels differ"
        );
        assert!(worst <= 2e-2, "{name}: worst relative difference {worst:e}");
        assert!(
            (sa - sb).abs() <= 1e-5 * sa.abs(),
            "{name}: means {sa} vs {sb}"
        );
    }
}

fn assert_input_error(r: Result<prt_io::probe::Image, IoError>, what: &str) -> String {
    match r {
        Err(IoError::Input { msg, .. }) => msg,
        Err(e) => panic!("{what}: expected an input error, got {e}"),
        Ok(i) => panic!("{what}: read a {}x{} image", i.width, i.height),
    }
}

#[test]
fn truncated_and_corrupt_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let exr = std::fs::read(root().join("tests/fixtures/assets/probes/studio.exr")).unwrap();
    let hdr = std::fs::read(hdr_probe("preview_studio.hdr")).unwrap();
    let mut png = Vec::new();
    {
        let mut e = png::Encoder::new(&mut png, 64, 64);
        e.set_color(png::ColorType::Rgb);
        let data: Vec<u8> = (0..64 * 64 * 3).map(|i| (i * 7 % 251) as u8).collect();
        e.write_header().unwrap().write_image_data(&data).unwrap();
    }
    for (ext, bytes) in [("exr", &exr), ("hdr", &hdr), ("png", &png)] {
        for (kind, data) in [
            ("truncated", bytes[..bytes.len() / 2].to_vec()),
            ("header only", bytes[..bytes.len().min(40)].to_vec()),
            (
                "garbage",
                (0..4096u32)
                    .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                    .collect(),
            ),
            ("empty", Vec::new()),
        ] {
            let p = dir.path().join(format!("{kind}.{ext}").replace(' ', "_"));
            std::fs::write(&p, &data).unwrap();
            let msg = assert_input_error(read_probe(&p), &format!("{kind} .{ext}"));
            assert!(!msg.is_empty());
        }
    }
    // Flipped bytes in the middle of the pixel data of a compressed file: an error or an image
    // of the right size, never a crash.
    let mut bad = exr.clone();
    for i in (bad.len() / 2..bad.len() / 2 + 64).step_by(3) {
        bad[i] ^= 0x5a;
    }
    let p = dir.path().join("flipped.exr");
    std::fs::write(&p, &bad).unwrap();
    if let Ok(img) = read_probe(&p) {
        assert_eq!(img.pixels.len(), img.width * img.height);
    }
}

#[test]
fn forged_huge_header_is_rejected_before_allocation() {
    // A Radiance header claiming 10^6 x 10^6 texels (1.2e13 bytes as RGB f32) and no pixels:
    // the size check must fire on the header, before any buffer exists.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.hdr");
    std::fs::write(
        &p,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1000000 +X 1000000\n",
    )
    .unwrap();
    let msg = assert_input_error(read_probe(&p), "forged header");
    assert!(
        msg.contains("exceeds the limit") || msg.contains("1000000"),
        "{msg}"
    );
    const { assert!(1_000_000u64 * 1_000_000 > MAX_TEXELS) };
}

#[test]
fn pure_rust_hdr_reader_agrees_with_oiio_bit_for_bit() {
    // Both follow rgbe.c (mantissa * 2^(e - 136), no half-unit offset): exact equality expected.
    for name in ["preview_studio.hdr", "preview_landscape.hdr"] {
        let p = hdr_probe(name);
        let a = read_probe(&p).unwrap();
        let b = prt_io::probe::hdr::read_hdr(&p).unwrap();
        assert_eq!((a.width, a.height), (b.width, b.height), "{name}");
        let diff = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(x, y)| x != y)
            .count();
        assert_eq!(
            diff, 0,
            "{name}: {diff} texels differ between OpenImageIO and probe::hdr"
        );
    }
}

/// What the DWAB texels of [`exr_through_oiio_matches_exr_crate`] do to a bake: the probe's SH
/// differs between the two decoders in the 5th or 6th digit (measured: studio.exr coefficient 0,
/// R, 1.0872386 through OIIO and 1.0872435 through the exr crate: the figures a release wheel
/// without `oiio` and the test-profile CLI with it gave, so the cargo profile is not the cause),
/// so a build with `oiio` and one without it bake a DWAB probe differently. Asserted: the SH of the
/// two decodings agree to 1e-5 relative to coefficient 0 (374 texels of 524288, each within 0.5%).
#[test]
fn dwab_decoders_shift_the_probe_sh_in_the_fifth_digit() {
    use prt_core::envmap::{project_latlong, LatLongConvention};
    let p = root().join("tests/fixtures/assets/probes/studio.exr");
    let a = oiio::read(&p).unwrap().0;
    let b = read_exr(&p).unwrap();
    let sh = |px: &[[f32; 3]]| {
        project_latlong(3, px, a.width, a.height, LatLongConvention::OpenExrYUp).unwrap()
    };
    let (sa, sb) = (sh(&a.pixels), sh(&b.pixels));
    eprintln!("studio.exr c0: oiio {:?}, exr crate {:?}", sa[0], sb[0]);
    for (x, y) in sa.iter().zip(&sb) {
        for k in 0..3 {
            assert!(
                (x[k] - y[k]).abs() <= 1e-5 * sa[0][k].abs(),
                "{x:?} vs {y:?}"
            );
        }
    }
}
