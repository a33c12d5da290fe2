//! The shading network of the per-texel transfer textures, described once for both writers
//! ([`super::write`] prints it as usda, [`super::usdc`] encodes it): for every prim with a
//! [`TextureBinding`], a `Material` under the `PrtBakeMaterials` scope, its shaders and their
//! properties, and the material binding of the prim. The names, ids and purpose are the
//! contract stated in [`super::primvars`].
//!
//! Properties of a shader are listed with the connection-only attributes last: openusd 0.6's
//! usda parser lists those after the others whatever the text order, so writing them last keeps
//! the two writers' outputs equal as that parser and the usdc reader see them (usd-core keeps
//! the text order, which is then the same order).

use super::layer_model::{prim_tree, LayerInfo, Node, PrimTransfer, TextureBinding, TransferMeta};
use super::primvars::{
    BINDING_PURPOSE, MATERIAL_PREFIX, MATERIAL_SCOPE, RENDER_CONTEXT_OUTPUT,
    TRANSFER_SHADER_DEFINITION_FILE, TRANSFER_SHADER_ID,
};
use super::shade_model::{prop, Prop, ShadePrim, Shading, Val};
use super::shading_mtlx::{mtlx_light, mtlx_shaders};
use super::usda_text::{check_asset_path, valid_identifier};

/// The prim tree of the layer ([`prim_tree`]) with the `PrtBakeMaterials` scope inserted where
/// the contract puts it, and the shading of its textured prims (without an earlier bake's
/// blocks: [`super::layer_tree`]). Errors (naming the prim) on a bad texture binding.
pub(super) fn new_tree(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<(Node, Shading), String> {
    let mut root = prim_tree(prims)?;
    let mut shading = Shading {
        materials: Vec::new(),
        bindings: vec![None; prims.len()],
    };
    let light = mtlx_light(meta);
    if light.is_none() && prims.iter().all(|p| p.texture.is_none()) {
        return Ok((root, shading));
    }
    // Under the default prim (created as `over` in an override layer, where the asset defines
    // it); at the root without one, or when the default prim is itself a baked mesh (a Material
    // under a gprim breaks UsdShade's encapsulation rules).
    let under = layer.default_prim.as_deref().filter(|d| {
        root.children
            .iter()
            .find(|(n, _)| n == d)
            .is_none_or(|(_, c)| c.prim.is_none())
    });
    if let Some(d) = under {
        if !valid_identifier(d) {
            return Err(format!("defaultPrim '{d}' is not a valid prim name"));
        }
    }
    let scope_path = match under {
        Some(d) => format!("/{d}/{MATERIAL_SCOPE}"),
        None => format!("/{MATERIAL_SCOPE}"),
    };
    let parent = match under {
        Some(d) => root.child(d),
        None => &mut root,
    };
    if parent.children.iter().any(|(n, _)| n == MATERIAL_SCOPE) {
        return Err(format!(
            "{scope_path}: a baked prim has the name of the material scope"
        ));
    }
    parent.children.push((
        MATERIAL_SCOPE.to_string(),
        Node {
            scope: true,
            // In a self-contained layer the scope's ancestors are defined (`def Xform`).
            define: layer.sublayer.is_none(),
            ..Node::default()
        },
    ));

    let mut names: Vec<String> = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        if let Some(b) = &p.texture {
            check_binding(p, b)?;
        } else if light.is_none() {
            continue;
        }
        let leaf = p.path.rsplit('/').next().unwrap_or_default();
        let base = format!("{MATERIAL_PREFIX}{leaf}");
        let mut name = base.clone();
        let mut k = 1;
        while names.contains(&name) {
            k += 1;
            name = format!("{base}_{k}");
        }
        names.push(name.clone());
        let path = format!("{scope_path}/{name}");
        let mut m = match &p.texture {
            Some(b) => material(&name, &path, b, meta)?,
            None => ShadePrim {
                name: name.clone(),
                type_name: "Material",
                inactive: false,
                props: Vec::new(),
                children: Vec::new(),
            },
        };
        if let Some(l) = light {
            let rgb = p.primvars.channels() == 3;
            let (shaders, output) = mtlx_shaders(&path, l, meta, rgb, p.texture.as_ref());
            m.children.extend(shaders);
            m.props.push(output);
        }
        shading.materials.push(m);
        shading.bindings[i] = Some(path);
    }
    Ok((root, shading))
}

/// A primvar name: identifiers joined by `:` (namespaces).
fn valid_primvar_name(s: &str) -> bool {
    !s.is_empty() && s.split(':').all(valid_identifier)
}

