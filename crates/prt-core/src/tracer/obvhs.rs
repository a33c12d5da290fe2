//! [`Tracer`] on obvhs 0.4: a compressed wide BVH8 (CWBVH, Ylitie et al. 2017) built with PLOC,
//! traversed by obvhs for single rays, with our own watertight triangle test
//! ([`super::watertight`]). Batches from one origin take our packet traversal of the same tree's
//! topology in our own node layout (`obvhs/packet.rs`, `obvhs/slab.rs`, `obvhs/wide.rs`), with
//! the same hits bit for bit. What follows is about the single-ray path.
//!
//! What this wrapper has to take care of (obvhs 0.4.0):
//! - The traversal callback's id indexes `bvh.primitive_indices` (BVH order), not the input. We
//!   store the triangles in BVH order with their input ids next to them, so the callback reads
//!   `tris[id]` and the hit maps back through `ids[id]`.
//! - obvhs's own triangle tests are not watertight and `Triangle::compute_barycentric` is scaled
//!   wrongly; neither is used.
//! - The node test clamps the entry distance to a fixed `t >= 1e-4` (`EPSILON` in
//!   `cwbvh/node.rs`) and ignores `ray.tmin`: boxes whose exit lies closer than `1e-4` in units of
//!   the ray parameter are culled, which would lose short rays and small-scale scenes. We hand
//!   obvhs a rescaled ray parameter `t' = s t` with `s` a power of two chosen per ray so that the
//!   cut-off sits at ~2^-40 of the scene's size; our test works in the caller's `t`, so results
//!   do not depend on `s`.
//! - `Ray::new` computes `1/d` with `signum`, which is `-1` for `-0.0`, while the child ordering
//!   and box selection use `d < 0`: a `-0.0` component makes every box miss. We build the obvhs
//!   ray by hand with `-0.0` mapped to `+0.0` and a consistent, finite inverse.
//! - obvhs's slab test has no conservative rounding: a ray through a box corner (a ray aimed at a
//!   mesh vertex that is extreme in its triangles' boxes) enters and leaves at the same `t` and can
//!   be culled, which leaks rays through vertices. We build from triangle boxes padded by
//!   `2^-18 S` (`S` the scene's span) plus one ulp of each coordinate, which beats the slab
//!   rounding error (~4 eps (|box - origin| + box size)) for ray origins within a few `S` of the
//!   scene (the bake's rays start on it). Hence
//!   `build_cwbvh` on boxes rather than `build_cwbvh_from_tris` (the same PLOC + reinsertion +
//!   collapse pipeline; the latter only adds optional pre-splitting, which `medium_build` does not
//!   use).
//! - Degenerate and invalid triangles are dropped before the build ([`super::validation`]), so they are
//!   never hit. With no valid triangle no BVH is built and everything misses.
//! - The traversal stack has 32 entries and silently overwrites its top when full; builds deeper
//!   than that are refused with an error rather than traced with holes.
//! - obvhs's `parallel` feature is not enabled: it parallelises the build's radix sort, which we
//!   have not verified to give bit-identical BVHs across thread counts. Hits would not change (the
//!   kernel and the tie-break do not depend on the BVH), and build determinism is cheap to keep
//!   (`cargo bench -p prt-core --bench tracer` measures the single-threaded build).

use std::time::{Duration, Instant};

use ::obvhs::aabb::Aabb;
use ::obvhs::cwbvh::{builder::build_cwbvh, CwBvh};
use ::obvhs::ray::RayHit;
use ::obvhs::BvhBuildParams;
use glam::{Vec3, Vec3A};

use super::validation::{triangle_vertices, validate_triangles};
use super::watertight::WatertightRay;
use super::{BuildReport, Hit, Ray, Tracer, TracerError, Triangles};

mod packet;
mod slab;
mod wide;

use wide::WideBvh;

/// obvhs's fixed lower bound on a node's entry distance (`cwbvh/node.rs`, `EPSILON`).
const OBVHS_NODE_TMIN: f32 = 1.0e-4;
/// Where that bound should land, as a fraction of the scene's magnitude.
const CUTOFF_REL: f64 = 1.0 / (1u64 << 40) as f64;
/// Direction components below this fraction of the largest one get a clamped inverse (keeps
/// products with box extents finite; a grazing error below f32 resolution).
const TINY_DIR_REL: f32 = 1.0e-12;
/// Triangle boxes are padded by this fraction of the scene's span.
const BOX_PAD_REL: f32 = 1.0 / (1u32 << 18) as f32;
/// Max traversal depth obvhs's fixed stack holds.
const OBVHS_STACK: u32 = 32;

