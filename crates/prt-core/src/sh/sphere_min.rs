//! The minimum of an SH reconstruction over the sphere ([`sphere_min`], [`SphereMinFinder`]),
//! for one or more channels and many band windows of the same expansion.
//!
//! 1. **Grid.** The spherical Fibonacci set ([`super::quadrature::spherical_fibonacci`],
//!    Keinert et al. 2015) of `16 n²` points (spacing ≈ `0.89/n` rad, 3.5 points per
//!    half-wavelength `π/n` of the highest band), with per-band partial sums
//!    `Σ_m c_lm y_lm(grid_i)` cached, so that a query for new band factors `w_l` costs `O(N n)`
//!    instead of `O(N n²)` (above [`MAX_PARTIALS`] f64 the grid is re-evaluated per query).
//! 2. **Early exit.** With thresholds, a grid value already below its threshold answers "no"
//!    without refinement (what the deringing's feasibility test needs).
//! 3. **Refinement.** Otherwise the 12 lowest grid points at least two grid spacings apart are
//!    refined by a trust-region Newton iteration on the sphere: finite-difference gradient and
//!    Hessian in the gnomonic chart `p(u, v) = normalise(p + u e1 + v e2)` of the current point;
//!    monotone, so the result is a value `f` attains (an upper bound of the true minimum, equal
//!    to it up to rounding when the search found the right basin).

use super::expansion::{check_rgb, check_scalar, dot_unchecked};
use super::quadrature::spherical_fibonacci;
use super::zonal::apply_band_factors_unchecked;
use super::{rgb, Evaluator64, ShError};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// A minimum of a reconstruction over the sphere: its value and where it is attained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereMin {
    /// `f(dir)`, a value the expansion attains (an upper bound of the true minimum, equal to it
    /// up to rounding when the search found the right basin).
    pub value: f64,
    /// Unit direction of the minimum.
    pub dir: [f64; 3],
}

/// Minimum over the sphere of `Σ c_lm y_lm` (grid scan + Newton refinement, module docs).
pub fn sphere_min(coeffs: &[f64]) -> Result<SphereMin, ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    let chans = vec![coeffs.to_vec()];
    let finder = SphereMinFinder::new(bands, &chans)?;
    Ok(finder.minimum_unchecked(&vec![1.0; bands], None)[0])
}

/// Per-channel minima of an RGB expansion (see [`sphere_min`]).
pub fn sphere_min_rgb(coeffs: &[[f64; 3]]) -> Result<[SphereMin; 3], ShError> {
    let bands = check_rgb("RGB SH coefficients", coeffs)?;
    let chans = rgb::split(coeffs);
    let finder = SphereMinFinder::new(bands, &chans)?;
    let m = finder.minimum_unchecked(&vec![1.0; bands], None);
    Ok([m[0], m[1], m[2]])
}

/// Robust minimum of (windowed) reconstructions over the sphere, for one or more channels that
/// share a band count (module docs). Built once, queried for many band-factor vectors.
pub struct SphereMinFinder {
    pub(crate) bands: usize,
    chans: Vec<Vec<f64>>,
    pub(crate) ev: Evaluator64,
    pub(crate) grid: Vec<[f64; 3]>,
    /// Grid spacing (rad): trust radius and candidate separation scale.
    spacing: f64,
    /// `partials[(i k + c) n + l] = Σ_m c_lm y_lm(grid_i)` for channel `c`, if it fits in memory.
    partials: Option<Vec<f64>>,
}

/// Cached partial sums are kept below this many f64 (128 MiB, reached at 101 bands scalar or
/// 70 bands RGB); above, the grid is re-evaluated at every search step (`O(N n²)` instead of `O(N n)`).
pub const MAX_PARTIALS: usize = 1 << 24;
/// Largest band count [`SphereMinFinder`] (and so [`sphere_min`], [`dering`](crate::sh::dering)) accepts.
pub const MAX_MIN_BANDS: usize = 256;
/// Candidates refined per channel.
const CANDIDATES: usize = 12;

impl SphereMinFinder {
    /// Prepares the grid for `chans` (each `bands²` coefficients). At most [`MAX_MIN_BANDS`]
    /// bands: the grid has `16 n²` points and a search step costs up to `O(n⁴)`.
    pub fn new(bands: usize, chans: &[Vec<f64>]) -> Result<Self, ShError> {
        Self::with_cache_limit(bands, chans, MAX_PARTIALS)
    }

