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

use glam::Vec3;

use super::Ray;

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

/// Eight rays prepared for [`intersect_lanes`]: the fields of eight [`WatertightRay`]s as arrays
/// (structure of arrays, so the kernel runs lane-parallel).
#[derive(Debug, Clone, Copy, Default)]
pub struct WatertightLanes {
    org: [[f32; 8]; 3],
    k: [[u8; 8]; 3],
    s: [[f32; 8]; 3],
    tmin: [f32; 8],
}

impl WatertightLanes {
    /// Puts `r` in lane `l`.
    #[inline]
    pub fn set(&mut self, l: usize, r: &WatertightRay) {
        let o = r.org.to_array();
        for a in 0..3 {
            self.org[a][l] = o[a];
        }
        (self.k[0][l], self.k[1][l], self.k[2][l]) = (r.kx as u8, r.ky as u8, r.kz as u8);
        (self.s[0][l], self.s[1][l], self.s[2][l]) = (r.sx, r.sy, r.sz);
        self.tmin[l] = r.tmin;
    }
}

/// Lane `i` of `v` by the lane's axis `k[i]`.
#[inline(always)]
fn pick(v: &[[f32; 8]; 3], k: &[u8; 8]) -> [f32; 8] {
    std::array::from_fn(|i| match k[i] {
        0 => v[0][i],
        1 => v[1][i],
        _ => v[2][i],
    })
}

/// [`WatertightRay::intersect`] of the triangle `p` for eight rays at once, with bounds `tmax`:
/// the same f32 operations in the same order per lane, so the same results. Returns the lanes
/// that hit (bit `i`), their `(t, u, v)`, and the lanes whose f32 edge functions hit exactly 0:
/// those need the f64 fallback, which the caller runs through [`WatertightRay::intersect`].
#[inline(always)]
pub fn intersect_lanes(
    r: &WatertightLanes,
    p: &[Vec3; 3],
    tmax: &[f32; 8],
) -> (u32, [[f32; 8]; 3], u32) {
    // Vertices relative to each lane's origin.
    let rel = |v: Vec3| -> [[f32; 8]; 3] {
        let v = v.to_array();
        std::array::from_fn(|a| std::array::from_fn(|i| v[a] - r.org[a][i]))
    };
    let (a, b, c) = (rel(p[0]), rel(p[1]), rel(p[2]));
    let [kx, ky, kz] = &r.k;
    let (az0, bz0, cz0) = (pick(&a, kz), pick(&b, kz), pick(&c, kz));
    let (pax, pay) = (pick(&a, kx), pick(&a, ky));
    let (pbx, pby) = (pick(&b, kx), pick(&b, ky));
    let (pcx, pcy) = (pick(&c, kx), pick(&c, ky));
    let [sx, sy, sz] = &r.s;
    let mut hit = 0u32;
    let mut zero = 0u32;
    let mut out = [[0f32; 8]; 3];
    for i in 0..8 {
        let ax = pax[i] - sx[i] * az0[i];
        let ay = pay[i] - sy[i] * az0[i];
        let bx = pbx[i] - sx[i] * bz0[i];
        let by = pby[i] - sy[i] * bz0[i];
        let cx = pcx[i] - sx[i] * cz0[i];
        let cy = pcy[i] - sy[i] * cz0[i];
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        zero |= u32::from(u == 0.0 || v == 0.0 || w == 0.0) << i;
        let mixed = (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0);
        let det = u + v + w;
        let tz = u * (sz[i] * az0[i]) + v * (sz[i] * bz0[i]) + w * (sz[i] * cz0[i]);
        let rcp = 1.0 / det;
        let t = tz * rcp;
        let ok = !mixed && det != 0.0 && t >= r.tmin[i] && t <= tmax[i];
        hit |= u32::from(ok) << i;
        out[0][i] = t;
        out[1][i] = v * rcp;
        out[2][i] = w * rcp;
    }
    (hit & !zero, out, zero)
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

    #[test]
    fn lanes_equal_single_rays() {
        // Random rays against random triangles (and rays through their vertices, where the
        // f64 fallback takes over): every lane's answer is the single ray's, bit for bit.
        let mut g = 0x2545_f491_4f6c_dd1du64;
        let mut f = move || {
            g ^= g << 13;
            g ^= g >> 7;
            g ^= g << 17;
            (g >> 40) as f32 / (1u64 << 24) as f32 * 4.0 - 2.0
        };
        let (mut hits, mut zeros) = (0, 0);
        for n in 0..4000 {
            let p = [0, 1, 2].map(|_| Vec3::new(f(), f(), f()));
            let mut lanes = WatertightLanes::default();
            let mut rays = Vec::new();
            for l in 0..8 {
                let o = Vec3::new(f(), f(), f());
                let d = if l == 0 && n % 2 == 0 {
                    p[n % 3] - o
                } else {
                    Vec3::new(f(), f(), f())
                };
                let mut r = Ray::new(o, d);
                r.tmin = if l % 3 == 0 { 0.5 } else { 0.0 };
                let w = WatertightRay::new(&r).unwrap();
                lanes.set(l, &w);
                rays.push(w);
            }
            let tmax: [f32; 8] =
                std::array::from_fn(|l| if l % 2 == 0 { f32::INFINITY } else { 1.5 });
            let (hit, out, zero) = intersect_lanes(&lanes, &p, &tmax);
            for (l, w) in rays.iter().enumerate() {
                let single = w.intersect(&p, tmax[l]);
                if zero & (1 << l) != 0 {
                    zeros += 1;
                    assert_eq!(hit & (1 << l), 0);
                    continue;
                }
                let lane = (hit & (1 << l) != 0).then(|| (out[0][l], out[1][l], out[2][l]));
                assert_eq!(lane.map(|x| x.0.to_bits()), single.map(|x| x.0.to_bits()));
                assert_eq!(lane, single, "lane {l}");
                hits += usize::from(single.is_some());
            }
        }
        assert!(hits > 500 && zeros > 500, "{hits} hits, {zeros} fallbacks");
    }
}
