//! Reading the meshes of a USD stage through openusd 0.6.0 (the reading specifics are in the
//! [`super`] module docs): the prims selected, their points in stage space (`super::xform`),
//! topology checked and triangulated ([`crate::mesh::triangulate`]), normals, `displayColor` and
//! the UV primvar with their interpolations, and the bound material (`super::material`). Called by [`super::read_scene`] after
//! [`super::guard`]'s checks, under [`crate::guarded`].

use super::attr::{ints, value, vec3s, Fault};
use super::material::{read_material, read_subsets, SubsetContext};
use super::mesh_primvars::{read_display_color, read_normals, read_uv, MeshShape, NormalFrame};
use super::prior_bake::{read_stage, PriorBake};
use super::xform::world_transform;
use super::{MaterialAlbedo, ReadOptions, Scene, SourceMesh, SubsetMaterial};
use crate::finite::first_non_finite;
use crate::mesh::triangulate::triangulate;
use crate::IoError;
use glam::{DMat3, DMat4, DVec3};
use openusd::{sdf, usd};
use std::path::Path;

/// Reads every selected `Mesh` prim of the USD stage at `path` (`opts.prim`: a prim path
/// selecting a subtree; else the default prim's, else the whole stage), with the UV primvar
/// `opts.uv_primvar` (without `primvars:`; empty: none), and with `opts.prior_bake` what an
/// earlier bake authored in the stage.
pub(super) fn read_usd(path: &Path, opts: &ReadOptions) -> Result<Scene, IoError> {
    let (prim, uv_primvar) = (opts.prim.as_deref(), opts.uv_primvar.as_str());
    let lossy = path.to_string_lossy();
    let stage = usd::Stage::open(&lossy).map_err(|e| {
        IoError::input(
            path,
            format!("cannot open USD stage (openusd 0.6.0 reader): {e:#}"),
        )
    })?;
    let up_axis = match stage.stage_metadata("upAxis") {
        Ok(Some(v)) => v
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .unwrap_or_else(|| "Y".into()),
        _ => "Y".into(),
    };
    let meters_per_unit = match stage.stage_metadata("metersPerUnit") {
        Ok(Some(v)) => v.try_as_double().unwrap_or(0.01),
        _ => 0.01,
    };
    let default_prim = stage.default_prim().map(|t| t.as_str().to_string());
    let root = match (prim, &default_prim) {
        (Some(p), _) => {
            let sp = sdf::Path::new(p)
                .map_err(|e| IoError::input(path, format!("prim path '{p}': {e}")))?;
            if !stage.prim(sp.clone()).is_valid().unwrap_or(false) {
                return Err(IoError::input(
                    path,
                    format!("prim path '{p}': no prim at this path"),
                ));
            }
            Some(sp)
        }
        (None, Some(d)) => sdf::Path::new(&format!("/{d}")).ok(),
        (None, None) => None,
    };
    // Anchor of texture paths whose layer openusd does not report (super::material).
    let root_dir = path.parent().unwrap_or(Path::new("."));
    let mut paths = Vec::new();
    stage
        .traverse(usd::PrimPredicate::DEFAULT_PROXIES, |p| {
            if root.as_ref().is_none_or(|r| p.has_prefix(r)) {
                paths.push(p.clone());
            }
        })
        .map_err(|e| IoError::input(path, format!("cannot traverse the stage: {e:#}")))?;
    let mut scene = Scene {
        meshes: Vec::new(),
        is_usd: true,
        up_axis,
        meters_per_unit,
        default_prim,
        warnings: Vec::new(),
        layers: Vec::new(),
        prior_bake: PriorBake::default(),
    };
    for p in paths {
        let prim = stage.prim(p.clone());
        let ty = prim
            .type_name()
            .map_err(|e| IoError::input(path, format!("{}: {e:#}", p.as_str())))?;
        if ty.as_ref().map(|t| t.as_str()) != Some("Mesh") {
            continue;
        }
        let mut m = read_usd_mesh(&stage, &prim, uv_primvar, root_dir, &mut scene.warnings)
            .map_err(|e| match e {
                Fault::Input(m) => IoError::input(path, format!("{}: {m}", p.as_str())),
                Fault::Data(m) => IoError::data(path, format!("{}: {m}", p.as_str())),
            })?;
        m.instance_proxy = prim
            .is_instance_proxy()
            .map_err(|e| IoError::input(path, format!("{}: {e:#}", p.as_str())))?;
        scene.meshes.push(m);
    }
    if scene.meshes.is_empty() {
        let under = root
            .map(|r| format!(" under {}", r.as_str()))
            .unwrap_or_default();
        return Err(IoError::data(path, format!("no Mesh prim{under}")));
    }
    scene.layers = composed_files(&stage, path);
    // After the layer files: the prior bake's traversal must not add to what the meshes loaded.
    if opts.prior_bake {
        scene.prior_bake = read_stage(&stage).map_err(|e| IoError::input(path, e))?;
    }
    Ok(scene)
}

