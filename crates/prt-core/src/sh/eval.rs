//! Evaluation of all `n²` real SH basis functions at a direction.
//!
//! Normalised recurrence from Cartesian coordinates: no factorials, no `acos`/`atan2`
//! (Green 2003, "Spherical Harmonic Lighting: The Gritty Details", eq. for P_l^m, here with the
//! orthonormalised coefficients so that nothing overflows):
//!
//! - `ρ = √(x²+y²) = sin θ`, computed from `x` and `y`, never as `√(1-z²)` (which loses all
//!   precision near the poles).
//! - `P̄_00 = 1/√(4π)`, `P̄_mm = -√(1+1/(2m)) ρ P̄_{m-1,m-1}`, `P̄_{m+1,m} = √(2m+3) z P̄_mm`,
//!   `P̄_lm = a_lm (z P̄_{l-1,m} - b_lm P̄_{l-2,m})` with `a = √((4l²-1)/(l²-m²))`,
//!   `b = √(((l-1)²-m²)/(4(l-1)²-1))`.
//! - Azimuth `c_m + i s_m = ((x+iy)/ρ)^m` by complex multiplication, `(1, 0)` at the poles, where
//!   every `m ≠ 0` value is exactly zero through `P̄_mm` (ρ is kept inside `P̄_mm`: moving `ρ^m`
//!   into the azimuth overflows at high `l` near the poles).
//!
//! Very high bands: `P̄_mm ~ ρ^m` falls below the smallest normal float (at `l ≈ 2000` in f64 the
//! columns `m ≈ l/e` start near `1e-319`, yet grow to O(1) by `l = n-1`). Following Holmes &
//! Featherstone (2002, J. Geodesy 76), the sectoral values are carried with a separate power-of-two
//! scale and unscaled once the column has grown back into range, so those columns keep full
//! relative precision instead of starting from subnormals.

use super::{Real, ShError};
use rayon::prelude::*;

/// Precomputed recurrence coefficients for a band count: evaluate many directions with one table.
///
/// `Evaluator32` and `Evaluator64` are the f32/f64 twins. The coefficients are computed in f64 and
/// rounded once, so the f32 evaluator only sees the rounding of its own arithmetic.
#[derive(Debug, Clone)]
pub struct Evaluator<T: Real> {
    bands: usize,
    /// `-√(1+1/(2m))` for m = 1..n-1 (index m).
    pmm: Vec<T>,
    /// `√(2m+3)` for m = 0..n-2.
    pm1: Vec<T>,
    /// `(a_lm, a_lm b_lm)` for each column m, l = m+2..n-1, in evaluation order.
    ab: Vec<(T, T)>,
}

/// f32 evaluator.
pub type Evaluator32 = Evaluator<f32>;
/// f64 evaluator.
pub type Evaluator64 = Evaluator<f64>;

impl<T: Real> Evaluator<T> {
    /// Builds the tables for `bands` bands (`l = 0..bands-1`). `bands == 0` is an error.
    pub fn new(bands: usize) -> Result<Self, ShError> {
        if bands == 0 {
            return Err(ShError::BadBands(0));
        }
        let n = bands;
        let mut pmm = vec![T::zero(); n];
        let mut pm1 = vec![T::zero(); n];
        let mut ab = Vec::with_capacity(n * n / 2);
        for m in 0..n {
            if m > 0 {
                pmm[m] = T::c(-(1.0 + 0.5 / m as f64).sqrt());
            }
            pm1[m] = T::c((2.0 * m as f64 + 3.0).sqrt());
            for l in (m + 2)..n {
                let (lf, mf) = (l as f64, m as f64);
                let a = ((4.0 * lf * lf - 1.0) / ((lf - mf) * (lf + mf))).sqrt();
                let l1 = lf - 1.0;
                let b = (((l1 - mf) * (l1 + mf)) / (4.0 * l1 * l1 - 1.0)).sqrt();
                ab.push((T::c(a), T::c(a * b)));
            }
        }
        Ok(Evaluator { bands, pmm, pm1, ab })
    }

    /// The band count this evaluator was built for.
    pub fn bands(&self) -> usize {
        self.bands
    }

    /// Number of coefficients, `bands²`.
    pub fn len(&self) -> usize {
        self.bands * self.bands
    }

    /// Always false: an evaluator has at least one band.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Evaluates every basis function at `dir` (any non-zero finite length; it is normalised)
    /// into `out` (length `bands²`, index `l(l+1)+m`).
    pub fn eval(&self, dir: [T; 3], out: &mut [T]) -> Result<(), ShError> {
        self.check_out(out.len(), 1)?;
        let d = normalize(dir)?;
        self.eval_unit_unchecked(d, out);
        Ok(())
    }

