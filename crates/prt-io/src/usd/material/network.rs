//! Reading a prim's `UsdPreviewSurface` network into a [`MaterialAlbedo`] (module docs of
//! [`super`]: "Network", "Texture files"), and the connection-following helpers the transfer
//! material reader (`crate::usd::prt_texture`) shares.

use super::binding::bound_material;
use super::sample::clamp01;
use super::{MaterialAlbedo, MaterialColor, MaterialTexture, PREVIEW_SURFACE_DIFFUSE};
use crate::texture::{ColorSpace, Wrap};
use crate::usd::attr::{input, value, vec3, vec4, Fault};
use crate::usd::MeshUv;
use openusd::ar::{self, Resolver as _};
use openusd::{sdf, usd};
use std::path::{Path, PathBuf};

/// Connection hops followed before a network is taken as cyclic.
const MAX_HOPS: usize = 32;

/// What the end of a connection chain is.
pub(in crate::usd) enum Source {
    /// An attribute without connections (its path) and its value, if any.
    Value(sdf::Path, Option<sdf::Value>),
    /// Output `name` of the shader prim at the path.
    Output(sdf::Path, String),
}

/// Reads the material albedo of mesh `prim` (module docs). `read_uv(name)` reads the mesh's UV
/// primvar `name` as the mesh's own UV set is read. `root_dir` anchors texture paths whose layer
/// is unknown. Problems with the network are warnings (and `None`); openusd failures are
/// [`Fault`]s.
pub(in crate::usd) fn read_material(
    stage: &usd::Stage,
    prim: &usd::Prim,
    root_dir: &Path,
    read_uv: &mut dyn FnMut(&str) -> Result<MeshUv, Fault>,
    warnings: &mut Vec<String>,
) -> Result<Option<MaterialAlbedo>, Fault> {
    let pname = prim.path().as_str();
    let Some(material) = bound_material(stage, prim)? else {
        return Ok(None);
    };
    let mname = material.as_str().to_string();
    let not_used =
        |why: String| format!("{pname}: bound material {mname}: {why}: material albedo not used");
    let mprim = stage.prim(material.clone());
    let ty = type_name(&mprim)?;
    if ty.as_deref() != Some("Material") {
        warnings.push(not_used(match ty {
            Some(t) => format!("the binding targets a {t} prim, not a Material"),
            None => "no prim at the binding's target".into(),
        }));
        return Ok(None);
    }
    let surface = match follow(stage, &material, "outputs:surface")? {
        Ok(Source::Output(shader, _)) => shader,
        Ok(Source::Value(..)) => {
            warnings.push(not_used(
                "outputs:surface is not connected to a shader".into(),
            ));
            return Ok(None);
        }
        Err(why) => {
            warnings.push(not_used(why));
            return Ok(None);
        }
    };
    let id = shader_id(stage, &surface)?;
    if id.as_deref() != Some("UsdPreviewSurface") {
        warnings.push(not_used(format!(
            "outputs:surface connects to {} (info:id {}), not a UsdPreviewSurface",
            surface.as_str(),
            id.as_deref().unwrap_or("unauthored")
        )));
        return Ok(None);
    }
    let source = match follow(stage, &surface, "inputs:diffuseColor")? {
        Err(why) => {
            warnings.push(not_used(why));
            return Ok(None);
        }
        Ok(Source::Value(at, v)) => {
            let c = match v {
                None => PREVIEW_SURFACE_DIFFUSE,
                Some(v) => match vec3(&v) {
                    Some(c) => c.to_array(),
                    None => {
                        warnings.push(not_used(format!(
                            "{}: expected a color3f, found {}",
                            at.as_str(),
                            crate::usd::attr::value_kind(&v)
                        )));
                        return Ok(None);
                    }
                },
            };
            if c.iter().any(|x| !x.is_finite()) {
                // Read.rs prefixes the mesh path; the file is named by the caller.
                return Err(Fault::Data(format!(
                    "bound material {mname}: {} = {c:?} is not finite: colours must be finite",
                    at.as_str()
                )));
            }
            let (c, k) = clamp01(c);
            if k > 0 {
                warnings.push(format!(
                    "{pname}: material {mname}: {k} diffuseColor channels clamped to [0, 1]"
                ));
            }
            MaterialColor::Constant(c)
        }
        Ok(Source::Output(tex, output)) => {
            match read_texture(stage, &tex, &output, root_dir, read_uv, warnings)? {
                Ok(t) => MaterialColor::Texture(t),
                Err(why) => {
                    warnings.push(not_used(why));
                    return Ok(None);
                }
            }
        }
    };
    Ok(Some(MaterialAlbedo {
        material: mname,
        source,
    }))
}

