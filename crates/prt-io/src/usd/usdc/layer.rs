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
//! - Per-texel bakes: the baked prim gets `apiSchemas` (token list op, prepended
//!   `MaterialBindingAPI`), a `texCoord2f[]` UV primvar with its geometry, and the relationship
//!   `material:binding:prtbake` (`custom` false, `variability` uniform, `targetPaths` an
//!   explicit path list op); the
//!   `PrtBakeMaterials` scope holds `def` Material and Shader prims whose attributes carry a
//!   `default` (token, string, asset, int, int2) or `connectionPaths` (explicit path list op) or
//!   neither (outputs), as [`crate::usd::shading`] describes them.
//!
//! The prim tree, primvar list, order and checks are the usda writer's ([`super::super::write`]).

use super::crate_file::{CrateFile, SpecType, Specifier, Value, Variability, ROOT};
use crate::usd::layer_model::{
    any_flat, check_uv, primvars, LayerInfo, Meta, Node, PrimTransfer, Primvar, TransferMeta,
};
use crate::usd::layer_tree::layer_tree;
use crate::usd::primvars::{BASIS, FRAME};
use crate::usd::shade_model::{binding_rel, Prop, ShadePrim, Shading, Val};
use crate::usd::usda_text::check_asset_path;

/// The crate file of the layer. Errors as [`crate::usd::write::to_usda`] does (non-finite
/// values, inconsistent lengths, bad prim paths).
pub(crate) fn to_crate(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<Vec<u8>, String> {
    let (root, shading) = layer_tree(layer, prims, meta)?;
    let bytes: usize = prims
        .iter()
        .map(|p| {
            let g = p.geometry.as_ref().map_or(0, |g| {
                12 * (g.points.len() + g.normals.as_ref().map_or(0, |n| n.0.len()))
                    + 8 * g.uv.as_ref().map_or(0, |u| u.1.len())
                    + 4 * (g.face_vertex_counts.len() + g.face_vertex_indices.len())
            });
            let pv = &p.primvars;
            let m = pv.matrix.as_ref().map_or(0, |m| m.len());
            4 * (pv.transfer.len() + m + pv.error.as_ref().map_or(0, Vec::len)) + g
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
        // The same asset-path rules as the text writer (usd-core refuses control characters).
        check_asset_path(s).map_err(|e| format!("sublayer: {e}"))?;
        fields.push(("subLayers", Value::StringVector(vec![s])));
        fields.push(("subLayerOffsets", Value::IdentityLayerOffsets(1)));
    }
    fields.push(("upAxis", Value::Token(&layer.up_axis)));
    if !root.children.is_empty() {
        fields.push(("primChildren", children(&root)));
    }
    f.add_spec(ROOT, SpecType::PseudoRoot, fields)
        .map_err(|e| format!("layer metadata: {e}"))?;
    let w = Writer {
        prims,
        meta,
        shading: &shading,
    };
    for (name, node) in &root.children {
        w.prim(&mut f, ROOT, name, node)?;
    }
    f.finish()
}

fn children(node: &Node) -> Value<'_> {
    Value::TokenVector(node.children.iter().map(|(n, _)| n.as_str()).collect())
}

/// One attribute: name, type name, variability, value, and its other fields.
type Attr<'a> = (
    String,
    &'a str,
    Variability,
    Value<'a>,
    Vec<(&'a str, Value<'a>)>,
);

/// The crate writer's context: the layer's prims, facts and shading.
struct Writer<'a> {
    prims: &'a [PrimTransfer],
    meta: &'a TransferMeta,
    shading: &'a Shading,
}

