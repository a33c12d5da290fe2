//! Real spherical harmonics.
//!
//! # Conventions (the contract every other module and tool relies on)
//!
//! - **Basis**: real, orthonormal SH *with* the Condon-Shortley phase, as in Green (2003),
//!   DirectXSH, google/spherical-harmonics and Filament:
//!   `y_1,-1 = -0.488603 y`, `y_1,0 = 0.488603 z`, `y_1,1 = -0.488603 x`.
//!   `y_l0 = P̄_l0(z)`, `y_lm = √2 P̄_lm(z) cos(mφ)`, `y_l,-m = √2 P̄_lm(z) sin(mφ)` for `m > 0`,
//!   where `P̄_lm` is the orthonormalised associated Legendre function including `(-1)^m`.
//! - **Index**: coefficient `(l, m)` lives at `l(l+1)+m` ([`index`]).
//! - **Bands**: "bands" `n` means `l = 0..n-1`, `n²` coefficients. We never say "order".
//! - **Frame**: the basis is a function of a unit direction in the asset's space with **z as the
//!   polar axis**, whatever the stage's up axis is. `θ` is measured from +z, `φ` from +x towards +y.
//! - Coefficient vectors are plain slices (`&[f64]`, length `n²`); RGB expansions are three of them.
//!
//! # Modules
//!
//! Basis: [`assoc_legendre`] (the `P̄_lm` recurrence table every routine shares), the evaluator
//! ([`Evaluator`], [`eval_basis_f64`]), [`legendre`] (`P_l`), [`quadrature`]. Expansions:
//! [`expansion`] (reconstruction, inner products, energy), [`project`] (weighted samples),
//! [`rotation`], [`zonal`] (lobes, convolution, irradiance), [`window`], [`sphere_min`],
//! [`dering`], [`bands`] (the `--bands auto` truncation figure of a probe). Environment-map images are projected by [`crate::envmap`]. Every `*_rgb` twin is
//! the scalar routine applied per channel (`rgb.rs`).
//!
//! Oracles used in the tests: Unsöld's theorem `Σ_m y_lm(ω)² = (2l+1)/4π`, the addition theorem
//! `Σ_m y_lm(a) y_lm(b) = (2l+1)/4π P_l(a·b)`, exact zeros for `m ≠ 0` at the poles, and
//! mpmath-generated reference values.

pub mod assoc_legendre;
pub mod bands;
pub mod dering;
mod eval;
pub mod expansion;
pub mod legendre;
pub mod project;
pub mod quadrature;
mod rgb;
pub mod rotation;
pub(crate) mod separable;
pub mod sphere_min;
pub mod window;
pub mod zonal;

pub use eval::{
    eval_basis_f32, eval_basis_f64, try_eval_basis_f32, try_eval_basis_f64, Evaluator, Evaluator32,
    Evaluator64, PLAIN_MAX_BANDS, POLAR_Z_F32, UNROLLED_MAX_BANDS,
};
pub use rotation::{rotate_z, rotate_z_in_place, ShRotation};

use std::fmt::Debug;

/// Errors of the SH routines. Every variant says what was wrong with which argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShError {
    /// A direction was zero or had a non-finite component: SH are defined on unit directions only.
    #[error("direction {0:?} is zero or not finite; SH need a non-zero finite direction")]
    BadDirection([f64; 3]),
    /// As [`ShError::BadDirection`], for element `index` of a batch.
    #[error(
        "direction #{index} {dir:?} is zero or not finite; SH need a non-zero finite direction"
    )]
    BadDirectionAt { index: usize, dir: [f64; 3] },
    /// A coefficient slice whose length is not `bands²`, or an output buffer of the wrong size.
    #[error("{what}: expected length {expected}, got {got}")]
    BadLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// `bands == 0` or another invalid band count.
    #[error("invalid band count {0}: need at least 1")]
    BadBands(usize),
    /// A non-finite input value (pixel, texel or sample); `at` names it, e.g.
    /// `lat-long pixel (x=3, y=7) channel 1`. Callers decide a policy (clamp, zero) before projecting.
    #[error("{at} is not finite ({value})")]
    NonFinite { at: String, value: f64 },
    /// Any other invalid argument, described.
    #[error("{0}")]
    Invalid(String),
    /// The lighting or the target given to [`auto_bands`](crate::sh::bands::auto_bands).
    #[error("auto bands: {reason}")]
    AutoBands { reason: String },
}

/// Number of coefficients for `bands` bands: `bands²`.
#[inline]
pub const fn num_coeffs(bands: usize) -> usize {
    bands * bands
}

/// Linear index of `(l, m)`, `-l <= m <= l`: `l(l+1)+m`.
#[inline]
pub const fn index(l: usize, m: i64) -> usize {
    ((l * (l + 1)) as i64 + m) as usize
}

/// `(l, m)` of a linear index (inverse of [`index`]).
#[inline]
pub fn lm_of_index(i: usize) -> (usize, i64) {
    let l = (i as f64).sqrt() as usize;
    // Guard against rounding of the square root for large i.
    let l = if (l + 1) * (l + 1) <= i {
        l + 1
    } else if l * l > i {
        l - 1
    } else {
        l
    };
    (l, i as i64 - (l * (l + 1)) as i64)
}

/// Band count of a coefficient vector of length `len`, if `len` is a non-zero perfect square.
pub fn bands_of_len(len: usize) -> Option<usize> {
    let (l, m) = lm_of_index(len.checked_sub(1)?);
    (m == l as i64).then_some(l + 1)
}

/// Floating-point types the SH routines are generic over (`f32` and `f64`, glam-style twins).
pub trait Real:
    num_traits::Float + num_traits::FloatConst + Debug + Default + Send + Sync + 'static
{
    /// Conversion from an `f64` constant (rounds for `f32`).
    fn c(x: f64) -> Self;
    /// Widening to `f64`.
    fn f64(self) -> f64;
    /// Binary exponent used to keep the sectoral `P̄_mm` in range at very high bands
    /// ([`assoc_legendre`]).
    const RESCALE_EXP: i32;
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
    const RESCALE_EXP: i32 = 480;
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
    const RESCALE_EXP: i32 = 60;
}

/// Checks that `coeffs` holds `bands²` values; returns the band count.
pub fn check_coeffs(what: &'static str, coeffs: &[f64]) -> Result<usize, ShError> {
    bands_of_len(coeffs.len()).ok_or(ShError::BadLength {
        what,
        expected: {
            let b = (coeffs.len() as f64).sqrt().ceil() as usize;
            b.max(1) * b.max(1)
        },
        got: coeffs.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip() {
        let mut i = 0;
        for l in 0..200usize {
            for m in -(l as i64)..=(l as i64) {
                assert_eq!(index(l, m), i);
                assert_eq!(lm_of_index(i), (l, m));
                i += 1;
            }
            assert_eq!(bands_of_len(i), Some(l + 1));
            assert_eq!(bands_of_len(i + 1), None);
        }
        assert_eq!(bands_of_len(0), None);
    }
}
