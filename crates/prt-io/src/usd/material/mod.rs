//! Albedo from a mesh's bound materials: the binding (`binding`), the materials of its
//! `GeomSubset`s (`subsets`), the `UsdPreviewSurface` network read into a [`MaterialAlbedo`]
//! (`network`, at reading time), and its sampling (`sample`: [`MaterialAlbedo::load`],
//! [`LoadedAlbedo`]).
//!
//! # Binding
//!
//! The `material:binding` relationship (purpose allPurpose) of the mesh prim or of its nearest
//! ancestor that authors one (USD binding inheritance: the nearest opinion wins). Only when no
//! prim of that chain has an allPurpose binding, `material:binding:preview` is looked up the same
//! way. Not modelled: collection bindings (`material:binding:collection:*`), `bindMaterialAs`
//! binding strength (`strongerThanDescendants` on an ancestor does not override a descendant's
//! binding), the `full` purpose, and UsdShade's preview-purpose
//! priority (a preview renderer takes a preview binding over an allPurpose one; the bake, which
//! wants the asset's one appearance, takes allPurpose first). The first target of the
//! relationship is the material; a target that is no `Material` prim is a warning and no material
//! albedo.
//!
//! # GeomSubsets
//!
//! As `UsdShadeMaterialBindingAPI` binds faces: the `GeomSubset` children of the mesh whose
//! `familyName` is `materialBind` and `elementType` is `face` (the fallback) bind their
//! `indices` (faces of the mesh, at the default time) to the material bound to the subset, found
//! as above from the subset upward (a subset without a binding of its own inherits the mesh's).
//! Each such subset with a material other than the mesh's is a [`SubsetMaterial`]
//! ([`super::SourceMesh::subsets`]); faces in no subset keep the mesh's own albedo (its material,
//! else `displayColor`, else the default). The mesh's `subsetFamily:materialBind:familyType`
//! (`nonOverlapping`, `partition` or the fallback `unrestricted`) is read only to word
//! warnings: overlapping subsets (which UsdShade says materialBind subsets must not be) warn
//! naming both, and a face in several takes the first subset's in namespace order; a `partition`
//! that leaves faces out warns. Warnings, never silent: a subset binding in another family (USD
//! ignores it), a materialBind subset of another elementType (ignored), a subset bound to a
//! network this reader does not model (its faces take the mesh's albedo). An index that is not a
//! face of the mesh is a data error naming the subset.
//!
//! # Network
//!
//! The Material's `outputs:surface` (only that output; `outputs:<renderContext>:surface` outputs
//! such as MaterialX's are not read) connects to a `Shader` whose `info:id` is
//! `UsdPreviewSurface`; its `inputs:diffuseColor` is either
//! - a value (`color3f`), or its UsdPreviewSurface fallback `(0.18, 0.18, 0.18)` when
//!   unauthored: [`MaterialColor::Constant`];
//! - or connected to output `rgb`, `r`, `g` or `b` of a `UsdUVTexture` shader:
//!   [`MaterialColor::Texture`], with `inputs:file` (an asset), `inputs:st` connected to the
//!   `outputs:result` of a `UsdPrimvarReader_float2` whose `inputs:varname` (string or token)
//!   names the mesh's UV primvar (read with the rules of the mesh's own UV set, module docs of
//!   [`super`]), `inputs:wrapS` / `inputs:wrapT`, `inputs:sourceColorSpace`, `inputs:scale`,
//!   `inputs:bias` and `inputs:fallback` with the schema's fallbacks (`useMetadata` read as
//!   repeat, `auto`, `(1, 1, 1, 1)`, `(0, 0, 0, 0)`, `(0, 0, 0, 1)`).
//!
//! Connections are followed through NodeGraph and Material interface attributes (an input
//! connected to `Material.inputs:baseColor` takes that attribute's value or connection), up to
//! 32 hops. Anything else (no `outputs:surface`, another shader, a connection to another node
//! such as `UsdTransform2d`, an `st` not connected to a primvar reader, a UV primvar the mesh does
//! not author) is a warning naming the mesh and the material, and no material albedo: the mesh
//! keeps its `displayColor`. Unknown wrap or colour-space tokens are warnings and take the
//! fallback.
//!
//! Colours must be finite: an `inf` or `nan` `diffuseColor` value is a data error naming the
//! prim, the material and the attribute (the rule of every colour input the reader takes:
//! `displayColor` values and texture texels alike); a finite value outside `[0, 1]` is clamped
//! with a count in the warnings.
//!
//! # Texture files
//!
//! The asset path is taken as openusd 0.6 resolves it: anchored to the folder of the layer that
//! holds the strongest opinion of `inputs:file` (for a single-layer asset, the asset's folder; in
//! a sublayer or a referenced layer, that layer's folder, as USD anchors asset paths). openusd
//! resolves only existing files; for a file it did not find, the authored path is anchored the
//! same way by hand (absolute paths kept; bare names are taken relative to the layer, not looked
//! up on resolver search paths), so that [`MaterialAlbedo::load`] names the file it wanted.
//!
//! Inside a `.usdz` package (a layer whose identifier is package-relative,
//! `/abs/pkg.usdz[scene.usdc]`), a relative asset path names an entry of the same package,
//! relative to the layer's folder inside it (`/abs/pkg.usdz[textures/wood.png]`), as USD's
//! package resolver anchors it; [`MaterialAlbedo::load`] reads the entry's bytes from the
//! archive (through openusd's resolver) and decodes them as a PNG or OpenEXR file would be
//! ([`crate::texture::read_texture_bytes`]).
//!
//! # Sampling
//!
//! [`LoadedAlbedo`] holds the texture read once ([`crate::texture::read_texture_image`] in the
//! material's colour space). The value at a UV is the bilinear sample
//! ([`crate::texture::TextureImage::sample_bilinear_st`], `wrapS` along u, `wrapT` along v), then
//! `value * scale + bias` per channel as `UsdUVTexture` computes it, then the connected output
//! (`rgb`, or one channel as grey), clamped to `[0, 1]` (the bake's albedo range). A point of a
//! triangle takes the UV interpolated from the triangle's corners with its barycentric
//! coordinates. `inputs:fallback` is read but not used for a texture that cannot be read: that
//! is an error naming the file and the material (a bake with a silently constant albedo would be
//! wrong everywhere).
//!
//! Tests: `crates/prt-io/tests/usd_material.rs`, `usd_subsets.rs`.

