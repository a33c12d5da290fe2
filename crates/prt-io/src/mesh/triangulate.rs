//! The one polygon triangulator of every mesh format (USD, OBJ, OFF, PLY).
//!
//! A polygon of `k` vertices, possibly non-planar, becomes `k - 2` triangles (fewer only for a
//! degenerate remainder), each corner remembering the original face-vertex it came from:
//! - Plane: the polygon's Newell normal `n = sum_j (p_j - p_{j+1}) x (p_j + p_{j+1}) / 2`
//!   (components `(y_j - y_{j+1})(z_j + z_{j+1})` etc.; M. Newell, see Sutherland, Sproull and
//!   Schumacker, "A characterization of ten hidden-surface algorithms", 1974), robust for
//!   non-planar and nearly collinear polygons. Its length is twice the polygon's area when planar.
//! - Convex polygons (every corner turns the same way about `n`) and polygons with a zero Newell
//!   normal are fanned from their first vertex, which is what every reader did before and what
//!   tobj, OpenUSD and most tools do for convex faces (so convex outputs stay bit-identical).
//! - Concave polygons are ear clipped (Meisters, "Polygons have ears", 1975): repeatedly cut a
//!   convex corner `(a, b, c)` whose triangle contains no other vertex of the remaining ring,
//!   tested with the signs of `(b - a) x (x - a) . n` etc. O(k^3) worst case per face: n-gons in
//!   assets are small. Whatever cannot be clipped (a degenerate remainder) is fanned.
//!
//! Triangles wind like the polygon (counter-clockwise about `n`) unless `flip` asks for the reverse
//! (left-handed or mirrored USD prims). Faces with fewer than 3 vertices give no triangle and are
//! counted.

use glam::DVec3;

