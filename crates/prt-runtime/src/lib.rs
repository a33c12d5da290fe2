//! The run-time side of a prtbake bake, one source for every consumer: the shader functions
//! (GLSL, HLSL, WGSL: SH basis, the dot product `Σ_i T_i L_i`, the light rotation of `prtbake
//! render --rotate-light`), the MaterialX library of the same dot product, and the probe's SH in
//! the layouts engines take (three.js `SphericalHarmonics3`, Unity `SHAr..SHC`, raw). The
//! conventions are docs/runtime.md's.

pub mod basis;
pub mod engines;
pub mod mtlx;
pub mod rotation;
pub mod shader;

/// The shipped files, embedded (their paths under `crates/prt-runtime/` are stable).
pub mod shipped {
    pub const GLSL: &str = include_str!("../shaders/prt_runtime.glsl");
    pub const HLSL: &str = include_str!("../shaders/prt_runtime.hlsl");
    pub const WGSL: &str = include_str!("../shaders/prt_runtime.wgsl");
    /// The MaterialX library ([`crate::mtlx`]).
    pub const MTLX: &str = include_str!("../mtlx/prt_transfer.mtlx");
    /// Its path under the crate folder.
    pub const MTLX_PATH: &str = "mtlx/prt_transfer.mtlx";
}
