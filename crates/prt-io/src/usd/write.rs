//! USD output: the baked transfer as primvars in a hand-written `.usda` layer, and the
//! in-memory description of that layer ([`LayerInfo`], [`PrimTransfer`], [`TransferMeta`]), its
//! prim tree and primvar list, shared with the binary writer ([`super::usdc`]).
//!
//! (openusd 0.6.0 can write usdc, but usd-core opens its output with every prim missing; both
//! forms are written here, byte for byte under our control.)
//!
//! The layer follows the contract stated in [`super::primvars`] (layer kinds, primvar names,
//! layouts, customData, customLayerData, and for per-texel bakes the transfer material of
//! [`super::shading`] bound to the prim).
//!
//! Floats are printed in the shortest form that reads back to the same f32; a non-finite value
//! is an error, never written. The file is written atomically (temporary file, then rename).
//!
//! Its tests are in `crates/prt-io/tests/usd_write.rs` (the text and binary writers are
//! checked against each other there); the shading network has its own file (`shading.rs`).

use super::primvars::{Interpolation, BASIS, FRAME, TRANSFER, TRANSFER_ERROR, TRANSFER_MATRIX};
use super::prior_bake::PriorBake;
use super::shading::{binding_rel, layer_tree, Prop, ShadePrim, Shading, Val};
use super::supersede::Stale;
use super::usda_text::{
    asset, double, floats, floats2, floats3, ints, quote, valid_identifier, vec3s,
};
use crate::IoError;
use std::fmt::Write as _;
use std::path::Path;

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
    pub interpolation: Interpolation,
    /// 1 (grey: `float[]`) or 3 (RGB: `float3[]`).
    pub channels: usize,
    /// `[element][coefficient][channel]`, length elements x n² x channels.
    pub transfer: Vec<f32>,
    /// Glossy matrices `[element][row][column][channel]` and their channel count (1 or 3).
    pub matrix: Option<(usize, Vec<f32>)>,
    /// One error figure per element.
    pub error: Option<Vec<f32>>,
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
    /// blocks every part of it that it does not author again ([`super::supersede`]); empty for
    /// a first bake.
    pub replaces: PriorBake,
}

/// Facts written into each primvar's customData.
#[derive(Debug, Clone)]
pub struct TransferMeta {
    pub bands: usize,
    /// `unshadowed`, `shadowed` or `interreflected`.
    pub kind: String,
}

/// Renders the layer as `.usda` text. Errors on non-finite values or inconsistent lengths (bugs
/// in the caller, reported rather than written).
pub fn to_usda(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<String, String> {
    let nc = meta.bands * meta.bands;
    let mut s = String::with_capacity(1 << 16);
    s.push_str("#usda 1.0\n(\n");
    if !layer.custom.is_empty() {
        s.push_str("    customLayerData = {\n");
        for (k, v) in &layer.custom {
            match v {
                Meta::Str(x) => writeln!(s, "        string {} = {}", quote(k), quote(x)),
                Meta::Int(x) => writeln!(s, "        int64 {} = {x}", quote(k)),
                Meta::Double(x) => writeln!(s, "        double {} = {}", quote(k), double(*x)?),
            }
            .ok();
        }
        s.push_str("    }\n");
    }
    if let Some(d) = &layer.default_prim {
        writeln!(s, "    defaultPrim = {}", quote(d)).ok();
    }
    writeln!(s, "    metersPerUnit = {}", double(layer.meters_per_unit)?).ok();
    if let Some(sub) = &layer.sublayer {
        let sub = asset(sub).map_err(|e| format!("sublayer: {e}"))?;
        writeln!(s, "    subLayers = [\n        {sub}\n    ]").ok();
    }
    writeln!(s, "    upAxis = {}\n)\n", quote(&layer.up_axis)).ok();

    let (root, shading) = layer_tree(layer, prims, meta)?;
    let w = Writer {
        prims,
        meta,
        nc,
        shading: &shading,
    };
    for (name, node) in &root.children {
        w.node(&mut s, name, node, 0)?;
    }
    Ok(s)
}

/// Renders and writes the layer atomically.
pub fn write_usda(
    path: &Path,
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<(), IoError> {
    let text = to_usda(layer, prims, meta).map_err(|m| IoError::output(path, m))?;
    crate::output::write_atomic(path, text.as_bytes())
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
            let k = match n.children.iter().position(|(c, _)| c == name) {
                Some(k) => k,
                None => {
                    n.children.push((name.to_string(), Node::default()));
                    n.children.len() - 1
                }
            };
            n = &mut n.children[k].1;
        }
        if n.prim.is_some() {
            return Err(format!("prim path '{}' appears twice", p.path));
        }
        n.prim = Some(i);
    }
    Ok(root)
}

