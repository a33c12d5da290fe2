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
//! # Paths (all behind [`Evaluator::eval_unit_unchecked`]; batch and single are bit-identical)
//!
//! - `bands <= 5`: hand-unrolled polynomials (2-3x the batch throughput of the recurrence there).
//! - `bands <= 64`: the recurrence, `W` directions in lock-step for batches. `z` enters as
//!   `z p = sign(z) (p - w p)` with `w = 1-|z| = ρ²/(1+|z|)` computed from `x, y`: near the poles
//!   `P̄_lm` depends on `1-|z| ≈ ρ²/2`, which an ulp of `z` would spoil (an `l²/2`-ulp error).
//!   f32 directions in the polar caps `|z| > 0.95` are evaluated in f64 and rounded (see
//!   [`POLAR_Z_F32`]).
//! - `bands > 64`: single-direction recurrence with two additions (`Evaluator::eval_high`):
//!   - compensation of the rounded input: a rounded unit vector has `ρ²+z²-1 = ε ≈ 1e-16`, and
//!     the recurrence (which treats `ρ` and `z` as independent) turns that into a *systematic*
//!     error growing linearly in `l` (Unsöld's sum off by 1.5e-12 at `l = 2000`). We evaluate at
//!     the radial projection of `(ρ, z)` to first order, which brings it to ~1e-14.
//!   - sectoral rescaling: `P̄_mm ~ ρ^m` falls below the smallest normal float (at `l ≈ 2000` in
//!     f64 the columns `m ≈ l/e` start near `1e-319`, yet grow to O(1) by `l = n-1`). Following
//!     Holmes & Featherstone (2002, J. Geodesy 76), the sectoral values are carried with a
//!     separate power-of-two scale and unscaled once the column has grown back into range, so
//!     those columns keep full relative precision instead of starting from subnormals.
//!
//! # Accuracy (measured by tests/sh_eval.rs and `examples/sh_accuracy.rs`)
//!
//! f64: against mpmath, ≤ 2e-14 of the band scale `√((2l+1)/4π)` for `l <= 200`; Unsöld and the
//! addition theorem ≤ ~4e-14 for every `l <= 2000` at generic directions, ≤ ~2e-10 within 1e-6
//! rad of a pole; exact zeros for `m ≠ 0` on the poles. f32: ≤ ~3e-6 of the band scale for
//! `l <= 32` against f64.

use super::{Real, ShError};
use rayon::prelude::*;

