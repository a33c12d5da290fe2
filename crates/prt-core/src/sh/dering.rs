//! Automatic deringing of SH expansions: the widest window of a family that makes the
//! reconstruction non-negative over the whole sphere.
//!
//! Truncated SH of a bright small source ring: the reconstruction goes negative (for 3 bands of a
//! sun, irradiance dips to -0.0396 at `x = -8/15`). [`dering`] / [`dering_rgb`] find the *widest*
//! window of a family that makes the reconstruction non-negative over the whole sphere, for any
//! band count (Filament's auto window only supports 3 bands):
//!
//! 1. **Search.** The set of feasible widths need not be an interval, so plain bisection on
//!    `[0, ∞)` could lock onto a much stronger branch. The width is scanned from weak to strong
//!    in geometric steps of 5%, from `64 n` (factors within ~1e-3 of the identity; wider if that
//!    is already feasible) down to the DC-only end, which is non-negative whenever the mean is;
//!    the first infeasible/feasible bracket is then bisected to `width_rel_tol`.
//! 2. **Feasibility.** Each step asks "is `min_ω f_w(ω) >= 1e-10 · mean`?" (the small margin
//!    keeps the answer robust to rounding in any later evaluation). It is first tried at the
//!    directions where earlier, weaker windows were negative ("witnesses": a negative value there
//!    decides the step at `O(n²)` cost, which is most steps of the scan).
//! 3. **Sphere minimum** ([`SphereMinFinder`], module docs of [`super::sphere_min`]): a
//!    spherical Fibonacci grid of `16 n²` points with cached per-band partial sums, so that each
//!    step costs `O(N n)`; if the grid already shows a value below the margin the answer is
//!    "no", otherwise the lowest separated grid points are refined by a trust-region Newton
//!    iteration on the sphere.
//!
//! Probes whose reconstruction is already non-negative are returned bit-identical. RGB probes
//! get one window for all channels (keeps hue) and every channel must be non-negative. The
//! [`DeringReport`] states what the window cost.
//!
//! (Over 600 lines because of its tests: the deringing is checked against independent oracles,
//! an exact 1D zonal profile and a lat-long grid, for four families and five band counts; the
//! code itself is ~300 lines.)

use super::expansion::{check_rgb, check_scalar, dot_unchecked};
use super::sphere_min::{SphereMin, SphereMinFinder};
use super::window::{Window, WindowFamily};
use super::zonal::{apply_band_factors_unchecked, clamped_cosine_band_factors};
use super::{rgb, ShError};
use std::f64::consts::PI;

/// Options of the automatic deringing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeringOptions {
    /// Window family searched.
    pub family: WindowFamily,
    /// Relative precision of the width found by bisection (default 1e-4).
    pub width_rel_tol: f64,
}

impl Default for DeringOptions {
    fn default() -> Self {
        DeringOptions {
            family: WindowFamily::default(),
            width_rel_tol: 1e-4,
        }
    }
}

/// What [`dering`] did and what it cost. `V` is `f64` for scalar, `[f64; 3]` for RGB expansions.
///
/// "Irradiance" treats the expansion as radiance: `E(d) = Σ A_l c_lm y_lm(d)` at normal incidence
/// along the dominant direction `d` (Ramamoorthi-Hanrahan factors `A_l`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeringReport<V> {
    /// The window applied; [`Window::Identity`] if the input did not ring (then it is untouched).
    pub window: Window,
    /// Minimum over the sphere before (per channel).
    pub min_before: V,
    /// Minimum over the sphere after (`>= 0`; equal to `min_before` if nothing was done).
    pub min_after: V,
    /// Dominant direction: the optimal linear direction `(-c_11, -c_1,-1, c_10)` normalised
    /// (Sloan 2008, "Stupid Spherical Harmonics Tricks"; of the Rec. 709 luminance for RGB), or
    /// the direction of the grid maximum if band 1 is zero.
    pub dominant_dir: [f64; 3],
    /// The reconstruction itself at `dominant_dir` before (for an expansion that already is an
    /// irradiance, this is the normal-incidence irradiance).
    pub value_before: V,
    /// As `value_before`, after.
    pub value_after: V,
    /// Irradiance at normal incidence along `dominant_dir`, treating the expansion as radiance,
    /// before.
    pub irradiance_before: V,
    /// As `irradiance_before`, after.
    pub irradiance_after: V,
    /// Change of the DC coefficient `c_00` (the mean): zero by construction, reported as a check.
    pub dc_change: V,
    /// `∫ f² dω = Σ c²` before.
    pub energy_before: V,
    /// `∫ f² dω` after (`Σ_l w_l² E_l`).
    pub energy_after: V,
    /// `‖f_after - f_before‖_L² = √(Σ (Δc)²)`.
    pub l2_change: V,
    /// Search steps taken, scan plus bisection (0 when nothing was done).
    pub iterations: usize,
}

