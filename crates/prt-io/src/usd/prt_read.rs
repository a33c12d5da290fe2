//! Reading baked transfer back: the `primvars:prt:*` of a layer `prtbake bake` wrote (the
//! contract in [`super::primvars`]), with the geometry they belong to.
//!
//! [`read_baked_usd`] takes either output of the bake:
//! - a **flattened** stage (`def Mesh` prims with points and primvars), read as it is;
//! - an **override layer** (`over` prims carrying only the primvars, `subLayers` naming the
//!   source asset relative to the layer). openusd 0.6.0 composes the sublayer, and the geometry
//!   comes from the composed stage. When composition gives no mesh (a sublayer openusd cannot
//!   compose: it then opens the layer silently without it), the sublayer's geometry is read
//!   directly by [`super::read_scene`], its path resolved relative to the layer's
//!   folder, and the primvars are taken from the layer at the same prim paths
//!   ([`BakedStage::composed`] is false).
//!
//! Per-texel transfer: every baked prim's `material:binding:prtbake` is read too
//! ([`super::prt_texture`]): [`BakedStage::textures`] holds the bound textures with the mesh's
//! UVs in their UV set (the geometry re-read with that set when it is not `st`, from the same
//! source as the geometry), [`BakedStage::texture_notes`] the bindings that do not follow the
//! contract. Neither makes reading fail: the primvars are complete without the textures.
//!
//! Checks (data errors naming the file and the prim): `primvars:prt:transfer` is `float[]`
//! (grey) or `float3[]` (RGB); its `elementSize` is `n²` with `n` the `customData` `bands` (when
//! authored); `primvars:prt:transferMatrix` has `elementSize` `n⁴`, `primvars:prt:transferError`
//! 1; interpolation is `vertex` (array length = points x elementSize) or `faceVarying`
//! (face-vertices x elementSize); every value is finite; every baked prim has the same band count.

use super::attr::Fault;
use super::primvars::{Interpolation, TRANSFER, TRANSFER_ERROR, TRANSFER_MATRIX};
use super::prt_texture::{read_binding, BakedTexture};
use super::transfer_primvars::TransferPrimvars;
use super::{read_scene, read_scene_with, ReadOptions, Scene};
use crate::IoError;
use openusd::{sdf, usd};
use prt_core::transfer::{Layout, Transfer};
use std::path::{Path, PathBuf};

/// The baked primvars of one mesh prim, as authored.
#[derive(Debug, Clone, PartialEq)]
pub struct PrtPrimvars {
    /// `customData` `kind`: `unshadowed`, `shadowed` or `interreflected` (empty if unauthored).
    pub kind: String,
    pub primvars: TransferPrimvars,
}

/// A baked stage: the geometry (every mesh of the stage) and, per mesh, its primvars.
#[derive(Debug, Clone)]
pub struct BakedStage {
    pub scene: Scene,
    /// Aligned with `scene.meshes`; `None` for a mesh without `primvars:prt:transfer`.
    pub primvars: Vec<Option<PrtPrimvars>>,
    /// False when the geometry came from reading the sublayer directly (module docs).
    pub composed: bool,
    /// The sublayer the geometry was read from when not composed.
    pub sublayer: Option<PathBuf>,
    /// Aligned with `scene.meshes`: the per-texel transfer bound to the prim
    /// ([`super::prt_texture`]), for baked prims whose binding follows the contract.
    pub textures: Vec<Option<BakedTexture>>,
    /// Bindings that do not follow the contract (each names the prim and the problem; that
    /// prim then has no texture).
    pub texture_notes: Vec<String>,
}

impl BakedStage {
    /// The band count shared by every baked prim.
    pub fn bands(&self) -> usize {
        self.primvars
            .iter()
            .flatten()
            .map(|p| p.primvars.bands())
            .next()
            .unwrap_or(0)
    }
}

