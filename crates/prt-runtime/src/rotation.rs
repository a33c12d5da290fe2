//! SH rotation of light coefficients (bands 0..=3) by sampling, the algorithm the shader
//! functions run ([`crate::shader`]): band `l`'s block `B_l` of a rotation `R` satisfies
//! `y_l(R w) = B_l y_l(w)` (the convention of `prt_core::sh::rotation`: `g(w) = f(Rᵀ w)`, a lobe
//! about `d` moves to `R d`, the same rotation as `prtbake render --rotate-light`). With `2l+1`
//! fixed directions `d_k` whose basis matrix `Y_l = [y_l(d_k)]` is invertible, `B_l =
//! [y_l(R d_k)] Y_l⁻¹`, so the rotated band is `Σ_k a_k y_l(R d_k)` with `a = Y_l⁻¹ L_l`: seven
//! basis evaluations at the rotated directions (bands share the first `2l+1` of them) and the
//! constant inverses, no trigonometry. It holds for any orthogonal `R` (a mirror too).
//!
//! The directions are the best-conditioned of a fixed pseudo-random search (deterministic, so
//! the shipped shader text never changes by itself); the constants are rounded to f32 as the
//! shaders hold them.

use crate::basis::{eval_basis, MAX_BANDS, MAX_COEFFS};

/// The sample directions and the inverse basis blocks of bands 1..=3.
#[derive(Debug, Clone)]
pub struct SampleRotation {
    /// Unit directions, f32-rounded (then renormalised in f64 for the inverses).
    pub dirs: Vec<[f32; 3]>,
    /// Per band `l` (index `l`, band 0 empty): `(2l+1)²` entries, row `k` (direction), column
    /// `m + l`, f32-rounded.
    pub inverse: Vec<Vec<f32>>,
}

/// A SplitMix64 step (the generator's own: the directions must not depend on a test crate).
fn splitmix(s: &mut u64) -> u64 {
    *s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *s;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn unit_dir(s: &mut u64) -> [f64; 3] {
    let u = (splitmix(s) >> 11) as f64 / (1u64 << 53) as f64;
    let v = (splitmix(s) >> 11) as f64 / (1u64 << 53) as f64;
    let z = 2.0 * u - 1.0;
    let r = (1.0 - z * z).sqrt();
    let phi = 2.0 * std::f64::consts::PI * v;
    [r * phi.cos(), r * phi.sin(), z]
}

/// The inverse of the `n x n` row-major matrix `a` (Gauss-Jordan, partial pivoting); `None`
/// when singular.
pub fn invert(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut inv: Vec<f64> = (0..n * n)
        .map(|i| if i / n == i % n { 1.0 } else { 0.0 })
        .collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i * n + c].abs().total_cmp(&m[j * n + c].abs()))?;
        if m[p * n + c].abs() < 1e-12 {
            return None;
        }
        for k in 0..n {
            m.swap(c * n + k, p * n + k);
            inv.swap(c * n + k, p * n + k);
        }
        let d = m[c * n + c];
        for k in 0..n {
            m[c * n + k] /= d;
            inv[c * n + k] /= d;
        }
        for r in (0..n).filter(|&r| r != c) {
            let f = m[r * n + c];
            for k in 0..n {
                m[r * n + k] -= f * m[c * n + k];
                inv[r * n + k] -= f * inv[c * n + k];
            }
        }
    }
    Some(inv)
}

/// Band `l`'s basis matrix over the first `2l+1` directions: row `m + l`, column `k`.
fn band_matrix(dirs: &[[f64; 3]], l: usize) -> Vec<f64> {
    let n = 2 * l + 1;
    let mut y = vec![0.0; n * n];
    for (k, d) in dirs.iter().take(n).enumerate() {
        let b = eval_basis(*d);
        for m in 0..n {
            y[m * n + k] = b[l * l + m];
        }
    }
    y
}

fn frobenius(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl SampleRotation {
    /// The directions and inverses the shaders ship (module docs).
    pub fn shipped() -> SampleRotation {
        let mut seed = 0x5052_5442_414b_4521u64; // "PRTBAKE!"
        let mut best: Option<(f64, Vec<[f64; 3]>)> = None;
        for _ in 0..400 {
            let dirs: Vec<[f64; 3]> = (0..7).map(|_| unit_dir(&mut seed)).collect();
            let dirs: Vec<[f64; 3]> = dirs.iter().map(|d| round_unit(*d)).collect();
            let mut cost = 0.0f64;
            for l in 1..MAX_BANDS {
                let y = band_matrix(&dirs, l);
                let Some(inv) = invert(&y, 2 * l + 1) else {
                    cost = f64::INFINITY;
                    break;
                };
                cost = cost.max(frobenius(&y) * frobenius(&inv) / (2 * l + 1) as f64);
            }
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, dirs));
            }
        }
        let (_, dirs) = best.expect("400 trials");
        let inverse = (0..MAX_BANDS)
            .map(|l| match l {
                0 => Vec::new(),
                _ => invert(&band_matrix(&dirs, l), 2 * l + 1)
                    .expect("chosen directions are invertible")
                    .iter()
                    .map(|&x| x as f32)
                    .collect(),
            })
            .collect();
        SampleRotation {
            dirs: dirs.iter().map(|d| d.map(|c| c as f32)).collect(),
            inverse,
        }
    }

    /// Rotates RGB light coefficients (16, lower band counts zero-padded) by the row-major
    /// matrix `r` exactly as the shaders do, in f64 with the shipped f32 constants.
    pub fn rotate(
        &self,
        r: &[[f64; 3]; 3],
        light: &[[f64; 3]; MAX_COEFFS],
    ) -> [[f64; 3]; MAX_COEFFS] {
        let mut out = [[0.0; 3]; MAX_COEFFS];
        out[0] = light[0];
        for (k, d) in self.dirs.iter().enumerate() {
            let d = d.map(f64::from);
            let rd = [0, 1, 2].map(|i| r[i][0] * d[0] + r[i][1] * d[1] + r[i][2] * d[2]);
            let y = eval_basis(rd);
            for l in 1..MAX_BANDS {
                let n = 2 * l + 1;
                if k >= n {
                    continue;
                }
                let a = self.weight(l, k, light);
                for m in 0..n {
                    for c in 0..3 {
                        out[l * l + m][c] += y[l * l + m] * a[c];
                    }
                }
            }
        }
        out
    }

    /// `a_k = Σ_m Y_l⁻¹[k][m] L_{l,m}` (RGB).
    fn weight(&self, l: usize, k: usize, light: &[[f64; 3]]) -> [f64; 3] {
        let n = 2 * l + 1;
        let mut a = [0.0; 3];
        for m in 0..n {
            let w = self.inverse[l][k * n + m] as f64;
            for c in 0..3 {
                a[c] += w * light[l * l + m][c];
            }
        }
        a
    }
}

/// `d` rounded to f32 and renormalised: the direction the shader text holds.
fn round_unit(d: [f64; 3]) -> [f64; 3] {
    let d = d.map(|c| c as f32 as f64);
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    d.map(|c| c / n)
}
