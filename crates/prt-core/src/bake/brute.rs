//! [`BruteForceTracer`]: a reference [`Tracer`] that tests every triangle.
//!
//! Meant for small meshes (tests, analytic scenes) and for cross-checking the BVH backends, so it
//! is written to be obviously right rather than fast:
//! - the watertight ray/triangle test of Woop, Benthin & Wald, "Watertight Ray/Triangle
//!   Intersection", JCGT 2(1), 2013, evaluated in f64 on the f32 input (shared edges are computed
//!   by the same expression from both sides, so no ray slips through an edge or a vertex);
//! - the only speed-up is culling consecutive runs of [`CHUNK`] triangles by their bounding box
//!   (padded, so the cull can never reject a true hit); it pays on meshes whose triangle order is
//!   spatially coherent, as generated and most exported meshes are;
//! - ties in `t` go to the lowest triangle id, so results do not depend on anything but the input.
//!
//! Degenerate (zero-area) and invalid (non-finite or out-of-range) triangles are dropped at build
//! time, counted in the [`BuildReport`], and never hit.

use crate::tracer::{BuildReport, Hit, Ray, Tracer, Triangles};

/// Triangles per culling box.
pub const CHUNK: usize = 16;

/// The reference tracer (see the module docs).
#[derive(Debug, Clone)]
pub struct BruteForceTracer {
    /// Kept triangles: input id and vertices (f64 copies of the f32 input).
    tris: Vec<(u32, [[f64; 3]; 3])>,
    /// Padded bounds of `tris[k*CHUNK .. (k+1)*CHUNK]`.
    boxes: Vec<([f64; 3], [f64; 3])>,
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
        let boxes = tris
            .chunks(CHUNK)
            .map(|c| {
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for (_, v) in c {
                    for p in v {
                        for a in 0..3 {
                            lo[a] = lo[a].min(p[a]);
                            hi[a] = hi[a].max(p[a]);
                        }
                    }
                }
                // Pad far beyond the f64 rounding of the slab test below.
                for a in 0..3 {
                    let pad = 1e-9 * (lo[a].abs().max(hi[a].abs()) + (hi[a] - lo[a]) + 1e-30);
                    lo[a] -= pad;
                    hi[a] += pad;
                }
                (lo, hi)
            })
            .collect();
        BruteForceTracer { tris, boxes, report }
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
        let mut best: Option<Hit> = None;
        for (k, b) in self.boxes.iter().enumerate() {
            if !slab(o, d, b, tmin, tmax) {
                continue;
            }
            let start = k * CHUNK;
            let end = (start + CHUNK).min(self.tris.len());
            for (id, v) in &self.tris[start..end] {
                if let Some((t, u, w)) = pre.intersect(o, v) {
                    // Strictly closer wins: the earlier (lower) id keeps ties.
                    if t >= tmin && t <= tmax && best.as_ref().is_none_or(|h| (t as f32) < h.t || (t as f32 == h.t && *id < h.tri)) {
                        best = Some(Hit { tri: *id, t: t as f32, u: u as f32, v: w as f32 });
                        tmax = t;
                        if any {
                            return best;
                        }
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

/// Per-ray constants of the watertight test: the permutation making `|d_kz|` largest and the
/// shear that maps the ray onto +z.
struct Precomputed {
    k: [usize; 3],
    s: [f64; 3],
}

impl Precomputed {
    fn new(d: [f64; 3]) -> Self {
        let kz = if d[0].abs() > d[1].abs() {
            if d[0].abs() > d[2].abs() { 0 } else { 2 }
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
        Precomputed { k: [kx, ky, kz], s: [d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]] }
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

/// Ray/box overlap on `[tmin, tmax]`, exact for zero direction components.
#[inline]
fn slab(o: [f64; 3], d: [f64; 3], b: &([f64; 3], [f64; 3]), tmin: f64, tmax: f64) -> bool {
    let (mut t0, mut t1) = (tmin, tmax);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < b.0[a] || o[a] > b.1[a] {
                return false;
            }
            continue;
        }
        let inv = 1.0 / d[a];
        let (mut n, mut f) = ((b.0[a] - o[a]) * inv, (b.1[a] - o[a]) * inv);
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        t0 = t0.max(n);
        t1 = t1.min(f);
        if t0 > t1 {
            return false;
        }
    }
    true
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn hits_barycentrics_and_drops() {
        let positions = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [5.0, 5.0, 5.0], [f32::NAN, 0.0, 0.0]];
        let indices = [[0, 1, 2], [3, 3, 3], [0, 1, 4], [0, 1, 9]];
        let tr = BruteForceTracer::new(Triangles { positions: &positions, indices: &indices });
        assert_eq!(tr.build_report(), BuildReport { triangles: 1, dropped_degenerate: 1, dropped_invalid: 2 });
        let h = tr.intersect(&Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z)).unwrap();
        assert_eq!(h.tri, 0);
        // Exact in f64 then rounded: the hit point (1-u-v) p0 + u p1 + v p2 = (0.25, 0.5).
        assert_eq!((h.t, h.u, h.v), (1.0, 0.25, 0.5));
        // Back side, tmax before the triangle, and outside the triangle.
        assert!(tr.occluded(&Ray::new(Vec3::new(0.25, 0.5, 2.0), -Vec3::Z)));
        assert!(!tr.occluded(&Ray { tmax: 0.5, ..Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z) }));
        assert!(!tr.occluded(&Ray::new(Vec3::new(0.75, 0.5, 0.0), Vec3::Z)));
        // Bad rays miss instead of panicking.
        assert!(tr.intersect(&Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Z)).is_none());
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
        let tr = BruteForceTracer::new(Triangles { positions: &positions, indices: &indices });
        let o = Vec3::new(0.0, 0.0, -1.0);
        for p in positions.iter().skip(1) {
            for s in [0.0f32, 0.25, 0.5, 0.999] {
                let target = Vec3::new(p[0] * s, p[1] * s, 1.0);
                assert!(tr.occluded(&Ray::new(o, target - o)), "crack at {target:?}");
            }
        }
    }
}
