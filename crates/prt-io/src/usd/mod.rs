//! USD: scenes in, transfer primvars out.
//!
//! - The [`Scene`] model (this module): every mesh of an asset with the topology the USD writer
//!   needs to put results back per original point or per original face-vertex. [`read_scene`]
//!   (and [`read_scene_with`], which takes [`ReadOptions`]) dispatches by extension: USD
//!   (`.usd`, `.usda`, `.usdc`, `.usdz`, through the pure-Rust `openusd` crate 0.6.0) goes
//!   through [`guard`] (checks of usda text openusd does not survive) then `read` (under
//!   [`crate::guarded`]); the single-mesh formats of [`crate::mesh`] (OBJ, OFF, PLY) become one
//!   prim `/Root/Mesh`.
//! - `read` (private) reads a stage's meshes, with `xform` (xformOp composition to stage space),
//!   `attr` (typed attribute values and primvars) and [`material`] (the bound material's
//!   albedo, and its sampling).
//! - [`primvars`]: the output contract (primvar names, layouts, customData) that engines read.
//! - [`write`](mod@write): the transfer primvars (and, for per-texel bakes, the transfer material of
//!   `shading`) as a `.usda` layer, [`usdc`]: the same layer as a binary
//!   `.usdc` crate file; [`layer_files`]: the texture files an earlier prtbake layer names;
//!   [`prt_read`]: such a layer read back, with [`prt_texture`], the
//!   per-texel transfer material bound to each baked prim.
//!
//! USD reading specifics:
//! - Every `Mesh` prim at or under the default prim (or the whole stage if none is set), or at or
//!   under the selected prim path, that the default traversal predicate visits (active, loaded, defined,
//!   non-abstract), instance proxies included: the meshes of every instance of an instanceable
//!   prim are read in their own placement and flagged [`SourceMesh::instance_proxy`] (they shadow
//!   the rest of the scene like any mesh; see the USD writer for where their transfer goes).
//! - Points are taken to *stage space*: the prim's `xformOpOrder` and those of its ancestors are
//!   composed (up to a `!resetXformStack!`), at the default time (the first time sample when only
//!   samples are authored). Normals go through the inverse transpose.
//! - `upAxis` and `metersPerUnit` are reported and carried into the output layer, not applied:
//!   the SH basis is a function of directions in the asset's own (stage) space with z as the polar
//!   axis whatever `upAxis` says (the convention of prt-core's `sh` module: real orthonormal SH,
//!   Condon-Shortley phase, `theta` measured from +z), and distances do not enter transfer
//!   (shadowing and interreflection are scale-invariant, and ray offsets are relative to the
//!   scene's extent). Rotating a y-up asset to z-up would change the coefficients a renderer
//!   reading them in stage space gets, so the points stay in stage units and axes.
//! - n-gons: [`crate::mesh::triangulate`], the triangulator of every format (a fan when the
//!   polygon is convex, ear clipping otherwise, in the plane of its Newell normal). Faces with
//!   fewer than 3 vertices are skipped (counted).
//! - Normals: `primvars:normals` (preferred, may be indexed) or `normals`, interpolation `vertex`,
//!   `varying` (same as vertex on a mesh), `faceVarying` or `uniform`; anything else is ignored with a
//!   warning and normals are computed.
//! - `primvars:displayColor` as albedo where authored: `constant`, `uniform` (per face), `vertex`,
//!   `varying`, `faceVarying` (averaged over each face's corners: the bake takes one albedo per
//!   face or per vertex). Values are clamped to `[0, 1]` (clamped count reported); non-finite
//!   ones are data errors.
//! - Texture coordinates (for texture-space baking): the primvar named by
//!   [`ReadOptions::uv_primvar`] (`primvars:st` by default), `texCoord2f[]`, `float2[]`,
//!   `texCoord2d[]`/`double2[]` or `texCoord2h[]`/`half2[]`, may be indexed (`:indices`), read as
//!   authored (no flip of t). Interpolation `vertex` or `varying` gives [`MeshUv::Vertex`],
//!   `faceVarying` gives [`MeshUv::Corner`] (per original face-vertex, like corner normals;
//!   [`SourceMesh::triangle_uvs`] gives them per triangle corner). `constant`, `uniform` (or an
//!   unknown token) cannot map a texture onto a surface: ignored with a warning. Not authored:
//!   [`MeshUv::None`], no error (whoever needs UVs says so). A length that does not match the
//!   interpolation, non-finite values, a non-2-vector type or an index out of range are data
//!   errors naming the prim and the primvar. An empty `uv_primvar` reads no UVs. OBJ `vt` and
//!   PLY UVs: [`crate::mesh`].
//! - Material albedo ([`material`] for the full rules): the `material:binding` of the mesh or of
//!   its nearest ancestor (allPurpose; `material:binding:preview` only when no prim of the chain
//!   has an allPurpose one; collection bindings and binding strength are not modelled), its
//!   Material's `outputs:surface` to a `UsdPreviewSurface`, whose `inputs:diffuseColor` is a
//!   constant (authored or the 0.18 fallback) or a `UsdUVTexture` (file, wrap modes, colour
//!   space, scale and bias, its UV primvar through a `UsdPrimvarReader_float2`, read like the
//!   mesh's own UV set): [`SourceMesh::material`]. Texture paths are anchored to the layer that
//!   authored them. Any other network is a warning and no material albedo (the mesh keeps its
//!   `displayColor`). Textures are read when the albedo is used ([`MaterialAlbedo::load`]).
//!   `GeomSubset` children of family `materialBind` bind faces to materials of their own
//!   ([`SourceMesh::subsets`], per-face albedo in the bake); what cannot be honoured warns.
//! - Colours (`displayColor`, `diffuseColor`, texture texels) must be finite: `inf` or `nan` is
//!   a data error naming the file, the prim and the attribute; finite values outside `[0, 1]`
//!   are clamped with a count in the warnings.
//! - Prim names may be UTF-8 identifiers (`Würfel`, `立方体`), as USD 24+ accepts them.
//!
//! Limitations of openusd 0.6.0 surface as errors naming the file and the reader.