/// `1/√(4π)`, the constant `y_00`.
const P00: f64 = 0.28209479177387814;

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
/// double-double and rounded once (correctly rounded in f64), so the evaluator only sees the
/// rounding of its own arithmetic.
#[derive(Debug, Clone)]
pub struct Evaluator<T: Real> {
    bands: usize,
    /// `-√(1+1/(2m))` for m = 1..n-1 (index m).
    pmm: Vec<T>,
    /// `√(2m+3)` for m = 0..n-1.
    pm1: Vec<T>,
    /// `(a_lm, a_lm b_lm)` for each column m, l = m+2..n-1, in evaluation order.
    ab: Vec<(T, T)>,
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
        let mut pmm = vec![T::zero(); n];
        let mut pm1 = vec![T::zero(); n];
        let mut ab = Vec::with_capacity(n * n.saturating_sub(1) / 2);
        for m in 0..n {
            let mf = m as f64;
            if m > 0 {
                pmm[m] = T::c(-dd::sqrt_ratio(&[2.0 * mf + 1.0], &[2.0 * mf]));
            }
            // Exact integer argument: IEEE sqrt is correctly rounded.
            pm1[m] = T::c((2.0 * mf + 3.0).sqrt());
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
        let polar =
            (std::mem::size_of::<T>() == 4 && n > UNROLLED_MAX_BANDS && n <= PLAIN_MAX_BANDS)
                .then(|| Evaluator::<f64>::new(n).map(Box::new))
                .transpose()?;
        Ok(Evaluator {
            bands,
            pmm,
            pm1,
            ab,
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

    /// The recurrence of the module doc for `W` directions in lock-step (`out`: `W` blocks of
    /// `n²`). No rescaling: below [`PLAIN_MAX_BANDS`] a column that starts below the normal range
    /// (`ρ` tiny) cannot grow back to a significant size (see [`Self::eval_high`]).
    #[inline(always)]
    fn plain_lanes<const W: usize, S: Sink<T, W>>(&self, d: &[[T; 3]; W], out: &mut S) {
        let n = self.bands;
        let p00 = T::c(P00);
        let sqrt2 = T::SQRT_2();
        // z enters as `z·p = s (p - w p)`, s = sign z, w = 1-|z| = ρ²/(1+|z|) from x and y: near
        // the poles an ulp of z is a large error in 1-|z| ≈ ρ²/2 (which is what P̄_lm depends on
        // there), costing ~l²/2 ulp; w keeps the full relative precision of ρ. This is what makes
        // f32 reach 1e-5 at l = 32 close to the poles.
        let mut sg = [T::one(); W];
        let mut w = [T::zero(); W];
        let mut rho = [T::zero(); W];
        let mut u = [T::one(); W];
        let mut v = [T::zero(); W];
        for i in 0..W {
            let [x, y, z] = d[i];
            rho[i] = rho_of(x, y);
            w[i] = rho[i] * rho[i] / (T::one() + z.abs());
            if z < T::zero() {
                sg[i] = -T::one();
            }
            // (u, v) = (1, 0) on the poles, where every m != 0 value is zero through P̄_mm.
            if rho[i] > T::zero() {
                u[i] = x / rho[i];
                v[i] = y / rho[i];
            }
        }
        // m = 0: the zonal column.
        out.put(0, [p00; W]);
        if n == 1 {
            return;
        }
        let mut p1 = [T::zero(); W];
        let mut p2 = [p00; W];
        let k1 = self.pm1[0];
        for i in 0..W {
            p1[i] = k1 * sg[i] * (p00 - w[i] * p00);
        }
        out.put(2, p1);
        let mut tab = self.ab.iter();
        for l in 2..n {
            let &(a, ab) = tab.next().expect("recurrence table matches band count");
            let base = l * (l + 1);
            for i in 0..W {
                let p = a * sg[i] * (p1[i] - w[i] * p1[i]) - ab * p2[i];
                p2[i] = p1[i];
                p1[i] = p;
            }
            out.put(base, p1);
        }
        // m >= 1: azimuth by complex multiplication, sectoral start, then the column.
        let mut c = [T::one(); W];
        let mut s = [T::zero(); W];
        let mut pmm = [p00; W];
        let mut cs = [T::zero(); W];
        let mut sn = [T::zero(); W];
        let (mut vp, mut vn) = ([T::zero(); W], [T::zero(); W]);
        for m in 1..n {
            let km = self.pmm[m];
            let base = m * (m + 1);
            for i in 0..W {
                let (c2, s2) = (u[i] * c[i] - v[i] * s[i], v[i] * c[i] + u[i] * s[i]);
                c[i] = c2;
                s[i] = s2;
                pmm[i] = km * rho[i] * pmm[i];
                cs[i] = sqrt2 * c2;
                sn[i] = sqrt2 * s2;
                vp[i] = pmm[i] * cs[i];
                vn[i] = pmm[i] * sn[i];
            }
            out.put(base + m, vp);
            out.put(base - m, vn);
            if m + 1 == n {
                break;
            }
            let k1 = self.pm1[m];
            let base = (m + 1) * (m + 2);
            for i in 0..W {
                p2[i] = pmm[i];
                p1[i] = k1 * sg[i] * (pmm[i] - w[i] * pmm[i]);
                vp[i] = p1[i] * cs[i];
                vn[i] = p1[i] * sn[i];
            }
            out.put(base + m, vp);
            out.put(base - m, vn);
            for l in (m + 2)..n {
                let &(a, ab) = tab.next().expect("recurrence table matches band count");
                let base = l * (l + 1);
                for i in 0..W {
                    let p = a * sg[i] * (p1[i] - w[i] * p1[i]) - ab * p2[i];
                    p2[i] = p1[i];
                    p1[i] = p;
                    vp[i] = p * cs[i];
                    vn[i] = p * sn[i];
                }
                out.put(base + m, vp);
                out.put(base - m, vn);
            }
        }
    }

    /// High bands (`n >` [`PLAIN_MAX_BANDS`]): the recurrence with two additions.
    ///
    /// 1. **Compensation of the input rounding.** The rounded unit vector has
    ///    `ε = ρ²+z²-1 ≠ 0` and `δ = u²+v²-1 ≠ 0` of order 1e-16. The recurrence treats `ρ` and
    ///    `z` as independent, so it evaluates a function slightly *off* the sphere, and the error
    ///    is systematic: Unsöld's sum moved by about `l·ε·κ(θ)`, i.e. linearly in `l` (κ grows
    ///    towards the poles; up to 1.5e-12 at `l = 2000`). We evaluate instead at the radial projection `(ρ, z)(1-ε/2)`: `ρ^m` picks
    ///    up `1 - mε/2` (folded with the azimuth's `1 - mδ/2` into one factor per column) and
    ///    `z` becomes `z + z_lo`, `z_lo = -zε/2`, whose effect `z_lo ∂P̄/∂z` is carried by the
    ///    differentiated recurrence alongside (see [`column_high`]). `ε`, `δ` are computed
    ///    exactly with FMA products. Measured (`examples/sh_accuracy.rs`, worst of 20 random
    ///    directions): Unsöld's error at l = 2000 drops from 1.5e-12 to 1.3e-14.
    /// 2. **Sectoral rescaling** (Holmes & Featherstone 2002): `P̄_mm` is carried times
    ///    `2^(RESCALE_EXP k)` once it falls below `2^-RESCALE_EXP`, and unscaled as the column
    ///    grows back, so columns that start below the normal range keep full relative precision.
    fn eval_high(&self, d: [T; 3], out: &mut [T]) {
        let n = self.bands;
        let [x, y, z] = d;
        let rho = rho_of(x, y);
        let half = T::c(0.5);
        let eps_r = sq2_minus_one(rho, z);
        let zl = -z * eps_r * half;
        let mut ab = self.ab.iter();
        let p00 = T::c(P00);
        column_high(out, n, 0, p00, z, zl, self.pm1[0], &mut ab, 0, None);
        if n == 1 {
            return;
        }
        if rho == T::zero() {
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
        // Per column m the magnitude (ρ(1-ε/2))^m |u+iv|^-m relative to what the recurrence
        // carries: 1 - m(ε+δ)/2 to first order (the second order is ~1e-26 at m = 2000).
        let h = (eps_r + sq2_minus_one(u, v)) * half;
        let sqrt2 = T::SQRT_2();
        let (mut c, mut s) = (T::one(), T::zero());
        let mut pmm = p00;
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
            let g = sqrt2 * (T::one() - T::c(m as f64) * h);
            let pm1 = if m + 1 < n { self.pm1[m] } else { T::zero() };
            column_high(out, n, m, pmm, z, zl, pm1, &mut ab, k, Some((g * c, g * s)));
        }
    }
}

/// Where the lock-step recurrence puts value `idx` of its `W` lanes.
trait Sink<T, const W: usize> {
    fn put(&mut self, idx: usize, v: [T; W]);
}

/// One direction, straight into its output slice.
struct Direct<'a, T>(&'a mut [T]);

impl<T: Copy> Sink<T, 1> for Direct<'_, T> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [T; 1]) {
        self.0[idx] = v[0];
    }
}

