//! Windowing (band-wise attenuation) of SH expansions: the Hann, Lanczos, sinc⁴ and Gaussian
//! families.
//!
//! A window multiplies band `l` by a factor `w_l` with `w_0 = 1`, so the mean (DC term) is left
//! unchanged: it is a convolution with a zonal kernel whose band factors are `w_l` (see
//! [`crate::sh::zonal`]). Every family takes a **width** `w` in band units (Sloan 2017,
//! "Deringing Spherical Harmonics"; Sloan 2008, "Stupid Spherical Harmonics Tricks"; Filament's
//! `CubemapSH::windowSH`):
//!
//! - Hann: `(1 + cos(πl/w))/2` for `l < w`, else 0,
//! - Lanczos: `sinc(πl/w) = sin(πl/w)/(πl/w)` for `l < w`, else 0,
//! - sinc⁴ (Filament's choice): `sinc(πl/w)⁴` for `l < w`, else 0,
//! - Gaussian (heat kernel): `exp(-l(l+1)/w²)`. Not one of the classic windows, but the one the
//!   automatic deringing uses by default: the heat kernel `Σ_l e^{-l(l+1)τ} (2l+1)/4π P_l` is a
//!   *positive* function on the sphere, while the compact windows' kernels have negative side
//!   lobes. For a sun's irradiance, which is exactly zero on half the sphere, any negative lobe
//!   shows as a negative value just past the terminator, so Hann/Lanczos/sinc⁴ only become
//!   non-negative once they (almost) cut everything above band 1. Measured loss of the peak when
//!   deringing a sun's irradiance, bands 3/5/9/17: Hann and Lanczos 53/48/49/50%, sinc⁴
//!   49/44/45/46%, Gaussian 21/18/12/7% (tests of [`super::dering`]).
//!
//! Every family is continuous in `w`, tends to the identity as `w → ∞`, and keeps only the DC term
//! at `w = 0` (and for the compact ones already at `w <= 1`).
//!
//! Automatic deringing (the widest window of a family whose reconstruction is non-negative) is
//! [`super::dering`].

use super::expansion::{check_rgb, check_scalar};
use super::zonal::apply_band_factors_unchecked;
use super::{rgb, ShError};
use std::f64::consts::PI;

/// A band window. Widths are in band units (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// No attenuation (`w_l = 1`).
    Identity,
    /// `(1 + cos(πl/w))/2` for `l < w`, else 0.
    Hann { width: f64 },
    /// `sinc(πl/w)` for `l < w`, else 0.
    Lanczos { width: f64 },
    /// `sinc(πl/w)⁴` for `l < w`, else 0 (Filament).
    Sinc4 { width: f64 },
    /// `exp(-l(l+1)/w²)` (heat kernel; `w = 0` keeps only the DC term).
    Gaussian { width: f64 },
}

/// The window families the automatic deringing can search over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WindowFamily {
    /// Gaussian / heat kernel: the smallest loss when deringing a sun (module docs), the default.
    #[default]
    Gaussian,
    /// Hann.
    Hann,
    /// Lanczos.
    Lanczos,
    /// sinc⁴ (Filament's auto window).
    Sinc4,
}

impl WindowFamily {
    /// The window of this family with the given width.
    pub fn with_width(self, width: f64) -> Window {
        match self {
            WindowFamily::Hann => Window::Hann { width },
            WindowFamily::Lanczos => Window::Lanczos { width },
            WindowFamily::Sinc4 => Window::Sinc4 { width },
            WindowFamily::Gaussian => Window::Gaussian { width },
        }
    }

    /// The largest width at which only the DC term survives (1 for the compact families, whose
    /// factors vanish for `l >= w`; 0 for the Gaussian).
    pub(crate) fn dc_only_width(self) -> f64 {
        match self {
            WindowFamily::Gaussian => 0.0,
            _ => 1.0,
        }
    }
}

impl Window {
    /// The width, `None` for [`Window::Identity`].
    pub fn width(&self) -> Option<f64> {
        match *self {
            Window::Identity => None,
            Window::Hann { width }
            | Window::Lanczos { width }
            | Window::Sinc4 { width }
            | Window::Gaussian { width } => Some(width),
        }
    }

    fn check(&self) -> Result<(), ShError> {
        match self.width() {
            Some(w) if w.is_nan() || w < 0.0 => Err(ShError::Invalid(format!(
                "window width {w} must be >= 0 (+inf for none)"
            ))),
            _ => Ok(()),
        }
    }

