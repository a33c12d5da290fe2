//! Deciding the gather mesh (`gather/mesh.rs`): which triangles get hidden gather points,
//! and how deep, before phase 1 traces anything else.
//!
//! # Criterion
//! Linear interpolation over a triangle is to be trusted where the transfer varies slowly across
//! it. Irradiance near a surface varies on the scale of the distance to what the surface sees:
//! Ward, Rubinstein & Clear ("A Ray Tracing Solution for Diffuse Interreflection", SIGGRAPH
//! 1988, eq. 3) bound its change over a step `d` by `d / R`, `R` the harmonic mean distance of
//! the hemisphere's rays (rays that escape count as infinitely far). A node of the gather mesh is
//! split while its longest edge `L` exceeds `edge_ratio × R`, `R` being the least of the
//! harmonic-mean distances measured at its corners and at the *probes* inside it.
//!
//! # Probes: where bounces land
//! The corners of a big triangle may see nothing the triangle's interior sees (the corners of a
//! floor far from the object standing on it), so the distances are also measured where bounce
//! rays actually land: a *pilot* of cosine-weighted rays from every traced point (the
//! distribution of its bounce rays) gives hit points; at up to [`MAX_PROBES`] of them per
//! triangle the harmonic-mean distance is measured with [`DISTANCE_RAYS`] rays. Only triangles
//! that could need refinement are probed: those whose longest edge exceeds `edge_ratio` times the
//! shortest pilot ray that reached them (the receiving surface is closer than the triangle is
//! long).
//!
//! # What a dense mesh pays
//! A point traces [`PILOT_FIRST`] pilot rays, and the rest of its [`PILOT_RAYS`] only when one of
//! them lands close enough to make its triangle a candidate: on a dense mesh most points' first
//! answer is that their bounces land on triangles small enough, and more rays would not change
//! it. Distances are then measured lazily (`gather/grow.rs`): a node stops measuring at the first
//! distance that splits it, and nothing is measured for nodes the depth limit or the budget stops.
//! On the 104k-vertex armadillo at 256 samples this cut the refinement's rays from 5.9 M to
//! 1.2 M (docs/performance.md).
//!
//! Splits go level by level over all triangles, at most `max_depth` levels, and stop adding
//! hidden points at the budget (`max(hidden_budget × points traced, 1024)`, by default half the
//! traced points: with an eighth of the samples each, at most ~6% more rays than the bake points
//! trace, or a fixed small amount on tiny scenes); the plan says when the budget stopped a
//! refinement. A target on the total error deepens the refinement round by round
//! (`bake/target.rs`). Everything is deterministic: samples are seeded by point (or probe) id,
//! results are collected in order and the splits decided in order.

pub use crate::bake::gather::distance::DISTANCE_RAYS;
use crate::bake::gather::distance::{cosine_rays, harmonic_mean};
use crate::bake::gather::grow::{grow, longest, Candidate, GrowContext};
use crate::bake::gather::mesh::GatherMesh;
use crate::bake::settings::RefineSettings;
use crate::bake::{sampling, Bake};
use crate::tracer::{Hit, Tracer};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Samples of the final gather at each error probe (the discretisation estimate's).
pub const ERROR_SAMPLES: usize = 256;
/// Pilot rays per traced point at most.
pub const PILOT_RAYS: usize = 16;
/// Pilot rays of a point whose first answer is clear (see [`Refiner::pilot`]).
pub const PILOT_FIRST: usize = 4;
/// Probes per candidate triangle at most.
pub const MAX_PROBES: usize = 8;

/// What the refinement did, for the plan and the report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RefineSummary {
    pub enabled: bool,
    /// Pilot and distance rays traced.
    pub rays: u64,
    /// Triangles some pilot ray reached.
    pub receiving_triangles: usize,
    /// Triangles probed (longer than `edge_ratio` times the closest pilot hit).
    pub candidate_triangles: usize,
    pub refined_triangles: usize,
    pub hidden_points: usize,
    /// Deepest level reached.
    pub depth: u32,
    /// True if the hidden-point budget stopped a split.
    pub budget_reached: bool,
    /// Samples per hidden point.
    pub hidden_samples: usize,
    /// Fraction of the pilot rays that hit the mesh: an estimate of the bounce hits the bake
    /// will store (the plan's memory estimate).
    #[serde(default)]
    pub pilot_hit_fraction: f64,
}

