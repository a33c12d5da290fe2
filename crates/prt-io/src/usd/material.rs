//! Albedo from a mesh's bound material: the binding, the `UsdPreviewSurface` network read into a
//! [`MaterialAlbedo`] (by `read`, at reading time), and its sampling ([`MaterialAlbedo::load`],
//! [`LoadedAlbedo`]).
//!
//! # Binding
//!
//! The `material:binding` relationship (purpose allPurpose) of the mesh prim or of its nearest
//! ancestor that authors one (USD binding inheritance: the nearest opinion wins). Only when no
//! prim of that chain has an allPurpose binding, `material:binding:preview` is looked up the same
//! way. Not modelled: collection bindings (`material:binding:collection:*`), `bindMaterialAs`
//! binding strength (`strongerThanDescendants` on an ancestor does not override a descendant's
//! binding), the `full` purpose, `GeomSubset` face-set bindings, and UsdShade's preview-purpose
//! priority (a preview renderer takes a preview binding over an allPurpose one; the bake, which
//! wants the asset's one appearance, takes allPurpose first). The first target of the
//! relationship is the material; a target that is no `Material` prim is a warning and no material
//! albedo.
//!
//! # Network
//!
//! The Material's `outputs:surface` (only that output; `outputs:<renderContext>:surface` outputs
//! such as MaterialX's are not read) connects to a `Shader` whose `info:id` is
//! `UsdPreviewSurface`; its `inputs:diffuseColor` is either
//! - a value (`color3f`), or its UsdPreviewSurface fallback `(0.18, 0.18, 0.18)` when
//!   unauthored: [`MaterialColor::Constant`];
//! - or connected to output `rgb`, `r`, `g` or `b` of a `UsdUVTexture` shader:
//!   [`MaterialColor::Texture`], with `inputs:file` (an asset), `inputs:st` connected to the
//!   `outputs:result` of a `UsdPrimvarReader_float2` whose `inputs:varname` (string or token)
//!   names the mesh's UV primvar (read with the rules of the mesh's own UV set, module docs of
//!   [`super`]), `inputs:wrapS` / `inputs:wrapT`, `inputs:sourceColorSpace`, `inputs:scale`,
//!   `inputs:bias` and `inputs:fallback` with the schema's fallbacks (`useMetadata` read as
//!   repeat, `auto`, `(1, 1, 1, 1)`, `(0, 0, 0, 0)`, `(0, 0, 0, 1)`).
//!
//! Connections are followed through NodeGraph and Material interface attributes (an input
//! connected to `Material.inputs:baseColor` takes that attribute's value or connection), up to
//! 32 hops. Anything else (no `outputs:surface`, another shader, a connection to another node
//! such as `UsdTransform2d`, an `st` not connected to a primvar reader, a UV primvar the mesh does
//! not author) is a warning naming the mesh and the material, and no material albedo: the mesh
//! keeps its `displayColor`. Unknown wrap or colour-space tokens are warnings and take the
//! fallback.
//!
//! # Texture files
//!
//! The asset path is taken as openusd 0.6 resolves it: anchored to the folder of the layer that
//! holds the strongest opinion of `inputs:file` (for a single-layer asset, the asset's folder; in
//! a sublayer or a referenced layer, that layer's folder, as USD anchors asset paths). openusd
//! resolves only existing files; for a file it did not find, the authored path is anchored the
//! same way by hand (absolute paths kept; bare names are taken relative to the layer, not looked
//! up on resolver search paths), so that [`MaterialAlbedo::load`] names the file it wanted.
//! Textures inside a `.usdz` package are not extracted.
//!
//! # Sampling
//!
//! [`LoadedAlbedo`] holds the texture read once ([`crate::texture::read_texture_image`] in the
//! material's colour space). The value at a UV is the bilinear sample
//! ([`crate::texture::TextureImage::sample_bilinear_st`], `wrapS` along u, `wrapT` along v), then
//! `value * scale + bias` per channel as `UsdUVTexture` computes it, then the connected output
//! (`rgb`, or one channel as grey), clamped to `[0, 1]` (the bake's albedo range). A point of a
//! triangle takes the UV interpolated from the triangle's corners with its barycentric
//! coordinates. `inputs:fallback` is read but not used for a texture that cannot be read: that
//! is an error naming the file and the material (a bake with a silently constant albedo would be
//! wrong everywhere).
//!
//! Length: about 710 lines resolving one chain (binding, surface, texture, primvar reader), kept
//! together because each step follows the previous one's connection; the rest are its tests.

use super::attr::{input, value, vec3, vec4, Fault};
use super::{MeshUv, SourceMesh};
use crate::texture::{read_texture_image, ColorSpace, TextureImage, Wrap};
use crate::IoError;
use openusd::{sdf, usd};
use std::path::{Path, PathBuf};