/// The usda writer's context: the layer's prims, facts and shading.
struct Writer<'a> {
    prims: &'a [PrimTransfer],
    meta: &'a TransferMeta,
    nc: usize,
    shading: &'a Shading,
}

impl Writer<'_> {
    fn node(&self, s: &mut String, name: &str, node: &Node, depth: usize) -> Result<(), String> {
        let pad = "    ".repeat(depth);
        if node.scope {
            writeln!(s, "{pad}def Scope {}\n{pad}{{", quote(name)).ok();
            for (i, m) in self.shading.materials.iter().enumerate() {
                if i > 0 {
                    s.push('\n');
                }
                shade_prim(s, m, depth + 1)?;
            }
            writeln!(s, "{pad}}}").ok();
            return Ok(());
        }
        let prim = node.prim.map(|i| &self.prims[i]);
        let flat = prim
            .map(|p| p.geometry.is_some())
            .unwrap_or_else(|| any_flat(node, self.prims));
        let head = match (flat, prim.is_some()) {
            (true, true) => format!("def Mesh {}", quote(name)),
            (true, false) => format!("def Xform {}", quote(name)),
            (false, _) => format!("over {}", quote(name)),
        };
        let bound = node.prim.and_then(|i| self.shading.bindings[i].as_deref());
        let mut metadata = Vec::new();
        if bound.is_some() {
            metadata.push("prepend apiSchemas = [\"MaterialBindingAPI\"]");
        }
        if node.stale.inactive {
            metadata.push("active = false");
        }
        write_head(s, &head, &metadata, &pad);
        writeln!(s, "{pad}{{").ok();
        let inner = format!("{pad}    ");
        if let Some(p) = prim {
            write_prim(s, p, self.meta, self.nc, &inner)?;
            if let Some(m) = bound {
                writeln!(s, "{inner}rel {} = <{m}>", binding_rel()).ok();
            }
        }
        for a in &node.stale.props {
            prop_lines(s, a, &inner).map_err(|e| format!("{name}.{}: {e}", a.name))?;
        }
        for r in &node.stale.rels {
            writeln!(s, "{inner}rel {r} = None").ok();
        }
        let props = prim.is_some() || !node.stale.props.is_empty() || !node.stale.rels.is_empty();
        for (i, (cn, c)) in node.children.iter().enumerate() {
            if i > 0 || props {
                s.push('\n');
            }
            self.node(s, cn, c, depth + 1)?;
        }
        writeln!(s, "{pad}}}").ok();
        Ok(())
    }
}

/// A prim of the shading network and its children (names were checked when the network was
/// built; an asset path usda cannot hold is an error naming the shader).
fn shade_prim(s: &mut String, p: &ShadePrim, depth: usize) -> Result<(), String> {
    let pad = "    ".repeat(depth);
    if p.inactive {
        write_head(
            s,
            &format!("over {}", quote(&p.name)),
            &["active = false"],
            &pad,
        );
    } else {
        writeln!(s, "{pad}def {} {}", p.type_name, quote(&p.name)).ok();
    }
    writeln!(s, "{pad}{{").ok();
    let inner = format!("{pad}    ");
    for a in &p.props {
        prop_lines(s, a, &inner).map_err(|e| format!("{}.{}: {e}", p.name, a.name))?;
    }
    for c in &p.children {
        s.push('\n');
        shade_prim(s, c, depth + 1)?;
    }
    writeln!(s, "{pad}}}").ok();
    Ok(())
}