/// The obvhs backend. Build once, query from any number of threads.
#[derive(Debug, Clone)]
pub struct ObvhsTracer {
    /// `None` when no triangle survived validation.
    bvh: Option<CwBvh>,
    /// Triangle vertices in BVH order (`bvh.primitive_indices`).
    tris: Vec<[Vec3; 3]>,
    /// Input triangle id of `tris[k]`.
    ids: Vec<u32>,
    /// The tree in our node layout for the packet traversal (empty with no BVH).
    wide: WideBvh,
    report: BuildReport,
    /// `OBVHS_NODE_TMIN / (CUTOFF_REL * L)`, `L` the largest coordinate magnitude of the scene box.
    scale_base: f64,
    build_time: Duration,
}

/// A ray in obvhs's parameterisation: `t' = s t`.
struct ObvhsRay {
    ray: ::obvhs::ray::Ray,
    /// Power of two: `t' = s t` exactly.
    s: f32,
}

/// Batches of at least this many rays from one origin take packets. Small batches (the
/// refinement's 4-ray pilots and 16-ray distances) go in one packet across octants, so a node's
/// planes are decoded once for all of them: the 416k-vertex plan with its refinement took
/// 4.4-5.0 s against 4.9-5.3 s with those batches ray by ray (`bake ... --max-memory 1M`, three
/// alternating runs each). A single ray goes through obvhs's own traversal, which decodes the
/// planes it needs per ray and measured ~2x faster than a 1-ray packet.
const PACKET_MIN_RAYS: usize = 2;

impl ObvhsTracer {
    /// Validates the triangles and builds the CWBVH (obvhs's `medium_build` preset).
    pub fn build(tris: Triangles) -> Result<Self, TracerError> {
        Self::build_with(tris, BvhBuildParams::medium_build())
    }

