//! Mesh input for the bake until the USD reader (prt-io) lands: Wavefront OBJ (through `tobj`:
//! negative/relative indices, groups, n-gons), OFF (Geomview; n-gons, optional colours) and PLY
//! (ascii and binary, through `ply-rs`).
//!
//! Every reader validates what the bake relies on and names the file and the fault: non-finite
//! coordinates, out-of-range indices, faces with fewer than 3 vertices, empty meshes. Degenerate
//! (zero-area) triangles are kept here and dropped, counted, by the tracer.

use crate::IoError;
use std::path::Path;

/// A triangle mesh as read from a file.
#[derive(Debug, Clone, Default)]
pub struct MeshData {
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
    /// Normals authored per face corner (3 per triangle), if the file has normals.
    pub corner_normals: Option<Vec<[f32; 3]>>,
}

/// Reads a mesh by extension (`.obj`, `.off`, `.ply`).
pub fn read_mesh(path: &Path) -> Result<MeshData, IoError> {
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mesh = match ext.as_str() {
        "obj" => {
            let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            crate::guarded(path, "OBJ reader (tobj)", || {
                parse_obj(&bytes).map_err(|m| IoError::input(path, m))
            })?
        }
        "ply" => {
            let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            crate::guarded(path, "PLY reader (ply-rs)", || {
                parse_ply(&bytes).map_err(|m| IoError::input(path, m))
            })?
        }
        "off" => {
            let text = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            parse_off(&String::from_utf8_lossy(&text)).map_err(|m| IoError::input(path, m))?
        }
        _ => {
            return Err(IoError::input(
                path,
                format!("unsupported mesh format '.{ext}': this build reads .obj, .off and .ply"),
            ))
        }
    };
    validate(&mesh).map_err(|m| IoError::data(path, m))?;
    Ok(mesh)
}

/// Parses Wavefront OBJ text through `tobj` (triangulated; material libraries are not read: the
/// bake takes its albedo from the command line).
pub fn parse_obj(bytes: &[u8]) -> Result<MeshData, String> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| format!("cannot parse OBJ: {e}"))?;
    let mut out = MeshData::default();
    let mut corner_normals = Vec::new();
    let mut all_have_normals = true;
    for model in &models {
        let m = &model.mesh;
        let base = out.positions.len() as u64;
        for p in m.positions.chunks_exact(3) {
            out.positions.push([p[0], p[1], p[2]]);
        }
        let has_n = !m.normal_indices.is_empty() && m.normal_indices.len() == m.indices.len();
        all_have_normals &= has_n;
        for (f, tri) in m.indices.chunks_exact(3).enumerate() {
            let idx = [0, 1, 2].map(|k| base + tri[k] as u64);
            if idx.iter().any(|&i| i > u32::MAX as u64) {
                return Err("more than 2^32 vertices".to_string());
            }
            out.indices.push(idx.map(|i| i as u32));
            if has_n {
                for k in 0..3 {
                    let ni = m.normal_indices[3 * f + k] as usize;
                    let n = m.normals.get(3 * ni..3 * ni + 3).ok_or_else(|| {
                        format!("face {f} uses normal {ni}, which does not exist")
                    })?;
                    corner_normals.push([n[0], n[1], n[2]]);
                }
            }
        }
    }
    if all_have_normals && !corner_normals.is_empty() {
        out.corner_normals = Some(corner_normals);
    }
    Ok(out)
}

/// Parses PLY (ascii, binary little/big endian) through `ply-rs`: `vertex` elements with `x y z`
/// (optional `nx ny nz` as vertex normals, expanded per corner) and `face` elements with a
/// `vertex_indices` (or `vertex_index`) list; n-gons are fan-triangulated.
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
    let mut out = MeshData::default();
    let mut normals = Vec::new();
    for (i, v) in verts.iter().enumerate() {
        let c = |k: &str| num(v.get(k)).ok_or_else(|| format!("vertex {i} has no numeric '{k}'"));
        out.positions
            .push([c("x")? as f32, c("y")? as f32, c("z")? as f32]);
        if let (Some(x), Some(y), Some(z)) = (num(v.get("nx")), num(v.get("ny")), num(v.get("nz")))
        {
            normals.push([x as f32, y as f32, z as f32]);
        }
    }
    let nv = out.positions.len();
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
        for j in 1..ids.len() - 1 {
            out.indices
                .push([ids[0] as u32, ids[j] as u32, ids[j + 1] as u32]);
        }
    }
    if normals.len() == nv && nv > 0 {
        out.corner_normals = Some(
            out.indices
                .iter()
                .flat_map(|t| t.map(|i| normals[i as usize]))
                .collect(),
        );
    }
    Ok(out)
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

