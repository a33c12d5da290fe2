//! Writing named f32 planes as one OpenEXR image (module conventions in [`super`]): the one
//! OpenEXR encoder of the workspace ([`encode_planes`]), used by the texture writers here and by
//! the CLI's pictures (`prtbake render` and `project` EXR outputs), which differ only in the
//! [`ExrOptions`] they pass.
//!
//! A texture file is one scanline part (`Blocks::ScanLines`, increasing line order, so row 0 is the
//! first scanline and the top of the image), every channel 32-bit float, ZIP compression (zlib
//! over blocks of 16 scanlines, lossless: a reader gets back the exact f32 bits). The data
//! window and display window are both `(0, 0)-(width-1, height-1)`.
//!
//! The file is encoded in memory ([`encode_exr`], [`encode_rgba_exr`]: what a
//! [`crate::output::Transaction`] stages) and then written with [`write_atomic`] (temporary file
//! in the target's folder, fsync, rename), so a reader never sees a partial texture.
//!
//! (A picture is the same but in 64x64 tiles, line order unspecified: [`ExrOptions::PICTURE`].)
//!
//! Refused before anything is written, each with an [`IoError::Output`] naming the file: an empty
//! image, no channel, an empty, duplicate, non-ASCII or over-long (255 bytes) channel name, a
//! plane whose length is not `width * height`, and a NaN or infinite value (named by channel and
//! texel: OpenEXR could store it, but a texture of transfer coefficients or colours with one is a
//! bug upstream, and a renderer would spread it by filtering; a picture keeps what was rendered).

use crate::output::write_atomic;
use crate::IoError;
use std::path::Path;

/// How the encoder lays out the file and what it refuses: what differs between its writers on
/// purpose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExrOptions {
    pub blocks: ExrBlocks,
    /// Refuse a NaN or infinite value (module docs).
    pub finite_only: bool,
}

/// The blocks an image is stored in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExrBlocks {
    /// Scanlines in increasing order: row 0 is the first scanline (the texture conventions).
    ScanLines,
    /// 64x64 tiles, line order unspecified: the exr crate's lossless preset, with which the
    /// CLI's pictures have always been written (kept so that their bytes do not change).
    Tiles64,
}

impl ExrOptions {
    /// Textures: scanlines, finite values only.
    pub const TEXTURE: ExrOptions = ExrOptions {
        blocks: ExrBlocks::ScanLines,
        finite_only: true,
    };
    /// The CLI's pictures: tiles, any value.
    pub const PICTURE: ExrOptions = ExrOptions {
        blocks: ExrBlocks::Tiles64,
        finite_only: false,
    };
}

/// Longest channel name OpenEXR accepts (with the long-names flag, which the encoder sets when a
/// name exceeds 31 bytes).
const MAX_NAME_BYTES: usize = 255;

/// Writes `channels` (name, plane) as a `width x height` OpenEXR image at `path`, atomically. Each
/// plane holds `width * height` values, texel `(i, j)` at `j * width + i`, row 0 on top.
pub fn write_exr(
    path: &Path,
    width: usize,
    height: usize,
    channels: &[(&str, &[f32])],
) -> Result<(), IoError> {
    let owned = channels.iter().map(|&(n, v)| (n, v.to_vec())).collect();
    write_exr_owned(path, width, height, owned)
}

/// As [`write_exr`], taking the planes: the encoder holds them without a copy (a texture's
/// planes are the largest data a texture bake writes), and they are dropped once encoded.
pub fn write_exr_owned(
    path: &Path,
    width: usize,
    height: usize,
    channels: Vec<(&str, Vec<f32>)>,
) -> Result<(), IoError> {
    let bytes = encode_exr(path, width, height, channels)?;
    write_atomic(path, &bytes)
}

/// Writes 1 to 4 planes as the plain channels `R`, `G`, `B`, `A` (in that order: one plane is
/// `R` only, two `R` and `G`, ...): the channels whose values `UsdUVTexture`'s outputs `r`, `g`,
/// `b` and `a` return.
pub fn write_rgba_exr(
    path: &Path,
    width: usize,
    height: usize,
    planes: &[&[f32]],
) -> Result<(), IoError> {
    let bytes = encode_rgba_exr(path, width, height, planes)?;
    write_atomic(path, &bytes)
}

