//! USD output: the baked transfer as primvars in a hand-written `.usda` layer. The in-memory
//! description of the layer ([`LayerInfo`], [`PrimTransfer`], [`TransferMeta`], re-exported
//! here), its prim tree and primvar list live in `layer_model.rs`, shared with the binary writer
//! ([`super::usdc`]); the tree both walk is `layer_tree.rs`'s.
//!
//! (openusd 0.6.0 can write usdc, but usd-core opens its output with every prim missing; both
//! forms are written here, byte for byte under our control.)
//!
//! The layer follows the contract stated in [`super::primvars`] (layer kinds, primvar names,
//! layouts, customData, customLayerData, and for per-texel bakes the transfer material of
//! `shading.rs` bound to the prim).
//!
//! Floats are printed in the shortest form that reads back to the same f32; a non-finite value
//! is an error, never written. The file is written atomically (temporary file, then rename).
//!
//! Its tests are in `crates/prt-io/tests/usd_write.rs` (the text and binary writers are
//! checked against each other there); the shading network has its own file (`shading.rs`).

use super::layer_model::{any_flat, check_uv, primvars, Node};
pub use super::layer_model::{
    Geometry, LayerInfo, Meta, PrimTransfer, TextureBinding, TextureFile, TransferMeta,
};
use super::layer_tree::layer_tree;
use super::primvars::{BASIS, FRAME};
use super::shade_model::{binding_rel, Prop, ShadePrim, Shading, Val};
use super::usda_text::{
    asset, color3, double, floats, floats2, floats3, floats4, ints, quote, vec3s,
};
use crate::IoError;
use std::fmt::Write as _;
use std::path::Path;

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
        Some(Val::Color3(c)) => writeln!(s, "{decl} = {}", color3(c)?),
        Some(Val::Block) => writeln!(s, "{decl} = None"),
        None if a.connect.is_none() && !a.disconnect => writeln!(s, "{decl}"),
        None => Ok(()),
    }
    .ok();
    Ok(())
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
        let body = match pv.channels {
            3 => floats3(&pv.values),
            4 => floats4(&pv.values),
            _ => floats(&pv.values),
        }
        .map_err(|e| ctx(&pv.name, e))?;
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
            p.primvars.interpolation.token()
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
