//! Finishing a bake from its shards' per-point results: the direct transfer with albedo, the
//! interreflection solve (phase 2), the final gather at surface points (texels, `pass/surface.rs`),
//! the glossy matrices that need the solved transfer (phase 3), then the [`BakeOutput`] and its
//! [`BakeReport`].
//!
//! # Interreflection
//! With `H` the bounce operator (row `p`: where `p`'s samples land, [`crate::bake::bounce::hits`]) and
//! `ρ_c` the albedo of channel `c`, the interreflected transfer of Sloan et al. (2002) solves
//! `(I - diag(ρ_c) H) T_c = T_direct,c` per channel ([`crate::bake::solve`]). It runs per channel and
//! per block of at most [`SOLVE_BLOCK`] coefficients, which bounds the memory, in a fixed order,
//! so the result does not depend on the thread count.

use crate::bake::bounce::hits::{BounceHits, MortonHits};
use crate::bake::estimate::discretisation::{
    self, DiscretisationStats, GatherBias, ReplicateNoise,
};
use crate::bake::estimate::parts::{ErrorArrays, ErrorParts, ErrorStats};
use crate::bake::estimate::pooling::{self, NoisePool};
use crate::bake::estimate::propagated::Propagation;
use crate::bake::gather::refine::{RefineSummary, Refinement};
use crate::bake::glossy_phase::{glossy_output, GlossyMatrices};
use crate::bake::memory::{self, PhaseMemory};
use crate::bake::pass::direct::PointDirect;
use crate::bake::pass::glossy::PointGlossy;
use crate::bake::pass::surface::{SurfacePass, SurfaceTransfer};
use crate::bake::pass::PassContext;
use crate::bake::plan::BouncePlan;
use crate::bake::progress::Progress;
use crate::bake::report::{BakeReport, Timings, TracerSummary};
use crate::bake::shard::{self, ShardResult};
use crate::bake::solve::{self, SolveStats, SOLVE_BLOCK};
use crate::bake::target_summary::TargetSummary;
use crate::bake::{Bake, BakeError, BakeOutput};
use crate::sh::Evaluator64;
use crate::tracer::Tracer;
use crate::transfer::{Layout, Transfer};
use rayon::prelude::*;
use std::time::Instant;

/// Wall seconds of the shards, summed.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ShardSeconds {
    pub(super) direct: f64,
    pub(super) glossy: f64,
    pub(super) total: f64,
}

/// The shards' results in point order, and what the shards measured.
pub(super) struct Collected {
    pub(super) results: Vec<PointDirect>,
    /// Empty unless the shards computed the glossy matrices.
    pub(super) shard_glossy: Vec<PointGlossy>,
    /// The largest shard's phase-1 peak.
    pub(super) direct_memory: u64,
    pub(super) shard_seconds: ShardSeconds,
}

/// The bake after phase 2 ([`Bake::phase_two`]): every solve point's results, the solved
/// transfer and its errors.
pub(super) struct PhaseTwo {
    pub(super) collected: Collected,
    /// `[point][channel][coefficient]`, solve points.
    pub(super) transfer: Vec<f64>,
    pub(super) stderr: Vec<f64>,
    pub(super) solved: Solved,
    pub(super) estimates: Estimates,
}

/// What phase 2 did.
pub(super) struct Solved {
    /// The direct transfer with albedo, when the solve replaced it by the interreflected one.
    pub(super) direct: Option<Vec<f64>>,
    pub(super) stats: Option<SolveStats>,
    /// Bound on every coefficient's error from stopping the solve (0 for fixed bounce counts).
    pub(super) error: f64,
    pub(super) seconds: f64,
    /// The phase's memory peak (0 when nothing was solved).
    pub(super) memory: u64,
}

/// The transfer's noise and the gather's bias, `[point][channel][coefficient]` each.
pub(super) struct Estimates {
    pub(super) noise: Vec<f64>,
    /// The variance of the noise every solve point gathers from the others, included in
    /// `noise` (`estimate/propagated.rs`; empty without interreflection).
    pub(super) gathered: Vec<f64>,
    pub(super) bias: Vec<f64>,
    pub(super) stats: DiscretisationStats,
    pub(super) gather_bias: GatherBias,
    pub(super) seconds: f64,
    /// The phase's memory peak.
    pub(super) memory: u64,
}