/// Errors on a binding the layer cannot carry; every message names the prim.
fn check_binding(p: &PrimTransfer, b: &TextureBinding) -> Result<(), String> {
    let e = |m: String| Err(format!("{}: texture binding: {m}", p.path));
    if !valid_primvar_name(&b.uv_primvar) {
        return e(format!("'{}' is not a valid primvar name", b.uv_primvar));
    }
    if b.width == 0 || b.height == 0 || i32::try_from(b.width.max(b.height)).is_err() {
        return e(format!("texture size {}x{}", b.width, b.height));
    }
    if let Some(g) = &p.geometry {
        match &g.uv {
            Some((name, _, _)) if *name == b.uv_primvar => {}
            _ => {
                return e(format!(
                    "the written geometry lacks the UV set primvars:{} the textures are baked in",
                    b.uv_primvar
                ))
            }
        }
    }
    if b.files.is_empty() {
        return e("no texture files".into());
    }
    let mut seen: Vec<&str> = vec!["bands", "kind", "full", "glossy", "resolution"];
    for a in std::iter::once(&b.full)
        .chain(&b.glossy)
        .chain(b.files.iter().map(|f| &f.asset))
    {
        check_asset_path(a).or_else(e)?;
    }
    for (k, f) in b.files.iter().enumerate() {
        if f.inputs.is_empty() || f.inputs.len() > 4 {
            return e(format!(
                "file {k} ({}) feeds {} inputs, not 1 to 4 (r, g, b, a)",
                f.asset,
                f.inputs.len()
            ));
        }
        for n in &f.inputs {
            if !valid_identifier(n) {
                return e(format!("'{n}' is not a valid shader input name"));
            }
            if seen.contains(&n.as_str()) {
                return e(format!("shader input '{n}' is fed twice or is reserved"));
            }
            seen.push(n);
        }
    }
    Ok(())
}

fn connection(name: &str, type_name: &str, to: String) -> Prop {
    Prop {
        connect: Some(to),
        ..prop(name, type_name, None)
    }
}

fn shader_id(id: &str) -> Prop {
    Prop {
        uniform: true,
        ..prop("info:id", "token", Some(Val::Token(id.into())))
    }
}

fn shader(name: String, props: Vec<Prop>) -> ShadePrim {
    ShadePrim {
        name,
        type_name: "Shader",
        inactive: false,
        props,
        children: Vec::new(),
    }
}

const CHANNELS: [&str; 4] = ["r", "g", "b", "a"];

/// The material of one prim at `path` (see the contract in [`super::primvars`]).
fn material(
    name: &str,
    path: &str,
    b: &TextureBinding,
    meta: &TransferMeta,
) -> Result<ShadePrim, String> {
    let mut children = vec![shader(
        "UV".into(),
        vec![
            shader_id("UsdPrimvarReader_float2"),
            prop(
                "inputs:varname",
                "string",
                Some(Val::String(b.uv_primvar.clone())),
            ),
            prop("outputs:result", "float2", None),
        ],
    )];
    let mut transfer = vec![
        shader_id(TRANSFER_SHADER_ID),
        // The implementation is the shipped Sdr definition beside the layer: validators and
        // Sdr then need no registration (an `id` source must be found in the Sdr registry),
        // and `info:id` still names the shader for engines.
        Prop {
            uniform: true,
            ..prop(
                "info:implementationSource",
                "token",
                Some(Val::Token("sourceAsset".into())),
            )
        },
        Prop {
            uniform: true,
            ..prop(
                &format!("info:{BINDING_PURPOSE}:sourceAsset"),
                "asset",
                Some(Val::Asset(format!("./{TRANSFER_SHADER_DEFINITION_FILE}"))),
            )
        },
        prop(
            "inputs:bands",
            "int",
            Some(Val::Int(
                i32::try_from(meta.bands).map_err(|_| "too many bands".to_string())?,
            )),
        ),
        prop("inputs:full", "asset", Some(Val::Asset(b.full.clone()))),
    ];
    if let Some(gl) = &b.glossy {
        transfer.push(prop("inputs:glossy", "asset", Some(Val::Asset(gl.clone()))));
    }
    transfer.extend([
        prop("inputs:kind", "token", Some(Val::Token(meta.kind.clone()))),
        prop(
            "inputs:resolution",
            "int2",
            // Checked to fit an int by `check_binding`.
            Some(Val::Int2([b.width as i32, b.height as i32])),
        ),
        prop("outputs:surface", "token", None),
    ]);
    for (k, f) in b.files.iter().enumerate() {
        let tex = format!("Tex{k}");
        let mut props = vec![
            shader_id("UsdUVTexture"),
            prop("inputs:file", "asset", Some(Val::Asset(f.asset.clone()))),
            prop(
                "inputs:sourceColorSpace",
                "token",
                Some(Val::Token("raw".into())),
            ),
            prop("inputs:wrapS", "token", Some(Val::Token("clamp".into()))),
            prop("inputs:wrapT", "token", Some(Val::Token("clamp".into()))),
        ];
        for (c, input) in CHANNELS.iter().zip(&f.inputs) {
            props.push(prop(&format!("outputs:{c}"), "float", None));
            transfer.push(connection(
                &format!("inputs:{input}"),
                "float",
                format!("{path}/{tex}.outputs:{c}"),
            ));
        }
        props.push(connection(
            "inputs:st",
            "float2",
            format!("{path}/UV.outputs:result"),
        ));
        children.push(shader(tex, props));
    }
    children.push(shader("Transfer".into(), transfer));
    Ok(ShadePrim {
        name: name.to_string(),
        type_name: "Material",
        inactive: false,
        props: vec![connection(
            RENDER_CONTEXT_OUTPUT,
            "token",
            format!("{path}/Transfer.outputs:surface"),
        )],
        children,
    })
}
