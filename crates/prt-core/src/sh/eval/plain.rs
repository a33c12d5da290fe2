//! The plain recurrence (`UNROLLED_MAX_BANDS < bands <= PLAIN_MAX_BANDS`), `W` directions in
//! lock-step, and the sinks it writes through (module docs of [`super`]).

use super::{rho_of, Evaluator};
use crate::sh::assoc_legendre::P00;
use crate::sh::Real;

impl<T: Real> Evaluator<T> {
    /// The recurrence of the module doc for `W` directions in lock-step (`out`: `W` blocks of
    /// `n²`). No rescaling: below [`PLAIN_MAX_BANDS`](super::PLAIN_MAX_BANDS) a column that
    /// starts below the normal range (`ρ` tiny) cannot grow back to a significant size (see
    /// [`Self::eval_high`]).
    #[inline(always)]
    pub(super) fn plain_lanes<const W: usize, S: Sink<T, W>>(&self, d: &[[T; 3]; W], out: &mut S) {
        let n = self.bands;
        let p00 = T::c(P00);
        let sqrt2 = T::SQRT_2();
        // z enters as `z·p = s (p - w p)`, s = sign z, w = 1-|z| = ρ²/(1+|z|) from x and y: near
        // the poles an ulp of z is a large error in 1-|z| ≈ ρ²/2 (which is what P̄_lm depends on
        // there), costing ~l²/2 ulp; w keeps the full relative precision of ρ. This is what makes
        // f32 reach 1e-5 at l = 32 close to the poles.
        let mut sg = [T::one(); W];
        let mut w = [T::zero(); W];
        let mut rho = [T::zero(); W];
        let mut u = [T::one(); W];
        let mut v = [T::zero(); W];
        for i in 0..W {
            let [x, y, z] = d[i];
            rho[i] = rho_of(x, y);
            w[i] = rho[i] * rho[i] / (T::one() + z.abs());
            if z < T::zero() {
                sg[i] = -T::one();
            }
            // (u, v) = (1, 0) on the poles, where every m != 0 value is zero through P̄_mm.
            if rho[i] > T::zero() {
                u[i] = x / rho[i];
                v[i] = y / rho[i];
            }
        }
        // m = 0: the zonal column.
        out.put(0, [p00; W]);
        if n == 1 {
            return;
        }
        let mut p1 = [T::zero(); W];
        let mut p2 = [p00; W];
        let k1 = self.table.pm1[0];
        for i in 0..W {
            p1[i] = k1 * sg[i] * (p00 - w[i] * p00);
        }
        out.put(2, p1);
        let mut tab = self.table.ab.iter();
        for l in 2..n {
            let &(a, ab) = tab.next().expect("recurrence table matches band count");
            let base = l * (l + 1);
            for i in 0..W {
                let p = a * sg[i] * (p1[i] - w[i] * p1[i]) - ab * p2[i];
                p2[i] = p1[i];
                p1[i] = p;
            }
            out.put(base, p1);
        }
        // m >= 1: azimuth by complex multiplication, sectoral start, then the column.
        let mut c = [T::one(); W];
        let mut s = [T::zero(); W];
        let mut pmm = [p00; W];
        let mut cs = [T::zero(); W];
        let mut sn = [T::zero(); W];
        let (mut vp, mut vn) = ([T::zero(); W], [T::zero(); W]);
        for m in 1..n {
            let km = self.table.pmm[m];
            let base = m * (m + 1);
            for i in 0..W {
                let (c2, s2) = (u[i] * c[i] - v[i] * s[i], v[i] * c[i] + u[i] * s[i]);
                c[i] = c2;
                s[i] = s2;
                pmm[i] = km * rho[i] * pmm[i];
                cs[i] = sqrt2 * c2;
                sn[i] = sqrt2 * s2;
                vp[i] = pmm[i] * cs[i];
                vn[i] = pmm[i] * sn[i];
            }
            out.put(base + m, vp);
            out.put(base - m, vn);
            if m + 1 == n {
                break;
            }
            let k1 = self.table.pm1[m];
            let base = (m + 1) * (m + 2);
            for i in 0..W {
                p2[i] = pmm[i];
                p1[i] = k1 * sg[i] * (pmm[i] - w[i] * pmm[i]);
                vp[i] = p1[i] * cs[i];
                vn[i] = p1[i] * sn[i];
            }
            out.put(base + m, vp);
            out.put(base - m, vn);
            for l in (m + 2)..n {
                let &(a, ab) = tab.next().expect("recurrence table matches band count");
                let base = l * (l + 1);
                for i in 0..W {
                    let p = a * sg[i] * (p1[i] - w[i] * p1[i]) - ab * p2[i];
                    p2[i] = p1[i];
                    p1[i] = p;
                    vp[i] = p * cs[i];
                    vn[i] = p * sn[i];
                }
                out.put(base + m, vp);
                out.put(base - m, vn);
            }
        }
    }
}

/// Where the lock-step recurrence puts value `idx` of its `W` lanes.
pub(super) trait Sink<T, const W: usize> {
    fn put(&mut self, idx: usize, v: [T; W]);
}

/// One direction, straight into its output slice.
pub(super) struct Direct<'a, T>(pub(super) &'a mut [T]);

impl<T: Copy> Sink<T, 1> for Direct<'_, T> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [T; 1]) {
        self.0[idx] = v[0];
    }
}

/// An f64 evaluation written into an f32 (or f64) output, rounding once.
pub(super) struct Narrow<'a, T>(pub(super) &'a mut [T]);

impl<T: Real> Sink<f64, 1> for Narrow<'_, T> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [f64; 1]) {
        self.0[idx] = T::c(v[0]);
    }
}

/// A unit direction of type `T` as an f64 unit vector (renormalised: an f32 unit vector is
/// only unit to ~6e-8, which the f64 recurrence would see as a radial error).
#[inline]
pub(super) fn widen_unit<T: Real>(d: [T; 3]) -> [f64; 3] {
    let (x, y, z) = (d[0].f64(), d[1].f64(), d[2].f64());
    let inv = (x * x + y * y + z * z).sqrt().recip();
    [x * inv, y * inv, z * inv]
}

/// `W` directions, lane-major (`[idx][lane]`).
pub(super) struct Soa<'a, T, const W: usize>(pub(super) &'a mut [[T; W]]);

impl<T: Copy, const W: usize> Sink<T, W> for Soa<'_, T, W> {
    #[inline(always)]
    fn put(&mut self, idx: usize, v: [T; W]) {
        self.0[idx] = v;
    }
}
