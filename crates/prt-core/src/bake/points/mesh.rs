//! The mesh a bake runs on, and the *bake points* transfer is computed at.
//!
//! A [`BakeMesh`] holds f32 positions, triangle indices, optional normals (per vertex, or per face
//! corner for assets with split / faceVarying normals) and an [`Albedo`] (constant, per vertex or
//! per face; grey or RGB). [`BakeMesh::from_parts`] validates everything up front so that the bake
//! itself never sees NaN or out-of-range data.
//!
//! Transfer is computed at *bake points*: one per vertex, except where the asset splits a vertex
//! (its face corners carry different normals, or different per-face albedo): then one point per
//! distinct (vertex, normal, albedo) at that vertex. [`BakePoints::corner_points`] maps every face
//! corner to its point, so transfer is per face corner exactly where the asset needs it and per
//! vertex everywhere else.

use crate::bake::error::{BakeError, MeshError, NormalAt};
use glam::DVec3;

/// Surface albedo (diffuse reflectance in `[0, 1]` per channel). Grey when every value has equal
/// channels; then the bake produces scalar (not RGB) transfer.
#[derive(Debug, Clone, PartialEq)]
pub enum Albedo {
    /// One value for the whole mesh.
    Constant([f64; 3]),
    /// One value per vertex (length = vertex count).
    PerVertex(Vec<[f64; 3]>),
    /// One value per triangle (length = triangle count).
    PerFace(Vec<[f64; 3]>),
}

impl Albedo {
    /// A constant grey albedo.
    pub fn grey(rho: f64) -> Self {
        Albedo::Constant([rho; 3])
    }

    fn values(&self) -> &[[f64; 3]] {
        match self {
            Albedo::Constant(c) => std::slice::from_ref(c),
            Albedo::PerVertex(v) | Albedo::PerFace(v) => v,
        }
    }

    /// True if every value has equal R, G and B (scalar transfer suffices).
    pub fn is_grey(&self) -> bool {
        self.values().iter().all(|c| c[0] == c[1] && c[1] == c[2])
    }

    /// True if every value is zero (no interreflection, and zero diffuse transfer).
    pub fn is_zero(&self) -> bool {
        self.values().iter().all(|c| c.iter().all(|&x| x == 0.0))
    }

    /// Largest channel value anywhere (bounds the contraction factor of the bounce operator).
    pub fn max_channel(&self) -> f64 {
        self.values()
            .iter()
            .flat_map(|c| c.iter().copied())
            .fold(0.0, f64::max)
    }
}

/// Normals supplied with the asset.
#[derive(Debug, Clone, PartialEq)]
pub enum Normals {
    /// None: area-weighted vertex normals are computed from the triangles.
    Computed,
    /// One normal per vertex.
    PerVertex(Vec<[f32; 3]>),
    /// One normal per face corner (faceVarying), `[triangle][corner]`.
    PerCorner(Vec<[[f32; 3]; 3]>),
}

/// A validated triangle mesh with normals and albedo.
#[derive(Debug, Clone)]
pub struct BakeMesh {
    positions: Vec<[f32; 3]>,
    indices: Vec<[u32; 3]>,
    normals: Normals,
    albedo: Albedo,
}

/// Corner normals closer than this (Euclidean distance of the unit vectors, about 0.006 degrees)
/// count as the same normal: exporters write shared normals with rounding noise.
pub const SPLIT_NORMAL_TOLERANCE: f64 = 1e-4;