impl RefineSummary {
    /// One line for the plan.
    pub fn note(&self, settings: &RefineSettings) -> String {
        if !self.enabled {
            return "gather refinement: off (bounce hits interpolate their triangle's corners)"
                .into();
        }
        let mut s = format!(
            "gather refinement: {} of {} receiving triangles refined into {} hidden gather points (depth {}, {} samples each): their longest edge exceeds {} x the harmonic-mean distance to what they see; {} candidates probed, {} pilot/probe rays",
            self.refined_triangles,
            self.receiving_triangles,
            self.hidden_points,
            self.depth,
            self.hidden_samples,
            settings.edge_ratio,
            self.candidate_triangles,
            self.rays
        );
        if self.budget_reached {
            s.push_str("; stopped at the hidden-point budget");
        }
        s
    }
}

/// The gather mesh and its summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Refinement {
    pub mesh: GatherMesh,
    pub summary: RefineSummary,
    /// Pilot hits `(triangle, u, v)` kept for the discretisation estimate
    /// ([`crate::bake::estimate::discretisation`]): every k-th in point order, at most a quarter of the traced
    /// points and about 5% of the bake's diffuse rays (at least 1024).
    pub error_probes: Vec<(u32, f32, f32)>,
    /// Every bake point's pilot hits `(triangle, u, v)`: point `p`'s are
    /// `pilot_hits[pilot_offsets[p]..pilot_offsets[p + 1]]` (a sample of where its bounces land).
    pub pilot_hits: Vec<(u32, f32, f32)>,
    pub pilot_offsets: Vec<u32>,
    /// Wall seconds of building it.
    pub seconds: f64,
    /// Peak resident bytes while building it.
    pub peak_memory: u64,
}

/// A pilot hit: where a bounce ray of some point lands.
#[derive(Debug, Clone, Copy)]
struct Probe {
    tri: u32,
    u: f32,
    v: f32,
    /// Distance from the point that shot it.
    t: f32,
}

/// The gather mesh's construction (see the module docs) for one bake and the tracer it runs
/// with.
pub(crate) struct Refiner<'a> {
    bake: &'a Bake<'a>,
    tracer: &'a dyn Tracer,
}

impl<'a> Refiner<'a> {
    pub(crate) fn new(bake: &'a Bake<'a>, tracer: &'a dyn Tracer) -> Self {
        Refiner { bake, tracer }
    }

    /// Builds the gather mesh (see the module docs). Empty when refinement is off, the bake does
    /// not interreflect or no pilot ray needs it.
    pub(crate) fn build(&self) -> Refinement {
        let phase = crate::bake::memory::PhasePeak::start();
        let mut r = self.build_unmeasured();
        r.peak_memory = phase.end();
        r
    }

    fn build_unmeasured(&self) -> Refinement {
        let t0 = Instant::now();
        let rs = self.bake.settings.refine;
        let mut summary = RefineSummary {
            enabled: rs.enabled && self.bake.interreflects(),
            hidden_samples: self.bake.hidden_samples(),
            ..Default::default()
        };
        if !self.bake.interreflects() {
            return Refinement {
                summary,
                ..Default::default()
            };
        }
        let Pilot {
            point_r,
            mut by_tri,
            pilot_offsets,
        } = self.pilot(&mut summary);
        let pilot_hits: Vec<(u32, f32, f32)> = by_tri.iter().map(|h| (h.tri, h.u, h.v)).collect();
        let error_probes = self.error_probes(&by_tri);
        if !rs.enabled {
            return Refinement {
                seconds: t0.elapsed().as_secs_f64(),
                mesh: GatherMesh::default(),
                summary,
                error_probes,
                pilot_hits,
                pilot_offsets,
                peak_memory: 0,
            };
        }
        by_tri.sort_by_key(|h| h.tri); // stable: point order within a triangle
        let candidates = self.candidates(&by_tri, &mut summary);
        let traced = self.bake.work.traced.iter().filter(|&&t| t).count();
        let cx = GrowContext {
            bake: self.bake,
            tracer: self.tracer,
            budget: ((traced as f64 * rs.hidden_budget) as usize).max(1024),
        };
        let (mut mesh, grown) = grow(&cx, &candidates, point_r);
        summary.rays += grown.rays;
        summary.depth = grown.depth;
        summary.budget_reached = grown.budget_reached;
        summary.refined_triangles = grown.refined_triangles;
        summary.hidden_points = mesh.hidden.len();
        if mesh.hidden.is_empty() {
            mesh = GatherMesh::default();
        }
        Refinement {
            seconds: t0.elapsed().as_secs_f64(),
            mesh,
            summary,
            error_probes,
            pilot_hits,
            pilot_offsets,
            peak_memory: 0,
        }
    }

