//! prt-core: spherical-harmonic (SH) math and precomputed radiance transfer (PRT).
//!
//! - [`sh`]: the real orthonormal SH basis (Condon-Shortley phase, index `l(l+1)+m`, z polar axis),
//!   projection, reconstruction, zonal harmonics, windowing and rotation.
//! - [`envmap`]: environment-map layouts (lat-long, cube, cross, angular map, mirror ball): texel
//!   <-> direction, texel solid angles, and their projection onto SH.
//! - [`bake`]: per-vertex diffuse and glossy transfer (shadows, interreflections), its plan and report.
//! - [`tracer`]: the `Tracer` trait the bake traces through, and its obvhs implementation.
#![forbid(unsafe_code)]

pub mod bake;
pub mod envmap;
pub mod preview;
pub mod sh;
pub mod tracer;
