//! Scene input for the bake: every mesh of an asset with the topology the USD writer needs to put
//! results back per original point or per original face-vertex.
//!
//! [`read_scene`] reads USD (`.usd`, `.usda`, `.usdc`, `.usdz`, through the pure-Rust `openusd`
//! crate 0.6.0) and the single-mesh formats of [`crate::mesh`] (OBJ, OFF, PLY).
//!
//! USD specifics:
//! - Every `Mesh` prim at or under the default prim (or the whole stage if none is set), or at or
//!   under `--prim PATH`, that the default traversal predicate visits (active, loaded, defined,
//!   non-abstract), instance proxies included: the meshes of every instance of an instanceable
//!   prim are read in their own placement and flagged [`SourceMesh::instance_proxy`] (they shadow
//!   the rest of the scene like any mesh; see the USD writer for where their transfer goes).
//! - Points are taken to *stage space*: the prim's `xformOpOrder` and those of its ancestors are
//!   composed (up to a `!resetXformStack!`), at the default time (the first time sample when only
//!   samples are authored). Normals go through the inverse transpose.
//! - `upAxis` and `metersPerUnit` are reported and carried into the output layer, not applied:
//!   the SH basis is a function of directions in the asset's own (stage) space with z as the polar
//!   axis whatever `upAxis` says (REFERENCE.md section 1), and distances do not enter transfer
//!   (shadowing and interreflection are scale-invariant, and ray offsets are relative to the
//!   scene's extent). Rotating a y-up asset to z-up would change the coefficients a renderer
//!   reading them in stage space gets, so the points stay in stage units and axes.
//! - n-gons: fan triangulation when the polygon is convex, ear clipping otherwise (in the plane of
//!   its Newell normal). Faces with fewer than 3 vertices are skipped (counted).
//! - Normals: `primvars:normals` (preferred, may be indexed) or `normals`, interpolation `vertex`,
//!   `varying` (same as vertex on a mesh), `faceVarying` or `uniform`; anything else is ignored with a
//!   warning and normals are computed.
//! - `primvars:displayColor` as albedo where authored: `constant`, `uniform` (per face), `vertex`,
//!   `varying`, `faceVarying` (averaged over each face's corners: the bake takes one albedo per
//!   face or per vertex). Values are clamped to `[0, 1]` (clamped count reported).
//!
//! Limitations of openusd 0.6.0 surface as errors naming the file and the reader.

use crate::IoError;
use glam::{DMat3, DMat4, DVec3};
use openusd::{sdf, usd};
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
}

/// File extensions read as USD.
pub fn is_usd_path(path: &Path) -> bool {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    matches!(ext.as_str(), "usd" | "usda" | "usdc" | "usdz")
}

/// Reads every mesh of `path` (USD, OBJ, OFF, PLY). `prim` selects a USD prim subtree (an error
/// for other formats).
pub fn read_scene(path: &Path, prim: Option<&str>) -> Result<Scene, IoError> {
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    if is_usd_path(path) {
        let head = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
        if head.starts_with(b"#usda") {
            check_usda_text(&head).map_err(|m| IoError::input(path, m))?;
        }
        return crate::guarded(path, "USD reader (openusd 0.6.0)", || read_usd(path, prim));
    }
    if prim.is_some() {
        return Err(IoError::input(path, "--prim applies to USD assets only"));
    }
    let m = crate::mesh::read_mesh(path)?;
    Ok(Scene {
        meshes: vec![from_triangles("/Root/Mesh", m)],
        is_usd: false,
        up_axis: "Z".into(),
        meters_per_unit: 1.0,
        default_prim: Some("Root".into()),
        warnings: Vec::new(),
    })
}

/// Wraps a triangle mesh (OBJ/OFF/PLY) as a [`SourceMesh`] whose faces are its triangles.
pub fn from_triangles(path: &str, m: crate::mesh::MeshData) -> SourceMesh {
    let nt = m.indices.len();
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
    }
}

