//! `GeomSubset` material bindings of a mesh (module docs of [`super`]: "GeomSubsets"): the
//! `materialBind` face subsets that bind a material of their own, their faces with overlaps
//! resolved, and a warning for every subset binding this reader cannot honour.

use super::binding::{bound_material, has_own_binding};
use super::network::{read_material, type_name};
use super::SubsetMaterial;
use crate::usd::attr::{input, ints, value, Fault};
use crate::usd::MeshUv;
use openusd::{sdf, usd};
use std::path::Path;

/// The family whose subsets bind materials (`UsdShadeTokens->materialBind`).
const MATERIAL_BIND: &str = "materialBind";

/// What [`read_subsets`] reads a mesh's subsets with.
pub(in crate::usd) struct SubsetContext<'a> {
    pub stage: &'a usd::Stage,
    pub mesh: &'a usd::Prim,
    /// The mesh's face count (`faceVertexCounts.len()`).
    pub faces: usize,
    /// Anchor of texture paths whose layer is unknown ([`read_material`]).
    pub root_dir: &'a Path,
}

/// The `materialBind` face subsets of `cx.mesh` binding a material other than the mesh's own,
/// in namespace order, each with the faces it keeps (module docs). `read_uv` reads the mesh's UV
/// primvars as for the mesh's own material. Subsets that cannot be honoured are warnings;
/// indices out of range are data faults naming the subset.
pub(in crate::usd) fn read_subsets(
    cx: &SubsetContext,
    read_uv: &mut dyn FnMut(&str) -> Result<MeshUv, Fault>,
    warnings: &mut Vec<String>,
) -> Result<Vec<SubsetMaterial>, Fault> {
    let mname = cx.mesh.path().as_str();
    let children = cx
        .mesh
        .children()
        .map_err(|e| input(format!("children: {e:#}")))?;
    let mesh_material = bound_material(cx.stage, cx.mesh)?;
    // Every materialBind face subset claims its faces in namespace order: the first keeps a face.
    let mut owner: Vec<Option<usize>> = vec![None; cx.faces];
    let mut overlaps: Vec<(String, String, usize)> = Vec::new();
    let mut claimed: Vec<(String, Option<sdf::Path>, Vec<u32>)> = Vec::new();
    for sub in children {
        if type_name(&sub)?.as_deref() != Some("GeomSubset") {
            continue;
        }
        let sname = sub.path().as_str().to_string();
        let family = token(&sub, "familyName")?.unwrap_or_default();
        if family != MATERIAL_BIND {
            if has_own_binding(&sub)? {
                warnings.push(format!(
                    "{sname}: the GeomSubset binds a material but its familyName is \"{family}\", \
                     not \"{MATERIAL_BIND}\": the binding is ignored, as USD ignores it"
                ));
            }
            continue;
        }
        let element = token(&sub, "elementType")?.unwrap_or_else(|| "face".into());
        if element != "face" {
            warnings.push(format!(
                "{sname}: materialBind GeomSubset of elementType \"{element}\": only face \
                 subsets bind materials: ignored, its elements take the mesh's albedo"
            ));
            continue;
        }
        let faces = subset_faces(&sub, cx.faces)?;
        let k = claimed.len();
        let mut kept = Vec::with_capacity(faces.len());
        for f in faces {
            match owner[f as usize] {
                None => {
                    owner[f as usize] = Some(k);
                    kept.push(f);
                }
                Some(j) => match overlaps
                    .iter_mut()
                    .find(|o| o.0 == claimed[j].0 && o.1 == sname)
                {
                    Some(o) => o.2 += 1,
                    None => overlaps.push((claimed[j].0.clone(), sname.clone(), 1)),
                },
            }
        }
        claimed.push((sname, bound_material(cx.stage, &sub)?, kept));
    }
    if claimed.is_empty() {
        return Ok(Vec::new());
    }
    family_warnings(cx, &owner, &overlaps, warnings)?;
    let mut out = Vec::new();
    for (sname, material, faces) in claimed {
        // No binding of its own (inherited from the mesh) or the mesh's material: the mesh's.
        if material.is_none() || material == mesh_material || faces.is_empty() {
            continue;
        }
        let sub = cx.stage.prim(sdf::Path::new(&sname).map_err(input)?);
        // A network this reader does not model warns (naming the subset) inside read_material.
        if let Some(m) = read_material(cx.stage, &sub, cx.root_dir, read_uv, warnings)? {
            out.push(SubsetMaterial {
                path: sname,
                faces,
                material: m,
            });
        } else {
            warnings.push(format!(
                "{sname}: its {} faces of {mname} take the mesh's albedo instead",
                faces.len()
            ));
        }
    }
    Ok(out)
}

/// Overlap and partition warnings (module docs): overlapping subsets say which one wins.
fn family_warnings(
    cx: &SubsetContext,
    owner: &[Option<usize>],
    overlaps: &[(String, String, usize)],
    warnings: &mut Vec<String>,
) -> Result<(), Fault> {
    let mname = cx.mesh.path().as_str();
    let attr = format!("subsetFamily:{MATERIAL_BIND}:familyType");
    let family_type = token(cx.mesh, &attr)?.unwrap_or_else(|| "unrestricted".into());
    for (first, second, n) in overlaps {
        warnings.push(format!(
            "{mname}: {n} faces are in both materialBind GeomSubsets {first} and {second} \
             ({attr} {family_type}; materialBind subsets should not overlap): they take \
             {first}'s material, the first in namespace order"
        ));
    }
    let free = owner.iter().filter(|o| o.is_none()).count();
    if family_type == "partition" && free > 0 {
        warnings.push(format!(
            "{mname}: {attr} is partition but {free} faces are in no materialBind GeomSubset: \
             they take the mesh's albedo"
        ));
    }
    Ok(())
}

/// A subset's `indices`, checked against the face count, ascending, without duplicates.
fn subset_faces(sub: &usd::Prim, faces: usize) -> Result<Vec<u32>, Fault> {
    let sname = sub.path().as_str();
    let Some(v) = value(sub, "indices")? else {
        return Ok(Vec::new());
    };
    let idx = ints(v, "indices").map_err(|e| match e {
        Fault::Data(m) => Fault::Data(format!("{sname}: {m}")),
        other => other,
    })?;
    if let Some((k, &i)) = idx
        .iter()
        .enumerate()
        .find(|(_, &i)| i < 0 || i as usize >= faces)
    {
        return Err(Fault::Data(format!(
            "GeomSubset {sname}: indices[{k}] = {i} is not a face of the mesh (0..{faces})"
        )));
    }
    let mut out: Vec<u32> = idx.iter().map(|&i| i as u32).collect();
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// A token (or string) attribute's value.
fn token(prim: &usd::Prim, name: &str) -> Result<Option<String>, Fault> {
    Ok(value(prim, name)?.and_then(|v| {
        v.clone()
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .or_else(|| v.try_as_string())
    }))
}
