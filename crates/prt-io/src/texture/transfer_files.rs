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
//! Files are named `<stem>.<prim>.transfer.exr` and `<stem>.<prim>.<k>.exr` (`k` the file's
//! index; `<prim>` the prim path with `/` as `_`) beside the layer, and referenced from it by
//! relative asset paths (`./name`), with the transfer shader's Sdr definition
//! ([`write_shader_definition`]). Each is written atomically.

use crate::asset_texels::TexelPlanes;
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

/// The file name stem of `prim` (a prim path) under the layer stem `stem`.
fn prim_stem(stem: &str, prim: &str) -> String {
    format!("{stem}.{}", prim.trim_start_matches('/').replace('/', "_"))
}

/// Writes the files of one prim's `planes` (`channels` colour channels of `nc` coefficients)
/// into `dir` under `stem`, and returns how USD shading reads them (`uv` the UV set). The
/// shading files are written first; the full and glossy files then take their planes (no copy:
/// they are a texture bake's largest data).
#[allow(clippy::too_many_arguments)]
pub fn write_prim_textures(
    dir: &Path,
    stem: &str,
    prim: &str,
    uv: &str,
    width: u32,
    height: u32,
    planes: TexelPlanes,
    glossy: Option<TexelPlanes>,
    channels: usize,
    nc: usize,
) -> Result<TextureBinding, IoError> {
    let (w, h) = (width as usize, height as usize);
    let base = prim_stem(stem, prim);
    let g = per_file(nc);
    let mut files = Vec::new();
    for c in 0..channels {
        for f0 in (0..nc).step_by(g) {
            let range = f0..(f0 + g).min(nc);
            let name = format!("{base}.{}.exr", files.len());
            let chans: Vec<&[f32]> = range
                .clone()
                .map(|i| planes.values[c * nc + i].as_slice())
                .collect();
            super::write_rgba_exr(&dir.join(&name), w, h, &chans)?;
            files.push(TextureFile {
                asset: format!("./{name}"),
                inputs: range.map(|i| shader_input(i, c, channels)).collect(),
            });
        }
    }
    let full_name = format!("{base}.transfer.exr");
    write_planes(&dir.join(&full_name), w, h, planes)?;
    let glossy_name = match glossy {
        None => None,
        Some(gp) => {
            let name = format!("{base}.glossy.exr");
            write_planes(&dir.join(&name), w, h, gp)?;
            Some(format!("./{name}"))
        }
    };
    Ok(TextureBinding {
        uv_primvar: uv.to_string(),
        width,
        height,
        full: format!("./{full_name}"),
        glossy: glossy_name,
        files,
    })
}

/// Writes `planes` as one OpenEXR image, each a channel named as they are.
fn write_planes(path: &Path, w: usize, h: usize, planes: TexelPlanes) -> Result<(), IoError> {
    let TexelPlanes { names, values } = planes;
    let all = names.iter().map(String::as_str).zip(values).collect();
    super::write_exr_owned(path, w, h, all)
}

/// Writes the Sdr definition of the transfer shader into `dir` (atomically): the source asset
/// the layer's Transfer shaders name (see [`crate::usd::primvars`]). Returns its path.
pub fn write_shader_definition(dir: &Path) -> Result<std::path::PathBuf, IoError> {
    use crate::usd::primvars::{TRANSFER_SHADER_DEFINITION, TRANSFER_SHADER_DEFINITION_FILE};
    let path = dir.join(TRANSFER_SHADER_DEFINITION_FILE);
    crate::output::write_atomic(&path, TRANSFER_SHADER_DEFINITION.as_bytes())?;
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
        let b = write_prim_textures(
            dir.path(),
            "out",
            "/World/Mesh",
            "st",
            w,
            h,
            planes,
            None,
            1,
            nc,
        )
        .unwrap();
        assert_eq!(b.full, "./out.World_Mesh.transfer.exr");
        assert_eq!(b.files.len(), 3);
        assert_eq!(b.files[1].inputs, ["transfer3", "transfer4", "transfer5"]);
        let full = super::super::read_exr_channels(&dir.path().join("out.World_Mesh.transfer.exr"))
            .unwrap();
        let c4 = full
            .channels
            .iter()
            .find(|(n, _)| n == "transfer.4")
            .unwrap();
        assert_eq!(c4.1, (0..n).map(|t| (400 + t) as f32).collect::<Vec<_>>());
        let f1 = super::super::read_exr_channels(&dir.path().join("out.World_Mesh.1.exr")).unwrap();
        let g = f1.channels.iter().find(|(n, _)| n == "G").unwrap();
        assert_eq!(g.1, (0..n).map(|t| (400 + t) as f32).collect::<Vec<_>>());
    }
}
