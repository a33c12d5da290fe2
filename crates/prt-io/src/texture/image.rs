//! Albedo textures: reading an image in the colour space a `UsdUVTexture` asks for, and sampling
//! it bilinearly with `UsdUVTexture`'s conventions (module conventions in [`super`]).
//!
//! # Formats
//!
//! [`read_texture_image`] dispatches on the extension: `.exr` through [`read_exr_channels`]
//! (channels `R`, `G`, `B` and optional `A`; else `Y` and optional `A`; else a single channel of
//! any name), `.png` through the pure-Rust `png` crate (1 to 16 bits, grey, grey + alpha, RGB,
//! RGBA; palettes and `tRNS` transparency expanded to RGB(A)), and, with the `oiio` feature,
//! any other extension through OpenImageIO (subimage 0, full-resolution level, the first 4
//! channels, as OpenImageIO returns them: it premultiplies unassociated alpha by default, the
//! PNG reader here does not). Integer samples map to `[0, 1]` (`v / 255`, `v / 65535`). Every
//! value must be finite after decoding, else an [`IoError::Data`] names the texel.
//!
//! # Colour space ([`ColorSpace`], `inputs:sourceColorSpace`)
//!
//! `raw` keeps the stored values; `sRGB` decodes the colour channels with the sRGB transfer
//! function (IEC 61966-2-1: `c / 12.92` for `c <= 0.04045`, else `((c + 0.055) / 1.055)^2.4`),
//! never alpha (as GPU sRGB formats do). `auto` (also the fallback when the attribute is not
//! authored) follows USD's Hydra image readers:
//! - PNG (`Hio_StbImage::IsColorSpaceSRGB`): a `gAMA` chunk within 0.1 of 0.45455 means sRGB,
//!   within 0.1 of 1 linear; otherwise an image with 3 or 4 channels after palette expansion is
//!   sRGB and a grey or grey + alpha image is linear. The rule holds for 16-bit PNGs too: Hydra's
//!   stb reader loads every PNG as 8-bit, so it decides the same way (this reader keeps the 16
//!   bits).
//! - OpenEXR: linear (float data).
//! - OpenImageIO: sRGB exactly when the file's `oiio:ColorSpace` is sRGB (what OpenImageIO
//!   reports for 8-bit PNG, JPEG, ...; `HioOIIO_Image` looks at the same attribute).
//!
//! An explicit `sRGB` is honoured for every format, OpenEXR included (Storm has no sRGB float
//! texture format and ignores it there; the spec says the texture "will be read using the sRGB
//! transfer curve").
//!
//! # Sampling ([`TextureImage::sample_bilinear`])
//!
//! `(u, v)` is `UsdUVTexture`'s `st`: `(0, 0)` the bottom-left corner, so row `j` of the image
//! (from the top) spans `v` in `[1 - (j + 1) / H, 1 - j / H]`. Texel centres sit at half
//! integers of the continuous texel coordinates `x = u W - 1/2`, `y = (1 - v) H - 1/2`; the
//! sample is the bilinear blend of the four texels around `(x, y)`,
//! `(1-fx)(1-fy) t00 + fx (1-fy) t10 + (1-fx) fy t01 + fx fy t11` with `fx = x - floor(x)`.
//! Texel indices outside the image are resolved per axis by [`Wrap`] (`inputs:wrapS` for `u`,
//! `inputs:wrapT` for `v`): `repeat` modulo the size, `clamp` to the edge texel, `mirror` with
//! period `2N` (index `k` in `[N, 2N)` reads `2N - 1 - k`, OpenGL's mirrored repeat), `black`
//! reads transparent black `(0, 0, 0, 0)` (Hydra's default border colour). An unauthored wrap is
//! `useMetadata`, read as `repeat` (the texture formats read here carry no wrap metadata).
//!
//! Missing channels are filled as the `UsdUVTexture` spec says: one channel `g` gives
//! `(g, g, g, 1)`, grey + alpha `(g, g, g, a)`, RGB `(r, g, b, 1)`.
//!
//! Length: about 400 lines of reading and sampling, and the tests of every format, colour space
//! and wrap mode beside them.