fn read_usd(path: &Path, prim: Option<&str>) -> Result<Scene, IoError> {
    let lossy = path.to_string_lossy();
    let stage = usd::Stage::open(&lossy).map_err(|e| {
        IoError::input(
            path,
            format!("cannot open USD stage (openusd 0.6.0 reader): {e:#}"),
        )
    })?;
    let up_axis = match stage.stage_metadata("upAxis") {
        Ok(Some(v)) => v
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .unwrap_or_else(|| "Y".into()),
        _ => "Y".into(),
    };
    let meters_per_unit = match stage.stage_metadata("metersPerUnit") {
        Ok(Some(v)) => v.try_as_double().unwrap_or(0.01),
        _ => 0.01,
    };
    let default_prim = stage.default_prim().map(|t| t.as_str().to_string());
    let root = match (prim, &default_prim) {
        (Some(p), _) => {
            let sp = sdf::Path::new(p)
                .map_err(|e| IoError::input(path, format!("--prim '{p}': {e}")))?;
            if !stage.prim(sp.clone()).is_valid().unwrap_or(false) {
                return Err(IoError::input(
                    path,
                    format!("--prim '{p}': no prim at this path"),
                ));
            }
            Some(sp)
        }
        (None, Some(d)) => sdf::Path::new(&format!("/{d}")).ok(),
        (None, None) => None,
    };
    let mut paths = Vec::new();
    stage
        .traverse(usd::PrimPredicate::DEFAULT_PROXIES, |p| {
            if root.as_ref().is_none_or(|r| p.has_prefix(r)) {
                paths.push(p.clone());
            }
        })
        .map_err(|e| IoError::input(path, format!("cannot traverse the stage: {e:#}")))?;
    let mut scene = Scene {
        meshes: Vec::new(),
        is_usd: true,
        up_axis,
        meters_per_unit,
        default_prim,
        warnings: Vec::new(),
    };
    for p in paths {
        let prim = stage.prim(p.clone());
        let ty = prim
            .type_name()
            .map_err(|e| IoError::input(path, format!("{}: {e:#}", p.as_str())))?;
        if ty.as_ref().map(|t| t.as_str()) != Some("Mesh") {
            continue;
        }
        let mut m = read_usd_mesh(&stage, &prim, &mut scene.warnings).map_err(|e| match e {
            Fault::Input(m) => IoError::input(path, format!("{}: {m}", p.as_str())),
            Fault::Data(m) => IoError::data(path, format!("{}: {m}", p.as_str())),
        })?;
        m.instance_proxy = prim
            .is_instance_proxy()
            .map_err(|e| IoError::input(path, format!("{}: {e:#}", p.as_str())))?;
        scene.meshes.push(m);
    }
    if scene.meshes.is_empty() {
        let under = root
            .map(|r| format!(" under {}", r.as_str()))
            .unwrap_or_default();
        return Err(IoError::data(path, format!("no Mesh prim{under}")));
    }
    Ok(scene)
}

/// Deepest `(`/`[`/`{` nesting accepted in a usda file (real layers stay below 20).
const MAX_USDA_NESTING: usize = 256;

/// Checks of usda text that openusd 0.6.0 does not survive, made before it sees the file: a prim
/// name that is not an identifier (`def Xform "Ro}"` overflows its stack: a fuzzer finding, which
/// no `catch_unwind` can catch) and nesting deep enough to exhaust a recursive parser. USD itself
/// requires prim names to be identifiers (`[A-Za-z_][A-Za-z0-9_]*`).
pub fn check_usda_text(bytes: &[u8]) -> Result<(), String> {
    let ident = |s: &[u8]| {
        !s.is_empty()
            && (s[0].is_ascii_alphabetic() || s[0] == b'_')
            && s.iter().all(|c| c.is_ascii_alphanumeric() || *c == b'_')
    };
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let line_of = |i: usize| bytes[..i].iter().filter(|&&c| c == b'\n').count() + 1;
    let (mut i, mut depth) = (0, 0usize);
    // Skip the `#usda 1.0` line.
    while i < bytes.len() && bytes[i] != b'\n' {
        i += 1;
    }
    // The end of a string starting at `i` (single or triple quoted, ' or ").
    let string_end = |i: usize| -> usize {
        let q = bytes[i];
        let triple = bytes[i..].starts_with(&[q, q, q]);
        let mut j = i + if triple { 3 } else { 1 };
        while j < bytes.len() {
            if bytes[j] == b'\\' {
                j += 2;
                continue;
            }
            if triple && bytes[j..].starts_with(&[q, q, q]) {
                return j + 3;
            }
            if !triple && bytes[j] == q {
                return j + 1;
            }
            j += 1;
        }
        j
    };
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'"' | b'\'' => i = string_end(i),
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_USDA_NESTING {
                    return Err(format!(
                        "line {}: nesting deeper than {MAX_USDA_NESTING} levels",
                        line_of(i)
                    ));
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                i += 1;
            }
            _ if word(c) => {
                let start = i;
                while i < bytes.len() && word(bytes[i]) {
                    i += 1;
                }
                let w = &bytes[start..i];
                if !(w == b"def" || w == b"over" || w == b"class")
                    || (start > 0 && bytes[start - 1] == b'.')
                {
                    continue;
                }
                // specifier [TypeName] "name"
                let skip_ws = |mut k: usize| {
                    while k < bytes.len() && bytes[k].is_ascii_whitespace() {
                        k += 1;
                    }
                    k
                };
                let mut k = skip_ws(i);
                while k < bytes.len() && (word(bytes[k]) || bytes[k] == b'.') {
                    k += 1;
                }
                k = skip_ws(k);
                if k < bytes.len() && bytes[k] == b'"' {
                    let end = string_end(k);
                    let name = &bytes[k + 1..end.saturating_sub(1).max(k + 1)];
                    if !ident(name) {
                        return Err(format!(
                            "line {}: prim name \"{}\" is not an identifier ([A-Za-z_][A-Za-z0-9_]*)",
                            line_of(start),
                            String::from_utf8_lossy(name).escape_debug()
                        ));
                    }
                    i = end;
                }
            }
            _ => i += 1,
        }
    }
    Ok(())
}

