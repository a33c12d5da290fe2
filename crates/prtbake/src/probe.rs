//! Light probes as the flags name them: reading the image(s) of a `--layout`, and projecting a
//! read probe onto SH in the basis and frame every output states ([`BASIS`], [`FRAME`]).
//!
//! Layouts and their direction conventions are prt-core's (`prt_core::envmap`); a single cube-map
//! image is told apart by its shape.

use crate::args::{LatLongArg, Layout};
use crate::error::CliError;
use prt_core::envmap::{self, CrossLayout, CubeConvention, DiskLayout};
use prt_core::sh;
use prt_io::probe::{self, BadPixels, Image};
use std::path::Path;

/// The basis of every coefficient the CLI writes.
pub const BASIS: &str = "real orthonormal SH, Condon-Shortley phase, index l(l+1)+m";
/// The frame of every direction the CLI writes.
pub const FRAME: &str = "asset space, z is the polar axis of the basis";

/// Reads the probe of `layout`: six files for a cube-map path containing `{face}` (the first
/// name set whose +X file exists), else one image.
pub fn read_layout(path: &Path, layout: Layout) -> Result<Image, CliError> {
    let pattern = path.to_string_lossy();
    if layout == Layout::Cube && pattern.contains("{face}") {
        let names = [
            probe::FaceNames::Oiio,
            probe::FaceNames::Posneg,
            probe::FaceNames::Signed,
        ]
        .into_iter()
        .find(|n| Path::new(&pattern.replace("{face}", n.names()[0])).exists())
        .ok_or_else(|| {
            CliError::from(prt_io::IoError::input(
                path,
                "no cube face file found ({face} = px, posx or +x)",
            ))
        })?;
        return Ok(probe::read_cube_faces(&pattern, names)?.0);
    }
    Ok(probe::read_probe(path)?)
}

/// Projects a read (and sanitised) probe in `layout` onto `bands` bands, asset frame; returns the
/// coefficients and a name of the convention used.
pub fn project_layout(
    path: &Path,
    bands: usize,
    img: &Image,
    layout: Layout,
    convention: LatLongArg,
) -> Result<(Vec<[f64; 3]>, String), CliError> {
    let sh_err = |e: sh::ShError| CliError::data(path, e);
    let (w, h) = (img.width, img.height);
    Ok(match layout {
        Layout::Latlong => {
            let c = envmap::project_latlong(bands, &img.pixels, w, h, convention.convention())
                .map_err(sh_err)?;
            (c, format!("{convention:?}").to_lowercase())
        }
        Layout::Cube => {
            let (conv, n) = cube_layout(path, w, h)?;
            (
                envmap::project_cube(bands, &img.pixels, n, conv).map_err(sh_err)?,
                format!("{conv:?}"),
            )
        }
        Layout::Cross => {
            let cross = CrossLayout::ALL
                .into_iter()
                .find(|c| c.face_size(w, h).is_some())
                .ok_or_else(|| {
                    CliError::data(
                        path,
                        format!("a {w}x{h} image is not a cube cross: expected 4N x 3N or 3N x 4N"),
                    )
                })?;
            (
                envmap::project_cross(bands, &img.pixels, w, h, cross).map_err(sh_err)?,
                format!("{cross:?}"),
            )
        }
        Layout::Angular | Layout::Mirrorball => {
            let disk = if layout == Layout::Angular {
                DiskLayout::Angular
            } else {
                DiskLayout::MirrorBall
            };
            (
                envmap::project_disk(bands, &img.pixels, w, h, disk).map_err(sh_err)?,
                format!("{disk:?}"),
            )
        }
    })
}

/// Turns projected coefficients `c` by the rotation `r` (`L'(R d) = L(d)`): `prtbake.Probe.rotated`.
pub fn rotate(path: &Path, r: &[[f64; 3]; 3], c: &mut [[f64; 3]]) -> Result<(), CliError> {
    let sh_err = |e: sh::ShError| CliError::data(path, e);
    let bands = sh::bands_of_len(c.len())
        .ok_or_else(|| CliError::Internal(format!("{} SH coefficients", c.len())))?;
    sh::ShRotation::new(bands, r)
        .and_then(|rot| rot.apply_rgb_in_place(c))
        .map_err(sh_err)
}

/// The cube-map storage of a single image, from its shape.
fn cube_layout(path: &Path, w: usize, h: usize) -> Result<(CubeConvention, usize), CliError> {
    if w * 2 == h * 3 && w % 3 == 0 {
        Ok((CubeConvention::Oiio3x2, w / 3))
    } else if w == 6 * h {
        Ok((CubeConvention::Oiio6x1, h))
    } else if h == 6 * w {
        Ok((CubeConvention::OpenGl, w))
    } else {
        Err(CliError::data(
            path,
            format!("a {w}x{h} image is not a cube map: expected a 3x2 or 6x1 (OIIO) or 1x6 (OpenGL) face strip"),
        ))
    }
}

/// The RGB SH to `bands` bands of a lat-long probe file (NaN/Inf texels handled by `bad`).
pub fn read_latlong_sh(
    path: &Path,
    conv: LatLongArg,
    bad: BadPixels,
    bands: usize,
) -> Result<Vec<[f64; 3]>, CliError> {
    let mut img = probe::read_probe(path)?;
    probe::sanitize(path, &mut img, bad)?;
    envmap::project_latlong(bands, &img.pixels, img.width, img.height, conv.convention())
        .map_err(|e| CliError::data(path, e))
}
