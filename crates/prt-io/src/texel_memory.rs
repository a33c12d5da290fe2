//! What a texture bake holds in memory ([`TextureMemory::of`]), from the asset's UV triangles and
//! the settings alone, before any texel is set up: so `--max-memory` can refuse a bake before
//! its texels are allocated.
//!
//! # What is unknown before rasterising
//! The number of covered texels `N` is only known after the coverage pass. It is bounded from
//! above per prim, without rasterising, by [`prt_core::texture::CoverageBound`] (UV area plus
//! the texels the triangles' edges cross, at most `W × H`): exact to a perimeter's worth of texels
//! for large charts, an overestimate for layouts of many sub-texel triangles.
//!
//! # The model (bytes; `T = W × H`, per prim `N` covered texels and `C` candidates)
//! - **Setup** ([`crate::asset_texels::texels`]), the largest prim, after the smaller ones'
//!   kept data: the rasteriser's candidates (`C` of [`CANDIDATE_BYTES`], plus the largest
//!   triangle's while they are gathered into one list), then the candidates, the mask (`T`) and
//!   the texels (`N` [`Texel`]s), then the texels next to the surface points and indices made
//!   from them.
//! - **Kept** through the bake: the surface points (`N` [`SurfacePoint`]s, the bake's), the
//!   texel indices (`4N`) and masks (`T` per prim).
//! - **Bake** (the final gather at the texels): what is kept, the output (`f32` transfer, noise
//!   and bias, `3 × channels × n²` per texel, and `2 × glossy × n²·n²` glossy matrices and their
//!   noise), and the larger of one block of `f64` estimates and the noise pooling (a copy of
//!   the noise, and [`POOL_SITE_BYTES`] of sites and grid per texel).
//! - **Writing** (per prim, after the bake has dropped its points): the output, the indices and
//!   masks, and the largest of: the planes (`P = 4T × (channels n² + 2)`, dilated one at a time:
//!   the gutter's mask and fronts) and the glossy planes (`G = 4T × (glossy n²·n² + 1)`) next to them,
//!   each RGBA shading file (4 planes copied and encoded), the transfer file (the planes and
//!   their encoding, at most the raw size: `2P + G`), the glossy file (`2G`).
//!
//! The peak is the largest phase; the caller adds what the process already holds (the probe,
//! the scene, the tracer) and the per-vertex bake's phases.

use crate::asset_texels::prim_uvs;
use crate::usd::Scene;
use prt_core::bake::{SurfacePoint, SURFACE_BLOCK};
use prt_core::texture::coverage::CANDIDATE_BYTES;
use prt_core::texture::{CoverageBound, Texel};
use serde::{Deserialize, Serialize};
use std::mem::size_of;

/// Bytes per texel of the noise pool's sites (`Option<(Vec3, Vec3)>`) and grid index (a `u32`
/// in a hashed cell's list, with the lists' slack).
pub const POOL_SITE_BYTES: u64 = 28 + 8;

/// What decides a texture bake's memory besides its coverage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextureLayout {
    pub width: u32,
    pub height: u32,
    /// Transfer channels (1 grey, 3 RGB) and coefficients per channel (`n²`).
    pub channels: usize,
    pub coefficients: usize,
    /// Glossy matrices per texel (0: no glossy).
    pub glossy_channels: usize,
}

/// A texture bake's expected memory at the peak of each phase, bytes (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TextureMemory {
    /// Covered texels of all prims, at most.
    pub texels: u64,
    /// The texel setup's peak.
    pub setup: u64,
    /// What the texels hold through the bake (surface points, indices, masks).
    pub kept: u64,
    /// The final gather's peak (kept, output, one block of estimates).
    pub bake: u64,
    /// The bake's per-texel output (held until the files are written).
    pub output: u64,
    /// Writing the files: output, indices and masks, one prim's planes and encoding.
    pub writing: u64,
    /// The largest phase.
    pub peak: u64,
}

/// The coverage bound of every prim of `scene` a texture bake gives texels (`skip` as
/// [`crate::asset_texels::texels`]), failing as it does on a prim without the UV set or a bad
/// size.
pub fn coverage_bounds(
    scene: &Scene,
    width: u32,
    height: u32,
    uv: &str,
    skip: impl Fn(usize) -> bool,
) -> Result<Vec<CoverageBound>, String> {
    let mut out = Vec::new();
    for (k, m) in scene.meshes.iter().enumerate() {
        if skip(k) {
            continue;
        }
        let uvs = prim_uvs(m, uv)?;
        out.push(
            CoverageBound::of(width, height, &uvs).map_err(|e| format!("prim {}: {e}", m.path))?,
        );
    }
    Ok(out)
}

