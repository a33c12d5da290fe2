//! Hand-unrolled polynomials for `bands <= UNROLLED_MAX_BANDS` (module docs of [`super`]).

use super::UNROLLED_MAX_BANDS;
use crate::sh::assoc_legendre::P00;
use crate::sh::Real;

/// Hand-unrolled polynomials for `n <= 5` bands (Sloan, "Stupid Spherical Harmonics Tricks",
/// 2008, appendix, with the Condon-Shortley phase), `W` directions in lock-step. They equal the
/// recurrence to a few ulps on unit input (tested).
#[inline(always)]
pub(super) fn small_lanes<T: Real, const W: usize>(n: usize, d: &[[T; 3]; W], out: &mut [T]) {
    debug_assert!(n <= UNROLLED_MAX_BANDS);
    let nc = n * n;
    let k = |v: f64| T::c(v);
    for (i, &[x, y, z]) in d.iter().enumerate() {
        let o = &mut out[i * nc..(i + 1) * nc];
        o[0] = k(P00);
        if n < 2 {
            continue;
        }
        let c1 = k(0.4886025119029199);
        o[1] = -c1 * y;
        o[2] = c1 * z;
        o[3] = -c1 * x;
        if n < 3 {
            continue;
        }
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let c2 = k(1.0925484305920792);
        o[4] = c2 * x * y;
        o[5] = -c2 * y * z;
        o[6] = k(0.94617469575756) * zz - k(0.31539156525252);
        o[7] = -c2 * x * z;
        o[8] = k(0.5462742152960396) * (xx - yy);
        if n < 4 {
            continue;
        }
        let c33 = k(0.5900435899266435);
        let c31 = k(0.4570457994644657);
        let t = k(5.0) * zz - T::one();
        o[9] = -c33 * y * (k(3.0) * xx - yy);
        o[10] = k(2.8906114426405543) * x * y * z;
        o[11] = -c31 * y * t;
        o[12] = k(0.3731763325901154) * z * (k(5.0) * zz - k(3.0));
        o[13] = -c31 * x * t;
        o[14] = k(1.4453057213202771) * z * (xx - yy);
        o[15] = -c33 * x * (xx - k(3.0) * yy);
        if n < 5 {
            continue;
        }
        let c43 = k(1.7701307697799304);
        let c41 = k(0.6690465435572892);
        let (t2, t1) = (k(7.0) * zz - T::one(), k(7.0) * zz - k(3.0));
        let xmy = xx - yy;
        o[16] = k(2.5033429417967046) * x * y * xmy;
        o[17] = -c43 * y * z * (k(3.0) * xx - yy);
        o[18] = k(0.94617469575756) * x * y * t2;
        o[19] = -c41 * y * z * t1;
        o[20] = k(0.10578554691520431) * ((k(35.0) * zz - k(30.0)) * zz + k(3.0));
        o[21] = -c41 * x * z * t1;
        o[22] = k(0.47308734787878) * xmy * t2;
        o[23] = -c43 * x * z * (xx - k(3.0) * yy);
        o[24] = k(0.6258357354491761) * (xx * xx - k(6.0) * xx * yy + yy * yy);
    }
}
