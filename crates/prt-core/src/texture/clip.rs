//! Sutherland–Hodgman clipping of a triangle against the unit square `[0, 1]²` (a texel in its
//! own local texel coordinates), with the area and centroid of the clipped convex polygon by the
//! shoelace formulas:
//! `A = ½ Σ c_k`, `C = Σ (p_k + p_{k+1}) c_k / (6A)`, `c_k = x_k y_{k+1} - x_{k+1} y_k`.
//!
//! Sutherland & Hodgman, "Reentrant polygon clipping", CACM 17(1), 1974: the polygon is clipped
//! against one half-plane at a time; points on a boundary count as inside.

/// Vertex capacity of a clipped polygon. Clipping an `n`-gon against one half-plane yields at
/// most `n + r` vertices, `r ≤ n/2` the number of runs of outside vertices (each run is replaced
/// by two crossings), even when rounding makes the polygon slightly non-convex: a triangle
/// clipped by four half-planes has at most 3 → 4 → 6 → 9 → 13 vertices.
const MAX_VERTS: usize = 16;

/// A polygon of at most [`MAX_VERTS`] vertices, kept on the stack (the clip runs per texel).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Polygon {
    pts: [[f64; 2]; MAX_VERTS],
    len: usize,
}

impl Polygon {
    fn empty() -> Self {
        Polygon {
            pts: [[0.0; 2]; MAX_VERTS],
            len: 0,
        }
    }

    fn push(&mut self, p: [f64; 2]) {
        // The bound in MAX_VERTS's doc makes overflow impossible; dropping a vertex would only
        // shrink the area, never panic.
        debug_assert!(self.len < MAX_VERTS);
        if self.len < MAX_VERTS {
            self.pts[self.len] = p;
            self.len += 1;
        }
    }

    /// The vertices, in order.
    pub(crate) fn points(&self) -> &[[f64; 2]] {
        &self.pts[..self.len]
    }

    /// Twice the signed area and the centroid numerators, relative to the first vertex (which
    /// keeps the cross products small and well conditioned).
    fn moments(&self) -> (f64, [f64; 2]) {
        let p = self.points();
        if p.len() < 3 {
            return (0.0, [0.0; 2]);
        }
        let o = p[0];
        let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for k in 1..p.len() - 1 {
            let (x0, y0) = (p[k][0] - o[0], p[k][1] - o[1]);
            let (x1, y1) = (p[k + 1][0] - o[0], p[k + 1][1] - o[1]);
            let c = x0 * y1 - x1 * y0;
            a2 += c;
            cx += (x0 + x1) * c;
            cy += (y0 + y1) * c;
        }
        (a2, [cx, cy])
    }

    /// Unsigned area.
    pub(crate) fn area(&self) -> f64 {
        (0.5 * self.moments().0).abs()
    }

    /// Centroid of the polygon's area; the vertex mean if the area is zero.
    pub(crate) fn centroid(&self) -> [f64; 2] {
        let p = self.points();
        if p.is_empty() {
            return [f64::NAN; 2];
        }
        let (a2, [cx, cy]) = self.moments();
        if a2 != 0.0 {
            // Fan from p[0]: each triangle's centroid is (p0 + pk + pk+1)/3, weight c/2, so
            // relative to p0 the centroid is Σ (qk + qk+1) c / (3 Σ c).
            [p[0][0] + cx / (3.0 * a2), p[0][1] + cy / (3.0 * a2)]
        } else {
            let n = p.len() as f64;
            let s = p.iter().fold([0.0; 2], |s, q| [s[0] + q[0], s[1] + q[1]]);
            [s[0] / n, s[1] / n]
        }
    }
}

