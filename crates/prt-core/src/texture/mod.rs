//! Texel-space geometry for baking transfer into textures: which texels a mesh's UV layout
//! covers and where on the surface each one samples ([`coverage`]), the gutter that pads charts
//! for filtering ([`gutter`]), the bilinear lookup that reads the result back ([`mod@bilinear`]),
//! and an upper bound on the coverage computed without rasterising ([`bound`]).
//! Pure geometry: no I/O, no tracing.
//!
//! # Conventions (a contract: the baker, the EXR writer and the renderer all rely on it)
//!
//! - **Texture.** `W × H` texels. Texel `(i, j)` is column `i` (`0..W`, left to right) and row
//!   `j` (`0..H`), **row 0 at the top** of the image (OpenEXR / PNG scanline order), so `v = 1`
//!   is row 0. Texels are stored and indexed `j * W + i` ([`texel_index`]).
//! - **Footprint.** Texel `(i, j)` covers `u ∈ [i/W, (i+1)/W]`, `v ∈ [1 - (j+1)/H, 1 - j/H]`;
//!   its centre is `((i + ½)/W, 1 - (j + ½)/H)` ([`texel_centre_uv`]).
//! - **Texel coordinates.** Internally a UV point maps to `(x, y) = (u W, (1 - v) H)`, in which
//!   texel `(i, j)` is the unit square `[i, i+1] × [j, j+1]`: areas there are fractions of a
//!   texel. For `f32` UVs and sides up to [`MAX_SIDE`], `u W` is exact in `f64`, and so is
//!   `(1 - v) H` for `v` in `[0, 1]` (unless `0 < v < 2^-29`, where `1 - v` rounds by < 1e-16).
//! - **No wrapping.** UVs outside `[0, 1]` are neither wrapped nor clamped by the coverage pass:
//!   the parts of a triangle outside the texture cover nothing and the triangle is counted in
//!   [`TexelStats::outside_uvs`]. The bilinear lookup clamps to the edge texels.
//! - **Multi-channel images** are texel-major: texel `k`'s `channels` values are
//!   `values[k * channels .. (k + 1) * channels]`.
//!
//! # Limits
//!
//! At most [`MAX_SIDE`] texels per side and [`MAX_TEXELS`] texels in all; larger sizes are refused
//! before anything is allocated ([`TextureError::TooLarge`]).

pub mod bilinear;
pub mod bound;
mod clip;
pub mod coverage;
pub mod gutter;

pub use bilinear::{bilinear, bilinear_into, Bilinear};
pub use bound::CoverageBound;
pub use coverage::{Texel, TexelMap, TexelStats};
pub use gutter::dilate;

/// Largest accepted texture side, in texels.
pub const MAX_SIDE: u32 = 16_384;
/// Largest accepted texel count `W × H` (`2^28`, a 16384² texture).
pub const MAX_TEXELS: u64 = 1 << 28;

/// Errors of the texture-space routines. Each says which argument was wrong and how.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TextureError {
    /// A zero width or height.
    #[error("texture size {width}x{height}: width and height must be at least 1 texel")]
    EmptySize { width: u32, height: u32 },
    /// A side above [`MAX_SIDE`] or more than [`MAX_TEXELS`] texels.
    #[error(
        "texture size {width}x{height} is too large: at most {MAX_SIDE} texels per side and \
         2^28 texels in all"
    )]
    TooLarge { width: u32, height: u32 },
    /// No UV triangles to rasterise.
    #[error("no triangle UVs: a texel map needs at least one UV triangle")]
    NoTriangles,
    /// More triangles than a `u32` triangle index can name.
    #[error("{0} UV triangles: at most 2^32 - 1 are supported")]
    TooManyTriangles(usize),
    /// A NaN or infinite texture coordinate.
    #[error("triangle #{triangle} vertex {vertex} has a non-finite UV {uv:?}")]
    NonFiniteUv {
        triangle: usize,
        vertex: usize,
        uv: [f32; 2],
    },
    /// A NaN or infinite lookup position.
    #[error("bilinear lookup at non-finite UV {0:?}")]
    NonFiniteLookup([f64; 2]),
    /// Zero channels per texel.
    #[error("{0}: channels must be at least 1")]
    ZeroChannels(&'static str),
    /// A mask, value or output slice of the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    BadLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// `texels × channels` does not fit in memory addresses.
    #[error("{texels} texels x {channels} channels overflows the address space")]
    ValuesTooLarge { texels: usize, channels: usize },
}

