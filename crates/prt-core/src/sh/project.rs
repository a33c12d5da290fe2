//! Projection onto SH (`c_lm = ∫ f y_lm dω`) from weighted samples, lat-long images and cube
//! maps, and the separable reconstruction of lat-long images.
//!
//! # Quadrature scheme (images)
//!
//! Every texel is **point-sampled at its centre direction and weighted by its exact solid
//! angle**: lat-long `Ω = Δφ (cos θ_top - cos θ_bottom)`, cube `Ω` by the `atan2` corner formula
//! ([`CubeConvention::texel_solid_angle`]). So the constant image 1 projects to `c_00 = √(4π)`
//! to rounding, whatever the resolution. For a smooth image the error is that of the midpoint rule,
//! `O(h²)` in the texel size `h = π/H`: for the clamped cosine, max coefficient error 1.1e-4 at
//! 256x128 and 2.6e-5 at 512x256, about `0.18 h²` (tests).
//! (The alternative, integrating the basis exactly over each texel, would treat the image as
//! piecewise constant; it changes results only at `O(h²)` too and costs more per row.)
//!
//! # Separable lat-long projection
//!
//! A lat-long row is a circle of constant `z'` in the convention's map frame
//! ([`LatLongConvention::map_frame`]) with equispaced columns, so
//! `c_lm = Σ_rows Ω_row P̄_lm(z'_row) [√2] Σ_cols f cos(mφ)` (`sin` for `m < 0`): per row, `2n`
//! Fourier sums over the `W` columns (a table of `cos mφ_i`, `sin mφ_i` built once with exact
//! integer argument reduction), then the normalised Legendre columns of that row: cost
//! `O(W H n + H n²)` instead of `O(W H n²)`. `ρ = sin θ` of each row comes from the row's angle,
//! never from `√(1-z²)`.
//!
//! The coefficients come out in the map frame and are taken to the asset frame exactly:
//! `RenderManZUp` is the identity, `BlenderZUp` a reflection `y -> -y` (sign of `m < 0`), and
//! `OpenExrYUp` (pole on asset +y) is re-projected on a Gauss-Legendre product grid, exact for
//! band-limited functions, cost `O(n⁴)` (negligible next to the image for the usual `n <= 33`;
//! a dedicated SH rotation would make it `O(n³)`).
//!
//! # Precision and determinism
//!
//! Everything accumulates in f64 (f32 input widened). Against a compensated-summation oracle the
//! error stays below the recursive-summation bound `(W+H) ε Σ|terms|` (measured 4e-15 to 1e-14 of
//! `Σ|terms|` with a 1e9 sun in a 128x64 sky of ~0.5), so the sky under the sun is recovered to
//! ~1e-9 absolute, where f32 accumulation would leave ~1e-2. Cube maps and samples sum in blocks
//! of 256 points per chunk.
//! Work is split into pieces that depend only on the input sizes, never on the thread count, and
//! partial sums are combined in a fixed order: results are bit-identical for any rayon pool.
//!
//! # Errors
//!
//! `bands == 0`, zero sizes, buffer lengths that do not match, and non-finite inputs
//! ([`ShError::NonFinite`] names the first offending pixel in storage-independent scan order:
//! rows top to bottom, cube faces +X..-Z) are errors; nothing here panics on bad input.

use super::layout::{check_size, CubeConvention, CubeFace, CubeTexel, LatLongConvention};
use super::quadrature::ProductGrid;
use super::{bands_of_len, eval::normalize, index, Evaluator64, ShError};
use rayon::prelude::*;
use std::f64::consts::{PI, SQRT_2};

/// Binary exponent of the scale carried by very small sectoral values (as in `eval.rs`, after
/// Holmes & Featherstone 2002): `P̄_mm ~ ρ^m` underflows at high `m` near the poles long before
/// the column has grown back into range.
const RESCALE_EXP: i32 = 480;

/// Triangular index `l(l+1)/2 + m` (`0 <= m <= l`) of [`normalized_legendre`]'s output.
pub const fn tri_index(l: usize, m: usize) -> usize {
    l * (l + 1) / 2 + m
}