    /// As [`SphereMinFinder::new`], caching partial sums only if they take <= `max_partials` f64.
    fn with_cache_limit(
        bands: usize,
        chans: &[Vec<f64>],
        max_partials: usize,
    ) -> Result<Self, ShError> {
        if bands > MAX_MIN_BANDS {
            return Err(ShError::Invalid(format!(
                "sphere minimum / deringing supports at most {MAX_MIN_BANDS} bands, got {bands}"
            )));
        }
        if chans.is_empty() || chans.iter().any(|c| c.len() != bands * bands) {
            return Err(ShError::Invalid(
                "SphereMinFinder: channels must have bands² coefficients".into(),
            ));
        }
        for c in chans {
            check_scalar("SphereMinFinder channel", c)?;
        }
        let ev = Evaluator64::new(bands)?;
        let npts = (16 * bands * bands).max(512);
        let grid = spherical_fibonacci(npts);
        let spacing = (4.0 * PI / npts as f64).sqrt();
        let k = chans.len();
        let partials = (npts * k * bands <= max_partials).then(|| {
            let mut p = vec![0.0; npts * k * bands];
            p.par_chunks_mut(k * bands).zip(&grid).for_each_init(
                || vec![0.0; bands * bands],
                |y, (out, d)| {
                    ev.eval_unit_unchecked(*d, y);
                    for (c, ch) in chans.iter().enumerate() {
                        for l in 0..bands {
                            let r = l * l..(l + 1) * (l + 1);
                            out[c * bands + l] = dot_unchecked(&ch[r.clone()], &y[r]);
                        }
                    }
                },
            );
            p
        });
        Ok(SphereMinFinder {
            bands,
            chans: chans.to_vec(),
            ev,
            grid,
            spacing,
            partials,
        })
    }

    /// Values of an arbitrary expansion (same band count) on the grid.
    pub(crate) fn grid_values_of(&self, c: &[f64]) -> Vec<f64> {
        let n2 = self.bands * self.bands;
        self.grid
            .par_iter()
            .map_init(
                || vec![0.0; n2],
                |y, d| {
                    self.ev.eval_unit_unchecked(*d, y);
                    dot_unchecked(c, y)
                },
            )
            .collect()
    }

    /// Grid values `v[i k + c]` of every channel windowed by `factors`.
    fn grid_values(&self, factors: &[f64], windowed: &[Vec<f64>]) -> Vec<f64> {
        let (n, k) = (self.bands, self.chans.len());
        match &self.partials {
            Some(p) => p.par_chunks(n).map(|g| dot_unchecked(g, factors)).collect(),
            None => {
                let n2 = n * n;
                let mut v = vec![0.0; self.grid.len() * k];
                v.par_chunks_mut(k).zip(&self.grid).for_each_init(
                    || vec![0.0; n2],
                    |y, (out, d)| {
                        self.ev.eval_unit_unchecked(*d, y);
                        for (o, c) in out.iter_mut().zip(windowed) {
                            *o = dot_unchecked(c, y);
                        }
                    },
                );
                v
            }
        }
    }

    /// Per-channel minimum of the expansions windowed by `factors` (length `bands`). With
    /// `early_exit = Some(thresholds)` (one per channel), if some channel's grid minimum is already
    /// below its threshold, the grid minima are returned unrefined: enough to decide feasibility.
    pub fn minimum(
        &self,
        factors: &[f64],
        early_exit: Option<&[f64]>,
    ) -> Result<Vec<SphereMin>, ShError> {
        if factors.len() != self.bands {
            return Err(ShError::BadLength {
                what: "window factors",
                expected: self.bands,
                got: factors.len(),
            });
        }
        if let Some(t) = early_exit {
            if t.len() != self.chans.len() {
                return Err(ShError::BadLength {
                    what: "early-exit thresholds",
                    expected: self.chans.len(),
                    got: t.len(),
                });
            }
        }
        if factors
            .iter()
            .chain(early_exit.unwrap_or(&[]))
            .any(|v| v.is_nan())
        {
            return Err(ShError::Invalid(
                "window factors / thresholds must not be NaN".into(),
            ));
        }
        Ok(self.minimum_unchecked(factors, early_exit))
    }

