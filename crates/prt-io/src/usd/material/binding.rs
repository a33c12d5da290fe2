//! Which material a prim is bound to (module docs of [`super`]: "Binding").

use crate::usd::attr::{input, Fault};
use openusd::{sdf, usd};

/// The material bound to `prim` (module docs: "Binding"), if any.
pub(super) fn bound_material(
    stage: &usd::Stage,
    prim: &usd::Prim,
) -> Result<Option<sdf::Path>, Fault> {
    for rel in ["material:binding", "material:binding:preview"] {
        if let Some(t) = bound_by(stage, prim, rel)? {
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// The first target of relationship `rel` on `prim` or its nearest ancestor authoring one
/// (binding inheritance), as a prim path.
pub(in crate::usd) fn bound_by(
    stage: &usd::Stage,
    prim: &usd::Prim,
    rel: &str,
) -> Result<Option<sdf::Path>, Fault> {
    for p in prim.path().ancestors_below_root() {
        let targets = stage
            .prim(p.clone())
            .relationship(rel)
            .targets()
            .map_err(|e| input(format!("{}.{rel}: {e:#}", p.as_str())))?;
        if let Some(t) = targets.into_iter().next() {
            return Ok(Some(t.prim_path()));
        }
    }
    Ok(None)
}

/// Whether `prim` itself (not an ancestor) authors a material binding.
pub(super) fn has_own_binding(prim: &usd::Prim) -> Result<bool, Fault> {
    for rel in ["material:binding", "material:binding:preview"] {
        let targets = prim
            .relationship(rel)
            .targets()
            .map_err(|e| input(format!("{}.{rel}: {e:#}", prim.path().as_str())))?;
        if !targets.is_empty() {
            return Ok(true);
        }
    }
    Ok(false)
}
