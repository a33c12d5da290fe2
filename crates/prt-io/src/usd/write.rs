//! USD output: the baked transfer as primvars in a hand-written `.usda` layer, and the
//! in-memory description of that layer ([`LayerInfo`], [`PrimTransfer`], [`TransferMeta`]), its
//! prim tree and primvar list, shared with the binary writer ([`super::usdc`]).
//!
//! (openusd 0.6.0 can write usdc, but usd-core opens its output with every prim missing; both
//! forms are written here, byte for byte under our control.)
//!
//! The layer follows the contract stated in [`super::primvars`] (layer kinds, primvar names,
//! layouts, customData, customLayerData).
//!
//! Floats are printed in the shortest form that reads back to the same f32; a non-finite value
//! is an error, never written. The file is written atomically (temporary file, then rename).

use super::primvars::{Interpolation, BASIS, FRAME, TRANSFER, TRANSFER_ERROR, TRANSFER_MATRIX};
use super::usda_text::{double, floats, floats3, ints, quote, valid_identifier, vec3s};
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
        writeln!(
            s,
            "    subLayers = [\n        @{}@\n    ]",
            sub.replace('@', "\\@")
        )
        .ok();
    }
    writeln!(s, "    upAxis = {}\n)\n", quote(&layer.up_axis)).ok();

    let root = prim_tree(prims)?;
    for (name, node) in &root.children {
        write_node(&mut s, name, node, prims, meta, nc, 0)?;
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

fn write_node(
    s: &mut String,
    name: &str,
    node: &Node,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
    nc: usize,
    depth: usize,
) -> Result<(), String> {
    let pad = "    ".repeat(depth);
    let prim = node.prim.map(|i| &prims[i]);
    let flat = prim
        .map(|p| p.geometry.is_some())
        .unwrap_or_else(|| any_flat(node, prims));
    let head = match (flat, prim.is_some()) {
        (true, true) => format!("def Mesh {}", quote(name)),
        (true, false) => format!("def Xform {}", quote(name)),
        (false, _) => format!("over {}", quote(name)),
    };
    writeln!(s, "{pad}{head}\n{pad}{{").ok();
    if let Some(p) = prim {
        write_prim(s, p, meta, nc, &format!("{pad}    "))?;
    }
    for (i, (cn, c)) in node.children.iter().enumerate() {
        if i > 0 || prim.is_some() {
            s.push('\n');
        }
        write_node(s, cn, c, prims, meta, nc, depth + 1)?;
    }
    writeln!(s, "{pad}}}").ok();
    Ok(())
}

pub(super) fn any_flat(node: &Node, prims: &[PrimTransfer]) -> bool {
    node.prim.is_some_and(|i| prims[i].geometry.is_some())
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

/// `target` relative to the folder `from_dir` (both made absolute first), with `/` separators:
/// the sublayer path of an override layer written into `from_dir`.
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
    parts.extend(
        tc[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    let rel = parts.join("/");
    Ok(if rel.starts_with("..") {
        rel
    } else {
        format!("./{rel}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(sub: Option<&str>) -> LayerInfo {
        LayerInfo {
            sublayer: sub.map(Into::into),
            up_axis: "Y".into(),
            meters_per_unit: 0.01,
            default_prim: Some("World".into()),
            custom: vec![
                ("prtbake:version".into(), Meta::Str("0.1.0 \"q\"".into())),
                ("prtbake:rays".into(), Meta::Int(7)),
            ],
        }
    }

    #[test]
    fn override_layer_text() {
        let p = PrimTransfer {
            path: "/World/Mesh".into(),
            interpolation: Interpolation::Vertex,
            channels: 1,
            transfer: vec![0.1, 1e-7],
            matrix: None,
            error: Some(vec![0.25, 0.5]),
            geometry: None,
        };
        let t = to_usda(
            &layer(Some("./a.usdc")),
            &[p],
            &TransferMeta {
                bands: 1,
                kind: "shadowed".into(),
            },
        )
        .unwrap();
        assert!(t.starts_with("#usda 1.0\n"));
        assert!(
            t.contains("subLayers = [\n        @./a.usdc@\n    ]"),
            "{t}"
        );
        assert!(
            t.contains("over \"World\"\n{\n    over \"Mesh\"\n    {\n"),
            "{t}"
        );
        // Shortest round-trip floats.
        assert!(
            t.contains("float[] primvars:prt:transfer = [0.1, 0.0000001] ("),
            "{t}"
        );
        assert!(t.contains("elementSize = 1\n"), "{t}");
        assert!(
            t.contains(r#"string "prtbake:version" = "0.1.0 \"q\"""#),
            "{t}"
        );
        assert!(!t.contains("def "), "{t}");
    }

    #[test]
    fn flattened_stage_and_errors() {
        let g = Geometry {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            face_vertex_counts: vec![3],
            face_vertex_indices: vec![0, 1, 2],
            normals: None,
        };
        let p = PrimTransfer {
            path: "/Root/Mesh".into(),
            interpolation: Interpolation::FaceVarying,
            channels: 3,
            transfer: vec![0.5; 9],
            matrix: None,
            error: None,
            geometry: Some(g),
        };
        let meta = TransferMeta {
            bands: 1,
            kind: "unshadowed".into(),
        };
        let t = to_usda(&layer(None), std::slice::from_ref(&p), &meta).unwrap();
        assert!(
            t.contains("def Xform \"Root\"\n{\n    def Mesh \"Mesh\""),
            "{t}"
        );
        assert!(t.contains("float3[] primvars:prt:transfer = [(0.5, 0.5, 0.5), (0.5, 0.5, 0.5), (0.5, 0.5, 0.5)]"), "{t}");
        assert!(
            t.contains("uniform token subdivisionScheme = \"none\""),
            "{t}"
        );
        assert!(t.contains("interpolation = \"faceVarying\""), "{t}");
        // Non-finite values and wrong lengths are errors, not output.
        let mut bad = p.clone();
        bad.transfer[4] = f32::NAN;
        assert!(to_usda(&layer(None), &[bad], &meta)
            .unwrap_err()
            .contains("non-finite"));
        let mut bad = p.clone();
        bad.transfer.pop();
        assert!(to_usda(&layer(None), &[bad], &meta).is_err());
        let mut bad = p;
        bad.path = "/Root/1x".into();
        assert!(to_usda(&layer(None), &[bad], &meta)
            .unwrap_err()
            .contains("not a valid prim name"));
    }

    #[test]
    fn relative_paths() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(d.path().join("a/b")).unwrap();
        std::fs::create_dir_all(d.path().join("c")).unwrap();
        std::fs::write(d.path().join("a/b/x.usdc"), b"").unwrap();
        assert_eq!(
            relative_path(&d.path().join("a/b/x.usdc"), &d.path().join("c")).unwrap(),
            "../a/b/x.usdc"
        );
        assert_eq!(
            relative_path(&d.path().join("a/b/x.usdc"), &d.path().join("a")).unwrap(),
            "./b/x.usdc"
        );
    }
}