/// The files of the layers the stage loaded while it was read (the root layer, its sublayers,
/// and the references and payloads the traversal reached), a package's inner layers as the
/// package file; anonymous layers are no files.
fn composed_files(stage: &usd::Stage, path: &Path) -> Vec<std::path::PathBuf> {
    let mut files = vec![path.to_path_buf()];
    for id in stage.layer_identifiers() {
        let file = id.split_once('[').map_or(id.as_str(), |(pkg, _)| pkg);
        let f = Path::new(file);
        if f.is_file() && !files.iter().any(|g| crate::output::same_file(g, f)) {
            files.push(f.to_path_buf());
        }
    }
    files
}

/// Reads one `Mesh` prim: its checked topology, its points in stage space, the triangulation,
/// the normals, colour and UV primvars, and the bound material and subsets.
fn read_usd_mesh(
    stage: &usd::Stage,
    prim: &usd::Prim,
    uv_primvar: &str,
    root_dir: &Path,
    warnings: &mut Vec<String>,
) -> Result<SourceMesh, Fault> {
    let pname = prim.path().as_str().to_string();
    let topo = read_topology(prim)?;
    let world = world_transform(stage, prim.path())?;
    let positions = stage_positions(&topo.points, world)?;
    // Left-handed meshes wind clockwise: the bake only needs consistent normals (it uses the
    // authored or area-weighted ones), but keep triangle winding counter-clockwise in stage space.
    let left = metadata_uniform(prim, "orientation").as_deref() == Some("leftHanded");
    let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
    let (triangles, triangle_corners) =
        triangulate_checked(&positions, &topo, left != mirrored, &pname, warnings)?;
    let shape = MeshShape {
        points: topo.points.len(),
        counts: &topo.counts,
        corners: topo.indices.len(),
    };
    let frame = NormalFrame {
        matrix: DMat3::from_mat4(world).inverse().transpose(),
        left,
    };
    let normals = read_normals(prim, &pname, &shape, &frame, warnings)?;
    let albedo = read_display_color(prim, &pname, &shape, warnings)?;
    let (uv, uv_name) = read_uv(prim, &pname, uv_primvar, &shape, warnings)?;
    let (material, subsets) =
        read_bound_materials(stage, prim, &pname, &shape, root_dir, warnings)?;
    let Topology {
        counts, indices, ..
    } = topo;
    Ok(SourceMesh {
        path: pname,
        positions,
        face_vertex_counts: counts,
        face_vertex_indices: indices,
        triangles,
        triangle_corners,
        normals,
        albedo,
        instance_proxy: false,
        uv,
        uv_name,
        material,
        subsets,
    })
}

/// A mesh's authored points and faces, checked against each other.
struct Topology {
    points: Vec<[f64; 3]>,
    counts: Vec<u32>,
    indices: Vec<u32>,
}