/// The albedo of a mesh's bound material.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialAlbedo {
    /// The material prim path (`/World/Looks/Red`).
    pub material: String,
    pub source: MaterialColor,
}

/// Where a `UsdPreviewSurface`'s `diffuseColor` comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum MaterialColor {
    /// A value (or the schema fallback 0.18 grey), clamped to `[0, 1]`.
    Constant([f64; 3]),
    Texture(MaterialTexture),
}

/// A `UsdUVTexture` feeding `diffuseColor` (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialTexture {
    /// The texture file, resolved (module docs: "Texture files").
    pub file: PathBuf,
    /// The UV primvar named by the primvar reader (without `primvars:`).
    pub uv_name: String,
    /// That primvar on the mesh (never [`MeshUv::None`]).
    pub uv: MeshUv,
    /// `wrapS`, `wrapT`.
    pub wrap: [Wrap; 2],
    pub color_space: ColorSpace,
    pub scale: [f64; 4],
    pub bias: [f64; 4],
    pub fallback: [f64; 4],
    /// The connected output: `rgb`, `r`, `g` or `b`.
    pub output: String,
}

/// The UsdPreviewSurface `diffuseColor` fallback.
pub const PREVIEW_SURFACE_DIFFUSE: [f64; 3] = [0.18; 3];

/// Connection hops followed before a network is taken as cyclic.
const MAX_HOPS: usize = 32;

impl MaterialAlbedo {
    /// Reads the texture, if any, once (errors name the texture file and the material).
    pub fn load(&self) -> Result<LoadedAlbedo, IoError> {
        let kind = match &self.source {
            MaterialColor::Constant(c) => Loaded::Constant(*c),
            MaterialColor::Texture(t) => {
                let context = format!("the UsdUVTexture inputs:file of material {}", self.material);
                if !t.file.is_file() {
                    return Err(IoError::input(
                        &t.file,
                        format!("no such texture file ({context})"),
                    ));
                }
                let image = read_texture_image(&t.file, t.color_space).map_err(|e| match e {
                    IoError::Input { path, msg } => IoError::Input {
                        path,
                        msg: format!("{msg} ({context})"),
                    },
                    IoError::Data { path, msg } => IoError::Data {
                        path,
                        msg: format!("{msg} ({context})"),
                    },
                    other => other,
                })?;
                Loaded::Texture {
                    image,
                    texture: Box::new(t.clone()),
                }
            }
        };
        Ok(LoadedAlbedo { kind })
    }

    /// One line for the bake plan: `material /World/Looks/Red: UsdPreviewSurface diffuseColor
    /// texture /abs/checker.png (st)` or `... diffuseColor (0.8, 0.1, 0.1)`.
    pub fn describe(&self) -> String {
        let what = match &self.source {
            // Shortest f32 forms: color3f values widened print as authored.
            MaterialColor::Constant(c) => {
                let c = c.map(|x| x as f32);
                format!("({}, {}, {})", c[0], c[1], c[2])
            }
            MaterialColor::Texture(t) => {
                let mut s = format!("texture {}", t.file.display());
                if t.output != "rgb" {
                    s += &format!(" output {}", t.output);
                }
                s += &format!(" ({})", t.uv_name);
                if t.scale != [1.0; 4] {
                    s += &format!(" scale {:?}", t.scale);
                }
                if t.bias != [0.0; 4] {
                    s += &format!(" bias {:?}", t.bias);
                }
                s
            }
        };
        format!(
            "material {}: UsdPreviewSurface diffuseColor {what}",
            self.material
        )
    }
}

/// A [`MaterialAlbedo`] ready to sample (module docs: "Sampling").
#[derive(Debug, Clone)]
pub struct LoadedAlbedo {
    kind: Loaded,
}

#[derive(Debug, Clone)]
enum Loaded {
    Constant([f64; 3]),
    // Boxed: one per prim, and the constant variant is small.
    Texture {
        image: TextureImage,
        texture: Box<MaterialTexture>,
    },
}

impl LoadedAlbedo {
    /// True for a texture (per-point values), false for a constant.
    pub fn is_texture(&self) -> bool {
        matches!(self.kind, Loaded::Texture { .. })
    }

    /// The constant, for a constant `diffuseColor`.
    pub fn constant(&self) -> Option<[f64; 3]> {
        match self.kind {
            Loaded::Constant(c) => Some(c),
            Loaded::Texture { .. } => None,
        }
    }

