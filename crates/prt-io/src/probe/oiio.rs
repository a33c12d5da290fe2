//! Reading images through OpenImageIO (feature `oiio`): the safe wrapper over `oiio-sys`.
//!
//! This is the only module of prt-io with `unsafe` code (the crate denies it elsewhere): every
//! block calls one shim function whose contract is stated in `ffi/oiio-sys/shim/oiio_shim.h`
//! (no exception crosses the boundary, failures leave a thread-local message, reads are bounded
//! by the length passed in).
//!
//! [`read`] returns subimage 0, MIP level 0 (the full-resolution level of a tiled, mipmapped
//! `.tx`) as float RGB: three-or-more-channel images keep channels 0..3 (alpha and the rest are
//! dropped), one- and two-channel (grey, grey + alpha) images replicate channel 0. OIIO's
//! `read_image` converts to float without any colour conversion, so images whose
//! `oiio:ColorSpace` says sRGB (8-bit PNG and JPEG) are linearised here with the sRGB transfer
//! function (IEC 61966-2-1). [`read_raw_channels`] reads up to a given number of channels as
//! stored, without colour conversion (textures, whose colour space the material decides). The
//! dimensions are checked against [`MAX_TEXELS`] before anything is allocated.
#![allow(unsafe_code)]

use super::{Image, MAX_TEXELS};
use crate::IoError;
use oiio_sys as sys;
use std::ffi::{CStr, CString};
use std::path::Path;

/// What the header says (subimage 0, MIP level 0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    pub width: usize,
    pub height: usize,
    pub nchannels: usize,
    pub subimages: usize,
    pub miplevels: usize,
    pub tiled: bool,
    /// `oiio:sampleborder`: 1 when edge texels sit on the poles of a lat-long map.
    pub sampleborder: i32,
    /// `oiio:ColorSpace` ("" if absent).
    pub colorspace: String,
}

/// An open file; closed on drop.
struct Input(*mut sys::OiioShimInput);

impl Drop for Input {
    fn drop(&mut self) {
        // SAFETY: self.0 came from oiio_shim_open, is non-null, and is closed exactly once here.
        unsafe { sys::oiio_shim_close(self.0) }
    }
}

fn last_error() -> String {
    // SAFETY: the shim returns a NUL-terminated thread-local string that stays valid until the next
    // shim call on this thread; it is copied before any other call.
    let msg = unsafe { CStr::from_ptr(sys::oiio_shim_last_error()) };
    let s = msg.to_string_lossy().trim().to_string();
    if s.is_empty() {
        "OpenImageIO failed without a message".into()
    } else {
        s
    }
}

impl Input {
    fn open(path: &Path) -> Result<Input, IoError> {
        let bytes = path
            .to_str()
            .ok_or_else(|| IoError::input(path, "path is not valid UTF-8"))?;
        let c =
            CString::new(bytes).map_err(|_| IoError::input(path, "path contains a NUL byte"))?;
        // SAFETY: c is a valid NUL-terminated string for the duration of the call.
        let p = unsafe { sys::oiio_shim_open(c.as_ptr()) };
        if p.is_null() {
            Err(IoError::input(path, last_error()))
        } else {
            Ok(Input(p))
        }
    }

