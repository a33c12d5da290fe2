//! Zonal harmonics (ZH): functions symmetric about an axis, rotation to any axis, convolution,
//! and the standard lobes (clamped cosine, cosine power / normalised Phong, cap, delta).
//!
//! # Conventions
//!
//! A **ZH vector** `z` (length `bands`, index `l`) holds the SH coefficients `z_l = f_l0` of a
//! function `g(ω·ẑ)` symmetric about `+z`, in the orthonormal basis of [`crate::sh`]:
//! `z_l = 2π ∫_{-1}^{1} g(t) y_l0(t) dt`, `y_l0(t) = √((2l+1)/4π) P_l(t)`.
//!
//! **Band factors** `A_l = √(4π/(2l+1)) z_l` are the same kernel in the form convolution uses
//! (Funk-Hecke): `(h ⋆ f)_lm = A_l f_lm` where `(h ⋆ f)(n) = ∫ h(n·ω) f(ω) dω`.
//!
//! - Rotation of a lobe to the unit axis `d`: `f_lm = √(4π/(2l+1)) z_l y_lm(d)`.
//! - Irradiance from radiance (Ramamoorthi & Hanrahan 2001, "An efficient representation for
//!   irradiance environment maps"): `E_lm = A_l L_lm` with the clamped-cosine factors `A_l`
//!   ([`clamped_cosine_band_factors`]; the paper's `Â_l`, its `A_l` being our ZH coefficients),
//!   `E(n) = ∫ L(ω) max(n·ω, 0) dω`.
//! - A directional light ("sun") of intensity `I` (irradiance `I` at normal incidence) is
//!   `I δ(ω - d)` with coefficients `I y_lm(d)` ([`directional_light`]). Its irradiance is
//!   zonal about `d`, `E(x) = Σ_l A_l (2l+1)/4π P_l(x)` with `x = n·d` (addition theorem); at
//!   3 bands (`A_0 = π`, `A_1 = 2π/3`, `A_2 = π/4`) `E(x) = 1/4 + x/2 + (5/32)(3x²-1)`, whose
//!   minimum `-19/480` at `x = -8/15` is the classic ringing of a truncated sun.

use super::expansion::{check_rgb, check_scalar};
use super::{rgb, Evaluator64, ShError};
use std::f64::consts::PI;

fn check_bands(bands: usize) -> Result<(), ShError> {
    if bands == 0 {
        return Err(ShError::BadBands(0));
    }
    Ok(())
}

/// `√(4π/(2l+1))`, the factor between ZH coefficients and band factors.
#[inline]
fn zh_scale(l: usize) -> f64 {
    (4.0 * PI / (2 * l + 1) as f64).sqrt()
}

/// Band factors `A_l = √(4π/(2l+1)) z_l` of a ZH vector.
pub fn zh_to_band_factors(zh: &[f64]) -> Vec<f64> {
    zh.iter()
        .enumerate()
        .map(|(l, z)| zh_scale(l) * z)
        .collect()
}

/// ZH vector `z_l = A_l / √(4π/(2l+1))` of band factors (inverse of [`zh_to_band_factors`]).
pub fn band_factors_to_zh(factors: &[f64]) -> Vec<f64> {
    factors
        .iter()
        .enumerate()
        .map(|(l, a)| a / zh_scale(l))
        .collect()
}

fn check_zh(what: &'static str, zh: &[f64]) -> Result<usize, ShError> {
    if zh.is_empty() {
        return Err(ShError::BadBands(0));
    }
    if let Some(i) = zh.iter().position(|v| !v.is_finite()) {
        return Err(ShError::Invalid(format!(
            "{what}: band {i} ({}) is not finite",
            zh[i]
        )));
    }
    Ok(zh.len())
}