    /// As [`ObvhsTracer::build`] with explicit obvhs build parameters.
    pub fn build_with(tris: Triangles, params: BvhBuildParams) -> Result<Self, TracerError> {
        let err = |message: String| TracerError::Backend {
            backend: "obvhs",
            message,
        };
        if tris.indices.len() > u32::MAX as usize {
            return Err(err(format!(
                "{} triangles exceed the u32 id range",
                tris.indices.len()
            )));
        }
        let start = Instant::now();
        let (valid, report) = validate_triangles(&tris);
        let verts: Vec<[Vec3; 3]> = valid
            .iter()
            .map(|&i| triangle_vertices(&tris, i as usize).expect("validated"))
            .collect();
        if verts.is_empty() {
            return Ok(ObvhsTracer {
                bvh: None,
                tris: Vec::new(),
                ids: Vec::new(),
                wide: WideBvh { nodes: Vec::new() },
                report,
                scale_base: 1.0,
                build_time: start.elapsed(),
            });
        }
        let (lo, hi) = verts.iter().flatten().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        // L: largest coordinate magnitude (sets the t' scale); S: the scene's span (sets the box
        // padding, since the slab test's rounding is relative to |box - origin|).
        let l = lo.abs().max(hi.abs()).max_element().max(f32::MIN_POSITIVE);
        let span = (hi - lo).max_element().max(f32::MIN_POSITIVE);
        let pad = BOX_PAD_REL * span;
        // Plus one ulp of the coordinate itself (|x| eps >= ulp(x)), so the padding survives
        // rounding far from the origin.
        let grow = |x: Vec3, sign: f32| x + sign * (Vec3::splat(pad) + x.abs() * f32::EPSILON);
        let boxes: Vec<Aabb> = verts
            .iter()
            .map(|p| {
                let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                Aabb::new(grow(lo, -1.0).into(), grow(hi, 1.0).into())
            })
            .collect();
        // obvhs asserts internally on inputs it does not expect; turn any panic into an error so a
        // bad mesh never takes the process down.
        let bvh = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            build_cwbvh(&boxes, params, &mut Duration::default())
        }))
        .map_err(|_| err("BVH build panicked".into()))?;
        let depth = max_depth(&bvh);
        if depth >= OBVHS_STACK {
            return Err(err(format!(
                "BVH depth {depth} exceeds obvhs's traversal stack"
            )));
        }
        // With spatial splits a triangle may appear in several leaves: copies are harmless.
        let (tris_bvh, ids): (Vec<[Vec3; 3]>, Vec<u32>) = bvh
            .primitive_indices
            .iter()
            .map(|&k| (verts[k as usize], valid[k as usize]))
            .unzip();
        let wide = WideBvh::new(&bvh, &boxes);
        Ok(ObvhsTracer {
            bvh: Some(bvh),
            tris: tris_bvh,
            ids,
            wide,
            report,
            scale_base: OBVHS_NODE_TMIN as f64 / (CUTOFF_REL * l as f64),
            build_time: start.elapsed(),
        })
    }

    /// Wall time of the build (validation, BVH, reordering).
    pub fn build_time(&self) -> Duration {
        self.build_time
    }

    /// The obvhs ray for `ray` (already checked traceable).
    #[inline]
    fn obvhs_ray(&self, ray: &Ray) -> ObvhsRay {
        // Canonical zeros: +0.0 for -0.0 (x + 0.0 does exactly that).
        let d = ray.dir + Vec3::ZERO;
        let dmax = d.abs().max_element();
        // s = 2^floor(log2(scale_base * dmax)): the node cut-off 1e-4 in t' is CUTOFF_REL * L in
        // distance (up to a factor 2 and |d| / dmax <= sqrt 3).
        let x = self.scale_base * dmax as f64;
        let e = ((x.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        let s = f32::from_bits(((e.clamp(-126, 127) + 127) as u32) << 23);
        let inv_cap = (s / (TINY_DIR_REL * dmax)).min(1.0e30);
        let inv = |c: f32| -> f32 {
            let i = s / c;
            if i.is_finite() && i.abs() <= inv_cap {
                i
            } else {
                inv_cap.copysign(c)
            }
        };
        ObvhsRay {
            ray: ::obvhs::ray::Ray {
                origin: Vec3A::from(ray.origin),
                direction: Vec3A::from(d),
                inv_direction: Vec3A::new(inv(d.x), inv(d.y), inv(d.z)),
                tmin: ray.tmin.max(0.0) * s,
                tmax: ray.tmax * s,
            },
            s,
        }
    }
}

/// True if every ray of the batch starts at the first one's origin, bit for bit (`-0.0` is not
/// `+0.0`: the packet's leaf test computes `p - origin` once for all its rays), and there is more
/// than one ray. Packets pay for rays that share an origin; on incoherent batches (`cargo bench -p prt-core --bench
/// tracer`, sets `surface` and `random`) they measured 0.6-0.9x single rays.
fn shared_origin(rays: &[Ray]) -> bool {
    let bits = |r: &Ray| r.origin.to_array().map(f32::to_bits);
    rays.len() > 1 && rays.iter().all(|r| bits(r) == bits(&rays[0]))
}

/// Depth of the CWBVH (root = 0): inner children of a node are stored contiguously from
/// `child_base_idx`, one per set bit of `imask`.
fn max_depth(bvh: &CwBvh) -> u32 {
    if bvh.nodes.is_empty() {
        return 0;
    }
    let mut max = 0;
    let mut stack = vec![(0usize, 0u32)];
    while let Some((i, d)) = stack.pop() {
        max = max.max(d);
        let node = &bvh.nodes[i];
        for j in 0..node.imask.count_ones() as usize {
            stack.push((node.child_base_idx as usize + j, d + 1));
        }
    }
    max
}

impl Tracer for ObvhsTracer {
    fn name(&self) -> &'static str {
        "obvhs"
    }

    fn build_report(&self) -> BuildReport {
        self.report
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        let wr = WatertightRay::new(ray)?;
        let q = self.obvhs_ray(ray);
        let mut best: Option<Hit> = None;
        let mut rh = RayHit::none();
        bvh.ray_traverse(q.ray, &mut rh, |_, k| {
            let tmax = best.map_or(wr.tmax, |b| b.t);
            if let Some((t, u, v)) = wr.intersect(&self.tris[k], tmax) {
                let id = self.ids[k];
                // Ties on t go to the smaller input id, whatever the traversal order.
                if best.is_none_or(|b| t < b.t || (t == b.t && id < b.tri)) {
                    best = Some(Hit { tri: id, t, u, v });
                }
            }
            // obvhs shrinks its tmax' to what we return; keep ties (equal t) reachable.
            best.map_or(f32::INFINITY, |b| b.t * q.s)
        });
        best
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let Some(bvh) = self.bvh.as_ref() else {
            return false;
        };
        let Some(wr) = WatertightRay::new(ray) else {
            return false;
        };
        let q = self.obvhs_ray(ray);
        let mut hit = false;
        bvh.ray_traverse_miss(q.ray, |_, k| {
            if wr.intersect(&self.tris[k], wr.tmax).is_some() {
                hit = true;
                f32::NEG_INFINITY // below any tmax': stops the traversal
            } else {
                f32::INFINITY
            }
        });
        hit
    }

    /// A batch with one origin (a bake point's rays) goes through the packet traversal
    /// (`obvhs/packet.rs`), any other ray by ray: per ray the same hits as
    /// [`ObvhsTracer::intersect`] either way.
    fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        if rays.len() >= PACKET_MIN_RAYS && shared_origin(rays) {
            assert_eq!(
                rays.len(),
                out.len(),
                "intersect_batch: rays and out differ in length"
            );
            self.intersect_packets(rays, out);
        } else {
            super::intersect_each(self, rays, out);
        }
    }

    /// As [`Tracer::intersect_batch`], for occlusion.
    fn occluded_batch(&self, rays: &[Ray], out: &mut [bool]) {
        if rays.len() >= PACKET_MIN_RAYS && shared_origin(rays) {
            assert_eq!(
                rays.len(),
                out.len(),
                "occluded_batch: rays and out differ in length"
            );
            self.occluded_packets(rays, out);
        } else {
            super::occluded_each(self, rays, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        (
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn empty_and_all_degenerate_scenes_miss() {
        let t = ObvhsTracer::build(Triangles {
            positions: &[],
            indices: &[],
        })
        .unwrap();
        let r = Ray::new(Vec3::ZERO, Vec3::Z);
        assert_eq!(t.intersect(&r), None);
        assert!(!t.occluded(&r));
        let positions = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]];
        let t = ObvhsTracer::build(Triangles {
            positions: &positions,
            indices: &[[0, 1, 1]],
        })
        .unwrap();
        assert_eq!(
            t.build_report(),
            BuildReport {
                triangles: 0,
                dropped_degenerate: 1,
                dropped_invalid: 0
            }
        );
        assert_eq!(t.intersect(&r), None);
    }

    #[test]
    fn single_triangle_and_negative_zero_directions() {
        let (p, i) = quad();
        let t = ObvhsTracer::build(Triangles {
            positions: &p,
            indices: &i[..1],
        })
        .unwrap();
        // Straight down the axes, with -0.0 components that obvhs's own Ray::new mishandles.
        for dir in [
            Vec3::new(-0.0, -0.0, -1.0),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(-0.0, 0.0, -1.0),
        ] {
            let h = t
                .intersect(&Ray::new(Vec3::new(0.75, 0.25, 2.0), dir))
                .unwrap();
            assert_eq!((h.tri, h.t, h.u, h.v), (0, 2.0, 0.5, 0.25));
            assert!(t.occluded(&Ray::new(Vec3::new(0.75, 0.25, 2.0), dir)));
        }
    }

    #[test]
    fn ties_on_a_shared_edge_go_to_the_smaller_id() {
        // (0.5, 0.5) lies on the diagonal both triangles share: equal t, the smaller id wins,
        // whichever geometric triangle that is.
        let (p, mut i) = quad();
        let r = Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z);
        for _ in 0..2 {
            let t = ObvhsTracer::build(Triangles {
                positions: &p,
                indices: &i,
            })
            .unwrap();
            let h = t.intersect(&r).unwrap();
            assert_eq!((h.tri, h.t), (0, 1.0));
            i.swap(0, 1);
        }
    }

    #[test]
    fn short_rays_and_tiny_scenes_hit() {
        // A scene of size 1e-6, rays of length ~1e-7 (below obvhs's fixed 1e-4 node bound).
        let (p, i) = quad();
        let p: Vec<[f32; 3]> = p.iter().map(|v| v.map(|c| c * 1e-6)).collect();
        let t = ObvhsTracer::build(Triangles {
            positions: &p,
            indices: &i,
        })
        .unwrap();
        let mut r = Ray::new(Vec3::new(0.3e-6, 0.6e-6, 1e-7), -Vec3::Z);
        r.tmax = 2e-7;
        let h = t.intersect(&r).expect("hit");
        assert_eq!(h.tri, 1);
        assert!((h.t - 1e-7).abs() <= 1e-7 * 1e-5, "t = {}", h.t);
        assert!(t.occluded(&r));
        r.tmax = 0.5e-7;
        assert_eq!(t.intersect(&r), None);
        assert!(!t.occluded(&r));
    }

    #[test]
    fn build_is_deterministic() {
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        // Arbitrary but fixed coordinates in the unit cube.
        let mut rng = prt_test_support::Rng::new(1);
        for i in 0..3000u32 {
            for _ in 0..3 {
                positions.push([rng.f32(), rng.f32(), rng.f32()]);
            }
            indices.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let tris = Triangles {
            positions: &positions,
            indices: &indices,
        };
        let (a, b) = (
            ObvhsTracer::build(tris).unwrap(),
            ObvhsTracer::build(tris).unwrap(),
        );
        assert_eq!(a.bvh, b.bvh);
        assert_eq!(a.ids, b.ids);
        assert!(max_depth(a.bvh.as_ref().unwrap()) < OBVHS_STACK);
    }

    #[test]
    fn depth_of_a_small_bvh_is_small() {
        let (p, i) = quad();
        let t = ObvhsTracer::build(Triangles {
            positions: &p,
            indices: &i,
        })
        .unwrap();
        assert!(max_depth(t.bvh.as_ref().unwrap()) < 2);
    }
}
