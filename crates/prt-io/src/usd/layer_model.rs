//! The in-memory description of an output layer, shared by the text writer ([`super::write`])
//! and the binary one ([`super::usdc`]): the layer's facts ([`LayerInfo`]), each baked prim's
//! data ([`PrimTransfer`], [`TextureBinding`]), the prim tree both writers walk (`Node`), and the
//! transfer primvars of a prim as both write them (`Primvar`, values in the USD element layout).

use super::primvars::{Interpolation, TRANSFER, TRANSFER_ERROR, TRANSFER_MATRIX};
use super::prior_bake::PriorBake;
use super::shade_model::Prop;
use super::transfer_primvars::TransferPrimvars;
use super::usda_text::valid_identifier;

/// Geometry written for a self-contained stage (a flattened output, or a non-USD input).
#[derive(Debug, Clone)]
pub struct Geometry {
    pub points: Vec<[f32; 3]>,
    pub face_vertex_counts: Vec<u32>,
    pub face_vertex_indices: Vec<u32>,
    /// Normals and their interpolation (`vertex`: per point, `faceVarying`: per face-vertex).
    pub normals: Option<(Vec<[f32; 3]>, Interpolation)>,
    /// A UV set written as `texCoord2f[] primvars:<name>` with its interpolation (`vertex`: per
    /// point, `faceVarying`: per face-vertex): the one a per-texel bake's textures are in.
    pub uv: Option<(String, Vec<[f32; 2]>, Interpolation)>,
}

/// Per-texel transfer textures of one prim and how USD shading reads them (the material of
/// [`super::primvars`]' contract).
#[derive(Debug, Clone, PartialEq)]
pub struct TextureBinding {
    /// The UV set the textures are baked in, a primvar name (`st`).
    pub uv_primvar: String,
    pub width: u32,
    pub height: u32,
    /// Relative asset path of the multi-channel EXR (every coefficient, the error, the mask).
    pub full: String,
    /// Relative asset path of the glossy matrices' EXR, when baked (`inputs:glossy`).
    pub glossy: Option<String>,
    /// The plain RGBA EXRs `UsdUVTexture` reads, in order (`Tex0`, `Tex1`, ...).
    pub files: Vec<TextureFile>,
}

/// One texture file `UsdUVTexture` reads.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureFile {
    /// Relative asset path.
    pub asset: String,
    /// The transfer shader inputs fed by this file's outputs r, g, b, a in that order (1 to 4
    /// names, each a valid identifier, unique over the files).
    pub inputs: Vec<String>,
}

/// The baked data of one mesh prim.
#[derive(Debug, Clone)]
pub struct PrimTransfer {
    /// Absolute prim path (`/World/Bunny`).
    pub path: String,
    /// The transfer primvars (their bands are the layer's, [`TransferMeta::bands`]).
    pub primvars: TransferPrimvars,
    /// `Some` for a self-contained stage.
    pub geometry: Option<Geometry>,
    /// `Some` for a prim baked per texel: its transfer material is written and bound to it.
    pub texture: Option<TextureBinding>,
}

/// A value in `customLayerData`.
#[derive(Debug, Clone)]
pub enum Meta {
    Str(String),
    Int(i64),
    Double(f64),
}

/// Layer-level facts.
#[derive(Debug, Clone)]
pub struct LayerInfo {
    /// Sublayer asset path (relative), for an override layer.
    pub sublayer: Option<String>,
    pub up_axis: String,
    pub meters_per_unit: f64,
    pub default_prim: Option<String>,
    /// `customLayerData` entries (keys written as quoted strings).
    pub custom: Vec<(String, Meta)>,
    /// What an earlier bake authored in the input ([`super::prior_bake`]): an override layer
    /// blocks every part of it that it does not author again (`usd/supersede.rs`); empty for
    /// a first bake.
    pub replaces: PriorBake,
}