enum Fault {
    Input(String),
    Data(String),
}

fn input(e: impl std::fmt::Display) -> Fault {
    Fault::Input(e.to_string())
}

/// Value of an attribute at the default time, or its first time sample.
fn value(prim: &usd::Prim, name: &str) -> Result<Option<sdf::Value>, Fault> {
    let a = prim.attribute(name);
    if let Some(v) = a
        .get::<sdf::Value>()
        .map_err(|e| input(format!("{name}: {e:#}")))?
    {
        if !matches!(v, sdf::Value::ValueBlock) {
            return Ok(Some(v));
        }
        return Ok(None);
    }
    let times = a.time_sample_times().unwrap_or_default();
    match times.first() {
        Some(&t) => a
            .get_at::<sdf::Value>(usd::TimeCode::new(t))
            .map_err(|e| input(format!("{name}: {e:#}"))),
        None => Ok(None),
    }
}

fn metadata_token(prim: &usd::Prim, name: &str, key: &str) -> Option<String> {
    prim.attribute(name)
        .get_metadata::<sdf::Value>(key)
        .ok()
        .flatten()
        .and_then(|v| {
            v.clone()
                .try_as_token()
                .map(|t| t.as_str().to_string())
                .or_else(|| v.try_as_string())
        })
}

fn vec3s(v: sdf::Value, what: &str) -> Result<Vec<[f64; 3]>, Fault> {
    Ok(match v {
        sdf::Value::Vec3fVec(a) => a
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect(),
        sdf::Value::Vec3dVec(a) => a.iter().map(|p| <[f64; 3]>::from(*p)).collect(),
        sdf::Value::Vec3hVec(a) => a
            .iter()
            .map(|p| [p.x.to_f64(), p.y.to_f64(), p.z.to_f64()])
            .collect(),
        other => {
            return Err(Fault::Data(format!(
                "{what}: expected a 3-vector array, found {}",
                value_kind(&other)
            )))
        }
    })
}

fn ints(v: sdf::Value, what: &str) -> Result<Vec<i64>, Fault> {
    Ok(match v {
        sdf::Value::IntVec(a) => a.iter().map(|&i| i as i64).collect(),
        sdf::Value::Int64Vec(a) => a,
        sdf::Value::UintVec(a) => a.iter().map(|&i| i as i64).collect(),
        other => {
            return Err(Fault::Data(format!(
                "{what}: expected an int array, found {}",
                value_kind(&other)
            )))
        }
    })
}

fn value_kind(v: &sdf::Value) -> String {
    let s = format!("{v:?}");
    s.split(['(', ' ', '{']).next().unwrap_or("?").to_string()
}

/// A primvar's values (indices resolved) and its interpolation token.
type Primvar3 = (Vec<[f64; 3]>, String);

/// Reads a primvar with its interpolation, resolving `:indices`.
fn primvar3(prim: &usd::Prim, name: &str) -> Result<Option<Primvar3>, Fault> {
    let Some(v) = value(prim, name)? else {
        return Ok(None);
    };
    let vals = match v {
        // A single constant colour authored as a scalar.
        sdf::Value::Vec3f(p) => vec![[p.x as f64, p.y as f64, p.z as f64]],
        sdf::Value::Vec3d(p) => vec![<[f64; 3]>::from(p)],
        other => vec3s(other, name)?,
    };
    let interp = metadata_token(prim, name, "interpolation").unwrap_or_else(|| "constant".into());
    let vals = match value(prim, &format!("{name}:indices"))? {
        Some(iv) => {
            let idx = ints(iv, &format!("{name}:indices"))?;
            idx.iter()
                .enumerate()
                .map(|(k, &i)| {
                    vals.get(usize::try_from(i).unwrap_or(usize::MAX))
                        .copied()
                        .ok_or_else(|| {
                            Fault::Data(format!(
                                "{name}:indices[{k}] = {i} is out of range (0..{})",
                                vals.len()
                            ))
                        })
                })
                .collect::<Result<_, _>>()?
        }
        None => vals,
    };
    Ok(Some((vals, interp)))
}

/// The prim's local-to-world (stage space) transform, column-vector convention.
fn world_transform(stage: &usd::Stage, path: &sdf::Path) -> Result<DMat4, Fault> {
    let mut m = DMat4::IDENTITY;
    let mut cur = Some(path.clone());
    while let Some(p) = cur {
        if p.is_abs_root() {
            break;
        }
        let prim = stage.prim(p.clone());
        let (local, reset) = local_transform(&prim)?;
        m = local * m;
        if reset {
            break;
        }
        cur = p.parent();
    }
    Ok(m)
}