impl DeringReport<f64> {
    /// Relative loss of the reconstruction's value along the dominant direction,
    /// `1 - value_after/value_before` (0 if `value_before` is 0).
    pub fn value_loss(&self) -> f64 {
        rel_loss(self.value_before, self.value_after)
    }

    /// Relative loss of normal-incidence irradiance along the dominant direction,
    /// `1 - E_after/E_before` (0 if `E_before` is 0).
    pub fn irradiance_loss(&self) -> f64 {
        rel_loss(self.irradiance_before, self.irradiance_after)
    }
}

impl DeringReport<[f64; 3]> {
    /// Per-channel [`DeringReport::value_loss`].
    pub fn value_loss(&self) -> [f64; 3] {
        std::array::from_fn(|k| rel_loss(self.value_before[k], self.value_after[k]))
    }

    /// Per-channel [`DeringReport::irradiance_loss`].
    pub fn irradiance_loss(&self) -> [f64; 3] {
        std::array::from_fn(|k| rel_loss(self.irradiance_before[k], self.irradiance_after[k]))
    }
}

fn rel_loss(before: f64, after: f64) -> f64 {
    if before == 0.0 {
        0.0
    } else {
        1.0 - after / before
    }
}

/// Automatic deringing of a scalar expansion in place (module docs). Errors if the mean
/// (`c_00`) is negative: no DC-preserving window can make such a function non-negative.
pub fn dering(coeffs: &mut [f64], opts: &DeringOptions) -> Result<DeringReport<f64>, ShError> {
    check_scalar("SH coefficients", coeffs)?;
    let mut chans = vec![coeffs.to_vec()];
    let r = dering_channels(&mut chans, &[1.0], opts)?;
    coeffs.copy_from_slice(&chans[0]);
    Ok(DeringReport {
        window: r.window,
        min_before: r.min_before[0],
        min_after: r.min_after[0],
        dominant_dir: r.dominant_dir,
        value_before: r.value_before[0],
        value_after: r.value_after[0],
        irradiance_before: r.irradiance_before[0],
        irradiance_after: r.irradiance_after[0],
        dc_change: r.dc_change[0],
        energy_before: r.energy_before[0],
        energy_after: r.energy_after[0],
        l2_change: r.l2_change[0],
        iterations: r.iterations,
    })
}

/// Automatic deringing of an RGB expansion in place: one window for all channels, every channel
/// non-negative afterwards. Errors if any channel's mean is negative.
pub fn dering_rgb(
    coeffs: &mut [[f64; 3]],
    opts: &DeringOptions,
) -> Result<DeringReport<[f64; 3]>, ShError> {
    check_rgb("RGB SH coefficients", coeffs)?;
    let mut chans = rgb::split(coeffs);
    // Rec. 709 luminance weights for the dominant direction.
    let r = dering_channels(&mut chans, &[0.2126, 0.7152, 0.0722], opts)?;
    if r.window != Window::Identity {
        coeffs.copy_from_slice(&rgb::merge(&chans));
    }
    let a = |v: &Vec<f64>| [v[0], v[1], v[2]];
    Ok(DeringReport {
        window: r.window,
        min_before: a(&r.min_before),
        min_after: a(&r.min_after),
        dominant_dir: r.dominant_dir,
        value_before: a(&r.value_before),
        value_after: a(&r.value_after),
        irradiance_before: a(&r.irradiance_before),
        irradiance_after: a(&r.irradiance_after),
        dc_change: a(&r.dc_change),
        energy_before: a(&r.energy_before),
        energy_after: a(&r.energy_after),
        l2_change: a(&r.l2_change),
        iterations: r.iterations,
    })
}

