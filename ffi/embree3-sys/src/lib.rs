//! Raw bindings to Embree 3 (`<embree3/rtcore.h>`, tested against Debian 12's 3.13.5), generated
//! by bindgen at build time. Only the `rtc*` functions and `RTC*` types and constants.
//!
//! - Enums are newtypes (`RTCError(pub u32)` with associated constants), never Rust enums:
//!   a value the header does not list stays representable. `RTC*Flags` types support `|`.
//! - Two things bindgen cannot produce are written here: the `RTC_INVALID_GEOMETRY_ID` cast macro
//!   and the inline `rtcInitIntersectContext` (no symbol in the library).
//! - Ray masks are compiled into the Debian build: set `mask = 0xFFFFFFFF` (0 misses everything).
//! - `RTCRay`, `RTCHit`, `RTCRayHit` are 16-byte aligned, `RTCRay8`/`RTCHit8` 32, `*16` 64; the
//!   Rust types carry the same `#[repr(align)]`, so values on the stack or in a `Vec` are aligned.
//!
//! The safe API is the `prt-embree` crate.

#![warn(clippy::undocumented_unsafe_blocks)]

/// What bindgen generates from the header, unedited (so its lints are allowed: it is not ours to
/// restyle, and its own `unsafe` blocks carry no SAFETY comments).
#[allow(non_upper_case_globals, non_camel_case_types, non_snake_case)]
#[allow(clippy::all, clippy::undocumented_unsafe_blocks)]
mod bindings {
    include!(concat!(env!("OUT_DIR"), "/bindings.rs"));
}
pub use bindings::*;

/// `RTC_INVALID_GEOMETRY_ID`, `((unsigned int)-1)` in `rtcore_common.h`: the geometry id of a miss.
pub const RTC_INVALID_GEOMETRY_ID: u32 = u32::MAX;

/// The header's inline `rtcInitIntersectContext`, as a constructor: incoherent rays, no filter,
/// an empty instance stack (every `instID` invalid).
pub fn rtc_intersect_context() -> RTCIntersectContext {
    // SAFETY: RTCIntersectContext is plain data (integers, floats, an `Option<fn>`), for which
    // all-zero bytes are a valid value (`None` for the filter); zero is what the C helper leaves in
    // the optional fields (instStackSize, minWidthDistanceFactor) its configuration compiles in.
    let mut c: RTCIntersectContext = unsafe { std::mem::zeroed() };
    c.flags = RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    c.filter = None;
    for id in c.instID.iter_mut() {
        *id = RTC_INVALID_GEOMETRY_ID;
    }
    c
}

/// The header's inline `rtcInitIntersectContext`, same name and signature.
///
/// # Safety
/// `context` must be valid for writes of one `RTCIntersectContext`.
#[allow(non_snake_case)]
pub unsafe fn rtcInitIntersectContext(context: *mut RTCIntersectContext) {
    // SAFETY: the caller guarantees `context` is writable; `write` does not read the old value.
    unsafe { context.write(rtc_intersect_context()) };
}
