//! Conservative texel coverage of a UV layout: [`TexelMap::build`] finds every texel a UV
//! triangle overlaps, the triangle each texel samples, and the barycentric coordinates of the
//! surface point the texel stands for.
//!
//! # Method
//!
//! - **Exact overlap.** For each triangle, every texel of its texel-space bounding box is clipped
//!   against the triangle (Sutherland–Hodgman, in `f64`, in the texel's local coordinates where it
//!   is the unit square) and the clipped polygon's area is the texel fraction it covers. A texel
//!   is a candidate of the triangle when that fraction exceeds [`MIN_COVERAGE`] (`1e-12`, far
//!   below any real sliver and above the rounding noise of clipping a shared edge): conservative,
//!   every texel the triangle overlaps with positive area is kept, even when its centre is
//!   outside.
//! - **Which triangle a texel takes.** Among a texel's candidates, those whose closed triangle
//!   contains the texel centre come first; among equals the one covering most of the texel wins,
//!   and ties (within `1e-12`) go to the lowest triangle index, so the result is deterministic.
//!   Preferring the centre's triangle means that inside a chart every texel samples exactly its
//!   centre, which is what the bilinear lookup assumes the stored value is
//!   ([`mod@crate::texture::bilinear`]); "most coverage" alone would sample an interior texel
//!   straddling a triangle edge off-centre, on the larger side. The preference never overrides a
//!   triangle covering more than half of the texel: a convex set missing the centre lies in an open
//!   half-plane missing it, which holds at most half the (centrally symmetric) square, so a
//!   triangle covering more than half contains the centre.
//! - **The surface point** ([`Texel::bary`]): the barycentric coordinates of the texel centre in
//!   the chosen triangle's UVs when the centre is inside it ([`Texel::at_centre`]); otherwise
//!   (a texel at a chart border, partly covered) those of the **centroid of the overlap
//!   polygon**. Not the closest point to the centre: that lies on the triangle's boundary, often
//!   on a vertex or an edge shared with a neighbour, where ray origins are most prone to
//!   self-intersection, and it jumps between vertices as the overlap changes. The centroid is
//!   inside the triangle, represents the part of the texel the triangle actually covers (it is
//!   the point where a linear function takes its average over that part) and moves continuously
//!   with the layout. Barycentrics are clamped to `≥ 0` and renormalised to sum to 1.
//! - **Degenerate triangles.** A triangle whose UV area is at most [`MIN_COVERAGE`] texels (in
//!   particular zero) can cover no texel by more than that, so it covers nothing and is counted in
//!   [`TexelStats::degenerate_uv`].
//! - **Parallelism.** Triangles are rasterised in parallel (rayon); the candidates are then sorted
//!   by `(texel, triangle)`, keys that are unique, so the reduction and its result do not depend
//!   on the thread count or scheduling.
//!
//! Texture conventions (rows from the top, index `j * W + i`, no wrapping) are those of
//! [`crate::texture`].

use super::clip::clip_triangle_to_unit_square;
use super::{texel_count, TextureError};
use rayon::prelude::*;

/// Smallest texel fraction that counts as coverage; also the UV area (in texels) at or below which
/// a triangle is degenerate.
pub const MIN_COVERAGE: f64 = 1e-12;
/// A candidate counts towards [`TexelStats::overlapping`] only when it covers more than this
/// fraction of the texel.
pub const OVERLAP_MIN_COVERAGE: f64 = 1e-6;
/// A texel is overlapping when its candidates' fractions sum to more than `1 + this`: adjacent
/// triangles of one chart share border texels but their fractions add up to at most 1.
pub const OVERLAP_SUM_TOLERANCE: f64 = 1e-6;
/// Coverages closer than this are a tie (lowest triangle index wins).
const TIE_TOLERANCE: f64 = 1e-12;