/// Triangulates polygons: a fan when convex, ear clipping otherwise. Returns the triangles, the
/// original face-vertex of each triangle corner, and the number of skipped (< 3 vertex) faces.
/// `flip` reverses the winding (left-handed or mirrored prims).
pub fn triangulate(
    positions: &[[f32; 3]],
    counts: &[u32],
    fvi: &[u32],
    flip: bool,
) -> (Vec<[u32; 3]>, Vec<[u32; 3]>, usize) {
    let mut tris = Vec::with_capacity(fvi.len());
    let mut corners = Vec::with_capacity(fvi.len());
    let mut skipped = 0;
    let mut o = 0usize;
    let mut emit = |c: [usize; 3]| {
        let c = if flip { [c[0], c[2], c[1]] } else { c };
        tris.push(c.map(|k| fvi[k]));
        corners.push(c.map(|k| k as u32));
    };
    for &k in counts {
        let k = k as usize;
        let face: Vec<usize> = (o..o + k).collect();
        o += k;
        if k < 3 {
            skipped += 1;
            continue;
        }
        if k == 3 {
            emit([face[0], face[1], face[2]]);
            continue;
        }
        let p = |c: usize| DVec3::from(positions[fvi[c] as usize].map(|x| x as f64));
        // Newell normal: robust plane normal of a (possibly non-planar) polygon.
        let mut nrm = DVec3::ZERO;
        for j in 0..k {
            let (a, b) = (p(face[j]), p(face[(j + 1) % k]));
            nrm += DVec3::new(
                (a.y - b.y) * (a.z + b.z),
                (a.z - b.z) * (a.x + b.x),
                (a.x - b.x) * (a.y + b.y),
            );
        }
        let convex = (0..k).all(|j| {
            let (a, b, c) = (p(face[j]), p(face[(j + 1) % k]), p(face[(j + 2) % k]));
            (b - a).cross(c - b).dot(nrm) >= 0.0
        });
        if convex || nrm.length_squared() == 0.0 {
            for j in 1..k - 1 {
                emit([face[0], face[j], face[j + 1]]);
            }
            continue;
        }
        // Ear clipping in the polygon's plane (O(k^2) per face: n-gons in assets are small).
        let mut ring = face.clone();
        let mut guard = 0;
        while ring.len() > 3 && guard < 4 * k * k {
            guard += 1;
            let m = ring.len();
            let mut clipped = false;
            for j in 0..m {
                let (ia, ib, ic) = (ring[(j + m - 1) % m], ring[j], ring[(j + 1) % m]);
                let (a, b, c) = (p(ia), p(ib), p(ic));
                if (b - a).cross(c - b).dot(nrm) <= 0.0 {
                    continue; // reflex or degenerate corner
                }
                let inside = ring.iter().any(|&q| {
                    if q == ia || q == ib || q == ic {
                        return false;
                    }
                    let x = p(q);
                    let s1 = (b - a).cross(x - a).dot(nrm);
                    let s2 = (c - b).cross(x - b).dot(nrm);
                    let s3 = (a - c).cross(x - c).dot(nrm);
                    s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0
                });
                if inside {
                    continue;
                }
                emit([ia, ib, ic]);
                ring.remove(j);
                clipped = true;
                break;
            }
            if !clipped {
                break;
            }
        }
        // Whatever is left (3 vertices, or a degenerate remainder) as a fan.
        for j in 1..ring.len().saturating_sub(1) {
            emit([ring[0], ring[j], ring[j + 1]]);
        }
    }
    (tris, corners, skipped)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An L-shaped hexagon in the z = 0 plane, counter-clockwise, reflex at vertex 3: the fan from
    /// vertex 0 would cover the notch. Area 3.
    pub(crate) const L_SHAPE: [[f32; 3]; 6] = [
        [0., 0., 0.],
        [2., 0., 0.],
        [2., 1., 0.],
        [1., 1., 0.],
        [1., 2., 0.],
        [0., 2., 0.],
    ];

    /// An arrow pointing +x, counter-clockwise, reflex at vertices 1 and 5 where the shaft meets
    /// the head; vertex 0 is on the shaft's tail, so its fan would leave the polygon. Area 8.
    pub(crate) const ARROW: [[f32; 3]; 7] = [
        [0., 1., 0.],
        [2., 1., 0.],
        [2., 0., 0.],
        [4., 2., 0.],
        [2., 4., 0.],
        [2., 3., 0.],
        [0., 3., 0.],
    ];

    /// Even-odd point-in-polygon test in the xy plane.
    fn inside(poly: &[[f32; 3]], x: f64, y: f64) -> bool {
        let mut c = false;
        for j in 0..poly.len() {
            let (a, b) = (poly[j], poly[(j + 1) % poly.len()]);
            let (ax, ay, bx, by) = (a[0] as f64, a[1] as f64, b[0] as f64, b[1] as f64);
            if (ay > y) != (by > y) && x < ax + (y - ay) * (bx - ax) / (by - ay) {
                c = !c;
            }
        }
        c
    }

    /// Asserts that `tris` (indices into `positions`) tile the planar polygon `poly` exactly: every
    /// triangle is counter-clockwise, their areas sum to the polygon's (shoelace formula), and every
    /// point of a fine grid inside the polygon lies in exactly one triangle, every point outside in
    /// none (so no triangle leaves the polygon and none overlap).
    pub(crate) fn assert_tiles(poly: &[[f32; 3]], positions: &[[f32; 3]], tris: &[[u32; 3]]) {
        assert_eq!(tris.len(), poly.len() - 2, "{tris:?}");
        let p = |i: u32| DVec3::from(positions[i as usize].map(f64::from));
        let mut area = 0.0;
        for t in tris {
            let z = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).z;
            assert!(z > 0.0, "{t:?} is clockwise or degenerate");
            area += z / 2.0;
        }
        let shoelace: f64 = (0..poly.len())
            .map(|j| {
                let (a, b) = (poly[j], poly[(j + 1) % poly.len()]);
                (a[0] as f64 * b[1] as f64 - b[0] as f64 * a[1] as f64) / 2.0
            })
            .sum();
        assert!((area - shoelace).abs() < 1e-12, "{area} vs {shoelace}");
        let in_tri = |t: &[u32; 3], x: f64, y: f64| {
            let q = DVec3::new(x, y, 0.0);
            (0..3).all(|k| {
                let (a, b) = (p(t[k]), p(t[(k + 1) % 3]));
                (b - a).cross(q - a).z > 0.0
            })
        };
        // Grid offsets keep samples off every edge (vertices are at integer coordinates).
        for i in 0..64 {
            for j in 0..64 {
                let (x, y) = (
                    -0.5 + (i as f64 + 0.37) / 12.0,
                    -0.5 + (j as f64 + 0.61) / 12.0,
                );
                let n = tris.iter().filter(|t| in_tri(t, x, y)).count();
                let want = usize::from(inside(poly, x, y));
                assert_eq!(n, want, "({x}, {y}) is in {n} triangles, expected {want}");
            }
        }
    }

    #[test]
    fn concave_polygons_tile_exactly() {
        for poly in [&L_SHAPE[..], &ARROW[..]] {
            let fvi: Vec<u32> = (0..poly.len() as u32).collect();
            let (t, c, s) = triangulate(poly, &[poly.len() as u32], &fvi, false);
            assert_eq!(s, 0);
            assert_eq!(c, t, "corner k of a single face is face-vertex k");
            assert_tiles(poly, poly, &t);
            // Flipped: the same triangles, reversed.
            let (f, _, _) = triangulate(poly, &[poly.len() as u32], &fvi, true);
            assert_eq!(f, t.iter().map(|t| [t[0], t[2], t[1]]).collect::<Vec<_>>());
        }
    }

    #[test]
    fn fan_for_convex_ear_clipping_for_concave() {
        // A convex quad: 2 triangles, each corner maps to its original face-vertex.
        let pos = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];
        let (t, c, s) = triangulate(&pos, &[4], &[0, 1, 2, 3], false);
        assert_eq!(
            (t, c, s),
            (vec![[0, 1, 2], [0, 2, 3]], vec![[0, 1, 2], [0, 2, 3]], 0)
        );
        // The L-shaped hexagon: every triangle must be counter-clockwise (+z) and the areas
        // must sum to the polygon's, 3.
        let pos = L_SHAPE;
        let (t, _, _) = triangulate(&pos, &[6], &[0, 1, 2, 3, 4, 5], false);
        assert_eq!(t.len(), 4);
        let mut area = 0.0;
        for tri in &t {
            let [a, b, c] = tri.map(|i| DVec3::from(pos[i as usize].map(|x| x as f64)));
            let z = (b - a).cross(c - a).z;
            assert!(z > 0.0, "{tri:?} is clockwise");
            area += z / 2.0;
        }
        assert!((area - 3.0).abs() < 1e-12, "{area}");
        // Faces with < 3 vertices are skipped and counted.
        let (t, _, s) = triangulate(&pos, &[2, 3], &[0, 1, 0, 1, 2], false);
        assert_eq!((t.len(), s), (1, 1));
    }
}
