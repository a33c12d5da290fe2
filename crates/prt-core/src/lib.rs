//! prt-core: spherical-harmonic (SH) math and precomputed radiance transfer (PRT).
//!
//! - [`sh`]: the real orthonormal SH basis (Condon-Shortley phase, index `l(l+1)+m`, z polar axis),
//!   projection, reconstruction, zonal harmonics, windowing and rotation.
//! - [`envmap`]: environment-map layouts (lat-long, cube, cross, angular map, mirror ball): texel
//!   <-> direction, texel solid angles, and their projection onto SH.
//! - [`bake`]: per-vertex diffuse and glossy transfer (shadows, interreflections), its plan and report.
//! - [`tracer`]: the `Tracer` trait the bake traces through, and its obvhs implementation.
//! - [`texture`]: texel-space geometry for texture baking: UV coverage and the surface point of
//!   each texel, gutter dilation, bilinear lookup (row 0 on top, index `j * W + i`).
#![forbid(unsafe_code)]

pub mod bake;
pub mod envmap;
pub mod preview;
pub mod sh;
pub mod texture;
pub mod tracer;
pub mod transfer;