/// Facts written into each primvar's customData.
#[derive(Debug, Clone)]
pub struct TransferMeta {
    pub bands: usize,
    /// `unshadowed`, `shadowed` or `interreflected`.
    pub kind: String,
    /// The baked probe's RGB SH at `bands` (`bands²` coefficients): with it, every baked prim
    /// gets a material with a `mtlx` render context lit by it (`usd/shading_mtlx.rs`, band
    /// counts 1 to 4); `None` writes no such material.
    pub light: Option<Vec<[f32; 3]>>,
}

/// A prim of the output layer: the baked prim it carries, if any, and its children by name.
#[derive(Default)]
pub(super) struct Node {
    pub(super) prim: Option<usize>,
    pub(super) children: Vec<(String, Node)>,
    /// This is the `PrtBakeMaterials` scope: its children are the shading's materials.
    pub(super) scope: bool,
    /// Defined even without a baked prim below: the scope of a self-contained layer makes its
    /// ancestors `def Xform`.
    pub(super) define: bool,
    /// Earlier opinions blocked here ([`super::supersede`]).
    pub(super) stale: Stale,
}

impl Node {
    /// The child named `name`, added (empty, last) when there is none.
    pub(super) fn child(&mut self, name: &str) -> &mut Node {
        let k = match self.children.iter().position(|(c, _)| c == name) {
            Some(k) => k,
            None => {
                self.children.push((name.to_string(), Node::default()));
                self.children.len() - 1
            }
        };
        &mut self.children[k].1
    }
}

/// The prim tree of `prims` (by path, in first-seen order), checked: absolute paths of valid
/// prim names, each at most once.
pub(super) fn prim_tree(prims: &[PrimTransfer]) -> Result<Node, String> {
    let mut root = Node::default();
    for (i, p) in prims.iter().enumerate() {
        let names: Vec<&str> = p.path.split('/').filter(|x| !x.is_empty()).collect();
        if names.is_empty() || !p.path.starts_with('/') {
            return Err(format!(
                "prim path '{}' is not an absolute prim path",
                p.path
            ));
        }
        let mut n = &mut root;
        for name in names {
            if !valid_identifier(name) {
                return Err(format!(
                    "prim path '{}': '{name}' is not a valid prim name",
                    p.path
                ));
            }
            n = n.child(name);
        }
        if n.prim.is_some() {
            return Err(format!("prim path '{}' appears twice", p.path));
        }
        n.prim = Some(i);
    }
    Ok(root)
}

/// The usda writer's context: the layer's prims, facts and shading.
/// The blocks of earlier opinions at one prim of the layer tree ([`super::supersede`]).
#[derive(Debug, Default, Clone)]
pub(super) struct Stale {
    /// Attributes: value blocks and cleared connections.
    pub(super) props: Vec<Prop>,
    /// Relationships written without targets.
    pub(super) rels: Vec<String>,
    /// `active = false`.
    pub(super) inactive: bool,
}

pub(super) fn any_flat(node: &Node, prims: &[PrimTransfer]) -> bool {
    node.define
        || node.prim.is_some_and(|i| prims[i].geometry.is_some())
        || node.children.iter().any(|(_, c)| any_flat(c, prims))
}

/// One transfer primvar of a prim, as both writers write it: `float[]` (1 channel), `float3[]`
/// (3) or `float4[]` (4: the vector primvars of [`super::vector_primvars`]), `element_size`
/// values (or tuples) per element, in the USD element layout
/// ([`prt_core::transfer::Transfer::to_usd`]).
pub(super) struct Primvar {
    pub(super) name: String,
    pub(super) values: Vec<f32>,
    /// Tuple width: 1, 3 or 4.
    pub(super) channels: usize,
    /// The transfer is RGB (`customData.channels`).
    pub(super) rgb: bool,
    pub(super) element_size: usize,
    /// `customData.quantity`.
    pub(super) quantity: &'static str,
}