mod binding;
mod network;
mod sample;
mod subsets;

pub(in crate::usd) use binding::bound_by;
pub(in crate::usd) use network::{
    follow, read_material, resolve_asset, shader_id, type_name, Source,
};
pub use sample::LoadedAlbedo;
pub(in crate::usd) use subsets::{read_subsets, SubsetContext};

use super::MeshUv;
use crate::texture::{ColorSpace, Wrap};
use crate::IoError;
use std::path::PathBuf;

/// A `materialBind` `GeomSubset` binding faces of a mesh to a material of its own (module docs:
/// "GeomSubsets").
#[derive(Debug, Clone, PartialEq)]
pub struct SubsetMaterial {
    /// The GeomSubset prim path (`/World/Chair/Legs`).
    pub path: String,
    /// The faces it binds (indices into the mesh's `face_vertex_counts`), ascending; a face in
    /// several subsets is kept by the first only.
    pub faces: Vec<u32>,
    pub material: MaterialAlbedo,
}

/// The albedo of a mesh's bound material.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialAlbedo {
    /// The material prim path (`/World/Looks/Red`).
    pub material: String,
    pub source: MaterialColor,
}

/// Where a `UsdPreviewSurface`'s `diffuseColor` comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum MaterialColor {
    /// A value (or the schema fallback 0.18 grey), clamped to `[0, 1]`.
    Constant([f64; 3]),
    Texture(MaterialTexture),
}

/// A `UsdUVTexture` feeding `diffuseColor` (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialTexture {
    /// The texture file, resolved (module docs: "Texture files").
    pub file: PathBuf,
    /// The UV primvar named by the primvar reader (without `primvars:`).
    pub uv_name: String,
    /// That primvar on the mesh (never [`MeshUv::None`]).
    pub uv: MeshUv,
    /// `wrapS`, `wrapT`.
    pub wrap: [Wrap; 2],
    pub color_space: ColorSpace,
    pub scale: [f64; 4],
    pub bias: [f64; 4],
    pub fallback: [f64; 4],
    /// The connected output: `rgb`, `r`, `g` or `b`.
    pub output: String,
}

/// The UsdPreviewSurface `diffuseColor` fallback.
pub const PREVIEW_SURFACE_DIFFUSE: [f64; 3] = [0.18; 3];

impl MaterialAlbedo {
    /// Reads the texture, if any, once (errors name the texture file and the material).
    pub fn load(&self) -> Result<LoadedAlbedo, IoError> {
        LoadedAlbedo::read(self)
    }

    /// One line for the bake plan: `material /World/Looks/Red: UsdPreviewSurface diffuseColor
    /// texture /abs/checker.png (st)` or `... diffuseColor (0.8, 0.1, 0.1)`.
    pub fn describe(&self) -> String {
        let what = match &self.source {
            // Shortest f32 forms: color3f values widened print as authored.
            MaterialColor::Constant(c) => {
                let c = c.map(|x| x as f32);
                format!("({}, {}, {})", c[0], c[1], c[2])
            }
            MaterialColor::Texture(t) => {
                let mut s = format!("texture {}", t.file.display());
                if t.output != "rgb" {
                    s += &format!(" output {}", t.output);
                }
                s += &format!(" ({})", t.uv_name);
                if t.scale != [1.0; 4] {
                    s += &format!(" scale {:?}", t.scale);
                }
                if t.bias != [0.0; 4] {
                    s += &format!(" bias {:?}", t.bias);
                }
                s
            }
        };
        format!(
            "material {}: UsdPreviewSurface diffuseColor {what}",
            self.material
        )
    }
}
