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
use crate::bake::estimate::discretisation;
use crate::bake::estimate::parts::{ErrorParts, ErrorStats};
use crate::bake::gather::mesh::GatherMesh;
use crate::bake::gather::refine::RefineSummary;
use crate::bake::memory::{self, PhaseMemory};
use crate::bake::pass::direct::PointDirect;
use crate::bake::pass::glossy::GlossyLight;
use crate::bake::pass::glossy::PointGlossy;
use crate::bake::plan::BouncePlan;
use crate::bake::progress::{tick, Progress};
use crate::bake::report::{BakeReport, Timings, TracerSummary};
use crate::bake::shard::{self, ShardResult};
use crate::bake::solve::{self, SolveStats, SOLVE_BLOCK};
use crate::bake::{Bake, BakeError, BakeOutput};
use crate::sh::Evaluator64;
use crate::tracer::Tracer;
use crate::transfer::{Layout, Transfer};
use rayon::prelude::*;
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

/// Wall seconds of the shards, summed.
#[derive(Debug, Clone, Copy, Default)]
struct ShardSeconds {
    direct: f64,
    glossy: f64,
    total: f64,
}

/// The glossy matrices of every point, and what computing them cost.
#[derive(Debug, Clone)]
struct GlossyPass {
    /// `[point][channel][row][column]`.
    matrices: Vec<f64>,
    /// Standard error of every entry, same layout.
    std_error: Vec<f64>,
    /// Matrices per point.
    channels: usize,
    /// Frobenius norms of the traced points' standard errors.
    stats: ErrorStats,
    rays: u64,
    /// Thread seconds in tracer calls and in the whole pass.
    tracer_seconds: f64,
    seconds: f64,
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
    /// glossy matrices are traced here, as [`Bake::run`] does to write them in place).
    pub(super) fn finish_parts(
        &self,
        tracer: &dyn Tracer,
        shards: Vec<ShardResult>,
        progress: &(dyn Fn(Progress) + Sync),
        glossy_len: usize,
    ) -> Result<BakeOutput, BakeError> {
        let refinement = self.refinement(tracer); // timed apart (`Timings::refine`)
        let t_start = Instant::now();
        let nb = self.settings.bands;
        let nc = nb * nb;
        let gather = &refinement.mesh;
        let real = self.points.len();
        let np = real + gather.hidden.len();
        let ev = Evaluator64::new(nb)?;
        let channels = self.plan.channels;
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
        let (mut results, shard_glossy) = shard::assemble(shards, np)?;

        let albedo = |p: usize| self.site(gather, p).albedo;
        let (mut transfer, mut stderr) = self.direct_with_albedo(&results, &albedo);

        // Phase 2: interreflection.
        let mut memory = PhaseMemory {
            refine: refinement.peak_memory,
            direct: direct_memory,
            ..Default::default()
        };
        let phase = memory::PhasePeak::start();
        let t2 = Instant::now();
        let bounce = BounceHits {
            results: &results,
            gather,
            corner_points: &self.points.corner_points,
        };
        let interreflects = self.interreflects();
        let (mut direct, solver_stats) = if interreflects {
            // Filled block by block from the solves' right-hand sides (the same values as a
            // copy of `transfer`): until a block is written back its pages are not touched,
            // so a one-block solve (grey, up to 4 bands) does not hold the copy beside them.
            let mut direct = vec![0.0; transfer.len()];
            let stats = self.interreflect(&bounce, &mut transfer, &mut direct, &albedo, &stderr);
            (Some(direct), stats)
        } else {
            (None, None)
        };
        let solve_seconds = t2.elapsed().as_secs_f64();
        // What stopping the solve may leave, on every coefficient; fixed bounce counts compute
        // exactly the bounces asked for.
        let solve_error = match self.plan.bounces {
            BouncePlan::Fixed { .. } => 0.0,
            _ => solver_stats.and_then(|s| s.error_bound).unwrap_or(0.0),
        };
        if interreflects {
            memory.solve = phase.end();
        }

        // What the transfer gets wrong: noise (direct and gathered), gather discretisation.
        let phase = memory::PhasePeak::start();
        let t_err = Instant::now();
        let reps = self.settings.replicates;
        let mut noise = discretisation::noise(
            &bounce,
            &albedo,
            interreflects,
            &transfer,
            channels,
            nc,
            reps,
        );
        let (mut bias, disc_stats, gather_bias) = if interreflects {
            self.discretisation(tracer, &ev, refinement, &bounce, &transfer, channels)
        } else {
            (
                vec![0.0; np * channels * nc],
                Default::default(),
                Default::default(),
            )
        };
        let error_seconds = t_err.elapsed().as_secs_f64();
        memory.error = phase.end();
        for r in &mut results {
            r.hits = Vec::new(); // the bounce hits are done with; free them before phase 3
        }
        let hidden_rays: u64 = results[real..].iter().map(|r| r.rays).sum();

        // Surface points (texels): a final gather over the solved transfer of every solve point.
        let phase = memory::PhasePeak::start();
        let surface = (!self.surface_points.is_empty()).then(|| {
            self.surface_pass(
                tracer,
                &ev,
                gather,
                &transfer,
                &gather_bias,
                interreflects,
                solve_error,
                &self.surface_points,
            )
        });
        drop(gather_bias);
        if surface.is_some() {
            memory.surface = phase.end();
        }

        // Phase 3: glossy matrices (already computed by the shards unless interreflected).
        let phase = memory::PhasePeak::start();
        let t3 = Instant::now();
        let glossy = self.settings.glossy.then(|| {
            self.glossy_pass(
                tracer,
                &ev,
                gather,
                &results[..real],
                shard_glossy,
                &transfer,
                progress,
            )
        });
        let glossy_seconds = shard_seconds.glossy + t3.elapsed().as_secs_f64();
        if glossy.is_some() {
            memory.glossy = phase.end();
        }

        // The output holds the bake points only (hidden gather points come after them).
        let per_point = channels * nc;
        transfer.truncate(real * per_point);
        if let Some(d) = direct.as_mut() {
            d.truncate(real * per_point);
        }
        stderr.truncate(real * nc);
        noise.truncate(real * per_point);
        bias.truncate(real * per_point);
        results.truncate(real);

        let (tr, all) = glossy
            .as_ref()
            .map_or((0.0, 0.0), |g| (g.tracer_seconds, g.seconds));
        let timings = Timings {
            plan: self.plan_seconds,
            direct: shard_seconds.direct,
            solve: solve_seconds,
            error: error_seconds,
            refine: refinement.seconds,
            glossy: glossy_seconds,
            surface: surface.as_ref().map_or(0.0, |s| s.summary.seconds),
            total: self.plan_seconds
                + refinement.seconds
                + shard_seconds.total
                + t_start.elapsed().as_secs_f64(),
            tracer_fraction: {
                let tr: f64 = results.iter().map(|r| r.tracer_seconds).sum::<f64>() + tr;
                let all: f64 = results.iter().map(|r| r.seconds).sum::<f64>() + all;
                if all > 0.0 {
                    tr / all
                } else {
                    0.0
                }
            },
        };
        let errors = ErrorParts::of(&noise, &bias, &stderr, channels, nc, solve_error, |p| {
            self.work.traced[p]
        });
        let mut report = self.report(
            tracer,
            &results,
            &stderr,
            glossy.as_ref(),
            solver_stats,
            timings,
        );
        report.errors = errors;
        report.refinement = refinement.summary.clone();
        report.error_probes = disc_stats.probes;
        report.rays_refinement = refinement.summary.rays + disc_stats.rays;
        report.rays_hidden = hidden_rays;
        report.memory = memory.with_peak();
        report.surface = surface.as_ref().map(|s| s.summary);
        report.rays += report.rays_refinement + hidden_rays + report.surface.map_or(0, |s| s.rays);
        let (glossy, glossy_stderr, glossy_channels) = match glossy {
            Some(g) => {
                let l = Layout::matrices(nb, g.channels);
                let m = Transfer::new(l, g.matrices)?;
                (Some(m), Some(Transfer::new(l, g.std_error)?), g.channels)
            }
            None => (None, None, 1),
        };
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

    /// The direct transfer scaled by albedo, `[point][channel][coefficient]`, and its standard
    /// error scaled by each point's largest albedo channel, `[point][coefficient]`.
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
                let (x, st) = solve::solve(&ranked, &scale, &b, w, &settings, fixed);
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

    /// The glossy matrices of every bake point: the shards' when they computed them, else traced
    /// here against the (solved) `transfer` gathered on `gather`.
    #[allow(clippy::too_many_arguments)]
    fn glossy_pass(
        &self,
        tracer: &dyn Tracer,
        ev: &Evaluator64,
        gather: &GatherMesh,
        results: &[PointDirect],
        shard_glossy: Vec<PointGlossy>,
        transfer: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> GlossyPass {
        let np = results.len();
        let nc = self.plan.coefficients;
        let light = if self.interreflects() {
            GlossyLight::Interreflected {
                transfer,
                channels: self.plan.channels,
            }
        } else {
            GlossyLight::Shadowed
        };
        let channels = light.channels();
        let len = channels * nc * nc;
        // Written in place, point by point: the matrices are the largest output (n⁴ entries per
        // point and channel), so no per-point copy of them is ever held beside the result.
        let mut matrices = vec![0.0; np * len];
        let mut std_error = vec![0.0; np * len];
        // Per point: rays, tracer seconds, seconds, Frobenius norm of the standard error.
        let copy = |r: &PointGlossy, m: &mut [f64], se: &mut [f64]| {
            m.copy_from_slice(&r.matrices);
            se.copy_from_slice(&r.std_error);
            let frobenius = r.std_error.iter().map(|x| x * x).sum::<f64>().sqrt();
            (r.rays, r.tracer_seconds, r.seconds, frobenius)
        };
        let chunks = matrices
            .par_chunks_mut(len.max(1))
            .zip(std_error.par_chunks_mut(len.max(1)));
        let per: Vec<(u64, f64, f64, f64)> = if !shard_glossy.is_empty() {
            chunks
                .zip(shard_glossy.par_iter())
                .map(|((m, se), r)| copy(r, m, se))
                .collect()
        } else {
            let done = AtomicUsize::new(0);
            chunks
                .enumerate()
                .map(|(p, (m, se))| {
                    let t = Instant::now();
                    let mut r = self.glossy_point(tracer, ev, gather, p, results[p].samples, light);
                    r.seconds = t.elapsed().as_secs_f64();
                    tick(progress, &done, "glossy", np);
                    copy(&r, m, se)
                })
                .collect()
        };
        drop(shard_glossy);
        let mut pass = GlossyPass {
            matrices,
            std_error,
            channels,
            stats: ErrorStats::default(),
            rays: 0,
            tracer_seconds: 0.0,
            seconds: 0.0,
        };
        for r in &per {
            pass.rays += r.0;
            pass.tracer_seconds += r.1;
            pass.seconds += r.2;
        }
        pass.stats = ErrorStats::of(
            (0..np)
                .filter(|&p| self.work.traced_glossy[p])
                .map(|p| per[p].3),
        );
        pass
    }

    /// The report of a finished bake.
    fn report(
        &self,
        tracer: &dyn Tracer,
        results: &[PointDirect],
        stderr: &[f64],
        glossy: Option<&GlossyPass>,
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
        }
    }
}