    /// The factor `w_l` for band `l` (`w_0 = 1` for every window). Assumes a valid width
    /// (>= 0; 0 keeps only the DC term, `+inf` gives 1 for every band).
    pub fn factor(&self, l: usize) -> f64 {
        let Some(w) = self.width() else { return 1.0 };
        let lf = l as f64;
        if l == 0 {
            return 1.0;
        }
        if let Window::Gaussian { .. } = self {
            return (-lf * (lf + 1.0) / (w * w)).exp();
        }
        if lf >= w {
            return 0.0;
        }
        let x = PI * lf / w;
        let sinc = if x == 0.0 { 1.0 } else { x.sin() / x };
        match self {
            Window::Identity | Window::Gaussian { .. } => 1.0,
            Window::Hann { .. } => 0.5 * (1.0 + x.cos()),
            Window::Lanczos { .. } => sinc,
            Window::Sinc4 { .. } => sinc.powi(4),
        }
    }

    /// Factors `w_0 .. w_{bands-1}`. An invalid width (negative, NaN) is an error.
    pub fn factors(&self, bands: usize) -> Result<Vec<f64>, ShError> {
        self.check()?;
        Ok((0..bands).map(|l| self.factor(l)).collect())
    }
}

/// Applies `window` in place: `c_lm *= w_l`. [`Window::Identity`] leaves the data untouched.
pub fn apply_window(window: Window, coeffs: &mut [f64]) -> Result<(), ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    let f = window.factors(bands)?;
    if window != Window::Identity {
        apply_band_factors_unchecked(&f, coeffs);
    }
    Ok(())
}

/// RGB twin of [`apply_window`].
pub fn apply_window_rgb(window: Window, coeffs: &mut [[f64; 3]]) -> Result<(), ShError> {
    let bands = check_rgb("RGB SH coefficients", coeffs)?;
    window.factors(bands)?;
    if window == Window::Identity {
        return Ok(());
    }
    rgb::map_in_place(coeffs, |c| apply_window(window, c))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the formulas
mod tests {
    use super::*;
    use prt_test_support::Rng;

    #[test]
    fn window_factors() {
        let w = 4.0;
        let h = Window::Hann { width: w }.factors(6).unwrap();
        let expect = [
            1.0,
            0.5 * (1.0 + (PI / 4.0).cos()),
            0.5,
            0.5 * (1.0 + (0.75 * PI).cos()),
            0.0,
            0.0,
        ];
        for (a, b) in h.iter().zip(expect) {
            assert!((a - b).abs() < 1e-16);
        }
        let s = |x: f64| x.sin() / x;
        let l = Window::Lanczos { width: w }.factors(5).unwrap();
        let s4 = Window::Sinc4 { width: w }.factors(5).unwrap();
        for i in 1..4 {
            let x = PI * i as f64 / w;
            // Same formula; `powi` may round differently once inlined: a few ulps.
            assert!((l[i] - s(x)).abs() < 1e-15 && (s4[i] - s(x).powi(4)).abs() < 1e-15);
        }
        assert_eq!((l[0], l[4], s4[0], s4[4]), (1.0, 0.0, 1.0, 0.0));
        assert_eq!(
            Window::Hann {
                width: f64::INFINITY
            }
            .factors(4)
            .unwrap(),
            vec![1.0; 4]
        );
        assert_eq!(Window::Identity.factors(3).unwrap(), vec![1.0; 3]);
        assert_eq!(
            Window::Hann { width: 0.0 }.factors(3).unwrap(),
            vec![1.0, 0.0, 0.0]
        );
        assert_eq!(
            Window::Gaussian { width: 0.0 }.factors(3).unwrap(),
            vec![1.0, 0.0, 0.0]
        );
        let g = Window::Gaussian { width: 2.0 }.factors(3).unwrap();
        assert_eq!(g, vec![1.0, (-0.5f64).exp(), (-1.5f64).exp()]);
        assert!(Window::Lanczos { width: -1.0 }.factors(3).is_err());
        assert!(Window::Sinc4 { width: f64::NAN }.factors(3).is_err());

        let mut rng = Rng::new(5);
        let c0 = rng.signed_vec(16);
        let mut c = c0.clone();
        apply_window(Window::Lanczos { width: w }, &mut c).unwrap();
        for b in 0..4usize {
            for i in b * b..(b + 1) * (b + 1) {
                assert_eq!(c[i], c0[i] * l[b]);
            }
        }
        assert_eq!(c[0].to_bits(), c0[0].to_bits(), "DC is untouched");
        let mut rgb: Vec<[f64; 3]> = c0.iter().map(|&v| [v, 2.0 * v, -v]).collect();
        apply_window_rgb(Window::Lanczos { width: w }, &mut rgb).unwrap();
        for i in 0..16 {
            // Scaling by 2 and negation are exact, so the channels window identically.
            assert_eq!(rgb[i], [c[i], 2.0 * c[i], -c[i]]);
        }
        let mut id = c0.clone();
        apply_window(Window::Identity, &mut id).unwrap();
        assert_eq!(id, c0);
        assert!(apply_window(Window::Hann { width: -1.0 }, &mut id).is_err());
        assert!(apply_window(Window::Hann { width: 2.0 }, &mut id[..3]).is_err());
    }
}
