//! Separable projection and reconstruction on iso-latitude grids, and exact changes of frame.
//!
//! An iso-latitude grid ([`Rows`]) has rows of constant `z` with `W` equispaced columns at
//! `φ_i = π(2i+1-W)/W`: a lat-long image in its map frame
//! ([`crate::envmap::LatLongConvention::map_frame`]) or a [`ProductGrid`]. On such a grid
//! `c_lm = Σ_rows Ω_row P̄_lm(z_row) [√2] Σ_cols f cos(mφ)` (`sin` for `m < 0`): per row, `2n`
//! Fourier sums over the `W` columns (a table of `cos mφ_i`, `sin mφ_i` built once with exact
//! integer argument reduction), then the normalised Legendre columns of that row
//! ([`super::assoc_legendre`]): cost `O(W H n + H n²)` instead of `O(W H n²)`. `ρ = sin θ` of
//! each row comes from the row's angle, never from `√(1-z²)`. Reconstruction runs the same two
//! stages backwards.
//!
//! A change of frame by an orthogonal matrix (proper or not) keeps the band limit, so
//! [`compose_with_orthogonal`] re-projects on a Gauss-Legendre product grid, exact for
//! band-limited functions, at cost `O(n⁴)` (negligible next to an image for the usual
//! `n <= 33`); the reflection `y -> -y` is the exact sign flip of the `m < 0` terms
//! ([`flip_y`]).
//!
//! # Precision and determinism
//!
//! Everything accumulates in f64. Against a compensated-summation oracle the error stays below
//! the recursive-summation bound `(W+H) ε Σ|terms|` (measured 4e-15 to 1e-14 of `Σ|terms|` with a
//! 1e9 sun in a 128x64 sky of ~0.5), so the sky under the sun is recovered to ~1e-9 absolute,
//! where f32 accumulation would leave ~1e-2. Work is split into rows (stage 1) and columns `m`
//! (stage 2), whatever the thread count, and partial sums are combined in a fixed order: results
//! are bit-identical for any rayon pool.

use super::assoc_legendre::LegendreTable;
use super::quadrature::ProductGrid;
use super::{index, Evaluator64, ShError};
use rayon::prelude::*;
use std::f64::consts::{PI, SQRT_2};

/// An iso-latitude grid: rows of constant `z` with `width` equispaced columns at
/// `φ_i = π(2i+1-W)/W` (a lat-long image in its map frame, or a [`ProductGrid`]), and the
/// quadrature weight of each point of a row.
pub(crate) struct Rows {
    pub(crate) width: usize,
    pub(crate) z: Vec<f64>,
    pub(crate) rho: Vec<f64>,
    pub(crate) weight: Vec<f64>,
}

impl Rows {
    pub(crate) fn product_grid(g: &ProductGrid) -> Rows {
        let dphi = 2.0 * PI / g.n_phi as f64;
        Rows {
            width: g.n_phi,
            z: g.rows.x.clone(),
            rho: g.rows.sin_theta.clone(),
            weight: g.rows.w.iter().map(|w| w * dphi).collect(),
        }
    }
}

/// `(cos mφ_i, sin mφ_i)` for `m < bands`, column-major (`bands` entries per column `i`).
/// `mφ_i = π m(2i+1-W)/W` is reduced modulo `2π` in integers, so the table is accurate to an ulp
/// for any `m` and `W`.
fn trig_table(width: usize, bands: usize) -> Vec<(f64, f64)> {
    let w2 = 2 * width as i128;
    let mut t = Vec::with_capacity(width * bands);
    for i in 0..width {
        let k = 2 * i as i128 + 1 - width as i128;
        for m in 0..bands {
            let r = (m as i128 * k).rem_euclid(w2);
            let (s, c) = (PI * r as f64 / width as f64).sin_cos();
            t.push((c, s));
        }
    }
    t
}

/// Where projection met a non-finite value: point `(column, row)` and channel.
pub(crate) struct NonFiniteAt {
    pub(crate) col: usize,
    pub(crate) row: usize,
    pub(crate) channel: usize,
    pub(crate) value: f64,
}

