//! Per-point transfer integrals.
//!
//! Conventions (SH as in [`crate::sh`]; directions in asset space, z the polar axis):
//! - **Diffuse transfer** `T` (length `n²`, per colour channel) includes `albedo / π`: the exit
//!   radiance under distant incident radiance with SH coefficients `L` is `L_out = Σ_i T_i L_i`.
//! - **Unshadowed**: `T_lm = (ρ/π) A_l y_lm(n)` with the clamped-cosine band factors `A_l`
//!   (Ramamoorthi & Hanrahan 2001; the Funk-Hecke theorem for `max(n·ω, 0)`): analytic, no rays.
//! - **Shadowed**: `T = (ρ/π) ∫_H V(ω) y(ω) (n·ω) dω ≈ (ρ/N) Σ_{visible k} y(ω_k)` with
//!   cosine-weighted `ω_k` (density `cos θ/π`, so the cosine and the `π` cancel).
//! - **Interreflected**: each occluded sample also transports the exit radiance of the hit point,
//!   `T(v) = T_shadowed(v) + (ρ(v)/N) Σ_{occluded k} T(hit_k)` (Sloan, Kautz & Snyder 2002,
//!   section 5), `T(hit)` interpolated barycentrically from the points of the hit triangle. The
//!   weights `1/N` per sample make every row of the bounce operator sum to `ρ(v)` times the
//!   occluded fraction, at most `ρ(v) <= 1`: the discrete transport is non-expansive.
//! - **Glossy transfer matrix** `M` (`n² × n²`, row-major, row = incident-radiance coefficient,
//!   column = source-lighting coefficient) gives the transferred incident radiance at the point,
//!   `L_in = M L`, over the upper hemisphere of the normal (below it the surface itself blocks):
//!   `M_ij = ∫_H y_i(ω) [V(ω) y_j(ω) + (1 - V(ω)) T_j(hit(ω))] dω`, estimated with uniform
//!   hemisphere samples, `(2π/N) Σ_k`. The second term (interreflected only) uses the diffuse
//!   transfer of the hit point, i.e. bounces are diffuse. At run time a BRDF lobe turns `L_in`
//!   into exit radiance: for a lobe that is a ZH `g_l` around the reflected view direction `r`
//!   (e.g. normalised Phong, cosine folded in), `L_out = Σ_lm sqrt(4π/(2l+1)) g_l y_lm(r) (M L)_lm`
//!   (Sloan, Kautz & Snyder 2002, section 6).
//!
//! In this module transfer is computed for unit albedo; the bake scales by `ρ`.

use crate::sh::Evaluator64;
use glam::DVec3;
use std::f64::consts::PI;

/// Band factor `A_l` of the clamped cosine `max(cos θ, 0)`, so that the irradiance of radiance
/// `L` is `E_lm = A_l L_lm` (Ramamoorthi & Hanrahan, "An Efficient Representation for Irradiance
/// Environment Maps", SIGGRAPH 2001, eq. 8-9): owned by [`crate::sh::zonal`].
pub use crate::sh::zonal::clamped_cosine_band;

/// Unshadowed diffuse transfer for unit albedo at unit normal `n`: `(1/π) A_l y_lm(n)`.
pub fn unshadowed(ev: &Evaluator64, n: DVec3, out: &mut [f64]) {
    ev.eval_unit_unchecked(n.to_array(), out);
    let bands = ev.bands();
    for l in 0..bands {
        let a = clamped_cosine_band(l) / PI;
        for v in &mut out[l * l..(l + 1) * (l + 1)] {
            *v *= a;
        }
    }
}

/// A quadrature on the hemisphere around `n` that is exact for polynomials of degree
/// `<= degree` in the direction's components: Gauss-Legendre in `cos θ ∈ [0, 1]` times
/// `degree + 1` equispaced azimuths. Returns `(direction, weight)` pairs; weights sum to `2π`.
pub fn hemisphere_quadrature(n: DVec3, degree: usize) -> Vec<(DVec3, f64)> {
    let (t, b) = n.any_orthonormal_pair();
    let g = crate::sh::quadrature::gauss_legendre(degree / 2 + 1).expect("at least 1 point");
    let nphi = degree + 1;
    let mut out = Vec::with_capacity(g.x.len() * nphi);
    // From the largest node down, the order the bake's sums have always run in.
    for (xi, wi) in g.x.iter().zip(&g.w).rev() {
        let z = 0.5 * (xi + 1.0);
        let r = (1.0 - z * z).max(0.0).sqrt();
        for k in 0..nphi {
            let phi = 2.0 * PI * (k as f64 + 0.5) / nphi as f64;
            let d = t * (r * phi.cos()) + b * (r * phi.sin()) + n * z;
            out.push((d, 0.5 * wi * 2.0 * PI / nphi as f64));
        }
    }
    out
}