use super::exr_read::{read_exr_channels, read_exr_channels_bytes, ExrChannels};
use crate::probe::MAX_TEXELS;
use crate::IoError;
use std::path::Path;

/// `UsdUVTexture`'s `inputs:sourceColorSpace` (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorSpace {
    /// Decide from the file (module docs); the fallback when the input is not authored.
    #[default]
    Auto,
    /// Keep the stored values.
    Raw,
    /// Decode the colour channels from sRGB to linear.
    Srgb,
}

impl ColorSpace {
    /// The USD token (`auto`, `raw`, `sRGB`).
    pub const fn token(self) -> &'static str {
        match self {
            ColorSpace::Auto => "auto",
            ColorSpace::Raw => "raw",
            ColorSpace::Srgb => "sRGB",
        }
    }

    /// Parses the USD token, exactly as the schema spells it; `None` for anything else.
    pub fn from_token(token: &str) -> Option<ColorSpace> {
        [ColorSpace::Auto, ColorSpace::Raw, ColorSpace::Srgb]
            .into_iter()
            .find(|c| c.token() == token)
    }
}

/// `UsdUVTexture`'s `inputs:wrapS` / `inputs:wrapT` (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Wrap {
    /// Tile the image (also `useMetadata`, the unauthored value).
    #[default]
    Repeat,
    /// Extend the edge texels.
    Clamp,
    /// Transparent black outside the image.
    Black,
    /// Tile with every other copy mirrored.
    Mirror,
}

impl Wrap {
    /// The USD token (`repeat`, `clamp`, `black`, `mirror`).
    pub const fn token(self) -> &'static str {
        match self {
            Wrap::Repeat => "repeat",
            Wrap::Clamp => "clamp",
            Wrap::Black => "black",
            Wrap::Mirror => "mirror",
        }
    }

    /// Parses the USD token; `useMetadata` is [`Wrap::Repeat`] (module docs); `None` for
    /// anything else.
    pub fn from_token(token: &str) -> Option<Wrap> {
        if token == "useMetadata" {
            return Some(Wrap::Repeat);
        }
        [Wrap::Repeat, Wrap::Clamp, Wrap::Black, Wrap::Mirror]
            .into_iter()
            .find(|w| w.token() == token)
    }

    /// The texel index read for index `k` of an axis of `n` texels, `None` for black.
    fn index(self, k: i64, n: usize) -> Option<usize> {
        let n = n as i64;
        let i = match self {
            Wrap::Repeat => k.rem_euclid(n),
            Wrap::Clamp => k.clamp(0, n - 1),
            Wrap::Mirror => {
                let m = k.rem_euclid(2 * n);
                if m < n {
                    m
                } else {
                    2 * n - 1 - m
                }
            }
            Wrap::Black => {
                if !(0..n).contains(&k) {
                    return None;
                }
                k
            }
        };
        Some(i as usize)
    }
}

/// A texture in linear values (after the colour-space decision), `channels` (1 to 4) values per
/// texel, interleaved: channel `c` of texel `(i, j)` (row `j` from the top) is
/// `data[(j * width + i) * channels + c]`. [`read_texture_image`] guarantees
/// `data.len() == width * height * channels`, `width, height >= 1` and finite values; the
/// samplers assume it.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureImage {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<f32>,
}

impl TextureImage {
    /// Texel `(i, j)` (row `j` from the top) as RGBA, missing channels filled (module docs).
    pub fn texel(&self, i: usize, j: usize) -> [f64; 4] {
        let k = (j * self.width + i) * self.channels;
        let t = &self.data[k..k + self.channels];
        let f = |c: usize| f64::from(t[c]);
        match self.channels {
            1 => [f(0), f(0), f(0), 1.0],
            2 => [f(0), f(0), f(0), f(1)],
            3 => [f(0), f(1), f(2), 1.0],
            _ => [f(0), f(1), f(2), f(3)],
        }
    }