/// Rotates the ZH lobe `zh` (bands = `zh.len()`) to the axis `axis` (normalised; zero or
/// non-finite is an error): `f_lm = √(4π/(2l+1)) z_l y_lm(axis)`, `bands²` coefficients.
pub fn rotate_zonal(zh: &[f64], axis: [f64; 3]) -> Result<Vec<f64>, ShError> {
    let bands = check_zh("ZH coefficients", zh)?;
    let ev = Evaluator64::new(bands)?;
    let mut y = vec![0.0; ev.len()];
    ev.eval(axis, &mut y)?;
    for (l, &z) in zh.iter().enumerate() {
        let s = zh_scale(l) * z;
        for v in &mut y[l * l..(l + 1) * (l + 1)] {
            *v *= s;
        }
    }
    Ok(y)
}

/// RGB twin of [`rotate_zonal`]: lobe `zh[l]` = `(r, g, b)` ZH coefficients of band `l`.
pub fn rotate_zonal_rgb(zh: &[[f64; 3]], axis: [f64; 3]) -> Result<Vec<[f64; 3]>, ShError> {
    if zh.is_empty() {
        return Err(ShError::BadBands(0));
    }
    if let Some(i) = zh.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
        return Err(ShError::Invalid(format!(
            "RGB ZH coefficients: band {i} is not finite"
        )));
    }
    let [r, g, b] = rgb::split(zh);
    Ok(rgb::merge(&[
        rotate_zonal(&r, axis)?,
        rotate_zonal(&g, axis)?,
        rotate_zonal(&b, axis)?,
    ]))
}

/// Convolves `coeffs` in place with the ZH kernel `kernel` (a ZH vector, at least as many bands
/// as `coeffs`; extra bands are ignored): `(h ⋆ f)_lm = √(4π/(2l+1)) h_l f_lm`.
pub fn convolve(kernel: &[f64], coeffs: &mut [f64]) -> Result<(), ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    let factors = kernel_factors(kernel, bands)?;
    apply_band_factors_unchecked(&factors, coeffs);
    Ok(())
}

/// RGB twin of [`convolve`] (one kernel for all channels).
pub fn convolve_rgb(kernel: &[f64], coeffs: &mut [[f64; 3]]) -> Result<(), ShError> {
    let bands = check_rgb("RGB SH coefficients", coeffs)?;
    kernel_factors(kernel, bands)?;
    rgb::map_in_place(coeffs, |c| convolve(kernel, c))
}

fn kernel_factors(kernel: &[f64], bands: usize) -> Result<Vec<f64>, ShError> {
    check_zh("ZH kernel", kernel)?;
    if kernel.len() < bands {
        return Err(ShError::BadLength {
            what: "ZH kernel (bands)",
            expected: bands,
            got: kernel.len(),
        });
    }
    Ok(zh_to_band_factors(&kernel[..bands]))
}

/// `c_lm *= factors[l]` for every band of `coeffs` (`factors.len() >= bands`).
pub(crate) fn apply_band_factors_unchecked(factors: &[f64], coeffs: &mut [f64]) {
    let mut l = 0;
    let mut end = 1;
    for (i, c) in coeffs.iter_mut().enumerate() {
        if i == end {
            l += 1;
            end = (l + 1) * (l + 1);
        }
        *c *= factors[l];
    }
}

/// Clamped-cosine band factors `A_l`, `l = 0..bands-1`, for any band count (Ramamoorthi &
/// Hanrahan 2001, their `Â_l`): `A_0 = π`, `A_1 = 2π/3`, `A_l = 0` for odd `l >= 3`, `A_2 = π/4` and
/// `A_{l+2} = A_l r_l` with `r_l = -(l-1)/(l+4)` for even `l`.
///
/// The ratio recurrence is equivalent to the closed form
/// `A_l = 2π (-1)^(l/2-1) / ((l+2)(l-1)) · l!/(2^l ((l/2)!)²)` but has no factorials (which
/// overflow from l ≈ 170 in f64) and no cancellation: each step is one multiplication by a
/// factor of modulus < 1, so the relative error grows like `l·ε` and `|A_l| ~ l^-2.5` never
/// overflows or underflows for any practical band count. `bands == 0` gives an empty vector.
pub fn clamped_cosine_band_factors(bands: usize) -> Vec<f64> {
    let mut a = vec![0.0; bands];
    for l in 0..bands {
        a[l] = match l {
            0..=2 => clamped_cosine_band(l),
            _ if l % 2 == 1 => 0.0,
            _ => a[l - 2] * band_ratio(l - 2),
        };
    }
    a
}

