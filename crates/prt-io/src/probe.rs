//! Reading light probes and the bad-pixel policy.
//!
//! [`read_probe`] reads any format OpenImageIO reads with the `oiio` feature, and OpenEXR through
//! the pure-Rust `exr` crate (DWAB included) and Radiance `.hdr` through [`crate::probe_hdr`]
//! without it. [`read_cube_faces`] reads a cube map
//! stored as six files. [`sanitize`] applies the [`BadPixels`] policy.
//!
//! # Bad pixels
//!
//! Every texel channel is checked after reading, before projection:
//! - NaN, +Inf and -Inf are counted in [`PixelReport::non_finite`] and handled by the policy:
//!   [`BadPixels::Reject`] (the default of the CLI's `--bad-pixels`) fails with an
//!   [`IoError::Data`] naming the first one; [`BadPixels::Zero`] sets them to 0;
//!   [`BadPixels::Clamp`] maps +Inf to `f32::MAX` and NaN/-Inf to 0.
//! - Negative finite values (lossy compression such as DWAB rings around clamped suns and leaves
//!   small negatives) are counted in [`PixelReport::negative`] and set to 0 under every policy:
//!   radiance is non-negative, and leaving them in would bias the projection of dark regions.

use crate::IoError;
use std::path::Path;

/// Largest probe accepted, in texels, checked against the header before any allocation so that a
/// forged header cannot exhaust memory (2^28 texels = 3 GiB of RGB f32, a 23k x 11k lat-long).
pub const MAX_TEXELS: u64 = 1 << 28;

/// An RGB float image, row 0 on top.
#[derive(Debug, Clone)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<[f32; 3]>,
}

/// What to do with NaN/Inf texels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BadPixels {
    /// Fail with an error naming the first bad texel.
    Reject,
    /// Replace non-finite values by 0.
    Zero,
    /// +Inf becomes the largest finite f32, NaN and -Inf become 0.
    Clamp,
}

/// Counts of what the bad-pixel policy changed.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct PixelReport {
    /// Texel channels that were NaN or infinite.
    pub non_finite: usize,
    /// Texel channels that were negative (lossy compression leaves small negatives): set to 0.
    pub negative: usize,
}

/// Reads the RGB channels of the first layer of an EXR file (largest mip level).
pub fn read_exr(path: &Path) -> Result<Image, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    read_exr_bytes(path, &bytes)
}

/// As [`read_exr`] from bytes in memory; `path` names the source in messages.
pub fn read_exr_bytes(path: &Path, bytes: &[u8]) -> Result<Image, IoError> {
    use exr::prelude::{read, ReadChannels, ReadLayers};
    use std::io::Cursor;
    let meta = crate::guarded(path, "OpenEXR header reader (exr crate)", || {
        exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
            .map_err(|e| IoError::input(path, format!("not a readable OpenEXR file: {e}")))
    })?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| IoError::input(path, "OpenEXR file has no layer"))?;
    let size = header.layer_size;
    let texels = size.0 as u64 * size.1 as u64;
    if texels == 0 || texels > MAX_TEXELS {
        return Err(IoError::input(
            path,
            format!(
                "image size {}x{} is empty or exceeds the limit of {MAX_TEXELS} texels",
                size.0, size.1
            ),
        ));
    }
    // The exr crate has no unsafe code but may panic on some malformed files: turn that into an
    // input error too.
    let img = crate::guarded(path, "OpenEXR decoder (exr crate)", || {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .rgba_channels(
                |res, _| self::Image {
                    width: res.0,
                    height: res.1,
                    pixels: vec![[0.0; 3]; res.0 * res.1],
                },
                |img: &mut self::Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    let w = img.width;
                    img.pixels[pos.1 * w + pos.0] = [r, g, b];
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .map_err(|e| IoError::input(path, format!("cannot decode OpenEXR: {e}")))
    })?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Reads a probe as linear float RGB, row 0 on top.
///
/// With the `oiio` feature every format OpenImageIO reads (OpenEXR, Radiance `.hdr`, TIFF, PNG,
/// JPEG, tiled and mipmapped `.tx` at full resolution, ...) goes through [`crate::oiio::read`]:
/// 8-bit sRGB images are linearised, grey images replicated to RGB, alpha dropped. Without it,
/// OpenEXR is read by the pure-Rust `exr` crate ([`read_exr`], DWAB included), Radiance `.hdr`
/// and `.pic` by [`crate::probe_hdr::read_hdr`] (pure Rust, bit-identical to OpenImageIO on
/// RGBE), and any other extension is an [`IoError::Input`] that names the feature to enable.
pub fn read_probe(path: &Path) -> Result<Image, IoError> {
    if !path.exists() {
        return Err(IoError::input(path, "no such file"));
    }
    #[cfg(feature = "oiio")]
    {
        crate::oiio::read(path).map(|(img, _)| img)
    }
    #[cfg(not(feature = "oiio"))]
    {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "exr" => read_exr(path),
            "hdr" | "pic" => crate::probe_hdr::read_hdr(path),
            _ => Err(IoError::input(
                path,
                format!(
                    "unsupported probe format '.{ext}': this build reads OpenEXR (.exr) and Radiance \
                     (.hdr, .pic) only; build with `--features oiio` (OpenImageIO) for .tif, .png, .jpg, \
                     .tx and more"
                ),
            )),
        }
    }
}