    pub(crate) fn minimum_unchecked(
        &self,
        factors: &[f64],
        early_exit: Option<&[f64]>,
    ) -> Vec<SphereMin> {
        let k = self.chans.len();
        let windowed: Vec<Vec<f64>> = self
            .chans
            .iter()
            .map(|c| {
                let mut w = c.clone();
                apply_band_factors_unchecked(factors, &mut w);
                w
            })
            .collect();
        let values = self.grid_values(factors, &windowed);
        let npts = self.grid.len();
        let grid_min = |c: usize| {
            let i = (0..npts).min_by(|&a, &b| values[a * k + c].total_cmp(&values[b * k + c]));
            let i = i.unwrap_or(0);
            SphereMin {
                value: values[i * k + c],
                dir: self.grid[i],
            }
        };
        if let Some(th) = early_exit {
            let mins: Vec<SphereMin> = (0..k).map(grid_min).collect();
            if mins.iter().zip(th).any(|(m, &t)| m.value < t) {
                // Infeasible already: no refinement needed to decide.
                return mins;
            }
        }
        let mut out = Vec::with_capacity(k);
        for c in 0..k {
            let mut order: Vec<usize> = (0..npts).collect();
            order.sort_unstable_by(|&a, &b| values[a * k + c].total_cmp(&values[b * k + c]));
            let grid_min = SphereMin {
                value: values[order[0] * k + c],
                dir: self.grid[order[0]],
            };
            // Lowest grid points at least two spacings apart: one start per basin.
            let sep = (2.0 * self.spacing).cos();
            let mut starts: Vec<usize> = Vec::with_capacity(CANDIDATES);
            for &i in &order {
                if starts.len() == CANDIDATES {
                    break;
                }
                let p = DVec3::from(self.grid[i]);
                if starts
                    .iter()
                    .all(|&j| DVec3::from(self.grid[j]).dot(p) < sep)
                {
                    starts.push(i);
                }
            }
            let best = starts
                .par_iter()
                .map(|&i| self.refine(&windowed[c], self.grid[i], values[i * k + c]))
                .min_by(|a, b| a.value.total_cmp(&b.value))
                .unwrap_or(grid_min);
            out.push(best);
        }
        out
    }

    /// Trust-region Newton descent on the sphere from `p0` (where `f = f0`), in the gnomonic
    /// chart `p(u, v) = normalise(p + u e1 + v e2)` of the current point.
    fn refine(&self, c: &[f64], p0: [f64; 3], f0: f64) -> SphereMin {
        let n = self.bands;
        let mut y = vec![0.0; n * n];
        let mut f = |p: DVec3| -> f64 {
            self.ev.eval_unit_unchecked(p.to_array(), &mut y);
            dot_unchecked(c, &y)
        };
        let (mut p, mut fp) = (DVec3::from(p0), f0);
        let mut r = self.spacing;
        // Finite-difference step: small against the shortest wavelength 2π/n, large enough
        // that rounding (ε|f|/h²) stays far below the Hessian (~n²|f|).
        let h = 1e-4 / n.max(1) as f64;
        for _ in 0..100 {
            let (e1, e2) = least_axis_tangents(p);
            let base = p;
            let at = move |u: f64, v: f64| unit(base + u * e1 + v * e2);
            let (fpu, fmu, fpv, fmv) =
                (f(at(h, 0.0)), f(at(-h, 0.0)), f(at(0.0, h)), f(at(0.0, -h)));
            let (fpp, fpm, fmp, fmm) = (f(at(h, h)), f(at(h, -h)), f(at(-h, h)), f(at(-h, -h)));
            let g = [(fpu - fmu) / (2.0 * h), (fpv - fmv) / (2.0 * h)];
            let huu = (fpu - 2.0 * fp + fmu) / (h * h);
            let hvv = (fpv - 2.0 * fp + fmv) / (h * h);
            let huv = (fpp - fpm - fmp + fmm) / (4.0 * h * h);
            let det = huu * hvv - huv * huv;
            let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
            let convex = huu > 0.0 && det > 0.0;
            let mut s = if convex {
                [
                    -(hvv * g[0] - huv * g[1]) / det,
                    -(huu * g[1] - huv * g[0]) / det,
                ]
            } else if gn > 0.0 {
                [-g[0] / gn * r, -g[1] / gn * r]
            } else {
                // Flat and not convex (a saddle or maximum with zero gradient): probe a step.
                [r, 0.0]
            };
            let newton_len = (s[0] * s[0] + s[1] * s[1]).sqrt();
            if convex && newton_len < 1e-10 {
                // Converged: the remaining step is below the chart's resolution of interest
                // (the value error is ~ Hessian × step², far below rounding).
                break;
            }
            let mut improved = false;
            while r > 1e-12 {
                let sn = (s[0] * s[0] + s[1] * s[1]).sqrt();
                if sn > r {
                    s = [s[0] * r / sn, s[1] * r / sn];
                }
                let fq = f(at(s[0], s[1]));
                if fq < fp {
                    p = at(s[0], s[1]);
                    fp = fq;
                    improved = true;
                    if sn >= r {
                        // The step was clipped: allow longer steps again.
                        r = (2.0 * r).min(2.0 * self.spacing);
                    }
                    break;
                }
                r *= 0.25;
                s = [s[0] * 0.25, s[1] * 0.25];
            }
            if !improved {
                break;
            }
        }
        SphereMin {
            value: fp,
            dir: p.to_array(),
        }
    }
}