/// The clamped-cosine band factor `A_l` of one band (see [`clamped_cosine_band_factors`]; the
/// same products, so the same bits).
pub fn clamped_cosine_band(l: usize) -> f64 {
    match l {
        0 => PI,
        1 => 2.0 * PI / 3.0,
        _ if l % 2 == 1 => 0.0,
        _ => {
            let mut a = PI / 4.0;
            let mut k = 2;
            while k < l {
                a *= band_ratio(k);
                k += 2;
            }
            a
        }
    }
}

/// `A_{k+2} / A_k = -(k-1)/(k+4)` for even `k >= 2`.
#[inline]
fn band_ratio(k: usize) -> f64 {
    -((k - 1) as f64) / ((k + 4) as f64)
}

/// ZH vector of the clamped cosine `max(cos θ, 0)` (see [`clamped_cosine_band_factors`]).
pub fn clamped_cosine_zh(bands: usize) -> Vec<f64> {
    band_factors_to_zh(&clamped_cosine_band_factors(bands))
}

/// Irradiance coefficients from radiance coefficients: `E_lm = A_l L_lm` (Ramamoorthi &
/// Hanrahan 2001). Reconstructing `E` at a normal `n` gives `∫ L(ω) max(n·ω, 0) dω`; a constant
/// radiance `L` gives `E = π L`.
pub fn irradiance(radiance: &[f64]) -> Result<Vec<f64>, ShError> {
    let bands = check_scalar("radiance SH coefficients", radiance)?;
    let mut e = radiance.to_vec();
    apply_band_factors_unchecked(&clamped_cosine_band_factors(bands), &mut e);
    Ok(e)
}

/// RGB twin of [`irradiance`].
pub fn irradiance_rgb(radiance: &[[f64; 3]]) -> Result<Vec<[f64; 3]>, ShError> {
    check_rgb("RGB radiance SH coefficients", radiance)?;
    rgb::map(radiance, irradiance)
}

/// ZH vector of a delta lobe `δ(ω - ẑ)` (unit integral): `z_l = y_l0(ẑ) = √((2l+1)/4π)`.
/// Rotated to `d` it gives `y_lm(d)`, the projection of a unit directional light.
pub fn delta_zh(bands: usize) -> Result<Vec<f64>, ShError> {
    check_bands(bands)?;
    Ok((0..bands)
        .map(|l| ((2 * l + 1) as f64 / (4.0 * PI)).sqrt())
        .collect())
}

/// A directional light of `intensity` (irradiance at normal incidence) from direction `dir`
/// (towards the light; normalised): coefficients `intensity · y_lm(dir)`, `bands²` of them.
pub fn directional_light(bands: usize, dir: [f64; 3], intensity: f64) -> Result<Vec<f64>, ShError> {
    check_bands(bands)?;
    if !intensity.is_finite() {
        return Err(ShError::Invalid(format!(
            "light intensity {intensity} is not finite"
        )));
    }
    let ev = Evaluator64::new(bands)?;
    let mut y = vec![0.0; ev.len()];
    ev.eval(dir, &mut y)?;
    y.iter_mut().for_each(|v| *v *= intensity);
    Ok(y)
}

/// RGB twin of [`directional_light`].
pub fn directional_light_rgb(
    bands: usize,
    dir: [f64; 3],
    intensity: [f64; 3],
) -> Result<Vec<[f64; 3]>, ShError> {
    if !intensity.iter().all(|v| v.is_finite()) {
        return Err(ShError::Invalid(format!(
            "light intensity {intensity:?} is not finite"
        )));
    }
    Ok(rgb::merge(&[
        directional_light(bands, dir, intensity[0])?,
        directional_light(bands, dir, intensity[1])?,
        directional_light(bands, dir, intensity[2])?,
    ]))
}

