//! Watertight ray/triangle intersection (Woop, Benthin & Wald, "Watertight Ray/Triangle
//! Intersection", JCGT 2(1), 2013), shared by the obvhs backend and the brute-force reference.
//!
//! The ray is sheared and scaled so that it runs along +z from the origin; the triangle is
//! transformed the same way and the hit test becomes a 2D point-in-triangle test of the origin
//! using the three edge functions `U, V, W`. Two triangles sharing an edge compute that edge's
//! function from the same two (transformed) vertices, so a ray through the edge is never missed by
//! both: the test is watertight. Where an edge function rounds to exactly 0 it is recomputed in
//! f64, where the products of f32 values are exact and the sign is therefore right (the paper's
//! "double-precision fallback", section 3).
//!
//! Hits on an edge or vertex count for every triangle touching it (the test is inclusive); the
//! closest-hit query then breaks ties on `t` by the smaller triangle id, so every backend that uses
//! this kernel reports the same triangle.
//!
//! Why watertight through vertices too, not only edges: every vertex is transformed into ray
//! space once per ray (the same f32 operations whichever triangle it belongs to), and the sign of
//! each 2D edge function of the transformed points is exact (rounding is monotone, so `fl(a b) -
//! fl(c d)` never has the wrong sign, only a spurious 0, which the f64 fallback resolves). The
//! ray is thus tested exactly against one planar arrangement of the transformed mesh, which a
//! closed mesh covers without gaps. An edge function rounded in 3D (the Pluecker form
//! `d . (a x b)` of Embree's robust triangles) is exactly antisymmetric between the two triangles
//! of an edge, which closes edges, but its sign is not exact: around a vertex the radial edge
//! functions are rounding noise and can be positive for every triangle of the fan, so a ray
//! through the vertex hits none (`prt-embree`'s kernel docs: 3.4e-4 of vertex-aimed rays). That
//! is why packets keep this kernel and share its per-origin work instead ([`lanes`]: a packet's
//! rays share the origin-relative vertices; the lane form performs each lane's operations exactly
//! as [`WatertightRay::intersect`] does, so its hits are bit-identical).

use glam::Vec3;

use super::Ray;

pub(crate) mod lanes;