/// A covered texel and the surface point it samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Texel {
    /// Storage index `j * W + i`.
    pub index: u32,
    /// The triangle the texel samples (index into the UV triangles given to
    /// [`TexelMap::build`]).
    pub triangle: u32,
    /// Barycentric coordinates, w.r.t. the triangle's three vertices in order, of the surface
    /// point: the texel centre if [`Texel::at_centre`], else the centroid of the overlap. Each
    /// `≥ 0`, summing to 1.
    pub bary: [f64; 3],
    /// Fraction of the texel's area covered by [`Texel::triangle`], in `(0, 1]`.
    pub coverage: f64,
    /// Sum of the fractions covered by every triangle overlapping the texel: 1 inside a chart,
    /// less on a chart border, more where charts overlap.
    pub coverage_sum: f64,
    /// Whether the texel centre lies in [`Texel::triangle`] (so `bary` is the centre's).
    pub at_centre: bool,
}

/// Counts describing a texel map, for reports and warnings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TexelStats {
    /// UV triangles given.
    pub triangles: usize,
    /// Texels covered by at least one triangle.
    pub covered: usize,
    /// Covered texels where two or more triangles each cover more than
    /// [`OVERLAP_MIN_COVERAGE`] and the fractions sum to more than `1 + `
    /// [`OVERLAP_SUM_TOLERANCE`]: the UV layout has overlapping charts there.
    pub overlapping: usize,
    /// Triangles with a UV coordinate outside `[0, 1]` (only their part inside covers texels).
    pub outside_uvs: usize,
    /// Triangles of (near) zero UV area, which cover nothing.
    pub degenerate_uv: usize,
}

/// Which texels a UV layout covers and where each samples the surface.
#[derive(Debug, Clone, PartialEq)]
pub struct TexelMap {
    /// Texture width `W` (columns).
    pub width: u32,
    /// Texture height `H` (rows, row 0 on top).
    pub height: u32,
    /// The covered texels, in increasing [`Texel::index`].
    pub texels: Vec<Texel>,
    /// `W × H` flags, `mask[j * W + i]` true when texel `(i, j)` is covered.
    pub mask: Vec<bool>,
    /// Counts.
    pub stats: TexelStats,
}

/// Bytes of one (triangle, texel) candidate while [`TexelMap::build`] runs (its memory is
/// `candidates × this`, next to the texels it keeps).
pub const CANDIDATE_BYTES: usize = std::mem::size_of::<Candidate>();

/// One triangle's claim on one texel.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    index: u32,
    triangle: u32,
    coverage: f64,
    at_centre: bool,
    bary: [f64; 3],
}

/// What rasterising one triangle found.
struct TriangleCover {
    candidates: Vec<Candidate>,
    outside: bool,
    degenerate: bool,
}

impl TexelMap {
    /// Rasterises `triangle_uvs` (three `[u, v]` per triangle) into a `width × height` texture.
    ///
    /// Errors: a zero or too large size (checked before allocating), no triangles, a non-finite
    /// UV (the first one, by triangle then vertex).
    pub fn build(
        width: u32,
        height: u32,
        triangle_uvs: &[[[f32; 2]; 3]],
    ) -> Result<TexelMap, TextureError> {
        let n = texel_count(width, height)?;
        if triangle_uvs.is_empty() {
            return Err(TextureError::NoTriangles);
        }
        if u32::try_from(triangle_uvs.len()).is_err() {
            return Err(TextureError::TooManyTriangles(triangle_uvs.len()));
        }
        for (triangle, uvs) in triangle_uvs.iter().enumerate() {
            if let Some(vertex) = uvs.iter().position(|uv| !uv.iter().all(|c| c.is_finite())) {
                return Err(TextureError::NonFiniteUv {
                    triangle,
                    vertex,
                    uv: uvs[vertex],
                });
            }
        }

        let covers: Vec<TriangleCover> = triangle_uvs
            .par_iter()
            .enumerate()
            .map(|(t, uvs)| rasterize(t as u32, uvs, width, height))
            .collect();
        let mut stats = TexelStats {
            triangles: triangle_uvs.len(),
            ..TexelStats::default()
        };
        let mut candidates = Vec::with_capacity(covers.iter().map(|c| c.candidates.len()).sum());
        for cover in covers {
            stats.outside_uvs += usize::from(cover.outside);
            stats.degenerate_uv += usize::from(cover.degenerate);
            candidates.extend(cover.candidates);
        }
        // (texel, triangle) is unique per candidate: the order is total, so unstable is safe.
        candidates.par_sort_unstable_by_key(|c| (c.index, c.triangle));

        let mut mask = vec![false; n];
        let mut texels = Vec::new();
        for group in candidates.chunk_by(|a, b| a.index == b.index) {
            let mut best = &group[0];
            let mut sum = 0.0;
            let mut significant = 0usize;
            for c in group {
                sum += c.coverage;
                significant += usize::from(c.coverage > OVERLAP_MIN_COVERAGE);
                if beats(c, best) {
                    best = c;
                }
            }
            if significant >= 2 && sum > 1.0 + OVERLAP_SUM_TOLERANCE {
                stats.overlapping += 1;
            }
            mask[best.index as usize] = true;
            texels.push(Texel {
                index: best.index,
                triangle: best.triangle,
                bary: best.bary,
                coverage: best.coverage,
                coverage_sum: sum,
                at_centre: best.at_centre,
            });
        }
        stats.covered = texels.len();
        Ok(TexelMap {
            width,
            height,
            texels,
            mask,
            stats,
        })
    }

