//! [`BruteForceTracer`]: a reference [`Tracer`] that tests every triangle.
//!
//! Meant for small meshes (tests, analytic scenes) and for cross-checking the BVH backends, so it
//! is written to be obviously right rather than fast:
//! - the watertight ray/triangle test of Woop, Benthin & Wald, "Watertight Ray/Triangle
//!   Intersection", JCGT 2(1), 2013, evaluated in f64 on the f32 input (shared edges are computed
//!   by the same expression from both sides, so no ray slips through an edge or a vertex);
//! - the only speed-up is culling: the triangles are ordered along a Morton curve of their
//!   centroids, cut into runs of [`CHUNK`], and a complete binary tree of (padded) bounding boxes
//!   is built over the runs in that fixed order, with no heuristics. A run is skipped only when
//!   the ray misses a box containing it, and the padding means a cull can never reject a true hit;
//! - ties in `t` go to the lowest triangle id, so results do not depend on anything but the input.
//!
//! Degenerate (zero-area) and invalid (non-finite or out-of-range) triangles are dropped at build
//! time, counted in the [`BuildReport`], and never hit.

use crate::tracer::{BuildReport, Hit, Ray, Tracer, Triangles};

/// Triangles per leaf culling box.
pub const CHUNK: usize = 4;

/// The reference tracer (see the module docs).
#[derive(Debug, Clone)]
pub struct BruteForceTracer {
    /// Kept triangles: input id and vertices (f64 copies of the f32 input).
    tris: Vec<(u32, [[f64; 3]; 3])>,
    /// Implicit complete binary tree of padded boxes in heap order (children of `i` at `2i+1`,
    /// `2i+2`); leaf `k` (node `leaves - 1 + k`) bounds `tris[k*CHUNK .. (k+1)*CHUNK]`.
    nodes: Vec<([f64; 3], [f64; 3])>,
    leaves: usize,
    report: BuildReport,
}

