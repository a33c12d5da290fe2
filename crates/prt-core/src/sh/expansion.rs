//! Working with SH expansions `f(ω) = Σ_lm c_lm y_lm(ω)`: reconstruction, inner products and
//! per-band energy.
//!
//! Coefficient vectors follow the module conventions ([`crate::sh`]): length `bands²`, index
//! `l(l+1)+m`.
//!
//! # RGB representation
//!
//! RGB expansions are **interleaved**: `&[[f64; 3]]` of length `bands²`, element `l(l+1)+m`
//! holding the `(r, g, b)` coefficients of `y_lm`. This keeps the three channels of one basis
//! function together (one basis evaluation serves all channels) and is what the zonal and window
//! modules take. [`rgb_from_channels`] and [`rgb_channel`] convert from/to three plain slices.
//!
//! Because the basis is orthonormal, `∫ f g dω = Σ c_lm d_lm` ([`dot`]) and
//! `∫ f² dω = Σ_l E_l` with the per-band energy `E_l = Σ_m c_lm²` ([`band_energy`]).

use super::{bands_of_len, rgb, Evaluator64, ShError};
use rayon::prelude::*;

/// Checks an RGB coefficient vector: length `bands²`, every value finite. Returns the band count.
pub(crate) fn check_rgb(what: &'static str, coeffs: &[[f64; 3]]) -> Result<usize, ShError> {
    let bands = bands_of_len(coeffs.len()).ok_or_else(|| bad_len(what, coeffs.len()))?;
    if let Some(i) = coeffs.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
        return Err(ShError::Invalid(format!(
            "{what}: coefficient #{i} {:?} is not finite",
            coeffs[i]
        )));
    }
    Ok(bands)
}

/// Checks a scalar coefficient vector: length `bands²`, every value finite. Returns the band count.
pub(crate) fn check_scalar(what: &'static str, coeffs: &[f64]) -> Result<usize, ShError> {
    let bands = bands_of_len(coeffs.len()).ok_or_else(|| bad_len(what, coeffs.len()))?;
    if let Some(i) = coeffs.iter().position(|v| !v.is_finite()) {
        return Err(ShError::Invalid(format!(
            "{what}: coefficient #{i} ({}) is not finite",
            coeffs[i]
        )));
    }
    Ok(bands)
}

fn bad_len(what: &'static str, got: usize) -> ShError {
    // The nearest valid length at or above `got`, to make the message actionable.
    let b = ((got as f64).sqrt().ceil() as usize).max(1);
    ShError::BadLength {
        what,
        expected: b * b,
        got,
    }
}

/// Interleaves three channel slices (each `bands²` long) into the RGB representation.
pub fn rgb_from_channels(r: &[f64], g: &[f64], b: &[f64]) -> Result<Vec<[f64; 3]>, ShError> {
    let n = check_scalar("red coefficients", r)?;
    for (what, c) in [("green coefficients", g), ("blue coefficients", b)] {
        if check_scalar(what, c)? != n {
            return Err(ShError::BadLength {
                what,
                expected: r.len(),
                got: c.len(),
            });
        }
    }
    Ok(rgb::merge(&[r.to_vec(), g.to_vec(), b.to_vec()]))
}

/// Channel `channel` (0 = r, 1 = g, 2 = b) of an RGB expansion as a plain coefficient vector.
pub fn rgb_channel(coeffs: &[[f64; 3]], channel: usize) -> Result<Vec<f64>, ShError> {
    if channel > 2 {
        return Err(ShError::Invalid(format!(
            "channel {channel} out of range 0..3"
        )));
    }
    Ok(coeffs.iter().map(|c| c[channel]).collect())
}

/// `f(dir) = Σ c_lm y_lm(dir)`. `dir` is normalised; zero or non-finite directions are errors.
pub fn reconstruct(coeffs: &[f64], dir: [f64; 3]) -> Result<f64, ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    let ev = Evaluator64::new(bands)?;
    let mut y = vec![0.0; ev.len()];
    ev.eval(dir, &mut y)?;
    Ok(dot_unchecked(coeffs, &y))
}

/// RGB twin of [`reconstruct`] (one basis evaluation for the three channels).
pub fn reconstruct_rgb(coeffs: &[[f64; 3]], dir: [f64; 3]) -> Result<[f64; 3], ShError> {
    let bands = check_rgb("RGB SH coefficients", coeffs)?;
    let ev = Evaluator64::new(bands)?;
    let mut y = vec![0.0; ev.len()];
    ev.eval(dir, &mut y)?;
    let ch = rgb::split(coeffs);
    Ok(ch.each_ref().map(|c| dot_unchecked(c, &y)))
}

/// Reconstructs at every direction of `dirs` into `out` (same length). Parallel for large
/// batches; the result does not depend on the thread count. A bad direction is reported with
/// its index ([`ShError::BadDirectionAt`]).
pub fn reconstruct_batch(
    coeffs: &[f64],
    dirs: &[[f64; 3]],
    out: &mut [f64],
) -> Result<(), ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    check_out(dirs.len(), out.len())?;
    batch(bands, dirs, out, |y| dot_unchecked(coeffs, y))
}