    /// As [`Evaluator::eval`] for a direction the caller guarantees is unit length and finite
    /// (the bake's hot path). A non-unit input gives the basis scaled by powers of its length,
    /// never undefined behaviour. Panics if `out` is shorter than `bands²`.
    #[inline]
    pub fn eval_unit_unchecked(&self, d: [T; 3], out: &mut [T]) {
        let n = self.bands;
        let out = &mut out[..n * n];
        let [x, y, z] = d;
        let rho = rho_of(x, y);
        let sqrt2 = T::SQRT_2();
        let p00 = T::c(0.5 / std::f64::consts::PI.sqrt());

        // m = 0 column: the zonal terms.
        let mut ab = self.ab.iter();
        column(out, n, 0, p00, z, self.pm1[0], &mut ab, 0, None);
        if n == 1 {
            return;
        }
        if rho == T::zero() {
            // On the poles every m != 0 value is exactly zero.
            for l in 1..n {
                let base = l * (l + 1);
                for m in 1..=l {
                    out[base + m] = T::zero();
                    out[base - m] = T::zero();
                }
            }
            return;
        }
        let (u, v) = (x / rho, y / rho);
        let (mut c, mut s) = (T::one(), T::zero());
        let mut pmm = p00;
        // `pmm` carries the true value times 2^(RESCALE_EXP * k).
        let mut k: i32 = 0;
        let big = T::c(2f64.powi(T::RESCALE_EXP));
        let tiny = T::c(2f64.powi(-T::RESCALE_EXP));
        for m in 1..n {
            let (c2, s2) = (u * c - v * s, v * c + u * s);
            c = c2;
            s = s2;
            pmm = self.pmm[m] * rho * pmm;
            if pmm.abs() < tiny && pmm != T::zero() {
                pmm = pmm * big;
                k += 1;
            }
            let pm1 = if m + 1 < n { self.pm1[m] } else { T::zero() };
            column(out, n, m, pmm, z, pm1, &mut ab, k, Some((sqrt2 * c, sqrt2 * s)));
        }
    }

    /// Evaluates a batch of directions (each normalised) into `out`, `bands²` values per
    /// direction, direction-major. Parallel over directions (rayon) for large batches; the result
    /// does not depend on the thread count.
    pub fn eval_batch(&self, dirs: &[[T; 3]], out: &mut [T]) -> Result<(), ShError> {
        let nc = self.len();
        self.check_out(out.len(), dirs.len())?;
        const CHUNK: usize = 512;
        let work = |(ci, (ds, os)): (usize, (&[[T; 3]], &mut [T]))| -> Result<(), ShError> {
            for (j, (d, o)) in ds.iter().zip(os.chunks_exact_mut(nc)).enumerate() {
                let u = normalize(*d).map_err(|_| ShError::BadDirectionAt {
                    index: ci * CHUNK + j,
                    dir: [d[0].f64(), d[1].f64(), d[2].f64()],
                })?;
                self.eval_unit_unchecked(u, o);
            }
            Ok(())
        };
        if dirs.len() <= 2 * CHUNK {
            return work((0, (dirs, out)));
        }
        dirs.par_chunks(CHUNK)
            .zip(out.par_chunks_mut(CHUNK * nc))
            .enumerate()
            .try_for_each(work)
    }

    fn check_out(&self, got: usize, count: usize) -> Result<(), ShError> {
        let expected = self.len() * count;
        if got != expected {
            return Err(ShError::BadLength { what: "SH output buffer", expected, got });
        }
        Ok(())
    }
}

/// One column `m` of the recurrence, `l = m..n-1`. `pmm` is the (possibly scaled by
/// `2^(RESCALE_EXP k)`) sectoral value; `cs = (√2 c_m, √2 s_m)` for `m > 0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn column<'a, T: Real>(
    out: &mut [T],
    n: usize,
    m: usize,
    pmm: T,
    z: T,
    pm1_coeff: T,
    ab: &mut std::slice::Iter<'a, (T, T)>,
    mut k: i32,
    cs: Option<(T, T)>,
) {
    let tiny = T::c(2f64.powi(-T::RESCALE_EXP));
    let unscale = |p: T, k: i32| -> T {
        let mut p = p;
        for _ in 0..k {
            p = p * tiny;
        }
        p
    };
    let mut store = |l: usize, p: T| {
        let base = l * (l + 1);
        match cs {
            None => out[base] = p,
            Some((c, s)) => {
                out[base + m] = p * c;
                out[base - m] = p * s;
            }
        }
    };
    store(m, unscale(pmm, k));
    if m + 1 >= n {
        return;
    }
    let mut p2 = pmm;
    let mut p1 = pm1_coeff * z * pmm;
    store(m + 1, unscale(p1, k));
    for l in (m + 2)..n {
        let &(a, ab_) = ab.next().expect("recurrence table matches band count");
        let mut p = a * z * p1 - ab_ * p2;
        if k > 0 && p.abs() >= T::one() {
            // The column has grown back into range: drop one scale level.
            p = p * tiny;
            p1 = p1 * tiny;
            k -= 1;
        }
        store(l, unscale(p, k));
        p2 = p1;
        p1 = p;
    }
}