    fn header(&self, path: &Path) -> Result<Header, IoError> {
        let mut s = sys::OiioShimSpec {
            width: 0,
            height: 0,
            depth: 0,
            nchannels: 0,
            subimages: 0,
            miplevels: 0,
            tiled: 0,
            sampleborder: 0,
            bits_per_sample: 0,
        };
        // SAFETY: self.0 is a live handle and &mut s a valid OiioShimSpec.
        if unsafe { sys::oiio_shim_spec(self.0, &mut s) } != 1 {
            return Err(IoError::input(path, last_error()));
        }
        let mut buf = [0u8; 256];
        // SAFETY: buf holds buf.len() bytes; the shim writes at most that many, NUL included.
        let n = unsafe { sys::oiio_shim_colorspace(self.0, buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            return Err(IoError::input(path, last_error()));
        }
        let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
        let colorspace = String::from_utf8_lossy(&buf[..end]).into_owned();
        let dim = |v: i32, what: &str| {
            usize::try_from(v)
                .ok()
                .filter(|&v| v > 0)
                .ok_or_else(|| IoError::input(path, format!("header has {what} {v}")))
        };
        if s.depth != 1 {
            return Err(IoError::input(
                path,
                format!("a volume image (depth {}) is not a probe", s.depth),
            ));
        }
        Ok(Header {
            width: dim(s.width, "width")?,
            height: dim(s.height, "height")?,
            nchannels: dim(s.nchannels, "channel count")?,
            subimages: dim(s.subimages, "subimage count")?,
            miplevels: dim(s.miplevels, "MIP level count")?,
            tiled: s.tiled != 0,
            sampleborder: s.sampleborder,
            colorspace,
        })
    }
}

/// Reads the header only.
pub fn read_header(path: &Path) -> Result<Header, IoError> {
    Input::open(path)?.header(path)
}

/// Reads subimage 0, MIP level 0 as linear float RGB (module docs), with its header.
pub fn read(path: &Path) -> Result<(Image, Header), IoError> {
    let input = Input::open(path)?;
    let h = input.header(path)?;
    let nch = if h.nchannels >= 3 { 3 } else { 1 };
    let buf = read_float(&input, path, &h, nch)?;
    drop(input);
    let srgb = h.colorspace.eq_ignore_ascii_case("srgb");
    let lin = |v: f32| if srgb { srgb_to_linear(v) } else { v };
    let pixels = if nch == 3 {
        buf.chunks_exact(3)
            .map(|p| [lin(p[0]), lin(p[1]), lin(p[2])])
            .collect()
    } else {
        buf.iter().map(|&g| [lin(g); 3]).collect()
    };
    Ok((
        Image {
            width: h.width,
            height: h.height,
            pixels,
        },
        h,
    ))
}

/// Reads channels `0..min(nchannels, max_channels)` of subimage 0, MIP level 0 as float,
/// interleaved, row 0 on top, as stored: no colour conversion (unlike [`read`]), for textures whose
/// colour space the caller decides (from [`Header::colorspace`] or the material). Returns the
/// values, the channel count read and the header.
pub fn read_raw_channels(
    path: &Path,
    max_channels: usize,
) -> Result<(Vec<f32>, usize, Header), IoError> {
    let input = Input::open(path)?;
    let h = input.header(path)?;
    let nch = h.nchannels.min(max_channels.max(1));
    let buf = read_float(&input, path, &h, nch)?;
    Ok((buf, nch, h))
}

/// Reads channels `0..nch` of an open file as float after checking the size against
/// [`MAX_TEXELS`] and allocating fallibly.
fn read_float(input: &Input, path: &Path, h: &Header, nch: usize) -> Result<Vec<f32>, IoError> {
    let texels = h.width as u64 * h.height as u64;
    if texels > MAX_TEXELS {
        return Err(IoError::input(
            path,
            format!(
                "image size {}x{} exceeds the limit of {MAX_TEXELS} texels",
                h.width, h.height
            ),
        ));
    }
    let len = h.width * h.height * nch;
    let mut buf: Vec<f32> = Vec::new();
    buf.try_reserve_exact(len)
        .map_err(|_| IoError::input(path, format!("cannot allocate {len} floats")))?;
    buf.resize(len, 0.0);
    // SAFETY: input.0 is live; buf holds exactly `len` floats, which the shim checks against
    // width * height * nch before reading and never exceeds.
    let ok =
        unsafe { sys::oiio_shim_read_float(input.0, 0, nch as i32, buf.as_mut_ptr(), buf.len()) };
    if ok != 1 {
        return Err(IoError::input(path, last_error()));
    }
    Ok(buf)
}

/// The sRGB electro-optical transfer function (IEC 61966-2-1), in f64 and rounded once.
/// Non-finite and negative values pass through unchanged for the bad-pixel policy to see.
pub fn srgb_to_linear(v: f32) -> f32 {
    let x = f64::from(v);
    if !x.is_finite() || x <= 0.0 {
        return v;
    }
    let y = if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    };
    y as f32
}
