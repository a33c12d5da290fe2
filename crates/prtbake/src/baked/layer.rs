//! A baked USD layer into the preview's layout (module docs of [`super`]): every mesh of the
//! stage in order, each prim's transfer from its texture or its primvars
//! ([`super::TransferSource`]), grey widened to RGB when another prim is RGB.

use super::{corner_normals, up_of, BakedInput, TransferSource};
use crate::error::CliError;
use prt_core::preview::{Baked, TexelTransfer};
use prt_core::transfer::{Layout, Transfer};
use prt_io::asset_texels::{transfer_channel, ERROR_CHANNEL};
use prt_io::usd::primvars::{Interpolation, BINDING_PURPOSE};
use prt_io::usd::prt_read::{self, BakedStage};
use prt_io::usd::prt_texture::BakedTexture;
use prt_io::usd::transfer_primvars::TransferPrimvars;
use prt_io::usd::SourceMesh;
use std::path::Path;

/// Reads a baked USD layer, taking each prim's diffuse transfer from `source`.
pub(super) fn read_usd(path: &Path, source: TransferSource) -> Result<BakedInput, CliError> {
    let st = prt_read::read_baked_usd(path)?;
    let (positions, triangles, normals) = corner_normals(path, &st.scene)?;
    let mut e = Elements::new(path, &st, source);
    for (mi, (m, pv)) in st.scene.meshes.iter().zip(&st.primvars).enumerate() {
        let pv = pv.as_ref().map(|p| &p.primvars);
        e.source(m, pv, e.use_texture(mi))?;
        e.add(m, pv);
    }
    if e.corner_elem.len() != triangles.len() {
        return Err(CliError::Internal(format!(
            "{}: corner map of {} triangles for {}",
            path.display(),
            e.corner_elem.len(),
            triangles.len()
        )));
    }
    let mut kinds: Vec<&str> = st
        .primvars
        .iter()
        .flatten()
        .map(|p| p.kind.as_str())
        .collect();
    kinds.dedup();
    Ok(BakedInput {
        path: path.to_path_buf(),
        kind: kinds.join("+"),
        up: up_of(&st.scene),
        baked: Baked {
            positions,
            triangles,
            corner_normals: normals,
            corner_elem: e.corner_elem,
            transfer: e.transfer,
            matrix: e.matrix,
            error: e.any_error.then_some(e.error),
            textures: e.textures,
            triangle_texture: e.triangle_texture,
        },
        notes: e.notes,
    })
}

/// The preview's per-element data, gathered mesh by mesh.
struct Elements<'a> {
    path: &'a Path,
    stage: &'a BakedStage,
    source: TransferSource,
    /// Channels of the drawn transfer: 3 when any prim is RGB.
    channels: usize,
    transfer: Transfer<f32>,
    /// When any prim has glossy matrices (3 channels when any has 3).
    matrix: Option<Transfer<f32>>,
    error: Vec<f32>,
    any_error: bool,
    corner_elem: Vec<[u32; 3]>,
    textures: Vec<TexelTransfer>,
    triangle_texture: Vec<Option<(u32, [[f32; 2]; 3])>>,
    any_texture: bool,
    notes: Vec<String>,
}

impl<'a> Elements<'a> {
    fn new(path: &'a Path, stage: &'a BakedStage, source: TransferSource) -> Self {
        let bands = stage.bands();
        let baked = || stage.primvars.iter().flatten().map(|p| &p.primvars);
        let channels = baked().map(TransferPrimvars::channels).max().unwrap_or(1);
        let gch = baked()
            .filter_map(|p| p.matrix.as_ref().map(Transfer::channels))
            .max();
        let mut notes = Vec::new();
        if !stage.composed {
            if let Some(s) = &stage.sublayer {
                notes.push(format!(
                    "geometry read from the sublayer {} (openusd did not compose it)",
                    s.display()
                ));
            }
        }
        if source != TransferSource::Primvars {
            notes.extend(stage.texture_notes.iter().cloned());
        }
        let mut e = Elements {
            path,
            stage,
            source,
            channels,
            transfer: Transfer::with_capacity(Layout::vectors(bands, channels), 0),
            matrix: gch.map(|g| Transfer::with_capacity(Layout::matrices(bands, g), 0)),
            error: Vec::new(),
            any_error: baked().any(|p| p.error.is_some()),
            corner_elem: Vec::new(),
            textures: Vec::new(),
            triangle_texture: Vec::new(),
            any_texture: false,
            notes,
        };
        e.any_texture = (0..stage.scene.meshes.len()).any(|k| e.use_texture(k).is_some());
        e
    }