impl Writer<'_> {
    fn prim(&self, f: &mut CrateFile, parent: u32, name: &str, node: &Node) -> Result<(), String> {
        let path = f.add_path(parent, name, false);
        if node.scope {
            let names = self.shading.materials.iter().map(|m| m.name.as_str());
            let mut fields = vec![
                ("specifier", Value::Specifier(Specifier::Def)),
                ("typeName", Value::Token("Scope")),
            ];
            if !self.shading.materials.is_empty() {
                fields.push(("primChildren", Value::TokenVector(names.collect())));
            }
            f.add_spec(path, SpecType::Prim, fields)
                .map_err(|e| format!("{name}: {e}"))?;
            for m in &self.shading.materials {
                shade_prim(f, path, m)?;
            }
            return Ok(());
        }
        let p = node.prim.map(|i| &self.prims[i]);
        let bound = node.prim.and_then(|i| self.shading.bindings[i].as_deref());
        let flat = p.map_or_else(|| any_flat(node, self.prims), |p| p.geometry.is_some());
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
        if bound.is_some() {
            let schemas = Value::PrependedTokens(vec!["MaterialBindingAPI"]);
            fields.push(("apiSchemas", schemas));
        }
        if node.stale.inactive {
            fields.push(("active", Value::Bool(false)));
        }
        // The primvars' values in the USD layout, alive while the prim's specs are added.
        let nc = self.meta.bands * self.meta.bands;
        let pvs = p.map(|p| primvars(p, nc)).unwrap_or_default();
        let attrs = match p {
            Some(p) => attributes(p, &pvs, self.meta)?,
            None => Vec::new(),
        };
        let rel = binding_rel();
        let mut names: Vec<&str> = attrs.iter().map(|a| a.0.as_str()).collect();
        if bound.is_some() {
            names.push(&rel);
        }
        names.extend(node.stale.props.iter().map(|a| a.name.as_str()));
        names.extend(node.stale.rels.iter().map(String::as_str));
        if !names.is_empty() {
            fields.push(("properties", Value::TokenVector(names)));
        }
        if !node.children.is_empty() {
            fields.push(("primChildren", children(node)));
        }
        let ctx = |e: String| format!("{}: {e}", p.map_or(name, |p| &p.path));
        f.add_spec(path, SpecType::Prim, fields).map_err(ctx)?;
        for (attr, type_name, variability, value, more) in attrs {
            let a = f.add_path(path, &attr, true);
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
        if let Some(m) = bound {
            let r = f.add_path(path, &rel, true);
            let target = f.path(m).map_err(ctx)?;
            // usd-core's text reader authors a `rel` as uniform, not custom; without the field
            // it would read back `varying rel`.
            let fields = vec![
                ("custom", Value::Bool(false)),
                ("variability", Value::Variability(Variability::Uniform)),
                ("targetPaths", Value::ExplicitPaths(vec![target])),
            ];
            f.add_spec(r, SpecType::Relationship, fields)
                .map_err(|e| ctx(format!("{rel}: {e}")))?;
        }
        for a in &node.stale.props {
            prop_spec(f, path, a).map_err(ctx)?;
        }
        for r in &node.stale.rels {
            let at = f.add_path(path, r, true);
            let fields = vec![
                ("custom", Value::Bool(false)),
                ("variability", Value::Variability(Variability::Uniform)),
                ("targetPaths", Value::ExplicitPaths(Vec::new())),
            ];
            f.add_spec(at, SpecType::Relationship, fields)
                .map_err(|e| ctx(format!("{r}: {e}")))?;
        }
        for (cn, c) in &node.children {
            self.prim(f, path, cn, c)?;
        }
        Ok(())
    }
}

/// A `def` prim of the shading network, its attributes and children.
fn shade_prim(f: &mut CrateFile, parent: u32, sp: &ShadePrim) -> Result<(), String> {
    let path = f.add_path(parent, &sp.name, false);
    let mut fields = if sp.inactive {
        vec![
            ("specifier", Value::Specifier(Specifier::Over)),
            ("active", Value::Bool(false)),
        ]
    } else {
        vec![
            ("specifier", Value::Specifier(Specifier::Def)),
            ("typeName", Value::Token(sp.type_name)),
        ]
    };
    // Children before properties: the order usd-core's text reader gives a prim with both
    // (a Material's outputs and its shaders), so both forms traverse alike.
    if !sp.children.is_empty() {
        let names = sp.children.iter().map(|c| c.name.as_str()).collect();
        fields.push(("primChildren", Value::TokenVector(names)));
    }
    if !sp.props.is_empty() {
        let names = sp.props.iter().map(|a| a.name.as_str()).collect();
        fields.push(("properties", Value::TokenVector(names)));
    }
    let ctx = |e: String| format!("{}: {e}", sp.name);
    f.add_spec(path, SpecType::Prim, fields).map_err(ctx)?;
    for a in &sp.props {
        prop_spec(f, path, a).map_err(ctx)?;
    }
    for c in &sp.children {
        shade_prim(f, path, c)?;
    }
    Ok(())
}