/// Reads `points`, `faceVertexCounts` and `faceVertexIndices` and checks them: finite points
/// within the u32 index range, counts that are not negative and sum to the index count, and
/// indices within the points.
fn read_topology(prim: &usd::Prim) -> Result<Topology, Fault> {
    let points =
        value(prim, "points")?.ok_or_else(|| Fault::Data("the mesh has no points".into()))?;
    let points = vec3s(points, "points")?;
    if let Some((i, p)) = first_non_finite(&points) {
        return Err(Fault::Data(format!("point {i} is not finite: {p:?}")));
    }
    let counts = ints(
        value(prim, "faceVertexCounts")?
            .ok_or_else(|| Fault::Data("no faceVertexCounts".into()))?,
        "faceVertexCounts",
    )?;
    let fvi = ints(
        value(prim, "faceVertexIndices")?
            .ok_or_else(|| Fault::Data("no faceVertexIndices".into()))?,
        "faceVertexIndices",
    )?;
    let np = points.len();
    if np > u32::MAX as usize {
        return Err(Fault::Data(format!(
            "{np} points exceed the u32 index range"
        )));
    }
    if let Some((k, &c)) = counts.iter().enumerate().find(|(_, &c)| c < 0) {
        return Err(Fault::Data(format!(
            "faceVertexCounts[{k}] = {c} is negative"
        )));
    }
    let total: i64 = counts.iter().sum();
    if total != fvi.len() as i64 {
        return Err(Fault::Data(format!(
            "faceVertexCounts sum to {total} but faceVertexIndices has {} entries",
            fvi.len()
        )));
    }
    if let Some((k, &i)) = fvi
        .iter()
        .enumerate()
        .find(|(_, &i)| i < 0 || i as usize >= np)
    {
        return Err(Fault::Data(format!(
            "faceVertexIndices[{k}] = {i} is out of range (0..{np})"
        )));
    }
    Ok(Topology {
        points,
        counts: counts.iter().map(|&c| c as u32).collect(),
        indices: fvi.iter().map(|&i| i as u32).collect(),
    })
}

/// The points in stage space (f32), refused if the prim's transform made one non-finite.
fn stage_positions(points: &[[f64; 3]], world: DMat4) -> Result<Vec<[f32; 3]>, Fault> {
    let positions: Vec<[f32; 3]> = points
        .iter()
        .map(|p| world.transform_point3(DVec3::from(*p)).as_vec3().to_array())
        .collect();
    if let Some((i, p)) = first_non_finite(&positions) {
        return Err(Fault::Data(format!(
            "point {i} is not finite after the prim's transform: {p:?}"
        )));
    }
    Ok(positions)
}

/// Triangles as point indices, and the same triangles as face-vertex (corner) indices.
type Triangulation = (Vec<[u32; 3]>, Vec<[u32; 3]>);

/// The triangles (point indices) and their face-vertex corners, `flip` reversing the winding;
/// faces under 3 vertices are skipped with a warning, and a mesh left without triangles, too
/// large an extent or degenerate triangles is refused.
fn triangulate_checked(
    positions: &[[f32; 3]],
    topo: &Topology,
    flip: bool,
    pname: &str,
    warnings: &mut Vec<String>,
) -> Result<Triangulation, Fault> {
    let (triangles, triangle_corners, skipped) =
        triangulate(positions, &topo.counts, &topo.indices, flip);
    if skipped > 0 {
        warnings.push(format!(
            "{pname}: {skipped} faces with fewer than 3 vertices skipped"
        ));
    }
    if triangles.is_empty() {
        return Err(Fault::Data(
            "the mesh has no faces with 3 or more vertices".into(),
        ));
    }
    crate::mesh::check_extent(positions).map_err(Fault::Data)?;
    crate::mesh::check_triangles(positions, &triangles).map_err(Fault::Data)?;
    Ok((triangles, triangle_corners))
}

