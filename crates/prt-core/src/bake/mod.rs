//! The bake: per-point diffuse transfer vectors and glossy transfer matrices, with shadows and
//! interreflections (Sloan, Kautz & Snyder, "Precomputed Radiance Transfer for Real-Time
//! Rendering in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002).
//!
//! # Conventions
//! - SH as in [`crate::sh`]: real orthonormal, Condon-Shortley phase, index `l(l+1)+m`, z the
//!   polar axis; all directions in the asset's space.
//! - **Diffuse transfer** `T` includes `albedo/π`: exit radiance `L_out = Σ_i T_i L_i` for distant
//!   incident radiance with SH coefficients `L` (see [`transfer`] for each kind's integral).
//!   Grey albedo gives one vector per point, RGB three (channel-major per point).
//! - **Glossy matrices** `M` (row-major `n² × n²`, row = incident coefficient, column = source
//!   coefficient) give transferred incident radiance `L_in = M L` over the point's upper hemisphere.
//! - Transfer lives on *bake points* ([`mesh::BakePoints`]): one per vertex, more where the asset
//!   splits a vertex (split normals, per-face albedo); `corner_points` maps face corners to points.
//!
//! # Flow
//! [`Bake::new`] validates the settings, builds the points and decides per point what is needed
//! (the [`BakePlan`], printable before any work starts): points without geometry above their
//! tangent plane trace no rays (a conservative test: every vertex of the mesh is on or below the
//! plane, within `plane_tolerance` of the bounding-box diagonal), zero-albedo points trace no
//! diffuse rays, grey albedo gives scalar transfer. [`Bake::run`] then traces, solves and returns
//! a [`BakeOutput`] with its [`BakeReport`] (timings, rays, standard errors, solver residual).
//! A farm splits the same work: [`Bake::run_shard`] on every [`Shard`] (any process, any
//! machine), then [`Bake::finish`] on all the [`ShardResult`]s, bit-identical to `run` (see
//! [`shard`]).
//!
//! # Example
//! ```
//! use prt_core::bake::*;
//! let mesh = scenes::open_box(2, Albedo::grey(0.8));
//! let tracer = prt_core::tracer::BruteForceTracer::build(mesh.triangles());
//! let settings = BakeSettings { bands: 3, samples: SampleCount::Fixed(64), ..Default::default() };
//! let bake = Bake::new(&mesh, settings)?;
//! println!("{}", bake.plan()); // what will be computed and skipped, before any ray
//! let out = bake.run(&tracer)?;
//! println!("{}", out.report); // timings, rays, standard errors, solver residual
//! let mut sky = vec![0.0; 9];
//! sky[0] = (4.0 * std::f64::consts::PI).sqrt(); // uniform radiance 1
//! let rgb = out.exit_radiance(0, &sky);
//! assert!(rgb[0] > 0.0 && rgb[0] < 0.8);
//! # Ok::<(), prt_core::sh::ShError>(())
//! ```
//!
//! # Determinism
//! Every point's samples come from scramble seeds hashed from `(seed, point, replicate)`
//! ([`sampling`]); points are processed independently and collected in order, and the solver's
//! reductions are sequential. The output is bit-identical whatever the rayon thread count.

pub mod bands;
pub mod mesh;
pub mod plan;
mod robust;
pub mod sampling;
pub mod scenes;
pub mod shard;
pub mod solver;
pub mod transfer;

pub use bands::{auto_bands, AutoBands};
pub use mesh::{Albedo, BakeMesh, BakePoints, Normals};
pub use plan::{BakePlan, BakeReport, BouncePlan, ErrorStats, Timings, TracerSummary};
pub use sampling::Strategy;
pub use shard::{PointDirect, PointGlossy, Shard, ShardResult};
pub use solver::{Method, SolveSettings, SolveStats};

use crate::sh::{Evaluator64, ShError};
use crate::tracer::{Hit, Ray, Tracer};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Which diffuse transfer to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransferKind {
    Unshadowed,
    Shadowed,
    Interreflected,
}

/// Samples per point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleCount {
    /// This many per point (rounded up to a multiple of the replicate count).
    Fixed(usize),
    /// Double the count per point until the standard error of its transfer (see
    /// [`BakeReport::stderr`]) is at most `target`, between `min` and `max` samples.
    Adaptive { target: f64, min: usize, max: usize },
}

/// Interreflection bounces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bounces {
    /// Solve to the solver tolerance.
    Auto,
    /// Exactly this many bounces (0 = shadowed).
    Fixed(usize),
}