/// The bytes [`write_rgba_exr`] writes (`path` names the file in errors).
pub fn encode_rgba_exr(
    path: &Path,
    width: usize,
    height: usize,
    planes: &[&[f32]],
) -> Result<Vec<u8>, IoError> {
    const NAMES: [&str; 4] = ["R", "G", "B", "A"];
    if planes.is_empty() || planes.len() > NAMES.len() {
        return Err(IoError::output(
            path,
            format!("an RGBA texture has 1 to 4 channels, not {}", planes.len()),
        ));
    }
    let named = NAMES
        .iter()
        .copied()
        .zip(planes.iter().map(|v| v.to_vec()))
        .collect();
    encode_exr(path, width, height, named)
}

/// Checks the input (module docs) and encodes the OpenEXR file in memory: the bytes
/// [`write_exr_owned`] writes (`path` names the file in errors). The encoder holds the planes
/// without a copy and drops them once encoded.
pub fn encode_exr(
    path: &Path,
    width: usize,
    height: usize,
    channels: Vec<(&str, Vec<f32>)>,
) -> Result<Vec<u8>, IoError> {
    encode_planes(width, height, channels, ExrOptions::TEXTURE)
        .map_err(|why| IoError::output(path, why))
}

/// The OpenEXR encoder: checks `channels` (name, plane; module docs) and encodes them as a
/// `width x height` image laid out as `options` say, every channel 32-bit float, ZIP
/// compression. Errors say why without naming a file (the caller knows it).
pub fn encode_planes(
    width: usize,
    height: usize,
    channels: Vec<(&str, Vec<f32>)>,
    options: ExrOptions,
) -> Result<Vec<u8>, String> {
    use ::exr::prelude::*;
    let texels = width
        .checked_mul(height)
        .filter(|&n| n > 0 && width <= i32::MAX as usize && height <= i32::MAX as usize)
        .ok_or_else(|| format!("cannot write a {width}x{height} OpenEXR image"))?;
    if channels.is_empty() {
        return Err("an OpenEXR image needs at least one channel".into());
    }
    let names: Vec<&str> = channels.iter().map(|c| c.0).collect();
    let mut list = SmallVec::new();
    for (k, (name, values)) in channels.into_iter().enumerate() {
        if name.is_empty()
            || name.len() > MAX_NAME_BYTES
            || !name.bytes().all(|b| (0x20..0x7f).contains(&b))
        {
            return Err(format!(
                "channel name {name:?} is not 1 to {MAX_NAME_BYTES} printable ASCII characters"
            ));
        }
        if names[..k].contains(&name) {
            return Err(format!("channel '{name}' is given twice"));
        }
        if values.len() != texels {
            return Err(format!(
                "channel '{name}' has {} values, expected {width} x {height} = {texels}",
                values.len()
            ));
        }
        let non_finite = options
            .finite_only
            .then(|| values.iter().position(|v| !v.is_finite()))
            .flatten();
        if let Some(t) = non_finite {
            return Err(format!(
                "channel '{name}' texel ({}, {}) (column, row from the top) is {}: OpenEXR textures must be finite",
                t % width,
                t / width,
                values[t]
            ));
        }
        // Checked above: printable ASCII, so the conversion cannot fail.
        let text = Text::new_or_none(name).ok_or_else(|| format!("channel name {name:?}"))?;
        list.push(AnyChannel::new(text, FlatSamples::F32(values)));
    }
    let encoding = match options.blocks {
        ExrBlocks::ScanLines => Encoding {
            compression: Compression::ZIP16,
            blocks: Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        },
        ExrBlocks::Tiles64 => Encoding {
            compression: Compression::ZIP16,
            ..Encoding::FAST_LOSSLESS
        },
    };
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(list),
    );
    let image = Image::from_layer(layer);
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| format!("OpenEXR encoder: {e}"))?;
    Ok(bytes.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::texture::read_exr_channels;

    /// Values whose f32 bits a lossy or f16 path would change.
    fn plane(seed: f32) -> Vec<f32> {
        (0..6)
            .map(|t| seed + t as f32 / 3.0 - 1e-30 * t as f32)
            .collect()
    }

    #[test]
    fn round_trip_is_bit_exact_with_dotted_names_sorted_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.exr");
        let (a, b, c) = (
            plane(0.25),
            plane(-7.5),
            vec![f32::MAX, -0.0, 1e-40, 3.0, 4.0, 5.0],
        );
        // Given out of name order: the file stores them sorted, the reader finds them by name.
        let given: [(&str, &[f32]); 3] = [("transfer.c1.R", &a), ("transfer.c0.R", &b), ("Z", &c)];
        write_exr(&p, 3, 2, &given).unwrap();
        let r = read_exr_channels(&p).unwrap();
        assert_eq!((r.width, r.height), (3, 2));
        assert_eq!(r.names(), ["Z", "transfer.c0.R", "transfer.c1.R"]);
        for (name, values) in given {
            let got = r.get(name).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(got), bits(values), "{name}");
        }
        // Atomic: the output alone, no temporary left.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn row_zero_is_the_top_scanline_for_an_independent_reader() {
        // The exr crate's own RGBA reader reports positions with y = 0 on the first scanline
        // (the top of the image, OpenEXR's y-down data window).
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rgba.exr");
        let r: Vec<f32> = (0..6).map(|t| t as f32).collect();
        let g: Vec<f32> = (0..6).map(|t| 10.0 + t as f32).collect();
        let b: Vec<f32> = (0..6).map(|t| 20.0 + t as f32).collect();
        write_rgba_exr(&p, 3, 2, &[&r, &g, &b]).unwrap();
        let img = ::exr::prelude::read_first_rgba_layer_from_file(
            &p,
            |res, _| vec![[0f32; 3]; res.0 * res.1],
            |px: &mut Vec<[f32; 3]>, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.1 * 3 + pos.0] = [r, g, b];
            },
        )
        .unwrap();
        let px = &img.layer_data.channel_data.pixels;
        // Texel (i = 0, j = 0) is the first pixel of the top row; (2, 1) the last of the bottom.
        assert_eq!(px[0], [0.0, 10.0, 20.0]);
        assert_eq!(px[3 + 2], [5.0, 15.0, 25.0]);
        assert_eq!(read_exr_channels(&p).unwrap().names(), ["B", "G", "R"]);
    }

    #[test]
    fn rgba_takes_one_to_four_planes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.exr");
        let v = [0.5f32; 4];
        write_rgba_exr(&p, 2, 2, &[&v]).unwrap();
        assert_eq!(read_exr_channels(&p).unwrap().names(), ["R"]);
        write_rgba_exr(&p, 2, 2, &[&v, &v, &v, &v]).unwrap();
        assert_eq!(read_exr_channels(&p).unwrap().names(), ["A", "B", "G", "R"]);
        for n in [0, 5] {
            let planes = vec![&v[..]; n];
            let e = write_rgba_exr(&p, 2, 2, &planes).unwrap_err().to_string();
            assert!(e.contains(&format!("1 to 4 channels, not {n}")), "{e}");
        }
    }

    #[test]
    fn bad_input_is_refused_naming_the_file_channel_and_texel() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.exr");
        let mut v = vec![1.0f32; 6];
        v[4] = f32::NAN; // texel (1, 1) of a 3x2 image
        let ok = vec![0.0f32; 6];
        let e = write_exr(&p, 3, 2, &[("ok", &ok), ("transfer.c3.B", &v)]).unwrap_err();
        assert!(matches!(e, IoError::Output { .. }));
        let msg = e.to_string();
        assert!(msg.starts_with(&p.display().to_string()), "{msg}");
        assert!(
            msg.contains("channel 'transfer.c3.B' texel (1, 1)"),
            "{msg}"
        );
        assert!(msg.contains("NaN"), "{msg}");
        v[4] = f32::NEG_INFINITY;
        let msg = write_exr(&p, 3, 2, &[("Y", &v)]).unwrap_err().to_string();
        assert!(
            msg.contains("channel 'Y' texel (1, 1)") && msg.contains("-inf"),
            "{msg}"
        );
        type Channels<'a> = &'a [(&'a str, &'a [f32])];
        let cases: [(Channels, &str); 5] = [
            (&[("R", &ok[..5])], "has 5 values, expected 3 x 2 = 6"),
            (&[("R", &ok), ("R", &ok)], "'R' is given twice"),
            (&[("", &ok)], "not 1 to 255 printable ASCII"),
            (&[("r\u{e9}", &ok)], "not 1 to 255 printable ASCII"),
            (&[], "at least one channel"),
        ];
        for (channels, want) in cases {
            let msg = write_exr(&p, 3, 2, channels).unwrap_err().to_string();
            assert!(msg.contains(want), "{msg}");
        }
        let msg = write_exr(&p, 0, 2, &[("R", &[])]).unwrap_err().to_string();
        assert!(msg.contains("0x2"), "{msg}");
        // Nothing was written.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