/// The mesh's bound material and its `GeomSubset`s' materials (`super::material`).
fn read_bound_materials(
    stage: &usd::Stage,
    prim: &usd::Prim,
    pname: &str,
    shape: &MeshShape,
    root_dir: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Option<MaterialAlbedo>, Vec<SubsetMaterial>), Fault> {
    // The material's UV set is read by the same rules (it may differ from the bake's UV set);
    // its warnings are collected apart so that the closure does not hold `warnings`.
    let mut uv_warnings: Vec<String> = Vec::new();
    let mut material_uv = |name: &str| Ok(read_uv(prim, pname, name, shape, &mut uv_warnings)?.0);
    let material = read_material(stage, prim, root_dir, &mut material_uv, warnings)?;
    let cx = SubsetContext {
        stage,
        mesh: prim,
        faces: shape.faces(),
        root_dir,
    };
    let subsets = read_subsets(&cx, &mut material_uv, warnings)?;
    // The same primvar as the bake's UV set warns once.
    for w in uv_warnings {
        if !warnings.contains(&w) {
            warnings.push(w);
        }
    }
    Ok((material, subsets))
}

fn metadata_uniform(prim: &usd::Prim, name: &str) -> Option<String> {
    prim.attribute(name)
        .get::<sdf::Value>()
        .ok()
        .flatten()
        .and_then(|v| v.try_as_token().map(|t| t.as_str().to_string()))
}

#[cfg(test)]
mod tests {
    use super::super::{read_scene, MeshAlbedo, MeshNormals, MeshUv};
    use super::*;
    use crate::mesh::triangulate::tests::{assert_tiles, ARROW, L_SHAPE};

    const STAGE: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)
