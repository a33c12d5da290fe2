//! Ray origins offset against self-intersection, shared by every tracer backend and the bake: the
//! hit point from barycentrics, the origin offset of Waechter & Binder ("A Fast and Robust Method
//! for Avoiding Self-Intersection", Ray Tracing Gems, 2019, chapter 6, listing 6-1) and its
//! generalisation to the triangle's scale, and rays spawned from a surface with it.
//!
//! # The offset
//! A hit point computed in f32 is off its triangle's plane by rounding, by an amount relative to
//! the magnitude of the coordinates involved. Each coordinate of the origin moves along the
//! geometric normal by `256 n_i` ulps of itself (an integer add on the bit pattern), so the offset
//! follows the f32 spacing at `|p|`; below `1/32`, where ulps vanish, by `n_i / 65536` instead.
//! The intersection error of the triangle the ray leaves, though, is relative to its *vertices*:
//! [`offset_ray_origin_scaled`] takes the triangle's magnitude [`triangle_scale`] and moves every
//! coordinate by at least `256 n_i` ulps of `max(|p_i|, scale)`.

use glam::Vec3;

use super::validation::geometric_normal;

/// The point with barycentrics `(u, v)`: `(1-u-v) p0 + u p1 + v p2`, evaluated in f64 and rounded
/// once. Computing the hit point from barycentrics rather than `o + t d` keeps its error relative
/// to `|p|` (Waechter & Binder, section 6.2.1), which is what [`offset_ray_origin`] assumes.
pub fn hit_point(p: &[Vec3; 3], u: f32, v: f32) -> Vec3 {
    let (u, v) = (u as f64, v as f64);
    let q = p.map(|x| x.as_dvec3());
    ((1.0 - u - v) * q[0] + u * q[1] + v * q[2]).as_vec3()
}

// Waechter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing Gems
// (2019), chapter 6, listing 6-1.
/// Below this magnitude a coordinate is offset by a fixed amount instead of in ulps.
const ORIGIN: f32 = 1.0 / 32.0;
/// Fixed offset per unit normal component near the origin.
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
/// Offset in ulps per unit normal component.
const INT_SCALE: f32 = 256.0;

/// Moves `p` off its surface along the geometric normal `n_geom` (unit length, pointing to the side
/// the new ray leaves on), so that a ray from the result does not re-hit the surface it starts on.
///
/// Each coordinate moves by `256 n_i` ulps of itself (an integer add on the bit pattern), which
/// scales the offset with the f32 spacing at `|p|` instead of a fixed epsilon that fails at large
/// coordinates; coordinates below 1/32 in magnitude, where ulps vanish, move by `n_i / 65536`
/// instead (Waechter & Binder 2019, listing 6-1).
///
/// Limitation (measured in the tests): the re-intersection error is relative to the magnitude of
/// the *triangle's vertices*, not of `p`. Near the origin on a triangle larger than ~100 units (a
/// ground plane), or at `|p| ~ 1` on a triangle spanning `1e4`, this offset is too small; there,
/// use [`offset_ray_origin_scaled`] with the triangle's [`triangle_scale`] (what the bake should
/// use everywhere).
///
/// Non-finite input is returned unchanged (its ray is untraceable anyway).
pub fn offset_ray_origin(p: Vec3, n_geom: Vec3) -> Vec3 {
    offset_ray_origin_scaled(p, n_geom, 0.0)
}

/// f32 spacing at `x > 0` (normal range): `2^(floor(log2 x) - 23)`.
fn ulp(x: f32) -> f32 {
    let e = (x.to_bits() >> 23) & 0xff;
    if e > 23 {
        f32::from_bits((e - 23) << 23)
    } else {
        f32::from_bits(1)
    }
}

/// [`offset_ray_origin`] generalised to a triangle of magnitude `scale` (the largest absolute
/// vertex coordinate, [`triangle_scale`]): every coordinate moves by at least `256 n_i` ulps of
/// `max(|p_i|, scale)`, so the offset beats the intersection error of the triangle it leaves,
/// whose vertices enter the test relative to the ray origin. Coordinates with
/// `|p_i| >= max(scale, 1/32)` take exactly the Waechter & Binder step; smaller ones move by
/// `n_i max(1/65536, 256 ulp(scale))` in a float add. With `scale = 0` this is
/// [`offset_ray_origin`].
pub fn offset_ray_origin_scaled(p: Vec3, n_geom: Vec3, scale: f32) -> Vec3 {
    let scale = if scale.is_finite() { scale.abs() } else { 0.0 };
    // Offset for coordinates below the triangle's scale (or near the origin).
    let small = if scale >= ORIGIN {
        FLOAT_SCALE.max(INT_SCALE * ulp(scale))
    } else {
        FLOAT_SCALE
    };
    let off = |p: f32, n: f32| -> f32 {
        if !(p.is_finite() && n.is_finite()) {
            return p;
        }
        let q = if p.abs() < ORIGIN || p.abs() < scale {
            p + small * n
        } else {
            // Truncation toward zero as in the paper's int(); |of_i| <= 256.
            let of_i = (INT_SCALE * n) as i32;
            // Moving the bit pattern of a negative number up moves it towards -inf: flip.
            let step = if p < 0.0 { -of_i } else { of_i };
            // |p| >= 1/32 keeps the bit pattern far from the i32 limits, so this cannot wrap;
            // at the top of the f32 range the result may be inf/NaN, handled below.
            f32::from_bits((p.to_bits() as i32).wrapping_add(step) as u32)
        };
        if q.is_finite() {
            q
        } else {
            p
        }
    };
    Vec3::new(off(p.x, n_geom.x), off(p.y, n_geom.y), off(p.z, n_geom.z))
}

