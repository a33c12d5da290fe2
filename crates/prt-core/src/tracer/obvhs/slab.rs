//! The packet's node test: for each of a CWBVH node's 8 children, the packet's rays whose
//! interval overlaps the child's box. Per ray it is obvhs's `intersect_ray_simd` operation for
//! operation (see `packet.rs` for why that makes packets bit-identical to single rays), in two
//! builds of the same arithmetic:
//! - [`Baseline`]: plain 8-wide loops (SSE2, whatever LLVM makes of them);
//! - `V3` (x86-64 with AVX2, chosen at run time through `pulp`, whose tokens make the
//!   intrinsics safe to call): one 256-bit register per plane set, `vmaxps`/`vminps` (the
//!   `_mm_max_ps`/`_mm_min_ps` semantics obvhs uses, second operand on NaN or equality) and one
//!   `vmovmskps` for the 8 child bits. LLVM's own vectorisation of the loops came out as a mix
//!   of scalar and 4-wide pieces with spills.

use ::obvhs::cwbvh::node::CwBvhNode;

use super::OBVHS_NODE_TMIN;
use crate::tracer::watertight::lanes::{intersect_lanes, LaneHits, LaneKernel, RayLanes, ShearTri};

/// The packet's rays as the node test reads them, lane `l` at index `l` (up to 64 lanes, one bit
/// each of the lane masks): obvhs's ray origin, `inv_direction` and current bound `tmax'`.
pub(super) struct NodeLanes<'a> {
    pub org: &'a [[f32; 3]],
    pub inv: &'a [[f32; 3]],
    pub tmax: &'a [f32],
}

/// A node's child planes for one octant, in entry/exit order (`x0` entry, `x1` exit, ...), f32.
pub(super) struct Planes {
    x0: [f32; 8],
    x1: [f32; 8],
    y0: [f32; 8],
    y1: [f32; 8],
    z0: [f32; 8],
    z1: [f32; 8],
}

/// One ray against one node, in obvhs's form: child plane `q` (quantised) is entered at
/// `q d + a` per axis, and the interval is `[OBVHS_NODE_TMIN, tmax]`.
#[derive(Clone, Copy)]
pub(super) struct NodeRay {
    d: [f32; 3],
    a: [f32; 3],
    tmax: f32,
}

/// The 8-child slab test of one ray: bit `c` set if the ray overlaps child `c`.
pub(super) trait SlabTest: Copy {
    fn child_hits(self, pl: &Planes, r: NodeRay) -> u8;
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

/// `_mm_max_ps(a, b)` / `_mm_min_ps(a, b)` lane semantics (the second operand on NaN).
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
    fn child_hits(self, pl: &Planes, r: NodeRay) -> u8 {
        let ([dx, dy, dz], [ax, ay, az]) = (r.d, r.a);
        let mut hb = 0u8;
        for c in 0..8 {
            let tmin_x = pl.x0[c] * dx + ax;
            let tmax_x = pl.x1[c] * dx + ax;
            let tmin_y = pl.y0[c] * dy + ay;
            let tmax_y = pl.y1[c] * dy + ay;
            let tmin_z = pl.z0[c] * dz + az;
            let tmax_z = pl.z1[c] * dz + az;
            let tmin = mm_max(mm_max(tmin_x, mm_max(tmin_y, tmin_z)), OBVHS_NODE_TMIN);
            let tmax = mm_min(mm_min(tmax_x, mm_min(tmax_y, tmax_z)), r.tmax);
            hb |= u8::from(tmin <= tmax) << c;
        }
        hb
    }
}

