//! PLY reading (ascii, binary little and big endian) through `ply-rs`.
//!
//! Robustness: the header's element counts are bounded by the bytes after it, and numbers too long
//! for any count refused, before `ply-rs` parses (it allocates from the counts and unwraps its
//! header integers: fuzzer findings).

use super::MeshData;

/// Vertex property pairs read as per-vertex texture coordinates, in order of preference.
const VERTEX_UV_NAMES: [(&str, &str); 3] = [("s", "t"), ("u", "v"), ("texture_u", "texture_v")];

/// Parses PLY (ascii, binary little/big endian) through `ply-rs`: `vertex` elements with `x y z`
/// (optional `nx ny nz` as vertex normals, expanded per corner; optional `s t`, `u v` or
/// `texture_u texture_v` as vertex UVs) and `face` elements with a `vertex_indices` (or
/// `vertex_index`) list and optionally MeshLab's `texcoord` list (2 floats per face-vertex:
/// corner UVs, kept instead of vertex UVs when both are present); n-gons go through
/// [`super::triangulate`].
pub fn parse_ply(bytes: &[u8]) -> Result<MeshData, String> {
    use ply_rs::ply::Property as P;
    check_ply_counts(bytes)?;
    let parser = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new();
    let mut cur = std::io::Cursor::new(bytes);
    let ply = parser
        .read_ply(&mut cur)
        .map_err(|e| format!("cannot parse PLY: {e}"))?;
    let num = |p: Option<&P>| -> Option<f64> {
        Some(match p? {
            P::Char(v) => *v as f64,
            P::UChar(v) => *v as f64,
            P::Short(v) => *v as f64,
            P::UShort(v) => *v as f64,
            P::Int(v) => *v as f64,
            P::UInt(v) => *v as f64,
            P::Float(v) => *v as f64,
            P::Double(v) => *v,
            _ => return None,
        })
    };
    let verts = ply.payload.get("vertex").ok_or("no 'vertex' element")?;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    // The first pair the first vertex has names the UVs of every vertex (one element, one layout).
    let uv_pair = verts.first().and_then(|v| {
        VERTEX_UV_NAMES
            .into_iter()
            .find(|(a, b)| num(v.get(*a)).is_some() && num(v.get(*b)).is_some())
    });
    let mut vertex_uvs = Vec::new();
    for (i, v) in verts.iter().enumerate() {
        let c = |k: &str| num(v.get(k)).ok_or_else(|| format!("vertex {i} has no numeric '{k}'"));
        positions.push([c("x")? as f32, c("y")? as f32, c("z")? as f32]);
        if let (Some(x), Some(y), Some(z)) = (num(v.get("nx")), num(v.get("ny")), num(v.get("nz")))
        {
            normals.push([x as f32, y as f32, z as f32]);
        }
        if let Some((a, b)) = uv_pair {
            vertex_uvs.push([c(a)? as f32, c(b)? as f32]);
        }
    }
    let nv = positions.len();
    let (mut counts, mut fvi) = (Vec::new(), Vec::new());
    let mut fv_uvs: Vec<[f32; 2]> = Vec::new();
    let faces = ply.payload.get("face").ok_or("no 'face' element")?;
    for (f, face) in faces.iter().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"));
        let ids: Vec<i64> = match list {
            Some(P::ListChar(v)) => v.iter().map(|&x| x as i64).collect(),
            Some(P::ListUChar(v)) => v.iter().map(|&x| x as i64).collect(),
            Some(P::ListShort(v)) => v.iter().map(|&x| x as i64).collect(),
            Some(P::ListUShort(v)) => v.iter().map(|&x| x as i64).collect(),
            Some(P::ListInt(v)) => v.iter().map(|&x| x as i64).collect(),
            Some(P::ListUInt(v)) => v.iter().map(|&x| x as i64).collect(),
            _ => return Err(format!("face {f} has no integer 'vertex_indices' list")),
        };
        if ids.len() < 3 {
            return Err(format!(
                "face {f} needs at least 3 indices, has {}",
                ids.len()
            ));
        }
        if let Some(&i) = ids.iter().find(|&&i| i < 0 || i as usize >= nv) {
            return Err(format!("face {f} index {i} is out of range (0..{nv})"));
        }
        let tc: Option<Vec<f64>> = match face.get("texcoord") {
            None => None,
            Some(P::ListFloat(v)) => Some(v.iter().map(|&x| x as f64).collect()),
            Some(P::ListDouble(v)) => Some(v.clone()),
            Some(_) => return Err(format!("face {f}: 'texcoord' is not a float list")),
        };
        if let Some(tc) = tc {
            if tc.len() != 2 * ids.len() {
                return Err(format!(
                    "face {f} has {} vertices but {} texcoord values (expected {})",
                    ids.len(),
                    tc.len(),
                    2 * ids.len()
                ));
            }
            fv_uvs.extend(tc.chunks_exact(2).map(|p| [p[0] as f32, p[1] as f32]));
        }
        counts.push(ids.len() as u32);
        fvi.extend(ids.iter().map(|&i| i as u32));
    }
    // Vertex normals, expanded per face-vertex (the mesh carries normals per triangle corner).
    let fv_normals: Option<Vec<[f32; 3]>> =
        (normals.len() == nv && nv > 0).then(|| fvi.iter().map(|&i| normals[i as usize]).collect());
    // `texcoord` is a property of the face element: every face has it or none does.
    let corner = !fv_uvs.is_empty() && fv_uvs.len() == fvi.len();
    let mut m = MeshData::from_polygons_with_uvs(
        positions,
        &counts,
        &fvi,
        fv_normals.as_deref(),
        corner.then_some(&fv_uvs[..]),
    )?;
    if corner {
        m.uv_name = "texcoord".into();
    } else if let Some((a, b)) = uv_pair.filter(|_| vertex_uvs.len() == nv) {
        m.vertex_uvs = Some(vertex_uvs);
        m.uv_name = format!("{a},{b}");
    }
    Ok(m)
}