impl BakeMesh {
    /// Builds and validates a mesh. Errors name the offending element: a non-finite position,
    /// an index out of range, a normal that is zero or non-finite, an albedo outside `[0, 1]` or
    /// non-finite, or a per-vertex/per-face array of the wrong length.
    pub fn from_parts(
        positions: Vec<[f32; 3]>,
        indices: Vec<[u32; 3]>,
        normals: Normals,
        albedo: Albedo,
    ) -> Result<Self, BakeError> {
        if positions.len() > u32::MAX as usize {
            return Err(MeshError::TooManyVertices {
                vertices: positions.len(),
            }
            .into());
        }
        if let Some((vertex, p)) = positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|x| x.is_finite()))
        {
            return Err(MeshError::NonFinitePosition {
                vertex,
                position: *p,
            }
            .into());
        }
        let nv = positions.len();
        for (triangle, tri) in indices.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= nv) {
                return Err(MeshError::IndexOutOfRange {
                    triangle,
                    index,
                    vertices: nv,
                }
                .into());
            }
        }
        let check_normal = |at: NormalAt, n: &[f32; 3]| -> Result<(), MeshError> {
            let ok = n.iter().all(|x| x.is_finite()) && n.iter().any(|&x| x != 0.0);
            if ok {
                Ok(())
            } else {
                Err(MeshError::BadNormal { at, normal: *n })
            }
        };
        match &normals {
            Normals::Computed => {}
            Normals::PerVertex(ns) => {
                if ns.len() != nv {
                    return Err(MeshError::VertexNormalCount {
                        got: ns.len(),
                        expected: nv,
                    }
                    .into());
                }
                for (i, n) in ns.iter().enumerate() {
                    check_normal(NormalAt::Vertex(i), n)?;
                }
            }
            Normals::PerCorner(ns) => {
                if ns.len() != indices.len() {
                    return Err(MeshError::CornerNormalCount {
                        got: ns.len(),
                        expected: indices.len(),
                    }
                    .into());
                }
                for (triangle, c) in ns.iter().enumerate() {
                    for (corner, n) in c.iter().enumerate() {
                        check_normal(NormalAt::Corner { triangle, corner }, n)?;
                    }
                }
            }
        }
        let (kind, expected) = match &albedo {
            Albedo::Constant(_) => ("constant", 1),
            Albedo::PerVertex(_) => ("per-vertex", nv),
            Albedo::PerFace(_) => ("per-face", indices.len()),
        };
        if albedo.values().len() != expected {
            return Err(MeshError::AlbedoCount {
                kind,
                got: albedo.values().len(),
                expected,
            }
            .into());
        }
        if let Some((index, c)) = albedo
            .values()
            .iter()
            .enumerate()
            .find(|(_, c)| !c.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)))
        {
            return Err(MeshError::BadAlbedo {
                kind,
                index,
                value: *c,
            }
            .into());
        }
        Ok(BakeMesh {
            positions,
            indices,
            normals,
            albedo,
        })
    }

    /// Vertex positions.
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }

    /// Triangle vertex indices.
    pub fn indices(&self) -> &[[u32; 3]] {
        &self.indices
    }

    /// The normals as supplied.
    pub fn normals(&self) -> &Normals {
        &self.normals
    }

    /// The albedo.
    pub fn albedo(&self) -> &Albedo {
        &self.albedo
    }

    /// The surface's area: the sum of its triangles' areas.
    pub fn area(&self) -> f64 {
        self.indices
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|i| dvec(self.positions[i as usize]));
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// The triangles in the form tracers are built from.
    pub fn triangles(&self) -> crate::tracer::Triangles<'_> {
        crate::tracer::Triangles {
            positions: &self.positions,
            indices: &self.indices,
        }
    }

    /// Area-weighted vertex normals (the sum of the un-normalised face normals `e1 × e2` of the
    /// faces around the vertex, normalised), in f64. `None` for vertices with no face of non-zero
    /// area (isolated vertices): they have no tangent plane and get zero transfer.
    pub fn area_weighted_normals(&self) -> Vec<Option<DVec3>> {
        let mut acc = vec![DVec3::ZERO; self.positions.len()];
        for tri in &self.indices {
            let [a, b, c] = tri.map(|i| dvec(self.positions[i as usize]));
            let n = (b - a).cross(c - a);
            for &i in tri {
                acc[i as usize] += n;
            }
        }
        acc.into_iter().map(unit).collect()
    }

    /// The bake points: where transfer is computed, with their normals and albedo.
    pub fn bake_points(&self) -> BakePoints {
        let nv = self.positions.len();
        let face_albedo = matches!(self.albedo, Albedo::PerFace(_));
        let vertex_albedo = |v: usize| match &self.albedo {
            Albedo::Constant(c) => *c,
            Albedo::PerVertex(a) => a[v],
            Albedo::PerFace(_) => unreachable!("per-face albedo is read per corner"),
        };
        let per_corner_normals = matches!(self.normals, Normals::PerCorner(_));
        if !per_corner_normals && !face_albedo {
            // One point per vertex.
            let normals: Vec<Option<DVec3>> = match &self.normals {
                Normals::PerVertex(ns) => ns.iter().map(|n| unit(dvec(*n))).collect(),
                _ => self.area_weighted_normals(),
            };
            return BakePoints {
                vertex: (0..nv as u32).collect(),
                normal: normals,
                albedo: (0..nv).map(vertex_albedo).collect(),
                corner_points: self.indices.clone(),
                split_vertices: 0,
            };
        }
        // Corner-wise: cluster the corners of each vertex by (normal, albedo).
        let vertex_normals = match &self.normals {
            Normals::PerVertex(ns) => ns.iter().map(|n| unit(dvec(*n))).collect(),
            Normals::Computed => self.area_weighted_normals(),
            Normals::PerCorner(_) => Vec::new(),
        };
        let corner = |t: usize, k: usize| -> (Option<DVec3>, [f64; 3]) {
            let v = self.indices[t][k] as usize;
            let n = match &self.normals {
                Normals::PerCorner(ns) => unit(dvec(ns[t][k])),
                _ => vertex_normals[v],
            };
            let a = match &self.albedo {
                Albedo::PerFace(a) => a[t],
                _ => vertex_albedo(v),
            };
            (n, a)
        };
        // Points of each vertex, in order of first appearance (deterministic).
        let mut per_vertex: Vec<Vec<u32>> = vec![Vec::new(); nv];
        let mut pts = BakePoints {
            vertex: Vec::new(),
            normal: Vec::new(),
            albedo: Vec::new(),
            corner_points: vec![[0; 3]; self.indices.len()],
            split_vertices: 0,
        };
        for t in 0..self.indices.len() {
            for k in 0..3 {
                let v = self.indices[t][k] as usize;
                let (n, a) = corner(t, k);
                let same = |p: u32| {
                    let p = p as usize;
                    pts.albedo[p] == a
                        && match (pts.normal[p], n) {
                            (Some(x), Some(y)) => (x - y).length() <= SPLIT_NORMAL_TOLERANCE,
                            (None, None) => true,
                            _ => false,
                        }
                };
                let found = per_vertex[v].iter().copied().find(|&p| same(p));
                let p = found.unwrap_or_else(|| {
                    let p = pts.vertex.len() as u32;
                    pts.vertex.push(v as u32);
                    pts.normal.push(n);
                    pts.albedo.push(a);
                    per_vertex[v].push(p);
                    p
                });
                pts.corner_points[t][k] = p;
            }
        }
        // Unreferenced vertices keep a point each so that per-vertex output stays complete.
        for (v, pv) in per_vertex.iter_mut().enumerate() {
            if pv.is_empty() {
                let p = pts.vertex.len() as u32;
                pts.vertex.push(v as u32);
                pts.normal.push(vertex_normals.get(v).copied().flatten());
                pts.albedo.push(if face_albedo {
                    [0.0; 3]
                } else {
                    vertex_albedo(v)
                });
                pv.push(p);
            }
        }
        pts.split_vertices = per_vertex.iter().filter(|p| p.len() > 1).count();
        pts
    }
}

