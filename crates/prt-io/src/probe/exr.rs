//! OpenEXR probes through the pure-Rust `exr` crate (every compression it reads, DWAB included):
//! the RGB channels of the first valid layer at its largest resolution level.
//!
//! Robustness: the header is read first and the layer size checked against [`MAX_TEXELS`] before
//! any pixel buffer is allocated; the header reader and the decoder both run under
//! [`crate::guarded`] (the crate has no unsafe code but may panic on malformed files).

use super::{Image, MAX_TEXELS};
use crate::IoError;
use std::path::Path;

/// Reads the RGB channels of the first layer of an EXR file (largest mip level).
pub fn read_exr(path: &Path) -> Result<Image, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    read_exr_bytes(path, &bytes)
}

/// As [`read_exr`] from bytes in memory; `path` names the source in messages.
pub fn read_exr_bytes(path: &Path, bytes: &[u8]) -> Result<Image, IoError> {
    use ::exr::prelude::{read, ReadChannels, ReadLayers};
    use std::io::Cursor;
    let meta = crate::guarded(path, "OpenEXR header reader (exr crate)", || {
        ::exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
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
                |res, _| Image {
                    width: res.0,
                    height: res.1,
                    pixels: vec![[0.0; 3]; res.0 * res.1],
                },
                |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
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
