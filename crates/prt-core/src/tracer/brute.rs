//! A brute-force [`Tracer`]: the reference the BVH backends are checked against. It shares their
//! triangle validation ([`super::validation`]) and their intersection kernel
//! ([`super::watertight`]), so it reports bit-for-bit the hits they report; it shares none of
//! their acceleration structure.
//!
//! Its one speed-up is culling that cannot change a result: the valid triangles are ordered
//! along a Morton curve of their centroids (stable sort, so the order depends on the input only),
//! cut into runs of [`CHUNK`], and a complete binary tree of bounding boxes is built over the runs
//! in that fixed order, with no heuristics. A run is skipped only when the ray misses a box that
//! contains it grown by more than the kernel's rounding error (see `BruteForceTracer::trace`),
//! so a cull can never reject a hit the kernel would report. Ties in `t` go to the lowest
//! triangle id whatever the visiting order, as in every backend.

use glam::Vec3;

use super::validation::{triangle_vertices, validate_triangles};
use super::watertight::WatertightRay;
use super::{BuildReport, Hit, Ray, Tracer, Triangles};

/// Triangles per leaf culling box.
pub const CHUNK: usize = 4;

/// Box slack per ray, in units of `f32::EPSILON` times the largest coordinate magnitude of the
/// ray origin plus the scene (see [`BruteForceTracer::trace`]).
const SLACK_EPS: f64 = 32.0;

/// An axis-aligned box in f64 (the f32 vertex coordinates, exactly).
type Aabb = ([f64; 3], [f64; 3]);

/// Tests every valid triangle that the culling boxes do not rule out (see the module docs).
#[derive(Debug, Clone)]
pub struct BruteForceTracer {
    /// Valid triangles in Morton order.
    tris: Vec<[Vec3; 3]>,
    /// Input id of `tris[k]`.
    ids: Vec<u32>,
    /// Implicit complete binary tree of boxes in heap order (children of `i` at `2i+1`, `2i+2`);
    /// leaf `k` (node `leaves - 1 + k`) bounds `tris[k*CHUNK .. (k+1)*CHUNK]`.
    nodes: Vec<Aabb>,
    leaves: usize,
    /// Largest coordinate magnitude of the kept triangles.
    scene_mag: f64,
    report: BuildReport,
}