/// Everything a bake is parameterised by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeSettings {
    pub bands: usize,
    pub kind: TransferKind,
    /// Also compute glossy transfer matrices.
    pub glossy: bool,
    pub samples: SampleCount,
    /// Sample generator (Sobol by default).
    #[serde(default)]
    pub strategy: sampling::Strategy,
    /// Independent scrambles per point (>= 2), for the standard error.
    pub replicates: usize,
    pub bounces: Bounces,
    pub solver: SolveSettings,
    pub seed: u64,
    /// Tolerance of the "nothing above the tangent plane" test, relative to the bounding-box
    /// diagonal.
    pub plane_tolerance: f64,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            bands: 4,
            kind: TransferKind::Interreflected,
            glossy: false,
            samples: SampleCount::Fixed(256),
            strategy: sampling::Strategy::Sobol,
            replicates: 8,
            bounces: Bounces::Auto,
            solver: SolveSettings::default(),
            seed: 0,
            plane_tolerance: 1e-6,
        }
    }
}

/// A prepared bake: settings checked, points built, plan made.
#[derive(Debug, Clone)]
pub struct Bake<'m> {
    mesh: &'m BakeMesh,
    settings: BakeSettings,
    points: BakePoints,
    /// Per point: trace diffuse rays / glossy rays; unoccluded.
    traced: Vec<bool>,
    traced_glossy: Vec<bool>,
    unoccluded: Vec<bool>,
    /// Direction each point's ray origin is offset along (see `robust::offset_directions`).
    offset_dirs: Vec<robust::OffsetFrame>,
    plan: BakePlan,
    plan_seconds: f64,
}

/// Progress of a running bake, passed to the callback of [`Bake::run_with_progress`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub phase: &'static str,
    pub done: usize,
    pub total: usize,
}

/// The result of a bake.
#[derive(Debug, Clone)]
pub struct BakeOutput {
    pub bands: usize,
    /// Colour channels of the diffuse transfer: 1 (grey) or 3 (RGB).
    pub channels: usize,
    pub points: BakePoints,
    /// Diffuse transfer, `[point][channel][coefficient]`.
    pub transfer: Vec<f64>,
    /// Direct (shadowed, no bounce) transfer in the layout of `transfer`, kept when bounces ran.
    pub direct: Option<Vec<f64>>,
    /// Standard error of the direct diffuse transfer, `[point][coefficient]`, scaled by the
    /// point's largest albedo channel (0 where computed exactly).
    pub stderr: Vec<f64>,
    /// Glossy matrices `[point][channel][row][column]`, if requested.
    pub glossy: Option<Vec<f64>>,
    /// Standard error of every glossy matrix entry, same layout (0 where computed exactly).
    pub glossy_stderr: Option<Vec<f64>>,
    /// Channels of the glossy matrices: 1, or 3 for interreflected RGB.
    pub glossy_channels: usize,
    pub plan: BakePlan,
    pub report: BakeReport,
}

impl BakeOutput {
    /// Number of coefficients, `bands²`.
    pub fn coefficients(&self) -> usize {
        self.bands * self.bands
    }

    /// Transfer vector of `point`, channel `c` (0 for grey).
    pub fn transfer_of(&self, point: usize, c: usize) -> &[f64] {
        let nc = self.coefficients();
        let o = (point * self.channels + c) * nc;
        &self.transfer[o..o + nc]
    }

    /// Exit radiance RGB at `point` under lighting `light` (SH of any band count: coefficients
    /// beyond the bake's bands are ignored, missing ones count as zero).
    pub fn exit_radiance(&self, point: usize, light: &[f64]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let t = self.transfer_of(point, c.min(self.channels - 1));
            *o = t.iter().zip(light).map(|(a, b)| a * b).sum();
        }
        out
    }

    /// Glossy matrix of `point`, channel `c`, row-major.
    pub fn glossy_of(&self, point: usize, c: usize) -> Option<&[f64]> {
        let n2 = self.coefficients().pow(2);
        let o = (point * self.glossy_channels + c) * n2;
        self.glossy.as_ref().map(|g| &g[o..o + n2])
    }
}