/// Where transfer is computed (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct BakePoints {
    /// Source vertex of each point.
    pub vertex: Vec<u32>,
    /// Unit normal of each point; `None` where no normal is defined (isolated vertex).
    pub normal: Vec<Option<DVec3>>,
    /// Albedo of each point.
    pub albedo: Vec<[f64; 3]>,
    /// Point of every face corner, `[triangle][corner]`. Equal to the index array when no vertex
    /// is split.
    pub corner_points: Vec<[u32; 3]>,
    /// Number of vertices split into more than one point.
    pub split_vertices: usize,
}

impl BakePoints {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.vertex.len()
    }

    /// True if there are no points.
    pub fn is_empty(&self) -> bool {
        self.vertex.is_empty()
    }
}

pub(crate) fn dvec(p: [f32; 3]) -> DVec3 {
    DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

fn unit(v: DVec3) -> Option<DVec3> {
    let l = v.length();
    (l > 0.0 && l.is_finite()).then(|| v / l)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        (
            vec![[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn validation_names_the_problem() {
        let (mut p, i) = quad();
        p[2][1] = f32::NAN;
        let e =
            BakeMesh::from_parts(p, i.clone(), Normals::Computed, Albedo::grey(0.5)).unwrap_err();
        assert!(e.to_string().contains("vertex 2"), "{e}");
        let (p, mut i) = quad();
        i[1][2] = 9;
        let e = BakeMesh::from_parts(p, i, Normals::Computed, Albedo::grey(0.5)).unwrap_err();
        assert!(
            e.to_string().contains("triangle 1") && e.to_string().contains("9"),
            "{e}"
        );
        let (p, i) = quad();
        let e = BakeMesh::from_parts(p.clone(), i.clone(), Normals::Computed, Albedo::grey(1.5))
            .unwrap_err();
        assert!(e.to_string().contains("albedo"), "{e}");
        let e = BakeMesh::from_parts(
            p,
            i,
            Normals::PerVertex(vec![[0., 0., 1.]; 3]),
            Albedo::grey(0.5),
        )
        .unwrap_err();
        assert!(e.to_string().contains("3 vertex normals for 4"), "{e}");
    }

    #[test]
    fn area_weighted_normals_and_no_split() {
        let (p, i) = quad();
        let m = BakeMesh::from_parts(p, i, Normals::Computed, Albedo::grey(0.5)).unwrap();
        for n in m.area_weighted_normals() {
            assert_eq!(n, Some(DVec3::Z));
        }
        let pts = m.bake_points();
        assert_eq!(pts.len(), 4);
        assert_eq!(pts.corner_points, m.indices());
        assert_eq!(pts.split_vertices, 0);
    }

    #[test]
    fn per_face_albedo_splits_shared_vertices() {
        let (p, i) = quad();
        let m = BakeMesh::from_parts(
            p,
            i,
            Normals::Computed,
            Albedo::PerFace(vec![[0.2; 3], [0.8; 3]]),
        )
        .unwrap();
        let pts = m.bake_points();
        // Vertices 0 and 2 are shared by faces of different albedo.
        assert_eq!((pts.len(), pts.split_vertices), (6, 2));
        for (t, a) in [(0, 0.2), (1, 0.8)] {
            for &q in &pts.corner_points[t] {
                assert_eq!(pts.albedo[q as usize], [a; 3]);
            }
        }
    }

    #[test]
    fn split_normals_are_detected() {
        // A folded quad: corners of the two faces on the shared edge carry different normals.
        let (p, i) = quad();
        let a = [0.0, 0.0, 1.0];
        let b = [0.0, 0.6, 0.8];
        // Face 0 all `a`; face 1 uses `b` at vertices 0 and 2 (shared), and `b` at 3.
        let ns = Normals::PerCorner(vec![[a, a, a], [b, b, b]]);
        let m = BakeMesh::from_parts(p.clone(), i.clone(), ns, Albedo::grey(0.5)).unwrap();
        let pts = m.bake_points();
        assert_eq!(pts.split_vertices, 2, "vertices 0 and 2 are split");
        assert_eq!(pts.len(), 6);
        assert_eq!(pts.corner_points[0], [0, 1, 2]);
        assert_eq!(pts.corner_points[1], [3, 4, 5]);
        // Normals equal up to rounding noise do not split.
        let a2 = [0.0, 1e-6, 1.0];
        let ns = Normals::PerCorner(vec![[a, a, a], [a2, a2, a]]);
        let m = BakeMesh::from_parts(p, i, ns, Albedo::grey(0.5)).unwrap();
        assert_eq!(m.bake_points().split_vertices, 0);
        assert_eq!(m.bake_points().len(), 4);
    }
}