/// Separable projection of the values `value(row, col)` on `rows`, coefficients in the rows' own
/// frame.
pub(crate) fn project_rows(
    bands: usize,
    rows: &Rows,
    value: impl Fn(usize, usize) -> [f64; 3] + Sync,
) -> Result<Vec<[f64; 3]>, NonFiniteAt> {
    let n = bands;
    let w = rows.width;
    let trig = trig_table(w, n);
    // Stage 1, parallel over rows: weighted Fourier sums, [cos m] for m < n then [sin m].
    let fourier: Vec<Result<Vec<[f64; 3]>, NonFiniteAt>> = (0..rows.z.len())
        .into_par_iter()
        .map(|j| {
            let mut acc = vec![[0.0f64; 3]; 2 * n];
            let (cs, sn) = acc.split_at_mut(n);
            for i in 0..w {
                let v = value(j, i);
                if let Some(ch) = v.iter().position(|c| !c.is_finite()) {
                    return Err(NonFiniteAt {
                        col: i,
                        row: j,
                        channel: ch,
                        value: v[ch],
                    });
                }
                let t = &trig[i * n..(i + 1) * n];
                for ((&(c, s), a), b) in t.iter().zip(cs.iter_mut()).zip(sn.iter_mut()) {
                    for ch in 0..3 {
                        a[ch] += v[ch] * c;
                        b[ch] += v[ch] * s;
                    }
                }
            }
            let wt = rows.weight[j];
            for a in acc.iter_mut() {
                *a = a.map(|x| x * wt);
            }
            Ok(acc)
        })
        .collect();
    let mut f = Vec::with_capacity(fourier.len());
    for r in fourier {
        f.push(r?);
    }
    // Stage 2, parallel over m: Legendre columns, rows summed in order.
    let table = LegendreTable::<f64>::new(n);
    let cols: Vec<Vec<([f64; 3], [f64; 3])>> = (0..n)
        .into_par_iter()
        .map(|m| {
            let mut out = vec![([0.0; 3], [0.0; 3]); n - m];
            for (j, fj) in f.iter().enumerate() {
                let (c, s) = (fj[m], fj[n + m]);
                table.column_at(m, rows.z[j], rows.rho[j], |l, p| {
                    let o = &mut out[l - m];
                    for ch in 0..3 {
                        o.0[ch] += p * c[ch];
                        o.1[ch] += p * s[ch];
                    }
                });
            }
            out
        })
        .collect();
    let mut coeffs = vec![[0.0; 3]; n * n];
    for (m, col) in cols.iter().enumerate() {
        for (k, (c, s)) in col.iter().enumerate() {
            let l = m + k;
            if m == 0 {
                coeffs[index(l, 0)] = *c;
            } else {
                coeffs[index(l, m as i64)] = c.map(|x| x * SQRT_2);
                coeffs[index(l, -(m as i64))] = s.map(|x| x * SQRT_2);
            }
        }
    }
    Ok(coeffs)
}

/// Separable evaluation of an expansion (in the rows' frame) at every point of `rows`,
/// row-major.
pub(crate) fn reconstruct_rows(coeffs: &[[f64; 3]], bands: usize, rows: &Rows) -> Vec<[f64; 3]> {
    let n = bands;
    let w = rows.width;
    let trig = trig_table(w, n);
    let table = LegendreTable::<f64>::new(n);
    let per_row: Vec<Vec<[f64; 3]>> = (0..rows.z.len())
        .into_par_iter()
        .map(|j| {
            // G_m = Σ_l c_lm P̄_lm(z_j) (√2 folded in for m > 0), cos part then sin part.
            let mut g = vec![[0.0f64; 3]; 2 * n];
            for m in 0..n {
                let scale = if m == 0 { 1.0 } else { SQRT_2 };
                table.column_at(m, rows.z[j], rows.rho[j], |l, p| {
                    let c = coeffs[index(l, m as i64)];
                    let s = if m == 0 {
                        [0.0; 3]
                    } else {
                        coeffs[index(l, -(m as i64))]
                    };
                    for ch in 0..3 {
                        g[m][ch] += scale * p * c[ch];
                        g[n + m][ch] += scale * p * s[ch];
                    }
                });
            }
            (0..w)
                .map(|i| {
                    let t = &trig[i * n..(i + 1) * n];
                    let mut v = [0.0; 3];
                    for (m, &(c, s)) in t.iter().enumerate() {
                        for ch in 0..3 {
                            v[ch] += g[m][ch] * c + g[n + m][ch] * s;
                        }
                    }
                    v
                })
                .collect()
        })
        .collect();
    per_row.concat()
}