/// Bounds the element counts of a PLY header by the bytes after it (every element takes at least
/// one byte in every encoding), before `ply-rs` allocates anything from them.
fn check_ply_counts(bytes: &[u8]) -> Result<(), String> {
    // Without `end_header` ply-rs reports the missing end, after parsing what there is.
    let end = bytes.windows(10).position(|w| w == b"end_header");
    let data = end.map_or(usize::MAX, |e| bytes.len().saturating_sub(e + 10));
    for line in String::from_utf8_lossy(&bytes[..end.unwrap_or(bytes.len())]).lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        // ply-rs parses every header integer with `unwrap` (a fuzzer finding: a 100-digit format
        // version panicked): refuse numbers past u64 before it sees them.
        if let Some(n) = line
            .split(|c: char| !c.is_ascii_digit())
            .find(|n| n.len() > 19)
        {
            return Err(format!(
                "header number {}... has more digits than any count can",
                &n[..20]
            ));
        }
        if let ["element", name, count] = t.as_slice() {
            let n: u64 = count
                .parse()
                .map_err(|_| format!("element '{name}': bad count '{count}'"))?;
            if n > data as u64 {
                return Err(format!(
                    "element '{name}' count {n} is larger than the file allows ({data} bytes after the header)"
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::triangulate::tests::{assert_tiles, ARROW, L_SHAPE};
    use super::*;

    #[test]
    fn ply_ascii_and_binary() {
        let head = "ply\nformat {} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
            element face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let ascii = format!(
            "{}0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
            head.replace("{}", "ascii")
        );
        let m = parse_ply(ascii.as_bytes()).unwrap();
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        let mut bin = head.replace("{}", "binary_little_endian").into_bytes();
        for p in [[0f32, 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]] {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        bin.push(4);
        for i in [0i32, 1, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        let b = parse_ply(&bin).unwrap();
        assert_eq!(
            (b.positions.clone(), b.indices.clone()),
            (m.positions, m.indices)
        );
        let bad = ascii.replace("4 0 1 2 3", "4 0 1 2 9");
        assert!(parse_ply(bad.as_bytes())
            .unwrap_err()
            .contains("out of range"));
    }

    #[test]
    fn ply_vertex_and_face_texture_coordinates() {
        let quad = |props: &str, vals: [&str; 4]| {
            format!(
                "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
                 property float z\n{props}element face 1\nproperty list uchar int vertex_indices\n\
                 end_header\n0 0 0 {}\n1 0 0 {}\n1 1 0 {}\n0 1 0 {}\n4 0 1 2 3\n",
                vals[0], vals[1], vals[2], vals[3]
            )
        };
        let vals = ["0.5 0.25", "0.75 0.125", "1 1", "0 0.5"];
        let want = vec![[0.5, 0.25], [0.75, 0.125], [1.0, 1.0], [0.0, 0.5]];
        for (props, name) in [
            ("property float s\nproperty float t\n", "s,t"),
            ("property double u\nproperty double v\n", "u,v"),
            (
                "property float texture_u\nproperty float texture_v\n",
                "texture_u,texture_v",
            ),
        ] {
            let m = parse_ply(quad(props, vals).as_bytes()).unwrap();
            assert_eq!(m.vertex_uvs.as_ref(), Some(&want), "{name}");
            assert_eq!((m.uv_name.as_str(), m.corner_uvs.is_none()), (name, true));
            let s = crate::usd::from_triangles("/Root/Mesh", m);
            assert_eq!(s.uv, crate::usd::MeshUv::Vertex(want.clone()));
            // Triangles [0 1 2] and [0 2 3] (fan) take their vertices' UVs.
            assert_eq!(
                s.triangle_uvs().unwrap(),
                vec![[want[0], want[1], want[2]], [want[0], want[2], want[3]]]
            );
        }
        // Half a pair (s without t): no UVs.
        let m = parse_ply(quad("property float s\nproperty float q\n", vals).as_bytes()).unwrap();
        assert!(m.vertex_uvs.is_none() && m.uv_name.is_empty());
        // A non-finite UV (1e39 overflows f32) is rejected by the validation.
        let m = parse_ply(
            quad(
                "property float s\nproperty float t\n",
                ["0 0", "1 0", "1 1e39", "0 1"],
            )
            .as_bytes(),
        );
        let e = super::super::validate(&m.unwrap()).unwrap_err();
        assert!(
            e.contains("vertex 2 has a non-finite texture coordinate"),
            "{e}"
        );

        // MeshLab's per-face texcoord: 2 floats per face-vertex, following the corners of the
        // quad's two triangles.
        let head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
            property float z\nelement face 2\nproperty list uchar int vertex_indices\n\
            property list uchar float texcoord\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n";
        let text = format!("{head}3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0.5 0.5 0.25 0.25 0.125 0.75\n");
        let m = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(
            m.corner_uvs.as_ref().unwrap(),
            &vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [1.0, 1.0],
                [0.5, 0.5],
                [0.25, 0.25],
                [0.125, 0.75]
            ]
        );
        assert_eq!(
            (m.uv_name.as_str(), m.vertex_uvs.is_none()),
            ("texcoord", true)
        );
        let s = crate::usd::from_triangles("/Root/Mesh", m);
        assert_eq!(
            s.triangle_uvs().unwrap()[1],
            [[0.5, 0.5], [0.25, 0.25], [0.125, 0.75]]
        );
        // Wrong texcoord length for the face.
        let bad = format!("{head}3 0 1 2 4 0 0 1 0\n3 0 2 3 6 0 0 0 0 0 0\n");
        let e = parse_ply(bad.as_bytes()).unwrap_err();
        assert!(
            e.contains("face 0 has 3 vertices but 4 texcoord values (expected 6)"),
            "{e}"
        );
    }

    #[test]
    fn ply_forged_counts_fail_before_parsing() {
        let f =
            "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nend_header\n0\n";
        let e = parse_ply(f.as_bytes()).unwrap_err();
        assert!(
            e.contains("count 1000000000 is larger than the file allows"),
            "{e}"
        );
        // Fuzzer finding: ply-rs unwraps its header integers (overflow panicked).
        let f = format!(
            "ply\nformat ascii {}2.0\nelement vertex 1\nproperty float x\nend_header\n0\n",
            "6".repeat(100)
        );
        let e = parse_ply(f.as_bytes()).unwrap_err();
        assert!(e.contains("more digits than any count can"), "{e}");
    }

    #[test]
    fn concave_faces_are_ear_clipped() {
        for poly in [&L_SHAPE[..], &ARROW[..]] {
            let mut text = format!(
                "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
                 property float z\nproperty float nx\nproperty float ny\nproperty float nz\n\
                 element face 1\nproperty list uchar int vertex_indices\nend_header\n",
                poly.len()
            );
            for p in poly {
                text += &format!("{} {} {} 0 0 1\n", p[0], p[1], p[2]);
            }
            text += &format!("{}", poly.len());
            for i in 0..poly.len() {
                text += &format!(" {i}");
            }
            let m = parse_ply((text + "\n").as_bytes()).unwrap();
            assert_tiles(poly, &m.positions, &m.indices);
            assert_eq!(
                m.corner_normals.unwrap(),
                vec![[0.0, 0.0, 1.0]; 3 * m.indices.len()]
            );
        }
    }
}
