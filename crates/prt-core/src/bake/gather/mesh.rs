//! Where a bounce ray's hit takes its transfer from: the *gather mesh*, the asset's triangles with
//! some of them refined into a quadtree of sub-triangles whose corners are *hidden gather points*
//! (points the bake traces and solves like any other, but never outputs). Which triangles are
//! refined, and how deep, is decided by [`crate::bake::gather::refine`].
//!
//! # Why
//! A hit on a triangle takes the transfer interpolated from the triangle's corners. On a coarse
//! receiver (a floor of two triangles under a dense object) none of the corners sees the object,
//! so the floor under the object is gathered as if the object were not there, and the object's
//! underside receives that light. Hidden points inside such triangles carry the transfer where it
//! varies; the output stays on the asset's points.
//!
//! # Subdivision
//! Midpoint subdivision in barycentric coordinates `b = (1-u-v, u, v)` of a node with corners
//! `(c0, c1, c2)` and edge midpoints `m01, m12, m20` gives four children, in this order:
//!
//! | child | corners           | region       | child coordinates             |
//! |-------|-------------------|--------------|-------------------------------|
//! | 0     | `(c0, m01, m20)`  | `b0 >= 1/2`  | `(2b0 - 1, 2b1, 2b2)`         |
//! | 1     | `(m01, c1, m12)`  | `b1 >= 1/2`  | `(2b0, 2b1 - 1, 2b2)`         |
//! | 2     | `(m20, m12, c2)`  | `b2 >= 1/2`  | `(2b0, 2b1, 2b2 - 1)`         |
//! | 3     | `(m12, m20, m01)` | otherwise    | `(1 - 2b0, 1 - 2b1, 1 - 2b2)` |
//!
//! Each row maps its region onto the unit triangle affinely, so interpolation on a leaf is the
//! barycentric interpolation of its three corners at the hit.

use crate::bake::gather::bary::bary;

/// No node: the triangle is not refined / the node is a leaf.
pub(crate) const NONE: u32 = u32::MAX;

/// One node of a refined triangle's quadtree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Node {
    /// Its corner points (bake points or hidden points), in the order of the table above.
    pub corners: [u32; 3],
    /// The first of its four consecutive children, or [`NONE`] for a leaf.
    pub children: u32,
}

/// A hidden gather point: a point inside a refined triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HiddenPoint {
    /// The triangle it lies in and its barycentric coordinates there.
    pub triangle: u32,
    pub bary: [f64; 3],
    /// Its (offset) ray origin.
    pub origin: glam::Vec3,
    /// The shading normal interpolated from the triangle's corner points.
    pub normal: glam::DVec3,
    /// The albedo interpolated from the triangle's corner points.
    pub albedo: [f64; 3],
}

/// The gather mesh (see the module docs). Empty when nothing is refined.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct GatherMesh {
    /// Root node of every triangle ([`NONE`]: not refined); empty when nothing is refined.
    pub root: Vec<u32>,
    pub nodes: Vec<Node>,
    /// Hidden points; hidden point `k` is solve point `points + k`.
    pub hidden: Vec<HiddenPoint>,
}

/// The child of a node holding barycentric `b`, and `b` in the child's coordinates (clamped and
/// renormalised against rounding).
#[inline]
pub(crate) fn child_of(b: [f64; 3]) -> (usize, [f64; 3]) {
    let (k, c) = if b[0] >= 0.5 {
        (0, [2.0 * b[0] - 1.0, 2.0 * b[1], 2.0 * b[2]])
    } else if b[1] >= 0.5 {
        (1, [2.0 * b[0], 2.0 * b[1] - 1.0, 2.0 * b[2]])
    } else if b[2] >= 0.5 {
        (2, [2.0 * b[0], 2.0 * b[1], 2.0 * b[2] - 1.0])
    } else {
        (3, [1.0 - 2.0 * b[0], 1.0 - 2.0 * b[1], 1.0 - 2.0 * b[2]])
    };
    let c = c.map(|x| x.max(0.0));
    let s = c[0] + c[1] + c[2];
    (
        k,
        if s > 0.0 {
            c.map(|x| x / s)
        } else {
            [1.0 / 3.0; 3]
        },
    )
}

/// Corners of the four children of a node with corners `c` and midpoints `m = [m01, m12, m20]`.
#[inline]
pub(crate) fn children_corners(c: [u32; 3], m: [u32; 3]) -> [[u32; 3]; 4] {
    let [m01, m12, m20] = m;
    [
        [c[0], m01, m20],
        [m01, c[1], m12],
        [m20, m12, c[2]],
        [m12, m20, m01],
    ]
}

