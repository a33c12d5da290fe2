//! Albedo textures (`prt_io::texture::image`): every format, colour space and wrap mode read and
//! sampled against hand-computed oracles.

use png::{BitDepth, ColorType};
use prt_io::texture::image::{read_texture_image, ColorSpace, TextureImage, Wrap};
use prt_io::IoError;
use std::path::Path;

/// sRGB 188/255 decoded with the IEC 61966-2-1 formula (computed in f64 elsewhere).
const SRGB_188: f64 = 0.502_886_458_032_568_7;

fn write_png(
    path: &Path,
    (w, h): (u32, u32),
    color: ColorType,
    depth: BitDepth,
    data: &[u8],
    setup: impl FnOnce(&mut png::Encoder<'static, std::io::BufWriter<std::fs::File>>),
) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    setup(&mut enc);
    enc.write_header().unwrap().write_image_data(data).unwrap();
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn png_8_bit_colour_is_srgb_under_auto_and_alpha_stays_linear() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.png");
    write_png(
        &p,
        (1, 1),
        ColorType::Rgba,
        BitDepth::Eight,
        &[188, 0, 255, 188],
        |_| {},
    );
    let img = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!((img.width, img.height, img.channels), (1, 1, 4));
    let t = img.texel(0, 0);
    // One f32 rounding of the f64 formula.
    assert!(close(t[0], SRGB_188, 1e-7), "{t:?}");
    assert_eq!(&t[1..], &[0.0, 1.0, f64::from(188f32 / 255.0)]);
    assert_eq!(read_texture_image(&p, ColorSpace::Srgb).unwrap(), img);
    let raw = read_texture_image(&p, ColorSpace::Raw).unwrap();
    assert_eq!(raw.data, [188.0 / 255.0, 0.0, 1.0, 188.0 / 255.0]);
    // A gAMA chunk of 1.0 says linear: auto keeps the values.
    write_png(
        &p,
        (1, 1),
        ColorType::Rgb,
        BitDepth::Eight,
        &[188, 0, 255],
        |e| e.set_source_gamma(png::ScaledFloat::new(1.0)),
    );
    let lin = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!(lin.data, [188.0 / 255.0, 0.0, 1.0]);
}

#[test]
fn png_grey_is_linear_under_auto_and_fills_rgb_and_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.png");
    write_png(
        &p,
        (2, 1),
        ColorType::Grayscale,
        BitDepth::Eight,
        &[188, 51],
        |_| {},
    );
    let img = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!(img.channels, 1);
    let g = f64::from(188f32 / 255.0);
    assert_eq!(img.texel(0, 0), [g, g, g, 1.0]);
    let s = read_texture_image(&p, ColorSpace::Srgb).unwrap();
    assert!(close(s.texel(0, 0)[2], SRGB_188, 1e-7));
    write_png(
        &p,
        (1, 1),
        ColorType::GrayscaleAlpha,
        BitDepth::Eight,
        &[188, 51],
        |_| {},
    );
    let ga = read_texture_image(&p, ColorSpace::Srgb).unwrap();
    let t = ga.texel(0, 0);
    assert!(close(t[0], SRGB_188, 1e-7) && t[0] == t[1] && t[1] == t[2]);
    assert_eq!(t[3], f64::from(51f32 / 255.0), "alpha is never decoded");
}

#[test]
fn png_16_bit_keeps_its_precision() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("w.png");
    // Big-endian samples 0, 32768, 65535.
    write_png(
        &p,
        (1, 1),
        ColorType::Rgb,
        BitDepth::Sixteen,
        &[0, 0, 128, 0, 255, 255],
        |_| {},
    );
    let raw = read_texture_image(&p, ColorSpace::Raw).unwrap();
    assert_eq!(raw.data, [0.0, 32768.0 / 65535.0, 1.0]);
    // Auto: 3 channels, no gamma hint: sRGB, as Hydra decides for every PNG.
    let auto = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert!(
        close(f64::from(auto.data[1]), 0.214_048_202_298_185_2, 1e-7),
        "{:?}",
        auto.data
    );
    write_png(
        &p,
        (1, 1),
        ColorType::Grayscale,
        BitDepth::Sixteen,
        &[0x12, 0x34],
        |_| {},
    );
    let g = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!(g.data, [f32::from(0x1234u16) / 65535.0]);
}

