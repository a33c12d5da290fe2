//! glTF 2.0 export of baked transfer (`prtbake bake -o X.glb|X.gltf`) and the reader of those
//! files (`prtbake view X.glb`). The contract is in docs/runtime-viewer.md; in short:
//!
//! - one glTF mesh (one triangle primitive) per baked USD prim, named by its prim path, under one
//!   root node `prtbake`; positions and normals in asset space (the bake's frame); for a Z-up
//!   stage the root node carries the rotation `(x, y, z) -> (x, z, -y)` (quaternion
//!   `[-√½, 0, 0, √½]`) that stands it up in glTF's Y-up world, so the transfer's frame is the
//!   mesh's local space, never glTF's world.
//! - vertices are split wherever the transfer, the normal or the UV differ between corners
//!   (a `faceVarying` transfer splits at every face-vertex that differs); indices are `u16` up to
//!   65535 vertices, `u32` beyond (65535 is never an index: the spec reserves the maximum).
//! - the diffuse transfer as application attributes, `VEC4` `FLOAT`, 4 coefficients each,
//!   zero-padded past `n²`: grey `_PRT_T0.._PRT_T{k-1}`, RGB `_PRT_T{j}_R`, `_PRT_T{j}_G`,
//!   `_PRT_T{j}_B`, `k = ⌈n²/4⌉`: coefficient `i` of a channel is component `i % 4` of
//!   attribute `j = i / 4` ([`attribute_name`]); the error as `_PRT_ERROR` (`SCALAR` `FLOAT`);
//!   `TEXCOORD_0` is the prim's UV set with `t = 1 - v` (glTF's origin is the top left).
//! - `extras.prtbake` on the glTF root: `format` ([`FORMAT`]), `bands`, `basis`, `frame`,
//!   `kind`, `channels`, `upAxis`, `attributes` (the names in order per channel and the layout
//!   sentence), `probe` and `probeSh` (the probe's RGB SH at the bake's band count, asset frame).
//!
//! Bands: 1..=[`MAX_BANDS`] (the runtime functions and the viewer take up to 16 coefficients per
//! channel); glossy matrices and per-texel transfer are not exported.

mod build;
mod read;
mod write;

pub use build::{from_bake, from_corners, from_prim, CornerMesh, ExportInfo};
pub use read::read_gltf;
pub(crate) use write::base64;
pub use write::{to_glb, to_gltf};

/// `extras.prtbake.format`.
pub const FORMAT: &str = "prtbake-gltf-1";
/// The largest band count the runtime (and so the export) supports.
pub const MAX_BANDS: usize = 4;
/// The per-vertex error attribute.
pub const ERROR_ATTRIBUTE: &str = "_PRT_ERROR";
/// How `extras.prtbake.attributes.layout` states the packing.
pub const LAYOUT: &str = "coefficient i (index l(l+1)+m) of channel c is component i % 4 of attribute j = i / 4 of that channel (_PRT_T{j} grey, _PRT_T{j}_R/_G/_B RGB), zero-padded past bands^2";

/// One exported mesh: glTF vertices (already split), triangles, and per-vertex transfer.
#[derive(Debug, Clone, PartialEq)]
pub struct GltfMesh {
    /// The USD prim path.
    pub name: String,
    pub positions: Vec<[f32; 3]>,
    /// Unit normals.
    pub normals: Vec<[f32; 3]>,
    /// `TEXCOORD_0` in glTF's convention (`t = 1 - v`).
    pub uv: Option<Vec<[f32; 2]>>,
    pub triangles: Vec<[u32; 3]>,
    /// `[vertex][channel][coefficient]`, `channels · bands²` per vertex.
    pub transfer: Vec<f32>,
    pub error: Option<Vec<f32>>,
    /// `vertex` or `faceVarying`: the interpolation the USD primvars have.
    pub interpolation: String,
}

/// A whole exported bake.
#[derive(Debug, Clone, PartialEq)]
pub struct GltfAsset {
    pub meshes: Vec<GltfMesh>,
    pub bands: usize,
    /// 1 (grey) or 3 (RGB).
    pub channels: usize,
    /// `unshadowed`, `shadowed`, `interreflected`.
    pub kind: String,
    /// `Y` or `Z`: the stage's up axis.
    pub up_axis: String,
    pub basis: String,
    pub frame: String,
    /// The probe file the bake was lit with, and its RGB SH (`bands²`).
    pub probe: String,
    pub probe_sh: Vec<[f64; 3]>,
    /// `prtbake` version.
    pub generator: String,
}

impl GltfAsset {
    /// Coefficients per channel.
    pub fn coefficients(&self) -> usize {
        self.bands * self.bands
    }

    /// Transfer attributes per channel, `⌈n²/4⌉`.
    pub fn vec4s(&self) -> usize {
        self.coefficients().div_ceil(4)
    }
}

/// Checks a band count against what the runtime supports (module docs).
pub fn check_bands(bands: usize) -> Result<(), String> {
    if (1..=MAX_BANDS).contains(&bands) {
        Ok(())
    } else {
        Err(format!(
            "{bands} bands: the glTF export and the viewer support 1..={MAX_BANDS} bands (at most 16 coefficients per channel, four VEC4 attributes); bake with --bands {MAX_BANDS} or fewer"
        ))
    }
}

/// The name of transfer attribute `j` of channel `c` of `channels` (module docs).
pub fn attribute_name(j: usize, c: usize, channels: usize) -> String {
    if channels == 1 {
        format!("_PRT_T{j}")
    } else {
        format!("_PRT_T{j}_{}", ["R", "G", "B"][c])
    }
}