/// The `UsdUVTexture` at `tex` feeding `diffuseColor` through `output`: `Ok(Err(why))` when the
/// network is not one this reader models.
fn read_texture(
    stage: &usd::Stage,
    tex: &sdf::Path,
    output: &str,
    root_dir: &Path,
    read_uv: &mut dyn FnMut(&str) -> Result<MeshUv, Fault>,
    warnings: &mut Vec<String>,
) -> Result<Result<MaterialTexture, String>, Fault> {
    let t = TextureNode { stage, tex };
    match t.read(output, root_dir, read_uv, warnings) {
        Ok(x) => Ok(Ok(x)),
        Err(NotRead::Unmodelled(why)) => Ok(Err(why)),
        Err(NotRead::Fault(f)) => Err(f),
    }
}

/// Why a texture is not read: openusd failed (an error), or the network is not one this reader
/// models (a warning, the material albedo not used). One type so that `?` carries both.
enum NotRead {
    Fault(Fault),
    Unmodelled(String),
}

impl From<Fault> for NotRead {
    fn from(f: Fault) -> Self {
        NotRead::Fault(f)
    }
}

impl From<String> for NotRead {
    fn from(why: String) -> Self {
        NotRead::Unmodelled(why)
    }
}

/// A `UsdUVTexture` shader prim of the stage, read input by input.
struct TextureNode<'a> {
    stage: &'a usd::Stage,
    tex: &'a sdf::Path,
}

