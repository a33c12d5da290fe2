//! glTF vertices from baked prims: one vertex per distinct (point, transfer element, normal, UV)
//! of the triangle corners, in first-use order (module docs of [`super`]).

use super::GltfMesh;
use crate::usd::primvars::Interpolation;
use crate::usd::transfer_primvars::TransferPrimvars;
use crate::usd::{MeshNormals, MeshUv, SourceMesh};
use glam::DVec3;
use std::collections::HashMap;

/// Corner-indexed geometry and per-element transfer (the preview's layout,
/// `prt_core::preview::Baked`): what `prtbake view` draws of a baked USD layer.
pub struct CornerMesh<'a> {
    pub name: &'a str,
    pub positions: &'a [[f32; 3]],
    pub triangles: &'a [[u32; 3]],
    /// Unit normal of every triangle corner.
    pub corner_normals: &'a [[[f32; 3]; 3]],
    /// Transfer element of every triangle corner.
    pub corner_elem: &'a [[u32; 3]],
    /// `[element][channel][coefficient]`.
    pub transfer: &'a [f32],
    /// `channels · bands²`.
    pub stride: usize,
    pub error: Option<&'a [f32]>,
}

/// The glTF mesh of a [`CornerMesh`] (no UVs).
pub fn from_corners(c: &CornerMesh<'_>) -> GltfMesh {
    let mut v = Vertices::new(c.stride, c.error.is_some());
    let triangles = (0..c.triangles.len())
        .map(|t| {
            std::array::from_fn(|k| {
                let (p, e, n) = (
                    c.triangles[t][k],
                    c.corner_elem[t][k],
                    c.corner_normals[t][k],
                );
                let key = [p, e, n[0].to_bits(), n[1].to_bits(), n[2].to_bits()];
                v.get(key, || Corner {
                    position: c.positions[p as usize],
                    normal: n,
                    uv: None,
                    transfer: &c.transfer[e as usize * c.stride..(e as usize + 1) * c.stride],
                    error: c.error.map(|x| x[e as usize]),
                })
            })
        })
        .collect();
    v.finish(c.name, triangles, "vertex")
}

/// The glTF mesh of prim `m` with its transfer primvars `pv`: split where the transfer is
/// `faceVarying`, the normals are per face-vertex, or the UVs are (module docs of [`super`]).
/// Without authored normals, area-weighted vertex normals, as the bake computes them.
pub fn from_prim(m: &SourceMesh, pv: &TransferPrimvars) -> GltfMesh {
    let stride = pv.transfer.channels() * pv.transfer.coefficients();
    let computed = matches!(m.normals, MeshNormals::None).then(|| area_normals(m));
    let mut v = Vertices::new(stride, pv.error.is_some());
    let triangles = (0..m.triangles.len())
        .map(|t| {
            std::array::from_fn(|k| {
                let (p, fv) = (m.triangles[t][k], m.triangle_corners[t][k]);
                let e = match pv.interpolation {
                    Interpolation::Vertex => p,
                    Interpolation::FaceVarying => fv,
                };
                let (nk, normal) = match (&m.normals, &computed) {
                    (MeshNormals::Vertex(n), _) => (p, n[p as usize]),
                    (MeshNormals::Corner(n), _) => (fv, n[fv as usize]),
                    (MeshNormals::None, Some(c)) => (p, c[p as usize]),
                    (MeshNormals::None, None) => (p, [0.0, 0.0, 1.0]),
                };
                let (uk, uv) = match &m.uv {
                    MeshUv::None => (0, None),
                    MeshUv::Vertex(u) => (p, Some(u[p as usize])),
                    MeshUv::Corner(u) => (fv, Some(u[fv as usize])),
                };
                let n = unit(normal);
                v.get([p, e, nk, uk, 0], || Corner {
                    position: m.positions[p as usize],
                    normal: n,
                    uv: uv.map(|[s, t]| [s, 1.0 - t]),
                    transfer: pv.transfer.point(e as usize),
                    error: pv.error.as_ref().map(|x| x[e as usize]),
                })
            })
        })
        .collect();
    let interp = match pv.interpolation {
        Interpolation::Vertex => "vertex",
        Interpolation::FaceVarying => "faceVarying",
    };
    v.finish(&m.path, triangles, interp)
}

