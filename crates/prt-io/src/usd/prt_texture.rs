//! The per-texel transfer binding of a baked prim, read back (the contract in
//! [`super::primvars`], "Per-texel transfer: shading"): what a renderer needs to shade from the
//! textures instead of the primvars.
//!
//! For a mesh prim: the first target of `rel material:binding:prtbake` on the prim or its
//! nearest ancestor authoring one; that `Material`'s `outputs:prtbake:surface` connected to a
//! `Shader` with `info:id = "PrtBakeTransfer"`; its `asset inputs:full` (the multi-channel EXR),
//! resolved as [`super::material`] resolves texture files (openusd's resolution, else anchored to
//! the folder of the layer that authored it); its `int2 inputs:resolution`; and the material's
//! child `Shader "UV"` (`UsdPrimvarReader_float2`) with `inputs:varname` (string or token, a
//! `primvars:` prefix stripped), the UV set the textures are baked in.
//!
//! A prim without the binding has no texture (no message). A binding that does not follow the
//! contract (a target that is no Material, a missing or differently typed input, another shader
//! id, a UV set the mesh does not author) is a *note* naming the prim and the problem, and no
//! texture: the primvars stay usable. openusd failures are errors of the reader.

use super::attr::Fault;
use super::material::{bound_by, follow, resolve_asset, shader_id, type_name, Source};
use super::primvars::{BINDING_PURPOSE, RENDER_CONTEXT_OUTPUT, TRANSFER_SHADER_ID};
use openusd::{sdf, usd};
use std::path::{Path, PathBuf};

/// The transfer textures bound to one baked prim (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct BakedTexture {
    /// The material prim path.
    pub material: String,
    /// The multi-channel EXR (`inputs:full`), resolved.
    pub full: PathBuf,
    /// `inputs:resolution`, in texels.
    pub width: u32,
    pub height: u32,
    /// The UV set (primvar name without `primvars:`).
    pub uv_primvar: String,
    /// The UVs of every triangle corner of the prim's mesh, in [`super::SourceMesh::triangles`]
    /// order, in that UV set.
    pub triangle_uvs: Vec<[[f32; 2]; 3]>,
}

/// A binding as authored, before the mesh's UVs are read.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Binding {
    pub material: String,
    pub full: PathBuf,
    pub width: u32,
    pub height: u32,
    pub uv_primvar: String,
}

impl Binding {
    pub(super) fn with_uvs(self, triangle_uvs: Vec<[[f32; 2]; 3]>) -> BakedTexture {
        BakedTexture {
            material: self.material,
            full: self.full,
            width: self.width,
            height: self.height,
            uv_primvar: self.uv_primvar,
            triangle_uvs,
        }
    }
}

fn token_or_string(v: sdf::Value) -> Option<String> {
    v.clone()
        .try_as_token()
        .map(|t| t.as_str().to_string())
        .or_else(|| v.try_as_string())
}

/// The transfer binding of mesh `prim` (module docs): `Ok(Ok(None))` without one,
/// `Ok(Err(note))` for one that does not follow the contract. `root_dir` anchors an asset path
/// whose layer is unknown.
pub(super) fn read_binding(
    stage: &usd::Stage,
    prim: &usd::Prim,
    root_dir: &Path,
) -> Result<Result<Option<Binding>, String>, Fault> {
    let rel = format!("material:binding:{BINDING_PURPOSE}");
    let Some(mat) = bound_by(stage, prim, &rel)? else {
        return Ok(Ok(None));
    };
    let m = mat.as_str().to_string();
    let bad = |why: String| Ok(Err(format!("transfer material {m}: {why}")));
    match type_name(&stage.prim(mat.clone()))?.as_deref() {
        Some("Material") => {}
        Some(t) => return bad(format!("{rel} targets a {t} prim, not a Material")),
        None => return bad(format!("no prim at the target of {rel}")),
    }
    let shader = match follow(stage, &mat, RENDER_CONTEXT_OUTPUT)? {
        Ok(Source::Output(s, _)) => s,
        // No prtbake context: a per-vertex bake's material (only the mtlx context,
        // `usd/shading_mtlx.rs`) binds no textures.
        Ok(Source::Value(_, None)) => return Ok(Ok(None)),
        Ok(Source::Value(..)) => {
            return bad(format!(
                "{RENDER_CONTEXT_OUTPUT} is not connected to a shader"
            ))
        }
        Err(why) => return bad(why),
    };
    let sname = shader.as_str().to_string();
    let id = shader_id(stage, &shader)?;
    if id.as_deref() != Some(TRANSFER_SHADER_ID) {
        return bad(format!(
            "{RENDER_CONTEXT_OUTPUT} connects to {sname} (info:id {}), not {TRANSFER_SHADER_ID}",
            id.as_deref().unwrap_or("unauthored")
        ));
    }
    let full = match follow(stage, &shader, "inputs:full")? {
        Ok(Source::Value(at, Some(sdf::Value::AssetPath(a)))) if !a.is_empty() => {
            resolve_asset(stage, at, &a, root_dir)?
        }
        Ok(_) => return bad(format!("{sname}: no asset inputs:full")),
        Err(why) => return bad(why),
    };
    let (width, height) = match follow(stage, &shader, "inputs:resolution")? {
        Ok(Source::Value(_, Some(sdf::Value::Vec2i(v)))) if v.x > 0 && v.y > 0 => {
            (v.x as u32, v.y as u32)
        }
        Ok(Source::Value(_, Some(sdf::Value::Vec2i(v)))) => {
            return bad(format!(
                "{sname}: inputs:resolution ({}, {}) is not a texture size",
                v.x, v.y
            ))
        }
        Ok(_) => return bad(format!("{sname}: no int2 inputs:resolution")),
        Err(why) => return bad(why),
    };
    let uv = sdf::Path::new(&format!("{m}/UV"))
        .map_err(|e| super::attr::input(format!("{m}/UV: {e}")))?;
    let rid = shader_id(stage, &uv)?;
    if rid.as_deref() != Some("UsdPrimvarReader_float2") {
        return bad(format!(
            "{m}/UV (info:id {}) is not a UsdPrimvarReader_float2",
            rid.as_deref().unwrap_or("unauthored")
        ));
    }
    let varname = match follow(stage, &uv, "inputs:varname")? {
        Ok(Source::Value(_, Some(v))) => token_or_string(v),
        Ok(_) => None,
        Err(why) => return bad(why),
    };
    let Some(varname) = varname.filter(|s| !s.is_empty()) else {
        return bad(format!("{m}/UV: no inputs:varname string or token"));
    };
    Ok(Ok(Some(Binding {
        material: m.clone(),
        full,
        width,
        height,
        uv_primvar: varname
            .strip_prefix("primvars:")
            .unwrap_or(&varname)
            .to_string(),
    })))
}
