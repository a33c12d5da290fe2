//! What a bake will do ([`BakePlan`], decided before any ray is traced) and what it did
//! ([`BakeReport`]). Both serialise to JSON (serde) and print as text.

use super::mesh::{BakeMesh, BakePoints};
use super::point_work::PointWork;
use super::refine::RefineSummary;
use super::settings::{BakeSettings, Bounces, SampleCount, TransferKind};
use super::solver::{Method, SolveStats};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The plan: what is computed, what is skipped and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakePlan {
    pub bands: usize,
    pub coefficients: usize,
    pub kind: TransferKind,
    pub glossy: bool,
    /// 1 (grey albedo: scalar transfer) or 3 (RGB).
    pub channels: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Bake points (vertices, plus extra points where a vertex is split).
    pub points: usize,
    /// Vertices split into several points by split normals or per-face albedo.
    pub split_vertices: usize,
    /// Points with no defined normal (isolated vertices): zero transfer.
    pub points_without_normal: usize,
    /// Points of zero albedo: zero diffuse transfer, no diffuse rays.
    pub points_zero_albedo: usize,
    /// Points whose tangent half-space holds no geometry: shadowed = unshadowed, no rays.
    pub points_unoccluded: usize,
    /// Points that trace diffuse (cosine-weighted) rays.
    pub points_traced: usize,
    /// Points that trace glossy (uniform hemisphere) rays.
    pub points_traced_glossy: usize,
    pub samples: SampleCount,
    pub replicates: usize,
    pub sampling: String,
    /// Upper bound on the rays the bake traces.
    pub max_rays: u64,
    pub bounces: BouncePlan,
    pub seed: u64,
    /// One line per decision, for people.
    pub notes: Vec<String>,
}

/// How interreflection is handled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "mode")]
pub enum BouncePlan {
    /// No bounces, with the reason.
    None { reason: String },
    /// Exactly this many bounces (plain iteration).
    Fixed { bounces: usize },
    /// Solve to tolerance.
    Solve {
        method: Method,
        tolerance: f64,
        max_iterations: usize,
        /// See [`super::SolveSettings::noise_fraction`].
        #[serde(default)]
        noise_fraction: Option<f64>,
    },
}

impl BouncePlan {
    /// How the bake handles interreflection, with `points_traced` points tracing diffuse rays:
    /// none unless the transfer is interreflected, some albedo is non-zero, some point sees other
    /// geometry and bounces are requested.
    fn decide(mesh: &BakeMesh, settings: &BakeSettings, points_traced: usize) -> Self {
        if settings.kind != TransferKind::Interreflected {
            BouncePlan::None {
                reason: format!("{:?} transfer", settings.kind).to_lowercase(),
            }
        } else if mesh.albedo().is_zero() {
            BouncePlan::None {
                reason: "albedo is zero everywhere".into(),
            }
        } else if points_traced == 0 {
            BouncePlan::None {
                reason: "no point sees other geometry".into(),
            }
        } else {
            match settings.bounces {
                Bounces::Fixed(0) => BouncePlan::None {
                    reason: "0 bounces requested".into(),
                },
                Bounces::Fixed(n) => BouncePlan::Fixed { bounces: n },
                Bounces::Auto => BouncePlan::Solve {
                    method: settings.solver.method,
                    tolerance: settings.solver.tolerance,
                    max_iterations: settings.solver.max_iterations,
                    noise_fraction: settings.solver.noise_fraction,
                },
            }
        }
    }
}

