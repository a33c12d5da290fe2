//! The packet's node test: for each of a node's 8 children, the packet's rays whose interval
//! overlaps the child's box. The packet's rays share their origin `o`, so the child planes
//! relative to it, `plane - o`, are computed once per node ([`RelPlanes`]); each ray then meets
//! the planes of axis `a` at `(plane - o) * inv_a` (`inv = 1/d`), one multiply per plane, and
//! takes the smaller as its entry (rays of any octant share a packet). Two builds of the same
//! arithmetic:
//! - [`Baseline`]: plain 8-wide loops (SSE2, whatever LLVM makes of them);
//! - `V3` (x86-64 with AVX2, chosen at run time through `pulp`, whose tokens make the
//!   intrinsics safe to call): one 256-bit register per plane set and one `vmovmskps` for the 8
//!   child bits.
//!
//! Conservative, so culling never loses a hit (the argument of Ize, "Robust BVH Ray Traversal",
//! JCGT 2013): each computed `fl(fl(plane - o) * fl(1/d))` is within `3u` relative of the exact
//! `(plane - o) / d` (`u = 2^-24`; a difference, a reciprocal and a product, each one rounding
//! relative to its result), and so are the max over the axes' entries and the min over their
//! exits. The entry is then scaled by `1 - 2^-20` and the exit by `1 + 2^-20` (`16u`, plus that
//! multiply's own rounding), so a positive computed entry is never later and a positive
//! computed exit never earlier than the exact one, whatever the origin's distance (a negative
//! entry is clamped to 0; a negative exit is exactly negative, the box behind the origin). The
//! exceptions are clamped inverses of direction components below `1e-12` of the largest (finite
//! products instead of `inf * 0`): their slabs are wrong only beyond `1e12` times the box's
//! distance along the other axes, far outside any scene. Every value is finite (decoded planes
//! of finite scenes; `inv` is never 0, infinite or NaN), so no NaN reaches the comparisons.
//! Empty slots decode to the node's corner and their bits mean nothing: the traversal skips
//! them by their `kind`.

use super::wide::WideNode;
use crate::tracer::watertight::lanes::{intersect_lanes, LaneHits, LaneKernel, RayLanes, ShearTri};

/// Entry planes are scaled by `1 - SLACK`, exit planes by `1 + SLACK` (see the module docs).
const SLACK: f32 = 1.0 / (1u32 << 20) as f32;

/// The packet's rays as the node test reads them, lane `l` at index `l` (up to 64 lanes, one bit
/// each of the lane masks): `1/d` (clamped) and the current bound (`tmax`, then the best hit).
pub(super) struct NodeLanes<'a> {
    pub inv: &'a [[f32; 3]],
    pub tmax: &'a [f32],
}

/// A node's child planes minus the packet's origin (`lx` the low x planes, `hx` the high ...).
pub(super) struct RelPlanes {
    lx: [f32; 8],
    hx: [f32; 8],
    ly: [f32; 8],
    hy: [f32; 8],
    lz: [f32; 8],
    hz: [f32; 8],
}

/// The 8-child slab test of one ray (`inv`, bound `tmax`): bit `c` set if the ray overlaps
/// child `c` somewhere in `[0, tmax]`. `near[c]` is lowered to the ray's entry into each child
/// it overlaps (the packet's nearest entry orders the children; it does not change any answer).
pub(super) trait SlabTest: Copy {
    fn child_hits(self, pl: &RelPlanes, inv: [f32; 3], tmax: f32, near: &mut [f32; 8]) -> u8;
}

/// The plain-loop build (any x86-64; other targets).
#[derive(Clone, Copy)]
pub(super) struct Baseline;

impl LaneKernel for Baseline {
    #[inline(always)]
    fn lanes(self, r: &RayLanes, tri: &ShearTri) -> LaneHits {
        intersect_lanes(r, tri)
    }
}

/// `_mm_max_ps(a, b)` / `_mm_min_ps(a, b)` lane semantics (the second operand on NaN or
/// equality), so both builds agree even on inputs the module docs exclude.
#[inline(always)]
fn mm_max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}
#[inline(always)]
fn mm_min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