impl TextureMemory {
    /// The model of the module docs for prims of coverage `prims`.
    pub fn of(prims: &[CoverageBound], t: &TextureLayout) -> Self {
        let tex = u64::from(t.width) * u64::from(t.height);
        let len = (t.channels * t.coefficients) as u64;
        let gl = (t.glossy_channels * t.coefficients * t.coefficients) as u64;
        let (cand, texel, point) = (
            CANDIDATE_BYTES as u64,
            size_of::<Texel>() as u64,
            size_of::<SurfacePoint>() as u64,
        );
        let n: u64 = prims.iter().map(|p| p.covered).sum();
        let kept_of = |p: &CoverageBound| p.covered * (point + 4) + tex;
        let kept: u64 = prims.iter().map(kept_of).sum();
        // Setup: prims in order, each after the earlier ones' kept data.
        let mut setup = 0;
        let mut before = 0;
        for p in prims {
            // The triangles' UVs and their per-triangle lists (headers).
            let tri = p.triangles * (24 + 32);
            let gather = cand * (p.candidates + p.largest_triangle) + tri;
            let reduce = cand * p.candidates + tex + texel * p.covered;
            let convert = texel * p.covered + kept_of(p);
            setup = setup.max(before + gather.max(reduce).max(convert));
            before += kept_of(p);
        }
        // Glossy matrices and their noise.
        let output = n * 4 * (3 * len + 2 * gl);
        let block = SURFACE_BLOCK as u64 * (8 * (3 * len + 2 * gl) + 4 * 24);
        // Pooling the noise: a copy of it (diffuse and glossy), the sites and the grid's index.
        let pool = n * (4 * (len + gl) + POOL_SITE_BYTES);
        let bake = kept + output + block.max(pool);
        let index_masks = kept - n * point;
        let largest = prims.iter().map(|p| p.covered).max().unwrap_or(0);
        let plane = 4 * tex;
        let planes = plane * (len + 2);
        let glossy = plane * if gl > 0 { gl + 1 } else { 0 };
        // The gutter's mask, front and next front (texel indices, 8 bytes each).
        let gutter = tex + 16 * largest;
        let write = [
            planes + glossy + gutter,
            planes + glossy + 2 * 4 * plane,
            2 * planes + glossy,
            2 * glossy,
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let writing = if prims.is_empty() {
            0
        } else {
            index_masks + output + write
        };
        TextureMemory {
            texels: n,
            setup,
            kept,
            bake,
            output,
            writing,
            peak: setup.max(bake).max(writing),
        }
    }

    /// The phase with the largest figure, for a refusal message.
    pub fn dominant(&self) -> &'static str {
        if self.peak == self.setup {
            "the texel setup"
        } else if self.peak == self.writing {
            "writing the textures"
        } else {
            "the texels' final gather"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side: u32, prims: usize) -> Vec<CoverageBound> {
        let t = u64::from(side) * u64::from(side);
        vec![
            CoverageBound {
                texels: t,
                triangles: 2,
                candidates: t,
                largest_triangle: t / 2,
                covered: t,
            };
            prims
        ]
    }

    const LAYOUT: TextureLayout = TextureLayout {
        width: 0,
        height: 0,
        channels: 1,
        coefficients: 9,
        glossy_channels: 0,
    };

    #[test]
    fn texel_part_scales_with_the_texels_as_the_formula_says() {
        // A fully covered square: every phase is linear in T = side² (plus a fixed block of
        // estimates in the bake), with the per-texel bytes the model's docs give.
        let (cand, texel, point) = (
            CANDIDATE_BYTES as u64,
            size_of::<Texel>() as u64,
            size_of::<SurfacePoint>() as u64,
        );
        for side in [256u32, 1024, 4096, 8192] {
            let t = u64::from(side).pow(2);
            let l = TextureLayout {
                width: side,
                height: side,
                ..LAYOUT
            };
            let m = TextureMemory::of(&square(side, 1), &l);
            assert_eq!(m.texels, t);
            assert_eq!(m.kept, t * (point + 4 + 1));
            // Gathering the candidates (two triangles' UVs and lists of 56 bytes), reducing them
            // to texels next to the mask, converting the texels to points and indices.
            let gather = cand * (t + t / 2) + 2 * 56;
            let reduce = (cand + 1 + texel) * t;
            let convert = (texel + point + 5) * t;
            assert_eq!(m.setup, gather.max(reduce).max(convert), "{side}");
            // Output: transfer, noise, bias of 9 f32 each; writing: 11 planes and their encoding.
            assert_eq!(m.output, t * 4 * 27);
            assert_eq!(m.writing, 5 * t + m.output + 2 * 4 * t * 11);
            assert_eq!(m.peak, m.setup.max(m.bake).max(m.writing));
            // Two prims of the same texture hold twice as much but peak once in the setup.
            let two = TextureMemory::of(&square(side, 2), &l);
            assert_eq!(two.kept, 2 * m.kept);
            assert_eq!(two.setup, m.kept + m.setup);
        }
        // Doubling the side quadruples every per-texel phase (the block is fixed).
        let at = |s: u32| {
            TextureMemory::of(
                &square(s, 1),
                &TextureLayout {
                    width: s,
                    height: s,
                    ..LAYOUT
                },
            )
        };
        assert_eq!(at(8192).setup, 4 * at(4096).setup);
        assert_eq!(at(8192).writing, 4 * at(4096).writing);
    }

    #[test]
    fn glossy_adds_its_planes_and_output() {
        let l = TextureLayout {
            width: 1024,
            height: 1024,
            glossy_channels: 1,
            ..LAYOUT
        };
        let t = 1024u64 * 1024;
        let m = TextureMemory::of(&square(1024, 1), &l);
        // Transfer, noise, bias; the glossy matrices and their noise.
        assert_eq!(m.output, t * 4 * (27 + 2 * 81));
        // The glossy file: the 81 glossy planes, its error plane, and their encoding.
        assert_eq!(m.writing, 5 * t + m.output + 2 * 4 * t * 82);
        assert_eq!(m.dominant(), "writing the textures");
    }
}
