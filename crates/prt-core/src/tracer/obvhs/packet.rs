//! Packet traversal for a batch of rays with one origin (a bake point's hemisphere), over the
//! CWBVH's topology in our node layout ([`super::wide`]).
//!
//! The rays go in packets of up to [`LANES`], filled in octant order but free to span octants
//! (`for_packets` says why), and each packet walks the tree once. Per node the work shared by
//! the packet is done once: the 8 child boxes' planes are decoded and taken relative to the
//! shared origin. Then each active ray meets them with one
//! multiply per plane ([`super::slab`], 8 children per AVX2 register), which yields one ray mask
//! per child; children no ray enters are culled for the whole packet, occluded rays leave the
//! active mask at once, and traversal ends when no ray is left.
//!
//! A leaf's triangles are tested for its rays through the lane form of the watertight kernel
//! ([`crate::tracer::watertight::lanes`]): the packet's rays share their origin bit for bit, so
//! each triangle's origin-relative vertices are computed once per leaf, and the rays go 8 at a
//! time per axis permutation of the kernel (a packet holds up to 6 classes), each lane with the
//! scalar kernel's operations. The whole traversal is compiled for AVX2 and for SSE2 and chosen
//! at run time (`pulp`), so the 8-wide loops take one register where the CPU has AVX2.
//!
//! Equal to the single-ray path ([`ObvhsTracer::intersect`], [`ObvhsTracer::occluded`]) and to
//! the brute-force tracer, bit for bit, because a ray's answer does not depend on the traversal:
//! - the answer is a function of the set of triangles the watertight kernel accepts for the ray
//!   (closest: the least `(t, id)`, the kernel's interval being closed so a tie is always seen;
//!   any: whether the set is empty), and every lane computes the scalar kernel's bits (the same
//!   f32 operations, no FMA; an exact-0 edge function takes the scalar kernel's f64 fallback);
//! - culling never drops an accepted triangle: each decoded child box holds the padded boxes of
//!   the triangles below it (checked at build), the slab test is conservative for any origin
//!   (Ize's bound, `slab.rs`), and a box is culled on a ray's bound only when its entry lies
//!   beyond the best `t` so far, which the triangle-box padding keeps below any hit inside;
//! - the AVX2 and SSE2 builds perform the same IEEE operations, so they agree too.
//!
//! A ray's result therefore does not depend on which rays share its packet, on the visiting
//! order, on the batch size or on the thread count.

use glam::Vec3;

use super::slab::{child_masks, Baseline, NodeLanes, SlabTest};
use super::wide::{WideBvh, INNER};
use super::{ObvhsTracer, TINY_DIR_REL};
use crate::tracer::watertight::lanes::{LaneKernel, RayLanes, ShearTri, W};
use crate::tracer::watertight::WatertightRay;
use crate::tracer::{Hit, Ray};

/// Rays per packet (one bit each of a `u64` mask).
pub(super) const LANES: usize = 64;

/// Packet size for small batches (the refinement's 4-ray pilots and 16-ray distances): their
/// packets are set up without the 64-lane arrays.
const SMALL: usize = 16;

/// Most primitives of one CWBVH leaf child (its 3 primitive bits in the node's `child_meta`).
const LEAF_PRIMS: usize = 3;

/// Stack entries: a depth below 32 (checked at build) times at most 8 children per level.
const STACK: usize = 8 * 32;

/// What the packet looks for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Query {
    /// Closest hit per ray.
    Closest,
    /// Any hit per ray (occlusion): a ray leaves the packet at its first hit.
    Any,
}

/// Up to `N` (at most [`LANES`]) traceable rays from one origin.
struct Packet<const N: usize> {
    n: usize,
    /// The rays' shared origin.
    origin: [f32; 3],
    /// Index of the lane's ray in the batch.
    idx: [u32; N],
    /// `1/d`, clamped ([`inv_dir`]).
    inv: [[f32; 3]; N],
    /// The node test's bound: the ray's `tmax`, then its best hit's `t`.
    tmax: [f32; N],
    wr: [Option<WatertightRay>; N],
    /// Closest hit so far (with [`Query::Closest`]).
    best: [Option<Hit>; N],
    /// Lanes by the kernel's axis permutation (`class_of`): the leaf test runs one per call.
    class: [u64; 6],
    /// The permutation of each class.
    perm: [[usize; 3]; 6],
}