    /// The albedo at barycentric coordinates `bary` of `mesh`'s triangle `triangle` (the mesh the
    /// material was read with), clamped to `[0, 1]`.
    pub fn at(&self, mesh: &SourceMesh, triangle: usize, bary: [f64; 3]) -> [f64; 3] {
        match &self.kind {
            Loaded::Constant(c) => *c,
            Loaded::Texture { image, texture } => {
                let uv = corner_uvs(mesh, &texture.uv, triangle);
                let mut p = [0.0; 2];
                for (w, c) in bary.iter().zip(uv) {
                    p[0] += w * f64::from(c[0]);
                    p[1] += w * f64::from(c[1]);
                }
                clamp01(sample(image, texture, p)).0
            }
        }
    }

    /// One albedo per point of `mesh` ([`Self::per_vertex_counted`] without the count).
    pub fn per_vertex(&self, mesh: &SourceMesh) -> Vec<[f64; 3]> {
        self.per_vertex_counted(mesh).0
    }

    /// One albedo per point of `mesh`, and how many channels were clamped to `[0, 1]`. Vertex
    /// UVs: the sample at the point's UV. Corner (faceVarying) UVs: the mean of the samples at
    /// the point's distinct face-vertices among the triangles' corners, because the bake takes
    /// one albedo per bake point and splitting points at UV seams would change the vertex count
    /// (and the layout of the output primvars); inside a UV island every corner of a point has
    /// the same UV, so the mean is the sample. A point no triangle uses takes the texture's
    /// `fallback` through the output selection. A constant gives the constant everywhere.
    pub fn per_vertex_counted(&self, mesh: &SourceMesh) -> (Vec<[f64; 3]>, usize) {
        let n = mesh.positions.len();
        let (image, texture) = match &self.kind {
            Loaded::Constant(c) => return (vec![*c; n], 0),
            Loaded::Texture { image, texture } => (image, texture),
        };
        let mut clamped = 0;
        let mut clamp = |v: [f64; 3]| {
            let (c, k) = clamp01(v);
            clamped += k;
            c
        };
        let out = match &texture.uv {
            MeshUv::Vertex(uv) => uv
                .iter()
                .map(|u| clamp(sample(image, texture, u.map(f64::from))))
                .collect(),
            MeshUv::Corner(uv) => {
                let mut sum = vec![[0.0; 3]; n];
                let mut count = vec![0u32; n];
                let mut seen = vec![false; uv.len()];
                for (tri, corners) in mesh.triangles.iter().zip(&mesh.triangle_corners) {
                    for (&v, &k) in tri.iter().zip(corners) {
                        if std::mem::replace(&mut seen[k as usize], true) {
                            continue;
                        }
                        let s = sample(image, texture, uv[k as usize].map(f64::from));
                        for j in 0..3 {
                            sum[v as usize][j] += s[j];
                        }
                        count[v as usize] += 1;
                    }
                }
                let fallback = select(texture, texture.fallback);
                sum.iter()
                    .zip(&count)
                    .map(|(s, &c)| {
                        clamp(if c == 0 {
                            fallback
                        } else {
                            s.map(|x| x / f64::from(c))
                        })
                    })
                    .collect()
            }
            // The reader never builds a texture albedo without UVs.
            MeshUv::None => vec![clamp(select(texture, texture.fallback)); n],
        };
        (out, clamped)
    }
}

/// The UVs of triangle `t`'s corners in the UV set `uv` of `mesh`.
fn corner_uvs(mesh: &SourceMesh, uv: &MeshUv, t: usize) -> [[f32; 2]; 3] {
    match uv {
        MeshUv::Vertex(v) => mesh.triangles[t].map(|i| v[i as usize]),
        MeshUv::Corner(c) => mesh.triangle_corners[t].map(|k| c[k as usize]),
        MeshUv::None => [[0.0; 2]; 3],
    }
}

/// `UsdUVTexture` at `uv`: bilinear sample, `value * scale + bias`, the connected output.
fn sample(image: &TextureImage, t: &MaterialTexture, uv: [f64; 2]) -> [f64; 3] {
    let s = image.sample_bilinear_st(uv, t.wrap[0], t.wrap[1]);
    select(t, std::array::from_fn(|c| s[c] * t.scale[c] + t.bias[c]))
}

/// The connected output of an RGBA value: `rgb`, or one channel as grey.
fn select(t: &MaterialTexture, v: [f64; 4]) -> [f64; 3] {
    match t.output.as_str() {
        "r" => [v[0]; 3],
        "g" => [v[1]; 3],
        "b" => [v[2]; 3],
        _ => [v[0], v[1], v[2]],
    }
}

/// Clamped to `[0, 1]` (non-finite to 0), with the number of channels changed.
fn clamp01(v: [f64; 3]) -> ([f64; 3], usize) {
    let mut k = 0;
    let c = v.map(|x| {
        let y = if x.is_finite() {
            x.clamp(0.0, 1.0)
        } else {
            0.0
        };
        k += (y != x) as usize;
        y
    });
    (c, k)
}