    /// The bilinear sample at `uv` with one wrap mode on both axes (module docs).
    pub fn sample_bilinear(&self, uv: [f64; 2], wrap: Wrap) -> [f64; 4] {
        self.sample_bilinear_st(uv, wrap, wrap)
    }

    /// The bilinear sample at `uv` with `wrap_s` along `u` and `wrap_t` along `v` (module docs).
    pub fn sample_bilinear_st(&self, uv: [f64; 2], wrap_s: Wrap, wrap_t: Wrap) -> [f64; 4] {
        // Bound the texel coordinates so that floor + 1 cannot overflow: far outside the image
        // every wrap mode is periodic or constant, and 2^52 keeps the fraction exact.
        const LIM: f64 = (1u64 << 52) as f64;
        let x = (uv[0] * self.width as f64 - 0.5).clamp(-LIM, LIM);
        let y = ((1.0 - uv[1]) * self.height as f64 - 0.5).clamp(-LIM, LIM);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let mut out = [0.0; 4];
        for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
            let Some(j) = wrap_t.index(y0 + dy, self.height) else {
                continue;
            };
            for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                let Some(i) = wrap_s.index(x0 + dx, self.width) else {
                    continue;
                };
                let t = self.texel(i, j);
                for (o, v) in out.iter_mut().zip(t) {
                    *o += wx * wy * v;
                }
            }
        }
        out
    }
}

/// The sRGB electro-optical transfer function (IEC 61966-2-1), encoded `c` in `[0, 1]` to
/// linear (negative values follow the linear segment).
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads the texture at `path` in the colour space `color_space` (module docs).
pub fn read_texture_image(path: &Path, color_space: ColorSpace) -> Result<TextureImage, IoError> {
    let ext = crate::lowercase_extension(path);
    let img = match ext.as_str() {
        "exr" => exr_texture(path, &read_exr_channels(path)?, color_space)?,
        "png" => {
            let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            read_png(path, &bytes, color_space)?
        }
        #[cfg(feature = "oiio")]
        _ => read_oiio(path, color_space)?,
        #[cfg(not(feature = "oiio"))]
        _ => {
            return Err(IoError::input(
                path,
                format!(
                    "unsupported texture format '.{ext}': this build reads OpenEXR (.exr) and PNG \
                     (.png) textures; build with `--features oiio` (OpenImageIO) for .jpg, .tif, \
                     .tx and more"
                ),
            ))
        }
    };
    check_finite(path, img)
}

/// As [`read_texture_image`] from the bytes of a file in memory (an entry of a `.usdz`
/// package): `path` names it in messages and its extension, or that of the packaged entry of a
/// package-relative path (`pkg.usdz[tex.png]`), picks the format, PNG or OpenEXR.
pub fn read_texture_bytes(
    path: &Path,
    bytes: &[u8],
    color_space: ColorSpace,
) -> Result<TextureImage, IoError> {
    let name = path.to_string_lossy();
    let entry = match (name.rfind('['), name.strip_suffix(']')) {
        (Some(i), Some(_)) => &name[i + 1..name.len() - 1],
        _ => &name,
    };
    let ext = crate::lowercase_extension(Path::new(entry));
    let img = match ext.as_str() {
        "exr" => exr_texture(path, &read_exr_channels_bytes(path, bytes)?, color_space)?,
        "png" => read_png(path, bytes, color_space)?,
        _ => {
            return Err(IoError::input(
                path,
                format!(
                    "unsupported texture format '.{ext}' inside a package: PNG (.png) and \
                     OpenEXR (.exr) textures are read from memory"
                ),
            ))
        }
    };
    check_finite(path, img)
}