/// Index of a kernel permutation `[kx, ky, kz]`: `kz` and whether `kx, ky` were swapped.
#[inline(always)]
fn class_of(perm: [usize; 3]) -> usize {
    2 * perm[2] + usize::from(perm[1] != (perm[0] + 1) % 3)
}

impl<const N: usize> Packet<N> {
    fn new() -> Self {
        Packet {
            n: 0,
            origin: [0.0; 3],
            idx: [0; N],
            inv: [[0.0; 3]; N],
            tmax: [0.0; N],
            wr: [None; N],
            best: [None; N],
            class: [0; 6],
            perm: [[0; 3]; 6],
        }
    }
}

/// Octant of a direction as obvhs codes it (`ray_get_octant_inv4`, one byte): bit 2 for
/// `x >= 0`, bit 1 for `y >= 0`, bit 0 for `z >= 0`, after `-0.0` became `+0.0`.
#[inline]
fn octant_inv(d: Vec3) -> u32 {
    let d = d + Vec3::ZERO;
    (u32::from(d.x >= 0.0) << 2) | (u32::from(d.y >= 0.0) << 1) | u32::from(d.z >= 0.0)
}

/// `1/d` per component for the node test, finite and nonzero with the octant's signs: a
/// component below `TINY_DIR_REL` of the largest (or 0, whose `-0.0` counts as `+0.0`, as in
/// [`octant_inv`]) gets `±1/(TINY_DIR_REL max|d|)`, so no `0 * inf` arises (the slab test's
/// module docs bound what that clamp changes).
#[inline]
pub(super) fn inv_dir(d: Vec3) -> [f32; 3] {
    let d = d + Vec3::ZERO;
    let cap = (1.0 / (TINY_DIR_REL * d.abs().max_element())).min(f32::MAX);
    d.to_array().map(|c| {
        let i = 1.0 / c;
        if i.abs() <= cap {
            i
        } else {
            cap.copysign(c)
        }
    })
}

impl ObvhsTracer {
    /// Closest hits of a batch from one origin through packets (equal to brute force per ray).
    pub(super) fn intersect_packets(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        out.fill(None);
        if rays.len() <= SMALL {
            self.intersect_in::<SMALL>(rays, out);
        } else {
            self.intersect_in::<LANES>(rays, out);
        }
    }

    /// Occlusion of a batch from one origin through packets (equal to brute force per ray).
    pub(super) fn occluded_packets(&self, rays: &[Ray], out: &mut [bool]) {
        out.fill(false);
        if rays.len() <= SMALL {
            self.occluded_in::<SMALL>(rays, out);
        } else {
            self.occluded_in::<LANES>(rays, out);
        }
    }

    fn intersect_in<const N: usize>(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        self.for_packets::<N>(rays, Query::Closest, |pk, _| {
            for l in 0..pk.n {
                out[pk.idx[l] as usize] = pk.best[l];
            }
        });
    }

    fn occluded_in<const N: usize>(&self, rays: &[Ray], out: &mut [bool]) {
        self.for_packets::<N>(rays, Query::Any, |pk, hit| {
            for l in 0..pk.n {
                out[pk.idx[l] as usize] = hit & (1 << l) != 0;
            }
        });
    }

