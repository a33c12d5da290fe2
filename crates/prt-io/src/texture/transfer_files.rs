//! The files of a texture bake, per prim: one multi-channel OpenEXR with every coefficient, the
//! error and the coverage mask (channel names of [`crate::asset_texels`]), and the plain RGBA
//! OpenEXRs USD shading reads (`UsdUVTexture` has only r/g/b/a outputs and no layer selector):
//! per colour channel of the transfer, its coefficients in order, 4 per file (3 when the count
//! is a multiple of 3 but not of 4: 9 coefficients in three RGB files, 16 in four RGBA files).
//! The shader input each texture channel feeds is `transfer<i>` (grey transfer) or
//! `transfer<i>_<R|G|B>` (RGB transfer): the `PrtBakeTransfer` contract of
//! [`crate::usd::primvars`].
//!
//! Glossy matrices, when baked, go to `<stem>.<prim>.glossy.exr` (every entry a channel,
//! [`crate::asset_texels::glossy_channel`]), named by the Transfer shader's `inputs:glossy`.
//!
//! Files are named `<stem>.<prim>.<role>.<tag>.exr` beside the layer: `<stem>` the layer's file
//! stem, `<prim>` the prim path without its leading `/` and with `/` as `.` (prim names hold no
//! `.`, so two prims never share a name: `/World/A_B` is `World.A_B`, `/World/A/B` is
//! `World.A.B`), `<role>` `transfer` (the multi-channel file), `glossy` or the shading file's
//! index `0`, `1`, ..., and `<tag>` eight hex digits of the XXH3-64 hash of the file's bytes. A
//! file's name thus changes when its content does: a rebake writes new names beside the previous
//! layer's files instead of over them, and the layer, committed last, switches from one set to
//! the other ([`crate::output::Transaction`]); a file whose bytes did not change keeps its name
//! and is not rewritten. The layer references them by relative asset paths (`./name`), with the
//! transfer shader's Sdr definition ([`stage_shader_definition`]).

use crate::asset_texels::TexelPlanes;
use crate::output::Transaction;
use crate::usd::write::{TextureBinding, TextureFile};
use crate::IoError;
use std::path::Path;

/// Coefficients per shading file for `nc` coefficients (module docs).
pub fn per_file(nc: usize) -> usize {
    if nc % 3 == 0 && nc % 4 != 0 {
        3
    } else {
        4
    }
}

/// The shader input coefficient `i`, colour channel `c` of `channels` feeds.
pub fn shader_input(i: usize, c: usize, channels: usize) -> String {
    if channels == 1 {
        format!("transfer{i}")
    } else {
        format!("transfer{i}_{}", ["R", "G", "B"][c])
    }
}

/// One prim's texture set, as [`stage_prim_textures`] writes it.
pub struct PrimTextures<'a> {
    /// The layer's file stem.
    pub stem: &'a str,
    /// The prim path (`/World/Mesh`).
    pub prim: &'a str,
    /// The UV set the textures are baked in.
    pub uv: &'a str,
    pub width: u32,
    pub height: u32,
    /// `channels` colour channels of `nc` coefficients, then the error and the mask (taken:
    /// they are a texture bake's largest data, handed to the encoder without a copy).
    pub planes: TexelPlanes,
    pub glossy: Option<TexelPlanes>,
    pub channels: usize,
    pub nc: usize,
}

/// The name of one of `prim`'s files (module docs): `bytes` decide the tag.
pub fn file_name(stem: &str, prim: &str, role: &str, bytes: &[u8]) -> String {
    let tag = twox_hash::XxHash3_64::oneshot(bytes) >> 32;
    format!("{stem}.{}.{role}.{tag:08x}.exr", prim_part(prim))
}

/// `prim` in a file name: without the leading `/`, `/` as `.`.
fn prim_part(prim: &str) -> String {
    prim.trim_start_matches('/').replace('/', ".")
}

/// Encodes one file of the prim `prim` (layer stem `stem`), stages it in `tx` under its content
/// name, and returns the relative asset path the layer names it by.
fn stage_file(
    tx: &mut Transaction,
    dir: &Path,
    (stem, prim): (&str, &str),
    role: &str,
    encode: impl FnOnce(&Path) -> Result<Vec<u8>, IoError>,
) -> Result<String, IoError> {
    // Errors name the file without its tag (the tag is known once the bytes are).
    let provisional = dir.join(format!("{stem}.{}.{role}.exr", prim_part(prim)));
    let bytes = encode(&provisional)?;
    let name = file_name(stem, prim, role, &bytes);
    tx.stage(&dir.join(&name), &bytes)?;
    Ok(format!("./{name}"))
}

/// Encodes `planes` as one OpenEXR image, each a channel named as it is (the encoder takes the
/// values without a copy).
fn encode_planes(path: &Path, w: usize, h: usize, planes: TexelPlanes) -> Result<Vec<u8>, IoError> {
    let TexelPlanes { names, values } = planes;
    let all = names.iter().map(String::as_str).zip(values).collect();
    super::encode_exr(path, w, h, all)
}