/// Composes `xformOpOrder` (USD row-vector convention: the first op is outermost, so with column
/// vectors the product is op_0 * op_1 * ... * op_n). Returns the matrix and whether the stack
/// resets its parents' transforms.
fn local_transform(prim: &usd::Prim) -> Result<(DMat4, bool), Fault> {
    let order: Vec<String> = match value(prim, "xformOpOrder")? {
        Some(sdf::Value::TokenVec(v)) => v.iter().map(|t| t.as_str().to_string()).collect(),
        Some(sdf::Value::StringVec(v)) => v,
        _ => return Ok((DMat4::IDENTITY, false)),
    };
    let mut m = DMat4::IDENTITY;
    let mut reset = false;
    for (i, op) in order.iter().enumerate() {
        if op == "!resetXformStack!" {
            if i != 0 {
                return Err(Fault::Data(
                    "xformOpOrder: !resetXformStack! is only valid first".into(),
                ));
            }
            reset = true;
            continue;
        }
        let (inverted, name) = match op.strip_prefix("!invert!") {
            Some(s) => (true, s),
            None => (false, op.as_str()),
        };
        let Some(v) = value(prim, name)? else {
            return Err(Fault::Data(format!(
                "xformOpOrder names {name}, which has no value"
            )));
        };
        let kind = name.strip_prefix("xformOp:").unwrap_or(name);
        let kind = kind.split(':').next().unwrap_or(kind);
        let mut op_m = op_matrix(kind, &v).ok_or_else(|| {
            Fault::Data(format!(
                "{name}: unsupported xformOp or value type {}",
                value_kind(&v)
            ))
        })?;
        if inverted {
            if op_m.determinant().abs() < 1e-300 {
                return Err(Fault::Data(format!(
                    "{op}: singular matrix cannot be inverted"
                )));
            }
            op_m = op_m.inverse();
        }
        m *= op_m;
    }
    Ok((m, reset))
}

fn scalar(v: &sdf::Value) -> Option<f64> {
    match v {
        sdf::Value::Double(d) => Some(*d),
        sdf::Value::Float(f) => Some(*f as f64),
        sdf::Value::Half(h) => Some(h.to_f64()),
        _ => None,
    }
}

fn vec3(v: &sdf::Value) -> Option<DVec3> {
    match v {
        sdf::Value::Vec3d(a) => Some(DVec3::from(<[f64; 3]>::from(*a))),
        sdf::Value::Vec3f(a) => Some(DVec3::new(a.x as f64, a.y as f64, a.z as f64)),
        sdf::Value::Vec3h(a) => Some(DVec3::new(a.x.to_f64(), a.y.to_f64(), a.z.to_f64())),
        _ => None,
    }
}

/// One xformOp as a column-vector matrix. Rotations are in degrees; `rotateXYZ` applies X first
/// (USD's definition), i.e. M = Rz Ry Rx for column vectors.
fn op_matrix(kind: &str, v: &sdf::Value) -> Option<DMat4> {
    let rot = |axis: char, deg: f64| match axis {
        'X' => DMat4::from_rotation_x(deg.to_radians()),
        'Y' => DMat4::from_rotation_y(deg.to_radians()),
        _ => DMat4::from_rotation_z(deg.to_radians()),
    };
    Some(match kind {
        "translate" => DMat4::from_translation(vec3(v)?),
        "scale" => DMat4::from_scale(vec3(v)?),
        "translateX" | "translateY" | "translateZ" | "scaleX" | "scaleY" | "scaleZ" => {
            let s = scalar(v)?;
            let axis = kind.as_bytes()[kind.len() - 1];
            let idx = (axis - b'X') as usize;
            if kind.starts_with("translate") {
                let mut t = DVec3::ZERO;
                t[idx] = s;
                DMat4::from_translation(t)
            } else {
                let mut t = DVec3::ONE;
                t[idx] = s;
                DMat4::from_scale(t)
            }
        }
        "rotateX" | "rotateY" | "rotateZ" => rot(kind.chars().last()?, scalar(v)?),
        k if k.len() == 9 && k.starts_with("rotate") => {
            let a = vec3(v)?;
            let axes: Vec<char> = k[6..].chars().collect();
            let angle = |c: char| a[(c as u8 - b'X') as usize];
            // The first letter's rotation applies first (innermost).
            rot(axes[2], angle(axes[2]))
                * rot(axes[1], angle(axes[1]))
                * rot(axes[0], angle(axes[0]))
        }
        "orient" => {
            let (w, x, y, z) = match v {
                sdf::Value::Quatd(q) => {
                    let a = <[f64; 4]>::from(*q);
                    (a[0], a[1], a[2], a[3])
                }
                sdf::Value::Quatf(q) => (q.w as f64, q.x as f64, q.y as f64, q.z as f64),
                sdf::Value::Quath(q) => (q.w.to_f64(), q.x.to_f64(), q.y.to_f64(), q.z.to_f64()),
                _ => return None,
            };
            DMat4::from_quat(glam::DQuat::from_xyzw(x, y, z, w).normalize())
        }
        // USD matrices are row-major for row vectors, translation in the last row: the same 16
        // numbers are glam's column-major array for column vectors.
        "transform" => match v {
            sdf::Value::Matrix4d(m) => DMat4::from_cols_array(&m.0),
            _ => return None,
        },
        _ => return None,
    })
}

