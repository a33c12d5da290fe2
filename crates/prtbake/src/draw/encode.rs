//! Image files: PNG (8-bit sRGB) and OpenEXR (32-bit float, lossless ZIP) encoders, and their
//! atomic writes.
//!
//! Every file is encoded into memory first and then written with
//! [`prt_io::output::write_atomic`], so an interrupted run never leaves a partial image.

use crate::draw::image::Rgb8;
use crate::error::CliError;
use prt_io::output::write_atomic;
use prt_io::texture::{encode_planes, ExrOptions};
use std::path::Path;

/// PNG bytes (8-bit RGB, sRGB chunk) of `img`.
pub fn encode_png(img: &Rgb8) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let (w, h) = (
        u32::try_from(img.width).map_err(|e| e.to_string())?,
        u32::try_from(img.height).map_err(|e| e.to_string())?,
    );
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(png::Compression::High);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(&img.data).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// Writes `img` as a PNG, atomically.
pub fn write_png(path: &Path, img: &Rgb8) -> Result<(), CliError> {
    let bytes = encode_png(img)
        .map_err(|e| CliError::Internal(format!("PNG encoding of {}: {e}", path.display())))?;
    Ok(write_atomic(path, &bytes)?)
}

/// OpenEXR bytes of an RGB float image (`width x height`, row 0 on top), 32-bit float channels,
/// lossless ZIP-16 compression so the values round-trip bit for bit (the one encoder,
/// [`prt_io::texture::encode_planes`], with the pictures' options).
pub fn encode_exr(width: usize, height: usize, pixels: &[[f32; 3]]) -> Result<Vec<u8>, String> {
    if pixels.len() != width * height {
        return Err(format!(
            "{} pixels for a {width}x{height} image",
            pixels.len()
        ));
    }
    let plane = |k: usize| pixels.iter().map(|c| c[k]).collect::<Vec<f32>>();
    let channels = vec![("R", plane(0)), ("G", plane(1)), ("B", plane(2))];
    encode_planes(width, height, channels, ExrOptions::PICTURE)
}

/// Writes an RGB float image as OpenEXR, atomically.
pub fn write_exr(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[[f32; 3]],
) -> Result<(), CliError> {
    let bytes = encode_exr(width, height, pixels)
        .map_err(|e| CliError::Internal(format!("EXR encoding of {}: {e}", path.display())))?;
    Ok(write_atomic(path, &bytes)?)
}

/// OpenEXR bytes of RGBA float pixels (`rgb` and coverage `alpha`), lossless ZIP (as
/// [`encode_exr`]).
pub fn encode_exr_rgba(
    width: usize,
    height: usize,
    rgb: &[[f32; 3]],
    alpha: &[f32],
) -> Result<Vec<u8>, String> {
    if rgb.len() != width * height || alpha.len() != rgb.len() {
        return Err(format!("{} pixels for a {width}x{height} image", rgb.len()));
    }
    let plane = |k: usize| rgb.iter().map(|c| c[k]).collect::<Vec<f32>>();
    let channels = vec![
        ("R", plane(0)),
        ("G", plane(1)),
        ("B", plane(2)),
        ("A", alpha.to_vec()),
    ];
    encode_planes(width, height, channels, ExrOptions::PICTURE)
}

/// PNG bytes of packed 8-bit RGB `data` (`width x height`) without colour-space chunk and with
/// the encoder's default compression: the charts' encoding.
pub fn encode_png_chart(width: u32, height: u32, data: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    w.write_image_data(data).map_err(|e| e.to_string())?;
    w.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_exr_round_trip_in_memory() {
        let mut img = Rgb8::filled(5, 3, [10, 20, 30]);
        img.blit(&[255, 0, 0], 1, 1, 4, 2);
        let bytes = encode_png(&img).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (5, 3));
        assert_eq!(&buf[..info.buffer_size()], &img.data[..]);
        assert_eq!(&buf[3 * 14..3 * 15], &[255, 0, 0]);

        let px: Vec<[f32; 3]> = (0..6).map(|i| [i as f32 * 0.1, -1.5, 1e9]).collect();
        let e = encode_exr(3, 2, &px).unwrap();
        let back = prt_io::probe::exr::read_exr_bytes(Path::new("mem.exr"), &e).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(back.pixels, px);
        assert!(encode_exr(3, 3, &px).is_err());
    }
}