#[cfg(target_arch = "x86_64")]
impl SlabTest for pulp::x86::V3 {
    #[inline(always)]
    fn child_hits(self, pl: &Planes, r: NodeRay) -> u8 {
        use core::arch::x86_64::{__m256, _CMP_LE_OQ};
        let avx = self.avx;
        let v = |x: [f32; 8]| -> __m256 { pulp::cast(x) };
        let s = |x: f32| avx._mm256_set1_ps(x);
        // `q * d + a`: a multiply then an add, as obvhs (no FMA).
        let t =
            |q: [f32; 8], d: f32, a: f32| avx._mm256_add_ps(avx._mm256_mul_ps(v(q), s(d)), s(a));
        let ([dx, dy, dz], [ax, ay, az]) = (r.d, r.a);
        let (tmin_x, tmax_x) = (t(pl.x0, dx, ax), t(pl.x1, dx, ax));
        let (tmin_y, tmax_y) = (t(pl.y0, dy, ay), t(pl.y1, dy, ay));
        let (tmin_z, tmax_z) = (t(pl.z0, dz, az), t(pl.z1, dz, az));
        let (max, min) = (
            |a, b| avx._mm256_max_ps(a, b),
            |a, b| avx._mm256_min_ps(a, b),
        );
        let tmin = max(max(tmin_x, max(tmin_y, tmin_z)), s(OBVHS_NODE_TMIN));
        let tmax = min(min(tmax_x, min(tmax_y, tmax_z)), s(r.tmax));
        avx._mm256_movemask_ps(avx._mm256_cmp_ps::<_CMP_LE_OQ>(tmin, tmax)) as u8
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

/// For each of the node's 8 child slots, the lanes of `m` whose ray hits the child box: obvhs's
/// `intersect_ray_simd` per ray, with the octant's plane selection and the u8 -> f32
/// conversion done once for the packet. Empty slots come out hit-or-not as in obvhs; their
/// metadata makes them contribute nothing, and the callers skip them by `imask`/primitive bits.
#[inline(always)]
pub(super) fn child_masks<S: SlabTest>(
    simd: S,
    node: &CwBvhNode,
    pk: &NodeLanes,
    m: u64,
    oct: u32,
) -> [u64; 8] {
    // oct bit set = component >= 0 (not negative): entry at the low plane.
    let sel = |neg: bool, lo: &[u8; 8], hi: &[u8; 8]| -> ([f32; 8], [f32; 8]) {
        let (a, b) = if neg { (hi, lo) } else { (lo, hi) };
        // Plain loops: `array::map` compiled to copies through the stack here.
        let (mut fa, mut fb) = ([0.0f32; 8], [0.0f32; 8]);
        for c in 0..8 {
            fa[c] = a[c] as f32;
            fb[c] = b[c] as f32;
        }
        (fa, fb)
    };
    let (x0, x1) = sel(oct & 4 == 0, &node.child_min_x, &node.child_max_x);
    let (y0, y1) = sel(oct & 2 == 0, &node.child_min_y, &node.child_max_y);
    let (z0, z1) = sel(oct & 1 == 0, &node.child_min_z, &node.child_max_z);
    let pl = Planes {
        x0,
        x1,
        y0,
        y1,
        z0,
        z1,
    };
    let e = node.compute_extent();
    let p = node.p;
    let mut cm = [0u64; 8];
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
            let (o, inv) = (pk.org[l], pk.inv[l]);
            // obvhs: adj_ray_dir_inv = extent * inv_direction, adj_ray_origin = (p - origin) * inv.
            let r = NodeRay {
                d: [e.x * inv[0], e.y * inv[1], e.z * inv[2]],
                a: [
                    (p.x - o[0]) * inv[0],
                    (p.y - o[1]) * inv[1],
                    (p.z - o[2]) * inv[2],
                ],
                tmax: pk.tmax[l],
            };
            word |= u64::from(simd.child_hits(&pl, r)) << (8 * j);
        }
        let t = transpose8(word);
        for (c, mask) in cm.iter_mut().enumerate() {
            *mask |= ((t >> (8 * c)) & 0xff) << (8 * blk);
        }
    }
    cm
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_slab_test_equals_the_baseline() {
        // Random planes and rays, including NaN and infinite terms and equal entry/exit: the
        // same child bits from both builds (skipped where the CPU has no AVX2).
        let Some(v3) = pulp::x86::V3::try_new() else {
            return;
        };
        let mut rng = prt_test_support::Rng::new(11);
        let mut ones = 0u32;
        let pick = |rng: &mut prt_test_support::Rng| match rng.below(20) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => -f32::INFINITY,
            3 => 0.0,
            4 => -0.0,
            _ => rng.f32() * 4.0 - 2.0,
        };
        for _ in 0..20_000 {
            let mut arr = || [(); 8].map(|_| rng.below(256) as f32);
            let pl = Planes {
                x0: arr(),
                x1: arr(),
                y0: arr(),
                y1: arr(),
                z0: arr(),
                z1: arr(),
            };
            let r = NodeRay {
                d: [(); 3].map(|_| pick(&mut rng) * 0.01),
                a: [(); 3].map(|_| pick(&mut rng)),
                tmax: pick(&mut rng).abs() * 4.0,
            };
            let (a, b) = (
                Baseline.child_hits(&pl, r),
                pulp::Simd::vectorize(v3, V3Hits(&pl, r)),
            );
            assert_eq!(a, b);
            ones += a.count_ones();
        }
        assert!(ones > 10_000, "{ones}");
    }

    /// `child_hits` inside a function compiled with the AVX2 features.
    #[cfg(target_arch = "x86_64")]
    struct V3Hits<'a>(&'a Planes, NodeRay);

    #[cfg(target_arch = "x86_64")]
    impl pulp::WithSimd for V3Hits<'_> {
        type Output = u8;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> u8 {
            pulp::x86::V3::try_new()
                .expect("checked by the caller")
                .child_hits(self.0, self.1)
        }
    }
}
