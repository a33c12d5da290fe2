//! `--bands auto`: the smallest band count whose truncation error meets a target for a probe
//! (a figure of the probe's SH, used by the bake; re-exported as `prt_core::bake::auto_bands`).
//!
//! Criterion: the relative L2 error of the *irradiance* (the unshadowed diffuse exit radiance, up
//! to albedo/π) caused by truncating to `n` bands. Irradiance is the radiance convolved with the
//! clamped cosine, `E_lm = A_l L_lm` ([`crate::sh::zonal::clamped_cosine_band`]), so by Parseval
//!
//! `err(n)² = Σ_{l>=n} A_l² Σ_m L_lm²  /  Σ_l A_l² Σ_m L_lm²`,
//!
//! summed over colour channels. This is exact for unshadowed transfer and a lower bound for the
//! others (shadows and interreflection put energy into higher bands of the transfer, not of the
//! lighting). The error is relative to the probe's own expansion: energy beyond the probe's bands
//! is not seen, so project the probe to more bands than you expect to need.

use crate::sh::zonal::clamped_cosine_band;
use crate::sh::{check_coeffs, ShError};
use serde::{Deserialize, Serialize};

/// The choice and its error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AutoBands {
    pub bands: usize,
    /// Relative L2 irradiance error of truncating to `bands`.
    pub relative_error: f64,
}

/// Smallest `n` with `err(n) <= target` (see the module docs). `channels` are the probe's
/// colour channels (one or three coefficient vectors of equal length). A probe with no energy
/// gets one band.
pub fn auto_bands(channels: &[&[f64]], target: f64) -> Result<AutoBands, ShError> {
    if !(target.is_finite() && target >= 0.0) {
        return Err(ShError::AutoBands {
            reason: format!("target {target} must be finite and >= 0"),
        });
    }
    let energy = band_energy(channels)?;
    let bands = energy.len();
    let total: f64 = energy.iter().sum();
    if total == 0.0 {
        return Ok(AutoBands {
            bands: 1,
            relative_error: 0.0,
        });
    }
    // tail[n] = energy in bands >= n.
    let mut tail = 0.0;
    let mut best = AutoBands {
        bands,
        relative_error: 0.0,
    };
    for n in (1..bands).rev() {
        tail += energy[n];
        let err = (tail / total).sqrt();
        if err <= target {
            best = AutoBands {
                bands: n,
                relative_error: err,
            };
        } else {
            break;
        }
    }
    Ok(best)
}

/// `err(bands)` of the module docs for lighting `channels` (given to more bands than `bands`
/// for the figure to see anything): the relative irradiance error of truncating to `bands`.
pub fn truncation_error(channels: &[&[f64]], bands: usize) -> Result<f64, ShError> {
    let energy = band_energy(channels)?;
    let total: f64 = energy.iter().sum();
    let tail: f64 = energy.iter().skip(bands).sum();
    Ok(if total > 0.0 {
        (tail / total).sqrt()
    } else {
        0.0
    })
}

/// Per band `l`: `A_l² Σ_m L_lm²` summed over the channels.
fn band_energy(channels: &[&[f64]]) -> Result<Vec<f64>, ShError> {
    if channels.is_empty() {
        return Err(ShError::AutoBands {
            reason: "no lighting channels".into(),
        });
    }
    let bands = check_coeffs("auto bands lighting", channels[0])?;
    let mut energy = vec![0.0f64; bands];
    for ch in channels {
        if ch.len() != channels[0].len() {
            return Err(ShError::BadLength {
                what: "auto bands lighting channel",
                expected: channels[0].len(),
                got: ch.len(),
            });
        }
        if let Some(x) = ch.iter().find(|x| !x.is_finite()) {
            return Err(ShError::AutoBands {
                reason: format!("lighting coefficient {x} is not finite"),
            });
        }
        for (l, e) in energy.iter_mut().enumerate() {
            let a = clamped_cosine_band(l);
            *e += a
                * a
                * ch[l * l..(l + 1) * (l + 1)]
                    .iter()
                    .map(|x| x * x)
                    .sum::<f64>();
        }
    }
    Ok(energy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sh::eval_basis_f64;
    use std::f64::consts::PI;

    #[test]
    fn directional_light() {
        // A delta light projects to L_lm = y_lm(d): per band energy (2l+1)/4π, weighted by A_l².
        // Truncating after band 2 (n = 3) leaves only even l >= 4 (A_3 = 0).
        let l = eval_basis_f64(9, [0.2, -0.3, 0.9]);
        let e = |l: usize| clamped_cosine_band(l).powi(2) * (2 * l + 1) as f64 / (4.0 * PI);
        let total: f64 = (0..9).map(e).sum();
        let err3 = ((e(4) + e(6) + e(8)) / total).sqrt();
        let got = auto_bands(&[&l], err3 * 1.0001).unwrap();
        assert_eq!(got.bands, 3);
        assert!((got.relative_error - err3).abs() < 1e-14);
        // n = 4 has the same error as n = 3 (A_3 = 0): the smallest is chosen.
        assert_eq!(auto_bands(&[&l], err3 * 0.9999).unwrap().bands, 5);
        assert_eq!(auto_bands(&[&l], 0.0).unwrap().bands, 9);
        // Uniform light needs one band.
        let mut u = vec![0.0; 16];
        u[0] = 1.0;
        assert_eq!(
            auto_bands(&[&u, &u, &u], 1e-12).unwrap(),
            AutoBands {
                bands: 1,
                relative_error: 0.0
            }
        );
        assert!(auto_bands(&[&u[..15]], 0.1).is_err());
        // The truncation error at a given count is the same figure.
        assert!((truncation_error(&[&l], 3).unwrap() - err3).abs() < 1e-14);
        assert_eq!(truncation_error(&[&l], 9).unwrap(), 0.0);
    }
}
