//! The files an earlier prtbake layer names, read from that layer alone (no composition, so a
//! missing sublayer does not matter): what a bake writing over the same output removes once its
//! own layer is in place ([`crate::output::Transaction::remove_after_commit`]).
//!
//! Only layers prtbake wrote count (their `customLayerData` has `prtbake:version`); of their
//! asset paths (attribute values, sublayers excluded) only those that resolve to a file in the
//! layer's own folder whose name starts with `<stem>.` (the layer's file stem) and ends in
//! `.exr`: the texture files [`crate::texture::transfer_files`] names. A user's layer that
//! happens to be at `-o`, and every other file, are never touched.

use crate::IoError;
use openusd::sdf::{self, AbstractData, Value};
use std::path::{Path, PathBuf};

/// The texture files of the prtbake layer at `path` (module docs); empty when there is no such
/// file, it is no prtbake layer, or it cannot be read (nothing is removed then).
pub fn earlier_texture_files(path: &Path) -> Vec<PathBuf> {
    if !path.is_file() {
        return Vec::new();
    }
    crate::guarded(path, "USD layer reader (openusd 0.6.0)", || read(path)).unwrap_or_default()
}

fn read(path: &Path) -> Result<Vec<PathBuf>, IoError> {
    let head = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    let fail = |e: String| IoError::input(path, e);
    let data: Box<dyn AbstractData> = if head.starts_with(b"#usda") {
        Box::new(openusd::usda::read_file(path).map_err(|e| fail(format!("{e:#}")))?)
    } else {
        openusd::usdc::read_file(path).map_err(|e| fail(format!("{e:#}")))?
    };
    if !written_by_prtbake(data.as_ref()) {
        return Ok(Vec::new());
    }
    let dir = crate::output::target_dir(path);
    let stem = path
        .file_stem()
        .map(|s| format!("{}.", s.to_string_lossy()))
        .unwrap_or_default();
    let mut out = Vec::new();
    for p in data.spec_paths() {
        let Some(fields) = data.list_fields(&p) else {
            continue;
        };
        for f in fields {
            if let Ok(Some(v)) = data.try_field(&p, &f) {
                if let Value::AssetPath(a) = v.as_ref() {
                    out.extend(own_texture(dir, &stem, a.asset_path()));
                }
            }
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// True when the layer's `customLayerData` has `prtbake:version`.
fn written_by_prtbake(data: &dyn AbstractData) -> bool {
    match data.try_field(&sdf::Path::abs_root(), "customLayerData") {
        Ok(Some(v)) => {
            matches!(v.as_ref(), Value::Dictionary(d) if d.contains_key("prtbake:version"))
        }
        _ => false,
    }
}

/// `asset` as one of the layer's own texture files in `dir`, if it is one (module docs).
fn own_texture(dir: &Path, stem: &str, asset: &str) -> Option<PathBuf> {
    let name = asset.strip_prefix("./").unwrap_or(asset);
    let own = !name.contains('/') && name.starts_with(stem) && name.ends_with(".exr");
    own.then(|| dir.join(name)).filter(|p| p.is_file())
}