impl SlabTest for Baseline {
    #[inline(always)]
    fn child_hits(self, pl: &RelPlanes, inv: [f32; 3], tmax: f32, near: &mut [f32; 8]) -> u8 {
        let [ix, iy, iz] = inv;
        let mut hb = 0u8;
        for (c, near) in near.iter_mut().enumerate() {
            let (ax, bx) = (pl.lx[c] * ix, pl.hx[c] * ix);
            let (ay, by) = (pl.ly[c] * iy, pl.hy[c] * iy);
            let (az, bz) = (pl.lz[c] * iz, pl.hz[c] * iz);
            let t0 = mm_max(mm_min(ax, bx), mm_max(mm_min(ay, by), mm_min(az, bz)));
            let t1 = mm_min(mm_max(ax, bx), mm_min(mm_max(ay, by), mm_max(az, bz)));
            let t0 = mm_max(t0 * (1.0 - SLACK), 0.0);
            let t1 = mm_min(t1 * (1.0 + SLACK), tmax);
            if t0 <= t1 {
                hb |= 1 << c;
                *near = mm_min(t0, *near);
            }
        }
        hb
    }
}

#[cfg(target_arch = "x86_64")]
impl SlabTest for pulp::x86::V3 {
    #[inline(always)]
    fn child_hits(self, pl: &RelPlanes, inv: [f32; 3], tmax: f32, near: &mut [f32; 8]) -> u8 {
        use core::arch::x86_64::{__m256, _CMP_LE_OQ};
        let [ix, iy, iz] = inv;
        let avx = self.avx;
        let v = |x: [f32; 8]| -> __m256 { pulp::cast(x) };
        let s = |x: f32| avx._mm256_set1_ps(x);
        let mul = |a, b| avx._mm256_mul_ps(a, b);
        let (max, min) = (
            |a, b| avx._mm256_max_ps(a, b),
            |a, b| avx._mm256_min_ps(a, b),
        );
        let (ax, bx) = (mul(v(pl.lx), s(ix)), mul(v(pl.hx), s(ix)));
        let (ay, by) = (mul(v(pl.ly), s(iy)), mul(v(pl.hy), s(iy)));
        let (az, bz) = (mul(v(pl.lz), s(iz)), mul(v(pl.hz), s(iz)));
        let t0 = max(min(ax, bx), max(min(ay, by), min(az, bz)));
        let t1 = min(max(ax, bx), min(max(ay, by), max(az, bz)));
        let t0 = max(mul(t0, s(1.0 - SLACK)), s(0.0));
        let t1 = min(mul(t1, s(1.0 + SLACK)), s(tmax));
        let hit = avx._mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1);
        let entry = avx._mm256_blendv_ps(s(f32::INFINITY), t0, hit);
        *near = pulp::cast(min(entry, v(*near)));
        avx._mm256_movemask_ps(hit) as u8
    }
}

/// Transposes the 8x8 bit matrix whose row `i` is byte `i` and column `j` bit `j` (Hacker's
/// Delight 7-3: three rounds of swapping off-diagonal blocks).
#[inline(always)]
fn transpose8(mut x: u64) -> u64 {
    let t = (x ^ (x >> 7)) & 0x00AA_00AA_00AA_00AA;
    x ^= t ^ (t << 7);
    let t = (x ^ (x >> 14)) & 0x0000_CCCC_0000_CCCC;
    x ^= t ^ (t << 14);
    let t = (x ^ (x >> 28)) & 0x0000_0000_F0F0_F0F0;
    x ^ t ^ (t << 28)
}

/// The node's planes, decoded, relative to the packet's origin `o`.
#[inline(always)]
fn rel_planes(node: &WideNode, o: [f32; 3]) -> RelPlanes {
    let rel = |k: usize| -> [f32; 8] {
        let a = k / 2;
        let mut r = [0.0f32; 8];
        for (r, &q) in r.iter_mut().zip(&node.q[k]) {
            *r = node.decode(a, q) - o[a];
        }
        r
    };
    RelPlanes {
        lx: rel(0),
        hx: rel(1),
        ly: rel(2),
        hy: rel(3),
        lz: rel(4),
        hz: rel(5),
    }
}