fn read_usd_mesh(
    stage: &usd::Stage,
    prim: &usd::Prim,
    warnings: &mut Vec<String>,
) -> Result<SourceMesh, Fault> {
    let pname = prim.path().as_str().to_string();
    let points =
        value(prim, "points")?.ok_or_else(|| Fault::Data("the mesh has no points".into()))?;
    let points = vec3s(points, "points")?;
    if let Some((i, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| p.iter().any(|c| !c.is_finite()))
    {
        return Err(Fault::Data(format!("point {i} is not finite: {p:?}")));
    }
    let counts = ints(
        value(prim, "faceVertexCounts")?
            .ok_or_else(|| Fault::Data("no faceVertexCounts".into()))?,
        "faceVertexCounts",
    )?;
    let fvi = ints(
        value(prim, "faceVertexIndices")?
            .ok_or_else(|| Fault::Data("no faceVertexIndices".into()))?,
        "faceVertexIndices",
    )?;
    let np = points.len();
    if np > u32::MAX as usize {
        return Err(Fault::Data(format!(
            "{np} points exceed the u32 index range"
        )));
    }
    if let Some((k, &c)) = counts.iter().enumerate().find(|(_, &c)| c < 0) {
        return Err(Fault::Data(format!(
            "faceVertexCounts[{k}] = {c} is negative"
        )));
    }
    let total: i64 = counts.iter().sum();
    if total != fvi.len() as i64 {
        return Err(Fault::Data(format!(
            "faceVertexCounts sum to {total} but faceVertexIndices has {} entries",
            fvi.len()
        )));
    }
    if let Some((k, &i)) = fvi
        .iter()
        .enumerate()
        .find(|(_, &i)| i < 0 || i as usize >= np)
    {
        return Err(Fault::Data(format!(
            "faceVertexIndices[{k}] = {i} is out of range (0..{np})"
        )));
    }
    let world = world_transform(stage, prim.path())?;
    let normal_m = DMat3::from_mat4(world).inverse().transpose();
    let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
    let positions: Vec<[f32; 3]> = points
        .iter()
        .map(|p| world.transform_point3(DVec3::from(*p)).as_vec3().to_array())
        .collect();
    if let Some((i, p)) = positions
        .iter()
        .enumerate()
        .find(|(_, p)| p.iter().any(|c| !c.is_finite()))
    {
        return Err(Fault::Data(format!(
            "point {i} is not finite after the prim's transform: {p:?}"
        )));
    }
    let counts: Vec<u32> = counts.iter().map(|&c| c as u32).collect();
    let fvi: Vec<u32> = fvi.iter().map(|&i| i as u32).collect();
    // Left-handed meshes wind clockwise: the bake only needs consistent normals (it uses the
    // authored or area-weighted ones), but keep triangle winding counter-clockwise in stage space.
    let left = metadata_uniform(prim, "orientation").as_deref() == Some("leftHanded");
    let flip = left != mirrored;
    let (triangles, triangle_corners, skipped) = triangulate(&positions, &counts, &fvi, flip);
    if skipped > 0 {
        warnings.push(format!(
            "{pname}: {skipped} faces with fewer than 3 vertices skipped"
        ));
    }
    if triangles.is_empty() {
        return Err(Fault::Data(
            "the mesh has no faces with 3 or more vertices".into(),
        ));
    }
    crate::mesh::check_extent(&positions).map_err(Fault::Data)?;
    crate::mesh::check_triangles(&positions, &triangles).map_err(Fault::Data)?;
    let nf = counts.len();
    let nc = fvi.len();

    // Normals.
    let normals_src = match primvar3(prim, "primvars:normals")? {
        Some(x) => Some(("primvars:normals", x)),
        None => primvar3(prim, "normals")?.map(|(v, i)| {
            // `normals` is not a primvar: its fallback interpolation is vertex.
            let i = metadata_token(prim, "normals", "interpolation")
                .map(|_| i)
                .unwrap_or_else(|| "vertex".into());
            ("normals", (v, i))
        }),
    };
    let xf_n = |n: &[f64; 3]| -> [f32; 3] {
        let v = normal_m * DVec3::from(*n);
        let v = if left { -v } else { v };
        v.as_vec3().to_array()
    };
    let mut normals = MeshNormals::None;
    if let Some((name, (vals, interp))) = normals_src {
        let n = vals.len();
        normals = match (interp.as_str(), n) {
            ("vertex" | "varying", n) if n == np => {
                MeshNormals::Vertex(vals.iter().map(xf_n).collect())
            }
            ("faceVarying", n) if n == nc => MeshNormals::Corner(vals.iter().map(xf_n).collect()),
            ("uniform", n) if n == nf => {
                let mut c = Vec::with_capacity(nc);
                for (f, &k) in counts.iter().enumerate() {
                    c.extend(std::iter::repeat_n(xf_n(&vals[f]), k as usize));
                }
                MeshNormals::Corner(c)
            }
            _ => {
                warnings.push(format!(
                    "{pname}: {name} has {n} values with interpolation {interp} ({np} points, {nf} faces, {nc} face-vertices): ignored, normals computed"
                ));
                MeshNormals::None
            }
        };
        let bad = match &normals {
            MeshNormals::Vertex(v) | MeshNormals::Corner(v) => v
                .iter()
                .any(|n| n.iter().any(|c| !c.is_finite()) || n.iter().all(|&c| c == 0.0)),
            MeshNormals::None => false,
        };
        if bad {
            warnings.push(format!(
                "{pname}: {name} has zero or non-finite normals: ignored, normals computed"
            ));
            normals = MeshNormals::None;
        }
    }

    // displayColor.
    let mut albedo = MeshAlbedo::None;
    if let Some((vals, interp)) = primvar3(prim, "primvars:displayColor")? {
        let mut clamped = 0usize;
        let vals: Vec<[f64; 3]> = vals
            .iter()
            .map(|c| {
                c.map(|x| {
                    let y = if x.is_finite() {
                        x.clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    clamped += (y != x) as usize;
                    y
                })
            })
            .collect();
        if clamped > 0 {
            warnings.push(format!(
                "{pname}: {clamped} displayColor channels clamped to [0, 1]"
            ));
        }
        let n = vals.len();
        albedo = match (interp.as_str(), n) {
            ("constant", 1..) => MeshAlbedo::Constant(vals[0]),
            ("uniform", n) if n == nf => MeshAlbedo::Face(vals),
            ("vertex" | "varying", n) if n == np => MeshAlbedo::Vertex(vals),
            ("faceVarying", n) if n == nc => {
                let mut out = Vec::with_capacity(nf);
                let mut o = 0usize;
                for &k in &counts {
                    let k = k as usize;
                    let mut s = [0.0; 3];
                    for c in &vals[o..o + k] {
                        for j in 0..3 {
                            s[j] += c[j];
                        }
                    }
                    out.push(if k > 0 {
                        s.map(|x| (x / k as f64).clamp(0.0, 1.0))
                    } else {
                        [0.0; 3]
                    });
                    o += k;
                }
                MeshAlbedo::Face(out)
            }
            _ => {
                warnings.push(format!(
                    "{pname}: primvars:displayColor has {n} values with interpolation {interp}: ignored, --albedo used"
                ));
                MeshAlbedo::None
            }
        };
    }
    Ok(SourceMesh {
        path: pname,
        positions,
        face_vertex_counts: counts,
        face_vertex_indices: fvi,
        triangles,
        triangle_corners,
        normals,
        albedo,
        instance_proxy: false,
    })
}

fn metadata_uniform(prim: &usd::Prim, name: &str) -> Option<String> {
    prim.attribute(name)
        .get::<sdf::Value>()
        .ok()
        .flatten()
        .and_then(|v| v.try_as_token().map(|t| t.as_str().to_string()))
}

/// Triangulates polygons: a fan when convex, ear clipping otherwise. Returns the triangles, the
/// original face-vertex of each triangle corner, and the number of skipped (< 3 vertex) faces.
/// `flip` reverses the winding (left-handed or mirrored prims).
pub fn triangulate(
    positions: &[[f32; 3]],
    counts: &[u32],
    fvi: &[u32],
    flip: bool,
) -> (Vec<[u32; 3]>, Vec<[u32; 3]>, usize) {
    let mut tris = Vec::with_capacity(fvi.len());
    let mut corners = Vec::with_capacity(fvi.len());
    let mut skipped = 0;
    let mut o = 0usize;
    let mut emit = |c: [usize; 3]| {
        let c = if flip { [c[0], c[2], c[1]] } else { c };
        tris.push(c.map(|k| fvi[k]));
        corners.push(c.map(|k| k as u32));
    };
    for &k in counts {
        let k = k as usize;
        let face: Vec<usize> = (o..o + k).collect();
        o += k;
        if k < 3 {
            skipped += 1;
            continue;
        }
        if k == 3 {
            emit([face[0], face[1], face[2]]);
            continue;
        }
        let p = |c: usize| DVec3::from(positions[fvi[c] as usize].map(|x| x as f64));
        // Newell normal: robust plane normal of a (possibly non-planar) polygon.
        let mut nrm = DVec3::ZERO;
        for j in 0..k {
            let (a, b) = (p(face[j]), p(face[(j + 1) % k]));
            nrm += DVec3::new(
                (a.y - b.y) * (a.z + b.z),
                (a.z - b.z) * (a.x + b.x),
                (a.x - b.x) * (a.y + b.y),
            );
        }
        let convex = (0..k).all(|j| {
            let (a, b, c) = (p(face[j]), p(face[(j + 1) % k]), p(face[(j + 2) % k]));
            (b - a).cross(c - b).dot(nrm) >= 0.0
        });
        if convex || nrm.length_squared() == 0.0 {
            for j in 1..k - 1 {
                emit([face[0], face[j], face[j + 1]]);
            }
            continue;
        }
        // Ear clipping in the polygon's plane (O(k^2) per face: n-gons in assets are small).
        let mut ring = face.clone();
        let mut guard = 0;
        while ring.len() > 3 && guard < 4 * k * k {
            guard += 1;
            let m = ring.len();
            let mut clipped = false;
            for j in 0..m {
                let (ia, ib, ic) = (ring[(j + m - 1) % m], ring[j], ring[(j + 1) % m]);
                let (a, b, c) = (p(ia), p(ib), p(ic));
                if (b - a).cross(c - b).dot(nrm) <= 0.0 {
                    continue; // reflex or degenerate corner
                }
                let inside = ring.iter().any(|&q| {
                    if q == ia || q == ib || q == ic {
                        return false;
                    }
                    let x = p(q);
                    let s1 = (b - a).cross(x - a).dot(nrm);
                    let s2 = (c - b).cross(x - b).dot(nrm);
                    let s3 = (a - c).cross(x - c).dot(nrm);
                    s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0
                });
                if inside {
                    continue;
                }
                emit([ia, ib, ic]);
                ring.remove(j);
                clipped = true;
                break;
            }
            if !clipped {
                break;
            }
        }
        // Whatever is left (3 vertices, or a degenerate remainder) as a fan.
        for j in 1..ring.len().saturating_sub(1) {
            emit([ring[0], ring[j], ring[j + 1]]);
        }
    }
    (tris, corners, skipped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usda_prim_names_and_nesting_are_checked_before_openusd() {
        // Fuzzer findings: these overflowed openusd 0.6.0's stack (an abort, not a panic).
        let layer = |name: &str| {
            format!("#usda 1.0\n(\n    defaultPrim = \"Root\"\n)\ndef Xform \"{name}\"\n{{\n    def Mesh \"Tri\" {{}}\n}}\n")
        };
        for bad in ["Ro}", "Root\0\0 x", "TexIndices = [0, 1, 7]"] {
            let e = check_usda_text(layer(bad).as_bytes()).unwrap_err();
            assert!(
                e.contains("is not an identifier") && e.contains("line 5"),
                "{e}"
            );
        }
        check_usda_text(layer("Root_1").as_bytes()).unwrap();
        // Strings and comments may hold anything; `class` and `def` inside words are not specifiers.
        let ok = "#usda 1.0\n(\n doc = \"\"\"def X \"a}\" \"\"\"\n)\n# def Xform \"b}\"\ndef Xform \"R\" { custom string default = \"def\" }\n";
        check_usda_text(ok.as_bytes()).unwrap();
        let deep = format!("#usda 1.0\n{}", "[".repeat(300));
        assert!(check_usda_text(deep.as_bytes())
            .unwrap_err()
            .contains("nesting deeper than 256"));
        // Through read_scene: an input error naming the file.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.usda");
        std::fs::write(&p, layer("Ro}")).unwrap();
        let e = read_scene(&p, None).unwrap_err();
        assert!(
            matches!(e, IoError::Input { .. }) && e.to_string().contains("bad.usda"),
            "{e}"
        );
    }

    #[test]
    fn fan_for_convex_ear_clipping_for_concave() {
        // A convex quad: 2 triangles, each corner maps to its original face-vertex.
        let pos = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];
        let (t, c, s) = triangulate(&pos, &[4], &[0, 1, 2, 3], false);
        assert_eq!(
            (t, c, s),
            (vec![[0, 1, 2], [0, 2, 3]], vec![[0, 1, 2], [0, 2, 3]], 0)
        );
        // An L-shaped hexagon (reflex at vertex 3): the fan from 0 would cover the notch. Every
        // triangle must be counter-clockwise (+z) and the areas must sum to the polygon's, 3.
        let pos = [
            [0., 0., 0.],
            [2., 0., 0.],
            [2., 1., 0.],
            [1., 1., 0.],
            [1., 2., 0.],
            [0., 2., 0.],
        ];
        let (t, _, _) = triangulate(&pos, &[6], &[0, 1, 2, 3, 4, 5], false);
        assert_eq!(t.len(), 4);
        let mut area = 0.0;
        for tri in &t {
            let [a, b, c] = tri.map(|i| DVec3::from(pos[i as usize].map(|x| x as f64)));
            let z = (b - a).cross(c - a).z;
            assert!(z > 0.0, "{tri:?} is clockwise");
            area += z / 2.0;
        }
        assert!((area - 3.0).abs() < 1e-12, "{area}");
        // Faces with < 3 vertices are skipped and counted.
        let (t, _, s) = triangulate(&pos, &[2, 3], &[0, 1, 0, 1, 2], false);
        assert_eq!((t.len(), s), (1, 1));
    }

    #[test]
    fn xform_ops_compose_like_usd() {
        // translate then rotateZ 90 (listed order translate, rotateZ: rotate applies first).
        let t = op_matrix("translate", &sdf::Value::Vec3d([1.0, 2.0, 3.0].into())).unwrap();
        let r = op_matrix("rotateZ", &sdf::Value::Float(90.0)).unwrap();
        let p = (t * r).transform_point3(DVec3::X);
        assert!((p - DVec3::new(1.0, 3.0, 3.0)).length() < 1e-12, "{p}");
        // rotateXYZ (90, 0, 90): X first, then Z. +y -> (X) +z -> (Z) +z.
        let m = op_matrix("rotateXYZ", &sdf::Value::Vec3f([90.0, 0.0, 90.0].into())).unwrap();
        let p = m.transform_point3(DVec3::Y);
        assert!((p - DVec3::Z).length() < 1e-12, "{p}");
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::Y).length() < 1e-12, "{p}");
    }

    const STAGE: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)
