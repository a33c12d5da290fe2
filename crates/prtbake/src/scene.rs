//! From a multi-mesh [`Scene`] to the one [`BakeMesh`] the bake traces (meshes shadow and light
//! each other), and from the bake's per-point results back to per-prim USD primvars.

use prt_core::bake::{Albedo, BakeError, BakeMesh, BakeOutput, MeshError, Normals};
use prt_io::usd_read::{MeshAlbedo, MeshNormals, Scene, SourceMesh};
use prt_io::usd_write::{Geometry, Interpolation, PrimTransfer};

/// Where each source mesh sits in the merged mesh.
#[derive(Debug, Clone, Copy)]
pub struct Span {
    pub vertex0: usize,
    pub triangle0: usize,
}

/// Merges every mesh of the scene into one [`BakeMesh`]. Normals: computed for all when no mesh
/// authors them, else per face corner for all (area-weighted vertex normals for the meshes without).
/// Albedo: `default` where none is authored; per face for all when any mesh has per-face colour
/// (per-vertex colours then averaged over each triangle), else per vertex when any mesh authors one.
pub fn merge(scene: &Scene, default: [f64; 3]) -> Result<(BakeMesh, Vec<Span>), BakeError> {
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
    let any_face = scene
        .meshes
        .iter()
        .any(|m| matches!(m.albedo, MeshAlbedo::Face(_)));
    let any_albedo = scene.meshes.iter().any(|m| m.albedo != MeshAlbedo::None);
    let albedo = if any_face {
        let mut f = Vec::with_capacity(indices.len());
        for m in &scene.meshes {
            let corner_face = corner_faces(m);
            for (t, tri) in m.triangles.iter().enumerate() {
                f.push(match &m.albedo {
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
        for m in &scene.meshes {
            match &m.albedo {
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

/// Splits the bake's per-point results back per prim: `vertex` interpolation where no vertex of the
/// prim was split into several bake points, else `faceVarying` (one element per original
/// face-vertex). `flatten` adds the geometry for a self-contained stage; without it, instance
/// proxies (which USD lets no layer override) are left out.
pub fn split(scene: &Scene, spans: &[Span], out: &BakeOutput, flatten: bool) -> Vec<PrimTransfer> {
    let nc = out.coefficients();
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
        let ch = out.channels;
        let mut transfer = Vec::with_capacity(element_points.len() * nc * ch);
        for &p in &element_points {
            let p = p as usize;
            for i in 0..nc {
                for c in 0..ch {
                    transfer.push(out.transfer[(p * ch + c) * nc + i] as f32);
                }
            }
        }
        let matrix = out.glossy.as_ref().map(|g| {
            let gc = out.glossy_channels;
            let n2 = nc * nc;
            let mut v = Vec::with_capacity(element_points.len() * n2 * gc);
            for &p in &element_points {
                let p = p as usize;
                for e in 0..n2 {
                    for c in 0..gc {
                        v.push(g[(p * gc + c) * n2 + e] as f32);
                    }
                }
            }
            (gc, v)
        });
        let error = Some(
            element_points
                .iter()
                .map(|&p| {
                    let s = &out.stderr[p as usize * nc..(p as usize + 1) * nc];
                    s.iter().map(|x| x * x).sum::<f64>().sqrt() as f32
                })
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
        });
        prims.push(PrimTransfer {
            path: m.path.clone(),
            interpolation: if split {
                Interpolation::FaceVarying
            } else {
                Interpolation::Vertex
            },
            channels: ch,
            transfer,
            matrix,
            error,
            geometry,
        });
    }
    prims
}
