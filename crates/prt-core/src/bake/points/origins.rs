//! Where the bake's rays start: the offset direction and magnitude scale of every bake point.
//! The offset itself is the canonical one of the tracers,
//! [`crate::tracer::ray_offset::offset_ray_origin_scaled`] (Wächter & Binder, Ray Tracing Gems 2019,
//! ch. 6, generalised to the triangle's scale: plain W&B, scaled to `|p|` only, leaves self-hits
//! on triangles much larger than `|p|`).

use crate::bake::points::mesh::{dvec, BakeMesh, BakePoints};
use crate::tracer::ray_offset::offset_ray_origin_scaled;
use glam::{DVec3, Vec3};

/// How a bake point's ray origin leaves the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetFrame {
    /// Unit direction to move the origin along (see [`offset_directions`]).
    pub direction: Vec3,
    /// Largest absolute vertex coordinate of the triangles around the point's position (the
    /// `scale` of [`offset_ray_origin_scaled`]).
    pub scale: f32,
}

impl OffsetFrame {
    /// The ray origin for the surface point `p`.
    #[inline]
    pub fn origin(&self, p: Vec3) -> Vec3 {
        offset_ray_origin_scaled(p, self.direction, self.scale)
    }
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
/// disagrees with it (`sum · n <= 0`) or there is no triangle. The frame's scale is the largest
/// vertex coordinate magnitude over the same triangles.
pub fn offset_directions(mesh: &BakeMesh, points: &BakePoints) -> Vec<OffsetFrame> {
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
    let mut scale = vec![0f32; ng as usize + 1];
    for t in mesh.indices() {
        let s = t
            .iter()
            .map(|&i| pos[i as usize].map(f32::abs))
            .fold(0f32, |m, p| m.max(p[0]).max(p[1]).max(p[2]));
        for &i in t {
            let g = &mut scale[group[i as usize] as usize];
            *g = g.max(s);
        }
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
                .any(|x| (*x - m).length() <= crate::bake::points::mesh::SPLIT_NORMAL_TOLERANCE)
            {
                g.push(m);
            }
        }
    }
    (0..points.len())
        .map(|p| {
            let n = points.normal[p].unwrap_or(DVec3::Z);
            let g = group[points.vertex[p] as usize] as usize;
            let sum: DVec3 = normals[g].iter().sum();
            let l = sum.length();
            let direction = if l > 1e-9 && sum.dot(n) > 0.0 {
                (sum / l).as_vec3()
            } else {
                n.as_vec3()
            };
            OffsetFrame {
                direction,
                scale: scale[g],
            }
        })
        .collect()
}

#[cfg(test)]
mod self_intersection {
    use crate::bake::sampling::{cosine_hemisphere, scramble_seeds, scrambled_point, Stream};
    use crate::tracer::ray_offset::offset_ray_origin;
    use crate::tracer::{BruteForceTracer, Ray, Tracer, Triangles};
    use glam::DVec3;

    #[test]
    fn no_self_hits_on_a_tilted_plane_far_from_the_origin() {
        // A 20 x 20 square in a tilted plane through c = (d, d, d); origins on the plane (rounded
        // to f32, so up to half an ulp off it), cosine-weighted directions above it: no ray may
        // hit the plane. 2 x 10^5 rays per offset.
        for d in [0.0f64, 1e3, 1e5] {
            let n = DVec3::new(1.0, 2.0, 3.0).normalize();
            let (t, b) = n.any_orthonormal_pair();
            let c = DVec3::splat(d);
            let corner = |s: f64, u: f64| (c + t * s + b * u).as_vec3().to_array();
            let positions = [
                corner(-10., -10.),
                corner(10., -10.),
                corner(10., 10.),
                corner(-10., 10.),
            ];
            let indices = [[0, 1, 2], [0, 2, 3]];
            let tr = BruteForceTracer::build(Triangles {
                positions: &positions,
                indices: &indices,
            });
            let mut hits = 0;
            for i in 0..200_000u32 {
                let [u1, u2] = scrambled_point(i, scramble_seeds(1, 0, 0, Stream::Diffuse));
                let p = (c + t * (16.0 * u1 - 8.0) + b * (16.0 * u2 - 8.0)).as_vec3();
                let l =
                    cosine_hemisphere(scrambled_point(i, scramble_seeds(2, 0, 0, Stream::Diffuse)));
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