    /// Pilot: where each traced point's bounce rays land (on triangles that transport light),
    /// and its harmonic-mean distance. A point traces [`PILOT_FIRST`] rays, and the rest of its
    /// [`PILOT_RAYS`] only when one of them lands close enough to make a candidate (a triangle
    /// longer than `edge_ratio` times the hit's distance): on a dense mesh most points' first
    /// answer is that their bounces land on triangles small enough, and their other rays would
    /// not change it. The extra rays continue the same sequence, so a point that traces them
    /// all has the pilot it would have with [`PILOT_RAYS`] from the start.
    fn pilot(&self, summary: &mut RefineSummary) -> Pilot {
        let np = self.bake.points.len();
        let rs = self.bake.settings.refine;
        // Longest edge per triangle, for the candidate test (none when refinement is off:
        // the pilot only feeds the error estimate then).
        let edge: Vec<f64> = if rs.enabled {
            (0..self.bake.mesh.indices().len())
                .into_par_iter()
                .map(|t| longest(self.bake.tri_positions(t).map(|p| p.as_dvec3())))
                .collect()
        } else {
            Vec::new()
        };
        // Traced in Morton order of the points, as the bake's rays are (neighbouring points'
        // rays reach the same nodes of the BVH), kept in point order.
        let order = crate::bake::points::morton::morton_order(np, |p| self.bake.origin(p));
        let traced: Vec<(usize, PointPilot)> = order
            .par_iter()
            .map(|&p| (p, self.point_pilot(p, &edge)))
            .collect();
        let mut pilot: Vec<PointPilot> = (0..np).map(|_| PointPilot::default()).collect();
        for (p, q) in traced {
            pilot[p] = q;
        }
        let pilot_rays: usize = pilot.iter().map(|q| q.rays).sum();
        summary.rays += pilot_rays as u64;
        let pilot_hit_count: usize = pilot.iter().map(|q| q.hits.len()).sum();
        summary.pilot_hit_fraction = pilot_hit_count as f64 / pilot_rays.max(1) as f64;
        let point_r: Vec<f64> = pilot.iter().map(|q| q.r).collect();
        let mut pilot_offsets = Vec::with_capacity(np + 1);
        pilot_offsets.push(0u32);
        for q in &pilot {
            pilot_offsets.push(pilot_offsets[pilot_offsets.len() - 1] + q.hits.len() as u32);
        }
        let by_tri: Vec<Probe> = pilot.into_iter().flat_map(|q| q.hits).collect();
        Pilot {
            point_r,
            by_tri,
            pilot_offsets,
        }
    }

