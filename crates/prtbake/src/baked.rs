//! What `prtbake render` draws: the geometry and baked transfer of one `prtbake bake` output,
//! read into the preview's layout ([`prt_core::preview::Baked`]) whatever the input.
//!
//! Inputs:
//! - a USD layer (`.usda`/`.usd`) written by the bake, flattened or override layer, read by
//!   [`prt_io::usd::prt_read::read_baked_usd`] (which reads the sublayer's geometry itself when
//!   openusd does not compose it); every mesh of the stage is drawn, meshes without
//!   `primvars:prt:transfer` in black (zero transfer) with a note;
//! - a bake JSON (`prtbake-transfer-json-1`): the asset is re-read from its recorded path (as
//!   recorded, else relative to the JSON's folder) and merged as the bake merged it, so the
//!   JSON's `corner_points` index the same triangles.
//!
//! Transfer source ([`TransferSource`], `--transfer-source`): a prim of a texture bake is bound
//! to its per-texel transfer (`material:binding:prtbake`, read by
//! [`prt_io::usd::prt_texture`]); `auto` (the default) shades such a prim from its texture (the
//! multi-channel EXR of `inputs:full`: channels `transfer.<i>` or `transfer.<i>.R|G|B` and
//! `error`, looked up bilinearly at the mesh's UVs in the binding's UV set) and every other prim
//! from its primvars; `texture` requires a texture for every baked prim; `primvars` ignores the
//! textures. Which source each prim used is a note. The glossy term is per element whatever the
//! source. Bake JSONs have no textures.
//!
//! Layout: *elements* are what the transfer is stored per (USD vertex or faceVarying elements,
//! JSON bake points); every triangle corner names its element. Transfer and matrices are
//! [`prt_core::transfer::Transfer`]s, one point per element, whatever order the file used (USD
//! layers in [`layer`], JSONs in [`json`]).

mod json;
mod layer;

use crate::error::CliError;
use clap::ValueEnum;
use prt_core::bake::Normals;
use prt_core::preview::{Baked, Up};
use prt_io::asset;
use prt_io::usd::{self, Scene};
use std::path::{Path, PathBuf};

/// One baked input, ready to draw: the preview's data and what the CLI tells about it.
#[derive(Debug, Clone)]
pub struct BakedInput {
    pub path: PathBuf,
    /// `unshadowed`, `shadowed`, `interreflected` (or empty when not recorded).
    pub kind: String,
    /// The stage's up axis.
    pub up: Up,
    pub baked: Baked,
    /// Things worth telling the user.
    pub notes: Vec<String>,
}

/// Where each prim's diffuse transfer comes from (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum TransferSource {
    /// The per-texel textures where a prim is bound to them, else the primvars.
    #[default]
    Auto,
    /// The per-texel textures; an error for a baked prim without them.
    Texture,
    /// The primvars (per vertex or face-vertex), ignoring any texture.
    Primvars,
}

impl BakedInput {
    /// Reads a bake output by extension: `.usda`/`.usd`/`.usdc` (USD) or `.json`, taking each
    /// prim's transfer from `source` (module docs).
    pub fn read_with(path: &Path, source: TransferSource) -> Result<BakedInput, CliError> {
        if !path.is_file() {
            return Err(prt_io::IoError::input(path, "no such file").into());
        }
        let ext = prt_io::lowercase_extension(path);
        match ext.as_str() {
            "json" if source == TransferSource::Texture => Err(CliError::data(
                path,
                "--transfer-source texture: a bake JSON has no per-texel transfer (bake to USD with --texture-size)",
            )),
            "json" => json::read_json(path),
            _ if usd::is_usd_path(path) => layer::read_usd(path, source),
            _ => Err(CliError::Usage(format!(
                "{}: a baked input must be the .usda/.usdc/.usd or .json that `prtbake bake` writes",
                path.display()
            ))),
        }
    }
}

fn up_of(scene: &Scene) -> Up {
    if scene.up_axis.eq_ignore_ascii_case("z") {
        Up::Z
    } else {
        Up::Y
    }
}

/// Positions, triangles and unit corner normals of a merged scene.
type MergedGeometry = (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<[[f32; 3]; 3]>);

/// Unit shading normals per triangle corner of a merged scene, as the bake used them: authored
/// (per corner), else area-weighted vertex normals (the triangle's own normal where a vertex has
/// none).
fn corner_normals(path: &Path, scene: &Scene) -> Result<MergedGeometry, CliError> {
    let (mesh, _) = asset::merge(scene, [0.5; 3]).map_err(|e| CliError::data(path, e))?;
    let pos = mesh.positions().to_vec();
    let tris = mesh.indices().to_vec();
    let normals = match mesh.normals() {
        Normals::PerCorner(c) => c.iter().map(|t| t.map(unit_or_z)).collect(),
        Normals::PerVertex(v) => tris
            .iter()
            .map(|t| t.map(|i| unit_or_z(v[i as usize])))
            .collect(),
        Normals::Computed => {
            let vn = mesh.area_weighted_normals();
            tris.iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| glam::DVec3::from(pos[i as usize].map(f64::from)));
                    let face = (b - a)
                        .cross(c - a)
                        .try_normalize()
                        .unwrap_or(glam::DVec3::Z);
                    t.map(|i| vn[i as usize].unwrap_or(face).as_vec3().to_array())
                })
                .collect()
        }
    };
    Ok((pos, tris, normals))
}

fn unit_or_z(n: [f32; 3]) -> [f32; 3] {
    glam::Vec3::from(n)
        .try_normalize()
        .unwrap_or(glam::Vec3::Z)
        .to_array()
}