/// Clips `poly` to the half-plane `p[axis] ≥ bound` (`keep_above`) or `p[axis] ≤ bound`.
fn clip_half_plane(poly: &Polygon, axis: usize, bound: f64, keep_above: bool) -> Polygon {
    let inside = |p: &[f64; 2]| {
        if keep_above {
            p[axis] >= bound
        } else {
            p[axis] <= bound
        }
    };
    let other = 1 - axis;
    let mut out = Polygon::empty();
    let pts = poly.points();
    let Some(&last) = pts.last() else {
        return out;
    };
    let mut prev = last;
    for &cur in pts {
        let (pin, cin) = (inside(&prev), inside(&cur));
        if pin != cin {
            // One endpoint is strictly outside, so the edge is not parallel to the boundary.
            let t = (bound - prev[axis]) / (cur[axis] - prev[axis]);
            let mut x = [0.0; 2];
            x[axis] = bound;
            x[other] = prev[other] + t * (cur[other] - prev[other]);
            out.push(x);
        }
        if cin {
            out.push(cur);
        }
        prev = cur;
    }
    out
}

/// The part of triangle `tri` inside the unit square `[0, 1]²`.
pub(crate) fn clip_triangle_to_unit_square(tri: &[[f64; 2]; 3]) -> Polygon {
    let mut poly = Polygon::empty();
    for &p in tri {
        poly.push(p);
    }
    for (axis, bound, keep_above) in [
        (0, 0.0, true),
        (0, 1.0, false),
        (1, 0.0, true),
        (1, 1.0, false),
    ] {
        poly = clip_half_plane(&poly, axis, bound, keep_above);
        if poly.len == 0 {
            break;
        }
    }
    poly
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_inside_is_unchanged() {
        let tri = [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75]];
        let p = clip_triangle_to_unit_square(&tri);
        assert_eq!(p.points().len(), 3);
        assert!((p.area() - 0.125).abs() < 1e-15);
        let c = p.centroid();
        assert!((c[0] - 1.25 / 3.0).abs() < 1e-15 && (c[1] - 1.25 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn big_triangle_clips_to_the_square() {
        // Contains the whole square (either orientation).
        for tri in [
            [[-1.0, -1.0], [4.0, -1.0], [-1.0, 4.0]],
            [[-1.0, -1.0], [-1.0, 4.0], [4.0, -1.0]],
        ] {
            let p = clip_triangle_to_unit_square(&tri);
            assert!((p.area() - 1.0).abs() < 1e-15, "{}", p.area());
            let c = p.centroid();
            assert!((c[0] - 0.5).abs() < 1e-15 && (c[1] - 0.5).abs() < 1e-15);
        }
    }

    #[test]
    fn diagonal_half_and_corner_cut() {
        // Lower-left half of the square: area 1/2, centroid (1/3, 1/3).
        let p = clip_triangle_to_unit_square(&[[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]);
        assert!((p.area() - 1.0).abs() < 1e-15); // x + y ≤ 2 contains the whole square
        let p = clip_triangle_to_unit_square(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
        assert!((p.area() - 0.5).abs() < 1e-15);
        let c = p.centroid();
        assert!((c[0] - 1.0 / 3.0).abs() < 1e-15 && (c[1] - 1.0 / 3.0).abs() < 1e-15);
        // x + y ≤ 1.5 cut from a bigger triangle: square minus the corner triangle of legs 1/2,
        // area 1 - 1/8 (a pentagon).
        let p = clip_triangle_to_unit_square(&[[-1.0, -1.0], [2.5, -1.0], [-1.0, 2.5]]);
        assert_eq!(p.points().len(), 5);
        assert!((p.area() - 0.875).abs() < 1e-15);
    }

    #[test]
    fn outside_or_touching_covers_nothing() {
        let p = clip_triangle_to_unit_square(&[[2.0, 0.0], [3.0, 0.0], [2.0, 1.0]]);
        assert_eq!(p.points().len(), 0);
        assert_eq!(p.area(), 0.0);
        // Touches the edge x = 1 only.
        let p = clip_triangle_to_unit_square(&[[1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]);
        assert_eq!(p.area(), 0.0);
    }
}
