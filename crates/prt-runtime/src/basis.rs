//! The real SH basis of bands 0..=3 (16 functions) as polynomials in the direction's `x, y, z`,
//! in prtbake's convention (orthonormal, Condon-Shortley phase, index `l(l+1)+m`, README "SH
//! conventions"). One description feeds the shader text ([`crate::shader`]) and the Rust
//! evaluation the tests compare with `prt_core::sh::eval_basis_f64`.
//!
//! Every polynomial is homogeneous of degree `l` (`3z² - 1` written `2z² - x² - y²`), so it is
//! the basis function on the unit sphere.

use std::f64::consts::PI;

/// The band count the run-time functions cover (16 coefficients).
pub const MAX_BANDS: usize = 4;
/// Coefficients at [`MAX_BANDS`].
pub const MAX_COEFFS: usize = MAX_BANDS * MAX_BANDS;

/// One monomial `c x^a y^b z^c`.
#[derive(Debug, Clone, Copy)]
pub struct Term {
    pub coef: f64,
    pub pow: [u8; 3],
}

fn t(coef: f64, x: u8, y: u8, z: u8) -> Term {
    Term {
        coef,
        pow: [x, y, z],
    }
}

/// The 16 basis functions, each a sum of monomials.
pub fn basis_polynomials() -> Vec<Vec<Term>> {
    let k0 = 0.5 / PI.sqrt();
    let k1 = (3.0 / (4.0 * PI)).sqrt();
    let k2 = 0.5 * (15.0 / PI).sqrt();
    let k20 = 0.25 * (5.0 / PI).sqrt();
    let k22 = 0.25 * (15.0 / PI).sqrt();
    let k33 = 0.25 * (35.0 / (2.0 * PI)).sqrt();
    let k32 = 0.5 * (105.0 / PI).sqrt();
    let k31 = 0.25 * (21.0 / (2.0 * PI)).sqrt();
    let k30 = 0.25 * (7.0 / PI).sqrt();
    let k32b = 0.25 * (105.0 / PI).sqrt();
    // Condon-Shortley phase: odd m (either sign) negated.
    vec![
        vec![t(k0, 0, 0, 0)],
        vec![t(-k1, 0, 1, 0)],
        vec![t(k1, 0, 0, 1)],
        vec![t(-k1, 1, 0, 0)],
        vec![t(k2, 1, 1, 0)],
        vec![t(-k2, 0, 1, 1)],
        vec![t(2.0 * k20, 0, 0, 2), t(-k20, 2, 0, 0), t(-k20, 0, 2, 0)],
        vec![t(-k2, 1, 0, 1)],
        vec![t(k22, 2, 0, 0), t(-k22, 0, 2, 0)],
        vec![t(-3.0 * k33, 2, 1, 0), t(k33, 0, 3, 0)],
        vec![t(k32, 1, 1, 1)],
        vec![t(-4.0 * k31, 0, 1, 2), t(k31, 2, 1, 0), t(k31, 0, 3, 0)],
        vec![
            t(2.0 * k30, 0, 0, 3),
            t(-3.0 * k30, 2, 0, 1),
            t(-3.0 * k30, 0, 2, 1),
        ],
        vec![t(-4.0 * k31, 1, 0, 2), t(k31, 3, 0, 0), t(k31, 1, 2, 0)],
        vec![t(k32b, 2, 0, 1), t(-k32b, 0, 2, 1)],
        vec![t(-k33, 3, 0, 0), t(3.0 * k33, 1, 2, 0)],
    ]
}

/// The 16 basis values at `d` from [`basis_polynomials`] with every coefficient rounded to f32
/// as the shaders hold it, evaluated in f64.
pub fn eval_basis(d: [f64; 3]) -> [f64; MAX_COEFFS] {
    let mut y = [0.0; MAX_COEFFS];
    for (yi, terms) in y.iter_mut().zip(basis_polynomials()) {
        *yi = terms
            .iter()
            .map(|m| {
                (m.coef as f32 as f64)
                    * d[0].powi(m.pow[0] as i32)
                    * d[1].powi(m.pow[1] as i32)
                    * d[2].powi(m.pow[2] as i32)
            })
            .sum();
    }
    y
}
