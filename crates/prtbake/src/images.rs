//! Pictures for people: HDR radiance tone-mapped to sRGB, and the PNG/EXR encoders.
//!
//! Every file is encoded into memory first and then written with
//! [`prt_io::output::write_atomic`], so an interrupted run never leaves a partial image.
//!
//! # Tone mapping ([`ToneMap`])
//!
//! One exposure `k` for a whole figure (so panels compare): `k = KEY / L̄` with `L̄` the mean
//! Rec. 709 luminance of the probe over the sphere (texels weighted by solid angle). `L̄` is
//! `c_00 / √(4π)` in luminance, shared by the probe and every reconstruction of it, so each panel
//! is exposed for the same average. (A percentile of the probe would not do: with a sun, the
//! median texel is orders of magnitude below the average, and every reconstruction, which
//! spreads the sun's energy, would come out white.) Then the per-channel shoulder
//! `v = 1 - exp(-k x)` (monotonic, never clips, linear `v ≈ k x` in the dark), and the sRGB
//! transfer function (IEC 61966-2-1) to 8 bits.
//!
//! Negative values cannot come from a real probe: in a reconstruction they are the ringing of
//! the truncated expansion (Gibbs). A texel with any channel below `-NEGATIVE_TOLERANCE L̄`
//! is drawn in [`NEGATIVE_COLOUR`] (magenta), its brightness the tone-mapped magnitude of the
//! most negative channel, so the negative lobes stand out from any real colour.

use crate::error::CliError;
use prt_core::envmap::LatLongConvention;
use prt_io::output::write_atomic;
use std::path::Path;

/// The mean luminance `L̄` is mapped to `1 - exp(-KEY)` = 0.45 before the sRGB curve (0.70).
pub const KEY: f64 = 0.6;
/// Negatives smaller than this fraction of the key luminance are rounding, not ringing.
pub const NEGATIVE_TOLERANCE: f64 = 1e-4;
/// Colour of negative lobes (linear RGB, scaled by the tone-mapped magnitude).
pub const NEGATIVE_COLOUR: [f64; 3] = [1.0, 0.0, 1.0];

/// Rec. 709 / sRGB luminance of linear RGB.
pub fn luminance(c: [f32; 3]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

/// sRGB encoding of a linear value in `[0, 1]` (clamped), IEC 61966-2-1.
pub fn srgb_encode(v: f64) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let e = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0 + 0.5).floor() as u8
}

/// A fixed exposure and tone curve for a figure (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToneMap {
    /// The exposure `k` multiplying radiance.
    pub exposure: f64,
    /// The key luminance `L̄` the exposure came from.
    pub key_luminance: f64,
}

impl ToneMap {
    /// Keyed on the mean luminance over the sphere of the lat-long image `pixels`
    /// (`width x height`, any convention: rows are always circles of latitude), non-finite and
    /// negative values counting as 0. A black image gets exposure 1.
    pub fn from_latlong(pixels: &[[f32; 3]], width: usize, height: usize) -> ToneMap {
        let (mut sum, mut area) = (0.0, 0.0);
        for (y, row) in pixels.chunks_exact(width.max(1)).take(height).enumerate() {
            let w = LatLongConvention::texel_solid_angle(width, height, y);
            let l: f64 = row
                .iter()
                .map(|&p| luminance(p))
                .filter(|l| l.is_finite() && *l > 0.0)
                .sum();
            sum += w * l;
            area += w * width as f64;
        }
        let key = sum / area;
        if !(key.is_finite() && key > 0.0) {
            return ToneMap {
                exposure: 1.0,
                key_luminance: 1.0,
            };
        }
        ToneMap {
            exposure: KEY / key,
            key_luminance: key,
        }
    }

    /// The same curve keyed on the luminance `key` (positive and finite) instead.
    pub fn with_key(self, key: f64) -> ToneMap {
        if key.is_finite() && key > 0.0 {
            ToneMap {
                exposure: KEY / key,
                key_luminance: key,
            }
        } else {
            self
        }
    }

    /// The 8-bit sRGB colour of a linear RGB value (negative lobes in magenta).
    pub fn map(&self, c: [f32; 3]) -> [u8; 3] {
        let curve = |x: f64| 1.0 - (-self.exposure * x.max(0.0)).exp();
        let min = c.iter().fold(f64::INFINITY, |m, &x| m.min(x as f64));
        if min < -NEGATIVE_TOLERANCE * self.key_luminance {
            // At least a quarter brightness so that shallow ringing is visible too.
            let v = 0.25 + 0.75 * curve(-min);
            return NEGATIVE_COLOUR.map(|k| srgb_encode(k * v));
        }
        c.map(|x| srgb_encode(curve(x as f64)))
    }

