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
//! [`shard`]). Errors are [`BakeError`]s: bad settings and mesh data are refused before any
//! ray, a foreign or incomplete set of shards before the solve.
//!
//! # Method
//! 1. *Direct* (phase 1, per point, `pass/direct.rs`): cosine-weighted rays from the point's
//!    offset origin (`points/origins.rs`) estimate the unit-albedo shadowed transfer; rays that
//!    hit record the point's bounce row (`gather/hit.rs`). `R` replicates give the standard error
//!    (`sampling/replicates.rs`), and adaptive sampling doubles the count until it meets the
//!    target.
//! 2. *Interreflection* (phase 2, all points, `finish.rs`): the direct transfer times albedo is
//!    the right-hand side of `(I - diag(ρ) H) T = T_direct`, solved per channel by [`solve`]
//!    over the bounce operator of `bounce/`.
//! 3. *Glossy* (phase 3, per point, `pass/glossy.rs`): uniform hemisphere rays estimate the
//!    transfer matrix, gathering the solved transfer at hits when interreflected.
//! 4. *Surface points* (texels, `pass/surface.rs`, [`Bake::with_surface_points`]): a one-bounce
//!    final gather over the solved transfer from any point of the surface.
//!
//! # Folders, in the order the data flows
//! - `points/`: [`mesh`] (the mesh and its bake points), `work.rs` (which points trace what),
//!   `origins.rs` (ray offsets), `morton.rs` (the solve's point order).
//! - [`sampling`]: Sobol points, warps, the sample [`sampling::Stream`]s, replicates.
//! - `pass/`: one file per per-point pass (direct, glossy, surface), each owning its result type
//!   and its pass type (`DirectPass`, `GlossyPass`, `SurfacePass`), all over the one
//!   `PassContext` (bake, tracer, SH evaluator, gather mesh) of `pass/mod.rs`.
//! - `gather/`: bounce hits (`hit.rs`, `bary.rs`), the gather mesh (`mesh.rs`) and its
//!   [`refine`]ment (built by its `Refiner`).
//! - `bounce/`: the bounce operator over the hits and its Morton-ordered block form.
//! - [`solve`]: GMRES / Jacobi on `I - diag(ρ) H`, its columns, the inverse's bound.
//! - `estimate/`: the error's parts (`parts.rs`: noise, discretisation, solve, total) and the
//!   discretisation probes (`discretisation.rs`).
//! - Top level: `settings.rs` ([`BakeSettings`]), [`plan`] ([`BakePlan`]), `report.rs`
//!   ([`BakeReport`]), `output.rs` ([`BakeOutput`]), `error.rs` ([`BakeError`]), [`shard`],
//!   [`memory`], `progress.rs` ([`Progress`]), `finish.rs` (the solve and the output assembly),
//!   [`analytic`] (scenes and transfer integrals with closed forms).

//! # Example
//! ```
//! use prt_core::bake::*;
//! let mesh = analytic_scenes::open_box(2, Albedo::grey(0.8));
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
//! # Ok::<(), prt_core::bake::BakeError>(())
//! ```
//!
//! # Determinism
//! Every point's samples come from scramble seeds hashed from `(seed, point, replicate)`
//! ([`sampling`]); points are processed independently and collected in order, and the solver's
//! reductions are sequential. The output is bit-identical whatever the rayon thread count.

pub mod analytic;
mod bounce;
mod error;
mod estimate;
mod finish;
mod gather;
mod glossy_phase;
pub mod memory;
mod output;
mod pass;
pub mod plan;
mod points;
mod progress;
mod report;
pub mod sampling;
mod settings;
pub mod shard;
pub mod solve;
mod target;
mod target_summary;