/// Parses OFF text (`OFF`, `COFF`, `NOFF`, `CNOFF` headers; counts may share the header line;
/// one face per line, optional face colours after the indices are ignored).
pub fn parse_off(text: &str) -> Result<MeshData, String> {
    // Non-empty lines with their numbers, comments stripped.
    let lines: Vec<(usize, Vec<&str>)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            (
                i + 1,
                l.split('#')
                    .next()
                    .unwrap_or("")
                    .split_whitespace()
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|(_, t)| !t.is_empty())
        .collect();
    let (_, first) = lines.first().ok_or("empty file")?;
    let head = first[0];
    if !head.ends_with("OFF") {
        return Err(format!("not an OFF file: header is '{head}'"));
    }
    let has_normals = head.contains('N');
    let has_colours = head.starts_with('C');
    let mut cur = Cursor {
        lines: &lines,
        li: 0,
        ti: 1,
    };
    let next = |cur: &mut Cursor, what: &str| cur.next(what);
    let count = |v: (usize, f64), what: &str, limit: usize| -> Result<usize, String> {
        if v.1 < 0.0 || v.1.fract() != 0.0 || v.1 > limit as f64 {
            return Err(format!(
                "line {}: {what} count {} is invalid or larger than the file allows",
                v.0, v.1
            ));
        }
        Ok(v.1 as usize)
    };
    // Each vertex takes at least 6 bytes and each face 8: bound the counts by the file size
    // before allocating, so a forged header cannot exhaust memory.
    let nv = count(
        next(&mut cur, "vertex count")?,
        "vertex",
        text.len() / 6 + 1,
    )?;
    let nf = count(next(&mut cur, "face count")?, "face", text.len() / 8 + 1)?;
    next(&mut cur, "edge count")?;
    let per_vertex = 3 + if has_normals { 3 } else { 0 };
    let mut out = MeshData {
        positions: Vec::with_capacity(nv),
        ..Default::default()
    };
    for v in 0..nv {
        let mut p = [0f32; 3];
        for c in &mut p {
            *c = next(&mut cur, &format!("vertex {v} coordinate"))?.1 as f32;
        }
        for _ in 3..per_vertex {
            next(&mut cur, &format!("vertex {v} normal"))?;
        }
        if has_colours {
            // Vertex colours (3 or 4 values) end the vertex's line.
            cur.ti = usize::MAX;
        }
        out.positions.push(p);
    }
    // Faces start on the line after the last vertex (or after the counts for nv = 0).
    let face_lines = lines.get(cur.li + 1..).unwrap_or(&[]);
    if face_lines.len() < nf {
        return Err(format!(
            "truncated: {nf} faces announced, {} face lines found",
            face_lines.len()
        ));
    }
    out.indices.reserve(nf);
    for (f, (line, toks)) in face_lines.iter().take(nf).enumerate() {
        let parse = |t: &str| {
            t.parse::<u64>()
                .map_err(|_| format!("line {line}: face {f}: '{t}' is not an index"))
        };
        let k = parse(toks[0])? as usize;
        // `toks.len() - 1 < k`, not `toks.len() < 1 + k`: a count of u64::MAX wrapped the sum to 0
        // and the slice below panicked (a fuzzer finding).
        if k < 3 || toks.len() - 1 < k {
            return Err(format!(
                "line {line}: face {f} needs at least 3 indices, has {}",
                k.min(toks.len() - 1)
            ));
        }
        let ids = toks[1..=k]
            .iter()
            .map(|t| {
                let i = parse(t)?;
                if i >= nv as u64 {
                    return Err(format!(
                        "line {line}: face {f} index {i} is out of range (0..{nv})"
                    ));
                }
                Ok(i as u32)
            })
            .collect::<Result<Vec<u32>, String>>()?;
        // Fan triangulation (OFF faces are planar convex polygons).
        for j in 1..k - 1 {
            out.indices.push([ids[0], ids[j], ids[j + 1]]);
        }
    }
    Ok(out)
}

/// A token cursor over comment-stripped lines.
struct Cursor<'a, 'b> {
    lines: &'a [(usize, Vec<&'b str>)],
    li: usize,
    ti: usize,
}

impl Cursor<'_, '_> {
    fn next(&mut self, what: &str) -> Result<(usize, f64), String> {
        while self.li < self.lines.len() && self.ti >= self.lines[self.li].1.len() {
            self.li += 1;
            self.ti = 0;
        }
        let (line, toks) = self
            .lines
            .get(self.li)
            .ok_or_else(|| format!("truncated: expected {what}"))?;
        let t = toks[self.ti];
        self.ti += 1;
        t.parse::<f64>()
            .map(|v| (*line, v))
            .map_err(|_| format!("line {line}: '{t}' is not a number ({what})"))
    }
}

/// Checks what every reader must guarantee.
pub fn validate(m: &MeshData) -> Result<(), String> {
    if m.positions.is_empty() || m.indices.is_empty() {
        return Err(format!(
            "the mesh is empty ({} vertices, {} triangles)",
            m.positions.len(),
            m.indices.len()
        ));
    }
    if let Some((i, p)) = m
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| p.iter().any(|c| !c.is_finite()))
    {
        return Err(format!("vertex {i} has a non-finite coordinate {p:?}"));
    }
    check_extent(&m.positions)?;
    let n = m.positions.len() as u32;
    if let Some((f, t)) = m
        .indices
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= n))
    {
        return Err(format!("triangle {f} {t:?} indexes past the {n} vertices"));
    }
    if let Some(cn) = &m.corner_normals {
        if let Some(i) = cn.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(format!("face corner {i} has a non-finite normal"));
        }
    }
    check_triangles(&m.positions, &m.indices)
}

