//! Ray origins that cannot re-hit their own surface.
//!
//! Local copy of the offset of Wächter & Binder, "A Fast and Robust Method for Avoiding
//! Self-Intersection", Ray Tracing Gems (2019), ch. 6, listing 6-1. The canonical version lives
//! with the tracers (`tracer/robust.rs`); this one keeps the bake independent until they merge.
//!
//! The offset is an integer add of `256 n` ulps on each coordinate's bit pattern, so it scales
//! with `|p|` (a fixed epsilon fails at large coordinates, where the f32 spacing is
//! `~6e-8 |p|`), and a fixed `1/65536 n` near the origin, where ulps are too small.

use super::mesh::{dvec, BakeMesh, BakePoints};
use glam::{DVec3, Vec3};

const ORIGIN: f32 = 1.0 / 32.0;
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
const INT_SCALE: f32 = 256.0;

/// `p` moved off its surface along the (geometric or shading) normal `n` (unit length).
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    let one = |p: f32, n: f32| -> f32 {
        if p.abs() < ORIGIN {
            return p + FLOAT_SCALE * n;
        }
        let of = (INT_SCALE * n) as i32;
        // Moving the bit pattern away from zero grows |p|; towards zero shrinks it.
        let bits = p.to_bits() as i32;
        let moved = if p < 0.0 {
            bits.wrapping_sub(of)
        } else {
            bits.wrapping_add(of)
        };
        f32::from_bits(moved as u32)
    };
    Vec3::new(one(p.x, n.x), one(p.y, n.y), one(p.z, n.z))
}

/// Direction to offset each point's ray origin along: the sum of the distinct unit geometric
/// normals (winding order) of all triangles touching the point's *position* (vertices with equal
/// coordinates count as one, so split vertices see their neighbours across a hard edge).
///
/// Why not the shading normal: at a hard edge (split normals, or faces with their own vertices)
/// the shading normal lies in the neighbouring face's plane, the offset does not leave that
/// plane, and rays that cross it at `t ≈ 0` may miss by rounding: light leaks into closed
/// corners. Equal weights keep the sum inside the crease for any dihedral angle (for unit
/// normals `m₁·(m₁+m₂) = 1 + m₁·m₂ > 0`). Falls back to the shading normal where the winding
/// disagrees with it (`sum · n <= 0`) or there is no triangle.
pub fn offset_directions(mesh: &BakeMesh, points: &BakePoints) -> Vec<Vec3> {
    let pos = mesh.positions();
    // Group vertices by exact position (bit pattern; -0 and +0 are one position).
    let key = |p: [f32; 3]| p.map(|x| if x == 0.0 { 0u32 } else { x.to_bits() });
    let mut order: Vec<u32> = (0..pos.len() as u32).collect();
    order.sort_by_key(|&v| key(pos[v as usize]));
    let mut group = vec![0u32; pos.len()];
    let mut ng = 0u32;
    for (k, &v) in order.iter().enumerate() {
        if k > 0 && key(pos[order[k - 1] as usize]) != key(pos[v as usize]) {
            ng += 1;
        }
        group[v as usize] = ng;
    }
    let mut normals: Vec<Vec<DVec3>> = vec![Vec::new(); ng as usize + 1];
    for t in mesh.indices() {
        let [a, b, c] = t.map(|i| dvec(pos[i as usize]));
        let m = (b - a).cross(c - a);
        let l = m.length();
        if !(l > 0.0 && l.is_finite()) {
            continue;
        }
        let m = m / l;
        for &i in t {
            let g = &mut normals[group[i as usize] as usize];
            if !g
                .iter()
                .any(|x| (*x - m).length() <= super::mesh::SPLIT_NORMAL_TOLERANCE)
            {
                g.push(m);
            }
        }
    }
    (0..points.len())
        .map(|p| {
            let n = points.normal[p].unwrap_or(DVec3::Z);
            let sum: DVec3 = normals[group[points.vertex[p] as usize] as usize]
                .iter()
                .sum();
            let l = sum.length();
            if l > 1e-9 && sum.dot(n) > 0.0 {
                (sum / l).as_vec3()
            } else {
                n.as_vec3()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_along_the_normal_at_any_scale() {
        for s in [0.0f32, 1e-3, 1.0, 1e3, 1e5, -1e5] {
            let p = Vec3::new(s, -s, s);
            let n = Vec3::new(0.0, 0.0, 1.0);
            let o = offset_ray_origin(p, n);
            assert!(o.z > p.z, "s={s}: {o:?}");
            assert_eq!((o.x, o.y), (p.x, p.y));
            // About 256 ulps away: small relative to |p|, but representable.
            assert!((o.z - p.z) <= 1e-4 * s.abs().max(1.0), "s={s}");
        }
    }
}

#[cfg(test)]
mod self_intersection {
    use super::*;
    use crate::bake::brute::BruteForceTracer;
    use crate::bake::sampling::{
        cosine_hemisphere, scramble_seeds, scrambled_point, tangent_frame,
    };
    use crate::tracer::{Ray, Tracer, Triangles};
    use glam::DVec3;

    #[test]
    fn no_self_hits_on_a_tilted_plane_far_from_the_origin() {
        // A 20 x 20 square in a tilted plane through c = (d, d, d); origins on the plane (rounded
        // to f32, so up to half an ulp off it), cosine-weighted directions above it: no ray may
        // hit the plane. 2 x 10^5 rays per offset.
        for d in [0.0f64, 1e3, 1e5] {
            let n = DVec3::new(1.0, 2.0, 3.0).normalize();
            let (t, b) = tangent_frame(n);
            let c = DVec3::splat(d);
            let corner = |s: f64, u: f64| (c + t * s + b * u).as_vec3().to_array();
            let positions = [
                corner(-10., -10.),
                corner(10., -10.),
                corner(10., 10.),
                corner(-10., 10.),
            ];
            let indices = [[0, 1, 2], [0, 2, 3]];
            let tr = BruteForceTracer::new(Triangles {
                positions: &positions,
                indices: &indices,
            });
            let mut hits = 0;
            for i in 0..200_000u32 {
                let [u1, u2] = scrambled_point(i, scramble_seeds(1, 0, 0, 0));
                let p = (c + t * (16.0 * u1 - 8.0) + b * (16.0 * u2 - 8.0)).as_vec3();
                let l = cosine_hemisphere(scrambled_point(i, scramble_seeds(2, 0, 0, 0)));
                let dir = t * l.x + b * l.y + n * l.z;
                let o = offset_ray_origin(p, n.as_vec3());
                if tr.occluded(&Ray::new(o, dir.as_vec3())) {
                    hits += 1;
                }
            }
            assert_eq!(hits, 0, "offset {d}");
        }
    }
}
