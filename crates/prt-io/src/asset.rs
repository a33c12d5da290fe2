//! The asset as the bake sees it: from a multi-mesh [`Scene`] to the one [`BakeMesh`] the bake
//! traces ([`merge`]: every prim shadows and lights every other), and from the bake's per-point
//! results back to per-prim transfer primvars ([`split`]).
//!
//! Conventions:
//! - Prims are concatenated in scene order: prim `k`'s vertices and triangles start at its
//!   [`Span`] in the merged mesh; points stay in stage space (the reader applied every transform),
//!   so one prim occludes another where it stands in the stage.
//! - Normals: [`Normals::Computed`] when no prim authors any; otherwise per triangle corner for
//!   every prim (authored per-corner or per-vertex, area-weighted vertex normals for the prims
//!   without), so that one prim's authored normals do not force another's.
//! - Albedo: the default where a prim authors none; per face for every prim when any prim has
//!   per-face colour (a per-vertex colour is then averaged over each triangle's three corners),
//!   else per vertex when any prim has one, else constant. [`merge`] takes a prim's
//!   `displayColor` (as it always has: materials are not consulted). [`merge_with`] with
//!   [`AlbedoChoice::Asset`] takes, per prim, the bound material's `UsdPreviewSurface`
//!   `diffuseColor` ([`crate::usd::material`]) over `displayColor` over the default: a constant
//!   colour stays constant, a texture becomes per-vertex albedo sampled at the prim's points
//!   ([`crate::usd::LoadedAlbedo::per_vertex`]: at vertex UVs, or the mean over a point's corners
//!   for face-varying UVs). A prim with `GeomSubset` materials ([`crate::usd::SourceMesh::subsets`])
//!   gets per-face albedo: each face in a subset its material's (a constant, or the mean of the
//!   texture at the face's corners), every other face the prim's own albedo as above (a
//!   per-vertex one averaged over the face's corners), carried to the face's triangles; the
//!   words list each subset. With [`AlbedoChoice::Override`] every prim takes the default. The
//!   bake traces one channel when every resulting value is grey (R = G = B), three otherwise.
//! - Back per prim: a prim's results are `vertex` primvars (one element per original point, the
//!   first bake point of each vertex) unless the bake split one of its vertices into several
//!   points (different corner normals or per-face albedo at a vertex): then `faceVarying`, one
//!   element per original face-vertex, each the bake point of that corner. The element layouts are
//!   those of [`crate::usd::primvars`].

use crate::usd::primvars::Interpolation;
use crate::usd::transfer_primvars::TransferPrimvars;
use crate::usd::write::{Geometry, PrimTransfer};
use crate::usd::{MeshAlbedo, MeshNormals, Scene, SourceMesh};
use crate::IoError;
use prt_core::bake::{Albedo, BakeError, BakeMesh, BakeOutput, MeshError, Normals};

/// Where one prim (source mesh) sits in the merged mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Index of its first vertex in the merged mesh.
    pub vertex0: usize,
    /// Index of its first triangle in the merged mesh.
    pub triangle0: usize,
}

/// Merges every mesh of the scene into one [`BakeMesh`], with each mesh's [`Span`] (module docs for
/// normals and albedo; `default` is the albedo where none is authored). Fails, as
/// [`BakeMesh::from_parts`] does, on more than 2^32 points or invalid normals or albedo.
pub fn merge(scene: &Scene, default: [f64; 3]) -> Result<(BakeMesh, Vec<Span>), BakeError> {
    let albedos: Vec<&MeshAlbedo> = scene.meshes.iter().map(|m| &m.albedo).collect();
    merge_albedos(scene, &albedos, default)
}

/// How [`merge_with`] chooses each prim's albedo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlbedoChoice {
    /// The asset's own: the bound material's, else `displayColor`, else the default.
    Asset,
    /// The default for every prim (an albedo given explicitly overrides the asset's).
    Override,
}