/// The orthonormalised associated Legendre functions `P̄_lm(cos θ)`, `0 <= m <= l < bands`, at
/// index [`tri_index`]`(l, m)`: the basis without its azimuth, including the Condon-Shortley
/// `(-1)^m`, so that `y_l0 = P̄_l0`, `y_lm = √2 P̄_lm cos mφ`, `y_l,-m = √2 P̄_lm sin mφ`.
///
/// Pass `sin θ >= 0` computed from geometry (for example the angle of an image row), not as
/// `√(1 - cos² θ)`, which loses all relative precision near the poles. The pair need not be
/// normalised exactly; it is used as given. Same recurrence as [`Evaluator64`].
pub fn normalized_legendre(
    bands: usize,
    cos_theta: f64,
    sin_theta: f64,
) -> Result<Vec<f64>, ShError> {
    if bands == 0 {
        return Err(ShError::BadBands(0));
    }
    if !(cos_theta.is_finite() && sin_theta.is_finite() && sin_theta >= 0.0) {
        return Err(ShError::Invalid(format!(
            "normalized_legendre: need finite cos θ and sin θ >= 0, got ({cos_theta}, {sin_theta})"
        )));
    }
    let table = LegendreTable::new(bands);
    let mut out = vec![0.0; tri_index(bands, 0)];
    for m in 0..bands {
        table.column(m, cos_theta, sin_theta, |l, p| out[tri_index(l, m)] = p);
    }
    Ok(out)
}

/// Recurrence coefficients of the normalised associated Legendre functions for `n` bands.
struct LegendreTable {
    n: usize,
    /// `-√(1+1/(2m))`, index m (entry 0 unused).
    pmm: Vec<f64>,
    /// `√(2m+3)`, index m.
    pm1: Vec<f64>,
    /// `(a_lm, a_lm b_lm)` for l = m+2..n-1, column m starting at `start[m]`.
    ab: Vec<(f64, f64)>,
    start: Vec<usize>,
}

impl LegendreTable {
    fn new(n: usize) -> Self {
        let mut pmm = vec![0.0; n];
        let mut pm1 = vec![0.0; n];
        let mut ab = Vec::new();
        let mut start = vec![0; n];
        for m in 0..n {
            if m > 0 {
                pmm[m] = -(1.0 + 0.5 / m as f64).sqrt();
            }
            pm1[m] = (2.0 * m as f64 + 3.0).sqrt();
            start[m] = ab.len();
            for l in (m + 2)..n {
                let (lf, mf) = (l as f64, m as f64);
                let a = ((4.0 * lf * lf - 1.0) / ((lf - mf) * (lf + mf))).sqrt();
                let l1 = lf - 1.0;
                let b = (((l1 - mf) * (l1 + mf)) / (4.0 * l1 * l1 - 1.0)).sqrt();
                ab.push((a, a * b));
            }
        }
        LegendreTable {
            n,
            pmm,
            pm1,
            ab,
            start,
        }
    }

    /// Calls `f(l, P̄_lm(z))` for `l = m..n-1`. The sectoral start `P̄_mm = P̄_00 Π (-√(1+1/2k)) ρ`
    /// is built here (O(m), the same order as the column itself), carried with a power-of-two
    /// scale while it is below `2^-480`, and unscaled once the column has grown back.
    #[inline]
    fn column(&self, m: usize, z: f64, rho: f64, mut f: impl FnMut(usize, f64)) {
        let tiny = 2f64.powi(-RESCALE_EXP);
        let big = 2f64.powi(RESCALE_EXP);
        let unscale = |p: f64, k: i32| (0..k).fold(p, |p, _| p * tiny);
        let mut p = 0.5 / PI.sqrt();
        let mut k = 0;
        for i in 1..=m {
            p *= self.pmm[i] * rho;
            if p.abs() < tiny && p != 0.0 {
                p *= big;
                k += 1;
            }
        }
        f(m, unscale(p, k));
        if m + 1 >= self.n {
            return;
        }
        let mut p2 = p;
        let mut p1 = self.pm1[m] * z * p;
        f(m + 1, unscale(p1, k));
        let ab = &self.ab[self.start[m]..];
        for (l, &(a, b)) in ((m + 2)..self.n).zip(ab) {
            let mut p0 = a * z * p1 - b * p2;
            if k > 0 && p0.abs() >= 1.0 {
                p0 *= tiny;
                p1 *= tiny;
                k -= 1;
            }
            f(l, unscale(p0, k));
            p2 = p1;
            p1 = p0;
        }
    }
}

