//! Evaluation of all `n²` real SH basis functions at a direction.
//!
//! From Cartesian coordinates: no factorials, no `acos`/`atan2`. `P̄_lm(z)` comes from the
//! normalised recurrence of [`super::assoc_legendre`] (one table for every SH routine), with
//!
//! - `ρ = √(x²+y²) = sin θ`, computed from `x` and `y`, never as `√(1-z²)` (which loses all
//!   precision near the poles);
//! - azimuth `c_m + i s_m = ((x+iy)/ρ)^m` by complex multiplication, `(1, 0)` at the poles, where
//!   every `m ≠ 0` value is exactly zero through `P̄_mm` (ρ is kept inside `P̄_mm`: moving `ρ^m`
//!   into the azimuth overflows at high `l` near the poles).
//!
//! # Paths (all behind [`Evaluator::eval_unit_unchecked`]; batch and single are bit-identical)
//!
//! One file per kernel; this one holds the public type, the dispatch and the batch drivers.
//!
//! - `bands <= 5` (`unrolled.rs`): hand-unrolled polynomials (faster than the recurrence there).
//! - `bands <= 64` (`plain.rs`): the recurrence, `W` directions in lock-step for batches. `z`
//!   enters as `z p = sign(z) (p - w p)` with `w = 1-|z| = ρ²/(1+|z|)` computed from `x, y`: near
//!   the poles `P̄_lm` depends on `1-|z| ≈ ρ²/2`, which an ulp of `z` would spoil (an
//!   `l²/2`-ulp error). f32 directions in the polar caps `|z| > 0.95` are evaluated in f64 and
//!   rounded (see [`POLAR_Z_F32`]).
//! - `bands > 64` (`high.rs`): single-direction recurrence with two additions:
//!   - compensation of the rounded input: a rounded unit vector has `ρ²+z²-1 = ε ≈ 1e-16`, and
//!     the recurrence (which treats `ρ` and `z` as independent) turns that into a *systematic*
//!     error growing linearly in `l` (Unsöld's sum off by 1.5e-12 at `l = 2000`). We evaluate at
//!     the radial projection of `(ρ, z)` to first order, which brings it to ~1e-14.
//!   - sectoral rescaling (Holmes & Featherstone 2002, [`super::assoc_legendre`]): columns that
//!     start below the normal range keep full relative precision instead of starting from
//!     subnormals.
//!
//! # Accuracy (measured by tests/sh_eval.rs and `examples/sh_accuracy.rs`)
//!
//! f64: against mpmath, ≤ 2e-14 of the band scale `√((2l+1)/4π)` for `l <= 200`; Unsöld and the
//! addition theorem ≤ ~4e-14 for every `l <= 2000` at generic directions, ≤ ~2e-10 within 1e-6
//! rad of a pole; exact zeros for `m ≠ 0` on the poles. f32: ≤ ~3e-6 of the band scale for
//! `l <= 32` against f64.

use super::assoc_legendre::LegendreTable;
use super::{Real, ShError};
use rayon::prelude::*;

mod high;
mod plain;
mod unrolled;

use plain::{widen_unit, Direct, Narrow, Soa};
use unrolled::small_lanes;

/// Band counts up to this use the hand-unrolled polynomials.
pub const UNROLLED_MAX_BANDS: usize = 5;

/// Band counts above this use the compensated, rescaled single-direction path; up to it the
/// plain recurrence is both exact enough (the uncompensated Unsöld error grows ~l·5e-16, so below
/// ~3e-14 at l = 63) and free of the range problems of very high bands (a column that starts
/// below the normal range cannot grow back to a significant size within 64 bands).
pub const PLAIN_MAX_BANDS: usize = 64;

/// Directions evaluated in lock-step by [`Evaluator::eval_batch`] on the unrolled path (the
/// recurrence path picks its own lane count per precision). Every lane performs exactly the
/// operations of a single-direction call (IEEE arithmetic, no contraction), so batch and single
/// results are bit-identical; the lock-step lets the compiler vectorise across directions.
const LANES: usize = 8;

/// Precomputed recurrence coefficients for a band count: evaluate many directions with one table.
///
/// `Evaluator32` and `Evaluator64` are the f32/f64 twins. The coefficients are computed in
/// double-double and rounded once (correctly rounded in f64, [`super::assoc_legendre`]), so the
/// evaluator only sees the rounding of its own arithmetic.
#[derive(Debug, Clone)]
pub struct Evaluator<T: Real> {
    bands: usize,
    /// The recurrence coefficients of `P̄_lm`.
    table: LegendreTable<T>,
    /// f32 only: the f64 twin that evaluates the polar caps (see [`POLAR_Z_F32`]).
    polar: Option<Box<Evaluator<f64>>>,
}