/// ZH vector of the indicator of a spherical cap of half-angle `half_angle` (radians, in
/// `[0, π]`) around `+z`: `z_l = √(π/(2l+1)) (P_{l-1}(t) - P_{l+1}(t))`, `t = cos α`,
/// `P_{-1} = 1`. `z_0 √(4π)` is the cap's solid angle `2π(1 - cos α)`.
///
/// Evaluated without the cancellation that form has for small caps (where `P_{l±1}(t) ≈ 1`):
/// `1 - t = 2 sin²(α/2)` and, for `l >= 1`, the Legendre identity
/// `P_{l-1}(t) - P_{l+1}(t) = (2l+1)/(l(l+1)) (1-t²) P'_l(t)` with `1-t² = sin²α` and `P'_l` from
/// the cancellation-free recurrence `P'_{l+1} = P'_{l-1} + (2l+1) P_l`. A cap of 1e-6 rad keeps
/// full relative precision (the direct form loses ~12 digits there).
pub fn cap_zh(bands: usize, half_angle: f64) -> Result<Vec<f64>, ShError> {
    check_bands(bands)?;
    if !(0.0..=PI).contains(&half_angle) {
        return Err(ShError::Invalid(format!(
            "cap half-angle {half_angle} is not in [0, π]"
        )));
    }
    let t = half_angle.cos();
    let s2 = half_angle.sin().powi(2);
    let mut z = Vec::with_capacity(bands);
    z.push(PI.sqrt() * 2.0 * (0.5 * half_angle).sin().powi(2));
    // P_l and P'_l for l = 0, 1, carried forward.
    let (mut p_prev, mut p) = (1.0, t); // P_{l-1}, P_l at l = 1
    let (mut dp_prev, mut dp) = (0.0, 1.0); // P'_{l-1}, P'_l at l = 1
    for l in 1..bands {
        let lf = l as f64;
        z.push((PI / (2.0 * lf + 1.0)).sqrt() * (2.0 * lf + 1.0) / (lf * (lf + 1.0)) * s2 * dp);
        let p_next = ((2.0 * lf + 1.0) * t * p - lf * p_prev) / (lf + 1.0);
        let dp_next = dp_prev + (2.0 * lf + 1.0) * p;
        (p_prev, p) = (p, p_next);
        (dp_prev, dp) = (dp, dp_next);
    }
    Ok(z)
}

/// `I_l(s) = ∫_0^1 t^s P_l(t) dt`, `l = 0..bands-1`, for real `s >= 0`.
///
/// Closed form (the Mellin transform of `P_l` on `[0, 1]`, DLMF §14.17, the `μ = 0` case of
/// `∫_0^1 x^σ (1-x²)^{μ/2} P_ν^{-μ}(x) dx`; with Legendre's duplication formula):
/// `I_l(s) = √π 2^{-s-1} Γ(s+1) / (Γ(1 + (s-l)/2) Γ((s+l+3)/2))`, whose ratio gives the
/// recurrence used here, `I_0 = 1/(s+1)`, `I_1 = 1/(s+2)`,
/// `I_{l+2} = I_l (s-l)/(s+l+3)`. For integer `s` it terminates (`I_l = 0` for `l > s`,
/// `l ≡ s mod 2`); for `s = 1` it is Ramamoorthi & Hanrahan's `A_l/(2π)`. Each step multiplies by
/// a factor of modulus < 1: stable, no overflow. Verified against quadrature in the tests.
fn cosine_power_moments(bands: usize, s: f64) -> Vec<f64> {
    let mut m = vec![0.0; bands];
    for l in 0..bands {
        m[l] = match l {
            0 => 1.0 / (s + 1.0),
            1 => 1.0 / (s + 2.0),
            _ => {
                let k = (l - 2) as f64;
                m[l - 2] * (s - k) / (s + k + 3.0)
            }
        };
    }
    m
}

fn check_exponent(s: f64) -> Result<(), ShError> {
    if !(s >= 0.0 && s.is_finite()) {
        return Err(ShError::Invalid(format!(
            "cosine exponent {s} must be finite and >= 0"
        )));
    }
    Ok(())
}

