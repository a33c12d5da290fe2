//! The layer as Sdf specs and fields: what the usda writer prints, spelled as the data usd-core
//! holds after reading that text.
//!
//! - Pseudo-root `/`: `customLayerData` (dictionary of string / `int64` / double), `defaultPrim`
//!   (token), `metersPerUnit` (double), `subLayers` (string vector) with `subLayerOffsets` (one
//!   identity offset per sublayer, as the text reader authors them), `upAxis` (token),
//!   `primChildren` (token vector).
//! - Prims: `specifier` (`def` for the meshes of a self-contained stage and their `Xform`
//!   ancestors, `over` in an override layer), `typeName` (token, `def` only), `properties` (the
//!   attribute names, token vector), `primChildren`.
//! - Attributes: `typeName` (token: `int[]`, `normal3f[]`, `point3f[]`, `float[]`, `float3[]`,
//!   `token`), `custom` (false), `variability` (`uniform` for `subdivisionScheme`, else
//!   `varying`), `default` (the value), and for the transfer primvars `customData`,
//!   `elementSize` (int), `interpolation` (token); normals carry `interpolation`.
//!
//! The prim tree, primvar list, order and checks are the usda writer's ([`super::super::write`]).

use super::crate_file::{CrateFile, SpecType, Specifier, Value, Variability, ROOT};
use crate::usd::primvars::{BASIS, FRAME};
use crate::usd::write::{
    any_flat, prim_tree, primvars, LayerInfo, Meta, Node, PrimTransfer, TransferMeta,
};

/// The crate file of the layer. Errors as [`crate::usd::write::to_usda`] does (non-finite
/// values, inconsistent lengths, bad prim paths).
pub(crate) fn to_crate(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<Vec<u8>, String> {
    let root = prim_tree(prims)?;
    let bytes: usize = prims
        .iter()
        .map(|p| {
            let g = p.geometry.as_ref().map_or(0, |g| {
                12 * (g.points.len() + g.normals.as_ref().map_or(0, |n| n.0.len()))
                    + 4 * (g.face_vertex_counts.len() + g.face_vertex_indices.len())
            });
            let m = p.matrix.as_ref().map_or(0, |m| m.1.len());
            4 * (p.transfer.len() + m + p.error.as_ref().map_or(0, Vec::len)) + g
        })
        .sum();
    let mut f = CrateFile::new(bytes + (1 << 16));

    let custom: Vec<(&str, Value)> = layer
        .custom
        .iter()
        .map(|(k, v)| {
            let v = match v {
                Meta::Str(s) => Value::String(s),
                Meta::Int(x) => Value::Int64(*x),
                Meta::Double(x) => Value::Double(*x),
            };
            (k.as_str(), v)
        })
        .collect();
    let mut fields = Vec::new();
    if !custom.is_empty() {
        fields.push(("customLayerData", Value::Dictionary(custom)));
    }
    if let Some(d) = &layer.default_prim {
        fields.push(("defaultPrim", Value::Token(d)));
    }
    fields.push(("metersPerUnit", Value::Double(layer.meters_per_unit)));
    if let Some(s) = &layer.sublayer {
        fields.push(("subLayers", Value::StringVector(vec![s])));
        fields.push(("subLayerOffsets", Value::IdentityLayerOffsets(1)));
    }
    fields.push(("upAxis", Value::Token(&layer.up_axis)));
    if !root.children.is_empty() {
        fields.push(("primChildren", children(&root)));
    }
    f.add_spec(ROOT, SpecType::PseudoRoot, fields)
        .map_err(|e| format!("layer metadata: {e}"))?;
    for (name, node) in &root.children {
        prim(&mut f, ROOT, name, node, prims, meta)?;
    }
    f.finish()
}

fn children(node: &Node) -> Value<'_> {
    Value::TokenVector(node.children.iter().map(|(n, _)| n.as_str()).collect())
}

/// One attribute: name, type name, variability, value, and its other fields.
type Attr<'a> = (
    &'a str,
    &'a str,
    Variability,
    Value<'a>,
    Vec<(&'a str, Value<'a>)>,
);