    /// Packs the traceable rays in octant order (batch order within one), so a batch of more
    /// than a packet keeps nearby directions together; traces each packet and hands it with its
    /// any-hit mask to `done`. Untraceable rays are left to the caller's fill. A packet may span
    /// octants: the node test needs no common octant, the answers no visiting order, and one
    /// packet visits the nodes its rays share once. Ordering the children by the packet's
    /// nearest entry keeps closest hits near to far. Measured against one octant per packet
    /// (children in obvhs's octant order), `bench-bake --transfer interreflected`, one thread,
    /// tracer-time ratio to `embree-triangles` in the same process, two runs each: the 104k
    /// armadillo at 64 samples 0.74 → 0.92-0.94, the 26k armadillo at 256 samples 0.80-0.82 →
    /// 0.95-1.04, the cow at 1024 samples 0.90-1.03 → 1.00-1.19.
    fn for_packets<const N: usize>(
        &self,
        rays: &[Ray],
        q: Query,
        mut done: impl FnMut(&Packet<N>, u64),
    ) {
        let wide = &self.wide;
        if wide.nodes.is_empty() || rays.is_empty() {
            return;
        }
        let mut pk = Packet::<N>::new();
        pk.origin = rays[0].origin.to_array();
        for oct in 0..8 {
            let in_octant = rays
                .iter()
                .enumerate()
                .filter(|(_, r)| octant_inv(r.dir) == oct);
            for (i, r) in in_octant {
                let Some(wr) = WatertightRay::new(r) else {
                    continue;
                };
                let l = pk.n;
                pk.idx[l] = i as u32;
                pk.inv[l] = inv_dir(r.dir);
                pk.tmax[l] = wr.tmax;
                pk.wr[l] = Some(wr);
                pk.best[l] = None;
                let c = class_of(wr.perm());
                pk.class[c] |= 1 << l;
                pk.perm[c] = wr.perm();
                pk.n += 1;
                if pk.n == N {
                    let hit = self.traverse_simd(wide, &mut pk, q);
                    done(&pk, hit);
                    (pk.n, pk.class) = (0, [0; 6]);
                }
            }
        }
        if pk.n > 0 {
            let hit = self.traverse_simd(wide, &mut pk, q);
            done(&pk, hit);
        }
    }