/// Reads a baked `.usda`/`.usd` layer (module docs). Input errors: missing or unreadable file,
/// missing sublayer. Data errors: no prim with `primvars:prt:transfer`, inconsistent primvars.
pub fn read_baked_usd(path: &Path) -> Result<BakedStage, IoError> {
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    let lossy = path.to_string_lossy();
    let stage = usd::Stage::open(&lossy).map_err(|e| {
        IoError::input(
            path,
            format!("cannot open USD stage (openusd 0.6.0 reader): {e:#}"),
        )
    })?;
    let sublayers = sublayers(&stage);
    let (scene, composed, sublayer) = match read_scene(path, None) {
        Ok(s) => (s, true, None),
        // No mesh in the composed stage: the sublayer did not compose. Read it ourselves.
        Err(IoError::Data { msg, .. })
            if msg.starts_with("no Mesh prim") && !sublayers.is_empty() =>
        {
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let sub = dir.join(&sublayers[0]);
            if !sub.is_file() {
                return Err(IoError::input(
                    path,
                    format!(
                        "sublayer @{}@ (resolved to {}) does not exist",
                        sublayers[0],
                        sub.display()
                    ),
                ));
            }
            (read_scene(&sub, None)?, false, Some(sub))
        }
        Err(e) => return Err(e),
    };
    read_primvars_for(path, &stage, scene, composed, sublayer)
}

/// Same as [`read_baked_usd`], but always takes the geometry from the first sublayer read
/// directly, as the fallback does (tests compare both routes).
pub fn read_baked_usd_uncomposed(path: &Path) -> Result<BakedStage, IoError> {
    if !path.is_file() {
        return Err(IoError::input(path, "no such file"));
    }
    let stage = usd::Stage::open(&path.to_string_lossy()).map_err(|e| {
        IoError::input(
            path,
            format!("cannot open USD stage (openusd 0.6.0 reader): {e:#}"),
        )
    })?;
    let subs = sublayers(&stage);
    let first = subs
        .first()
        .ok_or_else(|| IoError::data(path, "the layer has no subLayers"))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let sub = dir.join(first);
    let scene = read_scene(&sub, None)?;
    read_primvars_for(path, &stage, scene, false, Some(sub))
}

fn sublayers(stage: &usd::Stage) -> Vec<String> {
    match stage.stage_metadata("subLayers") {
        Ok(Some(sdf::Value::StringVec(v))) => v,
        Ok(Some(sdf::Value::TokenVec(v))) => v.iter().map(|t| t.as_str().to_string()).collect(),
        _ => Vec::new(),
    }
}

fn read_primvars_for(
    path: &Path,
    stage: &usd::Stage,
    scene: Scene,
    composed: bool,
    sublayer: Option<PathBuf>,
) -> Result<BakedStage, IoError> {
    let mut primvars = Vec::with_capacity(scene.meshes.len());
    let mut bindings = Vec::with_capacity(scene.meshes.len());
    let mut texture_notes = Vec::new();
    let root_dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    for m in &scene.meshes {
        let sp =
            sdf::Path::new(&m.path).map_err(|e| IoError::data(path, format!("{}: {e}", m.path)))?;
        let prim = stage.prim(sp);
        let pv = read_prim(&prim, m.positions.len(), m.face_vertex_indices.len())
            .map_err(|e| IoError::data(path, format!("{}: {e}", m.path)))?;
        let binding = if pv.is_some() {
            let fault = |f: Fault| match f {
                Fault::Input(e) => IoError::input(path, format!("{}: {e}", m.path)),
                Fault::Data(e) => IoError::data(path, format!("{}: {e}", m.path)),
            };
            match read_binding(stage, &prim, root_dir).map_err(fault)? {
                Ok(b) => b,
                Err(note) => {
                    texture_notes.push(format!("{}: {note}: texture not used", m.path));
                    None
                }
            }
        } else {
            None
        };
        primvars.push(pv);
        bindings.push(binding);
    }
    if primvars.iter().all(Option::is_none) {
        return Err(IoError::data(
            path,
            "no Mesh prim carries primvars:prt:transfer: not a layer written by prtbake bake",
        ));
    }
    let mut bands = primvars
        .iter()
        .flatten()
        .map(|p| (p.primvars.bands(), p.kind.as_str()));
    if let Some((b0, _)) = bands.next() {
        if let Some((b, _)) = bands.find(|(b, _)| *b != b0) {
            return Err(IoError::data(
                path,
                format!("baked prims disagree on the band count ({b0} and {b})"),
            ));
        }
    }
    let geometry = sublayer.clone().unwrap_or_else(|| path.to_path_buf());
    let textures = texture_uvs(&geometry, &scene, bindings, &mut texture_notes);
    Ok(BakedStage {
        scene,
        primvars,
        composed,
        sublayer,
        textures,
        texture_notes,
    })
}