fn prim(
    f: &mut CrateFile,
    parent: u32,
    name: &str,
    node: &Node,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<(), String> {
    let path = f.add_path(parent, name, false);
    let p = node.prim.map(|i| &prims[i]);
    let flat = p.map_or_else(|| any_flat(node, prims), |p| p.geometry.is_some());
    let mut fields = vec![(
        "specifier",
        Value::Specifier(if flat {
            Specifier::Def
        } else {
            Specifier::Over
        }),
    )];
    if flat {
        let ty = if p.is_some() { "Mesh" } else { "Xform" };
        fields.push(("typeName", Value::Token(ty)));
    }
    let attrs = match p {
        Some(p) => attributes(p, meta)?,
        None => Vec::new(),
    };
    if !attrs.is_empty() {
        let names = attrs.iter().map(|a| a.0).collect();
        fields.push(("properties", Value::TokenVector(names)));
    }
    if !node.children.is_empty() {
        fields.push(("primChildren", children(node)));
    }
    let ctx = |e: String| format!("{}: {e}", p.map_or(name, |p| &p.path));
    f.add_spec(path, SpecType::Prim, fields).map_err(ctx)?;
    for (attr, type_name, variability, value, more) in attrs {
        let a = f.add_path(path, attr, true);
        let mut fields = vec![
            ("typeName", Value::Token(type_name)),
            ("custom", Value::Bool(false)),
            ("variability", Value::Variability(variability)),
            ("default", value),
        ];
        fields.extend(more);
        f.add_spec(a, SpecType::Attribute, fields)
            .map_err(|e| ctx(format!("{attr}: {e}")))?;
    }
    for (cn, c) in &node.children {
        prim(f, path, cn, c, prims, meta)?;
    }
    Ok(())
}

/// The attributes of a baked prim in the usda writer's order: geometry (if written), the
/// transfer primvars, `subdivisionScheme` (with geometry).
fn attributes<'a>(p: &'a PrimTransfer, meta: &'a TransferMeta) -> Result<Vec<Attr<'a>>, String> {
    let nc = meta.bands * meta.bands;
    let bands = i32::try_from(meta.bands).map_err(|_| "too many bands".to_string())?;
    let varying = Variability::Varying;
    let mut v: Vec<Attr> = Vec::new();
    if let Some(g) = &p.geometry {
        let counts = Value::Ints(&g.face_vertex_counts);
        v.push(("faceVertexCounts", "int[]", varying, counts, vec![]));
        let indices = Value::Ints(&g.face_vertex_indices);
        v.push(("faceVertexIndices", "int[]", varying, indices, vec![]));
        if let Some((n, interp)) = &g.normals {
            let more = vec![("interpolation", Value::Token(interp.token()))];
            let normals = Value::Float3s(n.as_flattened());
            v.push(("normals", "normal3f[]", varying, normals, more));
        }
        let points = Value::Float3s(g.points.as_flattened());
        v.push(("points", "point3f[]", varying, points, vec![]));
    }
    for pv in primvars(p, nc) {
        pv.check(p)?;
        let custom = vec![
            ("bands", Value::Int(bands)),
            ("basis", Value::String(BASIS)),
            ("channels", Value::String(pv.channel_names())),
            ("frame", Value::String(FRAME)),
            ("kind", Value::String(&meta.kind)),
            ("quantity", Value::String(pv.quantity)),
        ];
        let elem = i32::try_from(pv.element_size).map_err(|_| "element size".to_string())?;
        let more = vec![
            ("customData", Value::Dictionary(custom)),
            ("elementSize", Value::Int(elem)),
            ("interpolation", Value::Token(p.interpolation.token())),
        ];
        let value = if pv.channels == 3 {
            Value::Float3s(pv.values)
        } else {
            Value::Floats(pv.values)
        };
        v.push((pv.name, pv.type_name(), varying, value, more));
    }
    if p.geometry.is_some() {
        let scheme = Value::Token("none");
        v.push((
            "subdivisionScheme",
            "token",
            Variability::Uniform,
            scheme,
            vec![],
        ));
    }
    Ok(v)
}
