//! Tone mapping: HDR radiance to 8-bit sRGB for pictures people look at.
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

use prt_core::envmap::LatLongConvention;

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

    /// The exposure of a probe's pictures: keyed on its mean luminance over the sphere, from the
    /// texels of a lat-long probe, else from its SH `sh` (`c_00 / √(4π)` in luminance).
    pub fn for_probe(latlong: bool, img: &prt_io::probe::Image, sh: &[[f64; 3]]) -> ToneMap {
        if latlong {
            ToneMap::from_latlong(&img.pixels, img.width, img.height)
        } else {
            ToneMap::from_latlong(&[[0.0; 3]], 1, 1)
                .with_key(luminance(sh[0].map(|c| c as f32)) / (4.0 * std::f64::consts::PI).sqrt())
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
}