/// `√(x²+y²)` without underflow for tiny components (a fast path for ordinary values).
#[inline(always)]
fn rho_of<T: Real>(x: T, y: T) -> T {
    let r2 = x * x + y * y;
    if r2 >= T::c(1e-30) || r2 == T::zero() && x == T::zero() && y == T::zero() {
        r2.sqrt()
    } else {
        x.hypot(y)
    }
}

/// Normalises a direction; zero or non-finite input is an error. Scales by the largest component
/// first so that huge (1e300) or tiny (1e-310) but finite vectors normalise correctly.
#[inline]
pub(crate) fn normalize<T: Real>(d: [T; 3]) -> Result<[T; 3], ShError> {
    let [x, y, z] = d;
    let bad = || ShError::BadDirection([x.f64(), y.f64(), z.f64()]);
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(bad());
    }
    let n2 = x * x + y * y + z * z;
    if n2 > T::c(1e-30) && n2 < T::c(1e30) {
        let inv = n2.sqrt().recip();
        return Ok([x * inv, y * inv, z * inv]);
    }
    let s = x.abs().max(y.abs()).max(z.abs());
    if s == T::zero() {
        return Err(bad());
    }
    let (x, y, z) = (x / s, y / s, z / s);
    let inv = (x * x + y * y + z * z).sqrt().recip();
    Ok([x * inv, y * inv, z * inv])
}

/// All `bands²` basis values at `dir` in f64, index `l(l+1)+m`. A stable entry point other
/// tools call.
///
/// # Panics
/// If `bands == 0` or `dir` is zero or not finite: use [`try_eval_basis_f64`] to get an error.
pub fn eval_basis_f64(bands: usize, dir: [f64; 3]) -> Vec<f64> {
    try_eval_basis_f64(bands, dir).unwrap_or_else(|e| panic!("eval_basis_f64: {e}"))
}

/// Fallible twin of [`eval_basis_f64`].
pub fn try_eval_basis_f64(bands: usize, dir: [f64; 3]) -> Result<Vec<f64>, ShError> {
    let ev = Evaluator64::new(bands)?;
    let mut out = vec![0.0; ev.len()];
    ev.eval(dir, &mut out)?;
    Ok(out)
}

/// All `bands²` basis values at `dir` in f32 (see [`eval_basis_f64`]).
///
/// # Panics
/// If `bands == 0` or `dir` is zero or not finite: use [`try_eval_basis_f32`].
pub fn eval_basis_f32(bands: usize, dir: [f32; 3]) -> Vec<f32> {
    try_eval_basis_f32(bands, dir).unwrap_or_else(|e| panic!("eval_basis_f32: {e}"))
}

/// Fallible twin of [`eval_basis_f32`].
pub fn try_eval_basis_f32(bands: usize, dir: [f32; 3]) -> Result<Vec<f32>, ShError> {
    let ev = Evaluator32::new(bands)?;
    let mut out = vec![0.0; ev.len()];
    ev.eval(dir, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn low_band_closed_forms() {
        // Closed forms (Sloan, "Stupid SH tricks", with Condon-Shortley phase).
        let d = [0.3f64, -0.5, 0.8];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let (x, y, z) = (d[0] / n, d[1] / n, d[2] / n);
        let y_ = eval_basis_f64(3, d);
        let k1 = (3.0 / (4.0 * PI)).sqrt();
        let expect = [
            0.5 / PI.sqrt(),
            -k1 * y,
            k1 * z,
            -k1 * x,
            0.5 * (15.0 / PI).sqrt() * x * y,
            -0.5 * (15.0 / PI).sqrt() * y * z,
            0.25 * (5.0 / PI).sqrt() * (3.0 * z * z - 1.0),
            -0.5 * (15.0 / PI).sqrt() * x * z,
            0.25 * (15.0 / PI).sqrt() * (x * x - y * y),
        ];
        for i in 0..9 {
            assert!((y_[i] - expect[i]).abs() < 1e-15, "i={i} {} vs {}", y_[i], expect[i]);
        }
    }

    #[test]
    fn bad_directions_are_errors() {
        assert!(try_eval_basis_f64(3, [0.0, 0.0, 0.0]).is_err());
        assert!(try_eval_basis_f64(3, [f64::NAN, 0.0, 1.0]).is_err());
        assert!(try_eval_basis_f64(3, [f64::INFINITY, 0.0, 1.0]).is_err());
        assert!(try_eval_basis_f64(0, [0.0, 0.0, 1.0]).is_err());
        // Huge and tiny finite inputs normalise.
        let a = eval_basis_f64(4, [1e300, -1e300, 1e300]);
        let b = eval_basis_f64(4, [1e-310, -1e-310, 1e-310]);
        let c = eval_basis_f64(4, [1.0, -1.0, 1.0]);
        for i in 0..16 {
            assert!((a[i] - c[i]).abs() < 1e-15 && (b[i] - c[i]).abs() < 1e-15);
        }
    }
}
