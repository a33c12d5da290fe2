//! Bilinear texture lookup with the [`crate::texture`] conventions.
//!
//! Texel `(i, j)`'s value sits at its centre `((i + ½)/W, 1 - (j + ½)/H)`, row 0 on top. A lookup
//! at `(u, v)` goes to continuous texel coordinates `x = uW - ½`, `y = (1 - v)H - ½` (so centres
//! are at integers), clamps them to `[0, W-1] × [0, H-1]` (clamp to edge: no wrapping, matching
//! the coverage pass), and blends the four surrounding texels:
//! `(1-fx)(1-fy) t00 + fx(1-fy) t10 + (1-fx)fy t01 + fx fy t11`.
//! The blend reproduces any function linear in `(u, v)` exactly between texel centres, and a
//! texel's value exactly at its centre. Arithmetic is in `f64`.

use super::{check_values, texel_count, TexelValue, TextureError};

/// A validated multi-channel image for repeated lookups.
#[derive(Debug, Clone, Copy)]
pub struct Bilinear<'a, T> {
    width: u32,
    height: u32,
    values: &'a [T],
    channels: usize,
}

/// The two texels and the blend weight of the second along one axis, for the continuous texel
/// coordinate `x` (centres at integers) on an axis of `n` texels.
fn axis(x: f64, n: u32) -> (usize, usize, f64) {
    let x = x.clamp(0.0, f64::from(n - 1));
    // In [0, n-1] here, so the cast is exact.
    let i0 = x.floor() as usize;
    let i1 = (i0 + 1).min(n as usize - 1);
    (i0, i1, x - i0 as f64)
}

impl<'a, T: TexelValue> Bilinear<'a, T> {
    /// Wraps `values` (`width × height` texels of `channels` values, texel-major, row 0 on top).
    ///
    /// Errors: a bad size, `channels == 0`, `values` of the wrong length.
    pub fn new(
        width: u32,
        height: u32,
        values: &'a [T],
        channels: usize,
    ) -> Result<Self, TextureError> {
        let n = texel_count(width, height)?;
        check_values("bilinear values", n, channels, values.len())?;
        Ok(Bilinear {
            width,
            height,
            values,
            channels,
        })
    }

    /// Channels per texel.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Writes the `channels` values at `uv` into `out`.
    ///
    /// Errors: a non-finite `uv`, `out` not of length `channels`.
    pub fn sample_into(&self, uv: [f64; 2], out: &mut [f64]) -> Result<(), TextureError> {
        if !(uv[0].is_finite() && uv[1].is_finite()) {
            return Err(TextureError::NonFiniteLookup(uv));
        }
        if out.len() != self.channels {
            return Err(TextureError::BadLength {
                what: "bilinear output",
                expected: self.channels,
                got: out.len(),
            });
        }
        let (i0, i1, fx) = axis(uv[0] * f64::from(self.width) - 0.5, self.width);
        let (j0, j1, fy) = axis((1.0 - uv[1]) * f64::from(self.height) - 0.5, self.height);
        let w = self.width as usize;
        let c = self.channels;
        let texel = |i: usize, j: usize| &self.values[(j * w + i) * c..(j * w + i + 1) * c];
        let (t00, t10, t01, t11) = (texel(i0, j0), texel(i1, j0), texel(i0, j1), texel(i1, j1));
        let weights = [
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        ];
        for (k, o) in out.iter_mut().enumerate() {
            *o = weights[0] * t00[k].to_f64()
                + weights[1] * t10[k].to_f64()
                + weights[2] * t01[k].to_f64()
                + weights[3] * t11[k].to_f64();
        }
        Ok(())
    }

    /// The `channels` values at `uv`.
    pub fn sample(&self, uv: [f64; 2]) -> Result<Vec<f64>, TextureError> {
        let mut out = vec![0.0; self.channels];
        self.sample_into(uv, &mut out)?;
        Ok(out)
    }
}

/// One bilinear lookup at `uv` (see the module docs); [`Bilinear`] validates once for many.
pub fn bilinear<T: TexelValue>(
    width: u32,
    height: u32,
    values: &[T],
    channels: usize,
    uv: [f64; 2],
) -> Result<Vec<f64>, TextureError> {
    Bilinear::new(width, height, values, channels)?.sample(uv)
}