    /// [`ObvhsTracer::traverse`] compiled for the CPU's instruction set, chosen at run time
    /// through `pulp`: with AVX2 (x86-64-v3) the node test is the intrinsics build of
    /// [`SlabTest`] and the lane loops take 8 lanes per register; else the baseline build. Rust
    /// never fuses a multiply and an add, so both give the same bits.
    fn traverse_simd<const N: usize>(&self, bvh: &WideBvh, pk: &mut Packet<N>, q: Query) -> u64 {
        #[cfg(test)]
        if tests::BASELINE.get() {
            return self.traverse(Baseline, bvh, pk, q);
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            struct Op<'a, const N: usize> {
                v3: pulp::x86::V3,
                t: &'a ObvhsTracer,
                bvh: &'a WideBvh,
                pk: &'a mut Packet<N>,
                q: Query,
            }
            impl<const N: usize> pulp::WithSimd for Op<'_, N> {
                type Output = u64;
                #[inline(always)]
                fn with_simd<S: pulp::Simd>(self, _: S) -> u64 {
                    self.t.traverse(self.v3, self.bvh, self.pk, self.q)
                }
            }
            return pulp::Simd::vectorize(
                v3,
                Op {
                    v3,
                    t: self,
                    bvh,
                    pk,
                    q,
                },
            );
        }
        self.traverse(Baseline, bvh, pk, q)
    }

    /// Walks the tree once for the packet; returns the mask of rays that hit something (with
    /// [`Query::Any`]; with [`Query::Closest`] the hits are in `best`).
    #[inline(always)]
    fn traverse<S: SlabTest + LaneKernel, const N: usize>(
        &self,
        simd: S,
        bvh: &WideBvh,
        pk: &mut Packet<N>,
        q: Query,
    ) -> u64 {
        let all = if pk.n == 64 {
            u64::MAX
        } else {
            (1u64 << pk.n) - 1
        };
        // Rays still looking (Any: not yet occluded).
        let mut alive = all;
        let mut hit = 0u64;
        let mut stack = [(0u32, 0u64); STACK];
        stack[0] = (0, all);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (ni, m) = stack[sp];
            let m = m & alive;
            if m == 0 {
                continue;
            }
            let node = &bvh.nodes[ni as usize];
            let lanes = NodeLanes {
                inv: &pk.inv,
                tmax: &pk.tmax,
            };
            let (cm, near) = child_masks(simd, node, pk.origin, &lanes, m);
            // Leaf primitives first, each leaf for the rays that hit its box.
            for (c, &lanes) in cm.iter().enumerate() {
                let (kind, lanes) = (node.kind[c], lanes & alive);
                if lanes == 0 || kind == 0 || kind & INNER != 0 {
                    continue;
                }
                let leaf = Leaf {
                    start: node.child[c],
                    count: u32::from(kind),
                    lanes,
                };
                let h = self.test_leaf(simd, pk, &leaf, q);
                hit |= h;
                if q == Query::Any {
                    alive &= !h;
                }
            }
            if alive == 0 {
                break;
            }
            // Inner children by the packet's nearest entry, the nearest on top of the stack, so
            // closest-hit bounds shrink early (entries are >= 0, so their bits sort as numbers;
            // ties by node index). The order only decides how soon bounds shrink, not any answer.
            let mut inner = [(0u32, 0u32, 0u64); 8];
            let mut ni_count = 0;
            for (c, &lanes) in cm.iter().enumerate() {
                let kind = node.kind[c];
                if lanes != 0 && kind & INNER != 0 {
                    inner[ni_count] = (near[c].to_bits(), node.child[c], lanes);
                    ni_count += 1;
                }
            }
            let inner = &mut inner[..ni_count];
            inner.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(b.1.cmp(&a.1)));
            for &(_, child, lanes) in inner.iter() {
                stack[sp] = (child, lanes);
                sp += 1;
            }
        }
        hit
    }

    /// Tests the leaf's triangles for its lanes, each lane with its bound at that moment (the
    /// single-ray callbacks of [`ObvhsTracer::intersect`] / [`ObvhsTracer::occluded`] per lane).
    /// Lanes go [`W`] at a time per permutation class through the lane kernel, the triangles'
    /// origin-relative vertices computed once for the packet (its rays share the origin bit for
    /// bit). Returns the lanes with a hit (Any) or a new best hit (Closest).
    #[inline(always)]
    fn test_leaf<S: LaneKernel, const N: usize>(
        &self,
        simd: S,
        pk: &mut Packet<N>,
        leaf: &Leaf,
        q: Query,
    ) -> u64 {
        let mut ks = [0usize; LEAF_PRIMS];
        let mut rel = [[[0.0f32; 3]; 3]; LEAF_PRIMS];
        let mut nk = 0;
        let o = Vec3::from(pk.origin);
        for k in leaf.start..leaf.start + leaf.count {
            let k = k as usize;
            ks[nk] = k;
            // `p - org` as `WatertightRay::intersect` computes it.
            let p = &self.tris[k];
            for (r, v) in rel[nk].iter_mut().zip(p) {
                *r = (*v - o).to_array();
            }
            nk += 1;
        }
        let mut hit = 0u64;
        for (cls, members) in pk.class.into_iter().enumerate() {
            let mut m = leaf.lanes & members;
            if m == 0 {
                continue;
            }
            let mut st = [ShearTri::default(); LEAF_PRIMS];
            for (s, r) in st.iter_mut().zip(&rel[..nk]) {
                *s = ShearTri::new(r, pk.perm[cls]);
            }
            while m != 0 {
                let mut ids = [0usize; W];
                let mut n = 0;
                let mut rl = RayLanes::empty();
                while m != 0 && n < W {
                    let l = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let wr = pk.wr[l].as_ref().expect("packed rays are traceable");
                    rl.set(n, wr, pk.tmax[l]);
                    ids[n] = l;
                    n += 1;
                }
                let tris = (&ks[..nk], &st[..nk]);
                hit |= self.test_lanes(simd, pk, &mut rl, &ids[..n], tris, q);
            }
        }
        hit
    }

    /// The leaf's triangles (`ks` in BVH order, `st` relative and permuted) against the lanes
    /// `ids` packed into `rl`; updates the packet's best hits and bounds (Closest).
    #[inline(always)]
    fn test_lanes<S: LaneKernel, const N: usize>(
        &self,
        simd: S,
        pk: &mut Packet<N>,
        rl: &mut RayLanes,
        ids: &[usize],
        (ks, st): (&[usize], &[ShearTri]),
        q: Query,
    ) -> u64 {
        // Lanes still testing (Any: not yet occluded).
        let mut live = (1u32 << ids.len()) - 1;
        let mut hit = 0u64;
        for (&k, s) in ks.iter().zip(st) {
            let mut h = simd.lanes(rl, s);
            let mut found = h.hit & !h.redo & live;
            let mut redo = h.redo & live;
            while redo != 0 {
                let i = redo.trailing_zeros() as usize;
                redo &= redo - 1;
                let wr = pk.wr[ids[i]].as_ref().expect("packed rays are traceable");
                if let Some((t, u, v)) = wr.intersect(&self.tris[k], rl.tmax[i]) {
                    found |= 1 << i;
                    (h.t[i], h.u[i], h.v[i]) = (t, u, v);
                }
            }
            while found != 0 {
                let i = found.trailing_zeros() as usize;
                found &= found - 1;
                let l = ids[i];
                match q {
                    Query::Any => {
                        hit |= 1 << l;
                        live &= !(1 << i);
                    }
                    Query::Closest => {
                        let (t, id) = (h.t[i], self.ids[k]);
                        // Ties on t go to the smaller input id, as in the single-ray callback.
                        if pk.best[l].is_none_or(|b| t < b.t || (t == b.t && id < b.tri)) {
                            pk.best[l] = Some(Hit {
                                tri: id,
                                t,
                                u: h.u[i],
                                v: h.v[i],
                            });
                            rl.tmax[i] = t;
                            pk.tmax[l] = t;
                            hit |= 1 << l;
                        }
                    }
                }
            }
            if live == 0 {
                break;
            }
        }
        hit
    }
}