mod attr;
pub mod guard;
pub mod layer_files;
mod layer_model;
mod layer_tree;
pub mod material;
mod mesh_primvars;
pub mod primvars;
pub mod prior_bake;
pub mod prt_read;
pub mod prt_texture;
mod read;
mod shade_model;
mod shading;
pub mod shading_mtlx;
mod supersede;
pub mod transfer_primvars;
mod usda_text;
pub mod usdc;
mod vector_primvars;
pub mod write;
mod xform;

use crate::IoError;
pub use material::{LoadedAlbedo, MaterialAlbedo, MaterialColor, MaterialTexture, SubsetMaterial};
use std::path::Path;

/// Normals of one mesh.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshNormals {
    /// None authored: the bake computes area-weighted vertex normals.
    None,
    /// One per point.
    Vertex(Vec<[f32; 3]>),
    /// One per original face-vertex (length = `face_vertex_indices.len()`).
    Corner(Vec<[f32; 3]>),
}

/// Albedo authored with one mesh (USD `displayColor`).
#[derive(Debug, Clone, PartialEq)]
pub enum MeshAlbedo {
    /// Not authored: the bake's `--albedo` applies.
    None,
    Constant([f64; 3]),
    /// One per point.
    Vertex(Vec<[f64; 3]>),
    /// One per original face (length = `face_vertex_counts.len()`).
    Face(Vec<[f64; 3]>),
}

/// Texture coordinates of one mesh (module docs: "Texture coordinates").
#[derive(Debug, Clone, PartialEq)]
pub enum MeshUv {
    /// None read (not authored, or ignored with a warning).
    None,
    /// One per point.
    Vertex(Vec<[f32; 2]>),
    /// One per original face-vertex (length = `face_vertex_indices.len()`).
    Corner(Vec<[f32; 2]>),
}