/// Every texel finite (module docs: "Formats"), else a data error naming the texel.
fn check_finite(path: &Path, img: TextureImage) -> Result<TextureImage, IoError> {
    if let Some(k) = img.data.iter().position(|v| !v.is_finite()) {
        let t = k / img.channels;
        return Err(IoError::data(
            path,
            format!(
                "texel ({}, {}) (column, row from the top) channel {} is {}: textures must be finite",
                t % img.width,
                t / img.width,
                k % img.channels,
                img.data[k]
            ),
        ));
    }
    Ok(img)
}

/// Decodes the colour channels (not alpha) of interleaved `data` from sRGB, in f64 and rounded
/// once to f32.
fn decode_srgb(data: &mut [f32], channels: usize) {
    let colour = if channels >= 3 { 3 } else { 1 };
    for t in data.chunks_exact_mut(channels) {
        for c in &mut t[..colour] {
            *c = srgb_to_linear(f64::from(*c)) as f32;
        }
    }
}

/// An OpenEXR texture: `R`, `G`, `B` (+ `A`), else `Y` (+ `A`), else its only channel.
fn exr_texture(
    path: &Path,
    exr: &ExrChannels,
    color_space: ColorSpace,
) -> Result<TextureImage, IoError> {
    let has = |n: &str| exr.get(n).is_some();
    let names: Vec<&str> = if has("R") && has("G") && has("B") {
        ["R", "G", "B", "A"]
            .into_iter()
            .filter(|n| has(n))
            .collect()
    } else if has("Y") {
        ["Y", "A"].into_iter().filter(|n| has(n)).collect()
    } else if exr.channels.len() == 1 {
        vec![exr.channels[0].0.as_str()]
    } else {
        return Err(IoError::input(
            path,
            format!(
                "no R, G, B or Y channels to read as a texture (channels: {})",
                exr.names().join(", ")
            ),
        ));
    };
    let planes: Vec<&[f32]> = names.iter().filter_map(|n| exr.get(n)).collect();
    let channels = planes.len();
    let texels = exr.width * exr.height;
    let mut data = Vec::with_capacity(texels * channels);
    for t in 0..texels {
        data.extend(planes.iter().map(|p| p[t]));
    }
    if color_space == ColorSpace::Srgb {
        decode_srgb(&mut data, channels);
    }
    Ok(TextureImage {
        width: exr.width,
        height: exr.height,
        channels,
        data,
    })
}

