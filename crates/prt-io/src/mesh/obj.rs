//! Wavefront OBJ reading through `tobj`: negative (relative) indices, groups and objects (all
//! merged into one mesh), n-gons, per-corner normals (`f v//vn`) and texture coordinates
//! (`f v/vt`, the `u v` of each `vt`; a `w` is ignored). Material libraries are not read: the bake
//! takes its albedo from the command line.
//!
//! Normals and UVs are kept only when every object of the file has them (else dropped, all of
//! them). Within an object that has some `vt`, tobj gives a corner without one the previous
//! corner's UV (its documented fallback; lines and points usually have none): a file mixing
//! textured and untextured faces in one object reads with made-up UVs on the latter.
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
    let mut corner_uvs = Vec::new();
    let mut all_have_normals = true;
    let mut all_have_uvs = true;
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u64;
        for p in m.positions.chunks_exact(3) {
            positions.push([p[0], p[1], p[2]]);
        }
        let has_n = !m.normal_indices.is_empty() && m.normal_indices.len() == m.indices.len();
        all_have_normals &= has_n;
        let has_uv = !m.texcoord_indices.is_empty() && m.texcoord_indices.len() == m.indices.len();
        all_have_uvs &= has_uv;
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
                if has_uv {
                    let ti = m.texcoord_indices[c] as usize;
                    let uv = m.texcoords.get(2 * ti..2 * ti + 2).ok_or_else(|| {
                        format!("face {f} uses texture coordinate {ti}, which does not exist")
                    })?;
                    corner_uvs.push([uv[0], uv[1]]);
                }
            }
            counts.push(pick.len() as u32);
            o += k;
        }
    }
    let normals = (all_have_normals && !corner_normals.is_empty()).then_some(&corner_normals[..]);
    let uvs = (all_have_uvs && !corner_uvs.is_empty()).then_some(&corner_uvs[..]);
    let mut m = MeshData::from_polygons_with_uvs(positions, &counts, &fvi, normals, uvs)?;
    if m.corner_uvs.is_some() {
        m.uv_name = "vt".into();
    }
    Ok(m)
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
        assert!(m.corner_uvs.is_none() && m.vertex_uvs.is_none() && m.uv_name.is_empty());
    }

    #[test]
    fn texture_coordinates_follow_their_corners() {
        // A quad whose corners carry distinct UVs (vt 4 3 2 1 on vertices 1 2 3 4: not the
        // vertex order, so a UV indexed by vertex instead of by corner would show), then a
        // triangle reusing vertex 2 with another UV (a seam: per-corner, not per-vertex).
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n\
            vt 0.5 0.25\nvt 0.75 0.125\nvt 1 1\nvt 0 0.5 0.3\nvt 0.9 0.1\n\
            f 1/4 2/3 3/2 4/1\nf 2/5 5/5 3/5\n";
        let m = parse_obj(text.as_bytes()).unwrap();
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
        let uv_of_vertex = [[0.0, 0.5], [1.0, 1.0], [0.75, 0.125], [0.5, 0.25]];
        let uv = m.corner_uvs.clone().unwrap();
        assert_eq!(uv.len(), 9);
        for t in 0..2 {
            for k in 0..3 {
                assert_eq!(
                    uv[3 * t + k],
                    uv_of_vertex[m.indices[t][k] as usize],
                    "triangle {t} corner {k}"
                );
            }
        }
        assert_eq!(&uv[6..], &[[0.9, 0.1]; 3]);
        assert_eq!((m.uv_name.as_str(), m.vertex_uvs.is_none()), ("vt", true));
        // The SourceMesh view of the same file: corner k of triangle t is face-vertex 3t+k.
        let s = crate::usd::from_triangles("/Root/Mesh", m);
        assert_eq!(
            s.triangle_uvs().unwrap()[1],
            [uv_of_vertex[0], uv_of_vertex[2], uv_of_vertex[3]]
        );
        // A corner referencing a missing vt is a parse error (tobj), not a panic.
        assert!(parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n").is_err());
    }
}
