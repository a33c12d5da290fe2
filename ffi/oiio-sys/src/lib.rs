//! Raw FFI bindings to `shim/oiio_shim.h`, a small C interface over OpenImageIO 2.4 compiled as
//! C++17 by `build.rs` and linked against the system OpenImageIO (pkg-config `OpenImageIO`).
//!
//! Contract of the shim (see the header): no C++ exception crosses the boundary; failures return
//! 0 / NULL / -1 and leave a message readable with [`oiio_shim_last_error`] on the same thread.
//! `oiio_shim_read_float` never writes past the `len` floats it is given. Pixel values come as
//! stored (8-bit sRGB is *not* linearised). A safe wrapper lives in `prt-io` (feature `oiio`).
#![no_std]
#![warn(clippy::undocumented_unsafe_blocks)]

/// What bindgen generates from the shim's header, unedited (its lints are allowed: generated code).
#[allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]
#[allow(clippy::all, clippy::undocumented_unsafe_blocks)]
mod bindings {
    include!(concat!(env!("OUT_DIR"), "/bindings.rs"));
}
pub use bindings::*;