/// A PNG texture from bytes in memory; `path` names the source in messages.
fn read_png(path: &Path, bytes: &[u8], color_space: ColorSpace) -> Result<TextureImage, IoError> {
    use png::{BitDepth, ColorType, Transformations};
    let bad = |e: png::DecodingError| IoError::input(path, format!("cannot decode PNG: {e}"));
    // The png crate has no unsafe code; the guard is the last line against a panic on a
    // malformed file, as for the other decoders.
    crate::guarded(path, "PNG decoder (png crate)", || {
        // Our own texel limit replaces the crate's default 64 MiB allocation limit, which a
        // 4k RGBA 16-bit texture exceeds.
        let mut dec = png::Decoder::new_with_limits(
            std::io::Cursor::new(bytes),
            png::Limits { bytes: usize::MAX },
        );
        dec.set_transformations(Transformations::EXPAND);
        let info = dec.read_header_info().map_err(bad)?;
        let (w, h) = (info.width as usize, info.height as usize);
        if w as u64 * h as u64 > MAX_TEXELS {
            return Err(IoError::input(
                path,
                format!("image size {w}x{h} exceeds the limit of {MAX_TEXELS} texels"),
            ));
        }
        let mut reader = dec.read_info().map_err(bad)?;
        let gamma = reader.info().gama_chunk.map(|g| g.into_value());
        let len = reader
            .output_buffer_size()
            .ok_or_else(|| IoError::input(path, "PNG image too large for memory"))?;
        let mut buf = Vec::new();
        buf.try_reserve_exact(len)
            .map_err(|_| IoError::input(path, format!("cannot allocate {len} bytes")))?;
        buf.resize(len, 0);
        let out = reader.next_frame(&mut buf).map_err(bad)?;
        let channels = match out.color_type {
            ColorType::Grayscale => 1,
            ColorType::GrayscaleAlpha => 2,
            ColorType::Rgb => 3,
            ColorType::Rgba => 4,
            ColorType::Indexed => {
                return Err(IoError::input(path, "PNG palette was not expanded"));
            }
        };
        let (w, h) = (out.width as usize, out.height as usize);
        let n = w * h * channels;
        let mut data: Vec<f32> = match out.bit_depth {
            BitDepth::Eight => buf[..n].iter().map(|&b| f32::from(b) / 255.0).collect(),
            BitDepth::Sixteen => buf[..2 * n]
                .chunks_exact(2)
                .map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) / 65535.0)
                .collect(),
            d => {
                return Err(IoError::input(
                    path,
                    format!("PNG bit depth {d:?} was not expanded to 8 bits"),
                ))
            }
        };
        let srgb = match color_space {
            ColorSpace::Raw => false,
            ColorSpace::Srgb => true,
            // Hio_StbImage::IsColorSpaceSRGB (module docs).
            ColorSpace::Auto => match gamma {
                Some(g) if (g - 0.45455).abs() < 0.1 => true,
                Some(g) if (g - 1.0).abs() < 0.1 => false,
                _ => channels == 3 || channels == 4,
            },
        };
        if srgb {
            decode_srgb(&mut data, channels);
        }
        Ok(TextureImage {
            width: w,
            height: h,
            channels,
            data,
        })
    })
}

/// Any format OpenImageIO reads: the first 4 channels, as stored, then the colour-space
/// decision (module docs).
#[cfg(feature = "oiio")]
fn read_oiio(path: &Path, color_space: ColorSpace) -> Result<TextureImage, IoError> {
    let (mut data, channels, h) = crate::probe::oiio::read_raw_channels(path, 4)?;
    let srgb = match color_space {
        ColorSpace::Raw => false,
        ColorSpace::Srgb => true,
        ColorSpace::Auto => h.colorspace.eq_ignore_ascii_case("srgb"),
    };
    if srgb {
        decode_srgb(&mut data, channels);
    }
    Ok(TextureImage {
        width: h.width,
        height: h.height,
        channels,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use png::{BitDepth, ColorType};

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
        crate::texture::write_rgba_exr(&p, 2, 1, &[&r, &g, &b]).unwrap();
        let img = read_texture_image(&p, ColorSpace::Auto).unwrap();
        assert_eq!((img.width, img.height, img.channels), (2, 1, 3));
        assert_eq!(img.data, [0.5, 0.25, 1.0, 2.0, 0.0, -1.0]);
        let s = read_texture_image(&p, ColorSpace::Srgb).unwrap();
        assert!(close(
            f64::from(s.data[0]),
            ((0.5f64 + 0.055) / 1.055).powf(2.4),
            1e-7
        ));
        crate::texture::write_exr(&p, 2, 1, &[("Y", &r), ("A", &g)]).unwrap();
        let ya = read_texture_image(&p, ColorSpace::Auto).unwrap();
        assert_eq!((ya.channels, ya.texel(1, 0)), (2, [2.0, 2.0, 2.0, 0.0]));
        crate::texture::write_exr(&p, 2, 1, &[("mask", &r)]).unwrap();
        assert_eq!(
            read_texture_image(&p, ColorSpace::Auto).unwrap().channels,
            1
        );
        crate::texture::write_exr(&p, 2, 1, &[("u", &r), ("v", &g)]).unwrap();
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
        let srgb = crate::probe::oiio::read_header(&p)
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
        crate::texture::write_rgba_exr(&e, 1, 2, &[&[1.0, 0.0], &[0.0, 0.0], &[0.0, 1.0]]).unwrap();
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
}
