//! The watertight test for up to [`W`] rays at once against one triangle, for rays that share
//! their origin (bit for bit) and their axis permutation: a packet's leaf test.
//!
//! Per lane it performs exactly the f32 operations of [`WatertightRay::intersect`], in the same
//! order (no FMA, Rust never contracts), so a lane's answer is bit-identical to the scalar one:
//! - the triangle's vertices minus the shared origin, and their components in the permutation's
//!   order, are the same for every lane, so they are computed once ([`ShearTri`]) instead of per
//!   ray and triangle;
//! - the permutation is fixed for the call, so no lane selects components at run time and the
//!   lane loops are plain `[f32; W]` arithmetic that LLVM vectorises (SSE2: two registers);
//! - a lane whose edge function rounds to exactly 0 takes the scalar test (its f64 fallback), by
//!   the `redo` mask: rare, and then by definition the scalar answer.

use super::WatertightRay;

/// Lanes per call.
pub(crate) const W: usize = 8;

/// Up to [`W`] prepared rays sharing origin and permutation, in structure-of-arrays form.
#[derive(Clone, Copy)]
pub(crate) struct RayLanes {
    pub sx: [f32; W],
    pub sy: [f32; W],
    pub sz: [f32; W],
    pub tmin: [f32; W],
    /// The lane's current upper bound (the ray's `tmax`, or its best hit's `t`).
    pub tmax: [f32; W],
}

impl RayLanes {
    /// Lanes that miss everything (`tmax < tmin`), to be filled by [`RayLanes::set`].
    pub fn empty() -> Self {
        RayLanes {
            sx: [0.0; W],
            sy: [0.0; W],
            sz: [0.0; W],
            tmin: [1.0; W],
            tmax: [0.0; W],
        }
    }

    /// Lane `i` := `r` with upper bound `tmax`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, r: &WatertightRay, tmax: f32) {
        let [sx, sy, sz] = r.shear();
        self.sx[i] = sx;
        self.sy[i] = sy;
        self.sz[i] = sz;
        self.tmin[i] = r.tmin;
        self.tmax[i] = tmax;
    }
}

/// A triangle's vertices minus the shared origin, each as its `[kx, ky, kz]` components.
#[derive(Clone, Copy, Default)]
pub(crate) struct ShearTri([[f32; 3]; 3]);

impl ShearTri {
    /// From the origin-relative vertices `rel` (`p - origin`, as [`WatertightRay::intersect`]
    /// computes them) and the lanes' permutation.
    #[inline(always)]
    pub fn new(rel: &[[f32; 3]; 3], perm: [usize; 3]) -> Self {
        let mut s = [[0.0f32; 3]; 3];
        for (s, v) in s.iter_mut().zip(rel) {
            *s = [v[perm[0]], v[perm[1]], v[perm[2]]];
        }
        ShearTri(s)
    }
}

/// What [`intersect_lanes`] found, lane `i` in bit `i`.
pub(crate) struct LaneHits {
    /// Lanes with a hit in `[tmin, tmax]`: `(t[i], u[i], v[i])` as the scalar test returns.
    pub hit: u32,
    /// Lanes with an edge function of exactly 0: their answer is the scalar test's instead.
    pub redo: u32,
    pub t: [f32; W],
    pub u: [f32; W],
    pub v: [f32; W],
}

/// The watertight test of every lane of `r` against `tri` (see the module docs).
#[inline(always)]
pub(crate) fn intersect_lanes(r: &RayLanes, tri: &ShearTri) -> LaneHits {
    let [[akx, aky, az0], [bkx, bky, bz0], [ckx, cky, cz0]] = tri.0;
    let mut ok = [false; W];
    let mut zero = [false; W];
    let mut t = [0.0f32; W];
    let mut uu = [0.0f32; W];
    let mut vv = [0.0f32; W];
    for i in 0..W {
        let (sx, sy, sz) = (r.sx[i], r.sy[i], r.sz[i]);
        let ax = akx - sx * az0;
        let ay = aky - sy * az0;
        let bx = bkx - sx * bz0;
        let by = bky - sy * bz0;
        let cx = ckx - sx * cz0;
        let cy = cky - sy * cz0;
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        zero[i] = (u == 0.0) | (v == 0.0) | (w == 0.0);
        let mixed = ((u < 0.0) | (v < 0.0) | (w < 0.0)) & ((u > 0.0) | (v > 0.0) | (w > 0.0));
        let det = u + v + w;
        let tz = u * (sz * az0) + v * (sz * bz0) + w * (sz * cz0);
        let rcp = 1.0 / det;
        let ti = tz * rcp;
        ok[i] = !mixed & (det != 0.0) & (ti >= r.tmin[i]) & (ti <= r.tmax[i]);
        t[i] = ti;
        uu[i] = v * rcp;
        vv[i] = w * rcp;
    }
    let mut hit = 0;
    let mut redo = 0;
    for i in 0..W {
        hit |= u32::from(ok[i]) << i;
        redo |= u32::from(zero[i]) << i;
    }
    LaneHits {
        hit,
        redo,
        t,
        u: uu,
        v: vv,
    }
}