def Xform "World"
{
    double3 xformOp:translate = (10, 0, 0)
    float xformOp:rotateZ = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]

    def Mesh "Quad"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        normal3f[] primvars:normals = [(1, 0, 0), (0, 0, 1)] (
            interpolation = "faceVarying"
        )
        int[] primvars:normals:indices = [0, 1, 1, 1]
        color3f[] primvars:displayColor = [(0.5, 2, 0.25)] (
            interpolation = "uniform"
        )
    }
}
def Mesh "Outside"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
}
"#;

    #[test]
    fn usda_transforms_indexed_facevarying_normals_and_colour() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.usda");
        std::fs::write(&p, STAGE).unwrap();
        let s = read_scene(&p, None).unwrap();
        // Only the default prim's subtree.
        assert_eq!(s.meshes.len(), 1);
        assert_eq!(
            (
                s.up_axis.as_str(),
                s.meters_per_unit,
                s.default_prim.as_deref()
            ),
            ("Z", 1.0, Some("World"))
        );
        let m = &s.meshes[0];
        assert_eq!(m.path, "/World/Quad");
        // rotateZ 90 then translate: (1, 0, 0) -> (0, 1, 0) -> (10, 1, 0). f32 rounding of cos 90.
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(
            close(m.positions[1], [10.0, 1.0, 0.0]),
            "{:?}",
            m.positions[1]
        );
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.triangle_corners, vec![[0, 1, 2], [0, 2, 3]]);
        match &m.normals {
            MeshNormals::Corner(n) => {
                assert!(close(n[0], [0.0, 1.0, 0.0]), "{:?}", n[0]); // +x rotated to +y
                assert!(close(n[3], [0.0, 0.0, 1.0]), "{:?}", n[3]);
            }
            other => panic!("{other:?}"),
        }
        // Clamped to [0, 1], with a warning.
        assert_eq!(m.albedo, MeshAlbedo::Face(vec![[0.5, 1.0, 0.25]]));
        assert!(
            s.warnings.iter().any(|w| w.contains("clamped")),
            "{:?}",
            s.warnings
        );
        // --prim selects another subtree; a missing prim is an input error.
        let s = read_scene(&p, Some("/Outside")).unwrap();
        assert_eq!(s.meshes[0].path, "/Outside");
        let e = read_scene(&p, Some("/Nope")).unwrap_err();
        assert!(
            matches!(e, IoError::Input { .. }) && e.to_string().contains("no prim"),
            "{e}"
        );
        // Faults in the data are data errors naming the prim.
        std::fs::write(&p, STAGE.replace("[0, 1, 2, 3]", "[0, 1, 2, 9]")).unwrap();
        let e = read_scene(&p, None).unwrap_err();
        assert!(
            matches!(e, IoError::Data { .. })
                && e.to_string()
                    .contains("/World/Quad: faceVertexIndices[3] = 9"),
            "{e}"
        );
    }

    /// A quad with the UV primvar declaration `uv`. Face-vertices 0 1 2 3 are points 1 2 3 0 so
    /// that per-point and per-face-vertex lookups differ: triangles [1 2 3] [1 3 0], corners
    /// [0 1 2] [0 2 3].
    fn uv_quad(uv: &str) -> String {
        format!(
            "#usda 1.0\ndef Mesh \"Q\"\n{{\n    int[] faceVertexCounts = [4]\n    \
             int[] faceVertexIndices = [1, 2, 3, 0]\n    \
             point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]\n{uv}\n}}\n"
        )
    }

    fn read_uv_quad(uv: &str, uv_primvar: &str) -> Result<Scene, IoError> {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("uv.usda");
        std::fs::write(&p, uv_quad(uv)).unwrap();
        super::super::read_scene_with(
            &p,
            &super::super::ReadOptions {
                prim: None,
                uv_primvar: uv_primvar.into(),
                prior_bake: false,
            },
        )
    }

    #[test]
    fn uv_primvar_indexed_face_varying_vertex_and_named() {
        // Indexed faceVarying: face-vertex k takes value indices[k]. Binary fractions: exact.
        let fv = "    texCoord2f[] primvars:st = [(0.25, 0.5), (0.75, 0.125), (1, 1)] (\n        \
                  interpolation = \"faceVarying\"\n    )\n    \
                  int[] primvars:st:indices = [2, 0, 1, 0]";
        let s = read_uv_quad(fv, "st").unwrap();
        let m = &s.meshes[0];
        let c = vec![[1.0, 1.0], [0.25, 0.5], [0.75, 0.125], [0.25, 0.5]];
        assert_eq!(
            (&m.uv, m.uv_name.as_str()),
            (&MeshUv::Corner(c.clone()), "st")
        );
        assert_eq!(m.triangles, vec![[1, 2, 3], [1, 3, 0]]);
        assert_eq!(m.triangle_corners, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(
            m.triangle_uvs().unwrap(),
            vec![[c[0], c[1], c[2]], [c[0], c[2], c[3]]]
        );
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        // ReadOptions::default() and read_scene read primvars:st.
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("uv.usda");
        std::fs::write(&p, uv_quad(fv)).unwrap();
        assert_eq!(read_scene(&p, None).unwrap().meshes[0].uv, m.uv);
        // An empty name reads none.
        assert_eq!(read_uv_quad(fv, "").unwrap().meshes[0].uv, MeshUv::None);

        // Vertex interpolation, double precision; varying is the same on a mesh.
        for interp in ["vertex", "varying"] {
            let v = format!(
                "    double2[] primvars:st = [(0, 0), (0.5, 0), (0.5, 0.25), (0, 0.25)] (\n        \
                 interpolation = \"{interp}\"\n    )"
            );
            let m = &read_uv_quad(&v, "st").unwrap().meshes[0];
            let w = vec![[0.0, 0.0], [0.5, 0.0], [0.5, 0.25], [0.0, 0.25]];
            assert_eq!(m.uv, MeshUv::Vertex(w.clone()), "{interp}");
            assert_eq!(
                m.triangle_uvs().unwrap(),
                vec![[w[1], w[2], w[3]], [w[1], w[3], w[0]]]
            );
        }

        // A custom name (`primvars:` prefix tolerated); st is then not read.
        let named = format!(
            "{fv}\n    float2[] primvars:uv0 = [(0.5, 0.5), (1, 0.5), (1, 1), (0.5, 1)] (\n        \
             interpolation = \"vertex\"\n    )"
        );
        let w = MeshUv::Vertex(vec![[0.5, 0.5], [1.0, 0.5], [1.0, 1.0], [0.5, 1.0]]);
        for name in ["uv0", "primvars:uv0"] {
            let m = &read_uv_quad(&named, name).unwrap().meshes[0];
            assert_eq!((&m.uv, m.uv_name.as_str()), (&w, "uv0"), "{name}");
        }
        // Missing: None, no error, no warning (the caller decides whether UVs are required).
        let s = read_uv_quad(fv, "uv1").unwrap();
        assert_eq!(
            (&s.meshes[0].uv, s.meshes[0].uv_name.as_str()),
            (&MeshUv::None, "")
        );
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    }

    #[test]
    fn uv_primvar_faults() {
        let err = |uv: &str| read_uv_quad(uv, "st").unwrap_err().to_string();
        // Constant and uniform cannot texture a surface: ignored with a warning.
        for interp in ["constant", "uniform"] {
            let s = read_uv_quad(
                &format!(
                    "    texCoord2f[] primvars:st = [(0.5, 0.5)] (\n        \
                     interpolation = \"{interp}\"\n    )"
                ),
                "st",
            )
            .unwrap();
            assert_eq!(s.meshes[0].uv, MeshUv::None);
            assert!(
                s.warnings.len() == 1
                    && s.warnings[0].contains("/Q: primvars:st has interpolation")
                    && s.warnings[0].contains(interp)
                    && s.warnings[0].contains("ignored"),
                "{:?}",
                s.warnings
            );
        }
        // Non-finite (1e39 overflows f32), named with file, prim and primvar.
        let e = err(
            "    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1e39), (0, 1)] (\n        \
                     interpolation = \"vertex\"\n    )",
        );
        assert!(
            e.contains("uv.usda")
                && e.contains(
                    "/Q: primvars:st: the texture coordinate of point 2 is not finite: [1.0, inf]"
                ),
            "{e}"
        );
        // Wrong length for the interpolation: expected and found.
        let e = err(
            "    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1)] (\n        \
                     interpolation = \"faceVarying\"\n    )",
        );
        assert!(
            e.contains(
                "/Q: primvars:st (interpolation faceVarying) has 3 values, expected 4 (one per face-vertex)"
            ),
            "{e}"
        );
        let e = err(
            "    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1)] (\n        \
                     interpolation = \"faceVarying\"\n    )\n    \
                     int[] primvars:st:indices = [0, 1, 2]",
        );
        assert!(e.contains("has 3 values, expected 4"), "{e}");
        // Index out of range; not a 2-vector type.
        let e = err("    texCoord2f[] primvars:st = [(0, 0)] (\n        \
                     interpolation = \"faceVarying\"\n    )\n    \
                     int[] primvars:st:indices = [0, 0, 0, 1]");
        assert!(
            e.contains("/Q: primvars:st:indices[3] = 1 is out of range (0..1)"),
            "{e}"
        );
        let e = err("    float3[] primvars:st = [(0, 0, 0)] (\n        \
                     interpolation = \"vertex\"\n    )");
        assert!(
            e.contains("/Q: primvars:st: expected a 2-vector array"),
            "{e}"
        );
    }

    #[test]
    fn concave_faces_are_ear_clipped() {
        for poly in [&L_SHAPE[..], &ARROW[..]] {
            let pts: Vec<String> = poly
                .iter()
                .map(|p| format!("({}, {}, {})", p[0], p[1], p[2]))
                .collect();
            let idx: Vec<String> = (0..poly.len()).map(|i| i.to_string()).collect();
            let text = format!(
                "#usda 1.0\ndef Mesh \"M\"\n{{\n    int[] faceVertexCounts = [{}]\n    \
                 int[] faceVertexIndices = [{}]\n    point3f[] points = [{}]\n}}\n",
                poly.len(),
                idx.join(", "),
                pts.join(", ")
            );
            let d = tempfile::tempdir().unwrap();
            let p = d.path().join("c.usda");
            std::fs::write(&p, text).unwrap();
            let s = read_scene(&p, None).unwrap();
            let m = &s.meshes[0];
            assert_tiles(poly, &m.positions, &m.triangles);
            assert_eq!(m.triangle_corners, m.triangles);
        }
    }
}