impl TextureNode<'_> {
    fn read(
        &self,
        output: &str,
        root_dir: &Path,
        read_uv: &mut dyn FnMut(&str) -> Result<MeshUv, Fault>,
        warnings: &mut Vec<String>,
    ) -> Result<MaterialTexture, NotRead> {
        let output = self.output_channel(output)?;
        let file = self.file(root_dir)?;
        let uv_name = self.uv_primvar()?;
        let uv = read_uv(&uv_name)?;
        if uv == MeshUv::None {
            return Err(format!(
                "the texture's UV primvar primvars:{uv_name} is not read on the mesh"
            )
            .into());
        }
        let wrap = self.wrap(warnings)?;
        let color_space = self.color_space(warnings)?;
        let scale = self.float4("inputs:scale", [1.0; 4])?;
        let bias = self.float4("inputs:bias", [0.0; 4])?;
        let fallback = self.float4("inputs:fallback", [0.0, 0.0, 0.0, 1.0])?;
        Ok(MaterialTexture {
            file,
            uv_name,
            uv,
            wrap,
            color_space,
            scale,
            bias,
            fallback,
            output: output.to_string(),
        })
    }

    /// `output` (a leading `outputs:` tolerated) checked to be an rgb or single-channel output of
    /// a `UsdUVTexture`.
    fn output_channel<'o>(&self, output: &'o str) -> Result<&'o str, NotRead> {
        let tname = self.tex.as_str();
        let id = shader_id(self.stage, self.tex)?;
        if id.as_deref() != Some("UsdUVTexture") {
            return Err(format!(
                "diffuseColor connects to {tname} (info:id {}), not a UsdUVTexture",
                id.as_deref().unwrap_or("unauthored")
            )
            .into());
        }
        let output = output.strip_prefix("outputs:").unwrap_or(output);
        if !matches!(output, "rgb" | "r" | "g" | "b") {
            return Err(format!(
                "diffuseColor connects to {tname}.outputs:{output}, not rgb, r, g or b"
            )
            .into());
        }
        Ok(output)
    }

    /// The texture file `inputs:file` names, resolved ([`resolve_asset`]).
    fn file(&self, root_dir: &Path) -> Result<PathBuf, NotRead> {
        let tname = self.tex.as_str();
        let (file_attr, file) = match follow(self.stage, self.tex, "inputs:file")?? {
            Source::Value(at, Some(sdf::Value::AssetPath(a))) if !a.is_empty() => (at, a),
            Source::Value(..) => return Err(format!("{tname}: no inputs:file asset").into()),
            Source::Output(..) => {
                return Err(format!("{tname}: inputs:file is connected to a shader output").into())
            }
        };
        Ok(resolve_asset(self.stage, file_attr, &file, root_dir)?)
    }

    /// The UV primvar's name (without `primvars:`): `inputs:st` → `UsdPrimvarReader_float2` →
    /// `inputs:varname`.
    fn uv_primvar(&self) -> Result<String, NotRead> {
        let tname = self.tex.as_str();
        let reader = match follow(self.stage, self.tex, "inputs:st")?? {
            Source::Output(r, _) => r,
            Source::Value(..) => {
                return Err(
                    format!("{tname}: inputs:st is not connected to a primvar reader").into(),
                )
            }
        };
        let rid = shader_id(self.stage, &reader)?;
        if rid.as_deref() != Some("UsdPrimvarReader_float2") {
            return Err(format!(
                "{tname}: inputs:st connects to {} (info:id {}), not a UsdPrimvarReader_float2",
                reader.as_str(),
                rid.as_deref().unwrap_or("unauthored")
            )
            .into());
        }
        let varname = match follow(self.stage, &reader, "inputs:varname")?? {
            Source::Value(_, Some(v)) => string_or_token(v),
            _ => None,
        };
        let Some(varname) = varname.filter(|s| !s.is_empty()) else {
            return Err(format!("{}: no inputs:varname string or token", reader.as_str()).into());
        };
        Ok(varname
            .strip_prefix("primvars:")
            .unwrap_or(&varname)
            .to_string())
    }

    /// A string or token input's value (`None`: unauthored, connected or another type).
    fn token(&self, name: &str) -> Result<Option<String>, Fault> {
        Ok(match follow(self.stage, self.tex, name)? {
            Ok(Source::Value(_, Some(v))) => string_or_token(v),
            _ => None,
        })
    }

    /// `inputs:wrapS` and `inputs:wrapT`; an unknown token warns and repeats.
    fn wrap(&self, warnings: &mut Vec<String>) -> Result<[Wrap; 2], Fault> {
        let mut wrap = [Wrap::Repeat; 2];
        for (w, name) in wrap.iter_mut().zip(["inputs:wrapS", "inputs:wrapT"]) {
            if let Some(t) = self.token(name)? {
                match Wrap::from_token(&t) {
                    Some(x) => *w = x,
                    None => warnings.push(format!(
                        "{}: {name} = \"{t}\" is not repeat, clamp, black, mirror or \
                         useMetadata: repeat used",
                        self.tex.as_str()
                    )),
                }
            }
        }
        Ok(wrap)
    }

    /// `inputs:sourceColorSpace`; an unknown token warns and is auto.
    fn color_space(&self, warnings: &mut Vec<String>) -> Result<ColorSpace, Fault> {
        let Some(t) = self.token("inputs:sourceColorSpace")? else {
            return Ok(ColorSpace::Auto);
        };
        Ok(ColorSpace::from_token(&t).unwrap_or_else(|| {
            warnings.push(format!(
                "{}: inputs:sourceColorSpace = \"{t}\" is not auto, raw or sRGB: auto used",
                self.tex.as_str()
            ));
            ColorSpace::Auto
        }))
    }

    /// A float4 input (scale, bias, fallback): `fallback` when unauthored or connected; a value
    /// that is not a finite float4 is not modelled.
    fn float4(&self, name: &str, fallback: [f64; 4]) -> Result<[f64; 4], NotRead> {
        match follow(self.stage, self.tex, name)?? {
            Source::Value(_, None) | Source::Output(..) => Ok(fallback),
            Source::Value(at, Some(v)) => match vec4(&v) {
                Some(x) if x.iter().all(|c| c.is_finite()) => Ok(x),
                _ => Err(format!(
                    "{}: expected a finite float4, found {}",
                    at.as_str(),
                    crate::usd::attr::value_kind(&v)
                )
                .into()),
            },
        }
    }
}

/// A token's or a string's text.
fn string_or_token(v: sdf::Value) -> Option<String> {
    v.clone()
        .try_as_token()
        .map(|t| t.as_str().to_string())
        .or_else(|| v.try_as_string())
}

