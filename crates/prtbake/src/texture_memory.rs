//! The memory check of a texture bake (`--texture-size`), made before any texel is allocated:
//! the model of [`prt_io::texel_memory`] over the prims' coverage bounds (from their UV
//! triangles alone), added to what the process holds when it is made (probe, scene, tracer),
//! against `--max-memory` (by default the memory available). Logged as the plan's `texture`
//! line; refused with the bake's budget error (exit 4) naming the phase that dominates.

use crate::args::{BakeArgs, TextureSize};
use crate::error::CliError;
use crate::log;
use prt_core::bake::{BakeMesh, BakeSettings, Bounces, TransferKind};
use prt_io::texel_memory::{self, TextureLayout, TextureMemory};
use prt_io::usd;
use std::path::Path;

/// A texture bake's expected memory, and the process's resident set when it was estimated.
#[derive(Debug, Clone, Copy)]
pub struct TextureBudget {
    pub memory: TextureMemory,
    pub resident: u64,
}

impl TextureBudget {
    /// The process's expected peak in the texture phases (setup, final gather, writing).
    pub fn peak(&self) -> u64 {
        self.resident + self.memory.peak
    }
}

/// What the check needs to know of the bake.
pub struct TextureJob<'a> {
    pub args: &'a BakeArgs,
    pub scene: &'a usd::Scene,
    pub mesh: &'a BakeMesh,
    pub settings: &'a BakeSettings,
    pub size: TextureSize,
    pub asset_path: &'a Path,
}

/// The bake's limit and where it comes from (`--max-memory`, else the memory available; 0 when
/// unknown: no limit).
pub fn limit(a: &BakeArgs) -> (u64, &'static str) {
    match a.max_memory {
        Some(m) => (m, "--max-memory"),
        None => (prt_core::bake::memory::available(), "available memory"),
    }
}

/// Estimates the texture part of the bake `j` (prims skipped as `skip`), logs it and refuses it
/// when the process would exceed the limit. Nothing per texel is allocated.
pub fn check(j: &TextureJob, skip: impl Fn(usize) -> bool) -> Result<TextureBudget, CliError> {
    let channels = if j.mesh.albedo().is_grey() { 1 } else { 3 };
    let s = j.settings;
    // As the plan decides: interreflected glossy matrices per channel, else one (an upper
    // bound when the solve turns out to have nothing to bounce).
    let interreflects = s.kind == TransferKind::Interreflected && s.bounces != Bounces::Fixed(0);
    let layout = TextureLayout {
        width: j.size.width,
        height: j.size.height,
        channels,
        coefficients: s.bands * s.bands,
        glossy_channels: match (s.glossy, interreflects) {
            (false, _) => 0,
            (true, false) => 1,
            (true, true) => channels,
        },
    };
    let bounds =
        texel_memory::coverage_bounds(j.scene, j.size.width, j.size.height, &j.args.uv, skip)
            .map_err(|m| CliError::data(j.asset_path, m))?;
    let budget = TextureBudget {
        memory: TextureMemory::of(&bounds, &layout),
        resident: prt_core::bake::memory::current_rss(),
    };
    let m = &budget.memory;
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    let (limit, source) = limit(j.args);
    log::event(
        "texture",
        &format!(
            "texture plan: {} per prim, {} prim(s), at most {} texels covered; expects a peak of {:.2} GiB ({:.2} resident now, texel setup {:.2}, final gather {:.2}, writing {:.2}); limit {:.2} GiB ({source})",
            j.size,
            bounds.len(),
            m.texels,
            gib(budget.peak()),
            gib(budget.resident),
            gib(m.setup),
            gib(m.bake),
            gib(m.writing),
            gib(limit),
        ),
        serde_json::json!({ "texture_memory": m, "resident": budget.resident, "limit": limit, "limit_source": source }),
    );
    if limit > 0 && budget.peak() > limit {
        return Err(CliError::data(
            j.asset_path,
            format!(
                "the texture bake needs about {:.2} GiB ({} dominates: {:.2} GiB for at most {} texels of {}), more than the {:.2} GiB of {source}: lower --texture-size, bake fewer prims (--prim), or raise --max-memory",
                gib(budget.peak()),
                m.dominant(),
                gib(m.peak),
                m.texels,
                j.size,
                gib(limit)
            ),
        ));
    }
    Ok(budget)
}