#[test]
fn png_palette_and_low_bit_depths_are_expanded() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("pal.png");
    // 1-bit indices 0, 1, 0 packed from the high bit; entry 0 half transparent.
    write_png(
        &p,
        (3, 1),
        ColorType::Indexed,
        BitDepth::One,
        &[0b0100_0000],
        |e| {
            e.set_palette(vec![255, 0, 0, 0, 188, 255]);
            e.set_trns(vec![128]);
        },
    );
    let img = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!((img.width, img.channels), (3, 4));
    let a = f64::from(128f32 / 255.0);
    assert_eq!(img.texel(0, 0), [1.0, 0.0, 0.0, a]);
    assert_eq!(img.texel(2, 0), [1.0, 0.0, 0.0, a]);
    let t = img.texel(1, 0);
    assert!(t[0] == 0.0 && close(t[1], SRGB_188, 1e-7) && t[2] == 1.0 && t[3] == 1.0);
    // 2-bit grey: 0, 1, 2, 3 scale to 0, 85, 170, 255.
    write_png(
        &p,
        (4, 1),
        ColorType::Grayscale,
        BitDepth::Two,
        &[0b0001_1011],
        |_| {},
    );
    let g = read_texture_image(&p, ColorSpace::Raw).unwrap();
    assert_eq!(g.data, [0.0, 85.0 / 255.0, 170.0 / 255.0, 1.0]);
}

#[test]
fn exr_textures_pick_rgba_or_grey_and_are_linear_under_auto() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.exr");
    let (r, g, b) = ([0.5f32, 2.0], [0.25f32, 0.0], [1.0f32, -1.0]);
    prt_io::texture::write_rgba_exr(&p, 2, 1, &[&r, &g, &b]).unwrap();
    let img = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!((img.width, img.height, img.channels), (2, 1, 3));
    assert_eq!(img.data, [0.5, 0.25, 1.0, 2.0, 0.0, -1.0]);
    let s = read_texture_image(&p, ColorSpace::Srgb).unwrap();
    assert!(close(
        f64::from(s.data[0]),
        ((0.5f64 + 0.055) / 1.055).powf(2.4),
        1e-7
    ));
    prt_io::texture::write_exr(&p, 2, 1, &[("Y", &r), ("A", &g)]).unwrap();
    let ya = read_texture_image(&p, ColorSpace::Auto).unwrap();
    assert_eq!((ya.channels, ya.texel(1, 0)), (2, [2.0, 2.0, 2.0, 0.0]));
    prt_io::texture::write_exr(&p, 2, 1, &[("mask", &r)]).unwrap();
    assert_eq!(
        read_texture_image(&p, ColorSpace::Auto).unwrap().channels,
        1
    );
    prt_io::texture::write_exr(&p, 2, 1, &[("u", &r), ("v", &g)]).unwrap();
    let e = read_texture_image(&p, ColorSpace::Auto)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no R, G, B or Y channels") && e.contains("u, v"),
        "{e}"
    );
    // A NaN texel (written by the exr crate, which allows it) is a data error naming it.
    ::exr::prelude::write_rgb_file(&p, 2, 2, |x, y| {
        (if (x, y) == (1, 1) { f32::NAN } else { 0.0 }, 0.0, 0.0)
    })
    .unwrap();
    let e = read_texture_image(&p, ColorSpace::Auto).unwrap_err();
    assert!(matches!(e, IoError::Data { .. }), "{e}");
    assert!(e.to_string().contains("texel (1, 1)"), "{e}");
}

#[test]
fn unreadable_files_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.png");
    std::fs::write(&p, b"\x89PNG\r\n\x1a\n garbage").unwrap();
    let e = read_texture_image(&p, ColorSpace::Auto).unwrap_err();
    assert!(matches!(e, IoError::Input { .. }), "{e}");
    write_png(
        &p,
        (4, 4),
        ColorType::Rgb,
        BitDepth::Eight,
        &[7; 48],
        |_| {},
    );
    let full = std::fs::read(&p).unwrap();
    for cut in (0..full.len()).step_by(7) {
        std::fs::write(&p, &full[..cut]).unwrap();
        assert!(
            read_texture_image(&p, ColorSpace::Auto).is_err(),
            "cut {cut}"
        );
    }
    let e = read_texture_image(&dir.path().join("none.exr"), ColorSpace::Auto).unwrap_err();
    assert!(matches!(e, IoError::Input { .. }), "{e}");
    #[cfg(not(feature = "oiio"))]
    {
        let q = dir.path().join("t.tif");
        std::fs::write(&q, b"II*\0").unwrap();
        let e = read_texture_image(&q, ColorSpace::Auto)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--features oiio"), "{e}");
    }
}