    /// The texture mesh `k` shades from, if any.
    fn use_texture(&self, k: usize) -> Option<&'a BakedTexture> {
        match self.source {
            TransferSource::Primvars => None,
            _ => self.stage.primvars[k]
                .as_ref()
                .and(self.stage.textures[k].as_ref()),
        }
    }

    /// Where mesh `m`'s diffuse transfer comes from: its texture `t` (loaded), its primvars
    /// `pv`, or nothing; a note for each, an error when `--transfer-source texture` finds no
    /// texture.
    fn source(
        &mut self,
        m: &SourceMesh,
        pv: Option<&TransferPrimvars>,
        t: Option<&BakedTexture>,
    ) -> Result<(), CliError> {
        let none = |n: usize| std::iter::repeat_n(None, n);
        match (pv, t) {
            (Some(p), Some(t)) => {
                if t.triangle_uvs.len() != m.triangles.len() {
                    return Err(CliError::Internal(format!(
                        "{}: {} triangle UVs for {} triangles",
                        m.path,
                        t.triangle_uvs.len(),
                        m.triangles.len()
                    )));
                }
                let k = self.textures.len() as u32;
                self.textures
                    .push(load_texture(&m.path, t, p, self.channels)?);
                self.triangle_texture
                    .extend(t.triangle_uvs.iter().map(|uv| Some((k, *uv))));
                self.notes.push(format!(
                    "{}: diffuse transfer per texel from {} ({}x{}, primvars:{}, bilinear)",
                    m.path,
                    t.full.display(),
                    t.width,
                    t.height,
                    t.uv_primvar
                ));
            }
            (Some(p), None) => {
                if self.source == TransferSource::Texture {
                    return Err(CliError::data(
                        self.path,
                        format!(
                            "{}: --transfer-source texture, but the prim has no per-texel transfer bound (material:binding:{BINDING_PURPOSE}){}",
                            m.path,
                            self.stage
                                .texture_notes
                                .iter()
                                .find(|n| n.starts_with(&format!("{}:", m.path)))
                                .map(|n| format!(": {n}"))
                                .unwrap_or_default()
                        ),
                    ));
                }
                if self.any_texture {
                    self.triangle_texture.extend(none(m.triangles.len()));
                }
                self.notes.push(format!(
                    "{}: diffuse transfer per {} from primvars:prt:transfer",
                    m.path,
                    match p.interpolation {
                        Interpolation::Vertex => "vertex",
                        Interpolation::FaceVarying => "face-vertex",
                    }
                ));
            }
            (None, _) => {
                if self.any_texture {
                    self.triangle_texture.extend(none(m.triangles.len()));
                }
            }
        }
        Ok(())
    }

    /// Mesh `m`'s elements: their corners, transfer (zero without primvars `pv`), matrices
    /// and error, widened to the drawn channels.
    fn add(&mut self, m: &SourceMesh, pv: Option<&TransferPrimvars>) {
        let e0 = self.transfer.points() as u32;
        let (interp, n) = match pv {
            Some(p) => (p.interpolation, p.elements()),
            None => {
                self.notes
                    .push(format!("{}: no primvars:prt:transfer, drawn black", m.path));
                (Interpolation::Vertex, m.positions.len())
            }
        };
        for (t, tri) in m.triangles.iter().enumerate() {
            self.corner_elem.push(match interp {
                Interpolation::Vertex => tri.map(|v| e0 + v),
                Interpolation::FaceVarying => m.triangle_corners[t].map(|c| e0 + c),
            });
        }
        let widened = |all: &Transfer<f32>, own: Option<&Transfer<f32>>| match own {
            Some(t) => t.widened(all.channels()),
            None => Transfer::zeros(all.layout(), n),
        };
        let own = widened(&self.transfer, pv.map(|p| &p.transfer));
        self.transfer.append(&own);
        if let Some(all) = self.matrix.as_mut() {
            let own = widened(all, pv.and_then(|p| p.matrix.as_ref()));
            all.append(&own);
        }
        match pv.and_then(|p| p.error.as_ref()) {
            Some(err) => self.error.extend_from_slice(err),
            None => self.error.extend(std::iter::repeat_n(0.0, n)),
        }
    }
}

/// The per-texel transfer of one prim (module docs of [`super`]): the full EXR's transfer and
/// error planes, checked against the binding's resolution and the prim's band and channel
/// counts, widened to `channels`.
fn load_texture(
    prim: &str,
    t: &BakedTexture,
    pv: &TransferPrimvars,
    channels: usize,
) -> Result<TexelTransfer, CliError> {
    let (bands, own) = (pv.bands(), pv.channels());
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
                    "no channel {name} for {bands} bands of {} transfer ({what})",
                    if own == 1 { "grey" } else { "RGB" }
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
    let nc = bands * bands;
    let planes: Vec<Vec<&[f32]>> = (0..own)
        .map(|c| {
            (0..nc)
                .map(|i| plane(&transfer_channel(i, c, own)))
                .collect()
        })
        .collect::<Result<_, _>>()?;
    let n = ex.width * ex.height;
    let mut transfer = Transfer::with_capacity(Layout::vectors(bands, channels), n);
    for k in 0..n {
        transfer
            .push_point((0..channels).flat_map(|c| planes[c.min(own - 1)].iter().map(|p| p[k])));
    }
    let error = match ex.get(ERROR_CHANNEL) {
        Some(_) => Some(plane(ERROR_CHANNEL)?.to_vec()),
        None => None,
    };
    Ok(TexelTransfer {
        width: t.width,
        height: t.height,
        transfer,
        error,
    })
}