/// An f64 evaluation written into an f32 (or f64) output, rounding once.
struct Narrow<'a, T>(&'a mut [T]);

impl<T: Real> Sink<f64, 1> for Narrow<'_, T> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [f64; 1]) {
        self.0[idx] = T::c(v[0]);
    }
}

/// A unit direction of type `T` as an f64 unit vector (renormalised: an f32 unit vector is
/// only unit to ~6e-8, which the f64 recurrence would see as a radial error).
#[inline]
fn widen_unit<T: Real>(d: [T; 3]) -> [f64; 3] {
    let (x, y, z) = (d[0].f64(), d[1].f64(), d[2].f64());
    let inv = (x * x + y * y + z * z).sqrt().recip();
    [x * inv, y * inv, z * inv]
}

/// `W` directions, lane-major (`[idx][lane]`).
struct Soa<'a, T, const W: usize>(&'a mut [[T; W]]);

impl<T: Copy, const W: usize> Sink<T, W> for Soa<'_, T, W> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [T; W]) {
        self.0[idx] = v;
    }
}

fn bad_at<T: Real>(index: usize, d: &[T; 3]) -> ShError {
    ShError::BadDirectionAt {
        index,
        dir: [d[0].f64(), d[1].f64(), d[2].f64()],
    }
}

/// `a² + b² - 1` to within a few units of `ε²` for `a² + b² ≈ 1`: the squares are split exactly
/// with FMA (`a² = h + l`), and `h_a + h_b - 1` is exact by Sterbenz's lemma.
#[inline]
fn sq2_minus_one<T: Real>(a: T, b: T) -> T {
    let (ah, bh) = (a * a, b * b);
    let (al, bl) = (a.mul_add(a, -ah), b.mul_add(b, -bh));
    // Two-sum of the high parts (Knuth), so the rounding of `ah + bh` is kept.
    let s = ah + bh;
    let bb = s - ah;
    let e = (ah - (s - bb)) + (bh - bb);
    (s - T::one()) + (e + (al + bl))
}