impl<'m> Bake<'m> {
    /// Validates `settings` and plans the bake of `mesh`.
    pub fn new(mesh: &'m BakeMesh, settings: BakeSettings) -> Result<Self, ShError> {
        let t0 = Instant::now();
        let bad = |s: String| Err(ShError::Invalid(s));
        if settings.bands == 0 {
            return Err(ShError::BadBands(0));
        }
        if settings.bands > 32 {
            return bad(format!("bake: {} bands is more than the 32 supported (transfer grows as bands^2, glossy as bands^4)", settings.bands));
        }
        if settings.replicates < 2 || settings.replicates > 64 {
            return bad(format!("bake: replicates must be in 2..=64 (got {}): the standard error needs at least two", settings.replicates));
        }
        match settings.samples {
            SampleCount::Fixed(n) if n < 2 => {
                return bad(format!("bake: {n} samples per point; need at least 2"))
            }
            SampleCount::Adaptive { target, min, max } => {
                if !(target.is_finite() && target > 0.0) {
                    return bad(format!(
                        "bake: target standard error {target} must be positive and finite"
                    ));
                }
                if min < 2 || max < min {
                    return bad(format!(
                        "bake: adaptive sample range {min}..{max} is empty or below 2"
                    ));
                }
            }
            _ => {}
        }
        let s = &settings.solver;
        if !(s.tolerance.is_finite() && s.tolerance > 0.0) || s.restart == 0 {
            return bad(format!(
                "bake: solver tolerance {} must be positive and restart {} non-zero",
                s.tolerance, s.restart
            ));
        }
        if !(settings.plane_tolerance.is_finite() && settings.plane_tolerance >= 0.0) {
            return bad(format!(
                "bake: plane tolerance {} must be >= 0",
                settings.plane_tolerance
            ));
        }

        let points = mesh.bake_points();
        let unoccluded = if settings.kind == TransferKind::Unshadowed {
            vec![true; points.len()]
        } else {
            unoccluded_points(mesh, &points, settings.plane_tolerance)
        };
        let np = points.len();
        let rays_needed = settings.kind != TransferKind::Unshadowed;
        let zero_albedo: Vec<bool> = points
            .albedo
            .iter()
            .map(|a| a.iter().all(|&x| x == 0.0))
            .collect();
        let traced: Vec<bool> = (0..np)
            .map(|p| rays_needed && points.normal[p].is_some() && !unoccluded[p] && !zero_albedo[p])
            .collect();
        let traced_glossy: Vec<bool> = (0..np)
            .map(|p| settings.glossy && rays_needed && points.normal[p].is_some() && !unoccluded[p])
            .collect();
        let grey = mesh.albedo().is_grey();
        let channels = if grey { 1 } else { 3 };
        let count = |v: &[bool]| v.iter().filter(|&&b| b).count();
        let (per_point, glossy_per_point) = samples_bounds(&settings);
        let max_rays = count(&traced) as u64 * per_point as u64
            + count(&traced_glossy) as u64 * glossy_per_point as u64;
        let bounces = if settings.kind != TransferKind::Interreflected {
            BouncePlan::None {
                reason: format!("{:?} transfer", settings.kind).to_lowercase(),
            }
        } else if mesh.albedo().is_zero() {
            BouncePlan::None {
                reason: "albedo is zero everywhere".into(),
            }
        } else if count(&traced) == 0 {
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
                },
            }
        };
        let mut plan = BakePlan {
            bands: settings.bands,
            coefficients: settings.bands * settings.bands,
            kind: settings.kind,
            glossy: settings.glossy,
            channels,
            vertices: mesh.positions().len(),
            triangles: mesh.indices().len(),
            points: np,
            split_vertices: points.split_vertices,
            points_without_normal: points.normal.iter().filter(|n| n.is_none()).count(),
            points_zero_albedo: count(&zero_albedo),
            points_unoccluded: if rays_needed {
                (0..np)
                    .filter(|&p| unoccluded[p] && points.normal[p].is_some())
                    .count()
            } else {
                0
            },
            points_traced: count(&traced),
            points_traced_glossy: count(&traced_glossy),
            samples: settings.samples,
            replicates: settings.replicates,
            sampling: format!(
                "{}, concentric disk + Malley cosine-weighted; uniform hemisphere for glossy",
                settings.strategy.describe()
            ),
            max_rays,
            bounces,
            seed: settings.seed,
            notes: Vec::new(),
        };
        plan.build_notes();
        let offset_dirs = robust::offset_directions(mesh, &points);
        Ok(Bake {
            mesh,
            settings,
            points,
            traced,
            traced_glossy,
            unoccluded,
            offset_dirs,
            plan,
            plan_seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The plan (print it before calling [`Bake::run`]).
    pub fn plan(&self) -> &BakePlan {
        &self.plan
    }

    /// The bake points.
    pub fn points(&self) -> &BakePoints {
        &self.points
    }

    /// Per point: true if no geometry lies above its tangent plane (it traces no rays).
    pub fn unoccluded(&self) -> &[bool] {
        &self.unoccluded
    }

    /// Runs the bake through `tracer` (built from [`BakeMesh::triangles`]).
    pub fn run(&self, tracer: &dyn Tracer) -> Result<BakeOutput, ShError> {
        self.run_with_progress(tracer, &|_| {})
    }

    /// As [`Bake::run`], calling `progress` from worker threads as points complete. The same as
    /// [`Bake::run_shard`] on [`Shard::ALL`] followed by [`Bake::finish`].
    pub fn run_with_progress(
        &self,
        tracer: &dyn Tracer,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<BakeOutput, ShError> {
        let part = self.run_shard(tracer, Shard::ALL, progress)?;
        self.finish(tracer, vec![part], progress)
    }

    /// True if the bake runs an interreflection solve (phase 2).
    fn interreflects(&self) -> bool {
        matches!(
            self.plan.bounces,
            BouncePlan::Fixed { .. } | BouncePlan::Solve { .. }
        )
    }

    /// Glossy entries per point that shards compute (0 when the glossy matrices need the solved
    /// transfer, or are not requested): see [`shard`].
    pub fn shard_glossy_len(&self) -> usize {
        if self.settings.glossy && !self.interreflects() {
            let nc = self.settings.bands * self.settings.bands;
            nc * nc
        } else {
            0
        }
    }

    /// The per-point work of the points of `shard` (see [`shard`]): direct transfer, standard
    /// error and bounce hits, plus the glossy matrices when the bake does not interreflect.
    pub fn run_shard(
        &self,
        tracer: &dyn Tracer,
        shard: Shard,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<ShardResult, ShError> {
        let t_start = Instant::now();
        let nb = self.settings.bands;
        let np = self.points.len();
        let ntri = self.mesh.indices().len();
        let ev = Evaluator64::new(nb)?;
        let interreflect = self.interreflects();
        let mine: Vec<usize> = shard.points(np).collect();

        // Phase 1: direct transfer for unit albedo, and hits.
        let done = AtomicUsize::new(0);
        // `map_init` gives each worker a dense scratch row for merging hits; it is zeroed after
        // every use, so results do not depend on which worker ran which point.
        let direct: Vec<PointDirect> = mine
            .par_iter()
            .map_init(Vec::new, |scratch: &mut Vec<f64>, &p| {
                if interreflect && scratch.len() != np {
                    *scratch = vec![0.0; np];
                }
                let t = Instant::now();
                let mut r = self.direct_point(tracer, &ev, p, interreflect, ntri, scratch);
                r.seconds = t.elapsed().as_secs_f64();
                tick(progress, &done, "direct", mine.len());
                r
            })
            .collect();
        let direct_seconds = t_start.elapsed().as_secs_f64();

        // Shadowed glossy needs nothing but the point's own samples: shard-side.
        let t3 = Instant::now();
        let mut glossy = Vec::new();
        if self.shard_glossy_len() > 0 {
            let done = AtomicUsize::new(0);
            glossy = mine
                .par_iter()
                .zip(&direct)
                .map(|(&p, d)| {
                    let t = Instant::now();
                    let mut r = self.glossy_point(tracer, &ev, p, d.samples, &[], 1, 1, false);
                    r.seconds = t.elapsed().as_secs_f64();
                    tick(progress, &done, "glossy", mine.len());
                    r
                })
                .collect();
        }
        let glossy_seconds = if glossy.is_empty() {
            0.0
        } else {
            t3.elapsed().as_secs_f64()
        };
        Ok(ShardResult {
            shard,
            points: np,
            coefficients: nb * nb,
            direct,
            glossy,
            direct_seconds,
            glossy_seconds,
            total_seconds: t_start.elapsed().as_secs_f64(),
        })
    }

    /// Finishes a bake from the results of all its shards (any order): the interreflection
    /// solve and the glossy matrices that need it, then the output and report. Bit-identical to
    /// [`Bake::run`] for the same settings; refuses an incomplete or foreign set of shards.
    pub fn finish(
        &self,
        tracer: &dyn Tracer,
        shards: Vec<ShardResult>,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<BakeOutput, ShError> {
        let t_start = Instant::now();
        let s = &self.settings;
        let nb = s.bands;
        let nc = nb * nb;
        let np = self.points.len();
        let ev = Evaluator64::new(nb)?;
        let channels = self.plan.channels;
        let interreflect = self.interreflects();
        for part in &shards {
            part.check(np, nc, self.shard_glossy_len())?;
        }
        let shard_seconds: [f64; 3] = shards.iter().fold([0.0; 3], |a, r| {
            [
                a[0] + r.direct_seconds,
                a[1] + r.glossy_seconds,
                a[2] + r.total_seconds,
            ]
        });
        let (mut results, shard_glossy) = shard::assemble(shards, np)?;

        // Direct transfer with albedo, channel-major per point.
        let mut transfer = vec![0.0; np * channels * nc];
        let mut stderr = vec![0.0; np * nc];
        for (p, r) in results.iter().enumerate() {
            let a = self.points.albedo[p];
            let amax = a.iter().copied().fold(0.0, f64::max);
            for (c, &ac) in a.iter().enumerate().take(channels) {
                let o = (p * channels + c) * nc;
                for (t, u) in transfer[o..o + nc].iter_mut().zip(&r.u) {
                    *t = ac * u;
                }
            }
            for i in 0..nc {
                stderr[p * nc + i] = amax * r.se.get(i).copied().unwrap_or(0.0);
            }
        }

        // Phase 2: interreflection.
        let t2 = Instant::now();
        let mut solver_stats = None;
        let mut direct = None;
        if interreflect {
            direct = Some(transfer.clone());
            let h = solver::HitMatrix::from_rows(
                results
                    .iter_mut()
                    .map(|r| std::mem::take(&mut r.hits))
                    .collect(),
            );
            let fixed = match self.plan.bounces {
                BouncePlan::Fixed { bounces } => Some(bounces),
                _ => None,
            };
            let mut agg: Option<SolveStats> = None;
            // One solve per channel and block of at most 16 coefficients (bounded memory).
            const BLOCK: usize = 16;
            for c in 0..channels {
                let scale: Vec<f64> = (0..np).map(|p| self.points.albedo[p][c]).collect();
                for start in (0..nc).step_by(BLOCK) {
                    let w = BLOCK.min(nc - start);
                    let mut b = vec![0.0; np * w];
                    for p in 0..np {
                        let o = (p * channels + c) * nc + start;
                        b[p * w..(p + 1) * w].copy_from_slice(&transfer[o..o + w]);
                    }
                    let (x, st) = solver::solve(&h, &scale, &b, w, &s.solver, fixed);
                    for p in 0..np {
                        let o = (p * channels + c) * nc + start;
                        transfer[o..o + w].copy_from_slice(&x[p * w..(p + 1) * w]);
                    }
                    agg = Some(match agg {
                        None => st,
                        Some(a) => SolveStats {
                            iterations: a.iterations + st.iterations,
                            residual: a.residual.max(st.residual),
                            error_bound: a.error_bound.zip(st.error_bound).map(|(x, y)| x.max(y)),
                            contraction: a.contraction.max(st.contraction),
                            inverse_bound: a
                                .inverse_bound
                                .zip(st.inverse_bound)
                                .map(|(x, y)| x.max(y)),
                            tail_estimate: a
                                .tail_estimate
                                .zip(st.tail_estimate)
                                .map(|(x, y)| x.max(y)),
                            converged: a.converged && st.converged,
                        },
                    });
                }
            }
            solver_stats = agg;
        }
        let solve_seconds = t2.elapsed().as_secs_f64();

        // Phase 3: glossy matrices (already computed by the shards unless interreflected).
        let t3 = Instant::now();
        let (mut glossy, mut glossy_channels, mut glossy_stderr, mut rays_glossy) =
            (None, 1, None, 0u64);
        let mut glossy_se = None;
        // (tracer, total) thread-seconds of the glossy pass.
        let mut glossy_thread_seconds = (0.0, 0.0);
        if s.glossy {
            glossy_channels = if interreflect { channels } else { 1 };
            let per: Vec<PointGlossy> = if !shard_glossy.is_empty() {
                shard_glossy
            } else {
                let done = AtomicUsize::new(0);
                (0..np)
                    .into_par_iter()
                    .map(|p| {
                        let t = Instant::now();
                        let mut r = self.glossy_point(
                            tracer,
                            &ev,
                            p,
                            results[p].samples,
                            &transfer,
                            channels,
                            glossy_channels,
                            interreflect,
                        );
                        r.seconds = t.elapsed().as_secs_f64();
                        tick(progress, &done, "glossy", np);
                        r
                    })
                    .collect()
            };
            let mut g = Vec::with_capacity(np * glossy_channels * nc * nc);
            let mut gse = Vec::with_capacity(np * glossy_channels * nc * nc);
            for r in &per {
                g.extend_from_slice(&r.m);
                gse.extend_from_slice(&r.se);
                rays_glossy += r.rays;
                glossy_thread_seconds.0 += r.tracer_seconds;
                glossy_thread_seconds.1 += r.seconds;
            }
            let frobenius = |p: usize| per[p].se.iter().map(|x| x * x).sum::<f64>().sqrt();
            glossy_stderr = Some(ErrorStats::of(
                (0..np).filter(|&p| self.traced_glossy[p]).map(frobenius),
            ));
            glossy = Some(g);
            glossy_se = Some(gse);
        }
        let glossy_seconds = shard_seconds[1] + t3.elapsed().as_secs_f64();

        let rays_diffuse: u64 = results.iter().map(|r| r.rays).sum();
        let traced: Vec<&PointDirect> = (0..np)
            .filter(|&p| self.traced[p])
            .map(|p| &results[p])
            .collect();
        let stderr_stats = ErrorStats::of((0..np).filter(|&p| self.traced[p]).map(|p| {
            stderr[p * nc..(p + 1) * nc]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        }));
        let b = tracer.build_report();
        let report = BakeReport {
            tracer: tracer.name().to_string(),
            tracer_build: TracerSummary {
                triangles: b.triangles,
                dropped_degenerate: b.dropped_degenerate,
                dropped_invalid: b.dropped_invalid,
            },
            timings: Timings {
                plan: self.plan_seconds,
                direct: shard_seconds[0],
                solve: solve_seconds,
                glossy: glossy_seconds,
                total: self.plan_seconds + shard_seconds[2] + t_start.elapsed().as_secs_f64(),
                tracer_fraction: {
                    let tr: f64 = results.iter().map(|r| r.tracer_seconds).sum::<f64>()
                        + glossy_thread_seconds.0;
                    let all: f64 =
                        results.iter().map(|r| r.seconds).sum::<f64>() + glossy_thread_seconds.1;
                    if all > 0.0 {
                        tr / all
                    } else {
                        0.0
                    }
                },
            },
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
            glossy_stderr,
            solver: solver_stats,
        };
        Ok(BakeOutput {
            bands: nb,
            channels,
            points: self.points.clone(),
            transfer,
            direct,
            stderr,
            glossy,
            glossy_stderr: glossy_se,
            glossy_channels,
            plan: self.plan.clone(),
            report,
        })
    }

    /// Direct transfer (unit albedo) of one point, its standard error and its bounce hits.
    fn direct_point(
        &self,
        tracer: &dyn Tracer,
        ev: &Evaluator64,
        p: usize,
        record_hits: bool,
        ntri: usize,
        scratch: &mut [f64],
    ) -> PointDirect {
        let nc = ev.len();
        let Some(n) = self.points.normal[p] else {
            return PointDirect {
                u: vec![0.0; nc],
                ..Default::default()
            };
        };
        if !self.traced[p] {
            let mut u = vec![0.0; nc];
            if self.points.albedo[p].iter().any(|&a| a != 0.0) {
                transfer::unshadowed(ev, n, &mut u);
            }
            return PointDirect {
                u,
                ..Default::default()
            };
        }
        let s = &self.settings;
        let reps = s.replicates;
        let (mut m, target, max_total) = match s.samples {
            SampleCount::Fixed(k) => (k.div_ceil(reps), None, 0),
            SampleCount::Adaptive { target, min, max } => {
                (min.div_ceil(reps).next_power_of_two(), Some(target), max)
            }
        };
        let origin = self.origin(p);
        let (t, b) = sampling::tangent_frame(n);
        let amax = self.points.albedo[p].iter().copied().fold(0.0, f64::max);
        let mut acc = vec![0.0; reps * nc];
        let mut y = vec![0.0; nc];
        let mut hits_raw: Vec<(u32, f32, f32)> = Vec::new();
        let mut rays = Vec::new();
        let mut dirs = Vec::new();
        let mut occl = Vec::new();
        let mut hits = Vec::new();
        let mut start = 0usize;
        let mut ray_count = 0u64;
        let mut tracer_seconds = 0.0;
        let (u, se) = loop {
            for r in 0..reps {
                let seeds =
                    sampling::scramble_seeds(s.seed, p as u32, r as u32, sampling::STREAM_DIFFUSE);
                dirs.clear();
                rays.clear();
                for i in start..m {
                    let l = sampling::cosine_hemisphere(s.strategy.point(i as u32, seeds));
                    let d = t * l.x + b * l.y + n * l.z;
                    dirs.push(d);
                    rays.push(Ray::new(origin, d.as_vec3()));
                }
                ray_count += rays.len() as u64;
                let a = &mut acc[r * nc..(r + 1) * nc];
                if record_hits {
                    hits.resize(rays.len(), None);
                    let t = Instant::now();
                    tracer.intersect_batch(&rays, &mut hits);
                    tracer_seconds += t.elapsed().as_secs_f64();
                    for (d, h) in dirs.iter().zip(&hits) {
                        match h {
                            None => accumulate(ev, *d, &mut y, a),
                            Some(h) if (h.tri as usize) < ntri => hits_raw.push((h.tri, h.u, h.v)),
                            Some(_) => {} // An id the mesh does not have: occludes, transports nothing.
                        }
                    }
                } else {
                    occl.resize(rays.len(), false);
                    let t = Instant::now();
                    tracer.occluded_batch(&rays, &mut occl);
                    tracer_seconds += t.elapsed().as_secs_f64();
                    for (d, &o) in dirs.iter().zip(&occl) {
                        if !o {
                            accumulate(ev, *d, &mut y, a);
                        }
                    }
                }
            }
            let (u, se) = replicate_mean(&acc, reps, nc, m);
            let done = match target {
                None => true,
                Some(tg) => {
                    let norm = amax * se.iter().map(|x| x * x).sum::<f64>().sqrt();
                    norm <= tg || 2 * m * reps > max_total
                }
            };
            if done {
                break (u, se);
            }
            start = m;
            m *= 2;
        };
        let total = (m * reps) as f64;
        let hits = merge_hits(&hits_raw, &self.points.corner_points, total, scratch);
        PointDirect {
            u,
            se,
            hits,
            samples: m * reps,
            rays: ray_count,
            tracer_seconds,
            seconds: 0.0,
        }
    }

    /// Glossy matrices of one point and their standard errors.
    #[allow(clippy::too_many_arguments)]
    fn glossy_point(
        &self,
        tracer: &dyn Tracer,
        ev: &Evaluator64,
        p: usize,
        samples: usize,
        transfer: &[f64],
        channels: usize,
        gch: usize,
        interreflect: bool,
    ) -> PointGlossy {
        let nc = ev.len();
        let n2 = nc * nc;
        let mut out = vec![0.0; gch * n2];
        let Some(n) = self.points.normal[p] else {
            return PointGlossy {
                m: out,
                se: vec![0.0; gch * n2],
                ..Default::default()
            };
        };
        if !self.traced_glossy[p] {
            transfer::unshadowed_glossy(ev, n, &mut out[..n2]);
            for c in 1..gch {
                out.copy_within(0..n2, c * n2);
            }
            return PointGlossy {
                m: out,
                se: vec![0.0; gch * n2],
                ..Default::default()
            };
        }
        let s = &self.settings;
        let reps = s.replicates;
        let total = if samples > 0 {
            samples
        } else {
            samples_bounds(s).1
        };
        let m = total.div_ceil(reps);
        let origin = self.origin(p);
        let (t, b) = sampling::tangent_frame(n);
        let cp = &self.points.corner_points;
        let mut acc = vec![0.0; reps * gch * n2];
        let mut y = vec![0.0; nc];
        let mut th = vec![0.0; nc];
        let mut rays = Vec::with_capacity(m);
        let mut dirs = Vec::with_capacity(m);
        let mut hits = vec![None; m];
        let mut occl = vec![false; m];
        let mut tracer_seconds = 0.0;
        for r in 0..reps {
            let seeds =
                sampling::scramble_seeds(s.seed, p as u32, r as u32, sampling::STREAM_GLOSSY);
            dirs.clear();
            rays.clear();
            for i in 0..m {
                let l = sampling::uniform_hemisphere(s.strategy.point(i as u32, seeds));
                let d = t * l.x + b * l.y + n * l.z;
                dirs.push(d);
                rays.push(Ray::new(origin, d.as_vec3()));
            }
            let a = &mut acc[r * gch * n2..(r + 1) * gch * n2];
            let t = Instant::now();
            if interreflect {
                tracer.intersect_batch(&rays, &mut hits);
            } else {
                tracer.occluded_batch(&rays, &mut occl);
            }
            tracer_seconds += t.elapsed().as_secs_f64();
            for k in 0..m {
                let blocked = if interreflect {
                    hits[k].is_some()
                } else {
                    occl[k]
                };
                ev.eval_unit_unchecked(dirs[k].to_array(), &mut y);
                if !blocked {
                    for c in 0..gch {
                        transfer::add_outer(&mut a[c * n2..(c + 1) * n2], &y, &y, 1.0);
                    }
                } else if let Some(Hit { tri, u, v, .. }) = hits[k].filter(|_| interreflect) {
                    let Some(corners) = cp.get(tri as usize) else {
                        continue;
                    };
                    let w = bary(u, v);
                    for c in 0..gch {
                        th.fill(0.0);
                        for (q, wq) in corners.iter().zip(w) {
                            let o = (*q as usize * channels + c.min(channels - 1)) * nc;
                            for (x, tv) in th.iter_mut().zip(&transfer[o..o + nc]) {
                                *x += wq * tv;
                            }
                        }
                        transfer::add_outer(&mut a[c * n2..(c + 1) * n2], &y, &th, 1.0);
                    }
                }
            }
        }
        // Hemisphere measure 2π, uniform density: weight 2π / samples.
        let len = gch * n2;
        let (mean, se) = replicate_mean(&acc, reps, len, m);
        for (o, v) in out.iter_mut().zip(&mean) {
            *o = 2.0 * PI * v;
        }
        let se = se.into_iter().map(|x| 2.0 * PI * x).collect();
        PointGlossy {
            m: out,
            se,
            rays: (m * reps) as u64,
            tracer_seconds,
            seconds: 0.0,
        }
    }

    fn origin(&self, p: usize) -> Vec3 {
        let v = self.points.vertex[p] as usize;
        self.offset_dirs[p].origin(Vec3::from_array(self.mesh.positions()[v]))
    }
}

/// Counts one finished point of `phase` and tells `progress`.
fn tick(
    progress: &(dyn Fn(Progress) + Sync),
    done: &AtomicUsize,
    phase: &'static str,
    total: usize,
) {
    let done = done.fetch_add(1, Ordering::Relaxed) + 1;
    progress(Progress { phase, done, total });
}

#[inline]
fn accumulate(ev: &Evaluator64, d: DVec3, y: &mut [f64], acc: &mut [f64]) {
    ev.eval_unit_unchecked(d.to_array(), y);
    for (a, v) in acc.iter_mut().zip(y.iter()) {
        *a += v;
    }
}

/// Mean over replicates of `acc / m`, and the standard error of that mean per entry:
/// `sqrt(Σ_r (x_r - x̄)² / (R (R-1)))`.
fn replicate_mean(acc: &[f64], reps: usize, len: usize, m: usize) -> (Vec<f64>, Vec<f64>) {
    let inv = 1.0 / m as f64;
    let mut mean = vec![0.0; len];
    for r in 0..reps {
        for (x, a) in mean.iter_mut().zip(&acc[r * len..(r + 1) * len]) {
            *x += a * inv;
        }
    }
    for x in &mut mean {
        *x /= reps as f64;
    }
    let mut var = vec![0.0; len];
    for r in 0..reps {
        for ((v, a), mu) in var.iter_mut().zip(&acc[r * len..(r + 1) * len]).zip(&mean) {
            let d = a * inv - mu;
            *v += d * d;
        }
    }
    let k = 1.0 / (reps * (reps - 1)) as f64;
    (mean, var.into_iter().map(|v| (v * k).sqrt()).collect())
}

/// Barycentric weights `(1-u-v, u, v)`, clamped to `[0, 1]` and renormalised so that each hit
/// transports exactly its sample's weight (keeps the rows non-expansive).
#[inline]
fn bary(u: f32, v: f32) -> [f64; 3] {
    let (u, v) = (u as f64, v as f64);
    let w = [
        (1.0 - u - v).clamp(0.0, 1.0),
        u.clamp(0.0, 1.0),
        v.clamp(0.0, 1.0),
    ];
    let s = w[0] + w[1] + w[2];
    if s > 0.0 {
        w.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Bounce row of a point: each hit spreads `1/total` over the hit triangle's points. Summed in
/// the dense `scratch` (all zeros on entry and on return) in sample order, then emitted sorted by
/// point: linear in the hits, no sort of the hits themselves.
fn merge_hits(
    hits: &[(u32, f32, f32)],
    corner_points: &[[u32; 3]],
    total: f64,
    scratch: &mut [f64],
) -> Vec<(u32, f64)> {
    let mut touched: Vec<u32> = Vec::new();
    for &(tri, u, v) in hits {
        let cp = corner_points[tri as usize];
        for (q, w) in cp.iter().zip(bary(u, v)) {
            if w > 0.0 {
                let s = &mut scratch[*q as usize];
                if *s == 0.0 {
                    touched.push(*q);
                }
                *s += w / total;
            }
        }
    }
    touched.sort_unstable();
    touched
        .into_iter()
        .map(|q| {
            let w = std::mem::take(&mut scratch[q as usize]);
            (q, w)
        })
        .collect()
}

/// `(diffuse, glossy)` samples per point the settings can use at most.
fn samples_bounds(s: &BakeSettings) -> (usize, usize) {
    let r = s.replicates;
    match s.samples {
        SampleCount::Fixed(k) => (k.div_ceil(r) * r, k.div_ceil(r) * r),
        SampleCount::Adaptive { min, max, .. } => {
            let mut m = min.div_ceil(r).next_power_of_two();
            while 2 * m * r <= max {
                m *= 2;
            }
            (m * r, m * r)
        }
    }
}

/// Points whose tangent half-space holds no geometry: every referenced vertex `v` has
/// `n·(v - p) <= tol`. Tried first against the 8 corners of the bounding box (which bound every
/// vertex), then against all vertices, stopping at the first above the plane.
fn unoccluded_points(mesh: &BakeMesh, points: &BakePoints, plane_tolerance: f64) -> Vec<bool> {
    let pos = mesh.positions();
    let mut used = vec![false; pos.len()];
    for t in mesh.indices() {
        for &i in t {
            used[i as usize] = true;
        }
    }
    let verts: Vec<DVec3> = (0..pos.len())
        .filter(|&i| used[i])
        .map(|i| mesh::dvec(pos[i]))
        .collect();
    if verts.is_empty() {
        return vec![true; points.len()];
    }
    let (lo, hi) = verts.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(l, h), v| (l.min(*v), h.max(*v)),
    );
    let tol = plane_tolerance * (hi - lo).length();
    let corners: Vec<DVec3> = (0..8)
        .map(|k| {
            DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    (0..points.len())
        .into_par_iter()
        .map(|p| {
            let Some(n) = points.normal[p] else {
                return true;
            };
            let o = mesh::dvec(pos[points.vertex[p] as usize]);
            let h = n.dot(o) + tol;
            corners.iter().all(|c| n.dot(*c) <= h) || verts.iter().all(|v| n.dot(*v) <= h)
        })
        .collect()
}