/// Stages every file of one prim's textures `t` into `tx` (for `dir`, the layer's folder) and
/// returns how USD shading reads them. The shading files go first; the full and glossy files
/// then take their planes. Files are encoded one at a time and written to their temporary files
/// at once, so memory holds one encoded file beside the planes.
pub fn stage_prim_textures(
    tx: &mut Transaction,
    dir: &Path,
    t: PrimTextures<'_>,
) -> Result<TextureBinding, IoError> {
    let (w, h) = (t.width as usize, t.height as usize);
    let g = per_file(t.nc);
    let mut files = Vec::new();
    for c in 0..t.channels {
        for f0 in (0..t.nc).step_by(g) {
            let range = f0..(f0 + g).min(t.nc);
            let chans: Vec<&[f32]> = range
                .clone()
                .map(|i| t.planes.values[c * t.nc + i].as_slice())
                .collect();
            let role = files.len().to_string();
            let asset = stage_file(tx, dir, (t.stem, t.prim), &role, |p| {
                super::encode_rgba_exr(p, w, h, &chans)
            })?;
            files.push(TextureFile {
                asset,
                inputs: range.map(|i| shader_input(i, c, t.channels)).collect(),
            });
        }
    }
    let names = (t.stem, t.prim);
    let full = stage_file(tx, dir, names, "transfer", |p| {
        encode_planes(p, w, h, t.planes)
    })?;
    let glossy = match t.glossy {
        None => None,
        Some(g) => Some(stage_file(tx, dir, names, "glossy", |p| {
            encode_planes(p, w, h, g)
        })?),
    };
    Ok(TextureBinding {
        uv_primvar: t.uv.to_string(),
        width: t.width,
        height: t.height,
        full,
        glossy,
        files,
    })
}

/// Stages the Sdr definition of the transfer shader in `dir`: the source asset the layer's
/// Transfer shaders name (see [`crate::usd::primvars`]). Its bytes are fixed, so an existing
/// definition is left untouched. Returns its path.
pub fn stage_shader_definition(
    tx: &mut Transaction,
    dir: &Path,
) -> Result<std::path::PathBuf, IoError> {
    use crate::usd::primvars::{TRANSFER_SHADER_DEFINITION, TRANSFER_SHADER_DEFINITION_FILE};
    let path = dir.join(TRANSFER_SHADER_DEFINITION_FILE);
    tx.stage(&path, TRANSFER_SHADER_DEFINITION.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_group_coefficients_as_the_contract_says() {
        assert_eq!(per_file(9), 3);
        assert_eq!(per_file(16), 4);
        assert_eq!(per_file(4), 4);
        assert_eq!(per_file(25), 4);
        assert_eq!(per_file(1), 4);
        assert_eq!(shader_input(3, 0, 1), "transfer3");
        assert_eq!(shader_input(3, 2, 3), "transfer3_B");
    }

    #[test]
    fn a_prim_writes_its_full_file_and_its_shading_files() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h, nc) = (3u32, 2u32, 9usize);
        let n = (w * h) as usize;
        let mut names = Vec::new();
        let mut values = Vec::new();
        for i in 0..nc {
            names.push(crate::asset_texels::transfer_channel(i, 0, 1));
            values.push((0..n).map(|t| (i * 100 + t) as f32).collect());
        }
        names.push("error".into());
        values.push(vec![0.5; n]);
        names.push("mask".into());
        values.push(vec![1.0; n]);
        let planes = TexelPlanes { names, values };
        let t = PrimTextures {
            stem: "out",
            prim: "/World/Mesh",
            uv: "st",
            width: w,
            height: h,
            planes,
            glossy: None,
            channels: 1,
            nc,
        };
        let mut tx = Transaction::new();
        let b = stage_prim_textures(&mut tx, dir.path(), t).unwrap();
        // Nothing is in place before the commit.
        assert!(!dir.path().join(b.full.trim_start_matches("./")).exists());
        tx.commit().unwrap();
        let full_name = b.full.trim_start_matches("./");
        assert!(
            full_name.starts_with("out.World.Mesh.transfer."),
            "{full_name}"
        );
        assert_eq!(b.files.len(), 3);
        assert_eq!(b.files[1].inputs, ["transfer3", "transfer4", "transfer5"]);
        let full = super::super::read_exr_channels(&dir.path().join(full_name)).unwrap();
        let c4 = full
            .channels
            .iter()
            .find(|(n, _)| n == "transfer.4")
            .unwrap();
        assert_eq!(c4.1, (0..n).map(|t| (400 + t) as f32).collect::<Vec<_>>());
        let f1_name = b.files[1].asset.trim_start_matches("./");
        assert!(f1_name.starts_with("out.World.Mesh.1."), "{f1_name}");
        // The tag is the file's content hash: the name follows from the bytes on disk.
        let bytes = std::fs::read(dir.path().join(f1_name)).unwrap();
        assert_eq!(file_name("out", "/World/Mesh", "1", &bytes), f1_name);
        let f1 = super::super::read_exr_channels(&dir.path().join(f1_name)).unwrap();
        let g = f1.channels.iter().find(|(n, _)| n == "G").unwrap();
        assert_eq!(g.1, (0..n).map(|t| (400 + t) as f32).collect::<Vec<_>>());
    }

    #[test]
    fn prims_whose_underscored_paths_coincide_get_distinct_names() {
        // `/` as `_` made both `World_A_B`; prim names hold no `.`, so `/` as `.` is one-to-one.
        let a = file_name("tex", "/World/A_B", "0", b"same bytes");
        let b = file_name("tex", "/World/A/B", "0", b"same bytes");
        assert_ne!(a, b);
        assert!(a.starts_with("tex.World.A_B.0.") && b.starts_with("tex.World.A.B.0."));
        // Other bytes, another name; the same bytes, the same name.
        assert_ne!(file_name("tex", "/World/A_B", "0", b"other"), a);
        assert_eq!(file_name("tex", "/World/A_B", "0", b"same bytes"), a);
    }
}
