//! Embree 3 backend of prt-core's [`Tracer`](prt_core::tracer::Tracer), over our own
//! `embree3-sys` bindings.
//!
//! - [`Device`], [`Scene`], [`TriangleGeometry`]: RAII handles (released on drop), `Send + Sync`.
//!   Every Embree error, from `rtcGetDeviceError` or the device's error callback, comes back as an
//!   [`EmbreeError`].
//! - [`EmbreeTracer`]: the `Tracer`. Triangles are validated by prt-core's
//!   [`validate_triangles`](prt_core::tracer::validation::validate_triangles) (the same rule as obvhs:
//!   degenerate and invalid triangles are dropped, counted, never hit); the scene is built with
//!   `RTC_SCENE_FLAG_ROBUST` and rays carry mask `0xFFFFFFFF`.
//! - [`Kernel`]: the ray/triangle test. Default [`Kernel::Watertight`]: prt-core's watertight
//!   test in user-geometry callbacks over Embree's BVH (never leaks; the same hits as obvhs, bit
//!   for bit). [`Kernel::Embree`]: Embree's robust triangles, faster, but they lose a few rays in
//!   10^4 aimed exactly at a vertex. Both report equal-`t` ties as the smaller triangle id.
//! - [`denormals`]: Embree wants flush-to-zero and denormals-are-zero on every thread that
//!   traces; the tracer sets both for the duration of each query and batch and then restores
//!   the caller's MXCSR. Raw-API callers opt in with
//!   [`set_flush_denormals_on_this_thread`](denormals::set_flush_denormals_on_this_thread).
//!
//! `unsafe` lives here and in `embree3-sys` only; every block states why it is sound.
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod denormals;
mod device;
pub mod kernel;
mod scene;
mod tracer;

pub use device::{Device, EmbreeError};
pub use kernel::Kernel;
pub use scene::{BuildQuality, Scene, TriangleGeometry};
pub use tracer::{BatchMode, EmbreeTracer};
