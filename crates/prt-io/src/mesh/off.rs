//! OFF (Geomview Object File Format) reading: `OFF`, `COFF`, `NOFF`, `CNOFF` headers, counts on
//! the header line or the next, one face per line (a vertex count then the indices; face colours
//! after them are ignored), `#` comments. Polygons go through the one triangulator
//! ([`super::triangulate`]): OFF allows concave faces, which a fan would cover wrongly.
//!
//! Robustness: the vertex and face counts are bounded by the file size (each vertex takes at least
//! 6 bytes, each face 8) before anything is allocated, so a forged header cannot exhaust memory.

use super::MeshData;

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
    let mut positions = Vec::with_capacity(nv);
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
        positions.push(p);
    }
    // Faces start on the line after the last vertex (or after the counts for nv = 0).
    let face_lines = lines.get(cur.li + 1..).unwrap_or(&[]);
    if face_lines.len() < nf {
        return Err(format!(
            "truncated: {nf} faces announced, {} face lines found",
            face_lines.len()
        ));
    }
    let mut counts = Vec::with_capacity(nf);
    let mut fvi = Vec::with_capacity(3 * nf);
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
        counts.push(k as u32);
        fvi.extend_from_slice(&ids);
    }
    MeshData::from_polygons(positions, &counts, &fvi, None)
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

#[cfg(test)]
mod tests {
    use super::super::triangulate::tests::{assert_tiles, ARROW, L_SHAPE};
    use super::super::validate;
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
    fn concave_faces_are_ear_clipped() {
        for poly in [&L_SHAPE[..], &ARROW[..]] {
            let mut text = format!("OFF\n{} 1 0\n", poly.len());
            for p in poly {
                text += &format!("{} {} {}\n", p[0], p[1], p[2]);
            }
            text += &format!("{}", poly.len());
            for i in 0..poly.len() {
                text += &format!(" {i}");
            }
            let m = parse_off(&(text + "\n")).unwrap();
            assert_tiles(poly, &m.positions, &m.indices);
        }
    }
}
