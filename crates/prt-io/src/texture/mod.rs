//! Texture images: OpenEXR output of texture-space data, OpenEXR reading, and albedo textures.
//!
//! - [`exr_write`]: [`write_exr`] writes named f32 channels to one scanline, ZIP-compressed
//!   OpenEXR file, atomically ([`crate::output::write_atomic`]); [`write_rgba_exr`] writes 1 to 4
//!   plain channels named `R`, `G`, `B`, `A`, the channels `UsdUVTexture` reads.
//! - [`exr_read`]: [`read_exr_channels`] reads every channel of an OpenEXR file (f16, f32 and u32
//!   samples, scanline or tiled, largest MIP level) as f32 planes.
//! - [`image`]: [`TextureImage`], albedo textures read from `.exr`, `.png` (pure Rust) or, with the
//!   `oiio` feature, anything OpenImageIO reads, in the colour space the material asks for
//!   ([`ColorSpace`]), and sampled bilinearly with `UsdUVTexture`'s conventions ([`Wrap`]).
//! - [`transfer_files`]: the files of a texture bake (one multi-channel EXR per prim, and the
//!   plain RGB/RGBA EXRs USD shading reads) and the [`crate::usd::write::TextureBinding`] that
//!   wires them into the USD output.
//!
//! # Conventions (all three modules)
//!
//! A texel is addressed by column `i` (left to right) and row `j` (top to bottom): row 0 is the
//! top of the image, the first scanline of the file. A plane of one channel is stored texel-major,
//! `values[j * width + i]`. In texture coordinates `(u, v)` (USD's `st`), `(0, 0)` is the
//! bottom-left corner of the image and `(1, 1)` the top-right, so `v = 1` is the top edge of row 0
//! and texel `(i, j)` has its centre at `u = (i + 0.5) / width`, `v = 1 - (j + 0.5) / height`.
//!
//! OpenEXR stores channels sorted by name (the file format requires it), so the order of the
//! channels given to the writer is not kept: readers look channels up by name
//! ([`ExrChannels::get`]). Names may contain dots, the OpenEXR layer convention
//! (`transfer.c0.R` is channel `R` of layer `transfer.c0`).

pub mod exr_read;
pub mod exr_write;
pub mod image;
pub mod transfer_files;

pub use exr_read::{read_exr_channels, read_exr_channels_bytes, ExrChannels};
pub use exr_write::{
    encode_exr, encode_planes, encode_rgba_exr, write_exr, write_exr_owned, write_rgba_exr,
    ExrBlocks, ExrOptions,
};
pub use image::{read_texture_bytes, read_texture_image, ColorSpace, TextureImage, Wrap};