impl Primvar {
    pub(super) fn type_name(&self) -> &'static str {
        match self.channels {
            3 => "float3[]",
            4 => "float4[]",
            _ => "float[]",
        }
    }

    /// `customData.channels`.
    pub(super) fn channel_names(&self) -> &'static str {
        if self.rgb {
            "rgb"
        } else {
            "grey"
        }
    }

    /// Errors on a channel count other than 1 or 3 and on values that do not fill whole
    /// elements (or, with geometry, not exactly one per point or face-vertex).
    pub(super) fn check(&self, p: &PrimTransfer) -> Result<(), String> {
        let (name, ch, elem) = (&self.name, self.channels, self.element_size);
        if ![1, 3, 4].contains(&ch) {
            return Err(format!("{}: {name}: {ch} channels", p.path));
        }
        let n = self.values.len();
        if n % (elem * ch) != 0 || elements(p).is_some_and(|e| e * elem * ch != n) {
            return Err(format!(
                "{}: {name}: {n} values do not fill whole elements of {elem} x {ch}",
                p.path
            ));
        }
        Ok(())
    }
}

/// Errors on a UV set whose name is not a primvar name or whose length is not one pair per
/// point (`vertex`) or face-vertex (`faceVarying`).
pub(super) fn check_uv(p: &PrimTransfer, g: &Geometry) -> Result<(), String> {
    let Some((name, uv, interp)) = &g.uv else {
        return Ok(());
    };
    if name.is_empty() || !name.split(':').all(valid_identifier) {
        return Err(format!("{}: '{name}' is not a valid primvar name", p.path));
    }
    let attr = format!("primvars:{name}");
    if [TRANSFER, TRANSFER_MATRIX, TRANSFER_ERROR].contains(&attr.as_str()) {
        return Err(format!("{}: the UV set may not be named {attr}", p.path));
    }
    let want = match interp {
        Interpolation::Vertex => g.points.len(),
        Interpolation::FaceVarying => g.face_vertex_indices.len(),
    };
    if uv.len() != want {
        return Err(format!(
            "{}: primvars:{name}: {} UVs for {want} {} elements",
            p.path,
            uv.len(),
            interp.token()
        ));
    }
    Ok(())
}

/// The elements a primvar of `p` must have one value per, when its geometry is written.
fn elements(p: &PrimTransfer) -> Option<usize> {
    match (&p.geometry, p.primvars.interpolation) {
        (Some(g), Interpolation::Vertex) => Some(g.points.len()),
        (Some(g), Interpolation::FaceVarying) => Some(g.face_vertex_indices.len()),
        (None, _) => None,
    }
}

/// The transfer primvars of `p` in the order they are written (`nc` = bands²).
pub(super) fn primvars(p: &PrimTransfer, nc: usize) -> Vec<Primvar> {
    let pv = &p.primvars;
    let transfer = pv.transfer.to_usd();
    let rgb = pv.transfer.channels() == 3;
    // Written after the contract's first three (whose order readers may rely on).
    let vectors = super::vector_primvars::vector_primvars(&transfer, rgb, nc)
        .into_iter()
        .map(|v| Primvar {
            name: v.name,
            values: v.values,
            channels: 4,
            rgb,
            element_size: 1,
            quantity: super::vector_primvars::VECTOR_QUANTITY,
        });
    let mut v = vec![Primvar {
        name: TRANSFER.into(),
        values: transfer,
        channels: pv.transfer.channels(),
        rgb,
        element_size: nc,
        quantity: "diffuse transfer vector",
    }];
    if let Some(m) = &pv.matrix {
        v.push(Primvar {
            name: TRANSFER_MATRIX.into(),
            values: m.to_usd(),
            channels: m.channels(),
            rgb: m.channels() == 3,
            element_size: nc * nc,
            quantity: "glossy transfer matrix, row-major (out x in)",
        });
    }
    if let Some(e) = &pv.error {
        v.push(Primvar {
            name: TRANSFER_ERROR.into(),
            values: e.clone(),
            channels: 1,
            rgb: false,
            element_size: 1,
            quantity: "standard error of the diffuse transfer (L2 over coefficients)",
        });
    }
    v.extend(vectors);
    v
}
