//! The orthonormalised associated Legendre functions `P̄_lm(cos θ)`: the recurrence table every
//! SH routine shares (the evaluator, the separable lat-long projection, [`normalized_legendre`]),
//! and the rescaled column recurrence.
//!
//! `P̄_lm` includes the Condon-Shortley `(-1)^m` and is normalised so that `y_l0 = P̄_l0`,
//! `y_lm = √2 P̄_lm cos mφ`, `y_l,-m = √2 P̄_lm sin mφ` (conventions of [`crate::sh`]). With
//! `z = cos θ`, `ρ = sin θ` (Green 2003, "Spherical Harmonic Lighting: The Gritty Details", here
//! with orthonormalised coefficients so that nothing overflows):
//!
//! - `P̄_00 = 1/√(4π)`, sectoral `P̄_mm = -√(1+1/(2m)) ρ P̄_{m-1,m-1}`,
//! - `P̄_{m+1,m} = √(2m+3) z P̄_mm`,
//! - `P̄_lm = a_lm z P̄_{l-1,m} - a_lm b_lm P̄_{l-2,m}` with `a = √((4l²-1)/(l²-m²))`,
//!   `b = √(((l-1)²-m²)/(4(l-1)²-1))`.
//!
//! The coefficients are computed in double-double and rounded once (correctly rounded in f64;
//! `a` and `a b` each with one rounding instead of three), so callers only see the rounding of
//! their own arithmetic.
//!
//! **Sectoral rescaling** (Holmes & Featherstone 2002, J. Geodesy 76): `P̄_mm ~ ρ^m` falls below
//! the smallest normal float at high `m` near the poles (at `l ≈ 2000` in f64 the columns
//! `m ≈ l/e` start near `1e-319`, yet grow to O(1) by `l = n-1`). The sectoral value is carried
//! times `2^(RESCALE_EXP k)` ([`Real::RESCALE_EXP`]: 480 for f64, 60 for f32) once it falls below
//! `2^-RESCALE_EXP`, and unscaled as the column grows back, so those columns keep full relative
//! precision instead of starting from subnormals.

use super::{Real, ShError};

/// `1/√(4π)`: `P̄_00` and the constant `y_00`.
pub(crate) const P00: f64 = 0.28209479177387814;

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
/// normalised exactly; it is used as given. Same table and recurrence as [`Evaluator64`](crate::sh::Evaluator64).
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
    let table = LegendreTable::<f64>::new(bands);
    let mut out = vec![0.0; tri_index(bands, 0)];
    for m in 0..bands {
        table.column_at(m, cos_theta, sin_theta, |l, p| out[tri_index(l, m)] = p);
    }
    Ok(out)
}

/// Recurrence coefficients of `P̄_lm` for `n` bands, in evaluation order (module docs).
#[derive(Debug, Clone)]
pub(crate) struct LegendreTable<T: Real> {
    n: usize,
    /// `-√(1+1/(2m))` for m = 1..n-1 (index m; entry 0 unused).
    pub(crate) pmm: Vec<T>,
    /// `√(2m+3)` for m = 0..n-1.
    pub(crate) pm1: Vec<T>,
    /// `(a_lm, a_lm b_lm)` for each column m, l = m+2..n-1, column after column.
    pub(crate) ab: Vec<(T, T)>,
    /// Where column m starts in `ab`.
    start: Vec<usize>,
}