/// RGB twin of [`reconstruct_batch`] (one basis evaluation per direction for the three
/// channels).
pub fn reconstruct_rgb_batch(
    coeffs: &[[f64; 3]],
    dirs: &[[f64; 3]],
    out: &mut [[f64; 3]],
) -> Result<(), ShError> {
    let bands = check_rgb("RGB SH coefficients", coeffs)?;
    check_out(dirs.len(), out.len())?;
    let ch = rgb::split(coeffs);
    batch(bands, dirs, out, |y| {
        ch.each_ref().map(|c| dot_unchecked(c, y))
    })
}

fn check_out(dirs: usize, out: usize) -> Result<(), ShError> {
    if dirs != out {
        return Err(ShError::BadLength {
            what: "reconstruction output",
            expected: dirs,
            got: out,
        });
    }
    Ok(())
}

/// Shared batch driver: one basis evaluation per direction, scratch buffer per chunk.
fn batch<V: Send>(
    bands: usize,
    dirs: &[[f64; 3]],
    out: &mut [V],
    f: impl Fn(&[f64]) -> V + Sync,
) -> Result<(), ShError> {
    let ev = Evaluator64::new(bands)?;
    const CHUNK: usize = 256;
    let work = |(ci, (ds, os)): (usize, (&[[f64; 3]], &mut [V]))| -> Result<(), ShError> {
        let mut y = vec![0.0; ev.len()];
        for (j, (d, o)) in ds.iter().zip(os.iter_mut()).enumerate() {
            ev.eval(*d, &mut y).map_err(|_| ShError::BadDirectionAt {
                index: ci * CHUNK + j,
                dir: *d,
            })?;
            *o = f(&y);
        }
        Ok(())
    };
    if dirs.len() <= 2 * CHUNK {
        return work((0, (dirs, out)));
    }
    dirs.par_chunks(CHUNK)
        .zip(out.par_chunks_mut(CHUNK))
        .enumerate()
        .try_for_each(work)
}