    /// Tone-maps a whole image to packed 8-bit RGB.
    pub fn map_image(&self, pixels: &[[f32; 3]]) -> Vec<u8> {
        pixels.iter().flat_map(|&p| self.map(p)).collect()
    }
}

/// An 8-bit sRGB image, packed RGB, row 0 on top.
#[derive(Debug, Clone)]
pub struct Rgb8 {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl Rgb8 {
    /// A `width x height` image filled with `colour`.
    pub fn filled(width: usize, height: usize, colour: [u8; 3]) -> Rgb8 {
        Rgb8 {
            width,
            height,
            data: colour
                .iter()
                .copied()
                .cycle()
                .take(3 * width * height)
                .collect(),
        }
    }

    /// Copies `src` (packed RGB, `w x h`) with its top-left corner at `(x0, y0)`, clipped.
    pub fn blit(&mut self, src: &[u8], w: usize, h: usize, x0: usize, y0: usize) {
        for y in 0..h.min(self.height.saturating_sub(y0)) {
            let n = w.min(self.width.saturating_sub(x0));
            let d = 3 * ((y0 + y) * self.width + x0);
            self.data[d..d + 3 * n].copy_from_slice(&src[3 * y * w..3 * (y * w + n)]);
        }
    }
}

/// PNG bytes (8-bit RGB, sRGB chunk) of `img`.
pub fn encode_png(img: &Rgb8) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let (w, h) = (
        u32::try_from(img.width).map_err(|e| e.to_string())?,
        u32::try_from(img.height).map_err(|e| e.to_string())?,
    );
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(png::Compression::High);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(&img.data).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// Writes `img` as a PNG, atomically.
pub fn write_png(path: &Path, img: &Rgb8) -> Result<(), CliError> {
    let bytes = encode_png(img)
        .map_err(|e| CliError::Internal(format!("PNG encoding of {}: {e}", path.display())))?;
    Ok(write_atomic(path, &bytes)?)
}

/// OpenEXR bytes of an RGB float image (`width x height`, row 0 on top), 32-bit float channels,
/// lossless ZIP-16 compression so the values round-trip bit for bit.
pub fn encode_exr(width: usize, height: usize, pixels: &[[f32; 3]]) -> Result<Vec<u8>, String> {
    use exr::prelude::*;
    if pixels.len() != width * height {
        return Err(format!(
            "{} pixels for a {width}x{height} image",
            pixels.len()
        ));
    }
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let c = pixels[p.1 * width + p.0];
        (c[0], c[1], c[2])
    });
    let enc = Encoding {
        compression: Compression::ZIP16,
        ..Encoding::FAST_LOSSLESS
    };
    let layer = Layer::new((width, height), LayerAttributes::default(), enc, channels);
    let mut buf = std::io::Cursor::new(Vec::new());
    exr::prelude::Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

/// Writes an RGB float image as OpenEXR, atomically.
pub fn write_exr(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[[f32; 3]],
) -> Result<(), CliError> {
    let bytes = encode_exr(width, height, pixels)
        .map_err(|e| CliError::Internal(format!("EXR encoding of {}: {e}", path.display())))?;
    Ok(write_atomic(path, &bytes)?)
}