/// `--bands auto` is a figure of the probe (`sh/bands.rs`), re-exported for the bake's callers.
pub use crate::sh::bands::{auto_bands, truncation_error, AutoBands};
pub use analytic::{scenes as analytic_scenes, transfer};
pub use error::{BakeError, MeshError, NormalAt};
pub use estimate::parts::{ErrorParts, ErrorStats};
pub use gather::hit::PackedHit;
pub use gather::refine;
pub use gather::refine::RefineSummary;
pub use memory::{MemoryEstimate, PhaseMemory};
pub use output::BakeOutput;
pub use pass::direct::PointDirect;
pub use pass::glossy::PointGlossy;
pub use pass::surface::{SurfacePoint, SurfaceSummary, SurfaceTransfer, SURFACE_BLOCK};
pub use plan::{BakePlan, BouncePlan};
pub use points::mesh;
pub use points::mesh::{Albedo, BakeMesh, BakePoints, Normals};
pub use progress::Progress;
pub use report::{BakeReport, Timings, TracerSummary};
pub use sampling::Strategy;
pub use settings::{BakeSettings, Bounces, RefineSettings, SampleCount, TransferKind};
pub use shard::{Shard, ShardError, ShardResult};
pub use solve::{Method, SolveSettings, SolveStats};
pub use target_summary::{TargetRound, TargetStop, TargetSummary};

use crate::sh::Evaluator64;
use crate::tracer::{ray_offset, Tracer};
use glam::{DVec3, Vec3};
use pass::glossy::GlossyLight;
use points::work::PointWork;
use progress::tick;
use rayon::prelude::*;
use std::sync::atomic::AtomicUsize;
use std::sync::OnceLock;
use std::time::Instant;

/// A prepared bake: settings checked, points built, plan made.
#[derive(Debug, Clone)]
pub struct Bake<'m> {
    mesh: &'m BakeMesh,
    settings: BakeSettings,
    points: BakePoints,
    /// Per point: what it traces (see `point_work.rs`).
    work: PointWork,
    /// How each point's ray origin leaves the surface (see `ray_origins.rs`).
    offset_dirs: Vec<points::origins::OffsetFrame>,
    plan: BakePlan,
    plan_seconds: f64,
    /// The gather mesh, built on first use from the tracer ([`Bake::refine`]).
    refinement: OnceLock<gather::refine::Refinement>,
    /// Points on the surface (texels) that get a final gather ([`Bake::with_surface_points`]).
    surface_points: Vec<SurfacePoint>,
}

/// What one solve point (a bake point or a hidden gather point) traces from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Site {
    pub normal: Option<DVec3>,
    pub albedo: [f64; 3],
    /// Traces diffuse rays (else its transfer is exact).
    pub traced: bool,
    pub origin: Vec3,
    pub samples: SampleCount,
}

impl<'m> Bake<'m> {
    /// Validates `settings` and plans the bake of `mesh`: checks the settings, builds the bake
    /// points, decides what each point traces, makes the plan and the rays' offset origins.
    pub fn new(mesh: &'m BakeMesh, settings: BakeSettings) -> Result<Self, BakeError> {
        let t0 = Instant::now();
        settings.validate()?;
        let points = mesh.bake_points();
        let work = PointWork::decide(mesh, &points, &settings);
        let plan = BakePlan::new(mesh, &settings, &points, &work);
        let offset_dirs = points::origins::offset_directions(mesh, &points);
        Ok(Bake {
            mesh,
            settings,
            points,
            work,
            offset_dirs,
            plan,
            plan_seconds: t0.elapsed().as_secs_f64(),
            refinement: OnceLock::new(),
            surface_points: Vec::new(),
        })
    }

    /// Sets the solve's budget for located bounce hits
    /// ([`solve::SolveSettings::located_memory`]; it changes speed and memory, not results).
    pub fn set_located_memory(&mut self, bytes: u64) {
        self.settings.solver.located_memory = bytes;
    }

