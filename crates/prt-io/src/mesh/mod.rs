//! Single-mesh formats: Wavefront OBJ ([`obj`], through `tobj`), OFF ([`off`], Geomview) and PLY
//! ([`ply`], ascii and binary, through `ply-rs`), read by extension ([`read_mesh`]).
//!
//! Every reader collects polygons and hands them to [`MeshData::from_polygons`], which triangulates
//! them with the one triangulator of every format, [`triangulate`] (a fan for convex polygons, ear
//! clipping otherwise: the same as USD meshes get). Every mesh is then validated for what the bake
//! relies on, naming the file and the fault: non-finite coordinates ([`validate`]), coordinates past
//! [`MAX_COORDINATE`], out-of-range indices, faces with fewer than 3 vertices (OFF, PLY), empty
//! meshes, all-degenerate or duplicate triangles ([`check_triangles`]). Degenerate (zero-area)
//! triangles among others are kept here and dropped, counted, by the tracer.
//!
//! Texture coordinates (for texture-space baking) come per face corner or per vertex, as the
//! file authors them: OBJ `vt` through the `f v/vt` corners ([`MeshData::corner_uvs`]); PLY
//! vertex properties `s t`, `u v` or `texture_u texture_v` ([`MeshData::vertex_uvs`]) or the
//! MeshLab per-face `texcoord` list (2 floats per face-vertex: corner UVs). Corner UVs follow
//! their face-vertex into the triangle corners exactly as corner normals do. Non-finite UVs are
//! rejected by [`validate`]. UVs are carried as authored (no flip of v, no wrapping).

pub mod obj;
pub mod off;
pub mod ply;
pub mod triangulate;

use crate::finite::first_non_finite;
use crate::IoError;
use std::path::Path;

/// A triangle mesh as read from a file.
#[derive(Debug, Clone, Default)]
pub struct MeshData {
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
    /// Normals authored per face corner (3 per triangle), if the file has normals.
    pub corner_normals: Option<Vec<[f32; 3]>>,
    /// Texture coordinates per face corner (3 per triangle, following the triangle corners like
    /// `corner_normals`), if the file has per-corner UVs (OBJ `vt`, PLY face `texcoord`).
    pub corner_uvs: Option<Vec<[f32; 2]>>,
    /// Texture coordinates per vertex (one per position), if the file has per-vertex UVs (PLY).
    pub vertex_uvs: Option<Vec<[f32; 2]>>,
    /// Where the UVs came from, for messages (`vt`, `s,t`, `texcoord`, ...); empty without UVs.
    pub uv_name: String,
}

impl MeshData {
    /// Triangulates polygons as a reader found them: `counts[f]` vertices per face, their indices
    /// into `positions` in `face_vertex_indices`, and optionally one normal per face-vertex, which
    /// follows its face-vertex into the triangle corners. Fails on inconsistent counts or an index
    /// out of range (readers check their own indices first, naming the line or face).
    pub fn from_polygons(
        positions: Vec<[f32; 3]>,
        counts: &[u32],
        face_vertex_indices: &[u32],
        face_vertex_normals: Option<&[[f32; 3]]>,
    ) -> Result<MeshData, String> {
        Self::from_polygons_with_uvs(
            positions,
            counts,
            face_vertex_indices,
            face_vertex_normals,
            None,
        )
    }

    /// [`Self::from_polygons`] with optionally one UV per face-vertex, which follows its
    /// face-vertex into the triangle corners ([`MeshData::corner_uvs`]) like the normals.
    pub fn from_polygons_with_uvs(
        positions: Vec<[f32; 3]>,
        counts: &[u32],
        face_vertex_indices: &[u32],
        face_vertex_normals: Option<&[[f32; 3]]>,
        face_vertex_uvs: Option<&[[f32; 2]]>,
    ) -> Result<MeshData, String> {
        let total: u64 = counts.iter().map(|&k| u64::from(k)).sum();
        if total != face_vertex_indices.len() as u64 {
            return Err(format!(
                "face vertex counts sum to {total} but there are {} face-vertex indices",
                face_vertex_indices.len()
            ));
        }
        let n = positions.len();
        if let Some((k, i)) = face_vertex_indices
            .iter()
            .enumerate()
            .find(|(_, &i)| i as usize >= n)
        {
            return Err(format!(
                "face-vertex {k} index {i} is out of range (0..{n})"
            ));
        }
        if face_vertex_normals.is_some_and(|v| v.len() != face_vertex_indices.len()) {
            return Err("not one normal per face-vertex".into());
        }
        if face_vertex_uvs.is_some_and(|v| v.len() != face_vertex_indices.len()) {
            return Err("not one texture coordinate per face-vertex".into());
        }
        let (indices, corners, _skipped) =
            triangulate::triangulate(&positions, counts, face_vertex_indices, false);
        let corner_normals = face_vertex_normals.map(|fv| {
            corners
                .iter()
                .flat_map(|c| c.map(|k| fv[k as usize]))
                .collect()
        });
        let corner_uvs = face_vertex_uvs.map(|fv| {
            corners
                .iter()
                .flat_map(|c| c.map(|k| fv[k as usize]))
                .collect()
        });
        Ok(MeshData {
            positions,
            indices,
            corner_normals,
            corner_uvs,
            ..Default::default()
        })
    }
}

/// Reads a mesh by extension (`.obj`, `.off`, `.ply`).
pub fn read_mesh(path: &Path) -> Result<MeshData, IoError> {
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    let ext = crate::lowercase_extension(path);
    let mesh = match ext.as_str() {
        "obj" => {
            let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            crate::guarded(path, "OBJ reader (tobj)", || {
                obj::parse_obj(&bytes).map_err(|m| IoError::input(path, m))
            })?
        }
        "ply" => {
            let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            crate::guarded(path, "PLY reader (ply-rs)", || {
                ply::parse_ply(&bytes).map_err(|m| IoError::input(path, m))
            })?
        }
        "off" => {
            let text = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
            off::parse_off(&String::from_utf8_lossy(&text)).map_err(|m| IoError::input(path, m))?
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

/// Checks what every reader must guarantee.
pub fn validate(m: &MeshData) -> Result<(), String> {
    if m.positions.is_empty() || m.indices.is_empty() {
        return Err(format!(
            "the mesh is empty ({} vertices, {} triangles)",
            m.positions.len(),
            m.indices.len()
        ));
    }
    if let Some((i, p)) = first_non_finite(&m.positions) {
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
        if let Some((i, _)) = first_non_finite(cn) {
            return Err(format!("face corner {i} has a non-finite normal"));
        }
    }
    if let Some(uv) = &m.corner_uvs {
        if uv.len() != 3 * m.indices.len() {
            return Err(format!(
                "{} corner texture coordinates for {} triangles",
                uv.len(),
                m.indices.len()
            ));
        }
        if let Some((i, t)) = first_non_finite(uv) {
            return Err(format!(
                "face corner {i} (triangle {}) has a non-finite texture coordinate {t:?}",
                i / 3
            ));
        }
    }
    if let Some(uv) = &m.vertex_uvs {
        if uv.len() != m.positions.len() {
            return Err(format!(
                "{} vertex texture coordinates for {} vertices",
                uv.len(),
                m.positions.len()
            ));
        }
        if let Some((i, t)) = first_non_finite(uv) {
            return Err(format!(
                "vertex {i} has a non-finite texture coordinate {t:?}"
            ));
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
}
