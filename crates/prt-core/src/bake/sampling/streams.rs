//! The sample streams of a point: every set of rays the bake draws for one point (or texel) has
//! its own stream id, hashed into the scramble seeds with `(seed, point, replicate)`
//! ([`super::scramble_seeds`]), so the sets are independent of each other and a new set never
//! shifts the samples of another. The ids are part of the output's bits: never renumber them.

/// One independent set of samples of a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Stream {
    /// The direct pass's cosine-weighted diffuse rays (and the bounce hits they record).
    Diffuse = 0,
    /// The glossy matrices' uniform hemisphere rays at bake points.
    Glossy = 1,
    /// The gather refinement's pilot rays.
    RefinePilot = 2,
    /// The rays that measure the distances at the refinement's probes.
    RefineProbe = 3,
    /// The final gather at the discretisation estimate's error probes.
    ErrorProbe = 4,
    /// The final gather at surface points (texels).
    Surface = 5,
    /// The glossy matrices' rays at surface points.
    SurfaceGlossy = 6,
}

impl Stream {
    /// The id hashed into the scramble seeds.
    pub const fn id(self) -> u32 {
        self as u32
    }
}