/// For each of the node's 8 child slots, the lanes of `m` whose ray (from the packet's origin
/// `o`) overlaps the child box, and the nearest entry of those lanes (`+inf` if none). The
/// bits of empty slots mean nothing (the caller skips them by `kind`).
#[inline(always)]
pub(super) fn child_masks<S: SlabTest>(
    simd: S,
    node: &WideNode,
    o: [f32; 3],
    pk: &NodeLanes,
    m: u64,
) -> ([u64; 8], [f32; 8]) {
    let pl = rel_planes(node, o);
    let mut cm = [0u64; 8];
    let mut near = [f32::INFINITY; 8];
    // Lanes in blocks of 8: each lane's 8 child bits go to one byte of `word`, and an 8x8 bit
    // transpose turns the block into one byte of lanes per child (no per-bit scatter).
    for blk in 0..8 {
        let mut lm = (m >> (8 * blk)) & 0xff;
        if lm == 0 {
            continue;
        }
        let mut word = 0u64;
        while lm != 0 {
            let j = lm.trailing_zeros() as usize;
            lm &= lm - 1;
            let l = 8 * blk + j;
            let hits = simd.child_hits(&pl, pk.inv[l], pk.tmax[l], &mut near);
            word |= u64::from(hits) << (8 * j);
        }
        let t = transpose8(word);
        for (c, mask) in cm.iter_mut().enumerate() {
            *mask |= ((t >> (8 * c)) & 0xff) << (8 * blk);
        }
    }
    (cm, near)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose8_transposes() {
        // Against the definition, bit by bit, on a few patterns.
        for x in [
            1u64,
            0x8000_0000_0000_0000,
            0x0123_4567_89AB_CDEF,
            u64::MAX,
            0xF0E1_D2C3,
        ] {
            let t = transpose8(x);
            for i in 0..8 {
                for j in 0..8 {
                    assert_eq!(
                        (t >> (8 * j + i)) & 1,
                        (x >> (8 * i + j)) & 1,
                        "{x:#x} ({i}, {j})"
                    );
                }
            }
        }
    }

    /// The planes of the boxes `b` relative to `o`, as [`rel_planes`] gives them for decoded
    /// planes equal to the boxes'.
    fn rel_of(b: &[([f32; 3], [f32; 3]); 8], o: [f32; 3]) -> RelPlanes {
        let set = |f: &dyn Fn(usize) -> f32| -> [f32; 8] { std::array::from_fn(f) };
        RelPlanes {
            lx: set(&|c| b[c].0[0] - o[0]),
            hx: set(&|c| b[c].1[0] - o[0]),
            ly: set(&|c| b[c].0[1] - o[1]),
            hy: set(&|c| b[c].1[1] - o[1]),
            lz: set(&|c| b[c].0[2] - o[2]),
            hz: set(&|c| b[c].1[2] - o[2]),
        }
    }

    /// `1/d` clamped as the packet does it.
    fn inv_of(d: [f32; 3]) -> [f32; 3] {
        super::super::packet::inv_dir(glam::Vec3::from(d))
    }

    #[test]
    fn the_node_test_never_culls_a_box_the_exact_ray_crosses() {
        // Boxes that just touch the ray (the exact f64 interval overlaps by nothing or a hair) from
        // origins up to 1e4 box sizes away: the f32 test must keep every one (Ize's bound), and
        // it must cull boxes the ray clearly misses, so the test cannot pass by keeping all.
        let mut rng = prt_test_support::Rng::new(7);
        let (mut kept, mut culled) = (0u32, 0u32);
        for _ in 0..20_000 {
            let far = [1.0f32, 1e2, 1e4][rng.below(3)];
            let o = [(); 3].map(|_| (rng.f32() * 2.0 - 1.0) * far);
            let d = [(); 3].map(|_| rng.f32() * 2.0 - 1.0);
            let tmax = f32::INFINITY;
            // A point on the ray at t in (0.5, 1.5) times the distance scale, and boxes with it
            // exactly on a face or corner (touching), or shifted off by 10% of their size.
            let t = (0.5 + rng.f32()) * far.max(1.0);
            let p = [0, 1, 2].map(|a| (o[a] as f64 + t as f64 * d[a] as f64) as f32);
            let size = 0.01 * far;
            let mut boxes = [([0.0f32; 3], [0.0f32; 3]); 8];
            for (c, b) in boxes.iter_mut().enumerate() {
                // Slots 0..6: `p` in the closed box, mostly on a face, edge or corner. Slots 6, 7:
                // the box 5 sizes off the ray's line, sideways (a clear miss).
                let off = if c < 6 {
                    [0.0f32; 3]
                } else {
                    let e = glam::Vec3::from(d).any_orthonormal_vector() * 5.0 * size;
                    e.to_array()
                };
                let lo = [0, 1, 2].map(|a| {
                    let r = match rng.below(3) {
                        0 => 0.0,
                        1 => 1.0,
                        _ => rng.f32(),
                    };
                    p[a] + off[a] - r * size
                });
                *b = (lo, lo.map(|x| x + size));
            }
            let mut near = [f32::INFINITY; 8];
            let hits = Baseline.child_hits(&rel_of(&boxes, o), inv_of(d), tmax, &mut near);
            for (c, &(lo, hi)) in boxes.iter().enumerate() {
                if exact_overlap(o, d, lo, hi) {
                    assert!(
                        hits & (1 << c) != 0,
                        "culled a crossed box: o {o:?} d {d:?} box {lo:?} {hi:?}"
                    );
                    kept += 1;
                } else if hits & (1 << c) == 0 {
                    culled += 1;
                }
            }
        }
        assert!(
            kept > 30_000 && culled > 20_000,
            "kept {kept}, culled {culled}"
        );
    }

    /// Whether the ray `o + t d`, `t >= 0`, meets the closed box, in f64 from the f32 inputs
    /// (exact enough: the cases are either touching by construction or 10% off).
    fn exact_overlap(o: [f32; 3], d: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> bool {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for a in 0..3 {
            let (o, d, lo, hi) = (o[a] as f64, d[a] as f64, lo[a] as f64, hi[a] as f64);
            if d == 0.0 {
                if o < lo || o > hi {
                    return false;
                }
                continue;
            }
            let (a0, a1) = ((lo - o) / d, (hi - o) / d);
            t0 = t0.max(a0.min(a1));
            t1 = t1.min(a0.max(a1));
        }
        t0 <= t1
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_slab_test_equals_the_baseline() {
        // Random planes and rays, including infinite (empty-slot) planes and equal entry/exit:
        // the same child bits from both builds (skipped where the CPU has no AVX2). About 3% of
        // the bits are set (4561 of 160000 with this seed): both outcomes are exercised.
        let Some(v3) = pulp::x86::V3::try_new() else {
            return;
        };
        let mut rng = prt_test_support::Rng::new(11);
        let mut ones = 0u32;
        let pick = |rng: &mut prt_test_support::Rng| match rng.below(20) {
            0 => f32::INFINITY,
            1 => -f32::INFINITY,
            2 => 0.0,
            3 => -0.0,
            _ => rng.f32() * 4.0 - 2.0,
        };
        for _ in 0..20_000 {
            let mut arr = || [(); 8].map(|_| pick(&mut rng));
            let pl = RelPlanes {
                lx: arr(),
                hx: arr(),
                ly: arr(),
                hy: arr(),
                lz: arr(),
                hz: arr(),
            };
            let inv = [(); 3].map(|_| (rng.f32() * 2.0 - 1.0) * 100.0);
            let tmax = rng.f32() * 4.0;
            let mut near = [f32::INFINITY; 8];
            let a = (Baseline.child_hits(&pl, inv, tmax, &mut near), near);
            let b = pulp::Simd::vectorize(v3, V3Hits(&pl, inv, tmax));
            assert_eq!(a.0, b.0);
            assert_eq!(a.1.map(f32::to_bits), b.1.map(f32::to_bits));
            ones += a.0.count_ones();
        }
        assert!(ones > 2_000, "{ones}");
    }

    /// `child_hits` inside a function compiled with the AVX2 features.
    #[cfg(target_arch = "x86_64")]
    struct V3Hits<'a>(&'a RelPlanes, [f32; 3], f32);

    #[cfg(target_arch = "x86_64")]
    impl pulp::WithSimd for V3Hits<'_> {
        type Output = (u8, [f32; 8]);
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> (u8, [f32; 8]) {
            let mut near = [f32::INFINITY; 8];
            let h = pulp::x86::V3::try_new()
                .expect("checked by the caller")
                .child_hits(self.0, self.1, self.2, &mut near);
            (h, near)
        }
    }
}