/// A baseline uncompressed 8-bit RGBA TIFF, one strip, associated alpha (ExtraSamples 1, so
/// OpenImageIO does not premultiply), little endian (TIFF 6.0 sections 2, 8 and 18).
#[cfg(feature = "oiio")]
fn write_rgba8_tiff(path: &Path, w: u32, h: u32, data: &[u8]) {
    let mut b: Vec<u8> = b"II*\0".to_vec();
    b.extend(8u32.to_le_bytes());
    let entries: u16 = 11;
    let ifd_end = 8 + 2 + 12 * u32::from(entries) + 4;
    let data_at = ifd_end + 8;
    let tags: [(u16, u16, u32, u32); 11] = [
        (256, 4, 1, w),
        (257, 4, 1, h),
        (258, 3, 4, ifd_end),
        (259, 3, 1, 1),
        (262, 3, 1, 2),
        (273, 4, 1, data_at),
        (277, 3, 1, 4),
        (278, 4, 1, h),
        (279, 4, 1, data.len() as u32),
        (284, 3, 1, 1),
        (338, 3, 1, 1),
    ];
    b.extend(entries.to_le_bytes());
    for (tag, ty, count, val) in tags {
        b.extend(tag.to_le_bytes());
        b.extend(ty.to_le_bytes());
        b.extend(count.to_le_bytes());
        b.extend(val.to_le_bytes());
    }
    b.extend(0u32.to_le_bytes());
    for v in [8u16; 4] {
        b.extend(v.to_le_bytes());
    }
    assert_eq!(b.len() as u32, data_at);
    b.extend_from_slice(data);
    std::fs::write(path, b).unwrap();
}

#[cfg(feature = "oiio")]
#[test]
fn other_formats_go_through_openimageio_with_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.tif");
    write_rgba8_tiff(&p, 2, 1, &[188, 0, 255, 51, 10, 20, 30, 255]);
    let raw = read_texture_image(&p, ColorSpace::Raw).unwrap();
    assert_eq!((raw.width, raw.height, raw.channels), (2, 1, 4));
    // OpenImageIO converts 8 bits to float as v / 255 in f32.
    let want = [188.0, 0.0, 255.0, 51.0, 10.0, 20.0, 30.0, 255.0].map(|v: f32| v / 255.0);
    assert!(
        raw.data.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-7),
        "{:?}",
        raw.data
    );
    let s = read_texture_image(&p, ColorSpace::Srgb).unwrap();
    assert!(close(f64::from(s.data[0]), SRGB_188, 1e-7));
    assert_eq!(s.data[3], raw.data[3], "alpha is never decoded");
    let auto = read_texture_image(&p, ColorSpace::Auto).unwrap();
    let srgb = prt_io::probe::oiio::read_header(&p)
        .unwrap()
        .colorspace
        .eq_ignore_ascii_case("srgb");
    assert_eq!(auto, if srgb { s } else { raw });
}

#[test]
fn tokens_parse_as_usd_spells_them() {
    for c in [ColorSpace::Auto, ColorSpace::Raw, ColorSpace::Srgb] {
        assert_eq!(ColorSpace::from_token(c.token()), Some(c));
    }
    assert_eq!(ColorSpace::from_token("srgb"), None);
    for w in [Wrap::Repeat, Wrap::Clamp, Wrap::Black, Wrap::Mirror] {
        assert_eq!(Wrap::from_token(w.token()), Some(w));
    }
    assert_eq!(Wrap::from_token("useMetadata"), Some(Wrap::Repeat));
    assert_eq!(Wrap::from_token("Repeat"), None);
}

/// A grey image holding `f(i, j)`.
fn grey(width: usize, height: usize, f: impl Fn(usize, usize) -> f32) -> TextureImage {
    let data = (0..width * height)
        .map(|t| f(t % width, t / width))
        .collect();
    TextureImage {
        width,
        height,
        channels: 1,
        data,
    }
}

#[test]
fn bilinear_reproduces_a_linear_ramp_exactly() {
    // f(i, j) = 2 + 3 i - 5 j is affine in the texel coordinates, which bilinear
    // interpolation reproduces exactly between texel centres: at (u, v) the continuous
    // coordinates are x = 4u - 1/2, y = 3(1 - v) - 1/2.
    let img = grey(4, 3, |i, j| 2.0 + 3.0 * i as f32 - 5.0 * j as f32);
    for (u, v) in [
        (0.125, 0.5),
        (0.3, 0.77),
        (0.875, 1.0 / 6.0),
        (0.6, 0.4),
        (0.5, 0.5),
    ] {
        let (x, y) = (4.0 * u - 0.5, 3.0 * (1.0 - v) - 0.5);
        let want = 2.0 + 3.0 * x - 5.0 * y;
        for wrap in [Wrap::Repeat, Wrap::Clamp, Wrap::Black, Wrap::Mirror] {
            let s = img.sample_bilinear([u, v], wrap);
            assert!(
                close(s[0], want, 1e-12),
                "{wrap:?} ({u}, {v}): {s:?} vs {want}"
            );
            assert_eq!((s[0], s[0], 1.0), (s[1], s[2], s[3]));
        }
    }
    // Texel centres return the texel itself.
    assert_eq!(
        img.sample_bilinear([0.625, 0.5], Wrap::Clamp)[0],
        2.0 + 3.0 * 2.0 - 5.0
    );
}

