//! What an earlier `prtbake bake` authored in a stage: read from the composed input of a
//! rebake (the asset being baked is itself a bake's output, or sublayers one), so that the new
//! layer can replace or block all of it (`usd/supersede.rs`) and the CLI can say what it
//! replaced.
//!
//! Read, per prim, the opinions of the output contract ([`super::primvars`]) that a consumer of
//! the composed stage sees:
//! - on any prim, every attribute named `primvars:prt:*` or `primvars:prt_transfer*` (their
//!   `:indices` included) with a
//!   value, and `rel material:binding:prtbake` with targets;
//! - every prim named `PrtBakeMaterials` (the material scope, which the contract reserves) and
//!   every prim under it (materials, the UV reader, texture readers, Transfer shaders), marked
//!   [`PriorPrim::shading`], with their attributes that have a value or connections (outputs
//!   without either are declarations, not opinions a consumer reads).
//!
//! Inactive prims and everything under them are skipped, as are attributes whose strongest
//! opinion is a value block without connections and relationships without targets: a consumer
//! sees none of them, so there is nothing left to block. The root layer's `prtbake:version`
//! (customLayerData) names the earlier bake when the input is a bake's output; customLayerData
//! itself does not compose across layers, so the new layer's own replaces it.
//!
//! Prims come in path order (a prim before its descendants).

use super::primvars::{BINDING_PURPOSE, MATERIAL_SCOPE};
use crate::IoError;
use openusd::{sdf, usd};
use std::path::Path;

/// The attribute prefix of every transfer primvar of the contract.
pub const PRT_PRIMVAR_PREFIX: &str = "primvars:prt:";
/// The attribute prefix of the vector primvars (`primvars:prt_transferV0`, ...; outside the
/// `prt:` namespace because MaterialX makes identifiers of their names: `usd/vector_primvars.rs`).
pub const PRT_VECTOR_PRIMVAR_PREFIX: &str = "primvars:prt_transfer";

/// One earlier opinion: an attribute or a relationship of a prim.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PriorProp {
    /// Property name (`primvars:prt:transferMatrix`, `inputs:c9`).
    pub name: String,
    /// Attribute type name (`float[]`), empty for a relationship.
    pub type_name: String,
    /// The attribute has a value (not a value block).
    pub value: bool,
    /// The attribute has connections.
    pub connected: bool,
    /// A relationship with targets.
    pub relationship: bool,
}

/// The earlier opinions of one prim.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PriorPrim {
    /// Absolute prim path.
    pub path: String,
    /// The prim is the material scope or under it: the whole prim is prtbake's.
    pub shading: bool,
    pub props: Vec<PriorProp>,
}

/// Everything an earlier bake authored that the composed stage shows (module docs).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PriorBake {
    pub prims: Vec<PriorPrim>,
    /// `prtbake:version` of the root layer's customLayerData, when it has one.
    pub version: Option<String>,
}

impl PriorBake {
    /// No earlier prtbake opinion is visible.
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    /// The number of earlier opinions ([`Self::opinions`] counted).
    pub fn count(&self) -> usize {
        self.prims
            .iter()
            .map(|p| p.props.len() + usize::from(p.shading))
            .sum()
    }

    /// Per prim, the names of its earlier opinions: its properties, and for a prim of the
    /// material scope the prim itself (`(prim)` first).
    pub fn opinions(&self) -> Vec<(&str, Vec<&str>)> {
        self.prims
            .iter()
            .map(|p| {
                let own = p.shading.then_some("(prim)");
                let names = own
                    .into_iter()
                    .chain(p.props.iter().map(|q| q.name.as_str()));
                (p.path.as_str(), names.collect())
            })
            .collect()
    }
}

/// Reads the earlier bake's opinions in the composed stage at `path` (a USD file; module docs),
/// opening the stage. Errors are input errors naming the file. A bake reads them with its scene
/// instead, from the stage it opens once ([`super::ReadOptions::prior_bake`]).
pub fn read_prior_bake(path: &Path) -> Result<PriorBake, IoError> {
    crate::guarded(path, "USD reader (openusd 0.6.0)", || {
        let stage = usd::Stage::open(&path.to_string_lossy()).map_err(|e| {
            IoError::input(
                path,
                format!("cannot open USD stage (openusd 0.6.0 reader): {e:#}"),
            )
        })?;
        read_stage(&stage).map_err(|e| IoError::input(path, e))
    })
}

/// The earlier bake's opinions in an open stage (module docs); errors without the file name.
/// [`super::read_scene_with`] calls it on the stage it read (`ReadOptions::prior_bake`).
pub(super) fn read_stage(stage: &usd::Stage) -> Result<PriorBake, String> {
    let mut paths = Vec::new();
    stage
        .traverse(usd::PrimPredicate::DEFAULT, |p| paths.push(p.clone()))
        .map_err(|e| format!("cannot traverse the stage: {e:#}"))?;
    paths.sort_by(|a, b| a.as_str().cmp(b.as_str()));
    let scope = format!("/{MATERIAL_SCOPE}");
    let mut prims = Vec::new();
    for p in paths {
        let s = p.as_str();
        let shading = s.ends_with(&scope) || s.contains(&format!("{scope}/"));
        let props = prim_props(&stage.prim(p.clone()), shading).map_err(|e| format!("{s}: {e}"))?;
        if shading || !props.is_empty() {
            prims.push(PriorPrim {
                path: s.to_string(),
                shading,
                props,
            });
        }
    }
    let version = match stage.stage_metadata("customLayerData") {
        Ok(Some(sdf::Value::Dictionary(d))) => d.get("prtbake:version").and_then(|v| {
            v.clone()
                .try_as_string()
                .or_else(|| v.clone().try_as_token().map(|t| t.as_str().to_string()))
        }),
        _ => None,
    };
    Ok(PriorBake { prims, version })
}

/// The earlier opinions among a prim's properties: every one on a shading prim, else the
/// transfer primvars and the `prtbake` binding.
fn prim_props(prim: &usd::Prim, shading: bool) -> Result<Vec<PriorProp>, String> {
    let binding = format!("material:binding:{BINDING_PURPOSE}");
    let name_of = |p: &sdf::Path| {
        p.as_str()
            .rsplit('.')
            .next()
            .unwrap_or_default()
            .to_string()
    };
    let mut out = Vec::new();
    for a in prim.attributes().map_err(msg)? {
        let name = name_of(a.path());
        let ours =
            name.starts_with(PRT_PRIMVAR_PREFIX) || name.starts_with(PRT_VECTOR_PRIMVAR_PREFIX);
        if !shading && !ours {
            continue;
        }
        let value = !matches!(
            a.get::<sdf::Value>().map_err(msg)?,
            None | Some(sdf::Value::ValueBlock)
        );
        let connected = !a.connections().map_err(msg)?.is_empty();
        if value || connected {
            let type_name = a.type_name().map_err(msg)?.map(|t| t.as_str().to_string());
            out.push(PriorProp {
                name,
                type_name: type_name.unwrap_or_default(),
                value,
                connected,
                relationship: false,
            });
        }
    }
    for r in prim.relationships().map_err(msg)? {
        let name = name_of(r.path());
        if (shading || name == binding) && !r.targets().map_err(msg)?.is_empty() {
            out.push(PriorProp {
                name,
                type_name: String::new(),
                value: false,
                connected: false,
                relationship: true,
            });
        }
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// An openusd error with its causes.
fn msg(e: impl std::fmt::Display) -> String {
    format!("{e:#}")
}
