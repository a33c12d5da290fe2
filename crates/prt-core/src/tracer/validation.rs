//! Triangle validation shared by every tracer backend: which input triangles a build keeps, and
//! the geometric normal of a kept triangle.
//!
//! # Degeneracy criterion
//! A triangle with a non-finite vertex or an out-of-range index is *invalid*. A valid triangle is
//! *degenerate* (zero area) when
//!
//! ```text
//! |e1 x e2| <= EPS_F32 * L_max^2        (e1 = p1 - p0, e2 = p2 - p0, L_max the longest edge)
//! ```
//!
//! evaluated in f64 from the f32 positions (edge differences of f32 values are exact in f64 except
//! for wildly different exponents, and the f64 cross product then has relative error ~1e-16, far
//! below the threshold). `|e1 x e2| = L_max h` with `h` the height over the longest edge, so the
//! test reads `h <= EPS_F32 L_max`: the third vertex lies within one f32 rounding unit (relative
//! to the triangle's own size) of the line through the other two. Such a triangle has no plane at
//! f32 precision: its f32 intersection determinant is rounding noise (spurious hits at arbitrary
//! `t`) and its normal is meaningless, so it is dropped. Repeated vertices give `|e1 x e2| = 0`
//! and are caught by the same test (`<=`, so a triangle collapsed to a point is degenerate too).
//! The criterion is scale-invariant: a valid mesh shrunk or grown by any factor keeps the same
//! triangles.

use glam::{DVec3, Vec3};

use super::{BuildReport, Triangles};

/// f32 machine epsilon (2^-23): the relative height below which a triangle is degenerate.
pub const DEGENERATE_REL_HEIGHT: f64 = f32::EPSILON as f64;

/// What validation makes of one input triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TriangleStatus {
    /// Kept: finite vertices, in-range indices, non-zero area.
    Valid,
    /// Dropped: zero area by the criterion in the module docs (including repeated vertices).
    Degenerate,
    /// Dropped: an index out of range or a non-finite vertex.
    Invalid,
}

/// The three vertices of triangle `i` if its indices are in range (vertices may be non-finite).
#[inline]
pub fn triangle_vertices(tris: &Triangles, i: usize) -> Option<[Vec3; 3]> {
    let idx = tris.indices.get(i)?;
    let mut p = [Vec3::ZERO; 3];
    for (k, &j) in idx.iter().enumerate() {
        p[k] = Vec3::from_array(*tris.positions.get(j as usize)?);
    }
    Some(p)
}

/// `e1 x e2` and the longest edge squared, in f64.
#[inline]
fn cross_and_longest_sq(p: &[Vec3; 3]) -> (DVec3, f64) {
    let q = p.map(|v| v.as_dvec3());
    let e1 = q[1] - q[0];
    let e2 = q[2] - q[0];
    let e3 = q[2] - q[1];
    let l2 = e1
        .length_squared()
        .max(e2.length_squared())
        .max(e3.length_squared());
    (e1.cross(e2), l2)
}

/// True if the triangle has zero area by the criterion in the module docs. Non-finite input
/// counts as degenerate (validation reports it as invalid before asking).
pub fn is_degenerate(p: &[Vec3; 3]) -> bool {
    let (n, l2) = cross_and_longest_sq(p);
    let (area2, bound) = (n.length(), DEGENERATE_REL_HEIGHT * l2);
    // NaN compares false: degenerate.
    area2.is_nan() || area2 <= bound
}

/// Classifies input triangle `i` (see [`TriangleStatus`]). Every backend drops what is not
/// [`TriangleStatus::Valid`], so all of them see the same triangles.
pub fn classify_triangle(tris: &Triangles, i: usize) -> TriangleStatus {
    match triangle_vertices(tris, i) {
        None => TriangleStatus::Invalid,
        Some(p) if !p.iter().all(|v| v.is_finite()) => TriangleStatus::Invalid,
        Some(p) if is_degenerate(&p) => TriangleStatus::Degenerate,
        Some(_) => TriangleStatus::Valid,
    }
}

/// Validates all input triangles: the ids of the valid ones (ascending) and the build report.
pub fn validate_triangles(tris: &Triangles) -> (Vec<u32>, BuildReport) {
    let mut report = BuildReport::default();
    let mut valid = Vec::with_capacity(tris.indices.len());
    for i in 0..tris.indices.len() {
        match classify_triangle(tris, i) {
            TriangleStatus::Valid => valid.push(i as u32),
            TriangleStatus::Degenerate => report.dropped_degenerate += 1,
            TriangleStatus::Invalid => report.dropped_invalid += 1,
        }
    }
    report.triangles = valid.len();
    (valid, report)
}

/// Unit geometric normal `normalize((p1 - p0) x (p2 - p0))` (counter-clockwise front), computed
/// in f64 and rounded; `None` for a degenerate or non-finite triangle.
pub fn geometric_normal(p: &[Vec3; 3]) -> Option<Vec3> {
    if !p.iter().all(|v| v.is_finite()) || is_degenerate(p) {
        return None;
    }
    let (n, _) = cross_and_longest_sq(p);
    Some((n / n.length()).as_vec3())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degeneracy_criterion() {
        let p0 = Vec3::ZERO;
        let p1 = Vec3::new(1.0, 0.0, 0.0);
        // Height 1e-6 of a unit edge: above 2^-23 ~ 1.19e-7, kept.
        assert!(!is_degenerate(&[p0, p1, Vec3::new(0.5, 1e-6, 0.0)]));
        // Height 1e-8: below, dropped.
        assert!(is_degenerate(&[p0, p1, Vec3::new(0.5, 1e-8, 0.0)]));
        // Repeated vertex, collinear, a point.
        assert!(is_degenerate(&[p0, p1, p1]));
        assert!(is_degenerate(&[p0, p1, Vec3::new(7.0, 0.0, 0.0)]));
        assert!(is_degenerate(&[p1, p1, p1]));
        // Scale invariance: a tiny but well-shaped triangle is kept.
        let s = 1e-20;
        assert!(!is_degenerate(&[p0, p1 * s, Vec3::new(0.0, 1.0, 0.0) * s]));
        assert!(is_degenerate(&[Vec3::NAN, p1, p1]));
    }

    #[test]
    fn classify_and_report() {
        let positions = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [f32::NAN, 0.0, 0.0],
        ];
        let indices = [[0, 1, 2], [0, 1, 1], [0, 1, 3], [0, 1, 4], [2, 1, 0]];
        let tris = Triangles {
            positions: &positions,
            indices: &indices,
        };
        let (valid, report) = validate_triangles(&tris);
        assert_eq!(valid, vec![0, 4]);
        assert_eq!(
            report,
            BuildReport {
                triangles: 2,
                dropped_degenerate: 1,
                dropped_invalid: 2
            }
        );
    }
}