/// Checks a texture size against the limits and returns its texel count `W × H`.
pub fn texel_count(width: u32, height: u32) -> Result<usize, TextureError> {
    if width == 0 || height == 0 {
        return Err(TextureError::EmptySize { width, height });
    }
    if width > MAX_SIDE || height > MAX_SIDE || u64::from(width) * u64::from(height) > MAX_TEXELS {
        return Err(TextureError::TooLarge { width, height });
    }
    // ≤ 2^28, which fits a usize on every supported target.
    Ok(width as usize * height as usize)
}

/// Storage index `j * W + i` of texel column `i`, row `j` (row 0 on top).
pub const fn texel_index(width: u32, i: u32, j: u32) -> usize {
    j as usize * width as usize + i as usize
}

/// UV of the centre of texel `(i, j)`: `((i + ½)/W, 1 - (j + ½)/H)`.
pub fn texel_centre_uv(width: u32, height: u32, i: u32, j: u32) -> [f64; 2] {
    [
        (f64::from(i) + 0.5) / f64::from(width),
        1.0 - (f64::from(j) + 0.5) / f64::from(height),
    ]
}

/// Checks a texel-major value slice (`texels × channels`) and returns its expected length.
pub(crate) fn check_values(
    what: &'static str,
    texels: usize,
    channels: usize,
    got: usize,
) -> Result<usize, TextureError> {
    if channels == 0 {
        return Err(TextureError::ZeroChannels(what));
    }
    let expected = texels
        .checked_mul(channels)
        .ok_or(TextureError::ValuesTooLarge { texels, channels })?;
    if got != expected {
        return Err(TextureError::BadLength {
            what,
            expected,
            got,
        });
    }
    Ok(expected)
}

/// A texel value type the gutter and the lookup accept (`f32` for images, `f64` for
/// accumulation). Arithmetic is done in `f64`.
pub trait TexelValue: Copy + Send + Sync + 'static {
    /// The value widened to `f64`.
    fn to_f64(self) -> f64;
    /// The value of `v` in this type (rounded for `f32`).
    fn from_f64(v: f64) -> Self;
}

impl TexelValue for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl TexelValue for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(v: f64) -> Self {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_size_limits() {
        assert_eq!(texel_count(3, 2), Ok(6));
        assert_eq!(texel_count(MAX_SIDE, MAX_SIDE), Ok(1 << 28));
        assert_eq!(
            texel_count(0, 4),
            Err(TextureError::EmptySize {
                width: 0,
                height: 4
            })
        );
        assert_eq!(
            texel_count(4, 0),
            Err(TextureError::EmptySize {
                width: 4,
                height: 0
            })
        );
        assert_eq!(
            texel_count(MAX_SIDE + 1, 1),
            Err(TextureError::TooLarge {
                width: MAX_SIDE + 1,
                height: 1
            })
        );
        assert_eq!(
            texel_count(1, u32::MAX),
            Err(TextureError::TooLarge {
                width: 1,
                height: u32::MAX
            })
        );
    }

    #[test]
    fn texel_centre_and_index_follow_top_row_first() {
        // 4x2: texel (0, 0) is the top-left one, centred at u = 1/8, v = 3/4.
        assert_eq!(texel_centre_uv(4, 2, 0, 0), [0.125, 0.75]);
        assert_eq!(texel_centre_uv(4, 2, 3, 1), [0.875, 0.25]);
        assert_eq!(texel_index(4, 3, 1), 7);
    }

    #[test]
    fn value_slices_are_checked() {
        assert_eq!(check_values("v", 4, 3, 12), Ok(12));
        assert_eq!(
            check_values("v", 4, 3, 11),
            Err(TextureError::BadLength {
                what: "v",
                expected: 12,
                got: 11
            })
        );
        assert_eq!(
            check_values("v", 4, 0, 0),
            Err(TextureError::ZeroChannels("v"))
        );
        assert_eq!(
            check_values("v", usize::MAX, 2, 0),
            Err(TextureError::ValuesTooLarge {
                texels: usize::MAX,
                channels: 2
            })
        );
    }
}