    /// The covered texel at column `i`, row `j` (row 0 on top), if any.
    pub fn get(&self, i: u32, j: u32) -> Option<&Texel> {
        if i >= self.width || j >= self.height {
            return None;
        }
        let index = super::texel_index(self.width, i, j) as u32;
        self.texels
            .binary_search_by_key(&index, |t| t.index)
            .ok()
            .map(|k| &self.texels[k])
    }
}

/// Whether candidate `c` (a higher triangle index than `best`) should replace `best`.
fn beats(c: &Candidate, best: &Candidate) -> bool {
    if c.at_centre != best.at_centre {
        return c.at_centre;
    }
    c.coverage > best.coverage + TIE_TOLERANCE
}

/// `(b - a) × (c - a)`.
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Barycentric coordinates of `p` w.r.t. a non-degenerate triangle (signed: negative outside).
fn barycentric(t: &[[f64; 2]; 3], p: [f64; 2]) -> [f64; 3] {
    let d = cross(t[0], t[1], t[2]);
    [
        cross(p, t[1], t[2]) / d,
        cross(t[0], p, t[2]) / d,
        cross(t[0], t[1], p) / d,
    ]
}

/// Clamps to `≥ 0` and renormalises to sum 1 (rounding can leave `-1e-17` or a sum `1 ± ε`).
fn clamp_normalise(b: [f64; 3]) -> [f64; 3] {
    let c = b.map(|x| x.max(0.0));
    let s = c[0] + c[1] + c[2];
    if s > 0.0 {
        c.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// The candidates of triangle `t` (texel coordinates `x = uW`, `y = (1 - v)H`, exact in f64).
fn rasterize(t: u32, uvs: &[[f32; 2]; 3], width: u32, height: u32) -> TriangleCover {
    let (w, h) = (f64::from(width), f64::from(height));
    let outside = uvs
        .iter()
        .any(|uv| uv.iter().any(|&c| !(0.0..=1.0).contains(&c)));
    let p = uvs.map(|uv| [f64::from(uv[0]) * w, (1.0 - f64::from(uv[1])) * h]);
    let area = 0.5 * cross(p[0], p[1], p[2]).abs();
    // Finite: the UVs were checked, and f32 range times 16384 squared fits f64.
    let degenerate = area <= MIN_COVERAGE;
    let mut candidates = Vec::new();
    if !degenerate {
        let lo = |a: usize| p[0][a].min(p[1][a]).min(p[2][a]);
        let hi = |a: usize| p[0][a].max(p[1][a]).max(p[2][a]);
        // Texels [i, i+1] with i + 1 > min and i < max; a texel only touched on its border
        // is dropped by the area test anyway.
        let i_lo = lo(0).floor().max(0.0);
        let i_hi = (hi(0).ceil() - 1.0).min(w - 1.0);
        let j_lo = lo(1).floor().max(0.0);
        let j_hi = (hi(1).ceil() - 1.0).min(h - 1.0);
        if i_lo <= i_hi && j_lo <= j_hi {
            // In range [0, W-1] x [0, H-1] here, so the casts are exact.
            let (i_lo, i_hi, j_lo, j_hi) = (i_lo as u32, i_hi as u32, j_lo as u32, j_hi as u32);
            for j in j_lo..=j_hi {
                for i in i_lo..=i_hi {
                    // Local coordinates: the texel is [0, 1]²; the subtraction is exact.
                    let (fi, fj) = (f64::from(i), f64::from(j));
                    let local = p.map(|q| [q[0] - fi, q[1] - fj]);
                    let overlap = clip_triangle_to_unit_square(&local);
                    let coverage = overlap.area();
                    if coverage <= MIN_COVERAGE {
                        continue;
                    }
                    let centre = barycentric(&local, [0.5, 0.5]);
                    let at_centre = centre.iter().all(|&b| b >= 0.0);
                    let bary = if at_centre {
                        clamp_normalise(centre)
                    } else {
                        clamp_normalise(barycentric(&local, overlap.centroid()))
                    };
                    candidates.push(Candidate {
                        index: super::texel_index(width, i, j) as u32,
                        triangle: t,
                        coverage: coverage.min(1.0),
                        at_centre,
                        bary,
                    });
                }
            }
        }
    }
    TriangleCover {
        candidates,
        outside,
        degenerate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::texture::{texel_centre_uv, MAX_SIDE};

    /// UV of barycentric point `b` of triangle `uvs`.
    fn uv_of(uvs: &[[f32; 2]; 3], b: [f64; 3]) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (k, uv) in uvs.iter().enumerate() {
            out[0] += b[k] * f64::from(uv[0]);
            out[1] += b[k] * f64::from(uv[1]);
        }
        out
    }

    fn assert_bary_valid(t: &Texel) {
        assert!(t.bary.iter().all(|&b| b >= 0.0), "{t:?}");
        assert!((t.bary.iter().sum::<f64>() - 1.0).abs() < 1e-15, "{t:?}");
    }

    fn centre_of(map: &TexelMap, t: &Texel) -> [f64; 2] {
        texel_centre_uv(
            map.width,
            map.height,
            t.index % map.width,
            t.index / map.width,
        )
    }

    #[test]
    fn right_triangle_covers_half_of_a_2x2() {
        // u + v ≤ 1: the diagonal texels (0,0) (top-left) and (1,1) are half covered, the
        // bottom-left (0,1) fully, the top-right (1,0) not at all.
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let map = TexelMap::build(2, 2, &[tri]).unwrap();
        assert_eq!(map.mask, vec![true, false, true, true]);
        assert_eq!(
            map.stats,
            TexelStats {
                triangles: 1,
                covered: 3,
                ..TexelStats::default()
            }
        );
        let expect = [(0, 0, 0.5), (0, 1, 1.0), (1, 1, 0.5)];
        for (t, (i, j, cov)) in map.texels.iter().zip(expect) {
            assert_eq!(t.index, j * 2 + i);
            assert!((t.coverage - cov).abs() < 1e-15, "{t:?}");
            assert_eq!(t.coverage_sum, t.coverage);
            assert_eq!(t.triangle, 0);
            // The diagonal texels' centres are on the hypotenuse: inside the closed triangle.
            assert!(t.at_centre);
            assert_bary_valid(t);
            let uv = uv_of(&tri, t.bary);
            let c = centre_of(&map, t);
            assert!((uv[0] - c[0]).abs() < 1e-15 && (uv[1] - c[1]).abs() < 1e-15);
        }
        // Bottom-left texel, centre (1/4, 1/4): barycentrics (1/2, 1/4, 1/4), exactly.
        assert_eq!(map.get(0, 1).unwrap().bary, [0.5, 0.25, 0.25]);
        assert!(map.get(1, 0).is_none());
    }

    #[test]
    fn split_unit_square_covers_every_texel_once() {
        // The second triangle is wound clockwise: orientation must not matter.
        let tris = [
            [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        ];
        for (w, h) in [(1, 1), (7, 5), (16, 16), (3, 11)] {
            let map = TexelMap::build(w, h, &tris).unwrap();
            assert_eq!(map.stats.covered, (w * h) as usize);
            assert_eq!(map.stats.overlapping, 0);
            assert!(map.mask.iter().all(|&m| m));
            for t in &map.texels {
                assert!((t.coverage_sum - 1.0).abs() < 1e-12, "{w}x{h} {t:?}");
                assert!(t.at_centre);
                assert_bary_valid(t);
                let uv = uv_of(&tris[t.triangle as usize], t.bary);
                let c = centre_of(&map, t);
                assert!(
                    (uv[0] - c[0]).abs() < 1e-12 && (uv[1] - c[1]).abs() < 1e-12,
                    "{w}x{h} {t:?} {uv:?} {c:?}"
                );
            }
        }
    }

    #[test]
    fn jittered_grid_tiles_the_texture() {
        // An 9x7 grid of quads with jittered interior vertices, two triangles each, tiling [0,1]²:
        // every texel's fractions sum to 1, every centre is in the triangle it samples.
        let (gx, gy) = (9usize, 7usize);
        // Interior vertices move by up to 0.15 cell per axis (boundary ones slide along their
        // edge), which keeps every triangle positively oriented.
        let vert = |a: usize, b: usize| -> [f32; 2] {
            let phase = (a * 7 + b * 13) as f64;
            let jx = if a == 0 || a == gx {
                0.0
            } else {
                0.15 * (1.7 * phase).sin()
            };
            let jy = if b == 0 || b == gy {
                0.0
            } else {
                0.15 * (2.3 * phase + 1.0).cos()
            };
            [
                ((a as f64 + jx) / gx as f64) as f32,
                ((b as f64 + jy) / gy as f64) as f32,
            ]
        };
        let mut tris = Vec::new();
        for b in 0..gy {
            for a in 0..gx {
                let (p00, p10, p01, p11) = (
                    vert(a, b),
                    vert(a + 1, b),
                    vert(a, b + 1),
                    vert(a + 1, b + 1),
                );
                tris.push([p00, p10, p11]);
                tris.push([p00, p11, p01]);
            }
        }
        let map = TexelMap::build(37, 23, &tris).unwrap();
        assert_eq!(map.stats.covered, 37 * 23);
        assert_eq!(map.stats.overlapping, 0);
        assert_eq!(map.stats.degenerate_uv, 0);
        for t in &map.texels {
            assert!((t.coverage_sum - 1.0).abs() < 1e-9, "{t:?}");
            assert!(t.at_centre, "{t:?}");
            assert_bary_valid(t);
            let uv = uv_of(&tris[t.triangle as usize], t.bary);
            let c = centre_of(&map, t);
            assert!((uv[0] - c[0]).abs() < 1e-12 && (uv[1] - c[1]).abs() < 1e-12);
        }
        // Deterministic whatever the scheduling.
        assert_eq!(map, TexelMap::build(37, 23, &tris).unwrap());
    }

    #[test]
    fn tiny_triangle_keeps_its_texel() {
        // Texel (1, 2) of a 4x4 covers u, v ∈ [1/4, 1/2]; the triangle is near its bottom-left
        // corner, away from the centre (3/8, 3/8).
        let tri = [[0.26, 0.26], [0.27, 0.26], [0.26, 0.27]];
        let map = TexelMap::build(4, 4, &[tri]).unwrap();
        assert_eq!(map.stats.covered, 1);
        let t = map.texels[0];
        assert_eq!(t.index, 2 * 4 + 1);
        assert!(!t.at_centre);
        // Area 0.01²/2 in UV = 0.0008 texels, computed from the f32 UVs as given.
        let (du, dv) = (
            f64::from(tri[1][0]) - f64::from(tri[0][0]),
            f64::from(tri[2][1]) - f64::from(tri[0][1]),
        );
        assert!(
            (t.coverage - 0.5 * du * dv * 16.0).abs() < 1e-15,
            "{}",
            t.coverage
        );
        assert!((t.coverage - 0.0008).abs() < 1e-8);
        // Entirely inside the texel: the overlap centroid is the triangle's centroid.
        assert_bary_valid(&t);
        for b in t.bary {
            assert!((b - 1.0 / 3.0).abs() < 1e-12, "{:?}", t.bary);
        }
    }

    #[test]
    fn border_texel_samples_the_overlap_centroid() {
        // 1x1 texture; triangle x + y ≤ 0.5 in texel coordinates (y = 1 - v) misses the centre;
        // the overlap is the triangle itself, centroid (1/6, 1/6), inside it.
        let tri = [[0.0, 1.0], [0.5, 1.0], [0.0, 0.5]];
        let map = TexelMap::build(1, 1, &[tri]).unwrap();
        let t = map.texels[0];
        assert!(!t.at_centre);
        assert!((t.coverage - 0.125).abs() < 1e-15);
        let uv = uv_of(&tri, t.bary);
        assert!((uv[0] - 1.0 / 6.0).abs() < 1e-15 && (uv[1] - 5.0 / 6.0).abs() < 1e-15);
        // A triangle reaching beyond the texel: x ≤ 0.25 strip of a big triangle, clipped to
        // [0, 0.25] x [0, 1]: centroid (1/8, 1/2).
        let tri = [[-1.0, 3.0], [0.25, 3.0], [0.25, -3.0]];
        let map = TexelMap::build(1, 1, &[tri]).unwrap();
        let t = map.texels[0];
        assert!(!t.at_centre);
        assert!((t.coverage - 0.25).abs() < 1e-12, "{}", t.coverage);
        assert_bary_valid(&t);
        let uv = uv_of(&tri, t.bary);
        assert!(
            (uv[0] - 0.125).abs() < 1e-12 && (uv[1] - 0.5).abs() < 1e-12,
            "{uv:?}"
        );
        assert_eq!(map.stats.outside_uvs, 1);
    }

    #[test]
    fn centre_triangle_beats_a_bigger_one_that_misses_the_centre() {
        // One texel (1x1) tiled by three triangles reaching outside it, in texel coordinates
        // (x, y) = (u, 1 - v): T0 the band y ≤ 0.45 (0.45 of the texel, misses the centre),
        // T1 the block x ≤ 0.55, y ≥ 0.45 (0.3025, contains it), T2 the rest (0.2475).
        let uv = |x: f32, y: f32| [x, 1.0 - y];
        let tris = [
            [uv(-2.0, 0.45), uv(3.0, 0.45), uv(0.5, -5.0)],
            [uv(-3.0, 0.45), uv(0.55, 0.45), uv(0.55, 4.0)],
            [uv(0.55, 0.45), uv(4.0, 0.45), uv(0.55, 4.0)],
        ];
        let map = TexelMap::build(1, 1, &tris).unwrap();
        let t = map.texels[0];
        assert_eq!(t.triangle, 1);
        assert!(t.at_centre);
        assert!((t.coverage - 0.3025).abs() < 1e-6, "{}", t.coverage);
        assert!((t.coverage_sum - 1.0).abs() < 1e-6);
        assert_eq!(map.stats.overlapping, 0);
        let p = uv_of(&tris[1], t.bary);
        assert!((p[0] - 0.5).abs() < 1e-12 && (p[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn overlapping_charts_are_counted_and_the_bigger_cover_wins() {
        // 4x4, texel coordinates x = 4u, y = 4(1 - v). Chart A (triangle 0) is x ≤ y: covers
        // texel (i, j) fully for i < j, half for i = j. Chart B (triangle 1) is x + y ≥ 4:
        // fully for i + j ≥ 4, half for i + j = 3. They overlap on the 6 texels with i ≤ j and
        // i + j ≥ 3; the 2 texels with i > j and i + j ≤ 2 are uncovered.
        let a = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let b = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let map = TexelMap::build(4, 4, &[a, b]).unwrap();
        assert_eq!(map.stats.overlapping, 6);
        assert_eq!(map.stats.covered, 14);
        assert!(map.get(1, 0).is_none() && map.get(2, 0).is_none());
        let cov_a = |i: u32, j: u32| match i.cmp(&j) {
            std::cmp::Ordering::Less => 1.0,
            std::cmp::Ordering::Equal => 0.5,
            std::cmp::Ordering::Greater => 0.0,
        };
        let cov_b = |i: u32, j: u32| match (i + j).cmp(&3) {
            std::cmp::Ordering::Greater => 1.0,
            std::cmp::Ordering::Equal => 0.5,
            std::cmp::Ordering::Less => 0.0,
        };
        for j in 0..4 {
            for i in 0..4 {
                let (ca, cb) = (cov_a(i, j), cov_b(i, j));
                let Some(t) = map.get(i, j) else {
                    assert_eq!(ca + cb, 0.0);
                    continue;
                };
                assert!(
                    (t.coverage_sum - (ca + cb)).abs() < 1e-12,
                    "({i}, {j}) {t:?}"
                );
                // The bigger cover wins, ties to triangle 0.
                let (want, cov) = if cb > ca { (1, cb) } else { (0, ca) };
                assert_eq!(t.triangle, want, "({i}, {j}) {t:?}");
                assert!((t.coverage - cov).abs() < 1e-12, "({i}, {j}) {t:?}");
                assert!(t.at_centre);
            }
        }
        // (2, 2): A covers half, B all of it: B wins despite its higher index.
        assert_eq!(map.get(2, 2).unwrap().triangle, 1);
    }

    #[test]
    fn degenerate_and_outside_triangles_are_counted() {
        let tris = [
            [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]],  // collinear
            [[0.3, 0.3], [0.3, 0.3], [0.6, 0.2]],  // repeated vertex
            [[2.0, 2.0], [3.0, 2.0], [2.0, 3.0]],  // entirely outside
            [[-0.5, 0.0], [0.5, 0.0], [0.0, 0.5]], // straddles u = 0
        ];
        let map = TexelMap::build(2, 2, &tris).unwrap();
        assert_eq!(
            map.stats,
            TexelStats {
                triangles: 4,
                covered: 1,
                overlapping: 0,
                outside_uvs: 2,
                degenerate_uv: 2,
            }
        );
        // Texel coordinates (-1, 2), (1, 2), (0, 1): the part with x ≥ 0 is half of texel (0, 1).
        let t = map.get(0, 1).unwrap();
        assert_eq!(t.triangle, 3);
        assert!((t.coverage - 0.5).abs() < 1e-15, "{t:?}");
        // Only degenerate triangles: an empty map, not an error.
        let map = TexelMap::build(2, 2, &tris[..2]).unwrap();
        assert_eq!(map.stats.covered, 0);
        assert!(map.texels.is_empty() && map.mask.iter().all(|&m| !m));
    }

    #[test]
    fn bad_input_is_refused() {
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert_eq!(
            TexelMap::build(0, 4, &[tri]),
            Err(TextureError::EmptySize {
                width: 0,
                height: 4
            })
        );
        assert_eq!(
            TexelMap::build(4, MAX_SIDE + 1, &[tri]),
            Err(TextureError::TooLarge {
                width: 4,
                height: MAX_SIDE + 1
            })
        );
        assert_eq!(TexelMap::build(4, 4, &[]), Err(TextureError::NoTriangles));
        let bad = [[0.0, 0.0], [1.0, 0.0], [0.0, f32::NAN]];
        let err = TexelMap::build(4, 4, &[tri, bad, bad]).unwrap_err();
        assert!(matches!(
            err,
            TextureError::NonFiniteUv {
                triangle: 1,
                vertex: 2,
                ..
            }
        ));
        assert!(err.to_string().contains("triangle #1 vertex 2"), "{err}");
        let inf = [[f32::INFINITY, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(matches!(
            TexelMap::build(4, 4, &[inf]),
            Err(TextureError::NonFiniteUv {
                triangle: 0,
                vertex: 0,
                ..
            })
        ));
    }
}