#[test]
fn wrap_modes_at_the_borders() {
    // One row 10, 20, 30, 40; v = 0.5 is the row's centre.
    let img = grey(4, 1, |i, _| 10.0 * (i + 1) as f32);
    let at = |u: f64, w: Wrap| img.sample_bilinear([u, 0.5], w);
    // u = 0: half-way between texel -1 and texel 0.
    assert_eq!(at(0.0, Wrap::Repeat), [25.0, 25.0, 25.0, 1.0]);
    assert_eq!(at(0.0, Wrap::Clamp), [10.0, 10.0, 10.0, 1.0]);
    assert_eq!(at(0.0, Wrap::Mirror), [10.0, 10.0, 10.0, 1.0]);
    assert_eq!(at(0.0, Wrap::Black), [5.0, 5.0, 5.0, 0.5]);
    // u = 1: half-way between texel 3 and texel 4.
    assert_eq!(at(1.0, Wrap::Repeat), [25.0, 25.0, 25.0, 1.0]);
    assert_eq!(at(1.0, Wrap::Clamp)[0], 40.0);
    assert_eq!(at(1.0, Wrap::Mirror)[0], 40.0);
    assert_eq!(at(1.0, Wrap::Black), [20.0, 20.0, 20.0, 0.5]);
    // Centres outside: texel -1 (u = -1/8) and texel 5 (u = 11/8).
    assert_eq!(at(-0.125, Wrap::Repeat)[0], 40.0);
    assert_eq!(at(-0.125, Wrap::Clamp)[0], 10.0);
    assert_eq!(at(-0.125, Wrap::Mirror)[0], 10.0);
    assert_eq!(at(-0.125, Wrap::Black), [0.0; 4]);
    assert_eq!(at(1.375, Wrap::Repeat)[0], 20.0);
    assert_eq!(at(1.375, Wrap::Clamp)[0], 40.0);
    assert_eq!(
        at(1.375, Wrap::Mirror)[0],
        30.0,
        "texel 5 mirrors to 2 * 4 - 1 - 5 = 2"
    );
    assert_eq!(at(1.375, Wrap::Black), [0.0; 4]);
    // Far away, repeat is periodic and nothing overflows.
    assert_eq!(at(1000.125, Wrap::Repeat)[0], 10.0);
    assert_eq!(at(-1e300, Wrap::Clamp)[0], 10.0);
    assert!(at(f64::NAN, Wrap::Repeat)[0].is_nan());
    // Per-axis modes: u = 1/8 is texel 0's centre; v = 1.25 gives y = -0.75, so row -1
    // (outside) weighs 0.75 and row 0 weighs 0.25.
    let s = img.sample_bilinear_st([0.125, 1.25], Wrap::Clamp, Wrap::Black);
    assert_eq!(s, [2.5, 2.5, 2.5, 0.25]);
    let s = img.sample_bilinear_st([0.125, 1.25], Wrap::Black, Wrap::Clamp);
    assert_eq!(s, [10.0, 10.0, 10.0, 1.0]);
}

#[test]
fn v_runs_up_from_the_bottom_row() {
    // 1 x 2: top row red, bottom row blue; v = 0.75 is the top row's centre.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rb.png");
    write_png(
        &p,
        (1, 2),
        ColorType::Rgb,
        BitDepth::Eight,
        &[255, 0, 0, 0, 0, 255],
        |_| {},
    );
    let png = read_texture_image(&p, ColorSpace::Auto).unwrap();
    let e = dir.path().join("rb.exr");
    prt_io::texture::write_rgba_exr(&e, 1, 2, &[&[1.0, 0.0], &[0.0, 0.0], &[0.0, 1.0]]).unwrap();
    let exr = read_texture_image(&e, ColorSpace::Auto).unwrap();
    for img in [png, exr] {
        assert_eq!(
            img.sample_bilinear([0.5, 0.75], Wrap::Clamp),
            [1.0, 0.0, 0.0, 1.0]
        );
        assert_eq!(
            img.sample_bilinear([0.5, 0.25], Wrap::Clamp),
            [0.0, 0.0, 1.0, 1.0]
        );
        assert_eq!(
            img.sample_bilinear([0.5, 0.5], Wrap::Clamp),
            [0.5, 0.0, 0.5, 1.0]
        );
    }
}