/// Channel-generic deringing; `weights` combine channels for the dominant direction.
fn dering_channels(
    chans: &mut [Vec<f64>],
    weights: &[f64],
    opts: &DeringOptions,
) -> Result<DeringReport<Vec<f64>>, ShError> {
    if !(opts.width_rel_tol > 0.0 && opts.width_rel_tol < 1.0) {
        return Err(ShError::Invalid(format!(
            "dering width_rel_tol {} must be in (0, 1)",
            opts.width_rel_tol
        )));
    }
    let bands = super::bands_of_len(chans[0].len()).expect("checked by the caller");
    let k = chans.len();
    let finder = SphereMinFinder::new(bands, chans)?;
    let ones = vec![1.0; bands];
    let min_before = finder.minimum_unchecked(&ones, None);
    let dominant_dir = dominant_direction(chans, weights, &finder);
    let a = clamped_cosine_band_factors(bands);
    let y_dom = super::eval_basis_f64(bands, dominant_dir);
    let irradiance = |c: &[f64]| -> f64 {
        let mut e = c.to_vec();
        apply_band_factors_unchecked(&a, &mut e);
        dot_unchecked(&e, &y_dom)
    };
    let irradiance_before: Vec<f64> = chans.iter().map(|c| irradiance(c)).collect();
    let value_before: Vec<f64> = chans.iter().map(|c| dot_unchecked(c, &y_dom)).collect();
    let energy = |c: &[f64]| c.iter().map(|v| v * v).sum::<f64>();
    let energy_before: Vec<f64> = chans.iter().map(|c| energy(c)).collect();

    if min_before.iter().all(|m| m.value >= 0.0) {
        // Does not ring: leave it bit-identical.
        return Ok(DeringReport {
            window: Window::Identity,
            min_before: min_before.iter().map(|m| m.value).collect(),
            min_after: min_before.iter().map(|m| m.value).collect(),
            dominant_dir,
            value_before: value_before.clone(),
            value_after: value_before,
            irradiance_before: irradiance_before.clone(),
            irradiance_after: irradiance_before,
            dc_change: vec![0.0; k],
            energy_before: energy_before.clone(),
            energy_after: energy_before,
            l2_change: vec![0.0; k],
            iterations: 0,
        });
    }
    if let Some(c) = chans.iter().position(|c| c[0] < 0.0) {
        return Err(ShError::Invalid(format!(
            "cannot dering: channel {c} has a negative mean (c_00 = {}); no DC-preserving window \
             makes it non-negative",
            chans[c][0]
        )));
    }

    let y00 = 0.5 / PI.sqrt();
    let (w_good, min_good, iterations) = {
        let mut feasible = Feasibility::new(&finder, chans, opts.family);
        widest_feasible(&mut feasible, opts, bands)
    };
    let window = opts.family.with_width(w_good);
    let factors = window.factors(bands)?;
    let before: Vec<Vec<f64>> = chans.to_vec();
    for c in chans.iter_mut() {
        apply_band_factors_unchecked(&factors, c);
    }
    let min_after = match min_good {
        Some(m) => m.iter().map(|m| m.value).collect(),
        // Only the DC term survives: the function is the constant mean.
        None => chans.iter().map(|c| c[0] * y00).collect(),
    };
    Ok(DeringReport {
        window,
        min_before: min_before.iter().map(|m| m.value).collect(),
        min_after,
        dominant_dir,
        value_before,
        value_after: chans.iter().map(|c| dot_unchecked(c, &y_dom)).collect(),
        irradiance_before,
        irradiance_after: chans.iter().map(|c| irradiance(c)).collect(),
        dc_change: chans
            .iter()
            .zip(&before)
            .map(|(a, b)| a[0] - b[0])
            .collect(),
        energy_before,
        energy_after: chans.iter().map(|c| energy(c)).collect(),
        l2_change: chans
            .iter()
            .zip(&before)
            .map(|(a, b)| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect(),
        iterations,
    })
}

/// The feasibility test of a window width: every channel's windowed minimum clears its margin.
struct Feasibility<'a> {
    finder: &'a SphereMinFinder,
    chans: &'a [Vec<f64>],
    family: WindowFamily,
    bands: usize,
    /// Accept a window only if its minimum clears a margin of 1e-10 of the channel's mean: the
    /// search ends strictly inside the feasible set, so no rounding in a later evaluation can
    /// show a negative value. The DC-only window (value = mean >= 0) is feasible by
    /// construction.
    margins: Vec<f64>,
    /// Witnesses: (channel, direction) pairs where an earlier, weaker window was negative. Most
    /// steps of the scan are decided by one of them at O(n²) cost instead of a grid pass.
    witnesses: Vec<(usize, [f64; 3])>,
    y: Vec<f64>,
}