/// A leaf child: its primitives `tris[start..start + count]` and the lanes that hit its box.
struct Leaf {
    start: u32,
    count: u32,
    lanes: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    thread_local! {
        /// Trace packets with the baseline (SSE2) build instead of the run-time choice.
        pub(super) static BASELINE: Cell<bool> = const { Cell::new(false) };
    }

    #[test]
    fn instruction_sets_agree_bit_for_bit() {
        // The dispatched build (AVX2 on most x86-64 machines) against the baseline one on point
        // batches of a bumpy sphere: the same f32 operations, so identical hits.
        let m = prt_test_support::mesh::icosphere_with(3, Vec3::ZERO, 1.0, &|u| {
            1.0 + 0.3 * (9.0 * u.x).sin() * (7.0 * u.y + 0.5).sin()
        });
        let t = ObvhsTracer::build(crate::tracer::Triangles {
            positions: &m.positions,
            indices: &m.indices,
        })
        .unwrap();
        let mut rng = prt_test_support::Rng::new(3);
        let mut n_hits = 0;
        for _ in 0..50 {
            let o = rng.unit() * 0.5;
            let rays: Vec<Ray> = (0..200).map(|_| Ray::new(o, rng.unit())).collect();
            let run = |baseline: bool| {
                BASELINE.set(baseline);
                let mut h = vec![None; rays.len()];
                let mut occ = vec![false; rays.len()];
                t.intersect_packets(&rays, &mut h);
                t.occluded_packets(&rays, &mut occ);
                BASELINE.set(false);
                (h, occ)
            };
            let (a, b) = (run(false), run(true));
            assert_eq!(a, b);
            n_hits += a.0.iter().flatten().count();
        }
        assert!(n_hits > 5000, "{n_hits} hits");
    }
}