/// Component of `v` by axis index (0, 1, 2).
#[inline(always)]
fn comp(v: Vec3, k: usize) -> f32 {
    match k {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

/// True if the ray can be traced: finite origin and direction, non-zero direction, and a
/// non-empty `[max(tmin, 0), tmax]` without NaN. Untraceable rays miss everything.
#[inline]
pub fn is_traceable(ray: &Ray) -> bool {
    ray.origin.is_finite()
        && ray.dir.is_finite()
        && ray.dir != Vec3::ZERO
        && !ray.tmin.is_nan()
        && !ray.tmax.is_nan()
        && ray.tmin.max(0.0) <= ray.tmax
}

/// A ray prepared for the watertight test: the axis permutation and shear of Woop et al.,
/// section 2 (equations 2-4), computed once per ray.
#[derive(Debug, Clone, Copy)]
pub struct WatertightRay {
    org: Vec3,
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
    /// `max(tmin, 0)`: rays go forward.
    pub tmin: f32,
    pub tmax: f32,
}

impl WatertightRay {
    /// Prepares `ray`. Returns `None` for an untraceable ray (see [`is_traceable`]).
    pub fn new(ray: &Ray) -> Option<Self> {
        if !is_traceable(ray) {
            return None;
        }
        let d = ray.dir;
        let a = d.abs();
        // kz: the dimension where the direction is largest, so the shear below is bounded by 1.
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Swap to keep the triangle's winding (and so the sign of U, V, W) independent of the
        // direction's sign along kz.
        if comp(d, kz) < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = comp(d, kz);
        Some(WatertightRay {
            org: ray.origin,
            kx,
            ky,
            kz,
            sx: comp(d, kx) / dz,
            sy: comp(d, ky) / dz,
            sz: 1.0 / dz,
            tmin: ray.tmin.max(0.0),
            tmax: ray.tmax,
        })
    }

    /// The axis permutation `[kx, ky, kz]` (rays with equal ones share a [`lanes`] call).
    #[inline(always)]
    pub(crate) fn perm(&self) -> [usize; 3] {
        [self.kx, self.ky, self.kz]
    }

    /// The shear and scale `[sx, sy, sz]`.
    #[inline(always)]
    pub(crate) fn shear(&self) -> [f32; 3] {
        [self.sx, self.sy, self.sz]
    }

    /// Intersects the triangle `p` with the ray restricted to `[self.tmin, tmax]` (closed).
    /// Returns `(t, u, v)` with the hit point `(1-u-v) p0 + u p1 + v p2`.
    #[inline(always)]
    pub fn intersect(&self, p: &[Vec3; 3], tmax: f32) -> Option<(f32, f32, f32)> {
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        // Vertices relative to the ray origin (eq. 5), then sheared into ray space.
        let a = p[0] - self.org;
        let b = p[1] - self.org;
        let c = p[2] - self.org;
        let (az0, bz0, cz0) = (comp(a, kz), comp(b, kz), comp(c, kz));
        let ax = comp(a, kx) - self.sx * az0;
        let ay = comp(a, ky) - self.sy * az0;
        let bx = comp(b, kx) - self.sx * bz0;
        let by = comp(b, ky) - self.sy * bz0;
        let cx = comp(c, kx) - self.sx * cz0;
        let cy = comp(c, ky) - self.sy * cz0;

        // Scaled barycentrics: 2D edge functions (eq. 6). U weighs p0, V p1, W p2.
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // f32 x f32 is exact in f64, so these signs are exact (paper, section 3).
            let (ax, ay, bx, by, cx, cy) = (
                ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
            );
            u = (cx * by - cy * bx) as f32;
            v = (ax * cy - ay * cx) as f32;
            w = (bx * ay - by * ax) as f32;
        }
        // Both orientations are hits (no backface culling); mixed signs miss. NaNs fall through
        // to the det/t tests below, which they fail.
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            // The ray is parallel to the triangle's plane (or the triangle is degenerate).
            return None;
        }
        // Scaled hit distance (eq. 7).
        let tz = u * (self.sz * az0) + v * (self.sz * bz0) + w * (self.sz * cz0);
        let rcp = 1.0 / det;
        let t = tz * rcp;
        if !(t >= self.tmin && t <= tmax) {
            return None;
        }
        Some((t, v * rcp, w * rcp))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> [Vec3; 3] {
        [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ]
    }

    #[test]
    fn unit_triangle_barycentrics_and_t() {
        // Exact dyadic inputs: the shear is trivial (dir = +z), so t and (u, v) are exact.
        let r = WatertightRay::new(&Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z)).unwrap();
        let (t, u, v) = r.intersect(&tri(), f32::INFINITY).unwrap();
        assert_eq!((t, u, v), (1.0, 0.25, 0.5));
        // Backside: same hit from above.
        let r = WatertightRay::new(&Ray::new(Vec3::new(0.25, 0.5, 3.0), -2.0 * Vec3::Z)).unwrap();
        let (t, u, v) = r.intersect(&tri(), f32::INFINITY).unwrap();
        assert_eq!((t, u, v), (1.0, 0.25, 0.5));
    }

    #[test]
    fn edges_and_vertices_are_inclusive() {
        for (x, y) in [
            (0.0, 0.0),
            (1.0, 0.0),
            (0.0, 1.0),
            (0.5, 0.0),
            (0.0, 0.5),
            (0.5, 0.5),
        ] {
            let r = WatertightRay::new(&Ray::new(Vec3::new(x, y, 0.0), Vec3::Z)).unwrap();
            assert!(r.intersect(&tri(), f32::INFINITY).is_some(), "({x}, {y})");
        }
        let r = WatertightRay::new(&Ray::new(Vec3::new(0.5 + 1e-6, 0.5, 0.0), Vec3::Z)).unwrap();
        assert!(r.intersect(&tri(), f32::INFINITY).is_none());
    }

    #[test]
    fn untraceable_rays_are_rejected() {
        let o = Vec3::ZERO;
        assert!(WatertightRay::new(&Ray::new(o, Vec3::ZERO)).is_none());
        assert!(WatertightRay::new(&Ray::new(o, Vec3::new(f32::NAN, 0.0, 1.0))).is_none());
        assert!(WatertightRay::new(&Ray::new(Vec3::splat(f32::INFINITY), Vec3::Z)).is_none());
        let mut r = Ray::new(o, Vec3::Z);
        r.tmin = 2.0;
        r.tmax = 1.0;
        assert!(WatertightRay::new(&r).is_none());
        r.tmin = f32::NAN;
        assert!(WatertightRay::new(&r).is_none());
    }
}