/// ZH vector of the clamped cosine power `max(cos θ, 0)^s`, real `s >= 0` (a cone/Phong lobe;
/// `s = 0` is the hemisphere, `s = 1` the clamped cosine):
/// `z_l = 2π √((2l+1)/4π) ∫_0^1 t^s P_l(t) dt` by a stable ratio recurrence (see the source).
/// Ramamoorthi & Hanrahan (2002, "Frequency space environment map rendering") use the Gaussian
/// approximation `A_l ≈ exp(-l²/2s)` of the normalised form; this is exact.
pub fn cosine_power_zh(bands: usize, s: f64) -> Result<Vec<f64>, ShError> {
    check_bands(bands)?;
    check_exponent(s)?;
    Ok(cosine_power_moments(bands, s)
        .iter()
        .enumerate()
        .map(|(l, i)| 2.0 * PI * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() * i)
        .collect())
}

/// ZH vector of the normalised Phong lobe `(s+1)/(2π) max(cos θ, 0)^s` (unit integral over the
/// sphere; tends to [`delta_zh`] as `s → ∞`). Its band factors start at `A_0 = 1`.
pub fn normalized_phong_zh(bands: usize, s: f64) -> Result<Vec<f64>, ShError> {
    let mut z = cosine_power_zh(bands, s)?;
    let k = (s + 1.0) / (2.0 * PI);
    z.iter_mut().for_each(|v| *v *= k);
    Ok(z)
}