impl<T: Real> LegendreTable<T> {
    /// The table for `n` bands (`l = 0..n-1`).
    pub(crate) fn new(n: usize) -> Self {
        let mut pmm = vec![T::zero(); n];
        let mut pm1 = vec![T::zero(); n];
        let mut ab = Vec::with_capacity(n * n.saturating_sub(1) / 2);
        let mut start = vec![0; n];
        for m in 0..n {
            let mf = m as f64;
            if m > 0 {
                pmm[m] = T::c(-dd::sqrt_ratio(&[2.0 * mf + 1.0], &[2.0 * mf]));
            }
            // Exact integer argument: IEEE sqrt is correctly rounded.
            pm1[m] = T::c((2.0 * mf + 3.0).sqrt());
            start[m] = ab.len();
            for l in (m + 2)..n {
                let lf = l as f64;
                // a² = (2l+1)(2l-1) / ((l-m)(l+m)),
                // (ab)² = (2l+1)(l-1-m)(l-1+m) / ((l-m)(l+m)(2l-3)): one rounding each instead of
                // three (two square roots and a product), which removes the systematic part of
                // the table error (measured in tests/sh_eval.rs).
                let a = dd::sqrt_ratio(&[2.0 * lf + 1.0, 2.0 * lf - 1.0], &[lf - mf, lf + mf]);
                let b = dd::sqrt_ratio(
                    &[2.0 * lf + 1.0, lf - 1.0 - mf, lf - 1.0 + mf],
                    &[lf - mf, lf + mf, 2.0 * lf - 3.0],
                );
                ab.push((T::c(a), T::c(b)));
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

    /// One sectoral step with rescaling: `(P̄_{m-1,m-1}, k)` to `(P̄_mm, k')`, both carried
    /// times `2^(RESCALE_EXP k)` (module docs).
    #[inline(always)]
    pub(crate) fn sectoral_step(&self, m: usize, rho: T, p: T, mut k: i32) -> (T, i32) {
        let mut p = self.pmm[m] * rho * p;
        if p.abs() < T::c(2f64.powi(-T::RESCALE_EXP)) && p != T::zero() {
            p = p * T::c(2f64.powi(T::RESCALE_EXP));
            k += 1;
        }
        (p, k)
    }

    /// Calls `f(l, P̄_lm(z))` for `l = m..n-1`, building the sectoral start from `P̄_00` here
    /// (`O(m)`, the order of the column itself).
    #[inline]
    pub(crate) fn column_at(&self, m: usize, z: T, rho: T, f: impl FnMut(usize, T)) {
        let (mut p, mut k) = (T::c(P00), 0);
        for i in 1..=m {
            (p, k) = self.sectoral_step(i, rho, p, k);
        }
        self.column(m, p, k, z, T::zero(), f);
    }

    /// The column recurrence: calls `f(l, P̄_lm)` for `l = m..n-1` from the sectoral value
    /// `pmm` (carried times `2^(RESCALE_EXP k)`), unscaling once the column has grown back into
    /// range.
    ///
    /// `zl` is a first-order shift of `z` (the evaluator's compensation of the input rounding,
    /// 0 otherwise): its effect `q = zl ∂P̄/∂z` is carried by the differentiated recurrence
    /// `q_l = a (z q_{l-1} + zl p_{l-1}) - ab q_{l-2}` and added at the output. It cannot be
    /// folded into `z` or added to `p` inside the loop: at ~1e-17 relative it is below half an
    /// ulp of `p` and would be rounded away at every step, while the bias it corrects
    /// accumulates. With `zl = 0`, `q` is exactly zero and the values are those of the plain
    /// recurrence.
    #[inline(always)]
    pub(crate) fn column(
        &self,
        m: usize,
        pmm: T,
        mut k: i32,
        z: T,
        zl: T,
        mut f: impl FnMut(usize, T),
    ) {
        let n = self.n;
        let tiny = T::c(2f64.powi(-T::RESCALE_EXP));
        let unscale = |mut p: T, k: i32| -> T {
            for _ in 0..k {
                p = p * tiny;
            }
            p
        };
        f(m, unscale(pmm, k));
        if m + 1 >= n {
            return;
        }
        let (mut p2, mut q2) = (pmm, T::zero());
        let pm1 = self.pm1[m];
        let mut p1 = pm1 * z * pmm;
        let mut q1 = pm1 * zl * pmm;
        f(m + 1, unscale(p1 + q1, k));
        for (l, &(a, ab)) in ((m + 2)..n).zip(&self.ab[self.start[m]..]) {
            let az = a * z;
            let mut p = az * p1 - ab * p2;
            let mut q = (az * q1 - ab * q2) + a * zl * p1;
            if k > 0 && p.abs() >= T::one() {
                // The column has grown back into range: drop one scale level.
                p = p * tiny;
                p1 = p1 * tiny;
                q = q * tiny;
                q1 = q1 * tiny;
                k -= 1;
            }
            f(l, unscale(p + q, k));
            (p2, p1) = (p1, p);
            (q2, q1) = (q1, q);
        }
    }
}

/// Double-double helpers for the coefficient tables (Dekker 1971; Shewchuk 1997).
mod dd {
    #[derive(Clone, Copy)]
    struct Dd(f64, f64);

    fn two_sum(a: f64, b: f64) -> Dd {
        let s = a + b;
        let bb = s - a;
        Dd(s, (a - (s - bb)) + (b - bb))
    }

    fn mul(a: Dd, b: Dd) -> Dd {
        let p = a.0 * b.0;
        let e = a.0.mul_add(b.0, -p) + (a.0 * b.1 + a.1 * b.0);
        two_sum(p, e)
    }

    fn sub(a: Dd, b: Dd) -> Dd {
        let s = two_sum(a.0, -b.0);
        two_sum(s.0, s.1 + a.1 - b.1)
    }

    fn div(a: Dd, b: Dd) -> Dd {
        let q = a.0 / b.0;
        let r = sub(a, mul(b, Dd(q, 0.0)));
        two_sum(q, (r.0 + r.1) / b.0)
    }

    /// `√(Π num / Π den)` of positive integers (exact in f64), rounded once to f64.
    pub(super) fn sqrt_ratio(num: &[f64], den: &[f64]) -> f64 {
        let prod = |f: &[f64]| f.iter().fold(Dd(1.0, 0.0), |acc, &v| mul(acc, Dd(v, 0.0)));
        let r = div(prod(num), prod(den));
        if r.0 <= 0.0 {
            return 0.0;
        }
        // One Newton step from the f64 root doubles the precision.
        let s = r.0.sqrt();
        let e = sub(r, mul(Dd(s, 0.0), Dd(s, 0.0)));
        s + (e.0 + e.1) / (2.0 * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sh::index;
    use std::f64::consts::{PI, SQRT_2};

    #[test]
    fn normalized_legendre_matches_evaluator() {
        // At φ = 0 the basis is y_l0 = P̄_l0, y_lm = √2 P̄_lm, y_l,-m = 0. The evaluator reads z
        // through its pole-safe form (sh/eval), so the two differ by rounding only: 1e-14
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
}