/// The bindings with the UVs of their prims' meshes: the scene's own UV set when it is the
/// binding's, else the geometry re-read with that set (once per set). A mesh without the set is
/// a note and no texture.
fn texture_uvs(
    geometry: &Path,
    scene: &Scene,
    bindings: Vec<Option<super::prt_texture::Binding>>,
    notes: &mut Vec<String>,
) -> Vec<Option<BakedTexture>> {
    let mut rereads: Vec<(String, Result<Scene, String>)> = Vec::new();
    bindings
        .into_iter()
        .zip(&scene.meshes)
        .map(|(b, m)| {
            let b = b?;
            let uvs = if m.uv_name == b.uv_primvar {
                m.triangle_uvs()
            } else {
                let k = match rereads.iter().position(|(n, _)| *n == b.uv_primvar) {
                    Some(k) => k,
                    None => {
                        let opts = ReadOptions {
                            prim: None,
                            uv_primvar: b.uv_primvar.clone(),
                            prior_bake: false,
                        };
                        let s = read_scene_with(geometry, &opts).map_err(|e| e.to_string());
                        rereads.push((b.uv_primvar.clone(), s));
                        rereads.len() - 1
                    }
                };
                match &rereads[k].1 {
                    Ok(s) => s
                        .meshes
                        .iter()
                        .find(|o| o.path == m.path && o.triangles == m.triangles)
                        .and_then(|o| o.triangle_uvs()),
                    Err(e) => {
                        notes.push(format!(
                            "{}: reading the UV set primvars:{}: {e}: texture not used",
                            m.path, b.uv_primvar
                        ));
                        return None;
                    }
                }
            };
            match uvs {
                Some(uvs) => Some(b.with_uvs(uvs)),
                None => {
                    notes.push(format!(
                        "{}: the mesh has no UV set primvars:{} (the transfer material {} reads it): texture not used",
                        m.path, b.uv_primvar, b.material
                    ));
                    None
                }
            }
        })
        .collect()
}

/// Values of a float or float3 array attribute and its channel count.
fn floats(prim: &usd::Prim, name: &str) -> Result<Option<(Vec<f32>, usize)>, String> {
    let v = prim
        .attribute(name)
        .get::<sdf::Value>()
        .map_err(|e| format!("{name}: {e:#}"))?;
    Ok(match v {
        None | Some(sdf::Value::ValueBlock) => None,
        Some(sdf::Value::FloatVec(a)) => Some((a, 1)),
        Some(sdf::Value::DoubleVec(a)) => Some((a.iter().map(|&x| x as f32).collect(), 1)),
        Some(sdf::Value::Vec3fVec(a)) => {
            Some((a.iter().flat_map(|p| [p.x, p.y, p.z]).collect(), 3))
        }
        Some(other) => {
            let kind = format!("{other:?}");
            return Err(format!(
                "{name}: expected float[] or float3[], found {}",
                kind.split(['(', ' ']).next().unwrap_or("?")
            ));
        }
    })
}

fn int_meta(prim: &usd::Prim, name: &str, key: &str) -> Option<i64> {
    match prim
        .attribute(name)
        .get_metadata::<sdf::Value>(key)
        .ok()
        .flatten()?
    {
        sdf::Value::Int(i) => Some(i as i64),
        sdf::Value::Int64(i) => Some(i),
        sdf::Value::Uint(i) => Some(i as i64),
        _ => None,
    }
}