/// The file an asset value of the attribute at `attr` names (module docs: "Texture files"):
/// openusd's resolution when it found the file, else the authored path anchored to the folder
/// of the layer with the strongest opinion (`root_dir` when unknown).
pub(in crate::usd) fn resolve_asset(
    stage: &usd::Stage,
    attr: sdf::Path,
    asset: &sdf::AssetPath,
    root_dir: &Path,
) -> Result<PathBuf, Fault> {
    if let Some(r) = asset.resolved_path() {
        return Ok(PathBuf::from(r));
    }
    let layer = stage
        .attribute(attr)
        .property_stack()
        .map_err(input)?
        .first()
        .map(|(id, _)| id.to_string());
    // A layer inside a usdz (`pkg.usdz[scene.usdc]`, or the bare package for its root layer):
    // the entry anchored inside the same package, as USD's resolver does.
    let packaged =
        |id: &&str| ar::is_package_relative_path(id) || id.to_ascii_lowercase().ends_with(".usdz");
    if let Some(id) = layer.as_deref().filter(packaged) {
        let anchor = ar::ResolvedPath::new(id);
        let r = ar::DefaultResolver::new().create_identifier(asset.asset_path(), Some(&anchor));
        return Ok(PathBuf::from(r));
    }
    let dir = layer
        .as_deref()
        .map(Path::new)
        .and_then(Path::parent)
        .unwrap_or(root_dir);
    Ok(dir.join(asset.asset_path()))
}

pub(in crate::usd) fn type_name(prim: &usd::Prim) -> Result<Option<String>, Fault> {
    if !prim
        .is_valid()
        .map_err(|e| input(format!("{}: {e:#}", prim.path().as_str())))?
    {
        return Ok(None);
    }
    Ok(prim
        .type_name()
        .map_err(|e| input(format!("{}: {e:#}", prim.path().as_str())))?
        .map(|t| t.as_str().to_string()))
}

/// `info:id` of the shader at `path`.
pub(in crate::usd) fn shader_id(
    stage: &usd::Stage,
    path: &sdf::Path,
) -> Result<Option<String>, Fault> {
    let prim = stage.prim(path.clone());
    Ok(value(&prim, "info:id")?.and_then(|v| {
        v.clone()
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .or_else(|| v.try_as_string())
    }))
}

/// Follows the connections of attribute `name` of the prim at `prim` through NodeGraph and
/// Material interface attributes to a value or a shader output (module docs). `Ok(Err(why))`
/// for a chain this reader does not model.
pub(in crate::usd) fn follow(
    stage: &usd::Stage,
    prim: &sdf::Path,
    name: &str,
) -> Result<Result<Source, String>, Fault> {
    let mut at = prim
        .append_property(name)
        .map_err(|e| input(format!("{}.{name}: {e}", prim.as_str())))?;
    for _ in 0..MAX_HOPS {
        let conns = stage
            .attribute(at.clone())
            .connections()
            .map_err(|e| input(format!("{}: {e:#}", at.as_str())))?;
        let Some(target) = conns.into_iter().next() else {
            let (owner, prop) = at
                .split_property()
                .map(|(p, n)| (p, n.to_string()))
                .ok_or_else(|| input(format!("{}: not a property path", at.as_str())))?;
            let v = value(&stage.prim(owner), &prop)?;
            return Ok(Ok(Source::Value(at, v)));
        };
        let Some((owner, prop)) = target.split_property().map(|(p, n)| (p, n.to_string())) else {
            return Ok(Err(format!(
                "{} connects to {}, not an attribute",
                at.as_str(),
                target.as_str()
            )));
        };
        match type_name(&stage.prim(owner.clone()))?.as_deref() {
            Some("Shader") => return Ok(Ok(Source::Output(owner, prop))),
            Some("NodeGraph" | "Material") => at = target,
            other => {
                return Ok(Err(format!(
                    "{} connects to {} ({}), not a Shader, NodeGraph or Material",
                    at.as_str(),
                    target.as_str(),
                    other.unwrap_or("no prim")
                )))
            }
        }
    }
    Ok(Err(format!(
        "{}.{name}: more than {MAX_HOPS} connection hops (a cycle?)",
        prim.as_str()
    )))
}