impl BruteForceTracer {
    /// Validates the triangles (see [`super::validation`]), keeps the valid ones and builds the
    /// culling boxes. Never fails: bad triangles are dropped and counted.
    pub fn build(input: Triangles) -> Self {
        let (valid, report) = validate_triangles(&input);
        let mut tris: Vec<(u32, [Vec3; 3])> = valid
            .iter()
            .map(|&i| (i, triangle_vertices(&input, i as usize).expect("validated")))
            .collect();
        let all = bounds(tris.iter().flat_map(|(_, v)| v.iter()));
        // Morton order of the centroids (10 bits per axis) makes the runs spatially compact.
        let key = |v: &[Vec3; 3]| -> u32 {
            let c = (v[0].as_dvec3() + v[1].as_dvec3() + v[2].as_dvec3()) / 3.0;
            let mut k = 0u32;
            for a in 0..3 {
                let ext = all.1[a] - all.0[a];
                let q = if ext > 0.0 {
                    ((c[a] - all.0[a]) / ext * 1023.0).clamp(0.0, 1023.0) as u32
                } else {
                    0
                };
                for b in 0..10 {
                    k |= ((q >> b) & 1) << (3 * b + a);
                }
            }
            k
        };
        tris.sort_by_key(|(_, v)| key(v));
        let leaves = tris.len().div_ceil(CHUNK).next_power_of_two().max(1);
        let empty = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let mut nodes = vec![empty; 2 * leaves - 1];
        for (k, c) in tris.chunks(CHUNK).enumerate() {
            nodes[leaves - 1 + k] = bounds(c.iter().flat_map(|(_, v)| v.iter()));
        }
        for i in (0..leaves - 1).rev() {
            let (a, b) = (nodes[2 * i + 1], nodes[2 * i + 2]);
            nodes[i] = (
                [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
                [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
            );
        }
        let scene_mag = if tris.is_empty() {
            0.0
        } else {
            (0..3)
                .map(|a| all.0[a].abs().max(all.1[a].abs()))
                .fold(0.0, f64::max)
        };
        let (ids, tris) = tris.into_iter().unzip();
        BruteForceTracer {
            tris,
            ids,
            nodes,
            leaves,
            scene_mag,
            report,
        }
    }

    /// Closest hit, or (with `any`) the first hit found.
    ///
    /// Culling is conservative: the kernel works in f32 on vertices relative to the origin, so a
    /// ray it reports as hitting passes within a few `eps |v - o|` of the exact triangle (the edge
    /// functions are exact for the rounded, sheared vertices; Woop et al. 2013, section 3). Every
    /// box is grown by `SLACK_EPS eps (|o|_inf + max |scene coordinate|)`, which bounds
    /// `|v - o|_inf` for every vertex, in the parameter interval too; the slab test itself runs
    /// in f64, whose rounding is far below that slack.
    fn trace(&self, ray: &Ray, any: bool) -> Option<Hit> {
        let wr = WatertightRay::new(ray)?;
        if self.tris.is_empty() {
            return None;
        }
        let o = ray.origin.as_dvec3().to_array();
        let d = ray.dir.as_dvec3().to_array();
        let inv = d.map(|x| 1.0 / x);
        let slack = SLACK_EPS
            * f32::EPSILON as f64
            * (ray.origin.abs().max_element() as f64 + self.scene_mag);
        let tmin = wr.tmin as f64;
        let mut best: Option<Hit> = None;
        // Near child first, so the closest hit shrinks tmax early; the result does not depend on
        // the order. Each stack entry keeps its box entry parameter: a node entered beyond the
        // current best is skipped without a second box test. At most two live entries per level.
        let mut stack = [(0usize, 0f64); 128];
        let mut sp = 0;
        let limit = |best: &Option<Hit>| best.map_or(wr.tmax, |b| b.t) as f64;
        if let Some(t) = slab(o, inv, &self.nodes[0], slack, tmin, limit(&best)) {
            stack[0] = (0, t);
            sp = 1;
        }
        while sp > 0 {
            sp -= 1;
            let (i, entry) = stack[sp];
            let tmax = limit(&best);
            if entry > tmax {
                continue;
            }
            if i < self.leaves - 1 {
                let (l, r) = (2 * i + 1, 2 * i + 2);
                let tl = slab(o, inv, &self.nodes[l], slack, tmin, tmax).map(|t| (l, t));
                let tr = slab(o, inv, &self.nodes[r], slack, tmin, tmax).map(|t| (r, t));
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a.1 <= b.1 { (a, b) } else { (b, a) };
                        stack[sp] = far;
                        stack[sp + 1] = near;
                        sp += 2;
                    }
                    (Some(a), None) | (None, Some(a)) => {
                        stack[sp] = a;
                        sp += 1;
                    }
                    (None, None) => {}
                }
                continue;
            }
            let start = (i - (self.leaves - 1)) * CHUNK;
            let end = (start + CHUNK).min(self.tris.len());
            for k in start..end {
                let tmax = best.map_or(wr.tmax, |b| b.t);
                let Some((t, u, v)) = wr.intersect(&self.tris[k], tmax) else {
                    continue;
                };
                let id = self.ids[k];
                // The lower id keeps ties in t, whatever order the triangles are visited in.
                if best.is_none_or(|b| t < b.t || (t == b.t && id < b.tri)) {
                    best = Some(Hit { tri: id, t, u, v });
                    if any {
                        return best;
                    }
                }
            }
        }
        best
    }
}

impl Tracer for BruteForceTracer {
    fn name(&self) -> &'static str {
        "brute"
    }

    fn build_report(&self) -> BuildReport {
        self.report
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.trace(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.trace(ray, true).is_some()
    }
}

/// Entry parameter of the ray into the box grown by `slack` on `[tmin, tmax]`, if they overlap;
/// `None` for an empty box. `inv` holds `1/d` (±inf for zero components). The one NaN case,
/// `0 * inf` for an origin exactly on a slab plane of a zero direction component, is dropped by
/// `max`/`min`, which only ever keeps a box (conservative).
#[inline(always)]
fn slab(o: [f64; 3], inv: [f64; 3], b: &Aabb, slack: f64, tmin: f64, tmax: f64) -> Option<f64> {
    if b.0[0] > b.1[0] {
        return None;
    }
    let (mut t0, mut t1) = (tmin, tmax);
    for a in 0..3 {
        let n = (b.0[a] - slack - o[a]) * inv[a];
        let f = (b.1[a] + slack - o[a]) * inv[a];
        t0 = t0.max(n.min(f));
        t1 = t1.min(n.max(f));
    }
    (t0 <= t1).then_some(t0)
}