impl BakePlan {
    /// The plan as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plan serialises")
    }

    /// The plan of a bake of `mesh` with `settings`, given its points and their work.
    pub(crate) fn new(
        mesh: &BakeMesh,
        settings: &BakeSettings,
        points: &BakePoints,
        work: &PointWork,
    ) -> Self {
        let np = points.len();
        let rays_needed = settings.kind != TransferKind::Unshadowed;
        let count = |v: &[bool]| v.iter().filter(|&&b| b).count();
        let (per_point, glossy_per_point) = settings.samples_bounds();
        let max_rays = count(&work.traced) as u64 * per_point as u64
            + count(&work.traced_glossy) as u64 * glossy_per_point as u64;
        let mut plan = BakePlan {
            bands: settings.bands,
            coefficients: settings.bands * settings.bands,
            kind: settings.kind,
            glossy: settings.glossy,
            channels: if mesh.albedo().is_grey() { 1 } else { 3 },
            vertices: mesh.positions().len(),
            triangles: mesh.indices().len(),
            points: np,
            split_vertices: points.split_vertices,
            points_without_normal: points.normal.iter().filter(|n| n.is_none()).count(),
            points_zero_albedo: count(&work.zero_albedo),
            points_unoccluded: if rays_needed {
                (0..np)
                    .filter(|&p| work.unoccluded[p] && points.normal[p].is_some())
                    .count()
            } else {
                0
            },
            points_traced: count(&work.traced),
            points_traced_glossy: count(&work.traced_glossy),
            samples: settings.samples,
            replicates: settings.replicates,
            sampling: format!(
                "{}, concentric disk + Malley cosine-weighted; uniform hemisphere for glossy",
                settings.strategy.describe()
            ),
            max_rays,
            bounces: BouncePlan::decide(mesh, settings, count(&work.traced)),
            seed: settings.seed,
            notes: Vec::new(),
        };
        plan.build_notes();
        plan
    }

    pub(crate) fn build_notes(&mut self) {
        let mut n = Vec::new();
        let kind = match self.kind {
            TransferKind::Unshadowed => "unshadowed (analytic clamped-cosine ZH, no rays)",
            TransferKind::Shadowed => "shadowed",
            TransferKind::Interreflected => "interreflected",
        };
        n.push(format!(
            "diffuse transfer: {kind}, {} bands ({} coefficients)",
            self.bands, self.coefficients
        ));
        n.push(if self.channels == 1 {
            "albedo is grey: scalar transfer (one vector per point)".into()
        } else {
            "albedo is RGB: three transfer vectors per point".into()
        });
        n.push(if self.glossy {
            "glossy transfer matrices: on".into()
        } else {
            "glossy transfer matrices: off (not requested)".into()
        });
        if self.split_vertices > 0 {
            n.push(format!(
                "{} vertices split into {} extra points (split normals or per-face albedo): transfer per face corner there",
                self.split_vertices,
                self.points - self.vertices
            ));
        } else {
            n.push("no split vertices: transfer per vertex".into());
        }
        if self.points_without_normal > 0 {
            n.push(format!(
                "{} points without a normal (isolated vertices): zero transfer",
                self.points_without_normal
            ));
        }
        if self.kind != TransferKind::Unshadowed {
            n.push(format!(
                "{} of {} points have no geometry above their tangent plane: no rays, shadowed = unshadowed",
                self.points_unoccluded, self.points
            ));
            if self.points_zero_albedo > 0 {
                n.push(format!(
                    "{} points have zero albedo: zero diffuse transfer, no diffuse rays",
                    self.points_zero_albedo
                ));
            }
            let s = match self.samples {
                SampleCount::Fixed(k) => format!("{k} samples per point"),
                SampleCount::Adaptive { target, min, max } => {
                    format!(
                        "adaptive: standard error <= {target:e}, {min}..{max} samples per point"
                    )
                }
            };
            let glossy = if self.glossy {
                format!(", {} trace glossy rays", self.points_traced_glossy)
            } else {
                String::new()
            };
            n.push(format!(
                "{} points trace diffuse rays{glossy} ({s}, {} independent scrambles for the error estimate); at most {} rays",
                self.points_traced, self.replicates, self.max_rays
            ));
        }
        n.push(match &self.bounces {
            BouncePlan::None { reason } => format!("interreflection: none ({reason})"),
            BouncePlan::Fixed { bounces } => format!("interreflection: exactly {bounces} bounces"),
            BouncePlan::Solve { method, tolerance, max_iterations, noise_fraction } => format!(
                "interreflection: solve (I - K) T = T_direct by {method:?} to {tolerance:e} relative{}, at most {max_iterations} iterations",
                noise_fraction.map_or(String::new(), |f| format!(
                    " or {}% of the direct noise where larger",
                    100.0 * f
                ))
            ),
        });
        self.notes = n;
    }
}

impl fmt::Display for BakePlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "bake plan: {} vertices, {} triangles, {} points",
            self.vertices, self.triangles, self.points
        )?;
        for n in &self.notes {
            writeln!(f, "  - {n}")?;
        }
        Ok(())
    }
}

