//! A brute-force [`Tracer`]: every query tests every valid triangle. O(n) per ray, for tests and
//! tiny scenes; it is the reference the BVH backends are checked against, sharing their
//! validation and their intersection kernel but none of their acceleration structure.

use glam::Vec3;

use super::robust::{triangle_vertices, validate_triangles};
use super::watertight::WatertightRay;
use super::{BuildReport, Hit, Ray, Tracer, Triangles};

/// Tests every valid triangle in input order.
#[derive(Debug, Clone)]
pub struct BruteForceTracer {
    tris: Vec<[Vec3; 3]>,
    ids: Vec<u32>,
    report: BuildReport,
}

impl BruteForceTracer {
    /// Validates the triangles (see [`super::robust`]) and keeps the valid ones.
    pub fn build(tris: Triangles) -> Self {
        let (ids, report) = validate_triangles(&tris);
        let tris =
            ids.iter().map(|&i| triangle_vertices(&tris, i as usize).expect("validated")).collect();
        BruteForceTracer { tris, ids, report }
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
        let wr = WatertightRay::new(ray)?;
        let mut best: Option<Hit> = None;
        for (p, &id) in self.tris.iter().zip(&self.ids) {
            let tmax = best.map_or(wr.tmax, |b| b.t);
            if let Some((t, u, v)) = wr.intersect(p, tmax) {
                // Ties on t go to the smaller id; ids ascend here, so only strictly closer wins.
                if best.is_none_or(|b| t < b.t) {
                    best = Some(Hit { tri: id, t, u, v });
                }
            }
        }
        best
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let Some(wr) = WatertightRay::new(ray) else { return false };
        self.tris.iter().any(|p| wr.intersect(p, wr.tmax).is_some())
    }
}
