//! What `prtbake render` draws: the geometry and baked transfer of one `prtbake bake` output,
//! read into the preview's layout ([`prt_core::preview::Baked`]) whatever the input.
//!
//! Inputs:
//! - a USD layer (`.usda`/`.usd`) written by the bake, flattened or override layer, read by
//!   [`prt_io::usd::prt_read::read_baked_usd`] (which reads the sublayer's geometry itself when
//!   openusd does not compose it); every mesh of the stage is drawn, meshes without
//!   `primvars:prt:transfer` in black (zero transfer) with a note;
//! - a bake JSON (`prtbake-transfer-json-1`): the asset is re-read from its recorded path (as
//!   recorded, else relative to the JSON's folder) and merged as the bake merged it, so the
//!   JSON's `corner_points` index the same triangles.
//!
//! Transfer source ([`TransferSource`], `--transfer-source`): a prim of a texture bake is bound
//! to its per-texel transfer (`material:binding:prtbake`, read by
//! [`prt_io::usd::prt_texture`]); `auto` (the default) shades such a prim from its texture (the
//! multi-channel EXR of `inputs:full`: channels `transfer.<i>` or `transfer.<i>.R|G|B` and
//! `error`, looked up bilinearly at the mesh's UVs in the binding's UV set) and every other prim
//! from its primvars; `texture` requires a texture for every baked prim; `primvars` ignores the
//! textures. Which source each prim used is a note. The glossy term is per element whatever the
//! source. Bake JSONs have no textures.
//!
//! Layout: *elements* are what the transfer is stored per (USD vertex or faceVarying elements,
//! JSON bake points); every triangle corner names its element. Transfer is reordered to
//! `[element][channel][coefficient]`, matrices to `[element][channel][row][column]` (row = exit
//! coefficient, column = incident), whatever order the file used.

use crate::error::CliError;
use clap::ValueEnum;
use prt_core::bake::Normals;
use prt_core::preview::{Baked, TexelTransfer, Up};
use prt_io::asset;
use prt_io::usd::primvars::Interpolation;
use prt_io::usd::{self, prt_read, prt_texture as prt_read_texture, Scene};
use std::path::{Path, PathBuf};

/// One baked input, ready to draw: the preview's data and what the CLI tells about it.
#[derive(Debug, Clone)]
pub struct BakedInput {
    pub path: PathBuf,
    /// `unshadowed`, `shadowed`, `interreflected` (or empty when not recorded).
    pub kind: String,
    /// The stage's up axis.
    pub up: Up,
    pub baked: Baked,
    /// Things worth telling the user.
    pub notes: Vec<String>,
}

/// Where each prim's diffuse transfer comes from (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum TransferSource {
    /// The per-texel textures where a prim is bound to them, else the primvars.
    #[default]
    Auto,
    /// The per-texel textures; an error for a baked prim without them.
    Texture,
    /// The primvars (per vertex or face-vertex), ignoring any texture.
    Primvars,
}

impl BakedInput {
    /// Reads a bake output by extension: `.usda`/`.usd`/`.usdc` (USD) or `.json`, taking each
    /// prim's transfer from `source` (module docs).
    pub fn read_with(path: &Path, source: TransferSource) -> Result<BakedInput, CliError> {
        if !path.is_file() {
            return Err(prt_io::IoError::input(path, "no such file").into());
        }
        let ext = prt_io::lowercase_extension(path);
        match ext.as_str() {
            "json" if source == TransferSource::Texture => Err(CliError::data(
                path,
                "--transfer-source texture: a bake JSON has no per-texel transfer (bake to USD with --texture-size)",
            )),
            "json" => read_json(path),
            _ if usd::is_usd_path(path) => read_usd(path, source),
            _ => Err(CliError::Usage(format!(
                "{}: a baked input must be the .usda/.usdc/.usd or .json that `prtbake bake` writes",
                path.display()
            ))),
        }
    }
}

fn up_of(scene: &Scene) -> Up {
    if scene.up_axis.eq_ignore_ascii_case("z") {
        Up::Z
    } else {
        Up::Y
    }
}

/// Positions, triangles and unit corner normals of a merged scene.
type MergedGeometry = (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<[[f32; 3]; 3]>);

/// Unit shading normals per triangle corner of a merged scene, as the bake used them: authored
/// (per corner), else area-weighted vertex normals (the triangle's own normal where a vertex has
/// none).
fn corner_normals(path: &Path, scene: &Scene) -> Result<MergedGeometry, CliError> {
    let (mesh, _) = asset::merge(scene, [0.5; 3]).map_err(|e| CliError::data(path, e))?;
    let pos = mesh.positions().to_vec();
    let tris = mesh.indices().to_vec();
    let normals = match mesh.normals() {
        Normals::PerCorner(c) => c.iter().map(|t| t.map(unit_or_z)).collect(),
        Normals::PerVertex(v) => tris
            .iter()
            .map(|t| t.map(|i| unit_or_z(v[i as usize])))
            .collect(),
        Normals::Computed => {
            let vn = mesh.area_weighted_normals();
            tris.iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| glam::DVec3::from(pos[i as usize].map(f64::from)));
                    let face = (b - a)
                        .cross(c - a)
                        .try_normalize()
                        .unwrap_or(glam::DVec3::Z);
                    t.map(|i| vn[i as usize].unwrap_or(face).as_vec3().to_array())
                })
                .collect()
        }
    };
    Ok((pos, tris, normals))
}