/// Aggregate of a per-point error figure.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Root mean square over the points that were estimated (traced).
    pub rms: f64,
    pub max: f64,
    /// Points aggregated.
    pub points: usize,
}

impl ErrorStats {
    pub(crate) fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut s2, mut mx, mut n) = (0.0, 0.0f64, 0);
        for v in values {
            s2 += v * v;
            mx = mx.max(v);
            n += 1;
        }
        ErrorStats {
            rms: if n > 0 { (s2 / n as f64).sqrt() } else { 0.0 },
            max: mx,
            points: n,
        }
    }
}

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
    /// Peak resident memory per phase (see [`super::memory`]).
    #[serde(default)]
    pub memory: super::memory::PhaseMemory,
    /// The final gather at surface points (texels), if the bake had any.
    #[serde(default)]
    pub surface: Option<super::surface::SurfaceSummary>,
}

/// The error of the diffuse transfer per traced point, by part: each the L2 norm over the
/// coefficients of the point's largest channel, aggregated over the traced points.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorParts {
    /// Noise of the direct transfer (the standard error of phase 1, [`BakeReport::stderr`]).
    pub direct_noise: ErrorStats,
    /// Noise of the final transfer: the direct part and the bounce gather (1 sigma).
    pub noise: ErrorStats,
    /// Bias of the bounce gather from interpolating the transfer at hits (estimated a
    /// posteriori, signed per coefficient; its norm here).
    pub discretisation: ErrorStats,
    /// Bound on every coefficient's error from stopping the interreflection solve (its
    /// rigorous max-norm bound `β ‖r‖_∞`, the same for every point; 0 without a solve and for
    /// fixed bounce counts, which compute the bounces asked for).
    #[serde(default)]
    pub solve: f64,
    /// `sqrt(noise² + discretisation² + solve²)` per coefficient: `primvars:prt:transferError`.
    pub total: ErrorStats,
}

impl ErrorParts {
    /// Per point `p` with `traced(p)`: the parts from `noise` and `bias` (`[point][channel]
    /// [coefficient]`), `stderr` (`[point][coefficient]`) and the solve's bound `solve`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn of(
        noise: &[f64],
        bias: &[f64],
        stderr: &[f64],
        channels: usize,
        nc: usize,
        solve: f64,
        traced: impl Fn(usize) -> bool,
    ) -> Self {
        let np = stderr.len() / nc.max(1);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let worst = |p: usize, parts: &[&[f64]]| worst_channel_norm(parts, channels, nc, p);
        let pts = || (0..np).filter(|&p| traced(p));
        ErrorParts {
            direct_noise: ErrorStats::of(pts().map(|p| norm(&stderr[p * nc..(p + 1) * nc]))),
            noise: ErrorStats::of(pts().map(|p| worst(p, &[noise]))),
            discretisation: ErrorStats::of(pts().map(|p| worst(p, &[bias]))),
            solve,
            total: ErrorStats::of(
                pts().map(|p| with_solve_error(worst(p, &[noise, bias]), nc, solve)),
            ),
        }
    }
}

/// A point's error norm over `nc` coefficients with the solve's bound `solve` added to every
/// coefficient in quadrature: `sqrt(norm² + nc solve²)`.
pub(crate) fn with_solve_error(norm: f64, nc: usize, solve: f64) -> f64 {
    (norm * norm + nc as f64 * solve * solve).sqrt()
}

/// Point `p`'s error figure from `parts` (each `[point][channel][coefficient]`): the largest over
/// the channels of the L2 norm over the coefficients of all the parts together,
/// `max_c sqrt(Σ_parts Σ_i x²)`.
pub(crate) fn worst_channel_norm<T: Copy + Into<f64>>(
    parts: &[&[T]],
    channels: usize,
    nc: usize,
    p: usize,
) -> f64 {
    (0..channels)
        .map(|c| {
            let o = (p * channels + c) * nc;
            parts
                .iter()
                .flat_map(|v| &v[o..o + nc])
                .map(|&x| {
                    let x: f64 = x.into();
                    x * x
                })
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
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
                "  gather refinement: {} triangles, {} hidden points, depth {}, {} pilot/probe rays, {:.3} s",
                r.refined_triangles, r.hidden_points, r.depth, self.rays_refinement, self.timings.refine
            )?;
        }
        Ok(())
    }
}