/// Reads a cube map stored as six files, one face each, and returns it as one buffer in
/// [`prt_core::envmap::CubeConvention::OpenGl`] order (faces +X, -X, +Y, -Y, +Z, -Z, each
/// `N x N`, row 0 on top) with the face size `N`.
///
/// `pattern` contains `{face}`, replaced in turn by the names of one [`FaceNames`] set, e.g.
/// `sky_{face}.exr` with [`FaceNames::Oiio`] reads `sky_px.exr`, `sky_nx.exr`, ... Each face
/// uses the per-face orientation of the layout module (the OpenGL table). All six must be square
/// and of the same size.
pub fn read_cube_faces(pattern: &str, names: FaceNames) -> Result<(Image, usize), IoError> {
    if !pattern.contains("{face}") {
        return Err(IoError::input(
            Path::new(pattern),
            "a cube-face pattern must contain {face}",
        ));
    }
    let mut pixels = Vec::new();
    let mut n = 0;
    for name in names.names() {
        let p = std::path::PathBuf::from(pattern.replace("{face}", name));
        let img = read_probe(&p)?;
        if img.width != img.height || (n != 0 && img.width != n) {
            return Err(IoError::data(
                &p,
                format!(
                    "cube face is {}x{}: expected square faces of one size",
                    img.width, img.height
                ),
            ));
        }
        n = img.width;
        pixels.extend_from_slice(&img.pixels);
    }
    Ok((
        Image {
            width: n,
            height: 6 * n,
            pixels,
        },
        n,
    ))
}

/// Names substituted for `{face}` in [`read_cube_faces`], in face order +X, -X, +Y, -Y, +Z, -Z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaceNames {
    /// `px nx py ny pz nz` (OpenImageIO).
    Oiio,
    /// `posx negx posy negy posz negz` (common in WebGL/three.js assets).
    Posneg,
    /// `+x -x +y -y +z -z`.
    Signed,
}

impl FaceNames {
    /// The six names in face order.
    pub const fn names(self) -> [&'static str; 6] {
        match self {
            FaceNames::Oiio => ["px", "nx", "py", "ny", "pz", "nz"],
            FaceNames::Posneg => ["posx", "negx", "posy", "negy", "posz", "negz"],
            FaceNames::Signed => ["+x", "-x", "+y", "-y", "+z", "-z"],
        }
    }
}

/// Applies the bad-pixel policy in place; negative channels are always set to 0 and counted.
pub fn sanitize(path: &Path, img: &mut Image, policy: BadPixels) -> Result<PixelReport, IoError> {
    let mut rep = PixelReport::default();
    for (i, px) in img.pixels.iter_mut().enumerate() {
        for c in px.iter_mut() {
            if !c.is_finite() {
                rep.non_finite += 1;
                match policy {
                    BadPixels::Reject => {
                        return Err(IoError::data(
                            path,
                            format!(
                                "texel ({}, {}) has a non-finite value {c} (use --bad-pixels zero|clamp to accept)",
                                i % img.width,
                                i / img.width
                            ),
                        ))
                    }
                    BadPixels::Zero => *c = 0.0,
                    BadPixels::Clamp => *c = if *c == f32::INFINITY { f32::MAX } else { 0.0 },
                }
            } else if *c < 0.0 {
                rep.negative += 1;
                *c = 0.0;
            }
        }
    }
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_exr(path: &Path, n: usize, v: f32) {
        exr::prelude::write_rgb_file(path, n, n, |x, y| (v, x as f32, y as f32)).unwrap();
    }

    #[test]
    fn cube_faces_are_read_in_face_order() {
        let dir = tempfile::tempdir().unwrap();
        for names in [FaceNames::Oiio, FaceNames::Posneg, FaceNames::Signed] {
            for (k, name) in names.names().iter().enumerate() {
                write_exr(&dir.path().join(format!("c_{name}.exr")), 4, k as f32);
            }
            let pat = dir
                .path()
                .join("c_{face}.exr")
                .to_string_lossy()
                .into_owned();
            let (img, n) = read_cube_faces(&pat, names).unwrap();
            assert_eq!((n, img.width, img.height), (4, 4, 24));
            // Face k holds value k in red, column in green, row in blue: OpenGl storage order.
            for (i, p) in img.pixels.iter().enumerate() {
                assert_eq!(*p, [(i / 16) as f32, (i % 4) as f32, ((i / 4) % 4) as f32]);
            }
        }
        write_exr(&dir.path().join("c_px.exr"), 3, 0.0);
        let pat = dir
            .path()
            .join("c_{face}.exr")
            .to_string_lossy()
            .into_owned();
        assert!(matches!(
            read_cube_faces(&pat, FaceNames::Oiio),
            Err(IoError::Data { .. })
        ));
        assert!(read_cube_faces("no_pattern.exr", FaceNames::Oiio).is_err());
    }

    #[test]
    fn bad_pixel_policies() {
        let p = Path::new("x.exr");
        let img = Image {
            width: 2,
            height: 1,
            pixels: vec![
                [f32::NAN, -0.5, 1.0],
                [f32::INFINITY, f32::NEG_INFINITY, 2.0],
            ],
        };
        assert!(matches!(
            sanitize(p, &mut img.clone(), BadPixels::Reject),
            Err(IoError::Data { .. })
        ));
        let mut z = img.clone();
        let r = sanitize(p, &mut z, BadPixels::Zero).unwrap();
        assert_eq!((r.non_finite, r.negative), (3, 1));
        assert_eq!(z.pixels, vec![[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]);
        let mut c = img.clone();
        sanitize(p, &mut c, BadPixels::Clamp).unwrap();
        assert_eq!(c.pixels, vec![[0.0, 0.0, 1.0], [f32::MAX, 0.0, 2.0]]);
    }

    #[cfg(not(feature = "oiio"))]
    #[test]
    fn other_formats_name_the_feature() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("probe.tif");
        std::fs::write(&p, b"II*\0").unwrap();
        let e = read_probe(&p).unwrap_err().to_string();
        assert!(e.contains("--features oiio"), "{e}");
    }
}
