//! PLY reading (ascii, binary little and big endian) through `ply-rs`.
//!
//! Robustness: the header's element counts are bounded by the bytes after it, and numbers too long
//! for any count refused, before `ply-rs` parses (it allocates from the counts and unwraps its
//! header integers: fuzzer findings).

use super::MeshData;

/// Parses PLY (ascii, binary little/big endian) through `ply-rs`: `vertex` elements with `x y z`
/// (optional `nx ny nz` as vertex normals, expanded per corner) and `face` elements with a
/// `vertex_indices` (or `vertex_index`) list; n-gons go through [`super::triangulate`].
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
    for (i, v) in verts.iter().enumerate() {
        let c = |k: &str| num(v.get(k)).ok_or_else(|| format!("vertex {i} has no numeric '{k}'"));
        positions.push([c("x")? as f32, c("y")? as f32, c("z")? as f32]);
        if let (Some(x), Some(y), Some(z)) = (num(v.get("nx")), num(v.get("ny")), num(v.get("nz")))
        {
            normals.push([x as f32, y as f32, z as f32]);
        }
    }
    let nv = positions.len();
    let (mut counts, mut fvi) = (Vec::new(), Vec::new());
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
        counts.push(ids.len() as u32);
        fvi.extend(ids.iter().map(|&i| i as u32));
    }
    // Vertex normals, expanded per face-vertex (the mesh carries normals per triangle corner).
    let fv_normals: Option<Vec<[f32; 3]>> =
        (normals.len() == nv && nv > 0).then(|| fvi.iter().map(|&i| normals[i as usize]).collect());
    MeshData::from_polygons(positions, &counts, &fvi, fv_normals.as_deref())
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