impl BruteForceTracer {
    /// Builds from triangles. Never fails: bad triangles are dropped and counted.
    pub fn new(input: Triangles<'_>) -> Self {
        let mut report = BuildReport::default();
        let mut tris = Vec::with_capacity(input.indices.len());
        for (t, idx) in input.indices.iter().enumerate() {
            let verts: Option<Vec<[f64; 3]>> = idx
                .iter()
                .map(|&i| {
                    let p = input.positions.get(i as usize)?;
                    p.iter().all(|x| x.is_finite()).then(|| p.map(|x| x as f64))
                })
                .collect();
            let Some(v) = verts else {
                report.dropped_invalid += 1;
                continue;
            };
            let e1 = sub(v[1], v[0]);
            let e2 = sub(v[2], v[0]);
            if cross(e1, e2) == [0.0; 3] {
                report.dropped_degenerate += 1;
                continue;
            }
            tris.push((t as u32, [v[0], v[1], v[2]]));
        }
        report.triangles = tris.len();
        // Morton order of the centroids (10 bits per axis) makes the runs spatially compact.
        let (lo, hi) = bounds(tris.iter().flat_map(|(_, v)| v.iter()));
        let key = |v: &[[f64; 3]; 3]| -> u32 {
            let mut k = 0u32;
            for a in 0..3 {
                let c = (v[0][a] + v[1][a] + v[2][a]) / 3.0;
                let ext = hi[a] - lo[a];
                let q = if ext > 0.0 {
                    ((c - lo[a]) / ext * 1023.0).clamp(0.0, 1023.0) as u32
                } else {
                    0
                };
                for b in 0..10 {
                    k |= ((q >> b) & 1) << (3 * b + a);
                }
            }
            k
        };
        // Stable sort: equal keys keep the input order, so the build is deterministic.
        tris.sort_by_key(|(_, v)| key(v));
        let runs = tris.len().div_ceil(CHUNK);
        let leaves = runs.next_power_of_two().max(1);
        let empty = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let mut nodes = vec![empty; 2 * leaves - 1];
        for (k, c) in tris.chunks(CHUNK).enumerate() {
            nodes[leaves - 1 + k] = pad(bounds(c.iter().flat_map(|(_, v)| v.iter())));
        }
        for i in (0..leaves - 1).rev() {
            let (a, b) = (nodes[2 * i + 1], nodes[2 * i + 2]);
            nodes[i] = (
                [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
                [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
            );
        }
        BruteForceTracer {
            tris,
            nodes,
            leaves,
            report,
        }
    }

    /// Closest hit with `t` in `[tmin, tmax]`, or (with `any`) the first hit found.
    fn trace(&self, ray: &Ray, any: bool) -> Option<Hit> {
        let o = ray.origin.to_array().map(|x| x as f64);
        let d = ray.dir.to_array().map(|x| x as f64);
        if !(o.iter().chain(d.iter()).all(|x| x.is_finite())) || d == [0.0; 3] {
            return None;
        }
        if ray.tmin.is_nan() || ray.tmax.is_nan() {
            return None;
        }
        let pre = Precomputed::new(d);
        let tmin = ray.tmin as f64;
        let mut tmax = ray.tmax as f64;
        let mut best: Option<(f64, u32, f64, f64)> = None;
        // Near child first, so that tmax shrinks early; the result does not depend on the order.
        // The stack keeps each node's entry parameter: a node entered beyond the current tmax
        // is skipped without a second box test.
        let inv = d.map(|x| 1.0 / x);
        // At most two entries per tree level are live (depth <= 58 for any usize count).
        let mut stack = [(0usize, 0f64); 128];
        let mut sp = 0;
        if let Some(t) = slab(o, inv, &self.nodes[0], tmin, tmax) {
            stack[0] = (0, t);
            sp = 1;
        }
        while sp > 0 {
            sp -= 1;
            let (i, entry) = stack[sp];
            if entry > tmax {
                continue;
            }
            if i < self.leaves - 1 {
                let (l, r) = (2 * i + 1, 2 * i + 2);
                match (
                    slab(o, inv, &self.nodes[l], tmin, tmax),
                    slab(o, inv, &self.nodes[r], tmin, tmax),
                ) {
                    (Some(tl), Some(tr)) => {
                        let (near, far) = if tl <= tr {
                            ((l, tl), (r, tr))
                        } else {
                            ((r, tr), (l, tl))
                        };
                        stack[sp] = far;
                        stack[sp + 1] = near;
                        sp += 2;
                    }
                    (Some(tl), None) => {
                        stack[sp] = (l, tl);
                        sp += 1;
                    }
                    (None, Some(tr)) => {
                        stack[sp] = (r, tr);
                        sp += 1;
                    }
                    (None, None) => {}
                }
                continue;
            }
            let start = (i - (self.leaves - 1)) * CHUNK;
            let end = (start + CHUNK).min(self.tris.len());
            for (id, v) in &self.tris[start..end] {
                let Some((t, u, w)) = pre.intersect(o, v) else {
                    continue;
                };
                // The lower id keeps ties in t, whatever order the triangles are visited in.
                let closer = best.is_none_or(|(bt, bid, _, _)| t < bt || (t == bt && *id < bid));
                if t >= tmin && t <= tmax && closer {
                    best = Some((t, *id, u, w));
                    tmax = t;
                    if any {
                        return Some(Hit {
                            tri: *id,
                            t: t as f32,
                            u: u as f32,
                            v: w as f32,
                        });
                    }
                }
            }
        }
        best.map(|(t, tri, u, v)| Hit {
            tri,
            t: t as f32,
            u: u as f32,
            v: v as f32,
        })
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

/// Per-ray constants of the watertight test: the permutation making `|d_kz|` largest and the
/// shear that maps the ray onto +z.
struct Precomputed {
    k: [usize; 3],
    s: [f64; 3],
}

impl Precomputed {
    fn new(d: [f64; 3]) -> Self {
        let kz = if d[0].abs() > d[1].abs() {
            if d[0].abs() > d[2].abs() {
                0
            } else {
                2
            }
        } else if d[1].abs() > d[2].abs() {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding: swapping when d_kz < 0 preserves the sign of the edge functions.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        Precomputed {
            k: [kx, ky, kz],
            s: [d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]],
        }
    }

    /// `(t, u, v)` of the hit (`u`, `v` weights of the 2nd and 3rd vertex), either winding.
    #[inline]
    fn intersect(&self, o: [f64; 3], v: &[[f64; 3]; 3]) -> Option<(f64, f64, f64)> {
        let [kx, ky, kz] = self.k;
        let [sx, sy, sz] = self.s;
        let a = sub(v[0], o);
        let b = sub(v[1], o);
        let c = sub(v[2], o);
        let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
        let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
        let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
        // Scaled barycentrics (JCGT 2013, Fig. 4): edge functions of the sheared 2D triangle.
        let u = cx * by - cy * bx;
        let w1 = ax * cy - ay * cx;
        let w2 = bx * ay - by * ax;
        if (u < 0.0 || w1 < 0.0 || w2 < 0.0) && (u > 0.0 || w1 > 0.0 || w2 > 0.0) {
            return None;
        }
        let det = u + w1 + w2;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let t_scaled = u * (sz * a[kz]) + w1 * (sz * b[kz]) + w2 * (sz * c[kz]);
        let inv = 1.0 / det;
        Some((t_scaled * inv, w1 * inv, w2 * inv))
    }
}

/// Entry parameter of the ray into the box on `[tmin, tmax]`, if it overlaps; `None` for an
/// empty box. `inv` holds `1/d` (±inf for zero components). The one NaN case, `0 * inf` for an
/// origin exactly on a slab plane of a zero direction component, is dropped by `max`/`min`,
/// which only ever keeps a box (conservative).
#[inline(always)]
fn slab(o: [f64; 3], inv: [f64; 3], b: &([f64; 3], [f64; 3]), tmin: f64, tmax: f64) -> Option<f64> {
    if b.0[0] > b.1[0] {
        return None;
    }
    let (mut t0, mut t1) = (tmin, tmax);
    for a in 0..3 {
        let n = (b.0[a] - o[a]) * inv[a];
        let f = (b.1[a] - o[a]) * inv[a];
        t0 = t0.max(n.min(f));
        t1 = t1.min(n.max(f));
    }
    (t0 <= t1).then_some(t0)
}

/// Bounds of points (infinite-empty for none).
fn bounds<'a>(pts: impl Iterator<Item = &'a [f64; 3]>) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// Pads a box far beyond the f64 rounding of the slab test, so culling is conservative.
fn pad((mut lo, mut hi): ([f64; 3], [f64; 3])) -> ([f64; 3], [f64; 3]) {
    for a in 0..3 {
        let p = 1e-9 * (lo[a].abs().max(hi[a].abs()) + (hi[a] - lo[a]) + 1e-30);
        lo[a] -= p;
        hi[a] += p;
    }
    (lo, hi)
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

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
        let tr = BruteForceTracer::new(Triangles {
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
        // Exact in f64 then rounded: the hit point (1-u-v) p0 + u p1 + v p2 = (0.25, 0.5).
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
        // edges and the shared centre vertex must hit (no cracks).
        let mut positions = vec![[0.0f32, 0.0, 1.0]];
        for k in 0..8 {
            let a = k as f32 * std::f32::consts::FRAC_PI_4;
            positions.push([a.cos(), a.sin(), 1.0]);
        }
        let indices: Vec<[u32; 3]> = (0..8).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
        let tr = BruteForceTracer::new(Triangles {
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
}