/// f32 directions with `|z|` above this are evaluated in f64 arithmetic and rounded (plain path,
/// `bands <=` [`PLAIN_MAX_BANDS`]). Near `z = ±1` the two characteristic roots of the
/// recurrence in `l` coincide, so its rounding errors accumulate ∝ `l^1.5` rather than `√l`:
/// in f32 arithmetic that reaches 1.5e-5 of the band scale at `l = 32` a few degrees from a
/// pole, above the 1e-5 target (measured in tests/sh_eval.rs), whatever the coefficient tables.
/// The caps `|z| > 0.95` are 5% of the sphere, so the batch throughput barely changes.
pub const POLAR_Z_F32: f32 = 0.95;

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
        let polar =
            (std::mem::size_of::<T>() == 4 && n > UNROLLED_MAX_BANDS && n <= PLAIN_MAX_BANDS)
                .then(|| Evaluator::<f64>::new(n).map(Box::new))
                .transpose()?;
        Ok(Evaluator {
            bands,
            table: LegendreTable::new(n),
            polar,
        })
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
    /// (the bake's hot path). A non-unit input gives meaningless values (non-finite for huge
    /// inputs), never undefined behaviour. Panics if `out` is shorter than `bands²`.
    ///
    /// Dispatch: hand-unrolled polynomials for `bands <=` [`UNROLLED_MAX_BANDS`], the plain
    /// recurrence up to [`PLAIN_MAX_BANDS`], the compensated and rescaled recurrence above.
    #[inline]
    pub fn eval_unit_unchecked(&self, d: [T; 3], out: &mut [T]) {
        let n = self.bands;
        let out = &mut out[..n * n];
        if n <= UNROLLED_MAX_BANDS {
            small_lanes::<T, 1>(n, &[d], out);
        } else if n <= PLAIN_MAX_BANDS {
            match self.polar_twin(d) {
                Some(hi) => hi.plain_lanes(&[widen_unit(d)], &mut Narrow(out)),
                None => self.plain_lanes(&[d], &mut Direct(out)),
            }
        } else {
            self.eval_high(d, out);
        }
    }

    /// The f64 twin if `d` (unit) is an f32 direction in a polar cap.
    #[inline(always)]
    fn polar_twin(&self, d: [T; 3]) -> Option<&Evaluator<f64>> {
        match &self.polar {
            Some(hi) if d[2].abs() > T::c(POLAR_Z_F32 as f64) => Some(hi),
            _ => None,
        }
    }

    /// The plain recurrence in the arithmetic of `T`, whatever the band count: no hand-unrolled
    /// polynomials, no f64 polar caps for f32, no compensation, no rescaling. Exposed so tests
    /// and benchmarks can compare the paths; for `UNROLLED_MAX_BANDS < bands <= PLAIN_MAX_BANDS`
    /// it is what [`eval_unit_unchecked`](Self::eval_unit_unchecked) runs (outside f32 polar caps).
    pub fn eval_recurrence_unchecked(&self, d: [T; 3], out: &mut [T]) {
        let n = self.bands;
        self.plain_lanes(&[d], &mut Direct(&mut out[..n * n]));
    }

    /// Evaluates a batch of directions (each normalised) into `out`, `bands²` values per
    /// direction, direction-major. Parallel over directions (rayon) for large batches; the result
    /// is bit-identical to [`Evaluator::eval`] per direction, whatever the thread count. A zero or
    /// non-finite direction is a [`ShError::BadDirectionAt`] with its index (with several bad
    /// directions in a parallel batch, any one of them).
    pub fn eval_batch(&self, dirs: &[[T; 3]], out: &mut [T]) -> Result<(), ShError> {
        let nc = self.len();
        self.check_out(out.len(), dirs.len())?;
        const CHUNK: usize = 256;
        let n = self.bands;
        let work = |(ci, (ds, os)): (usize, (&[[T; 3]], &mut [T]))| -> Result<(), ShError> {
            let unit = |j: usize| normalize(ds[j]).map_err(|_| bad_at(ci * CHUNK + j, &ds[j]));
            if n <= UNROLLED_MAX_BANDS {
                // Contiguous groups of LANES, then the tail one by one.
                let groups = ds.len() / LANES;
                for (g, o) in os.chunks_exact_mut(LANES * nc).enumerate() {
                    let dl: &[[T; 3]; LANES] = ds[g * LANES..(g + 1) * LANES].try_into().unwrap();
                    let u = match normalize_lanes(dl) {
                        Some(u) => u,
                        None => {
                            let mut u = [[T::zero(); 3]; LANES];
                            for (k, u) in u.iter_mut().enumerate() {
                                *u = unit(g * LANES + k)?;
                            }
                            u
                        }
                    };
                    small_lanes::<T, LANES>(n, &u, o);
                }
                for j in groups * LANES..ds.len() {
                    self.eval_unit_unchecked(unit(j)?, &mut os[j * nc..(j + 1) * nc]);
                }
            } else if n <= PLAIN_MAX_BANDS {
                // Lane counts measured best (eval_throughput): 4 for f64, 16 for f32.
                if std::mem::size_of::<T>() == 8 {
                    self.batch_plain::<4>(ds, os, &unit)?;
                } else {
                    self.batch_plain::<16>(ds, os, &unit)?;
                }
            } else {
                for j in 0..ds.len() {
                    self.eval_high(unit(j)?, &mut os[j * nc..(j + 1) * nc]);
                }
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

    /// The plain-path batch: gathers directions into `W` lanes (polar f32 ones go to the f64 twin
    /// one by one); each result depends on its own direction only, so grouping changes no bit.
    fn batch_plain<const W: usize>(
        &self,
        ds: &[[T; 3]],
        os: &mut [T],
        unit: &dyn Fn(usize) -> Result<[T; 3], ShError>,
    ) -> Result<(), ShError> {
        let nc = self.len();
        let mut scratch = vec![[T::zero(); W]; nc];
        let (mut lane, mut idx, mut k) = ([[T::zero(); 3]; W], [0usize; W], 0);
        for j in 0..ds.len() {
            let u = unit(j)?;
            if self.polar_twin(u).is_some() {
                self.eval_unit_unchecked(u, &mut os[j * nc..(j + 1) * nc]);
                continue;
            }
            (lane[k], idx[k]) = (u, j);
            k += 1;
            if k == W {
                self.plain_lanes(&lane, &mut Soa(&mut scratch));
                for (i, &j) in idx.iter().enumerate() {
                    for (o, s) in os[j * nc..(j + 1) * nc].iter_mut().zip(&scratch) {
                        *o = s[i];
                    }
                }
                k = 0;
            }
        }
        for i in 0..k {
            self.eval_unit_unchecked(lane[i], &mut os[idx[i] * nc..(idx[i] + 1) * nc]);
        }
        Ok(())
    }

    fn check_out(&self, got: usize, count: usize) -> Result<(), ShError> {
        let expected = self.len() * count;
        if got != expected {
            return Err(ShError::BadLength {
                what: "SH output buffer",
                expected,
                got,
            });
        }
        Ok(())
    }
}

fn bad_at<T: Real>(index: usize, d: &[T; 3]) -> ShError {
    ShError::BadDirectionAt {
        index,
        dir: [d[0].f64(), d[1].f64(), d[2].f64()],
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

/// [`normalize`] for `W` directions at once, branch-free, when every one takes its fast path
/// (finite, squared length in `(1e-30, 1e30)`): then the results are the same bits. `None`
/// otherwise (the caller falls back to [`normalize`] one by one).
#[inline(always)]
fn normalize_lanes<T: Real, const W: usize>(d: &[[T; 3]; W]) -> Option<[[T; 3]; W]> {
    let mut n2 = [T::zero(); W];
    let mut ok = true;
    for i in 0..W {
        let [x, y, z] = d[i];
        n2[i] = x * x + y * y + z * z;
        // NaN compares false, and a non-finite component makes n2 non-finite or NaN.
        ok &= n2[i] > T::c(1e-30) && n2[i] < T::c(1e30);
    }
    if !ok {
        return None;
    }
    let mut u = [[T::zero(); 3]; W];
    for i in 0..W {
        let inv = n2[i].sqrt().recip();
        u[i] = [d[i][0] * inv, d[i][1] * inv, d[i][2] * inv];
    }
    Some(u)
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
            assert!(
                (y_[i] - expect[i]).abs() < 1e-15,
                "i={i} {} vs {}",
                y_[i],
                expect[i]
            );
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
