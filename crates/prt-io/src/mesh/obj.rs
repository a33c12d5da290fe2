//! Wavefront OBJ reading through `tobj`: negative (relative) indices, groups and objects (all
//! merged into one mesh), n-gons, per-corner normals (`f v//vn`). Material libraries are not read:
//! the bake takes its albedo from the command line.
//!
//! tobj's own triangulation (`LoadOptions::triangulate`) is a fan from each polygon's first vertex,
//! which covers a concave polygon wrongly (its docs: "only polygons that are trivially convertible
//! to triangle fans are supported"). The polygons are therefore loaded as they are
//! (`face_arities`) and go through the one triangulator of every format, [`super::triangulate`].
//! Point and line elements (`p`, `l`, or faces of 1 or 2 vertices) become the zero-area triangles
//! `a a a` and `a b b`, as tobj's triangulation made them (the tracer drops and counts them).

use super::MeshData;

/// Parses Wavefront OBJ text (module docs).
pub fn parse_obj(bytes: &[u8]) -> Result<MeshData, String> {
    let opts = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ..Default::default()
    };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| format!("cannot parse OBJ: {e}"))?;
    let mut positions = Vec::new();
    let (mut counts, mut fvi) = (Vec::new(), Vec::new());
    let mut corner_normals = Vec::new();
    let mut all_have_normals = true;
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u64;
        for p in m.positions.chunks_exact(3) {
            positions.push([p[0], p[1], p[2]]);
        }
        let has_n = !m.normal_indices.is_empty() && m.normal_indices.len() == m.indices.len();
        all_have_normals &= has_n;
        // `face_arities` is empty when every face is a triangle.
        let arities: Vec<usize> = if m.face_arities.is_empty() {
            vec![3; m.indices.len() / 3]
        } else {
            m.face_arities.iter().map(|&k| k as usize).collect()
        };
        let mut o = 0usize;
        for (f, &k) in arities.iter().enumerate() {
            if k == 0 || o + k > m.indices.len() {
                return Err(format!(
                    "face {f} has {k} vertices past the {} indices",
                    m.indices.len()
                ));
            }
            // Points and lines: repeat the last vertex up to 3 corners (module docs).
            let pick: Vec<usize> = (0..k.max(3)).map(|c| o + c.min(k - 1)).collect();
            for &c in &pick {
                let i = base + m.indices[c] as u64;
                if i > u32::MAX as u64 {
                    return Err("more than 2^32 vertices".to_string());
                }
                fvi.push(i as u32);
                if has_n {
                    let ni = m.normal_indices[c] as usize;
                    let n = m.normals.get(3 * ni..3 * ni + 3).ok_or_else(|| {
                        format!("face {f} uses normal {ni}, which does not exist")
                    })?;
                    corner_normals.push([n[0], n[1], n[2]]);
                }
            }
            counts.push(pick.len() as u32);
            o += k;
        }
    }
    let normals = (all_have_normals && !corner_normals.is_empty()).then_some(&corner_normals[..]);
    MeshData::from_polygons(positions, &counts, &fvi, normals)
}

#[cfg(test)]
mod tests {
    use super::super::triangulate::tests::{assert_tiles, ARROW, L_SHAPE};
    use super::*;

    #[test]
    fn concave_faces_are_ear_clipped_and_normals_follow_their_corners() {
        for poly in [&L_SHAPE[..], &ARROW[..]] {
            let mut text = String::new();
            for p in poly {
                text += &format!("v {} {} {}\n", p[0], p[1], p[2]);
            }
            text += "vn 0 0 1\nvn 0 0.6 0.8\nf";
            for i in 1..=poly.len() {
                // Corner 2 carries the second normal: it must stay with vertex 2.
                text += &format!(" {i}//{}", if i == 2 { 2 } else { 1 });
            }
            let m = parse_obj((text + "\n").as_bytes()).unwrap();
            assert_tiles(poly, &m.positions, &m.indices);
            let n = m.corner_normals.unwrap();
            for (t, tri) in m.indices.iter().enumerate() {
                for k in 0..3 {
                    let want = if tri[k] == 1 {
                        [0.0, 0.6, 0.8]
                    } else {
                        [0.0, 0.0, 1.0]
                    };
                    assert_eq!(n[3 * t + k], want, "triangle {t} corner {k}");
                }
            }
        }
    }

    #[test]
    fn convex_quads_points_and_lines_keep_tobj_triangles() {
        // A quad fans from its first vertex (as tobj did); a line and a point become zero-area
        // triangles `a b b` and `a a a`.
        let m = parse_obj(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nl 1 2\nf 3\n").unwrap();
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3], [0, 1, 1], [2, 2, 2]]);
        assert!(m.corner_normals.is_none());
    }
}