impl<'a> Feasibility<'a> {
    fn new(finder: &'a SphereMinFinder, chans: &'a [Vec<f64>], family: WindowFamily) -> Self {
        let bands = finder.bands;
        let y00 = 0.5 / PI.sqrt();
        Feasibility {
            finder,
            chans,
            family,
            bands,
            margins: chans.iter().map(|c| 1e-10 * c[0] * y00).collect(),
            witnesses: Vec::new(),
            y: vec![0.0; bands * bands],
        }
    }

    /// The channels' minima under the window of width `w` if all clear their margins.
    fn check(&mut self, w: f64) -> Option<Vec<SphereMin>> {
        let bands = self.bands;
        let f = self
            .family
            .with_width(w)
            .factors(bands)
            .expect("width >= 0");
        for (j, &(c, d)) in self.witnesses.iter().enumerate() {
            self.finder.ev.eval_unit_unchecked(d, &mut self.y);
            let v: f64 = (0..bands)
                .map(|l| {
                    f[l] * dot_unchecked(
                        &self.chans[c][l * l..(l + 1) * (l + 1)],
                        &self.y[l * l..(l + 1) * (l + 1)],
                    )
                })
                .sum();
            if v < self.margins[c] {
                self.witnesses[..=j].rotate_right(1); // most recent success first
                return None;
            }
        }
        let m = self.finder.minimum_unchecked(&f, Some(&self.margins));
        let mut ok = true;
        for (c, (m, &g)) in m.iter().zip(&self.margins).enumerate() {
            if m.value < g {
                ok = false;
                self.witnesses.insert(0, (c, m.dir));
            }
        }
        self.witnesses.truncate(8);
        ok.then_some(m)
    }
}

/// The widest feasible width of the family (to `width_rel_tol`), its minima (`None` for the
/// DC-only end) and the widths tried.
fn widest_feasible(
    feasible: &mut Feasibility,
    opts: &DeringOptions,
    bands: usize,
) -> (f64, Option<Vec<SphereMin>>, usize) {
    // Invariant: `w_bad` (wider) is infeasible, `w_good` (narrower) is feasible, `min_good` its
    // minima (`None` for the DC-only end, feasible by construction).
    let mut iterations = 0;
    let w_dc = opts.family.dc_only_width();
    let (mut w_bad, mut w_good, mut min_good) = (f64::INFINITY, w_dc, None);
    let mut w = 64.0 * bands as f64;
    // Scan down to the DC end. The Gaussian only reaches it at w = 0; stop at 0.06, where
    // w_1 = e^-555, and fall back to exactly DC-only if nothing wider was feasible (no bisection
    // below: it could only find factors of ~1e-241 and subnormals).
    let w_stop = w_dc.max(0.06);
    while w > w_stop {
        iterations += 1;
        if let Some(m) = feasible.check(w) {
            (w_good, min_good) = (w, Some(m));
            break;
        }
        w_bad = w;
        w /= 1.05;
    }
    if w_bad == f64::INFINITY {
        // Already the widest scanned window works: widen until one fails (or give up at a width
        // whose factors equal 1 to rounding, ~1e8 n).
        let mut w = 2.0 * w_good;
        while w < 1e8 * bands as f64 {
            iterations += 1;
            match feasible.check(w) {
                Some(m) => (w_good, min_good) = (w, Some(m)),
                None => {
                    w_bad = w;
                    break;
                }
            }
            w *= 2.0;
        }
    }
    while w_bad.is_finite()
        && w_good > 0.0
        && w_bad - w_good > opts.width_rel_tol * w_bad
        && iterations < 1000
    {
        let w = 0.5 * (w_bad + w_good);
        iterations += 1;
        match feasible.check(w) {
            Some(m) => (w_good, min_good) = (w, Some(m)),
            None => w_bad = w,
        }
    }
    (w_good, min_good, iterations)
}

