//! The bounce gather: where a ray's hit reads the transfer. `hit` (packed hits and their
//! interpolation), `mesh` (the gather mesh: the asset's triangles, subdivided where a coarse
//! receiver needs it), `refine` (which triangles to subdivide, decided by a pilot), `grow` (the
//! subdivision) and `distance` (the harmonic-mean distance that decides it).

pub(crate) mod bary;
pub(crate) mod distance;
pub(crate) mod grow;
pub(crate) mod hit;
pub(crate) mod mesh;
pub mod refine;
