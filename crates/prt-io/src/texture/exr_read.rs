//! Reading every channel of an OpenEXR file as f32 planes (module conventions in [`super`]).
//!
//! Any channel count; f16 and u32 samples are converted to f32 (u32 exactly up to 2^24);
//! scanline and tiled files; the largest resolution level of a MIP- or RIP-mapped file. Values
//! are returned as stored: NaN and infinities included (callers that need finite values check).
//!
//! A multi-part file gives the channels of every part, each named `part.channel` when the part
//! has a name (the flattening OpenImageIO and Nuke use), and all parts must have the same size.
//! The data window's position is ignored: texel `(0, 0)` is the data window's top-left.
//!
//! Robustness: the headers are read first and the size checked against
//! [`MAX_TEXELS`] per part and [`MAX_SAMPLES`] in all before any
//! pixel buffer is allocated; deep and subsampled channels are refused. The header reader and the
//! decoder run under [`crate::guarded`]: the `exr` crate has no unsafe code but may panic on
//! malformed files, and a truncated or corrupt file must be an error, not a crash.

use crate::probe::MAX_TEXELS;
use crate::IoError;
use std::path::Path;

/// Most samples (texels x channels, all parts) accepted: 2^30 f32 values = 4 GiB.
pub const MAX_SAMPLES: u64 = 1 << 30;

/// The channels of an OpenEXR file, each a plane of `width * height` values, texel `(i, j)` at
/// `j * width + i`, row 0 on top, in the file's order (sorted by name within a part).
#[derive(Debug, Clone, PartialEq)]
pub struct ExrChannels {
    pub width: usize,
    pub height: usize,
    pub channels: Vec<(String, Vec<f32>)>,
}

impl ExrChannels {
    /// The plane of the channel named `name` (exact, case-sensitive), if the file has it.
    pub fn get(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// The channel names, in the file's order.
    pub fn names(&self) -> Vec<&str> {
        self.channels.iter().map(|(n, _)| n.as_str()).collect()
    }
}

/// Reads every channel of the OpenEXR file at `path` (module docs).
pub fn read_exr_channels(path: &Path) -> Result<ExrChannels, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    read_exr_channels_bytes(path, &bytes)
}