/// One column `m` of the compensated recurrence, `l = m..n-1` (see [`Evaluator::eval_high`]).
/// `pmm` is the sectoral value times `2^(RESCALE_EXP k)`; `cs = g (c_m, s_m)` for `m > 0`.
#[allow(clippy::too_many_arguments)]
fn column_high<T: Real>(
    out: &mut [T],
    n: usize,
    m: usize,
    pmm: T,
    z: T,
    zl: T,
    pm1_coeff: T,
    ab: &mut std::slice::Iter<'_, (T, T)>,
    mut k: i32,
    cs: Option<(T, T)>,
) {
    let tiny = T::c(2f64.powi(-T::RESCALE_EXP));
    let unscale = |mut p: T, k: i32| -> T {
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
    // `q` = z_lo ∂P̄/∂z, the first-order shift to the projected point, by the derivative of the
    // recurrence: q_l = a (z q_{l-1} + z_lo p_{l-1}) - ab q_{l-2}. It cannot be folded into `z`
    // or added to `p` inside the loop: at ~1e-17 relative it is below half an ulp of `p` and
    // would be rounded away at every step, while the bias it corrects accumulates.
    let (mut p2, mut q2) = (pmm, T::zero());
    let mut p1 = pm1_coeff * z * pmm;
    let mut q1 = pm1_coeff * zl * pmm;
    store(m + 1, unscale(p1 + q1, k));
    for l in (m + 2)..n {
        let &(a, ab_) = ab.next().expect("recurrence table matches band count");
        let az = a * z;
        let mut p = az * p1 - ab_ * p2;
        let mut q = (az * q1 - ab_ * q2) + a * zl * p1;
        if k > 0 && p.abs() >= T::one() {
            // The column has grown back into range: drop one scale level.
            p = p * tiny;
            p1 = p1 * tiny;
            q = q * tiny;
            q1 = q1 * tiny;
            k -= 1;
        }
        store(l, unscale(p + q, k));
        (p2, p1) = (p1, p);
        (q2, q1) = (q1, q);
    }
}

/// Hand-unrolled polynomials for `n <= 5` bands (Sloan, "Stupid Spherical Harmonics Tricks",
/// 2008, appendix, with the Condon-Shortley phase), `W` directions in lock-step. They equal the
/// recurrence to a few ulps on unit input (tested).
#[inline(always)]
fn small_lanes<T: Real, const W: usize>(n: usize, d: &[[T; 3]; W], out: &mut [T]) {
    debug_assert!(n <= UNROLLED_MAX_BANDS);
    let nc = n * n;
    let k = |v: f64| T::c(v);
    for (i, &[x, y, z]) in d.iter().enumerate() {
        let o = &mut out[i * nc..(i + 1) * nc];
        o[0] = k(P00);
        if n < 2 {
            continue;
        }
        let c1 = k(0.4886025119029199);
        o[1] = -c1 * y;
        o[2] = c1 * z;
        o[3] = -c1 * x;
        if n < 3 {
            continue;
        }
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let c2 = k(1.0925484305920792);
        o[4] = c2 * x * y;
        o[5] = -c2 * y * z;
        o[6] = k(0.94617469575756) * zz - k(0.31539156525252);
        o[7] = -c2 * x * z;
        o[8] = k(0.5462742152960396) * (xx - yy);
        if n < 4 {
            continue;
        }
        let c33 = k(0.5900435899266435);
        let c31 = k(0.4570457994644657);
        let t = k(5.0) * zz - T::one();
        o[9] = -c33 * y * (k(3.0) * xx - yy);
        o[10] = k(2.8906114426405543) * x * y * z;
        o[11] = -c31 * y * t;
        o[12] = k(0.3731763325901154) * z * (k(5.0) * zz - k(3.0));
        o[13] = -c31 * x * t;
        o[14] = k(1.4453057213202771) * z * (xx - yy);
        o[15] = -c33 * x * (xx - k(3.0) * yy);
        if n < 5 {
            continue;
        }
        let c43 = k(1.7701307697799304);
        let c41 = k(0.6690465435572892);
        let (t2, t1) = (k(7.0) * zz - T::one(), k(7.0) * zz - k(3.0));
        let xmy = xx - yy;
        o[16] = k(2.5033429417967046) * x * y * xmy;
        o[17] = -c43 * y * z * (k(3.0) * xx - yy);
        o[18] = k(0.94617469575756) * x * y * t2;
        o[19] = -c41 * y * z * t1;
        o[20] = k(0.10578554691520431) * ((k(35.0) * zz - k(30.0)) * zz + k(3.0));
        o[21] = -c41 * x * z * t1;
        o[22] = k(0.47308734787878) * xmy * t2;
        o[23] = -c43 * x * z * (xx - k(3.0) * yy);
        o[24] = k(0.6258357354491761) * (xx * xx - k(6.0) * xx * yy + yy * yy);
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
