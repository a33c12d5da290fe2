//! What each bake point needs, decided before any ray: whether it traces diffuse rays, glossy
//! rays, or none.
//!
//! A point traces no rays when
//! - it has no normal (an isolated vertex: no tangent plane, zero transfer);
//! - nothing lies above its tangent plane ([`unoccluded_points`]): then shadowed transfer equals
//!   unshadowed, which is computed exactly;
//! - for diffuse rays only, its albedo is zero (zero diffuse transfer);
//! - the transfer is unshadowed (no occlusion to find).

use crate::bake::points::mesh::{self, BakeMesh, BakePoints};
use crate::bake::settings::{BakeSettings, TransferKind};
use glam::DVec3;
use rayon::prelude::*;

/// Per bake point: what it traces, and why not.
#[derive(Debug, Clone)]
pub(crate) struct PointWork {
    /// No geometry above the tangent plane (all true for unshadowed transfer).
    pub unoccluded: Vec<bool>,
    /// Albedo zero in every channel.
    pub zero_albedo: Vec<bool>,
    /// Traces diffuse (cosine-weighted) rays.
    pub traced: Vec<bool>,
    /// Traces glossy (uniform hemisphere) rays.
    pub traced_glossy: Vec<bool>,
}

impl PointWork {
    /// Decides the work of every point of `points` (see the module docs).
    pub fn decide(mesh: &BakeMesh, points: &BakePoints, settings: &BakeSettings) -> Self {
        let unoccluded = if settings.kind == TransferKind::Unshadowed {
            vec![true; points.len()]
        } else {
            unoccluded_points(mesh, points, settings.plane_tolerance)
        };
        let np = points.len();
        let rays_needed = settings.kind != TransferKind::Unshadowed;
        let zero_albedo: Vec<bool> = points
            .albedo
            .iter()
            .map(|a| a.iter().all(|&x| x == 0.0))
            .collect();
        let traced: Vec<bool> = (0..np)
            .map(|p| rays_needed && points.normal[p].is_some() && !unoccluded[p] && !zero_albedo[p])
            .collect();
        let traced_glossy: Vec<bool> = (0..np)
            .map(|p| settings.glossy && rays_needed && points.normal[p].is_some() && !unoccluded[p])
            .collect();
        PointWork {
            unoccluded,
            zero_albedo,
            traced,
            traced_glossy,
        }
    }
}

/// Points whose tangent half-space holds no geometry: every referenced vertex `v` has
/// `n·(v - p) <= tol`, `tol` being `plane_tolerance` times the bounding-box diagonal (a
/// conservative test). Tried first against the 8 corners of the bounding box (which bound every
/// vertex), then against all vertices, stopping at the first above the plane.
fn unoccluded_points(mesh: &BakeMesh, points: &BakePoints, plane_tolerance: f64) -> Vec<bool> {
    let pos = mesh.positions();
    let mut used = vec![false; pos.len()];
    for t in mesh.indices() {
        for &i in t {
            used[i as usize] = true;
        }
    }
    let verts: Vec<DVec3> = (0..pos.len())
        .filter(|&i| used[i])
        .map(|i| mesh::dvec(pos[i]))
        .collect();
    if verts.is_empty() {
        return vec![true; points.len()];
    }
    let (lo, hi) = verts.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(l, h), v| (l.min(*v), h.max(*v)),
    );
    let tol = plane_tolerance * (hi - lo).length();
    let corners: Vec<DVec3> = (0..8)
        .map(|k| {
            DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    (0..points.len())
        .into_par_iter()
        .map(|p| {
            let Some(n) = points.normal[p] else {
                return true;
            };
            let o = mesh::dvec(pos[points.vertex[p] as usize]);
            let h = n.dot(o) + tol;
            corners.iter().all(|c| n.dot(*c) <= h) || verts.iter().all(|v| n.dot(*v) <= h)
        })
        .collect()
}