/// As [`bilinear`], writing into `out` (length `channels`).
pub fn bilinear_into<T: TexelValue>(
    width: u32,
    height: u32,
    values: &[T],
    channels: usize,
    uv: [f64; 2],
    out: &mut [f64],
) -> Result<(), TextureError> {
    Bilinear::new(width, height, values, channels)?.sample_into(uv, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::texture::texel_centre_uv;

    /// Texel-major image of `f_c(u, v)` at the texel centres, for each channel function.
    fn image(w: u32, h: u32, fs: &[&dyn Fn(f64, f64) -> f64]) -> Vec<f64> {
        let mut out = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let [u, v] = texel_centre_uv(w, h, i, j);
                out.extend(fs.iter().map(|f| f(u, v)));
            }
        }
        out
    }

    #[test]
    fn linear_functions_are_reproduced_between_centres() {
        let (w, h) = (7u32, 5u32);
        let f = |u: f64, v: f64| 0.3 + 2.0 * u - 1.25 * v;
        let g = |u: f64, v: f64| -4.0 + 0.5 * u + 3.0 * v;
        let img = image(w, h, &[&f, &g]);
        let look = Bilinear::new(w, h, &img, 2).unwrap();
        // Interior: u ∈ [1/14, 13/14], v ∈ [1/10, 9/10], including the extremes and centres.
        let (u0, u1) = (0.5 / 7.0, 1.0 - 0.5 / 7.0);
        let (v0, v1) = (0.5 / 5.0, 1.0 - 0.5 / 5.0);
        for a in 0..=20 {
            for b in 0..=20 {
                let u = u0 + (u1 - u0) * (f64::from(a) / 20.0).powf(1.3);
                let v = v0 + (v1 - v0) * (f64::from(b) / 20.0).powf(0.7);
                let s = look.sample([u, v]).unwrap();
                assert!((s[0] - f(u, v)).abs() < 1e-12, "({u}, {v}) {s:?}");
                assert!((s[1] - g(u, v)).abs() < 1e-12, "({u}, {v}) {s:?}");
            }
        }
    }

    #[test]
    fn centres_return_their_texel_and_row_zero_is_on_top() {
        let (w, h) = (3u32, 4u32);
        let img: Vec<f32> = (0..12).map(|k| k as f32 * 1.5).collect();
        for j in 0..h {
            for i in 0..w {
                let s = bilinear(w, h, &img, 1, texel_centre_uv(w, h, i, j)).unwrap();
                assert_eq!(s, [f64::from(img[(j * w + i) as usize])]);
            }
        }
        // The top-left corner (u = 0, v = 1) clamps to texel 0; the bottom-right to the last.
        assert_eq!(bilinear(w, h, &img, 1, [0.0, 1.0]).unwrap(), [0.0]);
        assert_eq!(bilinear(w, h, &img, 1, [1.0, 0.0]).unwrap(), [16.5]);
    }

    #[test]
    fn outside_the_centres_clamps_to_the_edge() {
        let (w, h) = (4u32, 3u32);
        let f = |u: f64, v: f64| 1.0 + u + 10.0 * v;
        let img = image(w, h, &[&f]);
        let look = Bilinear::new(w, h, &img, 1).unwrap();
        // Left of the first column's centres (and far outside [0, 1]): the value at u = 1/8.
        for u in [0.0, 0.1, -3.0] {
            let s = look.sample([u, 0.5]).unwrap()[0];
            assert!((s - f(0.125, 0.5)).abs() < 1e-12, "{u}: {s}");
        }
        // Above the top row's centres: v = 1 - 1/6.
        let s = look.sample([0.6, 7.0]).unwrap()[0];
        assert!((s - f(0.6, 1.0 - 1.0 / 6.0)).abs() < 1e-12);
        // A 1x1 texture is constant.
        let one = [2.5f32];
        for uv in [[0.0, 0.0], [0.3, 0.9], [5.0, -1.0]] {
            assert_eq!(bilinear(1, 1, &one, 1, uv).unwrap(), [2.5]);
        }
    }

    #[test]
    fn bad_lookups_are_refused() {
        let img = [0.0f32; 8];
        assert_eq!(
            bilinear(2, 2, &img, 1, [0.5, 0.5]),
            Err(TextureError::BadLength {
                what: "bilinear values",
                expected: 4,
                got: 8
            })
        );
        let err = bilinear(2, 2, &img, 2, [f64::NAN, 0.5]).unwrap_err();
        assert!(matches!(err, TextureError::NonFiniteLookup(uv) if uv[1] == 0.5));
        assert!(err.to_string().contains("non-finite UV"), "{err}");
        assert!(bilinear(2, 2, &img, 2, [0.5, f64::INFINITY]).is_err());
        let mut out = [0.0; 3];
        assert_eq!(
            bilinear_into(2, 2, &img, 2, [0.5, 0.5], &mut out),
            Err(TextureError::BadLength {
                what: "bilinear output",
                expected: 2,
                got: 3
            })
        );
        assert!(matches!(
            bilinear(2, 2, &img, 0, [0.5, 0.5]),
            Err(TextureError::ZeroChannels(_))
        ));
    }
}