impl GatherMesh {
    /// The points a hit on triangle `tri` at `(u, v)` interpolates, and their weights: the
    /// triangle's corner points (`corner_points[tri]`) unless it is refined, else the corners of
    /// the leaf holding the hit.
    #[inline]
    pub fn locate(
        &self,
        corner_points: &[[u32; 3]],
        tri: u32,
        u: f32,
        v: f32,
    ) -> ([u32; 3], [f64; 3]) {
        let b = bary(u, v);
        let root = self.root_of(tri);
        if root == NONE {
            return (corner_points[tri as usize], b);
        }
        self.descend(root, b)
    }

    /// The quadtree root of triangle `tri`, [`NONE`] if it is not refined.
    #[inline]
    pub fn root_of(&self, tri: u32) -> u32 {
        self.root.get(tri as usize).copied().unwrap_or(NONE)
    }

    /// The leaf of the quadtree under node `root` holding barycentrics `b`: its corners and
    /// the weights of `b` on them.
    #[inline]
    pub fn descend(&self, root: u32, b: [f64; 3]) -> ([u32; 3], [f64; 3]) {
        let (mut node, mut b) = (self.nodes[root as usize], b);
        while node.children != NONE {
            let (k, c) = child_of(b);
            node = self.nodes[node.children as usize + k];
            b = c;
        }
        (node.corners, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The original-triangle barycentrics of a child's corners, from the table.
    fn child_corner_bary(k: usize) -> [[f64; 3]; 3] {
        let c = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mid = |a: [f64; 3], b: [f64; 3]| {
            [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ]
        };
        let (m01, m12, m20) = (mid(c[0], c[1]), mid(c[1], c[2]), mid(c[2], c[0]));
        [
            [c[0], m01, m20],
            [m01, c[1], m12],
            [m20, m12, c[2]],
            [m12, m20, m01],
        ][k]
    }

    #[test]
    fn child_coordinates_reproduce_the_point() {
        // For any b, the child's corners weighted by the child coordinates give b back (the map
        // is affine and exact up to rounding): 1e-12.
        let mut s = 0x1234_5678u64;
        for _ in 0..10_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = (s >> 11) as f64 / (1u64 << 53) as f64;
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            let b = [1.0 - u - v, u, v];
            let (k, c) = child_of(b);
            let cb = child_corner_bary(k);
            for j in 0..3 {
                let x: f64 = (0..3).map(|i| c[i] * cb[i][j]).sum();
                assert!((x - b[j]).abs() < 1e-12, "{b:?} -> child {k} {c:?}");
            }
        }
    }

    #[test]
    fn locate_descends_to_the_leaf_and_interpolates_linear_data_exactly() {
        // Triangle 0 refined twice in its middle child; a linear function of position sampled at
        // every node corner is reproduced at any hit (interpolation of a linear function on a
        // sub-triangle is exact): 1e-6 (f32 (u, v)).
        let corner_points = [[0u32, 1, 2], [0, 2, 3]];
        // Points 0..3 real, 4..6 midpoints of triangle 0, 7..9 midpoints of its middle child.
        let mut nodes = vec![Node {
            corners: [0, 1, 2],
            children: 1,
        }];
        let root_children = children_corners([0, 1, 2], [4, 5, 6]);
        for (k, c) in root_children.iter().enumerate() {
            nodes.push(Node {
                corners: *c,
                children: if k == 3 { 5 } else { NONE },
            });
        }
        for c in children_corners(root_children[3], [7, 8, 9]) {
            nodes.push(Node {
                corners: c,
                children: NONE,
            });
        }
        let g = GatherMesh {
            root: vec![0, NONE],
            nodes,
            hidden: Vec::new(),
        };
        // Original-triangle barycentrics of every point of triangle 0.
        let m = |a: [f64; 3], b: [f64; 3]| {
            [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ]
        };
        let mut pb = vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [9.0; 3]];
        pb.extend([m(pb[0], pb[1]), m(pb[1], pb[2]), m(pb[2], pb[0])]);
        let [c0, c1, c2] = root_children[3].map(|p| pb[p as usize]);
        pb.extend([m(c0, c1), m(c1, c2), m(c2, c0)]);
        let f = |b: [f64; 3]| 0.3 * b[0] - 1.7 * b[1] + 2.9 * b[2];
        for i in 0..=40 {
            for j in 0..=(40 - i) {
                let (u, v) = (i as f32 / 40.0, j as f32 / 40.0);
                let (pts, w) = g.locate(&corner_points, 0, u, v);
                let got: f64 = (0..3).map(|k| w[k] * f(pb[pts[k] as usize])).sum();
                let b = bary(u, v);
                assert!((got - f(b)).abs() < 1e-6, "({u}, {v}): {got} vs {}", f(b));
            }
        }
        // An unrefined triangle interpolates its own corners.
        assert_eq!(
            g.locate(&corner_points, 1, 0.25, 0.5),
            ([0, 2, 3], bary(0.25, 0.5))
        );
    }
}
