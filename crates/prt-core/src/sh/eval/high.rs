//! High bands (`bands > PLAIN_MAX_BANDS`): the compensated, rescaled single-direction
//! recurrence (module docs of [`super`]).

use super::{rho_of, Evaluator};
use crate::sh::assoc_legendre::P00;
use crate::sh::Real;

impl<T: Real> Evaluator<T> {
    /// High bands (`n >` [`PLAIN_MAX_BANDS`](super::PLAIN_MAX_BANDS)): the recurrence with two
    /// additions.
    ///
    /// 1. **Compensation of the input rounding.** The rounded unit vector has
    ///    `ε = ρ²+z²-1 ≠ 0` and `δ = u²+v²-1 ≠ 0` of order 1e-16. The recurrence treats `ρ` and
    ///    `z` as independent, so it evaluates a function slightly *off* the sphere, and the error
    ///    is systematic: Unsöld's sum moved by about `l·ε·κ(θ)`, i.e. linearly in `l` (κ grows
    ///    towards the poles; up to 1.5e-12 at `l = 2000`). We evaluate instead at the radial
    ///    projection `(ρ, z)(1-ε/2)`: `ρ^m` picks up `1 - mε/2` (folded with the azimuth's
    ///    `1 - mδ/2` into one factor per column) and `z` becomes `z + z_lo`, `z_lo = -zε/2`,
    ///    whose effect `z_lo ∂P̄/∂z` is carried by the differentiated recurrence alongside (the
    ///    `zl` argument of the shared column recurrence, `assoc_legendre.rs`). `ε`, `δ` are
    ///    computed exactly with FMA products. Measured (`examples/sh_accuracy.rs`, worst of 20 random
    ///    directions): Unsöld's error at l = 2000 drops from 1.5e-12 to 1.3e-14.
    /// 2. **Sectoral rescaling** (Holmes & Featherstone 2002): `P̄_mm` is carried times
    ///    `2^(RESCALE_EXP k)` once it falls below `2^-RESCALE_EXP`, and unscaled as the column
    ///    grows back, so columns that start below the normal range keep full relative precision.
    pub(super) fn eval_high(&self, d: [T; 3], out: &mut [T]) {
        let n = self.bands;
        let [x, y, z] = d;
        let rho = rho_of(x, y);
        let half = T::c(0.5);
        let eps_r = sq2_minus_one(rho, z);
        let zl = -z * eps_r * half;
        let p00 = T::c(P00);
        self.table
            .column(0, p00, 0, z, zl, |l, p| out[l * (l + 1)] = p);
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
        let (mut pmm, mut k) = (p00, 0);
        for m in 1..n {
            let (c2, s2) = (u * c - v * s, v * c + u * s);
            c = c2;
            s = s2;
            (pmm, k) = self.table.sectoral_step(m, rho, pmm, k);
            let g = sqrt2 * (T::one() - T::c(m as f64) * h);
            let (gc, gs) = (g * c, g * s);
            self.table.column(m, pmm, k, z, zl, |l, p| {
                let base = l * (l + 1);
                out[base + m] = p * gc;
                out[base - m] = p * gs;
            });
        }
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