/// Bounds of points in f64 (infinite-empty for none).
fn bounds<'a>(pts: impl Iterator<Item = &'a Vec3>) -> Aabb {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for (a, x) in p.to_array().into_iter().enumerate() {
            lo[a] = lo[a].min(x as f64);
            hi[a] = hi[a].max(x as f64);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_barycentrics_and_drops() {
        let positions = [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [0.0, 1.0, 1.0],
            [5.0, 5.0, 5.0],
            [f32::NAN, 0.0, 0.0],
        ];
        let indices = [[0, 1, 2], [3, 3, 3], [0, 1, 4], [0, 1, 9]];
        let tr = BruteForceTracer::build(Triangles {
            positions: &positions,
            indices: &indices,
        });
        assert_eq!(
            tr.build_report(),
            BuildReport {
                triangles: 1,
                dropped_degenerate: 1,
                dropped_invalid: 2
            }
        );
        let h = tr
            .intersect(&Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z))
            .unwrap();
        assert_eq!(h.tri, 0);
        // Dyadic inputs, trivial shear: the hit point (1-u-v) p0 + u p1 + v p2 = (0.25, 0.5).
        assert_eq!((h.t, h.u, h.v), (1.0, 0.25, 0.5));
        // Back side, tmax before the triangle, and outside the triangle.
        assert!(tr.occluded(&Ray::new(Vec3::new(0.25, 0.5, 2.0), -Vec3::Z)));
        assert!(!tr.occluded(&Ray {
            tmax: 0.5,
            ..Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z)
        }));
        assert!(!tr.occluded(&Ray::new(Vec3::new(0.75, 0.5, 0.0), Vec3::Z)));
        // Bad rays miss instead of panicking.
        assert!(tr
            .intersect(&Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Z))
            .is_none());
        assert!(tr.intersect(&Ray::new(Vec3::ZERO, Vec3::ZERO)).is_none());
    }

    #[test]
    fn watertight_on_shared_edges_and_vertices() {
        // A fan of 8 triangles around the origin in z = 1: rays exactly through the shared
        // edges and the shared centre vertex must hit (no cracks, and no box culls them).
        let mut positions = vec![[0.0f32, 0.0, 1.0]];
        for k in 0..8 {
            let a = k as f32 * std::f32::consts::FRAC_PI_4;
            positions.push([a.cos(), a.sin(), 1.0]);
        }
        let indices: Vec<[u32; 3]> = (0..8).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
        let tr = BruteForceTracer::build(Triangles {
            positions: &positions,
            indices: &indices,
        });
        let o = Vec3::new(0.0, 0.0, -1.0);
        for p in positions.iter().skip(1) {
            for s in [0.0f32, 0.25, 0.5, 0.999] {
                let target = Vec3::new(p[0] * s, p[1] * s, 1.0);
                assert!(tr.occluded(&Ray::new(o, target - o)), "crack at {target:?}");
            }
        }
    }

    #[test]
    fn culling_never_changes_a_hit() {
        // A 16 x 16 grid of unit squares in z = 0 (512 triangles, 128 leaves) against the same
        // triangles tested exhaustively with the shared kernel: identical closest hits (id, t,
        // u, v), including rays aimed exactly at grid vertices, where box faces touch.
        let n = 16u32;
        let positions: Vec<[f32; 3]> = (0..=n)
            .flat_map(|j| (0..=n).map(move |i| [i as f32, j as f32, 0.0]))
            .collect();
        let mut indices = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let v = j * (n + 1) + i;
                indices.push([v, v + 1, v + n + 2]);
                indices.push([v, v + n + 2, v + n + 1]);
            }
        }
        let tris = Triangles {
            positions: &positions,
            indices: &indices,
        };
        let tr = BruteForceTracer::build(tris);
        let exhaustive = |ray: &Ray| -> Option<Hit> {
            let wr = WatertightRay::new(ray)?;
            let mut best: Option<Hit> = None;
            for (id, _) in indices.iter().enumerate() {
                let p = triangle_vertices(&tris, id).unwrap();
                if let Some((t, u, v)) = wr.intersect(&p, best.map_or(wr.tmax, |b| b.t)) {
                    if best.is_none_or(|b| t < b.t) {
                        best = Some(Hit {
                            tri: id as u32,
                            t,
                            u,
                            v,
                        });
                    }
                }
            }
            best
        };
        let mut hits = 0;
        // Deterministic spread of origins above the grid; every fourth ray aims at a vertex.
        let mut rng = prt_test_support::Rng::new(2);
        for k in 0..4000u32 {
            let o = Vec3::new(
                20.0 * rng.f32() - 2.0,
                20.0 * rng.f32() - 2.0,
                0.5 + 5.0 * rng.f32(),
            );
            let target = if k % 4 == 0 {
                Vec3::new((k % 17) as f32, (k / 17 % 17) as f32, 0.0)
            } else {
                Vec3::new(18.0 * rng.f32() - 1.0, 18.0 * rng.f32() - 1.0, 0.0)
            };
            let ray = Ray::new(o, target - o);
            let (a, b) = (tr.intersect(&ray), exhaustive(&ray));
            assert_eq!(a, b, "ray {k}");
            assert_eq!(tr.occluded(&ray), b.is_some());
            hits += b.is_some() as usize;
        }
        assert!(hits > 3000, "{hits}");
    }
}