/// A prim's first line, with its metadata (one entry a line) when it has any.
fn write_head(s: &mut String, head: &str, metadata: &[&str], pad: &str) {
    if metadata.is_empty() {
        writeln!(s, "{pad}{head}").ok();
        return;
    }
    writeln!(s, "{pad}{head} (").ok();
    for m in metadata {
        writeln!(s, "{pad}    {m}").ok();
    }
    writeln!(s, "{pad})").ok();
}

/// The line(s) of one attribute: its connection (or `.connect = None`), its value (or a value
/// block `= None`), a bare declaration with neither.
fn prop_lines(s: &mut String, a: &Prop, pad: &str) -> Result<(), String> {
    let uniform = if a.uniform { "uniform " } else { "" };
    let decl = format!("{pad}{uniform}{} {}", a.type_name, a.name);
    if a.disconnect {
        writeln!(s, "{decl}.connect = None").ok();
    }
    if let Some(c) = &a.connect {
        writeln!(s, "{decl}.connect = <{c}>").ok();
    }
    match &a.value {
        Some(Val::Token(x) | Val::String(x)) => writeln!(s, "{decl} = {}", quote(x)),
        Some(Val::Asset(x)) => writeln!(s, "{decl} = {}", asset(x)?),
        Some(Val::Int(x)) => writeln!(s, "{decl} = {x}"),
        Some(Val::Int2([x, y])) => writeln!(s, "{decl} = ({x}, {y})"),
        Some(Val::Block) => writeln!(s, "{decl} = None"),
        None if a.connect.is_none() && !a.disconnect => writeln!(s, "{decl}"),
        None => Ok(()),
    }
    .ok();
    Ok(())
}

pub(super) fn any_flat(node: &Node, prims: &[PrimTransfer]) -> bool {
    node.define
        || node.prim.is_some_and(|i| prims[i].geometry.is_some())
        || node.children.iter().any(|(_, c)| any_flat(c, prims))
}

/// One transfer primvar of a prim, as both writers write it: `float[]` (1 channel) or
/// `float3[]` (3), `element_size` values (or RGB triples) per element.
pub(super) struct Primvar<'a> {
    pub(super) name: &'static str,
    pub(super) values: &'a [f32],
    pub(super) channels: usize,
    pub(super) element_size: usize,
    /// `customData.quantity`.
    pub(super) quantity: &'static str,
}

impl Primvar<'_> {
    pub(super) fn type_name(&self) -> &'static str {
        if self.channels == 3 {
            "float3[]"
        } else {
            "float[]"
        }
    }

    /// `customData.channels`.
    pub(super) fn channel_names(&self) -> &'static str {
        if self.channels == 3 {
            "rgb"
        } else {
            "grey"
        }
    }

    /// Errors on a channel count other than 1 or 3 and on values that do not fill whole
    /// elements (or, with geometry, not exactly one per point or face-vertex).
    pub(super) fn check(&self, p: &PrimTransfer) -> Result<(), String> {
        let (name, ch, elem) = (self.name, self.channels, self.element_size);
        if ch != 1 && ch != 3 {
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
    match (&p.geometry, p.interpolation) {
        (Some(g), Interpolation::Vertex) => Some(g.points.len()),
        (Some(g), Interpolation::FaceVarying) => Some(g.face_vertex_indices.len()),
        (None, _) => None,
    }
}

/// The transfer primvars of `p` in the order they are written (`nc` = bands²).
pub(super) fn primvars(p: &PrimTransfer, nc: usize) -> Vec<Primvar<'_>> {
    let mut v = vec![Primvar {
        name: TRANSFER,
        values: &p.transfer,
        channels: p.channels,
        element_size: nc,
        quantity: "diffuse transfer vector",
    }];
    if let Some((ch, m)) = &p.matrix {
        v.push(Primvar {
            name: TRANSFER_MATRIX,
            values: m,
            channels: *ch,
            element_size: nc * nc,
            quantity: "glossy transfer matrix, row-major (out x in)",
        });
    }
    if let Some(e) = &p.error {
        v.push(Primvar {
            name: TRANSFER_ERROR,
            values: e,
            channels: 1,
            element_size: 1,
            quantity: "standard error of the diffuse transfer (L2 over coefficients)",
        });
    }
    v
}

