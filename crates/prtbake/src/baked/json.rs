//! A bake JSON (`prtbake-transfer-json-1`) into the preview's layout (module docs of
//! [`super`]): the transfer as written (`[point][channel][coefficient]`), the geometry re-read
//! from the recorded asset.

use super::{corner_normals, up_of, BakedInput};
use crate::error::CliError;
use prt_core::preview::Baked;
use prt_core::transfer::{Layout, Transfer};
use prt_io::usd;
use std::path::{Path, PathBuf};

/// The transfer fields of a bake JSON, checked against each other.
struct JsonTransfer {
    transfer: Transfer<f32>,
    matrix: Option<Transfer<f32>>,
    error: Option<Vec<f32>>,
    corners: Vec<[u32; 3]>,
}

pub(super) fn read_json(path: &Path) -> Result<BakedInput, CliError> {
    let input = |m: String| CliError::from(prt_io::IoError::input(path, m));
    let data = |m: String| CliError::data(path, m);
    let text = std::fs::read(path).map_err(|e| input(e.to_string()))?;
    let v: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| input(format!("not JSON: {e}")))?;
    if v.get("format").and_then(|f| f.as_str()) != Some("prtbake-transfer-json-1") {
        return Err(data(
            "not a prtbake bake JSON (format is not prtbake-transfer-json-1)".into(),
        ));
    }
    let t = json_transfer(path, &v)?;
    let kind = v
        .get("kind")
        .and_then(|k| k.as_str())
        .unwrap_or("")
        .to_string();
    let recorded = v
        .get("asset")
        .and_then(|a| a.as_str())
        .ok_or_else(|| data("missing field 'asset'".into()))?;
    let asset = resolve_asset(path, recorded)?;
    let scene = usd::read_scene(&asset, None)?;
    let (positions, triangles, normals) = corner_normals(&asset, &scene)?;
    if triangles.len() != t.corners.len() {
        return Err(data(format!(
            "the bake has {} triangles (corner_points) but the asset {} has {}: the asset changed since the bake, or it was baked with --prim",
            t.corners.len(),
            asset.display(),
            triangles.len()
        )));
    }
    Ok(BakedInput {
        path: path.to_path_buf(),
        kind,
        up: up_of(&scene),
        baked: Baked {
            positions,
            triangles,
            corner_normals: normals,
            corner_elem: t.corners,
            transfer: t.transfer,
            matrix: t.matrix,
            error: t.error,
            textures: Vec::new(),
            triangle_texture: Vec::new(),
        },
        notes: vec![format!("geometry re-read from {}", asset.display())],
    })
}

/// The transfer, matrices, error and corner points of JSON `v`, with their lengths checked.
fn json_transfer(path: &Path, v: &serde_json::Value) -> Result<JsonTransfer, CliError> {
    let data = |m: String| CliError::data(path, m);
    let uint = |k: &str| {
        v.get(k)
            .and_then(|x| x.as_u64())
            .map(|x| x as usize)
            .ok_or_else(|| data(format!("missing or bad field '{k}'")))
    };
    let floats = |k: &str| -> Result<Option<Vec<f32>>, CliError> {
        match v.get(k) {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(serde_json::Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    x.as_f64()
                        .filter(|x| x.is_finite())
                        .map(|x| x as f32)
                        .ok_or_else(|| data(format!("{k}[{i}] is not a finite number")))
                })
                .collect::<Result<Vec<f32>, _>>()
                .map(Some),
            Some(_) => Err(data(format!("field '{k}' is not an array"))),
        }
    };
    let bands = uint("bands")?;
    let channels = uint("channels")?;
    let points = uint("points")?;
    if bands == 0 || bands > 32 || !(channels == 1 || channels == 3) {
        return Err(data(format!(
            "bands {bands}, channels {channels}: expected 1..=32 bands and 1 or 3 channels"
        )));
    }
    let nc = bands * bands;
    let transfer = floats("transfer")?.ok_or_else(|| data("missing field 'transfer'".into()))?;
    if transfer.len() != points * channels * nc {
        return Err(data(format!(
            "transfer has {} values, expected points {points} x channels {channels} x bands² {nc} = {} (mismatched bands?)",
            transfer.len(),
            points * channels * nc
        )));
    }
    let layout_error = |k: &str, e: prt_core::transfer::TransferError| data(format!("{k}: {e}"));
    let transfer = Transfer::new(Layout::vectors(bands, channels), transfer)
        .map_err(|e| layout_error("transfer", e))?;
    let error = floats("transfer_error")?;
    if let Some(e) = &error {
        if e.len() != points {
            return Err(data(format!(
                "transfer_error has {} values for {points} points",
                e.len()
            )));
        }
    }
    let matrix = match floats("transfer_matrix")? {
        None => None,
        Some(m) => {
            let gc = uint("glossy_channels")?;
            if m.len() != points * gc * nc * nc {
                return Err(data(format!(
                    "transfer_matrix has {} values, expected {} for {bands} bands",
                    m.len(),
                    points * gc * nc * nc
                )));
            }
            let m = Transfer::new(Layout::matrices(bands, gc), m)
                .map_err(|e| layout_error("transfer_matrix", e))?;
            Some(m)
        }
    };
    let corners: Vec<[u32; 3]> =
        serde_json::from_value(v.get("corner_points").cloned().unwrap_or_default())
            .map_err(|e| data(format!("corner_points: {e}")))?;
    if let Some((t, c)) = corners
        .iter()
        .enumerate()
        .find(|(_, c)| c.iter().any(|&p| p as usize >= points))
    {
        return Err(data(format!(
            "corner_points[{t}] = {c:?} names a point >= {points}"
        )));
    }
    Ok(JsonTransfer {
        transfer,
        matrix,
        error,
        corners,
    })
}

/// The asset a JSON recorded: as recorded (relative to the working folder), else relative to the
/// JSON's folder.
fn resolve_asset(json: &Path, recorded: &str) -> Result<PathBuf, CliError> {
    let p = PathBuf::from(recorded);
    if p.is_file() {
        return Ok(p);
    }
    if p.is_relative() {
        if let Some(d) = json.parent() {
            let q = d.join(&p);
            if q.is_file() {
                return Ok(q);
            }
        }
    }
    Err(prt_io::IoError::input(
        json,
        format!(
            "the recorded asset {recorded} does not exist (as given, or relative to this file)"
        ),
    )
    .into())
}