/// Largest absolute vertex coordinate of a triangle: the `scale` for
/// [`offset_ray_origin_scaled`]. For a ray leaving a mesh vertex, take the maximum over the
/// triangles around it.
pub fn triangle_scale(p: &[Vec3; 3]) -> f32 {
    p[0].abs().max(p[1].abs()).max(p[2].abs()).max_element()
}

/// A ray leaving the surface point `p` (of a triangle with unit geometric normal `n_geom`) in
/// direction `dir`: the origin is offset by [`offset_ray_origin`] to the side `dir` points to, so
/// rays can leave either face. `tmin = 0`, `tmax = +inf`.
pub fn spawn_ray(p: Vec3, n_geom: Vec3, dir: Vec3) -> super::Ray {
    spawn_ray_scaled(p, n_geom, dir, 0.0)
}

/// [`spawn_ray`] with the origin offset by [`offset_ray_origin_scaled`] for a triangle (or vertex
/// ring) of magnitude `scale`.
pub fn spawn_ray_scaled(p: Vec3, n_geom: Vec3, dir: Vec3, scale: f32) -> super::Ray {
    let n = if n_geom.dot(dir) < 0.0 {
        -n_geom
    } else {
        n_geom
    };
    super::Ray::new(offset_ray_origin_scaled(p, n, scale), dir)
}

/// A ray leaving triangle `tri` at barycentrics `(u, v)` in direction `dir`, robust for any
/// triangle size: hit point by [`hit_point`], offset by [`offset_ray_origin_scaled`] with the
/// triangle's scale, on the side `dir` points to. `None` for a degenerate triangle.
pub fn spawn_ray_from_triangle(tri: &[Vec3; 3], u: f32, v: f32, dir: Vec3) -> Option<super::Ray> {
    let n = geometric_normal(tri)?;
    Some(spawn_ray_scaled(
        hit_point(tri, u, v),
        n,
        dir,
        triangle_scale(tri),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracer::validation::geometric_normal;

    #[test]
    fn offset_moves_along_normal_by_ulps() {
        // At |p| = 1e5 the f32 spacing is 2^-7; n = +x moves x by exactly 256 ulps.
        let p = Vec3::new(1.0e5, -1.0e5, 3.0);
        let q = offset_ray_origin(p, Vec3::X);
        assert_eq!(q.x.to_bits() - p.x.to_bits(), 256);
        assert_eq!((q.y, q.z), (p.y, p.z));
        // Negative coordinate, positive normal component: moves towards +inf.
        let q = offset_ray_origin(p, Vec3::Y);
        assert!(q.y > p.y);
        assert_eq!(p.y.to_bits() - q.y.to_bits(), 256);
        // Near the origin: fixed offset 1/65536 per unit normal.
        let q = offset_ray_origin(Vec3::ZERO, -Vec3::Z);
        assert_eq!(q, Vec3::new(0.0, 0.0, -1.0 / 65536.0));
    }

    #[test]
    fn scaled_offset_reduces_to_waechter_binder_and_grows_with_scale() {
        let n = Vec3::new(0.6, 0.0, -0.8);
        for p in [Vec3::new(3.0, -7.5, 1e5), Vec3::new(0.001, 0.5, -0.002)] {
            assert_eq!(offset_ray_origin_scaled(p, n, 0.0), offset_ray_origin(p, n));
            // A scale below every |p_i| (and 1/32) changes nothing either.
            assert_eq!(
                offset_ray_origin_scaled(p, n, 1e-3),
                offset_ray_origin(p, n)
            );
        }
        // On a triangle of scale 1e4, a point at 0.5 moves by ~0.6 * 256 ulp(1e4) = 0.15 along x.
        let q = offset_ray_origin_scaled(Vec3::new(0.5, 0.5, 0.5), n, 1e4);
        assert!(
            (q.x - 0.5 - 0.6 * 256.0 * 2f32.powi(13 - 23)).abs() < 1e-6,
            "{q}"
        );
        assert_eq!(q.y, 0.5);
        assert!(q.z < 0.5);
        assert_eq!(ulp(1.0), f32::EPSILON);
        assert_eq!(ulp(1e4), 2f32.powi(-10));
    }

    #[test]
    fn offset_never_produces_non_finite() {
        let q = offset_ray_origin(Vec3::splat(f32::MAX), Vec3::ONE.normalize());
        assert!(q.is_finite());
        let q = offset_ray_origin(Vec3::new(f32::NAN, 1.0, 1.0), Vec3::Z);
        assert!(q.x.is_nan() && q.y == 1.0 && q.z > 1.0);
    }

    #[test]
    fn normal_and_hit_point() {
        let p = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        assert_eq!(geometric_normal(&p), Some(Vec3::Z));
        assert_eq!(geometric_normal(&[p[0], p[2], p[1]]), Some(-Vec3::Z));
        assert_eq!(geometric_normal(&[p[0], p[1], p[1]]), None);
        assert_eq!(hit_point(&p, 0.25, 0.5), Vec3::new(0.5, 1.0, 0.0));
    }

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

    #[test]
    fn spawn_ray_leaves_on_the_side_of_dir() {
        let r = spawn_ray(Vec3::new(1.0, 1.0, 1.0), Vec3::Z, -Vec3::Z);
        assert!(r.origin.z < 1.0);
        let r = spawn_ray(Vec3::new(1.0, 1.0, 1.0), Vec3::Z, Vec3::new(1.0, 0.0, 0.1));
        assert!(r.origin.z > 1.0);
    }
}