#[inline]
fn mat_mul(m: &[[f64; 3]; 3], d: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * d[0] + m[r][1] * d[1] + m[r][2] * d[2])
}

pub(crate) fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[c][r]))
}

/// Coefficients of `g(d) = f(M d)` for an orthogonal `M` (proper or not), where `f` has
/// coefficients `coeffs`: `g` has the same band limit, so projecting it on the product grid is
/// exact to rounding. Cost `O(n⁴)`.
pub(crate) fn compose_with_orthogonal(
    coeffs: &[[f64; 3]],
    bands: usize,
    m: &[[f64; 3]; 3],
) -> Result<Vec<[f64; 3]>, ShError> {
    let grid = ProductGrid::for_bands(bands)?;
    let ev = Evaluator64::new(bands)?;
    let nphi = grid.n_phi;
    let vals: Vec<[f64; 3]> = (0..grid.len())
        .into_par_iter()
        .map_init(
            || vec![0.0; bands * bands],
            |y, k| {
                let (d, _) = grid.point(k / nphi, k % nphi);
                ev.eval_unit_unchecked(mat_mul(m, d), y);
                let mut v = [0.0; 3];
                for (yq, c) in y.iter().zip(coeffs) {
                    for ch in 0..3 {
                        v[ch] += yq * c[ch];
                    }
                }
                v
            },
        )
        .collect();
    let rows = Rows::product_grid(&grid);
    // Finite coefficients give finite values unless they are near f64's overflow threshold.
    project_rows(bands, &rows, |j, i| vals[j * nphi + i]).map_err(|e| ShError::NonFinite {
        at: format!(
            "change of frame: expansion value at grid point ({}, {})",
            e.col, e.row
        ),
        value: e.value,
    })
}

/// The reflection `y -> -y`: `sin mφ` terms (`m < 0`) change sign.
pub(crate) fn flip_y(mut c: Vec<[f64; 3]>, bands: usize) -> Vec<[f64; 3]> {
    for l in 1..bands {
        for m in 1..=l as i64 {
            let v = &mut c[index(l, -m)];
            *v = v.map(|x| -x);
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trig_table_is_accurate() {
        // Oracle: cos/sin of m φ in f64, whose argument (|mφ| up to 40π) is itself rounded by
        // ~1.4e-14: tolerance 4e-14. The table's own error is an ulp (argument reduced exactly).
        let (w, n) = (1024, 40);
        let t = trig_table(w, n);
        for i in [0, 1, 511, 512, 1023] {
            let phi = PI * (2.0 * i as f64 + 1.0 - w as f64) / w as f64;
            for m in 0..n {
                let (c, s) = t[i * n + m];
                assert!((c - (m as f64 * phi).cos()).abs() < 4e-14, "i={i} m={m}");
                assert!((s - (m as f64 * phi).sin()).abs() < 4e-14, "i={i} m={m}");
                assert!((c * c + s * s - 1.0).abs() < 3e-16);
            }
        }
        // Exact reduction: W = 4, column 0 (φ = -3π/4), m = 2: 2φ = -3π/2 ≡ π/2, sin exactly 1.
        let (c, s) = trig_table(4, 3)[2];
        assert_eq!(s, 1.0);
        assert!(c.abs() < 1e-16);
    }
}