/// Largest coordinate magnitude accepted. The BVH builder and the ray/triangle tests work in f32
/// with products of two extents (surface areas, edge cross products): past sqrt(f32::MAX) ~ 1.8e19
/// they overflow to inf and NaN (obvhs 0.4 then indexed out of bounds: a fuzzer finding). 1e18
/// keeps every such product finite with margin; real assets are many orders below.
pub const MAX_COORDINATE: f32 = 1e18;

/// Rejects coordinates beyond [`MAX_COORDINATE`] (finite ones: non-finite are reported before).
pub fn check_extent(positions: &[[f32; 3]]) -> Result<(), String> {
    match positions.iter().enumerate().find(|(_, p)| p.iter().any(|c| c.abs() > MAX_COORDINATE)) {
        Some((i, p)) => Err(format!(
            "vertex {i} has a coordinate beyond ±{MAX_COORDINATE:e} {p:?}: f32 areas in the BVH would overflow"
        )),
        None => Ok(()),
    }
}

/// Faults of a triangle list (indices already in range) that make a bake meaningless:
/// - every triangle has zero area (collinear or repeated vertices): nothing to bake. Some
///   degenerate triangles among others are fine: the tracer drops and counts them.
/// - the same triangle twice with the same winding (an authoring error: coincident faces shadow
///   each other at random). The same vertices in opposite windings are kept: that is how
///   double-sided cards are built.
pub fn check_triangles(positions: &[[f32; 3]], tris: &[[u32; 3]]) -> Result<(), String> {
    let p = |i: u32| glam::DVec3::from(positions[i as usize].map(f64::from));
    let zero = |t: &[u32; 3]| (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])) == glam::DVec3::ZERO;
    if !tris.is_empty() && tris.iter().all(zero) {
        return Err(format!(
            "all {} triangles have zero area (collinear or repeated vertices): nothing to bake",
            tris.len()
        ));
    }
    let mut seen = std::collections::HashMap::with_capacity(tris.len());
    for (j, t) in tris.iter().enumerate() {
        // Rotate so the smallest index comes first: one key per winding.
        let r = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
        let key = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
        if key[0] == key[1] || key[1] == key[2] {
            continue; // repeated vertex: degenerate, not a duplicate face
        }
        if let Some(i) = seen.insert(key, j) {
            return Err(format!(
                "triangles {i} and {j} are duplicates (the same vertices {t:?} in the same winding): \
                 coincident faces shadow each other"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_quads_colours_and_header_counts() {
        let m = parse_off("OFF 4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
        let m =
            parse_off("# c\nCOFF\n3 1 0\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n0 1 0 1 1 1 1\n3 0 1 2\n")
                .unwrap();
        assert_eq!(m.indices, vec![[0, 1, 2]]);
    }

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
    fn off_errors_name_the_fault() {
        let e = parse_off("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap_err();
        assert!(e.contains("out of range"), "{e}");
        let e = parse_off("OFF\n3 1 0\n0 0 0\n1 0 0\n").unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        let e = parse_off("OFF\n1000000000 1 0\n").unwrap_err();
        assert!(e.contains("larger than the file allows"), "{e}");
        // Fuzzer finding: a face vertex count of u64::MAX (the check overflowed, the slice panicked).
        let e =
            parse_off("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n18446744073709551615 0 1 2\n").unwrap_err();
        assert!(e.contains("needs at least 3 indices, has 3"), "{e}");
        // Fuzzer finding: finite but huge coordinates overflowed obvhs's f32 areas (it panicked).
        let m = parse_off("OFF\n3 1 0\n0 0 0\n-8.9e36 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert!(validate(&m).unwrap_err().contains("beyond ±1e18"));
        let e = parse_off("PLY\n").unwrap_err();
        assert!(e.contains("not an OFF"), "{e}");
        let m = parse_off("OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert!(validate(&m).unwrap_err().contains("non-finite"));
    }

    #[test]
    fn degenerate_only_and_duplicate_triangles() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        // Collinear and repeated-vertex triangles only.
        let e = check_triangles(&p, &[[0, 1, 2], [0, 0, 3]]).unwrap_err();
        assert!(e.contains("all 2 triangles have zero area"), "{e}");
        // One good triangle among degenerate ones is fine.
        check_triangles(&p, &[[0, 1, 2], [0, 1, 3], [3, 3, 3]]).unwrap();
        // Same winding (rotated) is a duplicate; the opposite winding is a double-sided face.
        let e = check_triangles(&p, &[[0, 1, 3], [1, 3, 0]]).unwrap_err();
        assert!(e.contains("triangles 0 and 1 are duplicates"), "{e}");
        check_triangles(&p, &[[0, 1, 3], [0, 3, 1]]).unwrap();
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
}