fn write_prim(
    s: &mut String,
    p: &PrimTransfer,
    meta: &TransferMeta,
    nc: usize,
    pad: &str,
) -> Result<(), String> {
    let ctx = |what: &str, e: String| format!("{}: {what}: {e}", p.path);
    if let Some(g) = &p.geometry {
        writeln!(
            s,
            "{pad}int[] faceVertexCounts = {}",
            ints(&g.face_vertex_counts)
        )
        .ok();
        writeln!(
            s,
            "{pad}int[] faceVertexIndices = {}",
            ints(&g.face_vertex_indices)
        )
        .ok();
        if let Some((n, interp)) = &g.normals {
            writeln!(
                s,
                "{pad}normal3f[] normals = {} (\n{pad}    interpolation = \"{}\"\n{pad})",
                vec3s(n).map_err(|e| ctx("normals", e))?,
                interp.token()
            )
            .ok();
        }
        writeln!(
            s,
            "{pad}point3f[] points = {}",
            vec3s(&g.points).map_err(|e| ctx("points", e))?
        )
        .ok();
        if let Some((name, uv, interp)) = &g.uv {
            check_uv(p, g)?;
            writeln!(
                s,
                "{pad}texCoord2f[] primvars:{name} = {} (\n{pad}    interpolation = \"{}\"\n{pad})",
                floats2(uv.as_flattened()).map_err(|e| ctx(&format!("primvars:{name}"), e))?,
                interp.token()
            )
            .ok();
        }
    }
    for pv in primvars(p, nc) {
        pv.check(p)?;
        let body = if pv.channels == 3 {
            floats3(pv.values)
        } else {
            floats(pv.values)
        }
        .map_err(|e| ctx(pv.name, e))?;
        writeln!(
            s,
            "{pad}{} {} = {body} (\n{pad}    customData = {{\n\
             {pad}        int bands = {}\n\
             {pad}        string basis = {}\n\
             {pad}        string channels = \"{}\"\n\
             {pad}        string frame = {}\n\
             {pad}        string kind = {}\n\
             {pad}        string quantity = {}\n\
             {pad}    }}\n\
             {pad}    elementSize = {}\n\
             {pad}    interpolation = \"{}\"\n{pad})",
            pv.type_name(),
            pv.name,
            meta.bands,
            quote(BASIS),
            pv.channel_names(),
            quote(FRAME),
            quote(&meta.kind),
            quote(pv.quantity),
            pv.element_size,
            p.interpolation.token()
        )
        .ok();
    }
    if p.geometry.is_some() {
        writeln!(s, "{pad}uniform token subdivisionScheme = \"none\"").ok();
    }
    Ok(())
}

/// Whether `p` can be written as an asset path of a layer (both writers' rule, see
/// `usda_text`): callers check the sublayer before a bake rather than after it.
pub fn check_asset_literal(p: &str) -> Result<(), String> {
    asset(p).map(drop)
}

/// `target` relative to the folder `from_dir` (both made absolute first), with `/` separators:
/// the sublayer path of an override layer written into `from_dir`. Errors (naming `target`) when
/// the part written is not UTF-8: USD asset paths are UTF-8 text.
pub fn relative_path(target: &Path, from_dir: &Path) -> Result<String, String> {
    let abs = |p: &Path| -> Result<std::path::PathBuf, String> {
        let p = if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        };
        std::fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let t = abs(target)?;
    let f = abs(from_dir)?;
    let tc: Vec<_> = t.components().collect();
    let fc: Vec<_> = f.components().collect();
    let common = tc.iter().zip(&fc).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = std::iter::repeat_n("..".to_string(), fc.len() - common).collect();
    for c in &tc[common..] {
        // Never lossy: a replaced byte would make the layer name another file.
        let c = c.as_os_str().to_str().ok_or_else(|| {
            format!(
                "{}: not a UTF-8 path, which a USD asset path must be",
                t.display()
            )
        })?;
        parts.push(c.to_string());
    }
    let rel = parts.join("/");
    // A folder named `..x` is not a parent: it gets `./` like any other relative path.
    Ok(if rel == ".." || rel.starts_with("../") {
        rel
    } else {
        format!("./{rel}")
    })
}