fn token_meta(prim: &usd::Prim, name: &str, key: &str) -> Option<String> {
    let v = prim
        .attribute(name)
        .get_metadata::<sdf::Value>(key)
        .ok()
        .flatten()?;
    v.clone()
        .try_as_token()
        .map(|t| t.as_str().to_string())
        .or_else(|| v.try_as_string())
}

fn custom(prim: &usd::Prim, name: &str) -> Option<sdf::Dictionary> {
    match prim
        .attribute(name)
        .get_metadata::<sdf::Value>("customData")
        .ok()
        .flatten()?
    {
        sdf::Value::Dictionary(d) => Some(d),
        _ => None,
    }
}

/// The primvars of one prim with `points` points and `fv` face-vertices, checked.
fn read_prim(prim: &usd::Prim, points: usize, fv: usize) -> Result<Option<PrtPrimvars>, String> {
    const T: &str = TRANSFER;
    const M: &str = TRANSFER_MATRIX;
    const E: &str = TRANSFER_ERROR;
    let Some((transfer, channels)) = floats(prim, T)? else {
        return Ok(None);
    };
    let cd = custom(prim, T).unwrap_or_default();
    let elem = int_meta(prim, T, "elementSize").unwrap_or(1);
    let n_elem = usize::try_from(elem)
        .ok()
        .filter(|&e| e > 0)
        .ok_or_else(|| format!("{T}: elementSize {elem}"))?;
    let from_elem = (n_elem as f64).sqrt().round() as usize;
    if from_elem * from_elem != n_elem {
        return Err(format!(
            "{T}: elementSize {n_elem} is not a square (bands²)"
        ));
    }
    let bands = match cd.get("bands") {
        Some(sdf::Value::Int(b)) => *b as i64,
        Some(sdf::Value::Int64(b)) => *b,
        Some(sdf::Value::Uint(b)) => *b as i64,
        _ => from_elem as i64,
    };
    if bands != from_elem as i64 {
        return Err(format!(
            "{T}: customData bands = {bands} but elementSize {n_elem} means {from_elem} bands"
        ));
    }
    let bands = from_elem;
    let kind = match cd.get("kind") {
        Some(sdf::Value::String(s)) => s.clone(),
        Some(v) => v
            .clone()
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .unwrap_or_default(),
        None => String::new(),
    };
    let interp_tok = token_meta(prim, T, "interpolation").unwrap_or_else(|| "constant".into());
    let (interpolation, elements) = match interp_tok.as_str() {
        "vertex" | "varying" => (Interpolation::Vertex, points),
        "faceVarying" => (Interpolation::FaceVarying, fv),
        other => {
            return Err(format!(
                "{T}: interpolation {other} (expected vertex or faceVarying)"
            ))
        }
    };
    let check = |name: &str, v: &[f32], per: usize, ch: usize| -> Result<(), String> {
        if v.len() != elements * per * ch {
            return Err(format!(
                "{name}: {} values, expected {elements} elements ({interp_tok}) x elementSize {per} x {ch} channels = {}",
                v.len(),
                elements * per * ch
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!("{name}: value {i} ({}) is not finite", v[i]));
        }
        Ok(())
    };
    check(T, &transfer, n_elem, channels)?;
    let usd = |name: &str, layout: Layout, values: &[f32]| {
        Transfer::from_usd(layout, values).map_err(|e| format!("{name}: {e}"))
    };
    let transfer = usd(T, Layout::vectors(bands, channels), &transfer)?;
    let matrix = match floats(prim, M)? {
        None => None,
        Some((m, ch)) => {
            let e = int_meta(prim, M, "elementSize").unwrap_or(1);
            let n4 = n_elem * n_elem;
            if e != n4 as i64 {
                return Err(format!(
                    "{M}: elementSize {e}, expected bands⁴ = {n4} for {bands} bands"
                ));
            }
            check(M, &m, n4, ch)?;
            Some(usd(M, Layout::matrices(bands, ch), &m)?)
        }
    };
    let error = match floats(prim, E)? {
        None => None,
        Some((e, ch)) => {
            let es = int_meta(prim, E, "elementSize").unwrap_or(1);
            if es != 1 {
                return Err(format!("{E}: elementSize {es}, expected 1"));
            }
            check(E, &e, 1, ch)?;
            if ch != 1 {
                return Err(format!("{E}: expected float[]"));
            }
            Some(e)
        }
    };
    Ok(Some(PrtPrimvars {
        kind,
        primvars: TransferPrimvars {
            interpolation,
            transfer,
            matrix,
            error,
        },
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::usd::write::{self as usd_write, Geometry, LayerInfo, PrimTransfer, TransferMeta};

    const ASSET: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{
    def Mesh "Tri"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    }
}
"#;

    fn prim(geometry: Option<Geometry>, interpolation: Interpolation) -> PrimTransfer {
        // 2 bands, RGB, 3 elements: value = element + coefficient/10 + channel/100.
        let transfer = (0..3)
            .flat_map(|e| {
                (0..3).flat_map(move |c| {
                    (0..4).map(move |i| e as f32 + i as f32 / 10.0 + c as f32 / 100.0)
                })
            })
            .collect();
        let matrix = (0..3 * 16).map(|k| k as f32).collect();
        PrimTransfer {
            path: "/World/Tri".into(),
            primvars: TransferPrimvars {
                interpolation,
                transfer: Transfer::new(Layout::vectors(2, 3), transfer).unwrap(),
                matrix: Some(Transfer::new(Layout::matrices(2, 1), matrix).unwrap()),
                error: Some(vec![0.5, 0.25, 0.125]),
            },
            geometry,
            texture: None,
        }
    }

    fn layer(sub: Option<&str>) -> LayerInfo {
        LayerInfo {
            sublayer: sub.map(Into::into),
            up_axis: "Y".into(),
            meters_per_unit: 1.0,
            default_prim: Some("World".into()),
            custom: vec![],
            replaces: Default::default(),
        }
    }

    #[test]
    fn override_layer_composed_and_uncomposed_agree() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("asset.usda"), ASSET).unwrap();
        std::fs::create_dir(d.path().join("out")).unwrap();
        let out = d.path().join("out/over.usda");
        let meta = TransferMeta {
            bands: 2,
            kind: "shadowed".into(),
            light: None,
        };
        usd_write::write_usda(
            &out,
            &layer(Some("../asset.usda")),
            &[prim(None, Interpolation::Vertex)],
            &meta,
        )
        .unwrap();
        let a = read_baked_usd(&out).unwrap();
        assert!(a.composed);
        assert_eq!(a.scene.up_axis, "Y");
        assert_eq!(a.scene.meshes[0].positions[1], [1.0, 0.0, 0.0]);
        let (kind, p) = a.primvars[0]
            .as_ref()
            .map(|p| (&p.kind, &p.primvars))
            .unwrap();
        assert_eq!(
            (p.bands(), p.channels(), kind.as_str(), p.elements()),
            (2, 3, "shadowed", 3)
        );
        // Values round-trip exactly (shortest f32 text), back in the memory layout.
        assert_eq!(
            p.transfer,
            prim(None, Interpolation::Vertex).primvars.transfer
        );
        assert_eq!(p.transfer.of(2, 1)[3], 2.0 + 0.3 + 0.01);
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(
            text.contains("float3[] primvars:prt:transfer = [(0, 0.01, 0.02), (0.1, 0.11, "),
            "{text}"
        );
        assert_eq!(p.matrix.as_ref().unwrap()[47], 47.0);
        assert_eq!(p.error.as_deref(), Some(&[0.5, 0.25, 0.125][..]));
        // Reading the sublayer's geometry directly gives the same stage.
        let b = read_baked_usd_uncomposed(&out).unwrap();
        assert!(!b.composed);
        assert_eq!(b.primvars, a.primvars);
        assert_eq!(b.scene.meshes[0].positions, a.scene.meshes[0].positions);
        assert_eq!(b.scene.meshes[0].triangles, a.scene.meshes[0].triangles);
        // A missing sublayer: openusd opens the layer without it; the error names the sublayer.
        std::fs::remove_file(d.path().join("asset.usda")).unwrap();
        let e = read_baked_usd(&out).unwrap_err();
        assert!(matches!(e, IoError::Input { .. }), "{e}");
        assert!(
            e.to_string().contains("sublayer @../asset.usda@")
                && e.to_string().contains("over.usda"),
            "{e}"
        );
    }

    /// A layer with a per-texel material (scope, material, shaders, binding) reads back as the
    /// same baked stage: one mesh, the same primvars, in both formats.
    #[test]
    fn texture_materials_do_not_disturb_reading() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("asset.usda"), ASSET).unwrap();
        let meta = TransferMeta {
            bands: 2,
            kind: "shadowed".into(),
            light: None,
        };
        let textured = PrimTransfer {
            texture: Some(usd_write::TextureBinding {
                uv_primvar: "st".into(),
                width: 4,
                height: 4,
                full: "./Tri.exr".into(),
                glossy: None,
                files: vec![usd_write::TextureFile {
                    asset: "./Tri_0.exr".into(),
                    inputs: vec!["c0".into()],
                }],
            }),
            ..prim(None, Interpolation::Vertex)
        };
        let l = layer(Some("./asset.usda"));
        let plain = d.path().join("plain.usda");
        usd_write::write_usda(&plain, &l, &[prim(None, Interpolation::Vertex)], &meta).unwrap();
        let want = read_baked_usd(&plain).unwrap();
        for name in ["tex.usda", "tex.usdc"] {
            let out = d.path().join(name);
            if name.ends_with(".usdc") {
                crate::usd::usdc::write_usdc(&out, &l, std::slice::from_ref(&textured), &meta)
            } else {
                usd_write::write_usda(&out, &l, std::slice::from_ref(&textured), &meta)
            }
            .unwrap();
            let got = read_baked_usd(&out).unwrap();
            assert_eq!(got.scene.meshes.len(), 1, "{name}");
            assert_eq!(got.primvars, want.primvars, "{name}");
            assert_eq!(
                got.scene.meshes[0].positions,
                want.scene.meshes[0].positions
            );
        }
    }

    /// The transfer binding reads back as written: the full EXR resolved beside the layer, the
    /// resolution, the UV set and the mesh's UVs in it (the scene's own set, or another one
    /// re-read); a binding off the contract is a note and no texture, the primvars unchanged.
    #[test]
    fn texture_bindings_read_back_with_the_uvs_of_their_set() {
        let d = tempfile::tempdir().unwrap();
        let asset = ASSET.replace(
            "point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]",
            "point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n        \
             texCoord2f[] primvars:st = [(0.1, 0.2), (0.9, 0.2), (0.1, 0.8)] (\n            \
             interpolation = \"faceVarying\"\n        )\n        \
             texCoord2f[] primvars:uv1 = [(0, 0), (1, 0), (0, 1)] (\n            \
             interpolation = \"vertex\"\n        )",
        );
        std::fs::write(d.path().join("asset.usda"), asset).unwrap();
        std::fs::create_dir(d.path().join("out")).unwrap();
        let meta = TransferMeta {
            bands: 2,
            kind: "shadowed".into(),
            light: None,
        };
        let textured = |uv: &str| PrimTransfer {
            texture: Some(usd_write::TextureBinding {
                uv_primvar: uv.into(),
                width: 8,
                height: 4,
                full: "./Tri.exr".into(),
                glossy: None,
                files: vec![usd_write::TextureFile {
                    asset: "./Tri_0.exr".into(),
                    inputs: vec!["c0".into()],
                }],
            }),
            ..prim(None, Interpolation::Vertex)
        };
        let l = layer(Some("../asset.usda"));
        for (name, uv, want) in [
            ("a.usda", "st", [[0.1, 0.2], [0.9, 0.2], [0.1, 0.8]]),
            ("b.usdc", "st", [[0.1, 0.2], [0.9, 0.2], [0.1, 0.8]]),
            ("c.usda", "uv1", [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
        ] {
            let out = d.path().join("out").join(name);
            let p = [textured(uv)];
            if name.ends_with(".usdc") {
                crate::usd::usdc::write_usdc(&out, &l, &p, &meta)
            } else {
                usd_write::write_usda(&out, &l, &p, &meta)
            }
            .unwrap();
            let got = read_baked_usd(&out).unwrap();
            assert!(got.texture_notes.is_empty(), "{:?}", got.texture_notes);
            let t = got.textures[0].as_ref().expect(name);
            assert_eq!((t.width, t.height, t.uv_primvar.as_str()), (8, 4, uv));
            assert_eq!(t.full, d.path().join("out").join("Tri.exr"), "{name}");
            assert_eq!(t.material, "/World/PrtBakeMaterials/PrtTransfer_Tri");
            assert_eq!(t.triangle_uvs, [want.map(|c| c.map(|x: f64| x as f32))]);
            // The uncomposed route (geometry from the sublayer) finds the same texture.
            let u = read_baked_usd_uncomposed(&out).unwrap();
            assert_eq!(u.textures, got.textures, "{name}");
        }
        // A UV set the mesh lacks, and a binding without its resolution: notes, no texture.
        let out = d.path().join("out/d.usda");
        usd_write::write_usda(&out, &l, &[textured("uv7")], &meta).unwrap();
        let got = read_baked_usd(&out).unwrap();
        assert_eq!(got.textures, [None]);
        assert!(
            got.texture_notes[0].contains("/World/Tri: the mesh has no UV set primvars:uv7"),
            "{:?}",
            got.texture_notes
        );
        let text = std::fs::read_to_string(d.path().join("out/a.usda")).unwrap();
        let cut = text.replace("int2 inputs:resolution", "int2 inputs:resolutionX");
        assert_ne!(cut, text);
        std::fs::write(&out, cut).unwrap();
        let got = read_baked_usd(&out).unwrap();
        assert_eq!(got.textures, [None]);
        assert!(
            got.texture_notes[0].contains("no int2 inputs:resolution"),
            "{:?}",
            got.texture_notes
        );
        assert!(got.primvars[0].is_some());
    }

    #[test]
    fn flattened_stage_and_bad_primvars() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("flat.usda");
        let g = Geometry {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            face_vertex_counts: vec![3],
            face_vertex_indices: vec![0, 1, 2],
            normals: None,
            uv: None,
        };
        let meta = TransferMeta {
            bands: 2,
            kind: "interreflected".into(),
            light: None,
        };
        usd_write::write_usda(
            &out,
            &layer(None),
            &[prim(Some(g), Interpolation::FaceVarying)],
            &meta,
        )
        .unwrap();
        let a = read_baked_usd(&out).unwrap();
        let p = a.primvars[0].as_ref().unwrap();
        assert_eq!(
            (p.primvars.interpolation, p.kind.as_str(), a.bands()),
            (Interpolation::FaceVarying, "interreflected", 2)
        );
        let text = std::fs::read_to_string(&out).unwrap();
        // customData bands disagreeing with elementSize.
        std::fs::write(&out, text.replacen("int bands = 2", "int bands = 3", 1)).unwrap();
        let e = read_baked_usd(&out).unwrap_err();
        assert!(
            matches!(e, IoError::Data { .. }) && e.to_string().contains("customData bands = 3"),
            "{e}"
        );
        // A stage without prt primvars.
        std::fs::write(d.path().join("plain.usda"), ASSET).unwrap();
        let e = read_baked_usd(&d.path().join("plain.usda")).unwrap_err();
        assert!(
            matches!(e, IoError::Data { .. })
                && e.to_string()
                    .contains("no Mesh prim carries primvars:prt:transfer"),
            "{e}"
        );
        // Wrong length.
        std::fs::write(
            &out,
            text.replacen("elementSize = 1\n", "elementSize = 2\n", 1),
        )
        .unwrap();
        let e = read_baked_usd(&out).unwrap_err();
        assert!(e.to_string().contains("transferError"), "{e}");
        let e = read_baked_usd(&d.path().join("nope.usda")).unwrap_err();
        assert!(
            matches!(e, IoError::Input { .. }) && e.to_string().contains("nope.usda: no such file"),
            "{e}"
        );
    }
}
