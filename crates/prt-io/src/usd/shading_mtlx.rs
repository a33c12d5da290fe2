//! The `mtlx` render context of a baked prim's material: the MaterialX library's transfer node
//! (`prt_runtime::mtlx`, shipped beside the layer as [`MTLX_LIBRARY_FILE`]) lit by the baked
//! probe's SH, as the emission of `ND_surface_unlit`, so that a MaterialX-capable renderer
//! shows the relit asset:
//!
//! - `def Shader "MtlxTransfer"`: `uniform token info:id = "ND_prt_transfer_<vertex|texel>_
//!   <grey|rgb>_b<n>"`, `info:implementationSource = "sourceAsset"`, `uniform asset
//!   info:mtlx:sourceAsset = @./prt_transfer.mtlx@` and `uniform token
//!   info:mtlx:sourceAsset:subIdentifier` = the nodedef (the definition travels with the layer;
//!   `info:id` is what a renderer with the library on `PXR_MTLX_PLUGIN_SEARCH_PATHS` resolves),
//!   `color3f inputs:light<i>` = the probe's coefficient `i`; per texel also `asset
//!   inputs:file<j>` (the `Tex<j>` files) and `float2 inputs:texcoord.connect` to the `UV`
//!   reader; `color3f outputs:out`;
//! - `def Shader "MtlxSurface"`: `info:id = "ND_surface_unlit"`, `color3f
//!   inputs:emission_color.connect` to the transfer's `out`, `token outputs:out`;
//! - the Material's `token outputs:mtlx:surface.connect` to `MtlxSurface.outputs:out`.

use super::layer_model::{TextureBinding, TransferMeta};
use super::shade_model::{prop, Prop, ShadePrim, Val};
use crate::output::Transaction;
use crate::IoError;
use prt_runtime::mtlx::{nodedef_name, Path, BANDS};
use std::path::PathBuf;

/// The library file the layer's mtlx shaders name, written beside the layer.
pub const MTLX_LIBRARY_FILE: &str = "prt_transfer.mtlx";
/// The Material output of the `mtlx` render context.
pub const MTLX_CONTEXT_OUTPUT: &str = "outputs:mtlx:surface";

/// The light the mtlx context is lit by, when the layer has one and the library covers its
/// band count.
pub(super) fn mtlx_light(meta: &TransferMeta) -> Option<&[[f32; 3]]> {
    let l = meta.light.as_deref()?;
    (BANDS.contains(&meta.bands) && l.len() == meta.bands * meta.bands).then_some(l)
}

/// Whether a layer of `meta` carries mtlx materials (and so needs [`MTLX_LIBRARY_FILE`]).
pub fn writes_mtlx(meta: &TransferMeta) -> bool {
    mtlx_light(meta).is_some()
}

/// Stages the shipped MaterialX library beside the layer in `dir`, committed with the layer (its
/// bytes are fixed per prtbake version). Returns its path.
pub fn stage_mtlx_library(tx: &mut Transaction, dir: &std::path::Path) -> Result<PathBuf, IoError> {
    let path = dir.join(MTLX_LIBRARY_FILE);
    tx.stage(&path, prt_runtime::shipped::MTLX.as_bytes())?;
    Ok(path)
}

fn uniform(name: &str, type_name: &str, v: Val) -> Prop {
    Prop {
        uniform: true,
        ..prop(name, type_name, Some(v))
    }
}

fn connection(name: &str, type_name: &str, to: String) -> Prop {
    Prop {
        connect: Some(to),
        ..prop(name, type_name, None)
    }
}

/// The two shaders of the context for the material at `path` and the Material's output.
pub(super) fn mtlx_shaders(
    path: &str,
    light: &[[f32; 3]],
    meta: &TransferMeta,
    rgb: bool,
    texture: Option<&TextureBinding>,
) -> (Vec<ShadePrim>, Prop) {
    let kind = if texture.is_some() {
        Path::Texel
    } else {
        Path::Vertex
    };
    let nd = nodedef_name(kind, rgb, meta.bands);
    let mut t = vec![
        uniform("info:id", "token", Val::Token(nd.clone())),
        uniform(
            "info:implementationSource",
            "token",
            Val::Token("sourceAsset".into()),
        ),
        uniform(
            "info:mtlx:sourceAsset",
            "asset",
            Val::Asset(format!("./{MTLX_LIBRARY_FILE}")),
        ),
        uniform(
            "info:mtlx:sourceAsset:subIdentifier",
            "token",
            Val::Token(nd),
        ),
    ];
    if let Some(b) = texture {
        for (j, f) in b.files.iter().enumerate() {
            t.push(prop(
                &format!("inputs:file{j}"),
                "asset",
                Some(Val::Asset(f.asset.clone())),
            ));
        }
    }
    for (i, c) in light.iter().enumerate() {
        t.push(prop(
            &format!("inputs:light{i}"),
            "color3f",
            Some(Val::Color3(*c)),
        ));
    }
    t.push(prop("outputs:out", "color3f", None));
    if texture.is_some() {
        // Connection-only attributes last (the order both writers' readers see: `shading.rs`).
        t.push(connection(
            "inputs:texcoord",
            "float2",
            format!("{path}/UV.outputs:result"),
        ));
    }
    let surface = vec![
        uniform("info:id", "token", Val::Token("ND_surface_unlit".into())),
        prop("outputs:out", "token", None),
        connection(
            "inputs:emission_color",
            "color3f",
            format!("{path}/MtlxTransfer.outputs:out"),
        ),
    ];
    let shader = |name: &str, props| ShadePrim {
        name: name.into(),
        type_name: "Shader",
        inactive: false,
        props,
        children: Vec::new(),
    };
    (
        vec![shader("MtlxTransfer", t), shader("MtlxSurface", surface)],
        connection(
            MTLX_CONTEXT_OUTPUT,
            "token",
            format!("{path}/MtlxSurface.outputs:out"),
        ),
    )
}