fn unit_or_z(n: [f32; 3]) -> [f32; 3] {
    glam::Vec3::from(n)
        .try_normalize()
        .unwrap_or(glam::Vec3::Z)
        .to_array()
}

/// The per-texel transfer of one prim (module docs): the full EXR's transfer and error planes,
/// checked against the binding's resolution and the prim's band and channel counts, widened to
/// `channels` as `[texel][channel][coefficient]`.
fn load_texture(
    prim: &str,
    t: &prt_read_texture::BakedTexture,
    pv: &prt_read::PrtPrimvars,
    channels: usize,
) -> Result<TexelTransfer, CliError> {
    let nc = pv.bands * pv.bands;
    let what = format!(
        "the per-texel transfer of {prim} (inputs:full of {})",
        t.material
    );
    let ex = prt_io::texture::read_exr_channels(&t.full).map_err(|e| match e {
        prt_io::IoError::Input { path, msg } => prt_io::IoError::Input {
            path,
            msg: format!("{msg} ({what})"),
        },
        other => other,
    })?;
    if (ex.width, ex.height) != (t.width as usize, t.height as usize) {
        return Err(CliError::data(
            &t.full,
            format!(
                "{}x{} texels, but inputs:resolution says {}x{} ({what})",
                ex.width, ex.height, t.width, t.height
            ),
        ));
    }
    let plane = |name: &str| -> Result<&[f32], CliError> {
        let v = ex.get(name).ok_or_else(|| {
            CliError::data(
                &t.full,
                format!(
                    "no channel {name} for {} bands of {} transfer ({what})",
                    pv.bands,
                    if pv.channels == 1 { "grey" } else { "RGB" }
                ),
            )
        })?;
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(CliError::data(
                &t.full,
                format!("channel {name}: texel {k} is not finite ({what})"),
            ));
        }
        Ok(v)
    };
    let planes: Vec<Vec<&[f32]>> = (0..pv.channels)
        .map(|c| {
            (0..nc)
                .map(|i| plane(&prt_io::asset_texels::transfer_channel(i, c, pv.channels)))
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let n = ex.width * ex.height;
    let mut transfer = Vec::with_capacity(n * channels * nc);
    for k in 0..n {
        for c in 0..channels {
            transfer.extend(planes[c.min(pv.channels - 1)].iter().map(|p| p[k]));
        }
    }
    let error = match ex.get(prt_io::asset_texels::ERROR_CHANNEL) {
        Some(_) => Some(plane(prt_io::asset_texels::ERROR_CHANNEL)?.to_vec()),
        None => None,
    };
    Ok(TexelTransfer {
        width: t.width,
        height: t.height,
        transfer,
        error,
    })
}

fn read_usd(path: &Path, source: TransferSource) -> Result<BakedInput, CliError> {
    let st = prt_read::read_baked_usd(path)?;
    let bands = st.bands();
    let nc = bands * bands;
    let (positions, triangles, normals) = corner_normals(path, &st.scene)?;
    let channels = st
        .primvars
        .iter()
        .flatten()
        .map(|p| p.channels)
        .max()
        .unwrap_or(1);
    let use_texture = |k: usize| match source {
        TransferSource::Primvars => None,
        _ => st.primvars[k].as_ref().and(st.textures[k].as_ref()),
    };
    let gch = st
        .primvars
        .iter()
        .flatten()
        .filter_map(|p| p.matrix.as_ref().map(|m| m.0))
        .max();
    let any_error = st.primvars.iter().flatten().any(|p| p.error.is_some());
    let mut notes = Vec::new();
    if !st.composed {
        if let Some(s) = &st.sublayer {
            notes.push(format!(
                "geometry read from the sublayer {} (openusd did not compose it)",
                s.display()
            ));
        }
    }
    let mut kinds: Vec<&str> = st
        .primvars
        .iter()
        .flatten()
        .map(|p| p.kind.as_str())
        .collect();
    kinds.dedup();
    let kind = kinds.join("+");
    let (mut transfer, mut matrix, mut error, mut corner_elem) =
        (Vec::new(), gch.map(|_| Vec::new()), Vec::new(), Vec::new());
    let mut elements = 0usize;
    let (mut textures, mut triangle_texture) = (Vec::new(), Vec::new());
    let any_texture = (0..st.scene.meshes.len()).any(|k| use_texture(k).is_some());
    if source != TransferSource::Primvars {
        for n in &st.texture_notes {
            notes.push(n.clone());
        }
    }
    for (mi, (m, pv)) in st.scene.meshes.iter().zip(&st.primvars).enumerate() {
        let e0 = elements as u32;
        match (pv, use_texture(mi)) {
            (Some(p), Some(t)) => {
                if t.triangle_uvs.len() != m.triangles.len() {
                    return Err(CliError::Internal(format!(
                        "{}: {} triangle UVs for {} triangles",
                        m.path,
                        t.triangle_uvs.len(),
                        m.triangles.len()
                    )));
                }
                let k = textures.len() as u32;
                textures.push(load_texture(&m.path, t, p, channels)?);
                triangle_texture.extend(t.triangle_uvs.iter().map(|uv| Some((k, *uv))));
                notes.push(format!(
                    "{}: diffuse transfer per texel from {} ({}x{}, primvars:{}, bilinear)",
                    m.path,
                    t.full.display(),
                    t.width,
                    t.height,
                    t.uv_primvar
                ));
            }
            (Some(p), None) => {
                if source == TransferSource::Texture {
                    return Err(CliError::data(
                        path,
                        format!(
                            "{}: --transfer-source texture, but the prim has no per-texel transfer bound (material:binding:{}){}",
                            m.path,
                            prt_io::usd::primvars::BINDING_PURPOSE,
                            st.texture_notes
                                .iter()
                                .find(|n| n.starts_with(&format!("{}:", m.path)))
                                .map(|n| format!(": {n}"))
                                .unwrap_or_default()
                        ),
                    ));
                }
                if any_texture {
                    triangle_texture.extend(std::iter::repeat_n(None, m.triangles.len()));
                }
                notes.push(format!(
                    "{}: diffuse transfer per {} from primvars:prt:transfer",
                    m.path,
                    match p.interpolation {
                        Interpolation::Vertex => "vertex",
                        Interpolation::FaceVarying => "face-vertex",
                    }
                ));
            }
            (None, _) => {
                if any_texture {
                    triangle_texture.extend(std::iter::repeat_n(None, m.triangles.len()));
                }
            }
        }
        let (interp, n) = match pv {
            Some(p) => (p.interpolation, p.elements()),
            None => {
                notes.push(format!("{}: no primvars:prt:transfer, drawn black", m.path));
                (Interpolation::Vertex, m.positions.len())
            }
        };
        for (t, tri) in m.triangles.iter().enumerate() {
            corner_elem.push(match interp {
                Interpolation::Vertex => tri.map(|v| e0 + v),
                Interpolation::FaceVarying => m.triangle_corners[t].map(|c| e0 + c),
            });
        }
        elements += n;
        // [element][coefficient][channel] -> [element][channel][coefficient], grey widened to
        // RGB when another prim is RGB.
        for e in 0..n {
            for c in 0..channels {
                for i in 0..nc {
                    transfer.push(match pv {
                        Some(p) => p.transfer[(e * nc + i) * p.channels + c.min(p.channels - 1)],
                        None => 0.0,
                    });
                }
            }
            error.push(
                pv.as_ref()
                    .and_then(|p| p.error.as_ref())
                    .map_or(0.0, |v| v[e]),
            );
        }
        if let (Some(out), Some(gc)) = (matrix.as_mut(), gch) {
            let n2 = nc * nc;
            for e in 0..n {
                for c in 0..gc {
                    match pv.as_ref().and_then(|p| p.matrix.as_ref()) {
                        Some((pc, mv)) => {
                            out.extend((0..n2).map(|k| mv[(e * n2 + k) * pc + c.min(pc - 1)]))
                        }
                        None => out.extend(std::iter::repeat_n(0.0, n2)),
                    }
                }
            }
        }
    }
    if corner_elem.len() != triangles.len() {
        return Err(CliError::Internal(format!(
            "{}: corner map of {} triangles for {}",
            path.display(),
            corner_elem.len(),
            triangles.len()
        )));
    }
    Ok(BakedInput {
        path: path.to_path_buf(),
        kind,
        up: up_of(&st.scene),
        baked: Baked {
            bands,
            positions,
            triangles,
            corner_normals: normals,
            corner_elem,
            elements,
            channels,
            transfer,
            matrix: matrix.zip(gch).map(|(m, g)| (g, m)),
            error: any_error.then_some(error),
            textures,
            triangle_texture,
        },
        notes,
    })
}

fn read_json(path: &Path) -> Result<BakedInput, CliError> {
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
            Some((gc, m))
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
    if triangles.len() != corners.len() {
        return Err(data(format!(
            "the bake has {} triangles (corner_points) but the asset {} has {}: the asset changed since the bake, or it was baked with --prim",
            corners.len(),
            asset.display(),
            triangles.len()
        )));
    }
    Ok(BakedInput {
        path: path.to_path_buf(),
        kind,
        up: up_of(&scene),
        baked: Baked {
            bands,
            positions,
            triangles,
            corner_normals: normals,
            corner_elem: corners,
            elements: points,
            channels,
            transfer,
            matrix,
            error,
            textures: Vec::new(),
            triangle_texture: Vec::new(),
        },
        notes: vec![format!("geometry re-read from {}", asset.display())],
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
