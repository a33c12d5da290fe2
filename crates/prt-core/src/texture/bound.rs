//! An upper bound on what rasterising a UV layout finds ([`CoverageBound::of`]), from the UV
//! triangles alone: nothing per texel is allocated, so a texture bake's memory can be checked
//! before its texel setup ([`super::TexelMap::build`]) runs.
//!
//! # Bound
//! [`super::TexelMap::build`] keeps a candidate for every texel a triangle covers with positive
//! area. Such a texel lies entirely inside the triangle (at most `A` of them, `A` the triangle's
//! area in texels) or the triangle's boundary passes through the texel's open interior (its
//! interior meets both the triangle and its complement, and the square is connected). A segment
//! with extents `dx`, `dy` (in texels) crosses at most `⌊dx⌋ + 1` vertical and `⌊dy⌋ + 1`
//! horizontal grid lines, so it passes through at most `dx + dy + 3` open texels. Hence a
//! triangle has at most `min(bounding-box texels, A + Σ_edges (dx + dy + 3))` candidates (the
//! box clipped to the texture; a degenerate triangle none), and the covered texels are at most
//! `min(W × H, Σ candidates)`. For a layout of a few large triangles the bound is within a
//! perimeter's worth of texels of the truth; for many triangles smaller than a texel it counts
//! each as ~10 candidates, where rasterising finds one to four.

use super::coverage::MIN_COVERAGE;
use super::{texel_count, TextureError};

/// Upper bounds on the candidates and covered texels of a UV layout (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CoverageBound {
    /// Texels of the texture, `W × H`.
    pub texels: u64,
    /// UV triangles.
    pub triangles: u64,
    /// Candidates (triangle, texel) of all triangles, at most.
    pub candidates: u64,
    /// Candidates of the triangle with the most, at most.
    pub largest_triangle: u64,
    /// Covered texels, at most (`min(texels, candidates)`).
    pub covered: u64,
}

impl CoverageBound {
    /// The bound for `triangle_uvs` in a `width × height` texture. Errors: a zero or too large
    /// size (as [`super::TexelMap::build`]); non-finite UVs count as covering nothing here
    /// (the build refuses them).
    pub fn of(
        width: u32,
        height: u32,
        triangle_uvs: &[[[f32; 2]; 3]],
    ) -> Result<Self, TextureError> {
        let texels = texel_count(width, height)? as u64;
        let (w, h) = (f64::from(width), f64::from(height));
        let mut b = CoverageBound {
            texels,
            triangles: triangle_uvs.len() as u64,
            ..Self::default()
        };
        for uvs in triangle_uvs {
            let c = triangle_candidates(uvs, w, h);
            b.candidates += c;
            b.largest_triangle = b.largest_triangle.max(c);
        }
        b.covered = b.candidates.min(texels);
        Ok(b)
    }
}

/// At most how many texels of a `w × h` texture triangle `uvs` covers with positive area.
fn triangle_candidates(uvs: &[[f32; 2]; 3], w: f64, h: f64) -> u64 {
    let p = uvs.map(|uv| [f64::from(uv[0]) * w, (1.0 - f64::from(uv[1])) * h]);
    if p.iter().flatten().any(|x| !x.is_finite()) {
        return 0;
    }
    let cross =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
    let area = 0.5 * cross.abs();
    if area <= MIN_COVERAGE {
        return 0;
    }
    let edges: f64 = (0..3)
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            (b[0] - a[0]).abs() + (b[1] - a[1]).abs() + 3.0
        })
        .sum();
    // The texels the clipped bounding box spans (those `rasterize` visits).
    let span = |a: usize, size: f64| {
        let lo = p[0][a].min(p[1][a]).min(p[2][a]).floor().max(0.0);
        let hi = p[0][a].max(p[1][a]).max(p[2][a]).ceil().min(size);
        (hi - lo).max(0.0)
    };
    let bbox = span(0, w) * span(1, h);
    (area + edges).min(bbox).ceil() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::texture::TexelMap;

    /// Two triangles tiling the unit square, and one triangle of half of it.
    const QUAD: [[[f32; 2]; 3]; 2] = [
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
        [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    ];

    #[test]
    fn bounds_hold_and_are_tight_for_large_triangles() {
        for (w, h) in [(1, 1), (7, 5), (64, 64), (256, 128)] {
            for uvs in [&QUAD[..], &QUAD[..1]] {
                let b = CoverageBound::of(w, h, uvs).unwrap();
                let map = TexelMap::build(w, h, uvs).unwrap();
                assert!(b.covered >= map.stats.covered as u64, "{w}x{h} {b:?}");
                // Candidates: every covered texel once, plus the diagonal's second claim.
                assert!(b.candidates >= map.stats.covered as u64);
                // Tight within the perimeter term: area + Σ(dx + dy + 3) of each triangle,
                // 2(w + h) + 9 per triangle.
                let slack = uvs.len() as u64 * (2 * (w + h) as u64 + 9);
                assert!(
                    b.candidates <= map.stats.covered as u64 + slack,
                    "{w}x{h} {b:?}"
                );
            }
        }
        let b = CoverageBound::of(256, 256, &QUAD).unwrap();
        assert_eq!(b.covered, 65536);
        assert_eq!(b.triangles, 2);
    }

    #[test]
    fn small_and_degenerate_triangles() {
        // A triangle inside one texel: its bounding box (1 texel) bounds it.
        let tiny = [[0.26, 0.26], [0.27, 0.26], [0.26, 0.27]];
        assert_eq!(CoverageBound::of(4, 4, &[tiny]).unwrap().candidates, 1);
        // Collinear and outside the texture: nothing.
        let line = [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]];
        let out = [[2.0, 2.0], [3.0, 2.0], [2.0, 3.0]];
        let b = CoverageBound::of(8, 8, &[line, out]).unwrap();
        assert_eq!((b.candidates, b.covered), (0, 0));
        assert!(CoverageBound::of(0, 8, &[line]).is_err());
    }
}
