//! Light probes: the image type, the size limit, the bad-pixel policy, and reading by format.
//!
//! [`read_probe`] dispatches by format: with the `oiio` feature every format OpenImageIO reads goes
//! through `oiio` (the only module of the crate with `unsafe`); without it OpenEXR goes through
//! [`exr`] (the pure-Rust `exr` crate, DWAB included) and Radiance `.hdr` through [`hdr`] (pure
//! Rust). The format readers depend on this module's [`Image`] and [`MAX_TEXELS`] and nothing
//! else of it; this module calls them. [`read_cube_faces`] reads a cube map stored as six files.
//! [`sanitize`] applies the [`BadPixels`] policy.
//!
//! # Bad pixels
//!
//! Every texel channel is checked after reading, before projection:
//! - NaN, +Inf and -Inf are counted in [`PixelReport::non_finite`] and handled by the policy:
//!   [`BadPixels::Reject`] (the CLI's default) fails with an [`IoError::Data`] naming the first
//!   one; [`BadPixels::Zero`] sets them to 0; [`BadPixels::Clamp`] maps +Inf to `f32::MAX` and
//!   NaN/-Inf to 0.
//! - Negative finite values (lossy compression such as DWAB rings around clamped suns and leaves
//!   small negatives) are counted in [`PixelReport::negative`] and set to 0 under every policy:
//!   radiance is non-negative, and leaving them in would bias the projection of dark regions.

pub mod exr;
pub mod hdr;
#[cfg(feature = "oiio")]
pub mod oiio;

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

/// What to do with NaN/Inf texels (module docs). Parsed from and displayed as its [`name`]
/// (`reject`, `zero`, `clamp`).
///
/// [`name`]: BadPixels::name
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BadPixels {
    /// Fail with an error naming the first bad texel.
    Reject,
    /// Replace non-finite values by 0.
    Zero,
    /// +Inf becomes the largest finite f32, NaN and -Inf become 0.
    Clamp,
}

impl BadPixels {
    /// Every policy, in the order a command line lists them.
    pub const ALL: [BadPixels; 3] = [BadPixels::Reject, BadPixels::Zero, BadPixels::Clamp];
    /// The names of [`BadPixels::ALL`], as [`FromStr`](std::str::FromStr) accepts them.
    pub const NAMES: &'static [&'static str] = &["reject", "zero", "clamp"];

    /// The policy's name (its serde form too).
    pub const fn name(self) -> &'static str {
        match self {
            BadPixels::Reject => "reject",
            BadPixels::Zero => "zero",
            BadPixels::Clamp => "clamp",
        }
    }

    /// One line saying what the policy does (for a command line's help).
    pub const fn description(self) -> &'static str {
        match self {
            BadPixels::Reject => "Fail with an error naming the first bad texel",
            BadPixels::Zero => "Replace non-finite values by 0",
            BadPixels::Clamp => "+Inf becomes the largest finite f32, NaN and -Inf become 0",
        }
    }
}

impl std::fmt::Display for BadPixels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BadPixels {
    type Err = String;
    /// Accepts a [`BadPixels::NAMES`] entry.
    fn from_str(s: &str) -> Result<Self, String> {
        BadPixels::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown bad-pixel policy '{s}' (expected one of: {})",
                    BadPixels::NAMES.join(", ")
                )
            })
    }
}

/// Counts of what the bad-pixel policy changed.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct PixelReport {
    /// Texel channels that were NaN or infinite.
    pub non_finite: usize,
    /// Texel channels that were negative (lossy compression leaves small negatives): set to 0.
    pub negative: usize,
}

/// Reads a probe as linear float RGB, row 0 on top.
///
/// With the `oiio` feature every format OpenImageIO reads (OpenEXR, Radiance `.hdr`, TIFF, PNG,
/// JPEG, tiled and mipmapped `.tx` at full resolution, ...) goes through `oiio::read`:
/// 8-bit sRGB images are linearised, grey images replicated to RGB, alpha dropped. Without it,
/// OpenEXR is read by the pure-Rust `exr` crate ([`exr::read_exr`], DWAB included), Radiance
/// `.hdr` and `.pic` by [`hdr::read_hdr`] (pure Rust, bit-identical to OpenImageIO on RGBE), and
/// any other extension is an [`IoError::Input`] that names the feature to enable.
pub fn read_probe(path: &Path) -> Result<Image, IoError> {
    if !path.exists() {
        return Err(IoError::input(path, "no such file"));
    }
    #[cfg(feature = "oiio")]
    {
        oiio::read(path).map(|(img, _)| img)
    }
    #[cfg(not(feature = "oiio"))]
    {
        let ext = crate::lowercase_extension(path);
        match ext.as_str() {
            "exr" => exr::read_exr(path),
            "hdr" | "pic" => hdr::read_hdr(path),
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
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
    /// Every name set, in the order a reader tries them.
    pub const ALL: [FaceNames; 3] = [FaceNames::Oiio, FaceNames::Posneg, FaceNames::Signed];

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
                                "texel ({}, {}) has a non-finite value {c} (bad-pixel policy reject; the policies zero and clamp accept it)",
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
        ::exr::prelude::write_rgb_file(path, n, n, |x, y| (v, x as f32, y as f32)).unwrap();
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
    fn bad_pixel_policy_names_parse_and_print() {
        for (p, n) in BadPixels::ALL.into_iter().zip(BadPixels::NAMES) {
            assert_eq!((p.name(), p.to_string()), (*n, n.to_string()));
            assert_eq!(n.parse::<BadPixels>(), Ok(p));
        }
        let e = "Clamp".parse::<BadPixels>().unwrap_err();
        assert!(e.contains("reject, zero, clamp"), "{e}");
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