    /// Point `p`'s pilot (see [`Refiner::pilot`]), `edge` the longest edge of every triangle.
    fn point_pilot(&self, p: usize, edge: &[f64]) -> PointPilot {
        let s = &self.bake.settings;
        let ntri = self.bake.mesh.indices().len();
        let (Some(n), true) = (self.bake.points.normal[p], self.bake.work.traced[p]) else {
            return PointPilot {
                r: f64::INFINITY,
                hits: Vec::new(),
                rays: 0,
            };
        };
        let transports = |t: usize| {
            self.bake.points.corner_points[t]
                .iter()
                .any(|&q| self.bake.points.albedo[q as usize].iter().any(|&a| a > 0.0))
        };
        let seeds = sampling::scramble_seeds(s.seed, p as u32, 0, sampling::Stream::RefinePilot);
        let rays = cosine_rays(s.strategy, seeds, self.bake.origin(p), n, PILOT_RAYS);
        let mut hits = vec![None; PILOT_RAYS];
        self.tracer
            .intersect_batch(&rays[..PILOT_FIRST], &mut hits[..PILOT_FIRST]);
        let close = |h: &Hit| {
            edge.get(h.tri as usize)
                .is_some_and(|&l| l > s.refine.edge_ratio * h.t as f64)
        };
        let traced = if hits[..PILOT_FIRST].iter().flatten().any(close) {
            self.tracer
                .intersect_batch(&rays[PILOT_FIRST..], &mut hits[PILOT_FIRST..]);
            PILOT_RAYS
        } else {
            PILOT_FIRST
        };
        let hits = &hits[..traced];
        PointPilot {
            r: harmonic_mean(hits),
            hits: hits
                .iter()
                .flatten()
                .filter(|h| (h.tri as usize) < ntri && transports(h.tri as usize))
                .map(|h| Probe {
                    tri: h.tri,
                    u: h.u,
                    v: h.v,
                    t: h.t,
                })
                .collect(),
            rays: traced,
        }
    }

    /// Error probes, every k-th pilot hit of `hits` (in point order): a quarter of the traced
    /// points, but their final gathers at most ~5% of the bake's diffuse rays, and at least 1024.
    fn error_probes(&self, hits: &[Probe]) -> Vec<(u32, f32, f32)> {
        let traced = self.bake.work.traced.iter().filter(|&&t| t).count();
        let (_, samples) = self.bake.settings.samples_bounds();
        let probes = (traced / 4)
            .min(traced * samples / (20 * ERROR_SAMPLES))
            .max(1024);
        let step = hits.len().div_ceil(probes).max(1);
        hits.iter()
            .step_by(step)
            .map(|h| (h.tri, h.u, h.v))
            .collect()
    }

    /// Candidate triangles (longer than `edge_ratio` times the closest pilot hit's distance,
    /// not degenerate) and up to [`MAX_PROBES`] of their pilot hits, from the pilot hits sorted
    /// by triangle.
    fn candidates(&self, by_tri: &[Probe], summary: &mut RefineSummary) -> Vec<Candidate> {
        let rs = self.bake.settings.refine;
        let mut candidates: Vec<Candidate> = Vec::new();
        for group in by_tri.chunk_by(|a, b| a.tri == b.tri) {
            summary.receiving_triangles += 1;
            let t = group[0].tri as usize;
            let l = longest(self.bake.tri_positions(t).map(|p| p.as_dvec3()));
            let closest = group
                .iter()
                .map(|h| h.t as f64)
                .fold(f64::INFINITY, f64::min);
            if l > rs.edge_ratio * closest && self.bake.surface_point(t, [1.0 / 3.0; 3]).is_some() {
                let k = group.len().min(MAX_PROBES);
                let probes = (0..k)
                    .map(|i| {
                        let h = group[i * group.len() / k];
                        crate::bake::gather::bary::bary(h.u, h.v)
                    })
                    .collect();
                candidates.push(Candidate {
                    tri: group[0].tri,
                    probes,
                });
            }
        }
        summary.candidate_triangles = candidates.len();
        candidates
    }
}

/// One point's pilot: its harmonic-mean distance, its hits on triangles that transport light,
/// and the rays it traced.
#[derive(Default)]
struct PointPilot {
    r: f64,
    hits: Vec<Probe>,
    rays: usize,
}

/// The pilot's result: per bake point its harmonic-mean distance, all pilot hits in point
/// order, and where each point's start.
struct Pilot {
    point_r: Vec<f64>,
    by_tri: Vec<Probe>,
    pilot_offsets: Vec<u32>,
}
