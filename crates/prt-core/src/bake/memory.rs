//! Peak resident memory per phase of a bake, read from Linux's `/proc/self/status` (`VmHWM`,
//! the high-water mark of the resident set) and reset between phases by writing `5` to
//! `/proc/self/clear_refs` (Linux 4.0+). Elsewhere, or where `/proc` is not readable, every
//! figure is 0 ("not measured"). Process-wide: a phase's figure is the whole process's peak
//! while it ran, including what earlier phases still hold.

use crate::bake::bounce::hits::located_hits_bytes;
use crate::bake::estimate::propagated::PROBES;
use crate::bake::solve::SOLVE_BLOCK;
use serde::{Deserialize, Serialize};

/// The process's resident high-water mark in bytes (0 if unknown).
pub fn peak_rss() -> u64 {
    status_kib("VmHWM:") * 1024
}

/// The process's current resident set in bytes (0 if unknown).
pub fn current_rss() -> u64 {
    status_kib("VmRSS:") * 1024
}

/// Resets the high-water mark to the current resident set (no effect where unsupported).
pub fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Starts a phase: resets the high-water mark. [`PhasePeak::end`] gives the phase's peak.
pub struct PhasePeak;

impl PhasePeak {
    pub fn start() -> Self {
        reset_peak();
        PhasePeak
    }

    /// The peak resident set since [`PhasePeak::start`], bytes.
    pub fn end(self) -> u64 {
        peak_rss()
    }
}

fn status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with(key)).and_then(|l| {
                l[key.len()..]
                    .trim()
                    .trim_end_matches("kB")
                    .trim()
                    .parse()
                    .ok()
            })
        })
        .unwrap_or(0)
}

/// Peak resident bytes of the process during each phase of a bake (0: not measured, or the
/// phase did not run; a sharded bake's `direct` is the largest shard's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PhaseMemory {
    pub refine: u64,
    pub direct: u64,
    pub solve: u64,
    pub error: u64,
    pub glossy: u64,
    /// The final gather at surface points (texels).
    #[serde(default)]
    pub surface: u64,
    /// The largest of the above.
    pub peak: u64,
}

impl PhaseMemory {
    /// Sets `peak` to the largest phase figure.
    pub fn with_peak(mut self) -> Self {
        self.peak = [
            self.refine,
            self.direct,
            self.solve,
            self.error,
            self.glossy,
            self.surface,
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        self
    }
}

/// What a bake is expected to hold at the peak of each phase, bytes: a model of its data
/// structures (sizes of the per-point results, the bounce hits, the solve's vectors and Krylov
/// basis, the glossy matrices), plus the scene and tracer. The bounce hits depend on how much of
/// each point's hemisphere is occluded, which only tracing tells: `hit_fraction` is the pilot's
/// ([`crate::bake::RefineSummary::pilot_hit_fraction`]), 1 for the worst case.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MemoryEstimate {
    pub scene: u64,
    /// The stored bounce hits (held from the direct pass to the error estimate).
    pub hits: u64,
    pub direct: u64,
    pub solve: u64,
    pub error: u64,
    pub glossy: u64,
    /// The largest phase.
    pub peak: u64,
}

/// The figures [`MemoryEstimate::of`] needs (from the plan and settings of a prepared bake).
#[derive(Debug, Clone, Copy)]
pub struct MemoryInputs {
    pub vertices: usize,
    pub triangles: usize,
    /// Bake points, and solve points (bake points plus hidden gather points).
    pub points: usize,
    pub solve_points: usize,
    /// Nodes of the refined gather mesh's quadtrees.
    pub gather_nodes: usize,
    /// Diffuse samples of all traced solve points (at most).
    pub traced_samples: u64,
    pub replicates: usize,
    pub coefficients: usize,
    pub channels: usize,
    /// Glossy matrices per point (0: no glossy).
    pub glossy_channels: usize,
    pub interreflects: bool,
    pub hit_fraction: f64,
    /// The solve's Krylov basis budget and restart length.
    pub krylov_memory: usize,
    pub restart: usize,
    /// The solve's budget for located hits ([`crate::bake::solve::SolveSettings::located_memory`]).
    pub located_memory: u64,
}

