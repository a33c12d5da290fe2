//! The USD output contract: what a layer written by [`super::write`] holds and what engines (and
//! [`super::prt_read`]) read. The names and strings below are that contract; changing one breaks
//! every reader.
//!
//! **Layer.** By default, for a USD asset, the output is an *override layer*: its `subLayers` is
//! the source asset (path relative to the output's folder), it copies the source's `upAxis`,
//! `metersPerUnit` and `defaultPrim`, and it holds only `over` prims at the original mesh prim
//! paths carrying the primvars below; points and topology come from the source. Flattened (the
//! CLI's `--flatten`), and for non-USD inputs (OBJ, OFF, PLY: one mesh at `/Root/Mesh`), the output is a self-contained
//! stage: `def Xform` ancestors without transforms and `def Mesh` prims with `points` (in stage
//! space, the source's transforms applied), `faceVertexCounts`, `faceVertexIndices`,
//! `subdivisionScheme = "none"`, `normals` where the source had them, and the primvars.
//!
//! **Primvars** (on every baked mesh prim):
//!
//! | attribute | type | elementSize | meaning |
//! |---|---|---|---|
//! | `primvars:prt:transfer` | `float[]` (grey albedo) or `float3[]` (RGB, one triple per coefficient) | n² | diffuse transfer vector |
//! | `primvars:prt:transferMatrix` | `float[]` (or `float3[]` for RGB interreflected glossy) | n⁴ | glossy transfer matrix, row-major, rows = exit (out) coefficient, columns = incident (in) coefficient |
//! | `primvars:prt:transferError` | `float[]` | 1 | total error estimate of the diffuse transfer: noise (direct and bounce gather) and gather discretisation bias, `sqrt(noise² + bias²)` per coefficient, L2 norm over the coefficients, largest channel |
//!
//! n is the band count (l = 0..n-1). Interpolation is `vertex` (one element per point, array
//! length = points x elementSize) unless the prim has split vertices (faceVarying or uniform
//! normals that differ at a vertex, or per-face albedo), in which case all three primvars are
//! `faceVarying`: one element per original face-vertex, in `faceVertexIndices` order (length =
//! face-vertices x elementSize). A coefficient vector is indexed i = l(l+1)+m.
//!
//! Exit radiance for SH lighting L (same basis, frame and band count) is `sum_i T_i L_i`
//! (per channel for `float3[]`); with a glossy matrix M the exit radiance coefficients are
//! `M L` (then evaluate the BRDF-convolved result in the view direction).
//!
//! **customData** on each primvar: `int bands`, `string basis = "real orthonormal SH,
//! Condon-Shortley phase, index l(l+1)+m"`, `string kind` (`unshadowed`, `shadowed`,
//! `interreflected`), `string frame = "asset space, z polar axis"` (stage space after the prim's
//! transforms; the basis's polar axis is +z whatever the stage's `upAxis`, which is copied as
//! authored), `string channels` (`grey` or `rgb`), `string quantity` (what the primvar holds, in
//! words); and `elementSize`, `interpolation`.
//!
//! **customLayerData**: `string "prtbake:version"`, `string "prtbake:asset"`, `string
//! "prtbake:settings"` (the bake plan as JSON), `string "prtbake:report"` (timings, rays, error
//! figures as JSON), `int "prtbake:seed"`, `double "prtbake:seconds"`, `int64 "prtbake:rays"`,
//! `double "prtbake:maxStandardError"`.
//!
//! Floats are the shortest form that reads back to the same f32; no value is non-finite.

/// Primvar interpolation of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Vertex,
    FaceVarying,
}

impl Interpolation {
    pub fn token(self) -> &'static str {
        match self {
            Interpolation::Vertex => "vertex",
            Interpolation::FaceVarying => "faceVarying",
        }
    }
}

/// The diffuse transfer vector primvar (elementSize n²).
pub const TRANSFER: &str = "primvars:prt:transfer";
/// The glossy transfer matrix primvar (elementSize n⁴, row-major, out x in).
pub const TRANSFER_MATRIX: &str = "primvars:prt:transferMatrix";
/// The standard error primvar of the diffuse transfer (elementSize 1).
pub const TRANSFER_ERROR: &str = "primvars:prt:transferError";

/// The basis description written in customData (fixed by the contract).
pub const BASIS: &str = "real orthonormal SH, Condon-Shortley phase, index l(l+1)+m";
/// The frame description written in customData (fixed by the contract).
pub const FRAME: &str = "asset space, z polar axis";
