//! Shared checks of the fuzz targets: what a reader returns must be accepted or rejected by the
//! bake's own validation without a panic, and a mesh that passes must build a BVH.

use prt_core::bake::{Albedo, BakeMesh, Normals};
use prt_io::IoError;
use prt_core::tracer::ObvhsTracer;
use prt_io::mesh::MeshData;
use prt_io::usd::Scene;

/// Largest mesh handed to the BVH builder (keeps each run fast).
const MAX_TRIS: usize = 4096;

/// A mesh a reader accepted: the prt-io validation, then the bake's mesh validation and a BVH.
pub fn check_mesh(m: MeshData) {
    if prt_io::mesh::validate(&m).is_err() {
        return;
    }
    bake(m.positions, m.indices);
}

/// Every mesh of a scene the USD reader accepted.
pub fn check_scene(s: Scene) {
    for m in s.meshes {
        let n = m.positions.len() as u32;
        assert!(m.triangles.iter().flatten().all(|&i| i < n), "USD reader returned an index out of range");
        assert_eq!(m.triangle_corners.len(), m.triangles.len());
        bake(m.positions, m.triangles);
    }
}

fn bake(positions: Vec<[f32; 3]>, indices: Vec<[u32; 3]>) {
    if indices.len() > MAX_TRIS {
        return;
    }
    if let Ok(mesh) = BakeMesh::from_parts(positions, indices, Normals::Computed, Albedo::Constant([0.5; 3])) {
        let _ = mesh.bake_points();
        let _ = ObvhsTracer::build(mesh.triangles());
    }
}

/// With `PRTBAKE_FUZZ_STRICT=1`, a third-party panic that `prt_io::guarded` turned into an input
/// error is a finding too (to see what the guard hides; `tools/fuzz` runs without it).
pub fn strict(r: &Result<impl Sized, IoError>) {
    if let Err(e) = r {
        let m = e.to_string();
        if m.contains("malformed file: the ") && std::env::var_os("PRTBAKE_FUZZ_STRICT").is_some_and(|v| v == "1") {
            panic!("guarded third-party panic: {m}");
        }
    }
}