/// Evaluates a ZH lobe at polar cosine `t = cos θ` from its axis: `Σ_l z_l √((2l+1)/4π) P_l(t)`.
pub fn eval_zonal(zh: &[f64], t: f64) -> Result<f64, ShError> {
    check_zh("ZH coefficients", zh)?;
    if !(-1.0..=1.0).contains(&t) {
        return Err(ShError::Invalid(format!(
            "polar cosine {t} is not in [-1, 1]"
        )));
    }
    let p = super::legendre::legendre_all(zh.len(), t);
    Ok(zh
        .iter()
        .zip(&p)
        .enumerate()
        .map(|(l, (z, p))| z * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() * p)
        .sum())
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the formulas
mod tests {
    use super::*;
    use crate::sh::expansion::tests::gauss_legendre;
    use crate::sh::expansion::{reconstruct, reconstruct_rgb};
    use crate::sh::legendre::legendre_p;
    use prt_test_support::Rng;

    /// Central binomial over 2^l, `l!/(2^l ((l/2)!)²) = Π_{k=1}^{l/2} (2k-1)/(2k)`.
    fn central_binomial_ratio(l: usize) -> f64 {
        (1..=l / 2)
            .map(|k| (2 * k - 1) as f64 / (2 * k) as f64)
            .product()
    }

    #[test]
    fn clamped_cosine_factors_match_closed_form() {
        let a = clamped_cosine_band_factors(2001);
        assert_eq!(&a[..5], &[PI, 2.0 * PI / 3.0, PI / 4.0, 0.0, -PI / 24.0]);
        for l in 0..=20usize {
            if l % 2 == 1 {
                assert!(l == 1 || a[l] == 0.0);
                continue;
            }
            if l == 0 {
                continue;
            }
            // Closed form with the exact integer central binomial (C(20,10) fits u64).
            let binom = (1..=l as u64).product::<u64>() as f64
                / ((1..=(l / 2) as u64).product::<u64>() as f64).powi(2);
            let sign = if (l / 2) % 2 == 1 { 1.0 } else { -1.0 };
            let closed =
                2.0 * PI * sign / (((l + 2) * (l - 1)) as f64) * binom / 2f64.powi(l as i32);
            // ~l roundings in the recurrence and a few in the closed form: 1e-14 relative.
            assert!(
                (a[l] - closed).abs() <= 1e-14 * closed.abs(),
                "l={l}: {} vs {closed}",
                a[l]
            );
        }
        // High bands: finite, decaying like l^-2.5. Against the closed form with the binomial as
        // a product (no factorials), 1e-12 relative up to l = 2000 (~2000 roundings each side).
        for l in (22..=2000usize).step_by(2) {
            let sign = if (l / 2) % 2 == 1 { 1.0 } else { -1.0 };
            let closed = 2.0 * PI * sign / (((l + 2) * (l - 1)) as f64) * central_binomial_ratio(l);
            assert!(a[l].is_finite() && a[l] != 0.0);
            assert!((a[l] - closed).abs() <= 1e-12 * closed.abs(), "l={l}");
        }
        // Asymptotics: l!/(2^l (l/2)!²) ~ √(2/(πl)), so |A_l| l^2.5 → 2√(2π) with O(1/l) error.
        let l = 2000.0f64;
        let scaled = a[2000].abs() * l.powf(2.5) / (2.0 * (2.0 * PI).sqrt());
        assert!(
            (scaled - 1.0).abs() < 2e-3,
            "|A_2000| l^2.5 / 2√(2π) = {scaled}"
        );
        assert!(a[1998].abs() > a[2000].abs());
    }

    #[test]
    fn cosine_power_matches_quadrature() {
        // 200-point Gauss-Legendre on [0, 1] for ∫ t^s P_l(t): exact for integer s (polynomial),
        // and for s = 2.5, 7.3 the t^s singularity in a high derivative at 0 limits it to ~1e-12.
        let gl = gauss_legendre(200);
        for &s in &[0.0, 1.0, 2.5, 7.3, 30.0] {
            let z = cosine_power_zh(24, s).unwrap();
            for (l, zl) in z.iter().enumerate() {
                let q: f64 = gl
                    .iter()
                    .map(|&(x, w)| {
                        let t = 0.5 * (x + 1.0);
                        0.5 * w * t.powf(s) * legendre_p(l, t)
                    })
                    .sum::<f64>()
                    * 2.0
                    * PI
                    * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
                assert!((zl - q).abs() < 1e-12, "s={s} l={l}: {zl} vs {q}");
            }
        }
        // s = 1 is the clamped cosine; s = 0 the hemisphere = cap of half-angle π/2.
        let c = cosine_power_zh(40, 1.0).unwrap();
        for (x, y) in c.iter().zip(clamped_cosine_zh(40)) {
            assert!((x - y).abs() < 1e-15);
        }
        let h = cosine_power_zh(40, 0.0).unwrap();
        for (x, y) in h.iter().zip(cap_zh(40, PI / 2.0).unwrap()) {
            assert!((x - y).abs() < 1e-14, "{x} vs {y}");
        }
        // Normalised Phong integrates to 1 (c_00 √(4π)) and approaches the delta as s grows:
        // A_l = Π ratios → 1 - l(l+1)/(2s) + O((l²/s)²); the bound below covers the second order.
        let p = normalized_phong_zh(8, 1e6).unwrap();
        let d = delta_zh(8).unwrap();
        assert!((p[0] * (4.0 * PI).sqrt() - 1.0).abs() < 1e-14);
        for l in 0..8 {
            let k = (l * (l + 1)) as f64 / 1e6;
            assert!(
                (p[l] / d[l] - (1.0 - 0.5 * k)).abs() <= k * k + 1e-15,
                "l={l}"
            );
        }
        assert!(cosine_power_zh(4, -1.0).is_err() && cosine_power_zh(4, f64::NAN).is_err());
    }

    #[test]
    fn clamped_cosine_reconstructs_at_64_bands() {
        // Legendre series of max(t, 0): exact L² tail from Parseval, ∫ max(cos,0)² = 2π/3,
        // against the L² error measured by quadrature (2000-point GL in t: the integrand is
        // polynomial on each side of the kink t = 0, so split there and integrate exactly).
        let n = 64;
        let z = clamped_cosine_zh(n);
        let tail = 2.0 * PI / 3.0 - z.iter().map(|v| v * v).sum::<f64>();
        let gl = gauss_legendre(80);
        let mut l2 = 0.0;
        let mut max_err_away = 0.0f64;
        let mut max_err = 0.0f64;
        for &(x, w) in &gl {
            for half in [-1.0, 1.0] {
                let t = 0.5 * (x + half); // [-1, 0] and [0, 1]
                let e = eval_zonal(&z, t).unwrap() - t.max(0.0);
                l2 += 2.0 * PI * 0.5 * w * e * e;
            }
        }
        for i in 0..=4000 {
            let t = -1.0 + i as f64 / 2000.0;
            let e = (eval_zonal(&z, t).unwrap() - t.max(0.0)).abs();
            max_err = max_err.max(e);
            if t.abs() > 0.1 {
                max_err_away = max_err_away.max(e);
            }
        }
        // The tail is a difference of O(1) numbers (2π/3 - Σ z_l²): a few ulps of 2π/3 absolute.
        assert!((l2 - tail).abs() < 1e-14, "L² {l2} vs tail {tail}");
        // Pointwise, the worst error is at the kink t = 0, where every omitted term has the same
        // sign: |A_l| (2l+1)/4π |P_l(0)| ≈ 0.64 l^-2, summed over even l >= 64: ≈ 0.32/63 = 5.1e-3.
        // Measured: 5.01e-3 at t = 0, 7.9e-4 for |t| > 0.1; L² error² 2.6e-6.
        assert!(max_err < 5.5e-3, "max error {max_err}");
        assert!(
            max_err_away < 1e-3,
            "max error away from the kink {max_err_away}"
        );
    }

    #[test]
    fn irradiance_oracles() {
        // Constant radiance L: E = π L everywhere (only A_0 = π enters).
        let mut l = vec![0.0; 25];
        l[0] = 2.0 * (4.0 * PI).sqrt(); // L = 2
        let e = irradiance(&l).unwrap();
        for d in [[0.0, 0.0, 1.0], [0.3, -0.2, -0.9]] {
            assert!((reconstruct(&e, d).unwrap() - 2.0 * PI).abs() < 1e-14);
        }
        // 3-band unit sun at a generic direction: E(x) = 1/4 + x/2 + (5/32)(3x²-1), x = n·d
        // (module docs: Σ_l A_l (2l+1)/4π P_l(x) for the unit-intensity delta).
        let d = [0.48, -0.6, 0.64];
        let e = irradiance(&directional_light(3, d, 1.0).unwrap()).unwrap();
        let mut rng = Rng::new(3);
        for _ in 0..200 {
            let n = [rng.signed(), rng.signed(), rng.signed()];
            let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let x = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / nn;
            let expect = 0.25 + 0.5 * x + 5.0 / 32.0 * (3.0 * x * x - 1.0);
            assert!((reconstruct(&e, n).unwrap() - expect).abs() < 1e-15);
        }
        // Its minimum: x = -8/15, E = -19/480 = -0.0396 (the ringing the windows remove).
        let x: f64 = -8.0 / 15.0;
        let emin = 0.25 + 0.5 * x + 5.0 / 32.0 * (3.0 * x * x - 1.0);
        assert!((emin + 19.0 / 480.0).abs() < 1e-16 && (emin + 0.0396).abs() < 1e-4);
        // RGB: per channel.
        let rgb = directional_light_rgb(3, d, [1.0, 2.0, 0.5]).unwrap();
        let er = irradiance_rgb(&rgb).unwrap();
        let v = reconstruct_rgb(&er, d).unwrap();
        let v1 = reconstruct(&e, d).unwrap();
        assert!((v[0] - v1).abs() < 1e-15 && (v[1] - 2.0 * v1).abs() < 1e-15);
    }

    #[test]
    fn rotation_and_convolution_follow_the_addition_theorem() {
        let mut rng = Rng::new(11);
        let n = 12;
        let zh = rng.signed_vec(n);
        let axis = [0.1, 0.9, -0.3];
        let an = (0.1f64 * 0.1 + 0.81 + 0.09).sqrt();
        let f = rotate_zonal(&zh, axis).unwrap();
        // Rotated lobe at ω = Σ_l z_l √(4π/(2l+1)) Σ_m y_lm(d) y_lm(ω)
        //                   = Σ_l z_l √((2l+1)/4π) P_l(d·ω)   (addition theorem).
        for _ in 0..100 {
            let w = [rng.signed(), rng.signed(), rng.signed()];
            let wn = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
            let t = (w[0] * axis[0] + w[1] * axis[1] + w[2] * axis[2]) / (wn * an);
            let a = reconstruct(&f, w).unwrap();
            let b = eval_zonal(&zh, t.clamp(-1.0, 1.0)).unwrap();
            assert!((a - b).abs() < 1e-13, "{a} vs {b}");
        }
        // Along +z the rotation is the identity embedding: f_l0 = z_l, others 0.
        let fz = rotate_zonal(&zh, [0.0, 0.0, 2.0]).unwrap();
        for l in 0..n {
            for m in -(l as i64)..=(l as i64) {
                let v = fz[crate::sh::index(l, m)];
                if m == 0 {
                    // √(4π/(2l+1)) · y_l0(ẑ) = 1 up to the recurrence's rounding (a few ulps).
                    assert!((v - zh[l]).abs() < 1e-14);
                } else {
                    assert_eq!(v, 0.0);
                }
            }
        }
        // Convolving a unit delta at d with a kernel h gives h rotated to d (Funk-Hecke).
        let kernel = rng.signed_vec(n);
        let mut c = directional_light(n, axis, 1.0).unwrap();
        convolve(&kernel, &mut c).unwrap();
        let r = rotate_zonal(&kernel, axis).unwrap();
        for (x, y) in c.iter().zip(&r) {
            assert!((x - y).abs() < 1e-15);
        }
        // Convolution is multiplication by band factors: twice = product kernel.
        let rgb_kernel = [[1.0, 0.5, 0.0], [0.2, 0.1, 0.3]];
        let rr = rotate_zonal_rgb(&rgb_kernel, axis).unwrap();
        let r0 = rotate_zonal(&[1.0, 0.2], axis).unwrap();
        assert_eq!(rr.len(), 4);
        assert!((rr[2][0] - r0[2]).abs() < 1e-16);
        assert!(convolve(&kernel[..3], &mut c).is_err());
        assert!(rotate_zonal(&zh, [0.0; 3]).is_err());
    }

    #[test]
    fn cap_lobe() {
        for &alpha in &[0.0, 1e-6, 0.3, 1.0, PI / 2.0, 2.5, PI] {
            let z = cap_zh(30, alpha).unwrap();
            // Solid angle 2π(1 - cos α) = 4π sin²(α/2).
            let omega = 4.0 * PI * (0.5 * alpha).sin().powi(2);
            assert!((z[0] * (4.0 * PI).sqrt() - omega).abs() <= 1e-15 * omega.max(1.0));
            // Against the textbook form where it is well conditioned.
            if alpha >= 0.3 {
                let t = alpha.cos();
                for l in 0..30 {
                    let pm = if l == 0 { 1.0 } else { legendre_p(l - 1, t) };
                    let direct = (PI / (2 * l + 1) as f64).sqrt() * (pm - legendre_p(l + 1, t));
                    assert!((z[l] - direct).abs() < 1e-14, "α={alpha} l={l}");
                }
            }
        }
        // Tiny cap → Ω δ: z_l = Ω √((2l+1)/4π) (1 - l(l+1) α²/8 + O(l⁴α⁴)) (Taylor expansion of
        // P'_l at 1). At α = 1e-6 the textbook form loses ~4 digits to cancellation; here the
        // agreement is 1e-12 relative (remainder ~1e-21, rounding a few ulps).
        let a = 1e-6;
        let z = cap_zh(30, a).unwrap();
        let omega = 4.0 * PI * (0.5 * a).sin().powi(2);
        for (l, zl) in z.iter().enumerate() {
            let lf = l as f64;
            let expect = omega
                * ((2.0 * lf + 1.0) / (4.0 * PI)).sqrt()
                * (1.0 - lf * (lf + 1.0) * a * a / 8.0);
            assert!((zl / expect - 1.0).abs() < 1e-12, "l={l}: {zl} vs {expect}");
        }
        assert!(
            cap_zh(4, -0.1).is_err() && cap_zh(4, f64::NAN).is_err() && cap_zh(0, 1.0).is_err()
        );
    }
}