// ---- Reading ----

/// What the end of a connection chain is.
pub(super) enum Source {
    /// An attribute without connections (its path) and its value, if any.
    Value(sdf::Path, Option<sdf::Value>),
    /// Output `name` of the shader prim at the path.
    Output(sdf::Path, String),
}

/// Reads the material albedo of mesh `prim` (module docs). `read_uv(name)` reads the mesh's UV
/// primvar `name` as the mesh's own UV set is read. `root_dir` anchors texture paths whose layer
/// is unknown. Problems with the network are warnings (and `None`); openusd failures are
/// [`Fault`]s.
pub(super) fn read_material(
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
                            super::attr::value_kind(&v)
                        )));
                        return Ok(None);
                    }
                },
            };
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
    let tname = tex.as_str();
    let id = shader_id(stage, tex)?;
    if id.as_deref() != Some("UsdUVTexture") {
        return Ok(Err(format!(
            "diffuseColor connects to {tname} (info:id {}), not a UsdUVTexture",
            id.as_deref().unwrap_or("unauthored")
        )));
    }
    let output = output.strip_prefix("outputs:").unwrap_or(output);
    if !matches!(output, "rgb" | "r" | "g" | "b") {
        return Ok(Err(format!(
            "diffuseColor connects to {tname}.outputs:{output}, not rgb, r, g or b"
        )));
    }
    // inputs:file
    let (file_attr, file) = match follow(stage, tex, "inputs:file")? {
        Ok(Source::Value(at, Some(sdf::Value::AssetPath(a)))) if !a.is_empty() => (at, a),
        Ok(Source::Value(..)) => return Ok(Err(format!("{tname}: no inputs:file asset"))),
        Ok(Source::Output(..)) => {
            return Ok(Err(format!(
                "{tname}: inputs:file is connected to a shader output"
            )))
        }
        Err(why) => return Ok(Err(why)),
    };
    let file = resolve_asset(stage, file_attr, &file, root_dir)?;
    // inputs:st -> UsdPrimvarReader_float2 -> inputs:varname
    let reader = match follow(stage, tex, "inputs:st")? {
        Ok(Source::Output(r, _)) => r,
        Ok(Source::Value(..)) => {
            return Ok(Err(format!(
                "{tname}: inputs:st is not connected to a primvar reader"
            )))
        }
        Err(why) => return Ok(Err(why)),
    };
    let rid = shader_id(stage, &reader)?;
    if rid.as_deref() != Some("UsdPrimvarReader_float2") {
        return Ok(Err(format!(
            "{tname}: inputs:st connects to {} (info:id {}), not a UsdPrimvarReader_float2",
            reader.as_str(),
            rid.as_deref().unwrap_or("unauthored")
        )));
    }
    let varname = match follow(stage, &reader, "inputs:varname")? {
        Ok(Source::Value(_, Some(v))) => v
            .clone()
            .try_as_token()
            .map(|t| t.as_str().to_string())
            .or_else(|| v.try_as_string()),
        Ok(_) => None,
        Err(why) => return Ok(Err(why)),
    };
    let Some(varname) = varname.filter(|s| !s.is_empty()) else {
        return Ok(Err(format!(
            "{}: no inputs:varname string or token",
            reader.as_str()
        )));
    };
    let uv_name = varname
        .strip_prefix("primvars:")
        .unwrap_or(&varname)
        .to_string();
    let uv = read_uv(&uv_name)?;
    if uv == MeshUv::None {
        return Ok(Err(format!(
            "the texture's UV primvar primvars:{uv_name} is not read on the mesh"
        )));
    }
    // Wrap, colour space, scale, bias, fallback.
    let token = |name: &str| -> Result<Option<String>, Fault> {
        Ok(match follow(stage, tex, name)? {
            Ok(Source::Value(_, Some(v))) => v
                .clone()
                .try_as_token()
                .map(|t| t.as_str().to_string())
                .or_else(|| v.try_as_string()),
            _ => None,
        })
    };
    let mut wrap = [Wrap::Repeat; 2];
    for (w, name) in wrap.iter_mut().zip(["inputs:wrapS", "inputs:wrapT"]) {
        if let Some(t) = token(name)? {
            match Wrap::from_token(&t) {
                Some(x) => *w = x,
                None => warnings.push(format!(
                    "{tname}: {name} = \"{t}\" is not repeat, clamp, black, mirror or \
                     useMetadata: repeat used"
                )),
            }
        }
    }
    let mut color_space = ColorSpace::Auto;
    if let Some(t) = token("inputs:sourceColorSpace")? {
        match ColorSpace::from_token(&t) {
            Some(c) => color_space = c,
            None => warnings.push(format!(
                "{tname}: inputs:sourceColorSpace = \"{t}\" is not auto, raw or sRGB: auto used"
            )),
        }
    }
    let float4 = |name: &str, fallback: [f64; 4]| -> Result<Result<[f64; 4], String>, Fault> {
        Ok(match follow(stage, tex, name)? {
            Ok(Source::Value(_, None)) | Ok(Source::Output(..)) => Ok(fallback),
            Ok(Source::Value(at, Some(v))) => match vec4(&v) {
                Some(x) if x.iter().all(|c| c.is_finite()) => Ok(x),
                _ => Err(format!(
                    "{}: expected a finite float4, found {}",
                    at.as_str(),
                    super::attr::value_kind(&v)
                )),
            },
            Err(why) => Err(why),
        })
    };
    let scale = match float4("inputs:scale", [1.0; 4])? {
        Ok(x) => x,
        Err(why) => return Ok(Err(why)),
    };
    let bias = match float4("inputs:bias", [0.0; 4])? {
        Ok(x) => x,
        Err(why) => return Ok(Err(why)),
    };
    let fallback = match float4("inputs:fallback", [0.0, 0.0, 0.0, 1.0])? {
        Ok(x) => x,
        Err(why) => return Ok(Err(why)),
    };
    Ok(Ok(MaterialTexture {
        file,
        uv_name,
        uv,
        wrap,
        color_space,
        scale,
        bias,
        fallback,
        output: output.to_string(),
    }))
}

