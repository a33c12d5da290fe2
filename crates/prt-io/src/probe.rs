//! Reading light probes (EXR through the pure-Rust `exr` crate, DWAB included) and the bad-pixel
//! policy. The I/O crate (prt-io) takes this over with OpenImageIO behind a feature.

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
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| IoError::input(path, format!("not a readable OpenEXR file: {e}")))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| IoError::input(path, "OpenEXR file has no layer"))?;
    let size = header.layer_size;
    let texels = size.0 as u64 * size.1 as u64;
    if texels == 0 || texels > MAX_TEXELS {
        return Err(IoError::input(
            path,
            format!("image size {}x{} is empty or exceeds the limit of {MAX_TEXELS} texels", size.0, size.1),
        ));
    }
    // The exr crate has no unsafe code but may panic on some malformed files: turn that into an
    // input error too.
    let res = std::panic::catch_unwind(|| {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .rgba_channels(
                |res, _| self::Image { width: res.0, height: res.1, pixels: vec![[0.0; 3]; res.0 * res.1] },
                |img: &mut self::Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    let w = img.width;
                    img.pixels[pos.1 * w + pos.0] = [r, g, b];
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
    });
    match res {
        Ok(Ok(img)) => Ok(img.layer_data.channel_data.pixels),
        Ok(Err(e)) => Err(IoError::input(path, format!("cannot decode OpenEXR: {e}"))),
        Err(_) => Err(IoError::input(path, "cannot decode OpenEXR: the decoder failed on malformed data")),
    }
}

/// Reads a probe by extension. Without the OpenImageIO feature only EXR is supported.
pub fn read_probe(path: &Path) -> Result<Image, IoError> {
    if !path.exists() {
        return Err(IoError::input(path, "no such file"));
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "exr" => read_exr(path),
        _ => Err(IoError::input(
            path,
            format!("unsupported probe format '.{ext}': this build reads OpenEXR (.exr) only"),
        )),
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