/// A failure of [`merge_with`]: a material's texture, or the merged mesh.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error(transparent)]
    Texture(#[from] IoError),
    #[error(transparent)]
    Bake(#[from] BakeError),
}

/// [`merge`] with the albedo chosen by `choice` (module docs: "Albedo"), and, per prim in scene
/// order, the albedo source in words for the bake plan (`material /World/Looks/Red:
/// UsdPreviewSurface diffuseColor (0.8, 0.1, 0.1)`, `displayColor (vertex)`, `default 0.8`).
/// Textures are read here (each once per prim); an unreadable one is an error naming the file
/// and the material.
pub fn merge_with(
    scene: &Scene,
    default: [f64; 3],
    choice: AlbedoChoice,
) -> Result<(BakeMesh, Vec<Span>, Vec<String>), MergeError> {
    let default_words = if default[0] == default[1] && default[1] == default[2] {
        format!("default {}", default[0])
    } else {
        format!("default ({}, {}, {})", default[0], default[1], default[2])
    };
    let mut albedos = Vec::with_capacity(scene.meshes.len());
    let mut sources = Vec::with_capacity(scene.meshes.len());
    for m in &scene.meshes {
        let (albedo, words) = match choice {
            AlbedoChoice::Override => (MeshAlbedo::None, format!("{default_words} (override)")),
            AlbedoChoice::Asset => asset_albedo(m, default, &default_words)?,
        };
        albedos.push(albedo);
        sources.push(words);
    }
    let refs: Vec<&MeshAlbedo> = albedos.iter().collect();
    let (mesh, spans) = merge_albedos(scene, &refs, default)?;
    Ok((mesh, spans, sources))
}

/// The asset's own albedo of `m` and its words (module docs: "Albedo"): its material's, else
/// `displayColor`, else the default; per face when `GeomSubset`s bind materials of their own.
fn asset_albedo(
    m: &SourceMesh,
    default: [f64; 3],
    default_words: &str,
) -> Result<(MeshAlbedo, String), IoError> {
    let (albedo, mut words) = match &m.material {
        Some(mat) => {
            let loaded = mat.load()?;
            let mut words = mat.describe();
            let albedo = match loaded.constant() {
                Some(c) => MeshAlbedo::Constant(c),
                None => {
                    let (v, clamped) = loaded.per_vertex_counted(m);
                    if clamped > 0 {
                        words += &format!(", {clamped} channels clamped to [0, 1]");
                    }
                    MeshAlbedo::Vertex(v)
                }
            };
            (albedo, words)
        }
        None => {
            let words = match &m.albedo {
                MeshAlbedo::None => default_words.to_string(),
                MeshAlbedo::Constant(_) => "displayColor (constant)".into(),
                MeshAlbedo::Vertex(_) => "displayColor (vertex)".into(),
                MeshAlbedo::Face(_) => "displayColor (per face)".into(),
            };
            (m.albedo.clone(), words)
        }
    };
    if m.subsets.is_empty() {
        return Ok((albedo, words));
    }
    // Per face: the mesh's albedo on each face (a vertex colour averaged over the face's
    // corners), then each subset's material on its faces.
    let mut faces = face_albedo(m, &albedo, default);
    for s in &m.subsets {
        let loaded = s.material.load()?;
        let (per_face, clamped) = loaded.per_face_counted(m);
        for &f in &s.faces {
            faces[f as usize] = per_face[f as usize];
        }
        words += &format!(
            "; GeomSubset {} ({} faces): {}",
            s.path,
            s.faces.len(),
            s.material.describe()
        );
        if clamped > 0 {
            words += &format!(", {clamped} channels clamped to [0, 1]");
        }
    }
    Ok((MeshAlbedo::Face(faces), words))
}

/// One value per original face of `m` from `albedo` (`default` where none; a vertex colour is
/// the mean over the face's corners).
fn face_albedo(m: &SourceMesh, albedo: &MeshAlbedo, default: [f64; 3]) -> Vec<[f64; 3]> {
    let nf = m.face_vertex_counts.len();
    match albedo {
        MeshAlbedo::Face(f) => f.clone(),
        MeshAlbedo::Constant(c) => vec![*c; nf],
        MeshAlbedo::None => vec![default; nf],
        MeshAlbedo::Vertex(v) => {
            let mut out = Vec::with_capacity(nf);
            let mut k0 = 0usize;
            for &n in &m.face_vertex_counts {
                let n = n as usize;
                let mut sum = [0.0; 3];
                for &i in &m.face_vertex_indices[k0..k0 + n] {
                    (0..3).for_each(|j| sum[j] += v[i as usize][j]);
                }
                out.push(sum.map(|x| x / n.max(1) as f64));
                k0 += n;
            }
            out
        }
    }
}

/// [`merge`] with `albedos[k]` as prim `k`'s albedo.
fn merge_albedos(
    scene: &Scene,
    albedos: &[&MeshAlbedo],
    default: [f64; 3],
) -> Result<(BakeMesh, Vec<Span>), BakeError> {
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let mut spans = Vec::new();
    for m in &scene.meshes {
        let v0 = positions.len();
        spans.push(Span {
            vertex0: v0,
            triangle0: indices.len(),
        });
        positions.extend_from_slice(&m.positions);
        if positions.len() > u32::MAX as usize {
            return Err(MeshError::TooManyVertices {
                vertices: positions.len(),
            }
            .into());
        }
        indices.extend(m.triangles.iter().map(|t| t.map(|i| i + v0 as u32)));
    }
    let any_normals = scene.meshes.iter().any(|m| m.normals != MeshNormals::None);
    let normals = if !any_normals {
        Normals::Computed
    } else {
        let mut c = Vec::with_capacity(indices.len());
        for m in &scene.meshes {
            let computed;
            let vn: Option<&[[f32; 3]]> = match &m.normals {
                MeshNormals::Vertex(v) => Some(v),
                MeshNormals::None => {
                    computed = area_weighted(m);
                    Some(&computed)
                }
                MeshNormals::Corner(_) => None,
            };
            for (t, tri) in m.triangles.iter().enumerate() {
                c.push(std::array::from_fn(|k| match (&m.normals, vn) {
                    (MeshNormals::Corner(cn), _) => cn[m.triangle_corners[t][k] as usize],
                    (_, Some(vn)) => vn[tri[k] as usize],
                    _ => unreachable!(),
                }));
            }
        }
        Normals::PerCorner(c)
    };
    let any_face = albedos.iter().any(|a| matches!(a, MeshAlbedo::Face(_)));
    let any_albedo = albedos.iter().any(|&a| *a != MeshAlbedo::None);
    let albedo = if any_face {
        let mut f = Vec::with_capacity(indices.len());
        for (m, &albedo) in scene.meshes.iter().zip(albedos) {
            let corner_face = corner_faces(m);
            for (t, tri) in m.triangles.iter().enumerate() {
                f.push(match albedo {
                    MeshAlbedo::None => default,
                    MeshAlbedo::Constant(c) => *c,
                    MeshAlbedo::Face(a) => {
                        a[corner_face[m.triangle_corners[t][0] as usize] as usize]
                    }
                    MeshAlbedo::Vertex(a) => std::array::from_fn(|j| {
                        tri.iter().map(|&v| a[v as usize][j]).sum::<f64>() / 3.0
                    }),
                });
            }
        }
        Albedo::PerFace(f)
    } else if any_albedo {
        let mut v = Vec::with_capacity(positions.len());
        for (m, &albedo) in scene.meshes.iter().zip(albedos) {
            match albedo {
                MeshAlbedo::Vertex(a) => v.extend_from_slice(a),
                MeshAlbedo::Constant(c) => v.extend(std::iter::repeat_n(*c, m.positions.len())),
                _ => v.extend(std::iter::repeat_n(default, m.positions.len())),
            }
        }
        Albedo::PerVertex(v)
    } else {
        Albedo::Constant(default)
    };
    Ok((
        BakeMesh::from_parts(positions, indices, normals, albedo)?,
        spans,
    ))
}

/// Original face of every face-vertex.
fn corner_faces(m: &SourceMesh) -> Vec<u32> {
    let mut out = Vec::with_capacity(m.face_vertex_indices.len());
    for (f, &k) in m.face_vertex_counts.iter().enumerate() {
        out.extend(std::iter::repeat_n(f as u32, k as usize));
    }
    out
}

/// Area-weighted vertex normals of one mesh (unit; +z where a vertex has no area, such as an
/// unreferenced point: its transfer is then that of an upward-facing point).
fn area_weighted(m: &SourceMesh) -> Vec<[f32; 3]> {
    let mut acc = vec![glam::DVec3::ZERO; m.positions.len()];
    let p = |i: u32| glam::DVec3::from(m.positions[i as usize].map(f64::from));
    for t in &m.triangles {
        let n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
        for &v in t {
            acc[v as usize] += n;
        }
    }
    acc.iter()
        .map(|n| {
            n.try_normalize()
                .unwrap_or(glam::DVec3::Z)
                .as_vec3()
                .to_array()
        })
        .collect()
}

/// Splits the bake's per-point results back per prim, in scene order (module docs): `vertex`
/// interpolation where no vertex of the prim was split into several bake points, else
/// `faceVarying` (one element per original face-vertex). `spans` are [`merge`]'s. `flatten` adds
/// the geometry for a self-contained stage; without it, instance proxies (which USD lets no layer
/// override) are left out.
pub fn split(scene: &Scene, spans: &[Span], out: &BakeOutput, flatten: bool) -> Vec<PrimTransfer> {
    let np_total: usize = scene.meshes.iter().map(|m| m.positions.len()).sum();
    // First point of each merged vertex, and how many points each vertex has.
    let mut first = vec![u32::MAX; np_total];
    let mut count = vec![0u32; np_total];
    for (p, &v) in out.points.vertex.iter().enumerate() {
        let v = v as usize;
        if first[v] == u32::MAX {
            first[v] = p as u32;
        }
        count[v] += 1;
    }
    let mut prims = Vec::with_capacity(scene.meshes.len());
    for (m, span) in scene.meshes.iter().zip(spans) {
        // USD ignores opinions at instance-proxy paths (instances share their prototype), so an
        // override layer cannot carry an instance's own transfer; a flattened stage de-instances.
        if m.instance_proxy && !flatten {
            continue;
        }
        let nv = m.positions.len();
        let vr = span.vertex0..span.vertex0 + nv;
        let split = count[vr.clone()].iter().any(|&c| c > 1);
        let element_points: Vec<u32> = if !split {
            first[vr].to_vec()
        } else {
            let mut cp: Vec<u32> = m
                .face_vertex_indices
                .iter()
                .map(|&v| first[span.vertex0 + v as usize])
                .collect();
            for (t, corners) in m.triangle_corners.iter().enumerate() {
                for k in 0..3 {
                    cp[corners[k] as usize] = out.points.corner_points[span.triangle0 + t][k];
                }
            }
            cp
        };
        let error = Some(
            element_points
                .iter()
                .map(|&p| out.transfer_error(p as usize) as f32)
                .collect(),
        );
        let geometry = flatten.then(|| Geometry {
            points: m.positions.clone(),
            face_vertex_counts: m.face_vertex_counts.clone(),
            face_vertex_indices: m.face_vertex_indices.clone(),
            normals: match &m.normals {
                MeshNormals::None => None,
                MeshNormals::Vertex(v) => Some((v.clone(), Interpolation::Vertex)),
                MeshNormals::Corner(c) => Some((c.clone(), Interpolation::FaceVarying)),
            },
            uv: None,
        });
        prims.push(PrimTransfer {
            path: m.path.clone(),
            primvars: TransferPrimvars {
                interpolation: if split {
                    Interpolation::FaceVarying
                } else {
                    Interpolation::Vertex
                },
                transfer: out.transfer.f32_at(&element_points),
                matrix: out.glossy.as_ref().map(|g| g.f32_at(&element_points)),
                error,
            },
            geometry,
            texture: None,
        });
    }
    prims
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::usd::read_scene;
    use prt_core::bake::{Bake, BakeSettings, Bounces, TransferKind};
    use prt_core::tracer::ObvhsTracer;

    /// Two prims: a triangle at the origin with vertex normals, and a quad under a transform
    /// (translate (10, 0, 0), rotateX 90: the quad's +z normal turns to -y, (x, y, 0) to
    /// (x + 10, 0, y)).
    const TWO_PRIMS: &str = r#"#usda 1.0
(
    defaultPrim = "World"
)
def Xform "World"
{
    def Mesh "Tri"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        normal3f[] normals = [(0, 0, 1), (0, 0, 1), (0, 0, 1)] (
            interpolation = "vertex"
        )
    }
    def Xform "Moved"
    {
        double3 xformOp:translate = (10, 0, 0)
        float xformOp:rotateX = 90
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
        def Mesh "Quad"
        {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)]
            color3f[] primvars:displayColor = [(0.2, 0.4, 0.6)] (
                interpolation = "uniform"
            )
        }
    }
}
"#;

    fn scene(text: &str) -> Scene {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.usda");
        std::fs::write(&p, text).unwrap();
        read_scene(&p, None).unwrap()
    }

    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    fn bake(mesh: &BakeMesh) -> BakeOutput {
        let settings = BakeSettings {
            bands: 2,
            kind: TransferKind::Unshadowed,
            glossy: true,
            bounces: Bounces::Fixed(0),
            ..BakeSettings::default()
        };
        let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
        Bake::new(mesh, settings).unwrap().run(&tracer).unwrap()
    }

    #[test]
    fn two_prims_merge_into_one_mesh_in_stage_space() {
        let s = scene(TWO_PRIMS);
        assert_eq!(s.meshes.len(), 2);
        let (mesh, spans) = merge(&s, [0.5; 3]).unwrap();
        assert_eq!(
            spans,
            vec![
                Span {
                    vertex0: 0,
                    triangle0: 0
                },
                Span {
                    vertex0: 3,
                    triangle0: 1
                }
            ]
        );
        assert_eq!(mesh.positions().len(), 7);
        // The quad's points in stage space, after the triangle's three.
        for (k, want) in [[10., 0., 0.], [12., 0., 0.], [12., 0., 1.], [10., 0., 1.]]
            .into_iter()
            .enumerate()
        {
            let got = mesh.positions()[3 + k];
            assert!(close(got, want), "point {k}: {got:?}");
        }
        // Its triangles are offset by the triangle prim's 3 vertices.
        assert_eq!(mesh.indices(), &[[0, 1, 2], [3, 4, 5], [3, 5, 6]]);
        // One prim authors normals: every corner gets one; the quad's are computed (area-weighted)
        // and rotated with it: +z becomes -y.
        let Normals::PerCorner(n) = mesh.normals() else {
            panic!("{:?}", mesh.normals())
        };
        assert_eq!(n.len(), 3);
        assert!(n[0].iter().all(|&c| close(c, [0., 0., 1.])), "{:?}", n[0]);
        for t in &n[1..] {
            assert!(t.iter().all(|&c| close(c, [0., -1., 0.])), "{t:?}");
        }
        // One prim has per-face colour: per-face albedo for all, the default for the triangle.
        // (color3f: the f32 values, widened.)
        let quad = [0.2f32, 0.4, 0.6].map(f64::from);
        assert_eq!(mesh.albedo(), &Albedo::PerFace(vec![[0.5; 3], quad, quad]));
    }

    #[test]
    fn results_split_back_per_prim_in_scene_order() {
        let s = scene(&TWO_PRIMS.replace(
            "color3f[] primvars:displayColor = [(0.2, 0.4, 0.6)] (\n                interpolation = \"uniform\"",
            "color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] (\n                interpolation = \"constant\"",
        ));
        let (mesh, spans) = merge(&s, [0.5; 3]).unwrap();
        let out = bake(&mesh);
        assert_eq!((out.channels, out.coefficients()), (1, 4));
        let prims = split(&s, &spans, &out, false);
        assert_eq!(
            prims.iter().map(|p| p.path.as_str()).collect::<Vec<_>>(),
            ["/World/Tri", "/World/Moved/Quad"]
        );
        // No vertex split: vertex interpolation, one element per point, each the transfer of its
        // vertex's bake point.
        for (p, (m, span)) in prims.iter().zip(s.meshes.iter().zip(&spans)) {
            assert_eq!(p.primvars.interpolation, Interpolation::Vertex);
            assert_eq!(p.primvars.transfer.len(), m.positions.len() * 4);
            for v in 0..m.positions.len() {
                let point = out
                    .points
                    .vertex
                    .iter()
                    .position(|&x| x as usize == span.vertex0 + v)
                    .unwrap();
                let want: Vec<f32> = out
                    .transfer_of(point, 0)
                    .iter()
                    .map(|&x| x as f32)
                    .collect();
                assert_eq!(
                    p.primvars.transfer[4 * v..4 * v + 4],
                    want[..],
                    "{} vertex {v}",
                    p.path
                );
            }
            assert_eq!(
                p.primvars.matrix.as_ref().unwrap().len(),
                m.positions.len() * 16
            );
            assert_eq!(p.primvars.error.as_ref().unwrap().len(), m.positions.len());
            assert!(p.geometry.is_none());
        }
        // Index i = l(l+1)+m: 0 is l = 0, 1 2 3 the l = 1 ones along y, z, x. Unshadowed diffuse
        // transfer of the +z triangle: all in the z coefficient; of the quad, rotated to face -y:
        // the same magnitude moved to the y coefficient, the same l = 0 coefficient.
        let t = &prims[0].primvars.transfer;
        assert!(
            t[2] > 0.0 && t[1].abs() < 1e-6 && t[3].abs() < 1e-6,
            "{t:?}"
        );
        let q = &prims[1].primvars.transfer;
        assert!((q[1].abs() - t[2]).abs() < 1e-6, "{q:?} {t:?}");
        assert!(q[2].abs() < 1e-6 && q[3].abs() < 1e-6, "{q:?}");
        assert!((q[0] - t[0]).abs() < 1e-6 && t[0] > 0.0, "{q:?} {t:?}");
        // Flattened: the geometry comes along, in stage space.
        let flat = split(&s, &spans, &out, true);
        let g = flat[1].geometry.as_ref().unwrap();
        assert!(close(g.points[2], [12., 0., 1.]), "{:?}", g.points[2]);
        assert_eq!(g.face_vertex_counts, vec![4]);
        assert!(g.normals.is_none());
    }

    #[test]
    fn split_vertices_make_a_prim_face_varying() {
        // A roof: two triangles sharing the edge 0-1 with one uniform normal each. The shared
        // vertices get one bake point per face, so the prim is written per face-vertex.
        let roof = r#"#usda 1.0
def Mesh "Roof"
{
    int[] faceVertexCounts = [3, 3]
    int[] faceVertexIndices = [0, 1, 2, 1, 0, 3]
    point3f[] points = [(0, 0, 1), (1, 0, 1), (0.5, 1, 0), (0.5, -1, 0)]
    normal3f[] normals = [(0, 0.7071068, 0.7071068), (0, -0.7071068, 0.7071068)] (
        interpolation = "uniform"
    )
}
"#;
        let s = scene(roof);
        let (mesh, spans) = merge(&s, [0.5; 3]).unwrap();
        let out = bake(&mesh);
        assert_eq!(out.points.len(), 6, "vertices 0 and 1 are split");
        let prims = split(&s, &spans, &out, true);
        let p = &prims[0];
        assert_eq!(p.primvars.interpolation, Interpolation::FaceVarying);
        assert_eq!(p.primvars.transfer.len(), 6 * 4);
        // Face-vertex k takes the transfer of its corner's bake point.
        let corners = &out.points.corner_points;
        for (t, tri_corners) in s.meshes[0].triangle_corners.iter().enumerate() {
            for k in 0..3 {
                let fv = tri_corners[k] as usize;
                let point = corners[t][k] as usize;
                let want: Vec<f32> = out
                    .transfer_of(point, 0)
                    .iter()
                    .map(|&x| x as f32)
                    .collect();
                assert_eq!(
                    p.primvars.transfer[4 * fv..4 * fv + 4],
                    want[..],
                    "face-vertex {fv}"
                );
            }
        }
        // Face-vertices 0 and 4 are both vertex 0, on the two faces: their y coefficients
        // (index 1) have opposite signs, their z ones (index 2) agree.
        let (a, b) = (&p.primvars.transfer[0..4], &p.primvars.transfer[16..20]);
        assert!(
            a[1].abs() > 1e-3 && (a[1] + b[1]).abs() < 1e-6,
            "{a:?} {b:?}"
        );
        assert!((a[2] - b[2]).abs() < 1e-6 && a[2] > 0.0, "{a:?} {b:?}");
        let g = p.geometry.as_ref().unwrap();
        assert_eq!(
            g.normals.as_ref().map(|(n, i)| (n.len(), *i)),
            Some((6, Interpolation::FaceVarying))
        );
    }
}