    /// Asks for the transfer at `points` on the surface as well (the texels of a texture bake):
    /// the finish gathers it from the solved transfer ([`BakeOutput::surface`], see
    /// `surface.rs`). Fails on a triangle index out of range or barycentrics that are not
    /// finite, non-negative and summing to 1.
    pub fn with_surface_points(mut self, points: Vec<SurfacePoint>) -> Result<Self, BakeError> {
        let nt = self.mesh.indices().len();
        for (i, p) in points.iter().enumerate() {
            let sum: f64 = p.bary.iter().sum();
            let ok = (p.triangle as usize) < nt
                && p.bary.iter().all(|b| b.is_finite() && *b >= 0.0)
                && (sum - 1.0).abs() < 1e-9
                && p.albedo
                    .is_none_or(|a| a.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)));
            if !ok {
                return Err(BakeError::BadSetting {
                    setting: "surface_points",
                    reason: format!(
                    "surface point {i}: triangle {} of {nt}, barycentrics {:?}, albedo {:?}: \
                     needs a triangle of the mesh, barycentrics >= 0 summing to 1 and albedo in [0, 1]",
                        p.triangle, p.bary, p.albedo
                    ),
                });
            }
        }
        // Grey transfer has one channel: a coloured surface albedo needs an RGB bake (an RGB
        // mesh albedo), which the caller decides.
        if self.plan.channels == 1 {
            if let Some((i, a)) = points.iter().enumerate().find_map(|(i, p)| {
                p.albedo
                    .filter(|a| a[0] != a[1] || a[1] != a[2])
                    .map(|a| (i, a))
            }) {
                return Err(BakeError::BadSetting {
                    setting: "surface_points",
                    reason: format!(
                        "surface point {i} has the colour albedo {a:?} but the mesh's albedo is \
                         grey, so the transfer is grey: give the mesh an RGB albedo"
                    ),
                });
            }
        }
        self.surface_points = points;
        Ok(self)
    }

    /// The surface points of [`Bake::with_surface_points`].
    pub fn surface_points(&self) -> &[SurfacePoint] {
        &self.surface_points
    }

    /// Refines the gather mesh with `tracer` (the one [`Bake::run`] will use) if not done yet,
    /// and says what it did: print it with the plan. Deterministic, so every shard of a farm
    /// and the merge get the same gather mesh (each builds it: a pilot of a few rays per point).
    pub fn refine(&self, tracer: &dyn Tracer) -> &RefineSummary {
        &self.refinement(tracer).summary
    }

    fn refinement(&self, tracer: &dyn Tracer) -> &gather::refine::Refinement {
        self.refinement
            .get_or_init(|| gather::refine::Refiner::new(self, tracer).build())
    }

    /// The memory the bake is expected to need at the peak of each phase
    /// ([`MemoryEstimate`]), with the bounce hits predicted by the refinement's pilot (4 to 16
    /// rays per point, run here if [`Bake::refine`] has not run yet; none without interreflection).
    pub fn memory_estimate(&self, tracer: &dyn Tracer) -> MemoryEstimate {
        let r = self.refinement(tracer);
        let hidden = r.mesh.hidden.len();
        let (_, max) = self.settings.samples_bounds();
        let channels = self.plan.channels;
        MemoryEstimate::of(&memory::MemoryInputs {
            vertices: self.plan.vertices,
            triangles: self.plan.triangles,
            points: self.points.len(),
            solve_points: self.points.len() + hidden,
            gather_nodes: r.mesh.nodes.len(),
            traced_samples: (self.plan.points_traced * max + hidden * self.hidden_samples()) as u64,
            replicates: self.settings.replicates,
            coefficients: self.plan.coefficients,
            channels,
            glossy_channels: match (self.settings.glossy, self.interreflects()) {
                (false, _) => 0,
                (true, false) => 1,
                (true, true) => channels,
            },
            interreflects: self.interreflects(),
            hit_fraction: r.summary.pilot_hit_fraction,
            krylov_memory: self.settings.solver.krylov_memory,
            restart: self.settings.solver.restart,
            located_memory: self.settings.solver.located_memory,
        })
    }

    /// Points the solve runs on: the bake points, then the hidden gather points (see
    /// [`refine`]). Shards split these.
    pub fn solve_points(&self, tracer: &dyn Tracer) -> usize {
        self.points.len() + self.refinement(tracer).mesh.hidden.len()
    }

    /// Samples of a hidden gather point: an eighth of a bake point's (its noise averages over
    /// the many bounce hits that gather it), at least 4 per replicate.
    fn hidden_sample_count(&self) -> SampleCount {
        let r = self.settings.replicates;
        match self.settings.samples {
            SampleCount::Fixed(k) => SampleCount::Fixed((k / 8).max(4 * r)),
            SampleCount::Adaptive { target, min, max } => SampleCount::Adaptive {
                target,
                min: (min / 8).max(4 * r),
                max: (max / 8).max(4 * r),
            },
        }
    }

    /// Most samples a hidden gather point takes.
    pub(crate) fn hidden_samples(&self) -> usize {
        let s = BakeSettings {
            samples: self.hidden_sample_count(),
            ..self.settings.clone()
        };
        s.samples_bounds().0
    }

    /// What solve point `p` traces from (bake points first, then hidden points of `g`).
    pub(crate) fn site(&self, g: &gather::mesh::GatherMesh, p: usize) -> Site {
        let np = self.points.len();
        if p < np {
            Site {
                normal: self.points.normal[p],
                albedo: self.points.albedo[p],
                traced: self.work.traced[p],
                origin: self.origin(p),
                samples: self.settings.samples,
            }
        } else {
            let h = &g.hidden[p - np];
            Site {
                normal: Some(h.normal),
                albedo: h.albedo,
                traced: h.albedo.iter().any(|&a| a > 0.0),
                origin: h.origin,
                samples: self.hidden_sample_count(),
            }
        }
    }

    /// The plan (print it before calling [`Bake::run`]).
    pub fn plan(&self) -> &BakePlan {
        &self.plan
    }

    /// Triangles of the mesh (bounce hits name them).
    pub fn triangles(&self) -> usize {
        self.mesh.indices().len()
    }

    /// The bake points.
    pub fn points(&self) -> &BakePoints {
        &self.points
    }

    /// Per point: true if no geometry lies above its tangent plane (it traces no rays).
    pub fn unoccluded(&self) -> &[bool] {
        &self.work.unoccluded
    }

    /// Runs the bake through `tracer` (built from [`BakeMesh::triangles`]).
    pub fn run(&self, tracer: &dyn Tracer) -> Result<BakeOutput, BakeError> {
        self.run_with_progress(tracer, &|_| {})
    }

    /// As [`Bake::run`], calling `progress` from worker threads as points complete. The same as
    /// [`Bake::run_shard`] on [`Shard::ALL`] followed by [`Bake::finish`] (bit for bit), except
    /// that shadowed glossy matrices are traced by the finish straight into the output instead
    /// of per point by the shard and copied (half the memory of the largest output).
    pub fn run_with_progress(
        &self,
        tracer: &dyn Tracer,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<BakeOutput, BakeError> {
        let part = self.run_shard_parts(tracer, Shard::ALL, progress, false)?;
        self.finish_parts(tracer, vec![part], progress, 0)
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
    ) -> Result<ShardResult, BakeError> {
        self.run_shard_parts(tracer, shard, progress, true)
    }

    /// [`Bake::run_shard`], with the shard-side glossy matrices only if `with_glossy`.
    fn run_shard_parts(
        &self,
        tracer: &dyn Tracer,
        shard: Shard,
        progress: &(dyn Fn(Progress) + Sync),
        with_glossy: bool,
    ) -> Result<ShardResult, BakeError> {
        // The gather mesh first (built once, timed apart: `Timings::refine`).
        let gather = &self.refinement(tracer).mesh;
        let t_start = Instant::now();
        let nb = self.settings.bands;
        let np = self.points.len() + gather.hidden.len();
        let ev = Evaluator64::new(nb)?;
        let mine: Vec<usize> = shard.points(np).collect();

        // Phase 1: direct transfer for unit albedo, and hits.
        let phase = memory::PhasePeak::start();
        let direct = self.trace_direct(tracer, &ev, &mine, progress);
        let direct_seconds = t_start.elapsed().as_secs_f64();
        let direct_memory = phase.end();

        // Shadowed glossy needs nothing but the point's own samples: shard-side.
        let t3 = Instant::now();
        let mut glossy = Vec::new();
        if with_glossy && self.shard_glossy_len() > 0 {
            let done = AtomicUsize::new(0);
            let pass = pass::glossy::GlossyPass {
                cx: pass::PassContext::new(self, tracer, &ev, gather),
                light: GlossyLight::Shadowed,
            };
            glossy = mine
                .par_iter()
                .zip(&direct)
                .map(|(&p, d)| {
                    let t = Instant::now();
                    let mut r = pass.point(p, d.samples);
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
            direct_memory,
        })
    }

    /// Phase 1 of the solve points `mine`: their direct transfer for unit albedo (and bounce
    /// hits when the bake interreflects), in the order of `mine`, traced in Morton order of the
    /// points (see `morton.rs`).
    pub(crate) fn trace_direct(
        &self,
        tracer: &dyn Tracer,
        ev: &Evaluator64,
        mine: &[usize],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Vec<PointDirect> {
        let gather = &self.refinement(tracer).mesh;
        let done = AtomicUsize::new(0);
        let traversal =
            points::morton::morton_order(mine.len(), |i| self.site(gather, mine[i]).origin);
        let cx = pass::PassContext::new(self, tracer, ev, gather);
        let pass = pass::direct::DirectPass {
            cx,
            record_hits: self.interreflects(),
        };
        let traced: Vec<(usize, PointDirect)> = traversal
            .par_iter()
            .map(|&i| {
                let t = Instant::now();
                let mut r = pass.point(mine[i]);
                r.seconds = t.elapsed().as_secs_f64();
                tick(progress, &done, "direct", mine.len());
                (i, r)
            })
            .collect();
        let mut direct = vec![PointDirect::default(); mine.len()];
        for (i, r) in traced {
            direct[i] = r;
        }
        direct
    }

    /// Triangle `t`'s vertex positions.
    fn tri_positions(&self, t: usize) -> [Vec3; 3] {
        let pos = self.mesh.positions();
        self.mesh.indices()[t].map(|i| Vec3::from_array(pos[i as usize]))
    }

    /// A surface point of triangle `t` at barycentrics `b` as a hidden point: position, offset
    /// origin, interpolated shading normal and albedo. `None` for a degenerate triangle.
    pub(crate) fn surface_point(&self, t: usize, b: [f64; 3]) -> Option<gather::mesh::HiddenPoint> {
        let p = self.tri_positions(t);
        let g = (p[1] - p[0]).cross(p[2] - p[0]).as_dvec3();
        let gl = g.length();
        if !(gl > 0.0 && gl.is_finite()) {
            return None;
        }
        let cp = self.points.corner_points[t];
        let mut n = DVec3::ZERO;
        let mut albedo = [0.0; 3];
        for k in 0..3 {
            let q = cp[k] as usize;
            n += b[k] * self.points.normal[q].unwrap_or(g / gl);
            for (a, qa) in albedo.iter_mut().zip(self.points.albedo[q]) {
                *a += b[k] * qa;
            }
        }
        let n = if n.length() > 1e-12 {
            n.normalize()
        } else {
            g / gl
        };
        let g = if g.dot(n) < 0.0 { -g / gl } else { g / gl };
        // The ray origin moves 1e-4 of the way to the centroid: a point on the triangle's edge
        // (a midpoint, a pilot hit) may lie on a crease, where an offset along this triangle's
        // normal alone can leave the origin outside the neighbour's plane and leak light.
        let e = 1e-4;
        let inner = b.map(|x| (1.0 - e) * x + e / 3.0);
        let pos = ray_offset::hit_point(&p, inner[1] as f32, inner[2] as f32);
        Some(gather::mesh::HiddenPoint {
            triangle: t as u32,
            bary: b,
            origin: ray_offset::offset_ray_origin_scaled(
                pos,
                g.as_vec3(),
                ray_offset::triangle_scale(&p),
            ),
            normal: n,
            albedo,
        })
    }

    /// The offset ray origin of point `p`.
    fn origin(&self, p: usize) -> Vec3 {
        let v = self.points.vertex[p] as usize;
        self.offset_dirs[p].origin(Vec3::from_array(self.mesh.positions()[v]))
    }
}