impl Bake<'_> {
    /// Finishes a bake from the results of all its shards (any order): the interreflection
    /// solve and the glossy matrices that need it, then the output and report. Bit-identical to
    /// [`Bake::run`] for the same settings; refuses an incomplete or foreign set of shards.
    pub fn finish(
        &self,
        tracer: &dyn Tracer,
        shards: Vec<ShardResult>,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<BakeOutput, BakeError> {
        self.finish_parts(tracer, shards, progress, self.shard_glossy_len())
    }

    /// [`Bake::finish`] of shards that carry `glossy_len` glossy entries per point (0: the
    /// glossy matrices are traced here, as [`Bake::run`] does to write them in place). With a
    /// target error and deepening rounds, the gather refinement deepens until the total error
    /// meets the target (`target.rs`) before the output is made.
    pub(super) fn finish_parts(
        &self,
        tracer: &dyn Tracer,
        shards: Vec<ShardResult>,
        progress: &(dyn Fn(Progress) + Sync),
        glossy_len: usize,
    ) -> Result<BakeOutput, BakeError> {
        self.refinement(tracer); // timed apart (`Timings::refine`)
        let t_start = Instant::now();
        let solved = self.phase_two(tracer, shards, glossy_len, progress)?;
        match self.deepening() {
            Some(d) => self.deepen(tracer, solved, progress, (t_start, d)),
            None => self.output_stage(tracer, solved, progress, t_start, None),
        }
    }

    /// The shards' results collected, the direct transfer with albedo, the interreflection
    /// solve and the transfer's errors.
    pub(super) fn phase_two(
        &self,
        tracer: &dyn Tracer,
        shards: Vec<ShardResult>,
        glossy_len: usize,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<PhaseTwo, BakeError> {
        let refinement = self.refinement(tracer);
        let gather = &refinement.mesh;
        let ev = Evaluator64::new(self.settings.bands)?;
        let cx = PassContext::new(self, tracer, &ev, gather);
        let collected = self.collect(shards, glossy_len, gather.hidden.len())?;
        let albedo = |p: usize| self.site(gather, p).albedo;
        let (mut transfer, stderr) = self.direct_with_albedo(&collected.results, &albedo);
        let (solved, estimates) = self.solve_and_estimate(
            &cx,
            refinement,
            &collected.results,
            &mut transfer,
            &stderr,
            progress,
        );
        Ok(PhaseTwo {
            collected,
            transfer,
            stderr,
            solved,
            estimates,
        })
    }

    /// The rest of the bake from phase 2 (`two`): the surface points' gather, the glossy
    /// matrices that need the solved transfer, and the output with its report (`target`: what
    /// the deepening rounds did, if they ran).
    pub(super) fn output_stage(
        &self,
        tracer: &dyn Tracer,
        two: PhaseTwo,
        progress: &(dyn Fn(Progress) + Sync),
        t_start: Instant,
        target: Option<TargetSummary>,
    ) -> Result<BakeOutput, BakeError> {
        let refinement = self.refinement(tracer);
        let nb = self.settings.bands;
        let nc = nb * nb;
        let gather = &refinement.mesh;
        let real = self.points.len();
        let ev = Evaluator64::new(nb)?;
        let cx = PassContext::new(self, tracer, &ev, gather);
        let channels = self.plan.channels;
        let PhaseTwo {
            collected,
            mut transfer,
            mut stderr,
            solved,
            estimates,
        } = two;
        let (mut results, shard_glossy) = (collected.results, collected.shard_glossy);
        let shard_seconds = collected.shard_seconds;
        let interreflects = self.interreflects();
        let mut memory = PhaseMemory {
            refine: refinement.peak_memory,
            direct: collected.direct_memory,
            solve: solved.memory,
            error: estimates.memory,
            ..Default::default()
        };
        let (mut direct, solver_stats, solve_error) = (solved.direct, solved.stats, solved.error);
        let (mut noise, mut bias) = (estimates.noise, estimates.bias);
        let disc_stats = estimates.stats;
        let gather = (estimates.gather_bias, estimates.gathered);
        for r in &mut results {
            r.hits = Vec::new(); // the bounce hits are done with; free them before phase 3
        }
        let hidden_rays: u64 = results[real..].iter().map(|r| r.rays).sum();

        // Surface points (texels): a final gather over the solved transfer of every solve point.
        let (surface, surface_memory) =
            self.surface_phase(cx, &transfer, gather, interreflects, solve_error);
        memory.surface = surface_memory;

        // Phase 3: glossy matrices (already computed by the shards unless interreflected).
        let t3 = Instant::now();
        let glossy = self.settings.glossy.then(|| {
            let phase = memory::PhasePeak::start();
            let g = self.glossy_pass(&cx, &results[..real], shard_glossy, &transfer, progress);
            memory.glossy = phase.end();
            g
        });
        let glossy_seconds = shard_seconds.glossy + t3.elapsed().as_secs_f64();

        // The output holds the bake points only (hidden gather points come after them).
        let per_point = channels * nc;
        for v in [&mut transfer, &mut noise, &mut bias]
            .into_iter()
            .chain(direct.as_mut())
        {
            v.truncate(real * per_point);
        }
        stderr.truncate(real * nc);
        results.truncate(real);

        let timings = Timings {
            plan: self.plan_seconds,
            direct: shard_seconds.direct,
            solve: solved.seconds,
            error: estimates.seconds,
            refine: refinement.seconds,
            glossy: glossy_seconds,
            surface: surface.as_ref().map_or(0.0, |s| s.summary.seconds),
            total: self.plan_seconds
                + refinement.seconds
                + shard_seconds.total
                + t_start.elapsed().as_secs_f64(),
            tracer_fraction: tracer_fraction(&results, glossy.as_ref()),
        };
        let errors = self.errors(&noise, &bias, &stderr, solve_error);
        let mut report = self.report(
            tracer,
            &results,
            &stderr,
            glossy.as_ref(),
            solver_stats,
            timings,
        );
        report.errors = errors;
        report.memory = memory.with_peak();
        report.surface = surface.as_ref().map(|s| s.summary);
        Self::add_gathers(&mut report, refinement, disc_stats, hidden_rays);
        report.target = target;
        let (glossy, glossy_stderr, glossy_channels) = glossy_output(nb, glossy)?;
        let vectors = Layout::vectors(nb, channels);
        Ok(BakeOutput {
            bands: nb,
            channels,
            points: self.points.clone(),
            transfer: Transfer::new(vectors, transfer)?,
            direct: direct.map(|d| Transfer::new(vectors, d)).transpose()?,
            stderr: Transfer::new(Layout::vectors(nb, 1), stderr)?,
            noise: Transfer::new(vectors, noise)?,
            bias: Transfer::new(vectors, bias)?,
            solve_error,
            glossy,
            glossy_stderr,
            glossy_channels,
            surface,
            plan: self.plan.clone(),
            report,
        })
    }

    /// The final gather at the surface points (texels), if any, and its memory peak (0 without).
    fn surface_phase(
        &self,
        cx: PassContext,
        transfer: &[f64],
        (gather_bias, gathered_noise): (GatherBias, Vec<f64>),
        interreflects: bool,
        solve_error: f64,
    ) -> (Option<SurfaceTransfer>, u64) {
        if self.surface_points.is_empty() {
            return (None, 0);
        }
        let phase = memory::PhasePeak::start();
        let surface = SurfacePass::new(cx, transfer, &gather_bias, interreflects, solve_error)
            .with_gathered_noise(&gathered_noise)
            .run(&self.surface_points);
        drop(gather_bias);
        (Some(surface), phase.end())
    }

    /// Adds to `report` the refinement, the error probes and the hidden points, and their rays
    /// (with the surface gather's, `report.surface` set before).
    fn add_gathers(
        report: &mut BakeReport,
        refinement: &Refinement,
        disc_stats: DiscretisationStats,
        hidden_rays: u64,
    ) {
        report.refinement = refinement.summary.clone();
        report.error_probes = disc_stats.probes;
        report.rays_refinement = refinement.summary.rays + disc_stats.rays;
        report.rays_hidden = hidden_rays;
        report.rays += report.rays_refinement + hidden_rays + report.surface.map_or(0, |s| s.rays);
    }

    /// The shards' per-point results in point order, checked against the bake (`hidden` gather
    /// points after the bake points, `glossy_len` glossy entries per point), with what the
    /// shards measured.
    fn collect(
        &self,
        shards: Vec<ShardResult>,
        glossy_len: usize,
        hidden: usize,
    ) -> Result<Collected, BakeError> {
        let np = self.points.len() + hidden;
        let nc = self.plan.coefficients;
        for part in &shards {
            part.check(np, nc, glossy_len, self.mesh.indices().len())?;
        }
        let direct_memory = shards.iter().map(|r| r.direct_memory).max().unwrap_or(0);
        let shard_seconds = shards
            .iter()
            .fold(ShardSeconds::default(), |a, r| ShardSeconds {
                direct: a.direct + r.direct_seconds,
                glossy: a.glossy + r.glossy_seconds,
                total: a.total + r.total_seconds,
            });
        let (results, shard_glossy) = shard::assemble(shards, np)?;
        Ok(Collected {
            results,
            shard_glossy,
            direct_memory,
            shard_seconds,
        })
    }

    /// Phase 2 over the bounce operator of `results` (`transfer` becomes the solved transfer),
    /// then what the transfer gets wrong: noise (direct and gathered), gather discretisation.
    fn solve_and_estimate(
        &self,
        cx: &PassContext,
        refinement: &Refinement,
        results: &[PointDirect],
        transfer: &mut [f64],
        stderr: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> (Solved, Estimates) {
        let bounce = BounceHits {
            results,
            gather: cx.gather,
            corner_points: &self.points.corner_points,
        };
        let albedo = |p: usize| self.site(cx.gather, p).albedo;
        let solved = self.solve_phase(&bounce, transfer, &albedo, stderr, progress);
        let estimates = self.error_phase(cx, refinement, &bounce, transfer, progress);
        (solved, estimates)
    }

    /// Phase 2 when the bake interreflects: `transfer` (direct, with albedo) becomes the solved
    /// transfer, and the direct transfer is kept beside it.
    fn solve_phase(
        &self,
        bounce: &BounceHits,
        transfer: &mut [f64],
        albedo: &dyn Fn(usize) -> [f64; 3],
        stderr: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Solved {
        let phase = memory::PhasePeak::start();
        let t2 = Instant::now();
        let interreflects = self.interreflects();
        let (direct, stats) = if interreflects {
            // Filled block by block from the solves' right-hand sides (the same values as a
            // copy of `transfer`): until a block is written back its pages are not touched,
            // so a one-block solve (grey, up to 4 bands) does not hold the copy beside them.
            let mut direct = vec![0.0; transfer.len()];
            let stats = self.interreflect(bounce, transfer, &mut direct, albedo, stderr, progress);
            (Some(direct), stats)
        } else {
            (None, None)
        };
        let seconds = t2.elapsed().as_secs_f64();
        // What stopping the solve may leave, on every coefficient; fixed bounce counts compute
        // exactly the bounces asked for.
        let error = match self.plan.bounces {
            BouncePlan::Fixed { .. } => 0.0,
            _ => stats.and_then(|s| s.error_bound).unwrap_or(0.0),
        };
        let memory = if interreflects { phase.end() } else { 0 };
        Solved {
            direct,
            stats,
            error,
            seconds,
            memory,
        }
    }

    /// The noise of every solve point's transfer and, when interreflected, the gather's bias
    /// measured at the error probes of `refinement` (see `estimate/discretisation.rs`).
    fn error_phase(
        &self,
        cx: &PassContext,
        refinement: &Refinement,
        bounce: &BounceHits,
        transfer: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Estimates {
        let phase = memory::PhasePeak::start();
        let t_err = Instant::now();
        let channels = self.plan.channels;
        let nc = self.plan.coefficients;
        let interreflects = self.interreflects();
        let albedo = |p: usize| self.site(cx.gather, p).albedo;
        let position = |p: usize| self.site(cx.gather, p).origin;
        let mut noise = ReplicateNoise {
            hits: bounce,
            albedo: &albedo,
            position: &position,
            bounced: interreflects,
            transfer,
            channels,
            nc,
            reps: self.settings.replicates,
        }
        .noise();
        // The bake points' own noise pooled over their neighbours (`estimate/pooling.rs`),
        // then the noise they gather from the others (`estimate/propagated.rs`).
        let real = self.points.len();
        let len = channels * nc;
        self.noise_pool(&self.work.traced, bounce.results)
            .apply(&mut noise[..real * len], len);
        let mut gathered = Vec::new();
        if interreflects {
            let traced = |p: usize| p < real && self.work.traced[p];
            let propagation = Propagation {
                hits: bounce,
                position: &position,
                albedo: &albedo,
                channels,
                nc,
                traced: &traced,
                solver: self.settings.solver,
                fixed_bounces: match self.plan.bounces {
                    BouncePlan::Fixed { bounces } => Some(bounces),
                    _ => None,
                },
                seed: self.settings.seed,
                progress,
            };
            gathered = propagation.variance(&noise);
            for (n, g) in noise.iter_mut().zip(&gathered) {
                *n = (*n * *n + g).sqrt();
            }
        }
        let (bias, stats, gather_bias) = if interreflects {
            discretisation::discretisation(cx, refinement, bounce, transfer)
        } else {
            (
                vec![0.0; bounce.results.len() * channels * nc],
                Default::default(),
                Default::default(),
            )
        };
        Estimates {
            noise,
            gathered,
            bias,
            stats,
            gather_bias,
            seconds: t_err.elapsed().as_secs_f64(),
            memory: phase.end(),
        }
    }

    /// The noise pools of the bake points `p` with `active[p]` (see `estimate/pooling.rs`),
    /// given their phase-1 `results`.
    pub(super) fn noise_pool(&self, active: &[bool], results: &[PointDirect]) -> NoisePool {
        let pos = self.mesh.positions();
        // The cosine-weighted estimate of the unit-albedo DC coefficient is `Y00` times the
        // share of samples that left the scene.
        let y00 = 0.5 / std::f64::consts::PI.sqrt();
        let escape = |p: usize| {
            let r: &PointDirect = &results[p];
            r.transfer
                .first()
                .map_or(0.0, |t| (t / y00).clamp(0.0, 1.0))
        };
        let sites = (0..self.points.len())
            .map(|p| {
                let n = self.points.normal[p].filter(|_| active[p])?;
                let x = glam::Vec3::from_array(pos[self.points.vertex[p] as usize]);
                Some((x, n.as_vec3(), escape(p) as f32))
            })
            .collect();
        let rare = (0..self.points.len())
            .map(|p| {
                let n = results[p].samples as u64;
                let escaped = (escape(p) * n as f64).round() as u64;
                pooling::rare(escaped, n, self.settings.replicates)
            })
            .collect();
        NoisePool::new(sites, rare, self.mesh.area())
    }

    /// The error parts of the bake points' transfer (see [`ErrorParts`]).
    fn errors(&self, noise: &[f64], bias: &[f64], stderr: &[f64], solve_error: f64) -> ErrorParts {
        let arrays = ErrorArrays {
            noise,
            bias,
            stderr,
            channels: self.plan.channels,
            nc: self.plan.coefficients,
            solve_error,
        };
        ErrorParts::of(&arrays, |p| self.work.traced[p])
    }

    /// The direct transfer scaled by albedo, `[point][channel][coefficient]`, and its standard
    /// error scaled by each point's largest albedo channel and pooled, `[point][coefficient]`.
    fn direct_with_albedo(
        &self,
        results: &[PointDirect],
        albedo: &dyn Fn(usize) -> [f64; 3],
    ) -> (Vec<f64>, Vec<f64>) {
        let nc = self.plan.coefficients;
        let channels = self.plan.channels;
        let np = results.len();
        let mut transfer = vec![0.0; np * channels * nc];
        let mut stderr = vec![0.0; np * nc];
        for (p, r) in results.iter().enumerate() {
            let a = albedo(p);
            let amax = a.iter().copied().fold(0.0, f64::max);
            for (c, &ac) in a.iter().enumerate().take(channels) {
                let o = (p * channels + c) * nc;
                for (t, u) in transfer[o..o + nc].iter_mut().zip(&r.transfer) {
                    *t = ac * u;
                }
            }
            for i in 0..nc {
                stderr[p * nc + i] = amax * r.std_error.get(i).copied().unwrap_or(0.0);
            }
        }
        // Pooled as the transfer's noise is (`error_phase`).
        let real = self.points.len();
        self.noise_pool(&self.work.traced, results)
            .apply(&mut stderr[..real * nc], nc);
        (transfer, stderr)
    }

    /// Replaces `transfer` (direct, with albedo) by the interreflected transfer (see the module
    /// docs) through the bounce operator `h`, and writes the direct transfer to `direct`. The
    /// stats of all block solves combined.
    fn interreflect(
        &self,
        h: &BounceHits,
        transfer: &mut [f64],
        direct: &mut [f64],
        albedo: &dyn Fn(usize) -> [f64; 3],
        stderr: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Option<SolveStats> {
        let nc = self.plan.coefficients;
        let channels = self.plan.channels;
        let np = h.results.len();
        // The noise the solve need not resolve: RMS standard error per coefficient of the
        // traced bake points (see `SolveSettings::noise_fraction`).
        let noise = {
            let traced: Vec<usize> = (0..self.points.len())
                .filter(|&p| self.work.traced[p])
                .collect();
            let sum: f64 = traced
                .iter()
                .flat_map(|&p| &stderr[p * nc..(p + 1) * nc])
                .map(|e| e * e)
                .sum();
            (sum / (traced.len() * nc).max(1) as f64).sqrt()
        };
        let fixed = match self.plan.bounces {
            BouncePlan::Fixed { bounces } => Some(bounces),
            _ => None,
        };
        // The solve runs in Morton order of the points (see `bounce::MortonHits`).
        let gather = h.gather;
        let mut ranked = MortonHits::new(h, |p| self.site(gather, p).origin);
        ranked.locate_all(self.settings.solver.located_memory);
        let mut agg: Option<SolveStats> = None;
        for c in 0..channels {
            let albedo_c: Vec<f64> = (0..np).map(|p| albedo(p)[c]).collect();
            let scale = ranked.gather_rows(1, |p| &albedo_c[p..p + 1]);
            for start in (0..nc).step_by(SOLVE_BLOCK) {
                let w = SOLVE_BLOCK.min(nc - start);
                let b = ranked.gather_rows(w, |p| {
                    let o = (p * channels + c) * nc + start;
                    &transfer[o..o + w]
                });
                let mut settings = self.settings.solver;
                if let Some(f) = settings.noise_fraction {
                    let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    if bmax > 0.0 {
                        settings.tolerance = settings.tolerance.max(f * noise / bmax);
                    }
                }
                let (x, st) =
                    solve::solve_with_progress(&ranked, &scale, &b, w, &settings, fixed, progress);
                let o = c * nc + start;
                (transfer.par_chunks_mut(channels * nc))
                    .zip(direct.par_chunks_mut(channels * nc))
                    .take(np)
                    .enumerate()
                    .for_each(|(p, (t, d))| {
                        t[o..o + w].copy_from_slice(ranked.point_row(&x, w, p));
                        d[o..o + w].copy_from_slice(ranked.point_row(&b, w, p));
                    });
                agg = Some(match agg {
                    None => st,
                    Some(a) => a.combine(st),
                });
            }
        }
        agg
    }

    /// The report of a finished bake.
    fn report(
        &self,
        tracer: &dyn Tracer,
        results: &[PointDirect],
        stderr: &[f64],
        glossy: Option<&GlossyMatrices>,
        solver: Option<SolveStats>,
        timings: Timings,
    ) -> BakeReport {
        let nc = self.plan.coefficients;
        let np = results.len();
        let rays_diffuse: u64 = results.iter().map(|r| r.rays).sum();
        let rays_glossy = glossy.map_or(0, |g| g.rays);
        let traced: Vec<&PointDirect> = (0..np)
            .filter(|&p| self.work.traced[p])
            .map(|p| &results[p])
            .collect();
        let stderr_stats = ErrorStats::of((0..np).filter(|&p| self.work.traced[p]).map(|p| {
            stderr[p * nc..(p + 1) * nc]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        }));
        let b = tracer.build_report();
        BakeReport {
            tracer: tracer.name().to_string(),
            tracer_build: TracerSummary {
                triangles: b.triangles,
                dropped_degenerate: b.dropped_degenerate,
                dropped_invalid: b.dropped_invalid,
            },
            timings,
            rays: rays_diffuse + rays_glossy,
            rays_diffuse,
            rays_glossy,
            samples_min: traced.iter().map(|r| r.samples).min().unwrap_or(0),
            samples_mean: if traced.is_empty() {
                0.0
            } else {
                traced.iter().map(|r| r.samples as f64).sum::<f64>() / traced.len() as f64
            },
            samples_max: traced.iter().map(|r| r.samples).max().unwrap_or(0),
            stderr: stderr_stats,
            glossy_stderr: glossy.map(|g| g.stats),
            solver,
            errors: ErrorParts::default(),
            refinement: RefineSummary::default(),
            error_probes: 0,
            rays_refinement: 0,
            rays_hidden: 0,
            memory: PhaseMemory::default(),
            surface: None,
            target: None,
        }
    }
}

/// The share of the points' thread seconds spent in tracer calls (phase 1, and phase 3 when
/// traced here).
fn tracer_fraction(results: &[PointDirect], glossy: Option<&GlossyMatrices>) -> f64 {
    let (tr, all) = glossy.map_or((0.0, 0.0), |g| (g.tracer_seconds, g.seconds));
    let tr: f64 = results.iter().map(|r| r.tracer_seconds).sum::<f64>() + tr;
    let all: f64 = results.iter().map(|r| r.seconds).sum::<f64>() + all;
    if all > 0.0 {
        tr / all
    } else {
        0.0
    }
}