/// The lane kernel as an operation of an instruction set: [`intersect_lanes`]'s loops, or the
/// same arithmetic in AVX intrinsics.
pub(crate) trait LaneKernel: Copy {
    fn lanes(self, r: &RayLanes, tri: &ShearTri) -> LaneHits;
}

/// [`intersect_lanes`] with AVX intrinsics (x86-64-v3, through `pulp`'s safe wrappers): the same
/// IEEE operations in the same order, the comparisons with Rust's NaN semantics (`!=` unordered,
/// the others ordered), so every lane's bits equal the loop's.
#[cfg(target_arch = "x86_64")]
impl LaneKernel for pulp::x86::V3 {
    #[inline(always)]
    fn lanes(self, r: &RayLanes, tri: &ShearTri) -> LaneHits {
        use core::arch::x86_64::{
            __m256, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_NEQ_UQ,
        };
        let x = self.avx;
        let v = |a: [f32; W]| -> __m256 { pulp::cast(a) };
        let s = |a: f32| x._mm256_set1_ps(a);
        let mul = |a, b| x._mm256_mul_ps(a, b);
        let sub = |a, b| x._mm256_sub_ps(a, b);
        let add = |a, b| x._mm256_add_ps(a, b);
        let or = |a, b| x._mm256_or_ps(a, b);
        let [[akx, aky, az0], [bkx, bky, bz0], [ckx, cky, cz0]] = tri.0;
        let (sx, sy, sz) = (v(r.sx), v(r.sy), v(r.sz));
        let ax = sub(s(akx), mul(sx, s(az0)));
        let ay = sub(s(aky), mul(sy, s(az0)));
        let bx = sub(s(bkx), mul(sx, s(bz0)));
        let by = sub(s(bky), mul(sy, s(bz0)));
        let cx = sub(s(ckx), mul(sx, s(cz0)));
        let cy = sub(s(cky), mul(sy, s(cz0)));
        let u = sub(mul(cx, by), mul(cy, bx));
        let vv = sub(mul(ax, cy), mul(ay, cx));
        let w = sub(mul(bx, ay), mul(by, ax));
        let z = s(0.0);
        let eq = |a| x._mm256_cmp_ps::<_CMP_EQ_OQ>(a, z);
        let lt = |a| x._mm256_cmp_ps::<_CMP_LT_OQ>(a, z);
        let gt = |a| x._mm256_cmp_ps::<_CMP_GT_OQ>(a, z);
        let zero = or(or(eq(u), eq(vv)), eq(w));
        let mixed = x._mm256_and_ps(or(or(lt(u), lt(vv)), lt(w)), or(or(gt(u), gt(vv)), gt(w)));
        let det = add(add(u, vv), w);
        let tz = add(
            add(mul(u, mul(sz, s(az0))), mul(vv, mul(sz, s(bz0)))),
            mul(w, mul(sz, s(cz0))),
        );
        let rcp = x._mm256_div_ps(s(1.0), det);
        let t = mul(tz, rcp);
        let in_range = x._mm256_and_ps(
            x._mm256_cmp_ps::<_CMP_GE_OQ>(t, v(r.tmin)),
            x._mm256_cmp_ps::<_CMP_LE_OQ>(t, v(r.tmax)),
        );
        let ok = x._mm256_andnot_ps(
            mixed,
            x._mm256_and_ps(x._mm256_cmp_ps::<_CMP_NEQ_UQ>(det, z), in_range),
        );
        LaneHits {
            hit: x._mm256_movemask_ps(ok) as u32,
            redo: x._mm256_movemask_ps(zero) as u32,
            t: pulp::cast(t),
            u: pulp::cast(mul(vv, rcp)),
            v: pulp::cast(mul(w, rcp)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracer::Ray;
    use glam::Vec3;

    /// A hit's `(t, u, v)`.
    type Tuv = (f32, f32, f32);

    /// Lane answers (with the scalar test for `redo` lanes, as callers do) for `rays`, which
    /// share the origin and permutation, against `p`.
    /// `rays` (sharing origin and permutation) as lanes, and `p` relative to their origin.
    fn prepare(rays: &[Ray], p: &[Vec3; 3]) -> (Vec<WatertightRay>, RayLanes, ShearTri) {
        let wr: Vec<WatertightRay> = rays
            .iter()
            .map(|r| WatertightRay::new(r).unwrap())
            .collect();
        let mut rl = RayLanes::empty();
        for (i, w) in wr.iter().enumerate() {
            rl.set(i, w, w.tmax);
        }
        let rel = p.map(|v| (v - rays[0].origin).to_array());
        let st = ShearTri::new(&rel, wr[0].perm());
        (wr, rl, st)
    }

    fn lane_answers(rays: &[Ray], p: &[Vec3; 3]) -> (Vec<Option<Tuv>>, u32) {
        let (wr, rl, st) = prepare(rays, p);
        let h = intersect_lanes(&rl, &st);
        let answers = (0..rays.len())
            .map(|i| {
                if h.redo & (1 << i) != 0 {
                    wr[i].intersect(p, wr[i].tmax)
                } else if h.hit & (1 << i) != 0 {
                    Some((h.t[i], h.u[i], h.v[i]))
                } else {
                    None
                }
            })
            .collect();
        (answers, h.redo)
    }

    #[test]
    fn lanes_equal_the_scalar_test_bit_for_bit() {
        // Random triangles around a random origin, 8 rays per call of one permutation (z
        // dominant, +z), some with bounded intervals: every lane as the scalar test says, hits
        // and misses both common. Exact equality is the claim (same operations).
        let mut rng = prt_test_support::Rng::new(7);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..4000 {
            let o = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 - 1.0;
            let p =
                [(); 3].map(|_| o + Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, 0.2 + rng.f32()));
            let rays: Vec<Ray> = (0..W)
                .map(|i| {
                    let d = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, 1.0);
                    let mut r = Ray::new(o, d * (0.5 + rng.f32()));
                    if i % 3 == 0 {
                        r.tmax = rng.f32();
                    }
                    r
                })
                .collect();
            let (got, _) = lane_answers(&rays, &p);
            #[cfg(target_arch = "x86_64")]
            assert_v3_equal(&rays, &p);
            for (r, g) in rays.iter().zip(&got) {
                let w = WatertightRay::new(r).unwrap();
                let want = w.intersect(&p, w.tmax);
                assert_eq!(g.map(|h| h.0.to_bits()), want.map(|h| h.0.to_bits()));
                assert_eq!(*g, want, "{r:?} {p:?}");
                if want.is_some() {
                    hits += 1;
                } else {
                    misses += 1;
                }
            }
        }
        assert!(hits > 3000 && misses > 3000, "{hits} hits, {misses} misses");
    }

    #[test]
    fn exact_edge_and_vertex_hits_take_the_scalar_path() {
        // Axis-aligned rays (+z) from dyadic origins aimed at the vertices and edge midpoints of
        // a dyadic triangle: edge functions are exactly 0, so those lanes are `redo`, and the
        // lanes' answers are the exact hits t = 1 (the plane z = 1).
        let p = [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ];
        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.0), (0.5, 0.5)] {
            let o = Vec3::new(x, y, 0.0);
            let rays = [Ray::new(o, Vec3::Z), Ray::new(o, 2.0 * Vec3::Z)];
            let (got, redo) = lane_answers(&rays, &p);
            assert_eq!(redo & 0b11, 0b11, "({x}, {y})");
            for (a, want_t) in got.into_iter().zip([1.0f32, 0.5]) {
                let (t, u, v) = a.expect("inclusive hit");
                assert_eq!((t.to_bits(), u, v), (want_t.to_bits(), x, y), "({x}, {y})");
            }
        }
    }

    /// The AVX build of the lane kernel against the loops, field by field (where the CPU has
    /// AVX2).
    #[cfg(target_arch = "x86_64")]
    fn assert_v3_equal(rays: &[Ray], p: &[Vec3; 3]) {
        let Some(v3) = pulp::x86::V3::try_new() else {
            return;
        };
        let (_, rl, st) = prepare(rays, p);
        let a = intersect_lanes(&rl, &st);
        struct Op<'a>(pulp::x86::V3, &'a RayLanes, &'a ShearTri);
        impl pulp::WithSimd for Op<'_> {
            type Output = LaneHits;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) -> LaneHits {
                self.0.lanes(self.1, self.2)
            }
        }
        let b = pulp::Simd::vectorize(v3, Op(v3, &rl, &st));
        assert_eq!((a.hit, a.redo), (b.hit, b.redo));
        let bits = |x: [f32; W]| x.map(f32::to_bits);
        for (m, (x, y)) in [(a.t, b.t), (a.u, b.u), (a.v, b.v)].into_iter().enumerate() {
            // Compare where the loop's values are defined (every lane; NaN bits included).
            assert_eq!(bits(x), bits(y), "field {m}");
        }
    }
}