/// An iso-latitude grid: rows of constant `z` with `width` equispaced columns at
/// `φ_i = π(2i+1-W)/W` (a lat-long image in its map frame, or a [`ProductGrid`]), and the
/// quadrature weight of each point of a row.
struct Rows {
    width: usize,
    z: Vec<f64>,
    rho: Vec<f64>,
    weight: Vec<f64>,
}

impl Rows {
    fn latlong(width: usize, height: usize) -> Rows {
        let (z, rho): (Vec<f64>, Vec<f64>) = (0..height)
            .map(|j| {
                let (s, c) = (PI * (j as f64 + 0.5) / height as f64).sin_cos();
                (c, s)
            })
            .unzip();
        let weight = (0..height)
            .map(|j| LatLongConvention::texel_solid_angle(width, height, j))
            .collect();
        Rows {
            width,
            z,
            rho,
            weight,
        }
    }

    fn product_grid(g: &ProductGrid) -> Rows {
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
struct NonFiniteAt {
    col: usize,
    row: usize,
    channel: usize,
    value: f64,
}

/// Separable projection of the values `value(row, col)` on `rows`, coefficients in the rows' own
/// frame.
fn project_rows(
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
    let table = LegendreTable::new(n);
    let cols: Vec<Vec<([f64; 3], [f64; 3])>> = (0..n)
        .into_par_iter()
        .map(|m| {
            let mut out = vec![([0.0; 3], [0.0; 3]); n - m];
            for (j, fj) in f.iter().enumerate() {
                let (c, s) = (fj[m], fj[n + m]);
                table.column(m, rows.z[j], rows.rho[j], |l, p| {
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
fn reconstruct_rows(coeffs: &[[f64; 3]], bands: usize, rows: &Rows) -> Vec<[f64; 3]> {
    let n = bands;
    let w = rows.width;
    let trig = trig_table(w, n);
    let table = LegendreTable::new(n);
    let per_row: Vec<Vec<[f64; 3]>> = (0..rows.z.len())
        .into_par_iter()
        .map(|j| {
            // G_m = Σ_l c_lm P̄_lm(z_j) (√2 folded in for m > 0), cos part then sin part.
            let mut g = vec![[0.0f64; 3]; 2 * n];
            for m in 0..n {
                let scale = if m == 0 { 1.0 } else { SQRT_2 };
                table.column(m, rows.z[j], rows.rho[j], |l, p| {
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

fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[c][r]))
}

/// Coefficients of `g(d) = f(M d)` for an orthogonal `M` (proper or not), where `f` has
/// coefficients `coeffs`: `g` has the same band limit, so projecting it on the product grid is
/// exact to rounding. Cost `O(n⁴)`.
fn compose_with_orthogonal(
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

/// Map-frame coefficients of a lat-long projection to the asset frame.
fn map_to_asset(
    conv: LatLongConvention,
    c: Vec<[f64; 3]>,
    bands: usize,
) -> Result<Vec<[f64; 3]>, ShError> {
    match conv {
        LatLongConvention::RenderManZUp => Ok(c),
        LatLongConvention::BlenderZUp => Ok(flip_y(c, bands)),
        // f_asset(d) = f_map(M d).
        LatLongConvention::OpenExrYUp => compose_with_orthogonal(&c, bands, &conv.map_frame()),
    }
}

/// Asset-frame coefficients to the map frame of `conv` (inverse of [`map_to_asset`]).
fn asset_to_map(
    conv: LatLongConvention,
    c: Vec<[f64; 3]>,
    bands: usize,
) -> Result<Vec<[f64; 3]>, ShError> {
    match conv {
        LatLongConvention::RenderManZUp => Ok(c),
        LatLongConvention::BlenderZUp => Ok(flip_y(c, bands)),
        // f_map(d') = f_asset(Mᵀ d').
        LatLongConvention::OpenExrYUp => {
            compose_with_orthogonal(&c, bands, &transpose(&conv.map_frame()))
        }
    }
}

/// The reflection `y -> -y`: `sin mφ` terms (`m < 0`) change sign.
fn flip_y(mut c: Vec<[f64; 3]>, bands: usize) -> Vec<[f64; 3]> {
    for l in 1..bands {
        for m in 1..=l as i64 {
            let v = &mut c[index(l, -m)];
            *v = v.map(|x| -x);
        }
    }
    c
}

fn check_bands(bands: usize) -> Result<(), ShError> {
    if bands == 0 {
        Err(ShError::BadBands(0))
    } else {
        Ok(())
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ShError> {
    if expected != got {
        Err(ShError::BadLength {
            what,
            expected,
            got,
        })
    } else {
        Ok(())
    }
}

/// Projects a `width x height` lat-long RGB image (row-major, row 0 on top) in convention `conv`
/// onto `bands` bands: `bands²` RGB coefficients in the asset frame, index `l(l+1)+m`.
///
/// Separable (module docs): `O(W H n + H n²)`, plus `O(n⁴)` for [`LatLongConvention::OpenExrYUp`].
/// Each pixel is sampled at its centre with its exact solid angle.
pub fn project_latlong(
    bands: usize,
    image: &[[f32; 3]],
    width: usize,
    height: usize,
    conv: LatLongConvention,
) -> Result<Vec<[f64; 3]>, ShError> {
    check_bands(bands)?;
    check_size(width, height)?;
    check_len("lat-long image", width * height, image.len())?;
    let rows = Rows::latlong(width, height);
    let c =
        project_rows(bands, &rows, |j, i| image[j * width + i].map(f64::from)).map_err(|e| {
            ShError::NonFinite {
                at: format!(
                    "lat-long pixel (x={}, y={}) channel {}",
                    e.col, e.row, e.channel
                ),
                value: e.value,
            }
        })?;
    map_to_asset(conv, c, bands)
}

/// Evaluates the RGB expansion `coeffs` (`bands²` entries, asset frame) at the centre of every
/// pixel of a `width x height` lat-long image in convention `conv`, row-major, row 0 on top.
///
/// Separable: per row the Legendre sums `Σ_l c_lm P̄_lm`, then the inverse Fourier sum over the
/// columns, `O(H n² + W H n)` (plus `O(n⁴)` for `OpenExrYUp`). Arithmetic in f64, rounded to f32
/// once. Non-finite coefficients are an error.
pub fn reconstruct_latlong(
    coeffs: &[[f64; 3]],
    width: usize,
    height: usize,
    conv: LatLongConvention,
) -> Result<Vec<[f32; 3]>, ShError> {
    let bands = bands_of_len(coeffs.len()).ok_or(ShError::BadLength {
        what: "RGB coefficients (bands² entries)",
        expected: {
            let b = ((coeffs.len() as f64).sqrt().ceil() as usize).max(1);
            b * b
        },
        got: coeffs.len(),
    })?;
    check_size(width, height)?;
    if let Some(k) = coeffs.iter().position(|c| !c.iter().all(|x| x.is_finite())) {
        let ch = coeffs[k].iter().position(|x| !x.is_finite()).unwrap_or(0);
        return Err(ShError::NonFinite {
            at: format!("coefficient {k} channel {ch}"),
            value: coeffs[k][ch],
        });
    }
    let c = asset_to_map(conv, coeffs.to_vec(), bands)?;
    let rows = Rows::latlong(width, height);
    Ok(reconstruct_rows(&c, bands, &rows)
        .into_iter()
        .map(|v| v.map(|x| x as f32))
        .collect())
}

/// Running sums `Σ w v_ch y_q` of a brute-force projection, channel-major so the inner loop is
/// a contiguous multiply-add over the basis. Points are summed in blocks of 256 before being
/// added to the total, which keeps the rounding of long sums near `ε √(count)`.
struct Accumulator<'a, const C: usize> {
    ev: &'a Evaluator64,
    nc: usize,
    y: Vec<f64>,
    block: Vec<f64>,
    total: Vec<f64>,
    pending: usize,
}

impl<'a, const C: usize> Accumulator<'a, C> {
    fn new(ev: &'a Evaluator64) -> Self {
        let nc = ev.len();
        Accumulator {
            ev,
            nc,
            y: vec![0.0; nc],
            block: vec![0.0; C * nc],
            total: vec![0.0; C * nc],
            pending: 0,
        }
    }

    /// Adds the point: `d` unit, weight `w`, value `v`.
    #[inline]
    fn add(&mut self, d: [f64; 3], w: f64, v: [f64; C]) {
        self.ev.eval_unit_unchecked(d, &mut self.y);
        for (ch, b) in self.block.chunks_exact_mut(self.nc).enumerate() {
            let s = w * v[ch];
            for (b, y) in b.iter_mut().zip(&self.y) {
                *b += y * s;
            }
        }
        self.pending += 1;
        if self.pending == 256 {
            self.flush();
        }
    }

    fn flush(&mut self) {
        for (t, b) in self.total.iter_mut().zip(self.block.iter_mut()) {
            *t += *b;
            *b = 0.0;
        }
        self.pending = 0;
    }

    fn finish(mut self) -> Vec<f64> {
        self.flush();
        self.total
    }
}

/// Brute-force projection over `units` work units (samples, or cube-face rows): chunks of
/// `max(min_chunk, ⌈units/64⌉)` units, a function of the sizes only, are summed in parallel by
/// `visit(range, acc)` and the chunk sums are added in chunk order (deterministic for any pool).
fn project_chunked<const C: usize>(
    bands: usize,
    units: usize,
    min_chunk: usize,
    visit: impl Fn(std::ops::Range<usize>, &mut Accumulator<'_, C>) -> Result<(), ShError> + Sync,
) -> Result<Vec<[f64; C]>, ShError> {
    let ev = Evaluator64::new(bands)?;
    let nc = ev.len();
    let chunk = units.div_ceil(64).max(min_chunk).max(1);
    let parts: Vec<Result<Vec<f64>, ShError>> = (0..units.div_ceil(chunk))
        .into_par_iter()
        .map(|ci| {
            let mut acc = Accumulator::<C>::new(&ev);
            visit(ci * chunk..units.min((ci + 1) * chunk), &mut acc)?;
            Ok(acc.finish())
        })
        .collect();
    let mut out = vec![[0.0f64; C]; nc];
    for p in parts {
        let p = p?;
        for (q, o) in out.iter_mut().enumerate() {
            for ch in 0..C {
                o[ch] += p[ch * nc + q];
            }
        }
    }
    Ok(out)
}

fn sample_point<const C: usize>(
    k: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    value: [f64; C],
) -> Result<([f64; 3], f64, [f64; C]), ShError> {
    let d = normalize(dirs[k]).map_err(|_| ShError::BadDirectionAt {
        index: k,
        dir: dirs[k],
    })?;
    let w = weights[k];
    if !w.is_finite() {
        return Err(ShError::NonFinite {
            at: format!("sample #{k} weight"),
            value: w,
        });
    }
    if let Some(ch) = value.iter().position(|x| !x.is_finite()) {
        return Err(ShError::NonFinite {
            at: format!("sample #{k} value channel {ch}"),
            value: value[ch],
        });
    }
    Ok((d, w, value))
}

/// Projects weighted scalar samples: `c_lm = Σ_k w_k f_k y_lm(d_k)` (`bands²` coefficients).
///
/// Directions need not be unit (they are normalised; zero or non-finite is an error). Use
/// weights `4π/N` for an equal-area set ([`super::quadrature::spherical_fibonacci`]), the
/// [`ProductGrid`] weights for exact band-limited projection, or `1/(N pdf)` for Monte Carlo.
pub fn project_samples(
    bands: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    values: &[f64],
) -> Result<Vec<f64>, ShError> {
    check_bands(bands)?;
    check_len("sample weights", dirs.len(), weights.len())?;
    check_len("sample values", dirs.len(), values.len())?;
    let c = project_chunked::<1>(bands, dirs.len(), 1024, |r, acc| {
        for k in r {
            let (d, w, v) = sample_point(k, dirs, weights, [values[k]])?;
            acc.add(d, w, v);
        }
        Ok(())
    })?;
    Ok(c.into_iter().map(|v| v[0]).collect())
}

/// RGB twin of [`project_samples`].
pub fn project_samples_rgb(
    bands: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    values: &[[f64; 3]],
) -> Result<Vec<[f64; 3]>, ShError> {
    check_bands(bands)?;
    check_len("sample weights", dirs.len(), weights.len())?;
    check_len("sample values", dirs.len(), values.len())?;
    project_chunked::<3>(bands, dirs.len(), 1024, |r, acc| {
        for k in r {
            let (d, w, v) = sample_point(k, dirs, weights, values[k])?;
            acc.add(d, w, v);
        }
        Ok(())
    })
}

/// Projects a cube map with faces of `n x n` texels stored in convention `conv`
/// ([`CubeConvention::index_of_texel`]; buffer length `6n²`) onto `bands` bands, asset frame.
///
/// Each texel is sampled at its centre direction with its exact solid angle. Texels are visited
/// in face, row, column order whatever the storage, so the result does not depend on `conv` for
/// the same cube content. Cost `O(6 n² bands²)`.
pub fn project_cube(
    bands: usize,
    data: &[[f32; 3]],
    n: usize,
    conv: CubeConvention,
) -> Result<Vec<[f64; 3]>, ShError> {
    check_bands(bands)?;
    if n == 0 {
        return Err(ShError::Invalid(
            "cube map face size must be at least 1".into(),
        ));
    }
    check_len("cube map (6 n² texels)", 6 * n * n, data.len())?;
    // Per texel of one face (the same on every face): the unit vector's components
    // (cx, cy, 1)/|.| and the exact solid angle from the (n+1)² corner values.
    let nf = n as f64;
    let coord = |k: usize| 2.0 * k as f64 / nf - 1.0;
    let corner: Vec<f64> = (0..=n)
        .flat_map(|a| (0..=n).map(move |b| super::layout::area(coord(b), coord(a))))
        .collect();
    let at = |a: usize, b: usize| corner[a * (n + 1) + b];
    let face_table: Vec<[f64; 4]> = (0..n * n)
        .map(|k| {
            let (x, y) = (k % n, k / n);
            let cx = 2.0 * (x as f64 + 0.5) / nf - 1.0;
            let cy = 1.0 - 2.0 * (y as f64 + 0.5) / nf;
            let inv = (cx * cx + cy * cy + 1.0).sqrt().recip();
            let om = at(y + 1, x + 1) - at(y + 1, x) - at(y, x + 1) + at(y, x);
            [cx * inv, cy * inv, inv, om]
        })
        .collect();
    // Work units are face rows (face-major, then row); every face row is contiguous in storage.
    project_chunked::<3>(bands, 6 * n, 1, |rows, acc| {
        for r in rows {
            let (face, y) = (CubeFace::ALL[r / n], r % n);
            let base = conv.index_of_texel(n, CubeTexel { face, x: 0, y });
            for x in 0..n {
                let v = data[base + x].map(f64::from);
                if let Some(ch) = v.iter().position(|c| !c.is_finite()) {
                    return Err(ShError::NonFinite {
                        at: format!("cube texel {} (x={x}, y={y}) channel {ch}", face.name()),
                        value: v[ch],
                    });
                }
                let [a, b, c, om] = face_table[y * n + x];
                // The face table with the unit component `c` in place of ±1 (layout module docs).
                let d = match face {
                    CubeFace::PosX => [c, b, -a],
                    CubeFace::NegX => [-c, b, a],
                    CubeFace::PosY => [a, c, -b],
                    CubeFace::NegY => [a, -c, b],
                    CubeFace::PosZ => [a, b, c],
                    CubeFace::NegZ => [-a, b, -c],
                };
                acc.add(d, om, v);
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalized_legendre_matches_evaluator() {
        // At φ = 0 the basis is y_l0 = P̄_l0, y_lm = √2 P̄_lm, y_l,-m = 0. The evaluator reads z
        // through its pole-safe form (eval.rs), so the two differ by rounding only: 1e-14
        // absolute on values of order √((2l+1)/4π) <= 1.4 for l < 12 (a few ulps).
        for &t in &[0.0f64, 1e-7, 0.3, 1.2, PI / 2.0, 2.5, PI - 1e-9, PI] {
            let (s, c) = t.sin_cos();
            let p = normalized_legendre(12, c, s).unwrap();
            let y = crate::sh::eval_basis_f64(12, [s, 0.0, c]);
            for l in 0..12 {
                assert!((p[tri_index(l, 0)] - y[index(l, 0)]).abs() < 1e-14);
                for m in 1..=l {
                    assert!((SQRT_2 * p[tri_index(l, m)] - y[index(l, m as i64)]).abs() < 1e-14);
                }
            }
        }
        // High bands near a pole exercise the sectoral rescaling: l < 1200, 1e-4 rad from +z.
        // Compared on the band scale √((2l+1)/4π).
        let t = 1e-4f64;
        let (s, c) = t.sin_cos();
        let n = 1200;
        let p = normalized_legendre(n, c, s).unwrap();
        let y = crate::sh::eval_basis_f64(n, [s, 0.0, c]);
        let mut nonzero_high = 0;
        for l in 0..n {
            let scale = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
            for m in 0..=l {
                let e = if m == 0 {
                    y[index(l, 0)]
                } else {
                    y[index(l, m as i64)] / SQRT_2
                };
                // Near a pole one ulp of z moves P̄_l by ~l²/2 ulps (input conditioning), and the
                // evaluator reads (ρ, z) through its compensated radial projection while this
                // recurrence takes them as given: tolerance 1e-13 + 4e-17 l² (measured 2.2e-11
                // at l = 1199).
                let tol = 1e-13 + 4e-17 * (l * l) as f64;
                assert!((p[tri_index(l, m)] - e).abs() <= tol * scale, "l={l} m={m}");
                if m > 100 && p[tri_index(l, m)] != 0.0 {
                    nonzero_high += 1;
                }
            }
        }
        // Without rescaling every m > ~80 would underflow to exactly 0 at this ρ.
        assert!(nonzero_high > 0);
        assert!(normalized_legendre(0, 1.0, 0.0).is_err());
        assert!(normalized_legendre(3, f64::NAN, 0.0).is_err());
        assert!(normalized_legendre(3, 0.0, -1.0).is_err());
    }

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

    #[test]
    fn frame_change_is_exact() {
        // The Blender reflection through the quadrature path equals the exact sign flip, and a
        // round trip through the y-up frame returns the input. 1e-14 on O(1) coefficients.
        let bands = 7;
        let c: Vec<[f64; 3]> = (0..bands * bands)
            .map(|k| [0, 1, 2].map(|ch| ((k * 7 + ch * 3) % 11) as f64 / 11.0 - 0.5))
            .collect();
        let m = LatLongConvention::BlenderZUp.map_frame();
        let q = compose_with_orthogonal(&c, bands, &m).unwrap();
        let f = flip_y(c.clone(), bands);
        let y = asset_to_map(LatLongConvention::OpenExrYUp, c.clone(), bands).unwrap();
        let back = map_to_asset(LatLongConvention::OpenExrYUp, y, bands).unwrap();
        for k in 0..bands * bands {
            for ch in 0..3 {
                assert!((q[k][ch] - f[k][ch]).abs() < 1e-14);
                assert!((back[k][ch] - c[k][ch]).abs() < 1e-14);
            }
        }
    }
}