#[inline]
pub(crate) fn dot_unchecked(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `∫ f g dω = Σ a_i b_i` (orthonormal basis). Expansions of different band counts are allowed:
/// the missing coefficients of the shorter one are zero, so the sum runs over the common bands.
pub fn dot(a: &[f64], b: &[f64]) -> Result<f64, ShError> {
    check_scalar("first SH coefficients", a)?;
    check_scalar("second SH coefficients", b)?;
    Ok(dot_unchecked(a, b))
}

/// Per-channel `∫ f_c g_c dω` of two RGB expansions (band counts may differ, see [`dot`]).
pub fn dot_rgb(a: &[[f64; 3]], b: &[[f64; 3]]) -> Result<[f64; 3], ShError> {
    check_rgb("first RGB SH coefficients", a)?;
    check_rgb("second RGB SH coefficients", b)?;
    let (a, b) = (rgb::split(a), rgb::split(b));
    Ok([0, 1, 2].map(|k| dot_unchecked(&a[k], &b[k])))
}

/// Per-band energy `E_l = Σ_m c_lm²`, `l = 0..bands-1`; `Σ_l E_l = ∫ f² dω`.
pub fn band_energy(coeffs: &[f64]) -> Result<Vec<f64>, ShError> {
    let bands = check_scalar("SH coefficients", coeffs)?;
    Ok((0..bands)
        .map(|l| coeffs[l * l..(l + 1) * (l + 1)].iter().map(|c| c * c).sum())
        .collect())
}

/// Per-band, per-channel energy of an RGB expansion (see [`band_energy`]).
pub fn band_energy_rgb(coeffs: &[[f64; 3]]) -> Result<Vec<[f64; 3]>, ShError> {
    check_rgb("RGB SH coefficients", coeffs)?;
    rgb::map(coeffs, band_energy)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sh::eval_basis_f64;
    use prt_test_support::Rng;
    use std::f64::consts::PI;

    /// Gauss-Legendre nodes and weights on [-1, 1] ([`crate::sh::quadrature::gauss_legendre`]),
    /// exact for polynomials of degree <= 2n-1, as `(node, weight)` pairs: the sh tests' rule.
    pub(crate) fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
        let g = crate::sh::quadrature::gauss_legendre(n).expect("at least 1 point");
        g.x.into_iter().zip(g.w).collect()
    }

    /// Product grid (Gauss-Legendre in z × equispaced φ) integrating every spherical polynomial
    /// of degree <= `degree` exactly: `(direction, weight)` pairs.
    pub(crate) fn sphere_quadrature(degree: usize) -> Vec<([f64; 3], f64)> {
        let nz = degree / 2 + 1;
        let nphi = degree + 1;
        let mut q = Vec::with_capacity(nz * nphi);
        for (z, w) in gauss_legendre(nz) {
            let r = (1.0 - z * z).sqrt();
            for j in 0..nphi {
                let phi = 2.0 * PI * (j as f64 + 0.5) / nphi as f64;
                q.push((
                    [r * phi.cos(), r * phi.sin(), z],
                    w * 2.0 * PI / nphi as f64,
                ));
            }
        }
        q
    }

    #[test]
    fn reconstruct_matches_basis_sum() {
        let mut rng = Rng::new(1);
        let c = rng.signed_vec(36);
        let d = [0.2, -0.7, 0.4];
        let y = eval_basis_f64(6, d);
        let direct: f64 = c.iter().zip(&y).map(|(a, b)| a * b).sum();
        // Same arithmetic, same order: equal to the last bit.
        assert_eq!(reconstruct(&c, d).unwrap(), direct);
        // Batch (large enough to run in parallel) equals one-at-a-time.
        let dirs: Vec<[f64; 3]> = (0..2000)
            .map(|_| [rng.signed(), rng.signed(), rng.signed() + 1.5])
            .collect();
        let mut out = vec![0.0; dirs.len()];
        reconstruct_batch(&c, &dirs, &mut out).unwrap();
        for (d, o) in dirs.iter().zip(&out) {
            assert_eq!(*o, reconstruct(&c, *d).unwrap());
        }
        // RGB: channel k equals the scalar reconstruction of channel k.
        let (r, g, b) = (rng.signed_vec(36), rng.signed_vec(36), rng.signed_vec(36));
        let rgb = rgb_from_channels(&r, &g, &b).unwrap();
        let v = reconstruct_rgb(&rgb, d).unwrap();
        for (k, ch) in [&r, &g, &b].into_iter().enumerate() {
            assert!((v[k] - reconstruct(ch, d).unwrap()).abs() < 1e-15);
            assert_eq!(&rgb_channel(&rgb, k).unwrap(), ch);
        }
        let mut outc = vec![[0.0; 3]; dirs.len()];
        reconstruct_rgb_batch(&rgb, &dirs, &mut outc).unwrap();
        assert_eq!(outc[1234], reconstruct_rgb(&rgb, dirs[1234]).unwrap());
    }

    #[test]
    fn dot_equals_quadrature_and_energy_is_parseval() {
        let mut rng = Rng::new(7);
        let (na, nb) = (7, 5);
        let a = rng.signed_vec(na * na);
        let b = rng.signed_vec(nb * nb);
        // The product has degree (na-1)+(nb-1) = 10: the product grid integrates it exactly, so
        // the quadrature differs from the coefficient dot by rounding only (sum of ~100 terms).
        let q = sphere_quadrature(na + nb - 2);
        let (mut int_ab, mut int_aa) = (0.0, 0.0);
        for (d, w) in &q {
            let fa = reconstruct(&a, *d).unwrap();
            int_ab += w * fa * reconstruct(&b, *d).unwrap();
        }
        for (d, w) in &sphere_quadrature(2 * na - 2) {
            let fa = reconstruct(&a, *d).unwrap();
            int_aa += w * fa * fa;
        }
        let d = dot(&a, &b).unwrap();
        assert!((d - int_ab).abs() < 1e-12, "dot {d} vs quadrature {int_ab}");
        let e: f64 = band_energy(&a).unwrap().iter().sum();
        assert!(
            (e - int_aa).abs() < 1e-12 * int_aa,
            "energy {e} vs ∫f² {int_aa}"
        );
        // Band energy of a single basis function: 1 in its band, 0 elsewhere.
        let mut unit = vec![0.0; 16];
        unit[crate::sh::index(2, -1)] = 1.0;
        assert_eq!(band_energy(&unit).unwrap(), vec![0.0, 0.0, 1.0, 0.0]);
        // RGB dot and energy are per channel.
        let rgb =
            rgb_from_channels(&a, &a.iter().map(|x| 2.0 * x).collect::<Vec<_>>(), &a).unwrap();
        let de = dot_rgb(&rgb, &rgb).unwrap();
        assert!((de[1] - 4.0 * de[0]).abs() < 1e-12 && de[0] == de[2]);
        let be = band_energy_rgb(&rgb).unwrap();
        assert!((be.iter().map(|e| e[0]).sum::<f64>() - e).abs() < 1e-13);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(reconstruct(&[1.0, 0.0], [0.0, 0.0, 1.0]).is_err());
        assert!(reconstruct(&[], [0.0, 0.0, 1.0]).is_err());
        assert!(reconstruct(&[1.0; 4], [0.0, 0.0, 0.0]).is_err());
        assert!(reconstruct(&[f64::NAN, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).is_err());
        assert!(reconstruct_rgb(&[[1.0, f64::INFINITY, 0.0]], [0.0, 0.0, 1.0]).is_err());
        let mut out = [0.0; 2];
        assert!(reconstruct_batch(&[1.0], &[[0.0, 0.0, 1.0]], &mut out).is_err());
        assert_eq!(
            reconstruct_batch(&[1.0], &[[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], &mut out),
            Err(ShError::BadDirectionAt {
                index: 1,
                dir: [0.0, 0.0, 0.0]
            })
        );
        assert!(dot(&[1.0; 4], &[1.0; 3]).is_err());
        assert!(rgb_from_channels(&[1.0; 4], &[1.0], &[1.0; 4]).is_err());
        assert!(rgb_channel(&[[0.0; 3]], 3).is_err());
    }
}