def Xform "World"
{
    double3 xformOp:translate = (10, 0, 0)
    float xformOp:rotateZ = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]

    def Mesh "Quad"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        normal3f[] primvars:normals = [(1, 0, 0), (0, 0, 1)] (
            interpolation = "faceVarying"
        )
        int[] primvars:normals:indices = [0, 1, 1, 1]
        color3f[] primvars:displayColor = [(0.5, 2, 0.25)] (
            interpolation = "uniform"
        )
    }
}
def Mesh "Outside"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
}
"#;

    #[test]
    fn usda_transforms_indexed_facevarying_normals_and_colour() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.usda");
        std::fs::write(&p, STAGE).unwrap();
        let s = read_scene(&p, None).unwrap();
        // Only the default prim's subtree.
        assert_eq!(s.meshes.len(), 1);
        assert_eq!(
            (
                s.up_axis.as_str(),
                s.meters_per_unit,
                s.default_prim.as_deref()
            ),
            ("Z", 1.0, Some("World"))
        );
        let m = &s.meshes[0];
        assert_eq!(m.path, "/World/Quad");
        // rotateZ 90 then translate: (1, 0, 0) -> (0, 1, 0) -> (10, 1, 0). f32 rounding of cos 90.
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        assert!(
            close(m.positions[1], [10.0, 1.0, 0.0]),
            "{:?}",
            m.positions[1]
        );
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.triangle_corners, vec![[0, 1, 2], [0, 2, 3]]);
        match &m.normals {
            MeshNormals::Corner(n) => {
                assert!(close(n[0], [0.0, 1.0, 0.0]), "{:?}", n[0]); // +x rotated to +y
                assert!(close(n[3], [0.0, 0.0, 1.0]), "{:?}", n[3]);
            }
            other => panic!("{other:?}"),
        }
        // Clamped to [0, 1], with a warning.
        assert_eq!(m.albedo, MeshAlbedo::Face(vec![[0.5, 1.0, 0.25]]));
        assert!(
            s.warnings.iter().any(|w| w.contains("clamped")),
            "{:?}",
            s.warnings
        );
        // --prim selects another subtree; a missing prim is an input error.
        let s = read_scene(&p, Some("/Outside")).unwrap();
        assert_eq!(s.meshes[0].path, "/Outside");
        let e = read_scene(&p, Some("/Nope")).unwrap_err();
        assert!(
            matches!(e, IoError::Input { .. }) && e.to_string().contains("no prim"),
            "{e}"
        );
        // Faults in the data are data errors naming the prim.
        std::fs::write(&p, STAGE.replace("[0, 1, 2, 3]", "[0, 1, 2, 9]")).unwrap();
        let e = read_scene(&p, None).unwrap_err();
        assert!(
            matches!(e, IoError::Data { .. })
                && e.to_string()
                    .contains("/World/Quad: faceVertexIndices[3] = 9"),
            "{e}"
        );
    }
}