/// What one glTF vertex holds.
struct Corner<'a> {
    position: [f32; 3],
    normal: [f32; 3],
    uv: Option<[f32; 2]>,
    transfer: &'a [f32],
    error: Option<f32>,
}

/// The vertices gathered so far, deduplicated by key.
struct Vertices {
    index: HashMap<[u32; 5], u32>,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uv: Vec<[f32; 2]>,
    any_uv: bool,
    transfer: Vec<f32>,
    error: Option<Vec<f32>>,
    stride: usize,
}

impl Vertices {
    fn new(stride: usize, error: bool) -> Self {
        Vertices {
            index: HashMap::new(),
            positions: Vec::new(),
            normals: Vec::new(),
            uv: Vec::new(),
            any_uv: false,
            transfer: Vec::new(),
            error: error.then(Vec::new),
            stride,
        }
    }

    /// The vertex of `key`, added from `corner` when new.
    fn get<'a>(&mut self, key: [u32; 5], corner: impl FnOnce() -> Corner<'a>) -> u32 {
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let c = corner();
        let i = self.positions.len() as u32;
        self.positions.push(c.position);
        self.normals.push(c.normal);
        self.any_uv |= c.uv.is_some();
        self.uv.push(c.uv.unwrap_or([0.0; 2]));
        debug_assert_eq!(c.transfer.len(), self.stride);
        self.transfer.extend_from_slice(c.transfer);
        if let (Some(e), Some(x)) = (self.error.as_mut(), c.error) {
            e.push(x);
        }
        self.index.insert(key, i);
        i
    }

    fn finish(self, name: &str, triangles: Vec<[u32; 3]>, interpolation: &str) -> GltfMesh {
        GltfMesh {
            name: name.to_string(),
            positions: self.positions,
            normals: self.normals,
            uv: self.any_uv.then_some(self.uv),
            triangles,
            transfer: self.transfer,
            error: self.error,
            interpolation: interpolation.to_string(),
        }
    }
}

/// `n` normalised in f64 (glTF requires unit normals), `+z` for a zero or non-finite one.
fn unit(n: [f32; 3]) -> [f32; 3] {
    let v = DVec3::from(n.map(f64::from));
    match v.try_normalize() {
        Some(u) => u.as_vec3().to_array(),
        None => [0.0, 0.0, 1.0],
    }
}

/// Area-weighted vertex normals of `m` (`+z` where a vertex has none).
fn area_normals(m: &SourceMesh) -> Vec<[f32; 3]> {
    let mut acc = vec![DVec3::ZERO; m.positions.len()];
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| DVec3::from(m.positions[i as usize].map(f64::from)));
        let n = (b - a).cross(c - a);
        for &i in t {
            acc[i as usize] += n;
        }
    }
    acc.into_iter()
        .map(|n| n.try_normalize().unwrap_or(DVec3::Z).as_vec3().to_array())
        .collect()
}

/// What the export records beside the meshes (`extras.prtbake`, module docs of [`super`]).
pub struct ExportInfo<'a> {
    pub bands: usize,
    pub kind: &'a str,
    pub basis: &'a str,
    pub frame: &'a str,
    pub probe: &'a str,
    pub probe_sh: &'a [[f64; 3]],
    pub generator: &'a str,
}

/// The glTF asset of a bake: every prim of `scene` that `prims` (the bake split per prim,
/// `crate::asset::split`) gives transfer, in scene order.
pub fn from_bake(
    scene: &crate::usd::Scene,
    prims: &[crate::usd::write::PrimTransfer],
    info: &ExportInfo<'_>,
) -> super::GltfAsset {
    let meshes: Vec<GltfMesh> = prims
        .iter()
        .filter_map(|p| {
            let m = scene.meshes.iter().find(|m| m.path == p.path)?;
            Some(from_prim(m, &p.primvars))
        })
        .collect();
    let channels = prims.first().map_or(1, |p| p.primvars.channels());
    super::GltfAsset {
        meshes,
        bands: info.bands,
        channels,
        kind: info.kind.to_string(),
        up_axis: if scene.up_axis.eq_ignore_ascii_case("z") {
            "Z"
        } else {
            "Y"
        }
        .to_string(),
        basis: info.basis.to_string(),
        frame: info.frame.to_string(),
        probe: info.probe.to_string(),
        probe_sh: info.probe_sh.to_vec(),
        generator: info.generator.to_string(),
    }
}
