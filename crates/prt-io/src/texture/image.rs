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
//! Tests: `crates/prt-io/tests/texture_image.rs`.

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