/// The file an asset value of the attribute at `attr` names (module docs: "Texture files"):
/// openusd's resolution when it found the file, else the authored path anchored to the folder
/// of the layer with the strongest opinion (`root_dir` when unknown).
pub(super) fn resolve_asset(
    stage: &usd::Stage,
    attr: sdf::Path,
    asset: &sdf::AssetPath,
    root_dir: &Path,
) -> Result<PathBuf, Fault> {
    Ok(match asset.resolved_path() {
        Some(r) => PathBuf::from(r),
        None => {
            let layer = stage
                .attribute(attr)
                .property_stack()
                .map_err(input)?
                .first()
                .map(|(id, _)| PathBuf::from(id));
            let dir = layer
                .as_deref()
                .and_then(Path::parent)
                .unwrap_or(root_dir)
                .to_path_buf();
            dir.join(asset.asset_path())
        }
    })
}

/// The material bound to `prim` (module docs: "Binding"), if any.
fn bound_material(stage: &usd::Stage, prim: &usd::Prim) -> Result<Option<sdf::Path>, Fault> {
    for rel in ["material:binding", "material:binding:preview"] {
        if let Some(t) = bound_by(stage, prim, rel)? {
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// The first target of relationship `rel` on `prim` or its nearest ancestor authoring one
/// (binding inheritance), as a prim path.
pub(super) fn bound_by(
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

pub(super) fn type_name(prim: &usd::Prim) -> Result<Option<String>, Fault> {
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
pub(super) fn shader_id(stage: &usd::Stage, path: &sdf::Path) -> Result<Option<String>, Fault> {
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
pub(super) fn follow(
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::usd::{read_scene, Scene};

    /// A stage: `/World` (authoring `parent`), the unit quad `/World/Quad` (points 0..3 at
    /// (0,0) (1,0) (1,1) (0,1), one face, authoring `mesh`), and the Material
    /// `/World/Looks/Mat` whose `outputs:surface` connects to the shader `/World/Looks/Mat/PBR`
    /// (`pbr`: its info:id and inputs), with `more` as further children of the Material.
    pub(crate) fn stage(parent: &str, mesh: &str, pbr: &str, more: &str) -> String {
        format!(
            r#"#usda 1.0
def Xform "World"
{{
{parent}
    def Mesh "Quad"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
{mesh}
    }}
    def Scope "Looks"
    {{
        def Material "Mat"
        {{
            token outputs:surface.connect = </World/Looks/Mat/PBR.outputs:surface>
            def Shader "PBR"
            {{
{pbr}
                token outputs:surface
            }}
{more}
        }}
    }}
}}
"#
        )
    }

    pub(crate) const BIND: &str = "        rel material:binding = </World/Looks/Mat>";
    pub(crate) const PREVIEW: &str =
        "                uniform token info:id = \"UsdPreviewSurface\"";

    pub(crate) fn read_in(dir: &Path, text: &str) -> Scene {
        let p = dir.join("a.usda");
        std::fs::write(&p, text).unwrap();
        read_scene(&p, None).unwrap()
    }

    /// The checker's two colours (8-bit sRGB-encoded), A at the top-left and bottom-right
    /// texels, B at the others.
    const A: [u8; 3] = [200, 100, 50];
    const B: [u8; 3] = [20, 150, 250];

    /// Writes the 2x2 checker as an 8-bit RGB PNG (no gAMA chunk: `auto` is sRGB).
    fn write_checker(path: &Path) {
        let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut enc = png::Encoder::new(f, 2, 2);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let data: Vec<u8> = [A, B, B, A].concat();
        enc.write_header().unwrap().write_image_data(&data).unwrap();
    }

    /// The oracle of an 8-bit channel: IEC 61966-2-1 decoding (or none), rounded to f32 as the
    /// texture is stored (the comparisons allow 1e-6: the decoder may round one ulp apart).
    fn linear(c: [u8; 3], srgb: bool) -> [f64; 3] {
        c.map(|v| {
            let x = f64::from(v) / 255.0;
            let y = if !srgb {
                x
            } else if x <= 0.04045 {
                x / 12.92
            } else {
                ((x + 0.055) / 1.055).powf(2.4)
            };
            f64::from(y as f32)
        })
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    /// A texture network: UsdUVTexture `Tex` reading `./checker.png` with `tex` inputs, its st
    /// from a primvar reader whose varname connects to the Material's interface input
    /// `inputs:frame:stPrimvarName = "uv0"` (the usual Pixar layout).
    fn texture_stage(tex: &str, output: &str, mesh_uv: &str) -> String {
        let pbr = format!(
            "{PREVIEW}\n                color3f inputs:diffuseColor.connect = \
             </World/Looks/Mat/Tex.outputs:{output}>"
        );
        let more = format!(
            r#"            string inputs:frame:stPrimvarName = "uv0"
            def Shader "Tex"
            {{
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./checker.png@
                float2 inputs:st.connect = </World/Looks/Mat/Reader.outputs:result>
{tex}
                float3 outputs:rgb
                float outputs:r
                float outputs:g
            }}
            def Shader "Reader"
            {{
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname.connect = </World/Looks/Mat.inputs:frame:stPrimvarName>
                float2 outputs:result
            }}"#
        );
        stage("", &format!("{BIND}\n{mesh_uv}"), &pbr, &more)
    }

    const VERTEX_UV: &str =
        "        texCoord2f[] primvars:uv0 = [(0, 0), (1, 0), (1, 1), (0, 1)] (\n            \
                             interpolation = \"vertex\"\n        )";
    const CLAMP: &str = "                token inputs:wrapS = \"clamp\"\n                \
                         token inputs:wrapT = \"clamp\"";

    #[test]
    fn checker_texture_per_vertex_and_at_texel_centres_in_each_colour_space() {
        let d = tempfile::tempdir().unwrap();
        write_checker(&d.path().join("checker.png"));
        for (cs, srgb) in [("", true), ("auto", true), ("sRGB", true), ("raw", false)] {
            let tex = if cs.is_empty() {
                CLAMP.to_string()
            } else {
                format!("{CLAMP}\n                token inputs:sourceColorSpace = \"{cs}\"")
            };
            let s = read_in(d.path(), &texture_stage(&tex, "rgb", VERTEX_UV));
            assert!(s.warnings.is_empty(), "{cs}: {:?}", s.warnings);
            let m = &s.meshes[0];
            // The bake's UV set (st) is not authored; the material's (uv0) is read apart.
            assert_eq!(m.uv, MeshUv::None);
            let mat = m.material.as_ref().expect("material");
            assert_eq!(mat.material, "/World/Looks/Mat");
            let MaterialColor::Texture(t) = &mat.source else {
                panic!("{:?}", mat.source)
            };
            assert_eq!(
                (t.file.as_path(), t.uv_name.as_str(), t.output.as_str()),
                (d.path().join("checker.png").as_path(), "uv0", "rgb")
            );
            assert_eq!(t.wrap, [Wrap::Clamp; 2]);
            assert_eq!(
                (t.scale, t.bias, t.fallback),
                ([1.0; 4], [0.0; 4], [0.0, 0.0, 0.0, 1.0])
            );
            let (a, b) = (linear(A, srgb), linear(B, srgb));
            let loaded = mat.load().unwrap();
            // Clamp: each corner of the unit square reads its corner texel alone. Bottom-left
            // (0,0) and top-right are B, the others A.
            let (pv, clamped) = loaded.per_vertex_counted(m);
            assert_eq!(clamped, 0);
            for (v, want) in pv.iter().zip([b, a, b, a]) {
                assert!(close(*v, want), "{cs}: {pv:?}");
            }
            // Texel centres (the middle of each quarter) read that texel exactly. Triangles
            // [0 1 2] and [0 2 3] (a fan); barycentrics of (0.25, 0.25), (0.75, 0.25),
            // (0.75, 0.75) in the first, (0.25, 0.75) in the second.
            assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
            for (tri, bary, want) in [
                (0, [0.75, 0.0, 0.25], b),
                (0, [0.25, 0.5, 0.25], a),
                (0, [0.25, 0.0, 0.75], b),
                (1, [0.25, 0.25, 0.5], a),
            ] {
                let got = loaded.at(m, tri, bary);
                assert!(close(got, want), "{cs} {bary:?}: {got:?} vs {want:?}");
            }
            // The merge takes the per-vertex samples (RGB) and says where they come from.
            let (mesh, _, sources) =
                crate::asset::merge_with(&s, [0.5; 3], crate::asset::AlbedoChoice::Asset).unwrap();
            assert_eq!(
                mesh.albedo(),
                &prt_core::bake::Albedo::PerVertex(pv.clone())
            );
            assert!(!mesh.albedo().is_grey());
            assert_eq!(
                sources,
                [format!(
                    "material /World/Looks/Mat: UsdPreviewSurface diffuseColor texture {} (uv0)",
                    d.path().join("checker.png").display()
                )]
            );
        }
    }

    #[test]
    fn repeat_scale_bias_grey_output_and_clamping() {
        let d = tempfile::tempdir().unwrap();
        write_checker(&d.path().join("checker.png"));
        let (a, b) = (linear(A, true), linear(B, true));
        // Unauthored wrap (useMetadata = repeat): the corner (0, 0) is the mean of the four
        // texels around it, two A and two B.
        let s = read_in(d.path(), &texture_stage("", "rgb", VERTEX_UV));
        let m = &s.meshes[0];
        let pv = m.material.as_ref().unwrap().load().unwrap().per_vertex(m);
        let mean: [f64; 3] = std::array::from_fn(|j| (a[j] + b[j]) / 2.0);
        assert!(pv.iter().all(|v| close(*v, mean)), "{pv:?} vs {mean:?}");
        // value * scale + bias per channel.
        let tex = format!(
            "{CLAMP}\n                float4 inputs:scale = (0.5, 0.25, 2, 1)\n                \
             float4 inputs:bias = (0.125, 0.25, -0.5, 0)"
        );
        let s = read_in(d.path(), &texture_stage(&tex, "rgb", VERTEX_UV));
        let m = &s.meshes[0];
        let loaded = m.material.as_ref().unwrap().load().unwrap();
        let want = |c: [f64; 3]| {
            [
                c[0] * 0.5 + 0.125,
                c[1] * 0.25 + 0.25,
                (c[2] * 2.0 - 0.5).clamp(0.0, 1.0),
            ]
        };
        let (pv, clamped) = loaded.per_vertex_counted(m);
        for (v, w) in pv.iter().zip([want(b), want(a), want(b), want(a)]) {
            assert!(close(*v, w), "{pv:?}");
        }
        // B's blue 250 -> 0.956 * 2 - 0.5 > 1 at vertices 0 and 2; A's blue 50 -> 0.032 * 2 - 0.5
        // < 0 at 1 and 3: all four clamped.
        assert_eq!(clamped, 4);
        let (_, _, sources) =
            crate::asset::merge_with(&s, [0.5; 3], crate::asset::AlbedoChoice::Asset).unwrap();
        assert!(
            sources[0].ends_with(
                "scale [0.5, 0.25, 2.0, 1.0] bias [0.125, 0.25, -0.5, 0.0], 4 channels clamped to [0, 1]"
            ),
            "{sources:?}"
        );
        // Output g: the green channel as grey.
        let s = read_in(d.path(), &texture_stage(CLAMP, "g", VERTEX_UV));
        let m = &s.meshes[0];
        let pv = m.material.as_ref().unwrap().load().unwrap().per_vertex(m);
        for (v, w) in pv.iter().zip([b[1], a[1], b[1], a[1]]) {
            assert!(close(*v, [w; 3]), "{pv:?}");
        }
        // Every sample grey: the merged albedo is grey (the bake traces one channel).
        let (mesh, _, sources) =
            crate::asset::merge_with(&s, [0.5; 3], crate::asset::AlbedoChoice::Asset).unwrap();
        assert!(mesh.albedo().is_grey(), "{:?}", mesh.albedo());
        assert!(
            sources[0].ends_with("checker.png output g (uv0)"),
            "{sources:?}"
        );
    }

    #[test]
    fn face_varying_uvs_average_a_points_corners() {
        // Two triangles sharing points 0 and 2. Point 0 has UV (0.25, 0.25) (texel B) in the
        // first and (0.75, 0.25) (texel A) in the second: its albedo is the mean.
        let d = tempfile::tempdir().unwrap();
        write_checker(&d.path().join("checker.png"));
        let text = texture_stage(
            CLAMP,
            "rgb",
            "        texCoord2f[] primvars:uv0 = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), \
             (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)] (\n            \
             interpolation = \"faceVarying\"\n        )",
        )
        .replace(
            "int[] faceVertexCounts = [4]",
            "int[] faceVertexCounts = [3, 3]",
        )
        .replace(
            "int[] faceVertexIndices = [0, 1, 2, 3]",
            "int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]",
        );
        let s = read_in(d.path(), &text);
        let m = &s.meshes[0];
        let loaded = m.material.as_ref().unwrap().load().unwrap();
        let (a, b) = (linear(A, true), linear(B, true));
        let pv = loaded.per_vertex(m);
        let mean: [f64; 3] = std::array::from_fn(|j| (a[j] + b[j]) / 2.0);
        // Point 2 has (0.75, 0.75) (texel B) at both its corners; point 3 (0.25, 0.75) is A.
        for (v, w) in pv.iter().zip([mean, a, b, a]) {
            assert!(close(*v, w), "{pv:?}");
        }
        // at() uses the triangle's own corners: point 0 of triangle 1 is A.
        assert!(close(loaded.at(m, 1, [1.0, 0.0, 0.0]), a));
    }

    #[test]
    fn missing_texture_names_the_file_and_the_material() {
        let d = tempfile::tempdir().unwrap();
        let s = read_in(d.path(), &texture_stage(CLAMP, "rgb", VERTEX_UV));
        let mat = s.meshes[0].material.as_ref().unwrap();
        let MaterialColor::Texture(t) = &mat.source else {
            panic!()
        };
        // openusd did not find it: anchored to the layer's folder by hand.
        assert_eq!(t.file, d.path().join("./checker.png"));
        let e = mat.load().unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, IoError::Input { .. })
                && msg.contains("checker.png")
                && msg.contains("no such texture file")
                && msg.contains("material /World/Looks/Mat"),
            "{msg}"
        );
    }

    #[test]
    fn texture_authored_in_a_sublayer_is_anchored_to_that_layer() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("sub")).unwrap();
        write_checker(&d.path().join("sub/checker.png"));
        std::fs::write(
            d.path().join("sub/looks.usda"),
            "#usda 1.0\nover \"World\"\n{\n    over \"Looks\"\n    {\n        over \"Mat\"\n        \
             {\n            over \"Tex\"\n            {\n                \
             asset inputs:file = @./checker.png@\n            }\n        }\n    }\n}\n",
        )
        .unwrap();
        let text = texture_stage(CLAMP, "rgb", VERTEX_UV)
            .replace("                asset inputs:file = @./checker.png@\n", "")
            .replace(
                "#usda 1.0\n",
                "#usda 1.0\n(\n    subLayers = [@sub/looks.usda@]\n)\n",
            );
        let s = read_in(d.path(), &text);
        let MaterialColor::Texture(t) = &s.meshes[0].material.as_ref().unwrap().source else {
            panic!("{:?}", s.meshes[0].material)
        };
        assert_eq!(t.file, d.path().join("sub/checker.png"));
    }

    #[test]
    fn unmodelled_networks_warn_and_give_no_material_albedo() {
        let d = tempfile::tempdir().unwrap();
        let cases = [
            // Another surface shader.
            (
                stage(
                    "",
                    BIND,
                    "                uniform token info:id = \"ND_standard_surface_surfaceshader\"",
                    "",
                ),
                "info:id ND_standard_surface_surfaceshader), not a UsdPreviewSurface",
            ),
            // The binding targets a Shader.
            (
                stage(
                    "",
                    "        rel material:binding = </World/Looks/Mat/PBR>",
                    PREVIEW,
                    "",
                ),
                "the binding targets a Shader prim, not a Material",
            ),
            // The material's UV primvar is not on the mesh.
            (
                texture_stage(CLAMP, "rgb", ""),
                "the texture's UV primvar primvars:uv0 is not read on the mesh",
            ),
            // Alpha is not a colour.
            (
                texture_stage(CLAMP, "a", VERTEX_UV),
                "/World/Looks/Mat/Tex.outputs:a, not rgb, r, g or b",
            ),
        ];
        for (text, why) in cases {
            let s = read_in(d.path(), &text);
            assert!(s.meshes[0].material.is_none(), "{why}");
            assert!(
                s.warnings.len() == 1
                    && s.warnings[0].starts_with("/World/Quad: bound material /World/Looks/Mat")
                    && s.warnings[0].contains(why)
                    && s.warnings[0].ends_with("material albedo not used"),
                "{why}: {:?}",
                s.warnings
            );
        }
    }
}