#[inline]
/// Orthonormal tangent vectors at the unit vector `p`: `p` crossed with the coordinate axis
/// least aligned with it, then `p` crossed with that (the chart of the minimum search; not the
/// bake's sampling frame, glam's `any_orthonormal_pair`).
fn least_axis_tangents(p: DVec3) -> (DVec3, DVec3) {
    // Cross with the axis least aligned with p.
    let a = if p.x.abs() <= p.y.abs() && p.x.abs() <= p.z.abs() {
        DVec3::X
    } else if p.y.abs() <= p.z.abs() {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let e1 = unit(p.cross(a));
    (e1, p.cross(e1))
}

/// `p / |p|` (divides, as the chart's points have always been normalised).
#[inline]
fn unit(p: DVec3) -> DVec3 {
    p / p.length()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sh::expansion::{reconstruct, reconstruct_batch};
    use crate::sh::window::Window;
    use crate::sh::zonal::{directional_light, irradiance};
    use prt_test_support::Rng;

    pub(crate) const SUN: [f64; 3] = [0.48, -0.6, 0.64];

    /// Independent check grid: equiangular lat-long cell centres (not the Fibonacci grid the
    /// algorithm scans), `h × 2h` points.
    pub(crate) fn latlong(h: usize) -> Vec<[f64; 3]> {
        let mut v = Vec::with_capacity(2 * h * h);
        for i in 0..h {
            let th = PI * (i as f64 + 0.5) / h as f64;
            for j in 0..2 * h {
                let ph = PI * (j as f64 + 0.5) / h as f64;
                v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
            }
        }
        v
    }

    pub(crate) fn grid_min(c: &[f64], dirs: &[[f64; 3]]) -> f64 {
        let mut out = vec![0.0; dirs.len()];
        reconstruct_batch(c, dirs, &mut out).unwrap();
        out.into_iter().fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn sphere_min_finds_the_3_band_sun_minimum() {
        // The 3-band irradiance of a unit sun, E(x) = 1/4 + x/2 + (5/32)(3x²-1) with x = cos of the
        // angle to the sun (A_0 = π, A_1 = 2π/3, A_2 = π/4 times y_l0(x) y_l0(1)), has its minimum
        // -19/480 at x = -8/15.
        let e = irradiance(&directional_light(3, SUN, 1.0).unwrap()).unwrap();
        let m = sphere_min(&e).unwrap();
        assert!((m.value + 19.0 / 480.0).abs() < 1e-14, "min {}", m.value);
        // The minimum is a circle x = -8/15 around the sun; the value is quadratic in the
        // position error, so 1e-14 in value is ~1e-7 in x.
        let x = DVec3::from(m.dir).dot(DVec3::from(SUN));
        assert!((x + 8.0 / 15.0).abs() < 1e-6, "x = {x}");
        assert_eq!(reconstruct(&e, m.dir).unwrap(), m.value);
        // A random 12-band expansion: the found minimum is attained and no point of an
        // independent 720 × 1440 grid is lower (the grid's own error is O(spacing²) above).
        let mut rng = Rng::new(9);
        let c = rng.signed_vec(144);
        let m = sphere_min(&c).unwrap();
        assert!((reconstruct(&c, m.dir).unwrap() - m.value).abs() < 1e-14);
        let g = grid_min(&c, &latlong(360));
        assert!(
            m.value <= g + 1e-12 && g - m.value < 1e-3 * g.abs(),
            "found {} grid {g}",
            m.value
        );
    }

    #[test]
    fn cached_and_streamed_grids_agree() {
        // The partial-sum cache is an optimisation only: forcing the streamed path must give the
        // same minima (same grid, same refinement; sums regrouped, so to rounding).
        let mut rng = Rng::new(21);
        let bands = 10;
        let chans = vec![rng.signed_vec(100), rng.signed_vec(100)];
        let cached = SphereMinFinder::new(bands, &chans).unwrap();
        let streamed = SphereMinFinder::with_cache_limit(bands, &chans, 0).unwrap();
        assert!(cached.partials.is_some() && streamed.partials.is_none());
        assert!(cached.minimum(&[1.0; 9], None).is_err());
        assert!(cached.minimum(&[1.0; 10], Some(&[0.0])).is_err());
        let w = Window::Gaussian { width: 6.0 }.factors(bands).unwrap();
        for (a, b) in cached
            .minimum(&w, None)
            .unwrap()
            .iter()
            .zip(streamed.minimum(&w, None).unwrap())
        {
            assert!(
                (a.value - b.value).abs() < 1e-13,
                "{} vs {}",
                a.value,
                b.value
            );
        }
    }
}