/// Unshadowed glossy matrix `∫_H y_i y_j dω` over the hemisphere of `n`, exactly (the integrand
/// is a polynomial of degree `2(bands-1)`, see [`hemisphere_quadrature`]). Row-major `n² × n²`.
pub fn unshadowed_glossy(ev: &Evaluator64, n: DVec3, out: &mut [f64]) {
    let nc = ev.len();
    out[..nc * nc].fill(0.0);
    let mut y = vec![0.0; nc];
    for (d, w) in hemisphere_quadrature(n, 2 * (ev.bands() - 1)) {
        ev.eval_unit_unchecked(d.to_array(), &mut y);
        add_outer(out, &y, &y, w);
    }
}

/// `m += w a bᵀ` for row-major `m` (`a.len() × b.len()`).
#[inline]
pub fn add_outer(m: &mut [f64], a: &[f64], b: &[f64], w: f64) {
    let nb = b.len();
    for (i, &ai) in a.iter().enumerate() {
        let s = w * ai;
        if s == 0.0 {
            continue;
        }
        for (mij, &bj) in m[i * nb..(i + 1) * nb].iter_mut().zip(b) {
            *mij += s * bj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_factors_match_the_closed_form() {
        // Closed form for even l >= 2: A_l = 2π (-1)^(l/2 - 1) / ((l+2)(l-1)) * l! / (2^l ((l/2)!)²).
        let fact = |n: usize| (1..=n).fold(1.0f64, |a, k| a * k as f64);
        for l in (2..=20).step_by(2) {
            let closed = 2.0 * PI * if (l / 2 - 1) % 2 == 0 { 1.0 } else { -1.0 }
                / ((l + 2) as f64 * (l - 1) as f64)
                * fact(l)
                / (2f64.powi(l as i32) * fact(l / 2).powi(2));
            assert!((clamped_cosine_band(l) - closed).abs() < 1e-14, "l={l}");
        }
        assert_eq!(clamped_cosine_band(4), -PI / 24.0);
        assert_eq!(clamped_cosine_band(5), 0.0);
    }

    #[test]
    fn unshadowed_equals_hemisphere_quadrature() {
        // Independent oracle: (1/π) ∫_H (n·ω) y(ω) dω by a quadrature exact for the polynomial
        // integrand (degree bands). Agreement to 1e-14 (rounding only).
        let bands = 8;
        let ev = Evaluator64::new(bands).unwrap();
        let nc = bands * bands;
        let mut t = vec![0.0; nc];
        let mut y = vec![0.0; nc];
        for n in [
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(0.36, -0.48, 0.8),
            DVec3::new(-1.0, 2.0, -0.5).normalize(),
        ] {
            unshadowed(&ev, n, &mut t);
            let mut q = vec![0.0; nc];
            for (d, w) in hemisphere_quadrature(n, bands + 2) {
                ev.eval_unit_unchecked(d.to_array(), &mut y);
                for i in 0..nc {
                    q[i] += w * n.dot(d) * y[i] / PI;
                }
            }
            for i in 0..nc {
                assert!(
                    (t[i] - q[i]).abs() < 1e-14,
                    "n={n:?} i={i}: {} vs {}",
                    t[i],
                    q[i]
                );
            }
        }
    }

    #[test]
    fn glossy_unshadowed_is_half_the_identity_for_even_products() {
        // Around +z, ∫_H y_i y_j = δ_ij / 2 whenever y_i y_j is even in z (l_i + l_j even) and the
        // m match: the product integrates to half of the full-sphere value. Check the trace.
        let ev = Evaluator64::new(3).unwrap();
        let mut m = vec![0.0; 81];
        unshadowed_glossy(&ev, DVec3::Z, &mut m);
        for i in 0..9 {
            assert!(
                (m[i * 9 + i] - 0.5).abs() < 1e-14,
                "diag {i}: {}",
                m[i * 9 + i]
            );
        }
        // y_00 y_10 over the upper hemisphere: (1/√4π)(√(3/4π)) π = √3/4.
        assert!((m[2] - 3f64.sqrt() / 4.0).abs() < 1e-14);
    }
}