/// Optimal linear direction of the weighted channel sum, or the grid maximum if band 1 is zero.
fn dominant_direction(chans: &[Vec<f64>], weights: &[f64], finder: &SphereMinFinder) -> [f64; 3] {
    let bands = finder.bands;
    if bands >= 2 {
        // y_1,-1 ∝ -y, y_10 ∝ z, y_11 ∝ -x (Condon-Shortley phase).
        let mut d = [0.0; 3];
        for (c, w) in chans.iter().zip(weights) {
            d[0] -= w * c[3];
            d[1] -= w * c[1];
            d[2] += w * c[2];
        }
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 0.0 && n.is_finite() {
            return [d[0] / n, d[1] / n, d[2] / n];
        }
    }
    let neg: Vec<Vec<f64>> = chans
        .iter()
        .zip(weights)
        .map(|(c, w)| c.iter().map(|v| -w * v).collect())
        .collect();
    let lum: Vec<f64> = (0..chans[0].len())
        .map(|i| neg.iter().map(|c| c[i]).sum())
        .collect();
    let values = finder.grid_values_of(&lum);
    let i = values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .unwrap_or(0);
    finder.grid[i]
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the formulas
mod tests {
    use super::*;
    use crate::sh::eval_basis_f64;
    use crate::sh::expansion::tests::sphere_quadrature;
    use crate::sh::expansion::{reconstruct, reconstruct_rgb_batch};
    use crate::sh::legendre::legendre_all;
    use crate::sh::sphere_min::sphere_min;
    use crate::sh::sphere_min::tests::{grid_min, latlong, SUN};
    use crate::sh::zonal::{directional_light, directional_light_rgb, irradiance, irradiance_rgb};
    use glam::DVec3;

    /// Minimum over x = cos γ ∈ [-1, 1] (20001 points) of the function with band factors `b_l`
    /// about an axis, `Σ_l b_l (2l+1)/4π P_l(x)` (addition theorem): an exact 1D reduction of a
    /// zonal function, independent of the sphere search.
    fn zonal_profile_min(band_factors: &[f64]) -> f64 {
        (0..=20000)
            .map(|i| {
                let x = -1.0 + i as f64 / 10000.0;
                legendre_all(band_factors.len(), x)
                    .iter()
                    .enumerate()
                    .map(|(l, p)| band_factors[l] * (2 * l + 1) as f64 / (4.0 * PI) * p)
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Dering `e`, then verify: non-negative on an independent lat-long grid and (for a sun, a
    /// function zonal about SUN) on the exact 1D profile; DC bit-identical; the width is minimal
    /// (2% wider goes negative on the profile). Returns the report and the deringed coefficients.
    fn check_sun_dering(
        e: &[f64],
        bands: usize,
        family: WindowFamily,
    ) -> (DeringReport<f64>, Vec<f64>) {
        let mut c = e.to_vec();
        let opts = DeringOptions {
            family,
            ..Default::default()
        };
        let r = dering(&mut c, &opts).unwrap();
        assert!(r.min_before < 0.0 && r.window != Window::Identity);
        assert!(r.min_after >= 0.0);
        assert_eq!(c[0].to_bits(), e[0].to_bits());
        assert_eq!(r.dc_change, 0.0);
        let g = grid_min(&c, &latlong(200));
        assert!(g >= 0.0, "{bands} bands: independent grid min {g}");
        // `e` is zonal about SUN, e_lm = b_l y_lm(SUN) (b_l = A_l for irradiance, 1 for
        // radiance): recover b_l, window it, and check the exact 1D profile.
        let y = eval_basis_f64(bands, SUN);
        let w = r.window.factors(bands).unwrap();
        let b0: Vec<f64> = (0..bands)
            .map(|l| {
                // e_lm = b_l y_lm(SUN) for every m; pick the largest |y| for conditioning.
                let i = (l * l..(l + 1) * (l + 1))
                    .max_by(|&a, &b| y[a].abs().total_cmp(&y[b].abs()))
                    .unwrap();
                e[i] / y[i]
            })
            .collect();
        let b: Vec<f64> = b0.iter().zip(&w).map(|(b, w)| b * w).collect();
        let pmin = zonal_profile_min(&b);
        assert!(pmin >= 0.0, "{bands} bands: profile min {pmin}");
        let wider = family
            .with_width(r.window.width().unwrap() * 1.02)
            .factors(bands)
            .unwrap();
        let bw: Vec<f64> = b0.iter().zip(&wider).map(|(b, w)| b * w).collect();
        assert!(
            zonal_profile_min(&bw) < 0.0,
            "{bands} bands: window not minimal"
        );
        (r, c)
    }

    #[test]
    fn dering_3_band_sun() {
        let e = irradiance(&directional_light(3, SUN, 1.0).unwrap()).unwrap();
        let (r, c) = check_sun_dering(&e, 3, WindowFamily::Gaussian);
        assert!((r.min_before + 19.0 / 480.0).abs() < 1e-14);
        assert!(
            r.min_after >= 0.0 && r.min_after < 1e-4,
            "min after {}",
            r.min_after
        );
        // Dominant direction is the sun; E_before(sun) = 1/4 + 1/2 + 5/16 = 17/16.
        assert!((DVec3::from(r.dominant_dir).dot(DVec3::from(SUN)) - 1.0).abs() < 1e-15);
        assert!((r.value_before - 17.0 / 16.0).abs() < 1e-14);
        check_report(&e, &c, &r);
        // Peak loss per family. The widths are pinned to 2% by check_sun_dering; the losses agree
        // to 1e-3 with an independent 1D bisection on the 2001-point profile (scratch script).
        // Measured: Gaussian 0.2058 (w 3.277), Hann 0.5294 (w 2.000), Lanczos 0.5294 (w 1.657),
        // sinc⁴ 0.4927 (w 3.314): the compact windows must cut band 2 almost entirely.
        assert!(
            (r.value_loss() - 0.2058).abs() < 1e-3,
            "Gaussian loss {}",
            r.value_loss()
        );
        for (fam, loss) in [
            (WindowFamily::Hann, 0.5294),
            (WindowFamily::Lanczos, 0.5294),
            (WindowFamily::Sinc4, 0.4927),
        ] {
            let (r2, c2) = check_sun_dering(&e, 3, fam);
            check_report(&e, &c2, &r2);
            assert!(
                (r2.value_loss() - loss).abs() < 2e-3,
                "{fam:?}: loss {}",
                r2.value_loss()
            );
            assert!(r2.value_loss() > r.value_loss());
        }
    }

    #[test]
    fn dering_suns_at_higher_bands() {
        // Measured peak losses of the Gaussian window on the sun's irradiance: 5 bands 0.1769,
        // 9 bands 0.1192, 17 bands 0.0727 (same independent 1D check as above).
        for (bands, loss) in [(5, 0.1769), (9, 0.1192), (17, 0.0727)] {
            let l = directional_light(bands, SUN, 1.0).unwrap();
            let e = irradiance(&l).unwrap();
            let (r, c) = check_sun_dering(&e, bands, WindowFamily::Gaussian);
            check_report(&e, &c, &r);
            assert!(
                (r.value_loss() - loss).abs() < 1e-3,
                "{bands} bands: loss {}",
                r.value_loss()
            );
            if bands == 9 {
                // The compact windows cost ~4x more (module docs): Hann 0.4931, sinc⁴ 0.4535.
                for (fam, l2) in [(WindowFamily::Hann, 0.4931), (WindowFamily::Sinc4, 0.4535)] {
                    let (r2, _) = check_sun_dering(&e, bands, fam);
                    assert!(
                        (r2.value_loss() - l2).abs() < 2e-3,
                        "{fam:?}: {}",
                        r2.value_loss()
                    );
                }
            }
            // Radiance of a sun (a truncated delta) rings much harder; once it is non-negative,
            // its irradiance is the exact irradiance of a non-negative function, so >= 0 too.
            let (r, c) = check_sun_dering(&l, bands, WindowFamily::Gaussian);
            check_report(&l, &c, &r);
            let g = grid_min(&irradiance(&c).unwrap(), &latlong(100));
            assert!(
                g >= 0.0,
                "{bands} bands: irradiance of deringed radiance {g}"
            );
        }
        // Tiny ringing: a 9-band sun irradiance lifted so its minimum is -1e-7. The window is
        // barely there (the search widens beyond 64 n if needed) and costs little.
        let mut e = irradiance(&directional_light(9, SUN, 1.0).unwrap()).unwrap();
        let m = sphere_min(&e).unwrap().value;
        e[0] += (-m - 1e-7) * (4.0 * PI).sqrt();
        let (r, c) = check_sun_dering(&e, 9, WindowFamily::Gaussian);
        check_report(&e, &c, &r);
        assert!(
            (r.min_before + 1e-7).abs() < 1e-12,
            "min before {}",
            r.min_before
        );
        // Measured: width 3546 (> 64 n, so the widening branch ran), loss 5.9e-8.
        assert!(r.window.width().unwrap() > 64.0 * 9.0, "{:?}", r.window);
        assert!(r.value_loss() < 1e-6, "loss {}", r.value_loss());
    }

    /// The report's costs against their definitions: DC untouched, energy Σ w_l² E_l, L² change
    /// √(Σ (1-w_l)² E_l) (Parseval), and the values at the dominant direction.
    fn check_report(before: &[f64], after: &[f64], r: &DeringReport<f64>) {
        let bands = bands_of(before);
        let w = r.window.factors(bands).unwrap();
        let eb = crate::sh::expansion::band_energy(before).unwrap();
        let energy: f64 = eb.iter().zip(&w).map(|(e, w)| e * w * w).sum();
        let l2: f64 = eb
            .iter()
            .zip(&w)
            .map(|(e, w)| e * (1.0 - w) * (1.0 - w))
            .sum::<f64>()
            .sqrt();
        assert!((r.energy_before - eb.iter().sum::<f64>()).abs() < 1e-13 * r.energy_before);
        assert!((r.energy_after - energy).abs() < 1e-13 * r.energy_before);
        assert!((r.l2_change - l2).abs() < 1e-13 * r.energy_before.sqrt());
        assert_eq!(r.dc_change, 0.0);
        let va = reconstruct(after, r.dominant_dir).unwrap();
        assert!((r.value_after - va).abs() < 1e-14 * r.value_before.abs().max(1.0));
        let ia = reconstruct(&irradiance(after).unwrap(), r.dominant_dir).unwrap();
        assert!((r.irradiance_after - ia).abs() < 1e-14 * r.irradiance_before.abs().max(1.0));
    }

    fn bands_of(c: &[f64]) -> usize {
        crate::sh::bands_of_len(c.len()).unwrap()
    }

    #[test]
    fn rgb_dering_and_untouched_probes() {
        // Sun (coloured) plus a dim sky: one window, every channel non-negative.
        let bands = 7;
        let mut p =
            irradiance_rgb(&directional_light_rgb(bands, SUN, [1.0, 0.8, 0.3]).unwrap()).unwrap();
        p[0][2] += 0.05;
        let before = p.clone();
        let r = dering_rgb(&mut p, &DeringOptions::default()).unwrap();
        assert!(r.window != Window::Identity);
        let dirs = latlong(150);
        let mut out = vec![[0.0; 3]; dirs.len()];
        reconstruct_rgb_batch(&p, &dirs, &mut out).unwrap();
        for k in 0..3 {
            let m = out.iter().map(|v| v[k]).fold(f64::INFINITY, f64::min);
            assert!(m >= 0.0 && r.min_after[k] >= 0.0, "channel {k}: {m}");
            assert_eq!(p[0][k].to_bits(), before[0][k].to_bits());
        }
        // Green is 0.8 × red and rings the same; the sky lifts blue. The common window is the
        // one red needs alone (up to the bisection tolerance): the worst channel decides.
        assert!(r.min_before[0] < 0.0 && r.min_before[0] < r.min_before[2]);
        let mut red: Vec<f64> = before.iter().map(|c| c[0]).collect();
        let rr = dering(&mut red, &DeringOptions::default()).unwrap();
        let (wr, w) = (rr.window.width().unwrap(), r.window.width().unwrap());
        assert!((wr - w).abs() <= 2e-4 * w, "red alone {wr}, rgb {w}");
        assert!(r.dc_change == [0.0; 3] && r.value_loss()[0] > 0.0);
        assert!((r.value_loss()[0] - rr.value_loss()).abs() < 1e-3);

        // A non-ringing probe: (1.1 + ω·d)², non-negative degree 2, projected exactly.
        let q = sphere_quadrature(4);
        let mut c = vec![0.0; 9];
        for (d, w) in &q {
            let y = eval_basis_f64(3, *d);
            let f = (1.1 + DVec3::from(*d).dot(DVec3::from(SUN))).powi(2);
            for i in 0..9 {
                c[i] += w * f * y[i];
            }
        }
        let c0 = c.clone();
        let r = dering(&mut c, &DeringOptions::default()).unwrap();
        assert_eq!(r.window, Window::Identity);
        assert!((r.min_before - 0.01).abs() < 1e-12, "min {}", r.min_before);
        assert!(c.iter().zip(&c0).all(|(a, b)| a.to_bits() == b.to_bits()));
        let mut rgb: Vec<[f64; 3]> = c0.iter().map(|&v| [v, 0.5 * v, 2.0 * v]).collect();
        let rgb0 = rgb.clone();
        let r = dering_rgb(&mut rgb, &DeringOptions::default()).unwrap();
        assert_eq!(r.window, Window::Identity);
        assert!(rgb
            .iter()
            .zip(&rgb0)
            .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits)));

        // Negative mean cannot be deringed; bad options are errors.
        let mut neg: Vec<f64> = c0.iter().map(|v| -v).collect();
        assert!(dering(&mut neg, &DeringOptions::default()).is_err());
        let bad = DeringOptions {
            width_rel_tol: 0.0,
            ..Default::default()
        };
        assert!(dering(&mut c, &bad).is_err());
        assert!(dering(&mut [f64::NAN; 4], &DeringOptions::default()).is_err());
        assert!(sphere_min(&vec![0.0; 257 * 257]).is_err());
        // Degenerate inputs: one band (a constant), all zeros. Untouched, min = c_00 y_00.
        let mut one = [2.0];
        let r = dering(&mut one, &DeringOptions::default()).unwrap();
        assert!(r.window == Window::Identity && one == [2.0]);
        assert!((r.min_before - 1.0 / PI.sqrt()).abs() < 1e-15);
        assert!(dering(&mut [-1.0], &DeringOptions::default()).is_err());
        let mut zeros = [0.0; 9];
        let r = dering(&mut zeros, &DeringOptions::default()).unwrap();
        assert!(r.window == Window::Identity && r.min_after == 0.0);
        // Zero mean but not zero: only the DC-only end (f = 0) is non-negative.
        for family in [WindowFamily::Gaussian, WindowFamily::Hann] {
            let mut z = [0.0, 0.0, 1.0, 0.0];
            let r = dering(
                &mut z,
                &DeringOptions {
                    family,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(
                r.min_after >= 0.0 && z == [0.0; 4],
                "{family:?}: {z:?} {r:?}"
            );
        }
    }
}