/// The attribute spec of one shading property (or block) of the prim at `path`.
fn prop_spec(f: &mut CrateFile, path: u32, a: &Prop) -> Result<(), String> {
    let at = f.add_path(path, &a.name, true);
    let variability = if a.uniform {
        Variability::Uniform
    } else {
        Variability::Varying
    };
    let mut fields = vec![
        ("typeName", Value::Token(&a.type_name)),
        ("custom", Value::Bool(false)),
        ("variability", Value::Variability(variability)),
    ];
    match &a.value {
        Some(Val::Token(x)) => fields.push(("default", Value::Token(x))),
        Some(Val::String(x)) => fields.push(("default", Value::String(x))),
        Some(Val::Asset(x)) => fields.push(("default", Value::Asset(x))),
        Some(Val::Int(x)) => fields.push(("default", Value::Int(*x))),
        Some(Val::Int2(x)) => fields.push(("default", Value::Int2(*x))),
        Some(Val::Color3(x)) => fields.push(("default", Value::Vec3f(*x))),
        Some(Val::Block) => fields.push(("default", Value::Blocked)),
        None => {}
    }
    if let Some(c) = &a.connect {
        let target = f.path(c)?;
        fields.push(("connectionPaths", Value::ExplicitPaths(vec![target])));
    } else if a.disconnect {
        fields.push(("connectionPaths", Value::ExplicitPaths(Vec::new())));
    }
    f.add_spec(at, SpecType::Attribute, fields)
        .map_err(|e| format!("{}: {e}", a.name))
}

/// The attributes of a baked prim in the usda writer's order: geometry (if written), the
/// transfer primvars, `subdivisionScheme` (with geometry).
fn attributes<'a>(
    p: &'a PrimTransfer,
    pvs: &'a [Primvar],
    meta: &'a TransferMeta,
) -> Result<Vec<Attr<'a>>, String> {
    let bands = i32::try_from(meta.bands).map_err(|_| "too many bands".to_string())?;
    let varying = Variability::Varying;
    let mut v: Vec<Attr> = Vec::new();
    if let Some(g) = &p.geometry {
        let counts = Value::Ints(&g.face_vertex_counts);
        v.push(("faceVertexCounts".into(), "int[]", varying, counts, vec![]));
        let indices = Value::Ints(&g.face_vertex_indices);
        v.push((
            "faceVertexIndices".into(),
            "int[]",
            varying,
            indices,
            vec![],
        ));
        if let Some((n, interp)) = &g.normals {
            let more = vec![("interpolation", Value::Token(interp.token()))];
            let normals = Value::Float3s(n.as_flattened());
            v.push(("normals".into(), "normal3f[]", varying, normals, more));
        }
        let points = Value::Float3s(g.points.as_flattened());
        v.push(("points".into(), "point3f[]", varying, points, vec![]));
        if let Some((name, uv, interp)) = &g.uv {
            check_uv(p, g)?;
            let more = vec![("interpolation", Value::Token(interp.token()))];
            let uv = Value::Float2s(uv.as_flattened());
            v.push((
                format!("primvars:{name}"),
                "texCoord2f[]",
                varying,
                uv,
                more,
            ));
        }
    }
    for pv in pvs {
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
            (
                "interpolation",
                Value::Token(p.primvars.interpolation.token()),
            ),
        ];
        let value = match pv.channels {
            3 => Value::Float3s(&pv.values),
            4 => Value::Float4s(&pv.values),
            _ => Value::Floats(&pv.values),
        };
        v.push((pv.name.clone(), pv.type_name(), varying, value, more));
    }
    if p.geometry.is_some() {
        let scheme = Value::Token("none");
        v.push((
            "subdivisionScheme".into(),
            "token",
            Variability::Uniform,
            scheme,
            vec![],
        ));
    }
    Ok(v)
}