impl MemoryEstimate {
    pub fn of(m: &MemoryInputs) -> Self {
        let f = |x: usize| x as f64;
        let nc = f(m.coefficients);
        let np = f(m.solve_points);
        let len = f(m.channels) * nc;
        // Mesh, bake points, their offset frames and the BVH: measured ~170 bytes per triangle
        // and ~120 per point with obvhs (Embree's BVH is of the same order), plus the packet
        // traversal's nodes (128 bytes per ~10 triangles: 85k nodes at 832k triangles).
        let scene = 183.0 * f(m.triangles) + 120.0 * f(m.points) + 24.0 * f(m.vertices);
        // Per solve point: the phase-1 result (transfer and standard error in f64, replicate
        // deviations in 16 bits, offsets, vector headers and allocator overhead).
        let result =
            np * (16.0 * nc + 2.0 * f(m.replicates) * nc + 4.0 * f(m.replicates + 1) + 264.0);
        let hits = if m.interreflects {
            8.0 * m.hit_fraction.clamp(0.0, 1.0) * m.traced_samples as f64
        } else {
            0.0
        };
        // The finish's per-point arrays (f64, `len` per point): transfer, direct, noise, bias.
        let arrays = |k: f64| k * np * len * 8.0;
        let w = nc.min(SOLVE_BLOCK as f64);
        let krylov = (f(m.restart + 1) * np * w * 4.0).min(f(m.krylov_memory));
        // Located hits (`hits` is 8 bytes per hit), if they fit the budget (else located per
        // product).
        let located = located_hits_bytes(m.solve_points, (hits / 8.0) as u64);
        let located = if located <= m.located_memory {
            located as f64
        } else {
            0.0
        };
        // The Morton-ordered operator (`bounce::MortonHits`): order and rank per point, ranked
        // corners and root per triangle, the quadtree's nodes with ranked corners.
        let morton = 8.0 * np + 16.0 * f(m.triangles) + 16.0 * f(m.gather_nodes);
        // The solve: transfer and its direct copy (written back from each block's right-hand
        // sides: untouched during a solve of one block, and every page touched by the first
        // of several, whose points interleave), the Krylov basis, the right-hand sides in row
        // order, the solution and one work vector, the bound's two single columns, scale and
        // the located hits.
        let blocks = m.channels * m.coefficients.div_ceil(SOLVE_BLOCK);
        let copy = if blocks > 1 { 1.0 } else { 0.0 };
        let solve = if m.interreflects {
            arrays(1.0 + copy) + krylov + 3.0 * np * w * 8.0 + 4.0 * np * 8.0 + morton + located
        } else {
            0.0
        };
        // The error estimate: its arrays, the pooling's copy of the noise and the gathered
        // variance (`estimate/pooling.rs`, `estimate/propagated.rs`), and when interreflected
        // the probes' solve: right-hand sides (and in row order), solution and work vector,
        // its Krylov basis, the Morton-ordered operator and the located hits.
        let probes = PROBES as f64;
        let probe_solve = if m.interreflects {
            (f(m.restart + 1) * np * probes * 4.0).min(f(m.krylov_memory))
                + 4.0 * np * probes * 8.0
                + morton
                + located
        } else {
            0.0
        };
        let error = arrays(9.0) + probe_solve;
        let glossy_len = f(m.glossy_channels) * nc * nc;
        // Matrices and their standard errors in f64.
        let glossy = if m.glossy_channels > 0 {
            arrays(4.0) + 2.0 * f(m.points) * glossy_len * 8.0
        } else {
            0.0
        };
        let base = scene + result;
        let e = MemoryEstimate {
            scene: scene as u64,
            hits: hits as u64,
            direct: (base + hits) as u64,
            solve: (base + hits + solve) as u64,
            error: (base + hits + error) as u64,
            glossy: (base + glossy) as u64,
            peak: 0,
        };
        MemoryEstimate {
            peak: e.direct.max(e.solve).max(e.error).max(e.glossy),
            ..e
        }
    }
}

/// Bytes the machine can give a new allocation now (`MemAvailable` of `/proc/meminfo`; 0 if
/// unknown).
pub fn available() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| {
                    l["MemAvailable:".len()..]
                        .trim()
                        .trim_end_matches("kB")
                        .trim()
                        .parse::<u64>()
                        .ok()
                })
        })
        .map_or(0, |k| k * 1024)
}