/// Area resampling of a lat-long image to `w x h`: each output texel is the mean of the input
/// texels whose centres fall inside it (the nearest one when none does, i.e. when enlarging).
/// Plain texel means, not solid-angle weighted: rows keep constant latitude, so within an output
/// row the weights differ only across its few input rows.
pub fn resample(
    pixels: &[[f32; 3]],
    width: usize,
    height: usize,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; w * h];
    // Input texels i whose centres (i + 1/2)/N fall in output cell [j/n, (j+1)/n).
    let span = |j: usize, n: usize, big: usize| {
        let edge =
            |j: usize| ((j as f64 * big as f64 / n as f64 - 0.5).ceil().max(0.0) as usize).min(big);
        let (lo, hi) = (edge(j), edge(j + 1));
        if hi > lo {
            (lo, hi)
        } else {
            let c = (((j as f64 + 0.5) * big as f64 / n as f64) as usize).min(big - 1);
            (c, c + 1)
        }
    };
    for y in 0..h {
        let (y0, y1) = span(y, h, height);
        for x in 0..w {
            let (x0, x1) = span(x, w, width);
            let mut s = [0.0f64; 3];
            for yy in y0..y1 {
                for xx in x0..x1 {
                    let p = pixels[yy * width + xx];
                    (0..3).for_each(|k| s[k] += p[k] as f64);
                }
            }
            let n = ((y1 - y0) * (x1 - x0)) as f64;
            out[y * w + x] = s.map(|v| (v / n) as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn srgb_curve_endpoints_and_midpoint() {
        // IEC 61966-2-1: 0 -> 0, 1 -> 255, linear 0.2140 -> 0.5 (127.5), linear toe below 0.0031308.
        assert_eq!(srgb_encode(0.0), 0);
        assert_eq!(srgb_encode(1.0), 255);
        assert_eq!(srgb_encode(2.0), 255);
        assert_eq!(srgb_encode(-1.0), 0);
        assert!((srgb_encode(0.214_041) as i32 - 128).abs() <= 1);
        assert_eq!(srgb_encode(0.002), (0.002 * 12.92 * 255.0 + 0.5) as u8);
    }

    #[test]
    fn exposure_keys_on_the_mean_and_negatives_are_magenta() {
        // Two rows: the top row 1, the bottom row 3 (grey). Rows of a 2-row map have equal solid
        // angle (2π each), so the mean luminance is exactly 2.
        let px: Vec<[f32; 3]> = [[1.0f32; 3]; 4]
            .into_iter()
            .chain([[3.0f32; 3]; 4])
            .collect();
        let t = ToneMap::from_latlong(&px, 4, 2);
        assert!((t.key_luminance - 2.0).abs() < 1e-15, "{t:?}");
        assert!((t.exposure - KEY / 2.0).abs() < 1e-15);
        // Solid-angle weighting: on 4 rows the polar rows weigh sin(π/8)/sin(3π/8) of the others.
        let px: Vec<[f32; 3]> = (0..4)
            .flat_map(|y| [[if y == 0 { 1.0f32 } else { 0.0 }; 3]; 3])
            .collect();
        let t = ToneMap::from_latlong(&px, 3, 4);
        let (s1, s3) = ((PI / 8.0).sin(), (3.0 * PI / 8.0).sin());
        assert!(
            (t.key_luminance - s1 / (2.0 * s1 + 2.0 * s3)).abs() < 1e-15,
            "{t:?}"
        );
        let t = ToneMap {
            exposure: KEY / 91.0,
            key_luminance: 91.0,
        };
        // The key maps to 1 - e^-KEY before sRGB encoding, on every channel alike.
        let k = t.map([91.0; 3]);
        assert_eq!(k, [srgb_encode(1.0 - (-KEY).exp()); 3]);
        // A negative channel gives magenta (no green), brighter for deeper ringing.
        let n1 = t.map([5.0, -1.0, 5.0]);
        let n2 = t.map([5.0, -50.0, 5.0]);
        assert_eq!(n1[1], 0);
        assert_eq!(n1[0], n1[2]);
        assert!(n2[0] > n1[0]);
        // Rounding-level negatives are not flagged.
        assert_eq!(t.map([0.0, -1e-6, 0.0]), [0, 0, 0]);
        // Black images fall back to exposure 1.
        assert_eq!(ToneMap::from_latlong(&[[0.0; 3]; 4], 2, 2).exposure, 1.0);
    }

    #[test]
    fn resample_averages_blocks_and_keeps_means() {
        // 4x2 -> 2x1: each output texel is the mean of a 2x2 block.
        let px: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 1.0, 0.0]).collect();
        let r = resample(&px, 4, 2, 2, 1);
        assert_eq!(
            r,
            vec![
                [(0.0 + 1.0 + 4.0 + 5.0) / 4.0, 1.0, 0.0],
                [(2.0 + 3.0 + 6.0 + 7.0) / 4.0, 1.0, 0.0]
            ]
        );
        // Non-integer ratio: every input texel is used exactly once, so the sum is preserved
        // up to the weights n_out/n_in of the cells: 7x3 -> 3x2 of a constant stays constant.
        let c = vec![[2.5f32; 3]; 21];
        assert!(resample(&c, 7, 3, 3, 2).iter().all(|p| *p == [2.5; 3]));
        // Enlarging picks the nearest texel.
        let e = resample(&px, 4, 2, 8, 4);
        assert_eq!(e[0], px[0]);
        assert_eq!(e[8 * 4 - 1], px[7]);
    }

    #[test]
    fn png_and_exr_round_trip_in_memory() {
        let mut img = Rgb8::filled(5, 3, [10, 20, 30]);
        img.blit(&[255, 0, 0], 1, 1, 4, 2);
        let bytes = encode_png(&img).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (5, 3));
        assert_eq!(&buf[..info.buffer_size()], &img.data[..]);
        assert_eq!(&buf[3 * 14..3 * 15], &[255, 0, 0]);

        let px: Vec<[f32; 3]> = (0..6).map(|i| [i as f32 * 0.1, -1.5, 1e9]).collect();
        let e = encode_exr(3, 2, &px).unwrap();
        let back = prt_io::probe::exr::read_exr_bytes(Path::new("mem.exr"), &e).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(back.pixels, px);
        assert!(encode_exr(3, 3, &px).is_err());
    }
}
