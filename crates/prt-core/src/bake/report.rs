//! What a bake did ([`BakeReport`]: timings, rays, errors, memory); serialises to JSON (serde) and
//! prints as text.

use crate::bake::estimate::parts::{ErrorParts, ErrorStats};
use crate::bake::gather::refine::RefineSummary;
use crate::bake::solve::SolveStats;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Wall time per phase, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Point set, normals, half-space tests.
    pub plan: f64,
    /// Direct (shadowed) transfer, including the rays recording bounce hits.
    pub direct: f64,
    /// Interreflection solve.
    pub solve: f64,
    /// Error estimate (bounce noise and the discretisation probes).
    #[serde(default)]
    pub error: f64,
    /// Gather refinement (pilot, probes, splits), once per process (in `total`).
    #[serde(default)]
    pub refine: f64,
    /// Glossy matrices.
    pub glossy: f64,
    /// Final gather at the surface points (texels).
    #[serde(default)]
    pub surface: f64,
    pub total: f64,
    /// Share of the per-point work (thread time of the direct and glossy passes) spent inside
    /// tracer calls; the rest is sampling, SH evaluation and accumulation.
    pub tracer_fraction: f64,
}

/// What the tracer kept (a serialisable copy of [`crate::tracer::BuildReport`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TracerSummary {
    pub triangles: usize,
    pub dropped_degenerate: usize,
    pub dropped_invalid: usize,
}

/// What the bake did.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BakeReport {
    pub tracer: String,
    pub tracer_build: TracerSummary,
    pub timings: Timings,
    /// Rays traced in total, and split by pass.
    pub rays: u64,
    pub rays_diffuse: u64,
    pub rays_glossy: u64,
    /// Diffuse samples per traced point: min, mean, max.
    pub samples_min: usize,
    pub samples_mean: f64,
    pub samples_max: usize,
    /// Standard error of the direct diffuse transfer per traced point: the L2 norm over the
    /// coefficients of the per-coefficient standard errors, times the point's largest albedo
    /// channel (so it bounds the exit-radiance error for unit-norm lighting, in RMS).
    pub stderr: ErrorStats,
    /// Standard error of the glossy matrices (Frobenius norm), per traced point.
    pub glossy_stderr: Option<ErrorStats>,
    /// Interreflection solve, if one ran.
    pub solver: Option<SolveStats>,
    /// The parts of the transfer's error per traced point (see [`ErrorParts`]).
    #[serde(default)]
    pub errors: ErrorParts,
    /// What the gather refinement did.
    #[serde(default)]
    pub refinement: RefineSummary,
    /// Error probes of the discretisation estimate.
    #[serde(default)]
    pub error_probes: usize,
    /// Rays of the refinement pilot, its probes and the error probes (in `rays`).
    #[serde(default)]
    pub rays_refinement: u64,
    /// Rays of the hidden gather points (in `rays`).
    #[serde(default)]
    pub rays_hidden: u64,
    /// Peak resident memory per phase (see [`crate::bake::memory`]).
    #[serde(default)]
    pub memory: crate::bake::memory::PhaseMemory,
    /// The final gather at surface points (texels), if the bake had any.
    #[serde(default)]
    pub surface: Option<crate::bake::pass::surface::SurfaceSummary>,
    /// The rounds that deepened the gather refinement towards a target error, if they ran
    /// (see `bake/target.rs`).
    #[serde(default)]
    pub target: Option<crate::bake::target_summary::TargetSummary>,
}

impl BakeReport {
    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("report serialises")
    }
}

impl fmt::Display for BakeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.timings;
        writeln!(
            f,
            "bake: {:.3} s (plan {:.3}, direct {:.3}, solve {:.3}, glossy {:.3}; {:.1}% of point work in the tracer); tracer {} ({} triangles, {} degenerate and {} invalid dropped)",
            t.total, t.plan, t.direct, t.solve, t.glossy, 100.0 * t.tracer_fraction, self.tracer, self.tracer_build.triangles,
            self.tracer_build.dropped_degenerate, self.tracer_build.dropped_invalid
        )?;
        let rps = if t.direct + t.glossy > 0.0 {
            self.rays as f64 / (t.direct + t.glossy)
        } else {
            0.0
        };
        writeln!(
            f,
            "  rays: {} ({} diffuse, {} glossy), {:.3e} rays/s",
            self.rays, self.rays_diffuse, self.rays_glossy, rps
        )?;
        if self.stderr.points > 0 {
            writeln!(
                f,
                "  samples per traced point {}..{} (mean {:.1}); standard error RMS {:.3e}, max {:.3e} over {} points",
                self.samples_min, self.samples_max, self.samples_mean, self.stderr.rms, self.stderr.max, self.stderr.points
            )?;
        }
        if let Some(g) = &self.glossy_stderr {
            writeln!(
                f,
                "  glossy standard error RMS {:.3e}, max {:.3e}",
                g.rms, g.max
            )?;
        }
        if let Some(s) = &self.solver {
            let eb = s
                .error_bound
                .map_or("n/a (light never escapes)".to_string(), |e| {
                    format!("{e:.3e}")
                });
            writeln!(
                f,
                "  interreflection: {} iterations, residual {:.3e}, error bound {eb}, q = {:.6}, converged {}",
                s.iterations, s.residual, s.contraction, s.converged
            )?;
        }
        let e = &self.errors;
        if e.total.points > 0 {
            writeln!(
                f,
                "  transfer error RMS (max): total {:.3e} ({:.3e}); noise {:.3e} ({:.3e}); gather discretisation {:.3e} ({:.3e}) from {} probes; solve bound {:.3e} per coefficient",
                e.total.rms, e.total.max, e.noise.rms, e.noise.max, e.discretisation.rms,
                e.discretisation.max, self.error_probes, e.solve
            )?;
        }
        if let Some(sf) = &self.surface {
            writeln!(
                f,
                "  surface points (texels): {} in {:.3} s, {} rays; transfer error RMS (max): total {:.3e} ({:.3e}); noise {:.3e} ({:.3e}); gather discretisation {:.3e} ({:.3e})",
                sf.points, sf.seconds, sf.rays, sf.errors.total.rms, sf.errors.total.max,
                sf.errors.noise.rms, sf.errors.noise.max, sf.errors.discretisation.rms,
                sf.errors.discretisation.max
            )?;
        }
        let r = &self.refinement;
        if r.hidden_points > 0 {
            writeln!(
                f,
                "  gather refinement: {} triangles, {} hidden points, depth {}, {} pilot/probe rays, {:.3} s ({} more rays for the error probes)",
                r.refined_triangles, r.hidden_points, r.depth, r.rays, self.timings.refine,
                self.rays_refinement.saturating_sub(r.rays)
            )?;
        }
        if let Some(t) = &self.target {
            writeln!(f, "  {}", t.note())?;
            for (k, r) in t.rounds.iter().enumerate() {
                writeln!(
                    f,
                    "    round {k}: edge ratio {}, {} hidden points; {} points miss the target (total max {:.3e}; there noise RMS {:.3e}, discretisation RMS {:.3e}); {:.3} s",
                    r.edge_ratio, r.hidden_points, r.missing, r.total_max, r.missing_noise_rms,
                    r.missing_discretisation_rms, r.seconds
                )?;
            }
        }
        Ok(())
    }
}