/// As [`read_exr_channels`] from bytes in memory; `path` names the source in messages.
pub fn read_exr_channels_bytes(path: &Path, bytes: &[u8]) -> Result<ExrChannels, IoError> {
    use ::exr::prelude::{read, FlatSamples, ReadChannels, ReadLayers};
    use std::io::Cursor;
    let meta = crate::guarded(path, "OpenEXR header reader (exr crate)", || {
        ::exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
            .map_err(|e| IoError::input(path, format!("not a readable OpenEXR file: {e}")))
    })?;
    let first = meta
        .headers
        .first()
        .ok_or_else(|| IoError::input(path, "OpenEXR file has no part"))?;
    let (width, height) = (first.layer_size.0, first.layer_size.1);
    let texels = width as u64 * height as u64;
    if texels == 0 || texels > MAX_TEXELS {
        return Err(IoError::input(
            path,
            format!(
                "image size {width}x{height} is empty or exceeds the limit of {MAX_TEXELS} texels"
            ),
        ));
    }
    let mut samples = 0u64;
    for (k, h) in meta.headers.iter().enumerate() {
        if h.layer_size != first.layer_size {
            return Err(IoError::input(
                path,
                format!(
                    "part {k} is {}x{}, part 0 is {width}x{height}: parts of different sizes are not supported",
                    h.layer_size.0, h.layer_size.1
                ),
            ));
        }
        if h.deep {
            return Err(IoError::input(
                path,
                format!("part {k} holds deep data, which is not a texture"),
            ));
        }
        if let Some(c) = h
            .channels
            .list
            .iter()
            .find(|c| c.sampling.0 != 1 || c.sampling.1 != 1)
        {
            return Err(IoError::input(
                path,
                format!(
                    "channel '{}' is subsampled ({}x{}): not supported",
                    c.name, c.sampling.0, c.sampling.1
                ),
            ));
        }
        samples += texels * h.channels.list.len() as u64;
    }
    if samples > MAX_SAMPLES {
        return Err(IoError::input(
            path,
            format!("{samples} samples exceed the limit of {MAX_SAMPLES}"),
        ));
    }
    let image = crate::guarded(path, "OpenEXR decoder (exr crate)", || {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .map_err(|e| IoError::input(path, format!("cannot decode OpenEXR: {e}")))
    })?;
    let mut channels = Vec::new();
    for layer in &image.layer_data {
        let prefix = layer
            .attributes
            .layer_name
            .as_ref()
            .map(|n| format!("{n}."))
            .unwrap_or_default();
        for c in &layer.channel_data.list {
            let values: Vec<f32> = match &c.sample_data {
                FlatSamples::F32(v) => v.clone(),
                FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
                FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
            };
            let name = format!("{prefix}{}", c.name);
            if values.len() as u64 != texels {
                return Err(IoError::input(
                    path,
                    format!(
                        "channel '{name}' decoded to {} values, expected {texels}",
                        values.len()
                    ),
                ));
            }
            if channels.iter().any(|(n, _)| *n == name) {
                return Err(IoError::input(
                    path,
                    format!("channel '{name}' appears in two parts"),
                ));
            }
            channels.push((name, values));
        }
    }
    Ok(ExrChannels {
        width,
        height,
        channels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::exr::prelude::*;

    fn encode(image: Image<Layers<AnyChannels<FlatSamples>>>) -> Vec<u8> {
        let mut bytes = std::io::Cursor::new(Vec::new());
        image.write().to_buffered(&mut bytes).unwrap();
        bytes.into_inner()
    }

    fn layer(
        name: Option<&str>,
        blocks: Blocks,
        channels: Vec<AnyChannel<FlatSamples>>,
    ) -> Layer<AnyChannels<FlatSamples>> {
        let attributes = match name {
            Some(n) => LayerAttributes::named(n),
            None => LayerAttributes::default(),
        };
        let encoding = Encoding {
            compression: Compression::ZIP16,
            blocks,
            line_order: LineOrder::Increasing,
        };
        Layer::new(
            (5, 3),
            attributes,
            encoding,
            AnyChannels::sort(channels.into()),
        )
    }

    #[test]
    fn f16_and_u32_samples_of_a_tiled_file_become_f32() {
        // Halves of small integers and multiples of 1/4 are exact in f16; u32 below 2^24 exact.
        let h: Vec<f16> = (0..15).map(|t| f16::from_f32(t as f32 * 0.25)).collect();
        let u: Vec<u32> = (0..15).map(|t| 1000 * t as u32 + 7).collect();
        let bytes = encode(Image::from_layers(
            ImageAttributes::new(IntegerBounds::from_dimensions((5, 3))),
            SmallVec::from_vec(vec![layer(
                None,
                Blocks::Tiles(Vec2(2, 2)),
                vec![
                    AnyChannel::new("half", FlatSamples::F16(h)),
                    AnyChannel::new("id", FlatSamples::U32(u)),
                ],
            )]),
        ));
        let r = read_exr_channels_bytes(Path::new("t.exr"), &bytes).unwrap();
        assert_eq!((r.width, r.height), (5, 3));
        let want_h: Vec<f32> = (0..15).map(|t| t as f32 * 0.25).collect();
        let want_u: Vec<f32> = (0..15).map(|t| (1000 * t + 7) as f32).collect();
        assert_eq!(r.get("half").unwrap(), want_h.as_slice());
        assert_eq!(r.get("id").unwrap(), want_u.as_slice());
        assert_eq!(r.get("missing"), None);
    }

    #[test]
    fn parts_are_flattened_with_their_names() {
        let plane = |v: f32| FlatSamples::F32(vec![v; 15]);
        let bytes = encode(Image::from_layers(
            ImageAttributes::new(IntegerBounds::from_dimensions((5, 3))),
            SmallVec::from_vec(vec![
                layer(
                    Some("diffuse"),
                    Blocks::ScanLines,
                    vec![AnyChannel::new("R", plane(1.0))],
                ),
                layer(
                    Some("spec"),
                    Blocks::ScanLines,
                    vec![AnyChannel::new("R", plane(2.0))],
                ),
            ]),
        ));
        let r = read_exr_channels_bytes(Path::new("p.exr"), &bytes).unwrap();
        assert_eq!(r.names(), ["diffuse.R", "spec.R"]);
        assert_eq!(r.get("spec.R").unwrap()[14], 2.0);
    }

    #[test]
    fn truncated_or_corrupt_files_are_errors_not_panics() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.exr");
        let v: Vec<f32> = (0..64 * 40).map(|t| (t as f32).sin()).collect();
        crate::texture::write_exr(&p, 64, 40, &[("R", &v), ("G", &v)]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert!(read_exr_channels_bytes(&p, &bytes).is_ok());
        // Every cut through the header, the offset table and the pixel blocks.
        let step = (bytes.len() / 97).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            let e = read_exr_channels_bytes(&p, &bytes[..cut]).unwrap_err();
            assert!(matches!(e, IoError::Input { .. }), "cut {cut}: {e}");
            assert!(e.to_string().starts_with(&p.display().to_string()), "{e}");
        }
        // Flipped bytes in the compressed data.
        let mut bad = bytes.clone();
        let n = bad.len();
        for b in &mut bad[n - 200..n - 100] {
            *b ^= 0x5a;
        }
        assert!(read_exr_channels_bytes(&p, &bad).is_err());
        let e = read_exr_channels(&dir.path().join("missing.exr")).unwrap_err();
        assert!(matches!(e, IoError::Input { .. }), "{e}");
    }
}
