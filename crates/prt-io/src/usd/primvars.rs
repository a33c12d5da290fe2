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
//! | `primvars:prt:transferError` | `float[]` | 1 | total error estimate of the diffuse transfer: noise (direct and bounce gather), gather discretisation bias and the solve's bound, `sqrt(noise² + bias² + solve²)` per coefficient, L2 norm over the coefficients, largest channel |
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
//! **Vector primvars**: the transfer again as `float4[]` `primvars:prt_transferV<k>` (grey) or
//! `prt_transferR|G|B<k>` (RGB), coefficients `4k..4k+3` zero-padded, elementSize 1, the same
//! interpolation (`usd/vector_primvars.rs`). Every baked prim's material also has a `mtlx` render
//! context (`usd/shading_mtlx.rs`).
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
//! **Per-texel transfer: shading.** A prim baked per texel carries a `texCoord2f[]
//! primvars:<uv>` UV set (in a self-contained stage; an override layer uses the asset's) and is
//! bound to a Material that reads the transfer textures:
//!
//! - The materials live under `def Scope "PrtBakeMaterials"`, a child of the layer's
//!   `defaultPrim` (in an override layer an `over` of the asset's default prim, so composition
//!   puts the scope under it and a reference to the asset brings the materials along), or at the
//!   root when there is no default prim or the default prim is itself a baked mesh. One
//!   `def Material "PrtTransfer_<prim name>"` per prim (`_2`, `_3`, ... appended when two baked
//!   prims share a name, in prim order).
//! - Inside: `def Shader "UV"` (`uniform token info:id = "UsdPrimvarReader_float2"`,
//!   `string inputs:varname` = the UV set's primvar name (string, as the Sdr definition of
//!   usd-core 26.x declares it), `float2 outputs:result`); one `def Shader "Tex<k>"` per RGBA
//!   file, k = 0, 1, ... (`info:id = "UsdUVTexture"`, `asset inputs:file`, `token
//!   inputs:sourceColorSpace = "raw"`, `token inputs:wrapS`/`wrapT = "clamp"`, `float outputs:r`,
//!   `g`, `b`, `a`: as many as the file feeds, `float2 inputs:st.connect` to the UV reader's
//!   result); `def Shader "Transfer"` with `uniform token info:id = "PrtBakeTransfer"` (the
//!   engines' contract), `int inputs:bands`, `asset inputs:full` (the multi-channel EXR with every
//!   coefficient, the error and the coverage mask), `asset inputs:glossy` (the glossy matrices'
//!   EXR, only when baked), `token inputs:kind` (`unshadowed`,
//!   `shadowed`, `interreflected`), `int2 inputs:resolution` (width, height in texels),
//!   `token outputs:surface`, and one `float inputs:<name>.connect` per transfer input fed by a
//!   file channel (the names and their meaning are the texture writer's; the files feed them in
//!   order, r, g, b, a). The Material's only output is the render-context output
//!   `token outputs:prtbake:surface.connect` to the Transfer shader: DCCs and renderers that do
//!   not know the `prtbake` context ignore the material.
//! - Binding: the prim gets `prepend apiSchemas = ["MaterialBindingAPI"]` and `rel
//!   material:binding:prtbake` (material purpose `prtbake`): `ComputeBoundMaterial(
//!   materialPurpose="prtbake")` finds it, and the asset's own `material:binding` (all-purpose,
//!   its look and albedo) stays what every other purpose resolves to; the override layer never
//!   touches it. usd-core 26.11 accepts the custom purpose (UsdValidation reports nothing for it).
//!   For a prim without a `prtbake` binding, `ComputeBoundMaterial(materialPurpose="prtbake")`
//!   falls back to the all-purpose material (USD's rule, seen in usd-core 26.11): engines take
//!   the material only when the returned relationship is `material:binding:prtbake`.
//! - Connections and the binding target are absolute paths. The asset must not have its own
//!   prim named `PrtBakeMaterials` under the default prim (the `def Scope` would compose with
//!   it); the writer refuses a baked prim of that name.
//! - `PrtBakeTransfer` is not a shader the Sdr registry knows, so the Transfer shader also
//!   says where its definition is: `uniform token info:implementationSource = "sourceAsset"`
//!   and `uniform asset info:prtbake:sourceAsset = @./PrtBakeTransfer.usda@`, the Sdr
//!   definition [`TRANSFER_SHADER_DEFINITION`] (the file `crates/prt-io/src/usd/
//!   PrtBakeTransfer.usda`), written beside the layer with the textures. UsdValidation
//!   (usd-core 26.11) is then clean with no registration: a shader whose implementation source
//!   is `id` must be found in the Sdr registry (`MissingShaderIdInRegistry` otherwise), one with
//!   a source asset is read from it. `info:id` stays authored: it is what engines dispatch on.
//!   (Registering the folder through `PXR_SDR_FS_PLUGIN_SEARCH_PATHS` with
//!   `PXR_SDR_FS_PLUGIN_ALLOWED_EXTS=usda` also makes the id known to Sdr.)
//!
//! **Rebakes.** When the input already carries prtbake's opinions (it is a bake's output or
//! sublayers one), an override layer replaces or blocks all of them (`usd/supersede.rs`): it
//! re-authors what it bakes (every field above), writes value blocks (`= None`) for earlier
//! `primvars:prt:*` it does not write and for earlier Transfer inputs, `.connect = None` for
//! earlier connections, `rel material:binding:prtbake = None` where this bake binds nothing,
//! and `over` prims with `active = false` for earlier material-scope prims it does not define
//! (texture readers `Tex<k>` beyond its own, materials of prims no longer baked per texel).
//! Readers see a blocked attribute as having no value. A self-contained output never carries
//! its input's prtbake data.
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

/// The scope (under the default prim) holding the transfer materials.
pub const MATERIAL_SCOPE: &str = "PrtBakeMaterials";
/// The transfer material's name is this prefix and the baked prim's name.
pub const MATERIAL_PREFIX: &str = "PrtTransfer_";
/// `info:id` of the shader whose inputs are the transfer textures' channels.
pub const TRANSFER_SHADER_ID: &str = "PrtBakeTransfer";
/// The Material output (render context `prtbake`) connected to the transfer shader.
pub const RENDER_CONTEXT_OUTPUT: &str = "outputs:prtbake:surface";
/// The material purpose of the binding (`rel material:binding:prtbake`).
pub const BINDING_PURPOSE: &str = "prtbake";
/// The Sdr shader definition of [`TRANSFER_SHADER_ID`] (a usda file the USD shader-definition
/// parser reads through the filesystem discovery plugin; its file name is the shader id).
pub const TRANSFER_SHADER_DEFINITION: &str = include_str!("PrtBakeTransfer.usda");
/// The file the writer of a textured layer puts [`TRANSFER_SHADER_DEFINITION`] in, beside the
/// layer: the Transfer shader's `info:prtbake:sourceAsset`.
pub const TRANSFER_SHADER_DEFINITION_FILE: &str = "PrtBakeTransfer.usda";