/// One mesh of a scene, in stage space, with its original topology.
#[derive(Debug, Clone)]
pub struct SourceMesh {
    /// USD prim path (`/World/Bunny`), or `/Root/Mesh` for non-USD inputs.
    pub path: String,
    /// Points in stage space (the prim's world transform applied).
    pub positions: Vec<[f32; 3]>,
    /// The original polygon sizes and face-vertex indices (USD `faceVertexCounts/Indices`).
    pub face_vertex_counts: Vec<u32>,
    pub face_vertex_indices: Vec<u32>,
    /// Triangles (indices into `positions`).
    pub triangles: Vec<[u32; 3]>,
    /// For every triangle corner, the original face-vertex it came from (index into
    /// `face_vertex_indices`): faceVarying output is written per original face-vertex through it.
    pub triangle_corners: Vec<[u32; 3]>,
    pub normals: MeshNormals,
    pub albedo: MeshAlbedo,
    /// The mesh is an instance proxy: a descendant of an instanceable prim, whose geometry is
    /// the instance's shared prototype placed by the instance's transform. USD ignores opinions
    /// authored at proxy paths (every instance shares the prototype), so an override layer
    /// cannot give one instance its own primvars.
    pub instance_proxy: bool,
    /// Texture coordinates, as authored (module docs).
    pub uv: MeshUv,
    /// The name of the UV set read (`st`, or `vt`, `s,t`, `texcoord` for OBJ/PLY); empty when
    /// `uv` is [`MeshUv::None`].
    pub uv_name: String,
    /// The albedo of the bound material (module docs: "Material albedo"); `None` without a
    /// binding, for a network this reader does not model (with a warning), and for non-USD
    /// inputs.
    pub material: Option<MaterialAlbedo>,
    /// The `materialBind` `GeomSubset`s binding faces to a material other than the mesh's
    /// (module docs: "Material albedo"), in namespace order, no face in two; empty for non-USD
    /// inputs. Faces in none take [`Self::material`] (else `albedo`, else the default).
    pub subsets: Vec<SubsetMaterial>,
}

impl SourceMesh {
    /// The original face of every triangle (an index into `face_vertex_counts`).
    pub fn triangle_faces(&self) -> Vec<u32> {
        let mut corner_face = Vec::with_capacity(self.face_vertex_indices.len());
        for (f, &k) in self.face_vertex_counts.iter().enumerate() {
            corner_face.extend(std::iter::repeat_n(f as u32, k as usize));
        }
        self.triangle_corners
            .iter()
            .map(|c| corner_face[c[0] as usize])
            .collect()
    }

    /// For every original face, the index into [`Self::subsets`] of the subset binding it, if
    /// any.
    pub fn face_subsets(&self) -> Vec<Option<usize>> {
        let mut out = vec![None; self.face_vertex_counts.len()];
        for (k, s) in self.subsets.iter().enumerate() {
            for &f in &s.faces {
                out[f as usize] = Some(k);
            }
        }
        out
    }

    /// The UVs of every triangle's corners (in [`Self::triangles`] order): per point through
    /// `triangles`, per face-vertex through `triangle_corners`. None without UVs. The readers
    /// guarantee the lengths of [`MeshUv`]; a hand-built mesh breaking them panics here.
    pub fn triangle_uvs(&self) -> Option<Vec<[[f32; 2]; 3]>> {
        match &self.uv {
            MeshUv::None => None,
            MeshUv::Vertex(v) => Some(
                self.triangles
                    .iter()
                    .map(|t| t.map(|i| v[i as usize]))
                    .collect(),
            ),
            MeshUv::Corner(c) => Some(
                self.triangle_corners
                    .iter()
                    .map(|t| t.map(|k| c[k as usize]))
                    .collect(),
            ),
        }
    }
}

/// How [`read_scene_with`] reads an asset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// A prim path selecting a USD prim subtree (an input error for other formats).
    pub prim: Option<String>,
    /// The UV primvar of USD meshes, without the `primvars:` prefix (`st`); empty reads none.
    /// OBJ and PLY have one UV set each, read whatever this says.
    pub uv_primvar: String,
    /// Also read what an earlier bake authored in the stage ([`Scene::prior_bake`]), from the
    /// stage this read opens: a rebake's layer needs it, and the stage is then opened once.
    pub prior_bake: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            prim: None,
            uv_primvar: "st".into(),
            prior_bake: false,
        }
    }
}

