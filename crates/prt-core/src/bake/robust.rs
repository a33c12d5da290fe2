//! Ray origins that cannot re-hit their own surface.
//!
//! Local copy of the offset of Wächter & Binder, "A Fast and Robust Method for Avoiding
//! Self-Intersection", Ray Tracing Gems (2019), ch. 6, listing 6-1. The canonical version lives
//! with the tracers (`tracer/robust.rs`); this one keeps the bake independent until they merge.
//!
//! The offset is an integer add of `256 n` ulps on each coordinate's bit pattern, so it scales
//! with `|p|` (a fixed epsilon fails at large coordinates, where the f32 spacing is
//! `~6e-8 |p|`), and a fixed `1/65536 n` near the origin, where ulps are too small.

use glam::Vec3;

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
        let moved = if p < 0.0 { bits.wrapping_sub(of) } else { bits.wrapping_add(of) };
        f32::from_bits(moved as u32)
    };
    Vec3::new(one(p.x, n.x), one(p.y, n.y), one(p.z, n.z))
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
