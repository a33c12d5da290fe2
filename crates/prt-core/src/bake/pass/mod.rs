//! The per-point passes: each traces one point's rays and returns its estimate. `direct` (the
//! diffuse transfer and the point's bounce row), `glossy` (transfer matrices), `surface` (texels
//! and other surface points: a final gather over the solved transfer).

pub(crate) mod direct;
pub(crate) mod glossy;
pub(crate) mod surface;