/// Everything read from an asset.
#[derive(Debug, Clone)]
pub struct Scene {
    pub meshes: Vec<SourceMesh>,
    /// True for USD inputs (the output may then be an override layer).
    pub is_usd: bool,
    /// Stage `upAxis` ("Y" when unauthored, USD's fallback), `metersPerUnit` (0.01 fallback).
    pub up_axis: String,
    pub meters_per_unit: f64,
    /// Stage `defaultPrim`, if authored.
    pub default_prim: Option<String>,
    /// Things the user should know (skipped faces, ignored normals, clamped colours).
    pub warnings: Vec<String>,
    /// The files the scene was read from: the asset and, for USD, every layer file the stage
    /// composes (an output must never overwrite one of them).
    pub layers: Vec<std::path::PathBuf>,
    /// With [`ReadOptions::prior_bake`], for USD: what an earlier bake authored in the whole
    /// composed stage (not only the `prim` subtree; [`prior_bake`]). Else empty.
    pub prior_bake: prior_bake::PriorBake,
}

/// File extensions read as USD.
pub fn is_usd_path(path: &Path) -> bool {
    let ext = crate::lowercase_extension(path);
    matches!(ext.as_str(), "usd" | "usda" | "usdc" | "usdz")
}

/// Reads every mesh of `path` (USD, OBJ, OFF, PLY). `prim`, a prim path, selects a USD prim
/// subtree (an input error for other formats). The default [`ReadOptions`] otherwise (UVs from
/// `primvars:st`).
pub fn read_scene(path: &Path, prim: Option<&str>) -> Result<Scene, IoError> {
    read_scene_with(
        path,
        &ReadOptions {
            prim: prim.map(str::to_string),
            ..ReadOptions::default()
        },
    )
}

/// Reads every mesh of `path` (USD, OBJ, OFF, PLY) as `opts` says.
pub fn read_scene_with(path: &Path, opts: &ReadOptions) -> Result<Scene, IoError> {
    let prim = opts.prim.as_deref();
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    if is_usd_path(path) {
        let head = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
        if head.starts_with(b"#usda") {
            guard::check_usda_text(&head).map_err(|m| IoError::input(path, m))?;
        }
        return crate::guarded(path, "USD reader (openusd 0.6.0)", || {
            read::read_usd(path, opts)
        });
    }
    if prim.is_some() {
        return Err(IoError::input(
            path,
            "a prim path applies to USD assets only",
        ));
    }
    let m = crate::mesh::read_mesh(path)?;
    Ok(Scene {
        meshes: vec![from_triangles("/Root/Mesh", m)],
        is_usd: false,
        up_axis: "Z".into(),
        meters_per_unit: 1.0,
        default_prim: Some("Root".into()),
        warnings: Vec::new(),
        layers: vec![path.to_path_buf()],
        prior_bake: prior_bake::PriorBake::default(),
    })
}

/// Wraps a triangle mesh (OBJ/OFF/PLY) as a [`SourceMesh`] whose faces are its triangles (corner
/// k of triangle t is face-vertex 3t+k, so corner UVs and normals keep their order). Corner UVs
/// are taken over vertex UVs when a file has both.
pub fn from_triangles(path: &str, m: crate::mesh::MeshData) -> SourceMesh {
    let nt = m.indices.len();
    let uv = match (m.corner_uvs, m.vertex_uvs) {
        (Some(c), _) => MeshUv::Corner(c),
        (None, Some(v)) => MeshUv::Vertex(v),
        (None, None) => MeshUv::None,
    };
    let uv_name = if uv == MeshUv::None {
        String::new()
    } else {
        m.uv_name
    };
    SourceMesh {
        path: path.into(),
        positions: m.positions,
        face_vertex_counts: vec![3; nt],
        face_vertex_indices: m.indices.iter().flatten().copied().collect(),
        triangle_corners: (0..nt as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect(),
        triangles: m.indices,
        normals: match m.corner_normals {
            Some(n) => MeshNormals::Corner(n),
            None => MeshNormals::None,
        },
        albedo: MeshAlbedo::None,
        instance_proxy: false,
        uv,
        uv_name,
        material: None,
        subsets: Vec::new(),
    }
}
