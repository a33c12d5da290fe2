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
//! rays actually land: a *pilot* of [`PILOT_RAYS`] cosine-weighted rays from every traced point
//! (the distribution of its bounce rays) gives hit points; at up to [`MAX_PROBES`] of them per
//! triangle the harmonic-mean distance is measured with [`DISTANCE_RAYS`] rays. Only triangles
//! that could need refinement are probed: those whose longest edge exceeds `edge_ratio` times the
//! shortest pilot ray that reached them (the receiving surface is closer than the triangle is
//! long). On a dense mesh that is almost none, so a bake that needs nothing pays for the pilot
//! alone (about `PILOT_RAYS` rays per point).
//!
//! Splits go level by level over all triangles, at most `max_depth` levels, and stop adding
//! hidden points at the budget (`max(points traced / 2, 1024)`: with an eighth of the samples
//! each, at most ~6% more rays than the bake points trace, or a fixed small amount on tiny
//! scenes); the plan says when the budget stopped a refinement. Everything is deterministic:
//! samples are seeded by point (or probe) id, results are collected in order and the splits
//! decided sequentially.

use crate::bake::gather::mesh::{child_of, children_corners, GatherMesh, Node, NONE};
use crate::bake::settings::RefineSettings;
use crate::bake::{sampling, Bake};
use crate::tracer::{Ray, Tracer};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::Instant;

/// Samples of the final gather at each error probe (the discretisation estimate's).
pub const ERROR_SAMPLES: usize = 256;
/// Pilot rays per traced point.
pub const PILOT_RAYS: usize = 16;
/// Rays per harmonic-mean distance measurement (probes and hidden points).
pub const DISTANCE_RAYS: usize = 32;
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

/// A node being refined.
struct Open {
    tri: u32,
    node: u32,
    depth: u32,
    /// Original-triangle barycentrics of its corners.
    bc: [[f64; 3]; 3],
    /// Indices of the traced probes inside it, with their barycentrics in the node.
    probes: Vec<(usize, [f64; 3])>,
}

/// Harmonic mean of the distances of `rays` (escaping rays count as infinitely far): `∞` when
/// every ray escapes.
fn harmonic_mean(tracer: &dyn Tracer, rays: &[Ray]) -> (f64, Vec<Option<crate::tracer::Hit>>) {
    let mut hits = vec![None; rays.len()];
    tracer.intersect_batch(rays, &mut hits);
    let inv: f64 = hits
        .iter()
        .flatten()
        .map(|h| 1.0 / (h.t as f64).max(1e-30))
        .sum();
    let r = if inv > 0.0 {
        rays.len() as f64 / inv
    } else {
        f64::INFINITY
    };
    (r, hits)
}

/// `n` cosine-weighted rays from `origin` around `normal`, scrambled by `seeds`.
fn cosine_rays(
    strategy: sampling::Strategy,
    seeds: [u32; 2],
    origin: Vec3,
    normal: DVec3,
    n: usize,
) -> Vec<Ray> {
    let (t, b) = normal.any_orthonormal_pair();
    (0..n)
        .map(|i| {
            let l = sampling::cosine_hemisphere(strategy.point(i as u32, seeds));
            Ray::new(origin, (t * l.x + b * l.y + normal * l.z).as_vec3())
        })
        .collect()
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
        let mut mesh = self.grow(&candidates, point_r, &mut summary);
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
    /// and its harmonic-mean distance.
    fn pilot(&self, summary: &mut RefineSummary) -> Pilot {
        let s = &self.bake.settings;
        let np = self.bake.points.len();
        let ntri = self.bake.mesh.indices().len();
        let transports = |t: usize| {
            self.bake.points.corner_points[t]
                .iter()
                .any(|&q| self.bake.points.albedo[q as usize].iter().any(|&a| a > 0.0))
        };
        let pilot: Vec<(f64, Vec<Probe>)> = (0..np)
            .into_par_iter()
            .map(|p| {
                let (Some(n), true) = (self.bake.points.normal[p], self.bake.work.traced[p]) else {
                    return (f64::INFINITY, Vec::new());
                };
                let seeds =
                    sampling::scramble_seeds(s.seed, p as u32, 0, sampling::Stream::RefinePilot);
                let rays = cosine_rays(s.strategy, seeds, self.bake.origin(p), n, PILOT_RAYS);
                let (r, hits) = harmonic_mean(self.tracer, &rays);
                let probes = hits
                    .iter()
                    .flatten()
                    .filter(|h| (h.tri as usize) < ntri && transports(h.tri as usize))
                    .map(|h| Probe {
                        tri: h.tri,
                        u: h.u,
                        v: h.v,
                        t: h.t,
                    })
                    .collect();
                (r, probes)
            })
            .collect();
        let pilot_rays = self.bake.work.traced.iter().filter(|&&t| t).count() * PILOT_RAYS;
        summary.rays += pilot_rays as u64;
        let pilot_hit_count: usize = pilot.iter().map(|(_, h)| h.len()).sum();
        summary.pilot_hit_fraction = pilot_hit_count as f64 / pilot_rays.max(1) as f64;
        let point_r: Vec<f64> = pilot.iter().map(|(r, _)| *r).collect();
        let mut pilot_offsets = Vec::with_capacity(np + 1);
        pilot_offsets.push(0u32);
        for (_, h) in &pilot {
            pilot_offsets.push(pilot_offsets[pilot_offsets.len() - 1] + h.len() as u32);
        }
        let by_tri: Vec<Probe> = pilot.into_iter().flat_map(|(_, h)| h).collect();
        Pilot {
            point_r,
            by_tri,
            pilot_offsets,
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
    fn candidates(&self, by_tri: &[Probe], summary: &mut RefineSummary) -> Vec<(u32, Vec<Probe>)> {
        let rs = self.bake.settings.refine;
        let mut candidates: Vec<(u32, Vec<Probe>)> = Vec::new();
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
                let chosen = (0..k).map(|i| group[i * group.len() / k]).collect();
                candidates.push((group[0].tri, chosen));
            }
        }
        summary.candidate_triangles = candidates.len();
        candidates
    }

    /// The gather mesh over `candidates`, split level by level while a node's longest edge is
    /// more than `edge_ratio` times the closest distance seen from it (its probes' and its
    /// corners', `point_r` for the solve points), within the depth and hidden-point budgets.
    fn grow(
        &self,
        candidates: &[(u32, Vec<Probe>)],
        mut point_r: Vec<f64>,
        summary: &mut RefineSummary,
    ) -> GatherMesh {
        let s = &self.bake.settings;
        let rs = s.refine;
        let np = self.bake.points.len();
        let ntri = self.bake.mesh.indices().len();
        let (probes, probe_r) = self.probe_distances(candidates, summary);
        let traced = self.bake.work.traced.iter().filter(|&&t| t).count();
        let budget = (traced / 2).max(1024);
        let mut grown = Growing {
            mesh: GatherMesh {
                root: vec![NONE; ntri],
                ..Default::default()
            },
            midpoint: HashMap::new(),
            refined: vec![false; ntri],
        };
        let mut open = grown.roots(self.bake, candidates, &probes);
        while !open.is_empty() {
            let mut next = Vec::new();
            let first_new = grown.mesh.hidden.len();
            for o in open {
                let corners = grown.mesh.nodes[o.node as usize].corners;
                let r = o
                    .probes
                    .iter()
                    .map(|&(i, _)| probe_r[i])
                    .chain(corners.iter().map(|&q| point_r[q as usize]))
                    .fold(f64::INFINITY, f64::min);
                let p = self
                    .bake
                    .tri_positions(o.tri as usize)
                    .map(|p| p.as_dvec3());
                let at = |b: [f64; 3]| p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
                let l = longest(o.bc.map(at));
                // (r may be infinite: nothing seen; l <= inf then keeps the node a leaf.)
                if l <= rs.edge_ratio * r || o.depth >= rs.max_depth {
                    continue;
                }
                if grown.mesh.hidden.len() + 3 > budget {
                    summary.budget_reached = true;
                    continue;
                }
                summary.depth = summary.depth.max(o.depth + 1);
                next.extend(grown.split(self.bake, o));
            }
            // Distances at the new hidden points.
            let new_r: Vec<f64> = grown.mesh.hidden[first_new..]
                .par_iter()
                .enumerate()
                .map(|(k, h)| {
                    let id = (np + first_new + k) as u32;
                    let seeds =
                        sampling::scramble_seeds(s.seed, id, 0, sampling::Stream::RefinePilot);
                    let rays = cosine_rays(s.strategy, seeds, h.origin, h.normal, DISTANCE_RAYS);
                    harmonic_mean(self.tracer, &rays).0
                })
                .collect();
            summary.rays += (new_r.len() * DISTANCE_RAYS) as u64;
            point_r.extend(new_r);
            open = next;
        }
        summary.refined_triangles = grown.refined.iter().filter(|&&r| r).count();
        grown.mesh
    }

    /// The candidates' probes `(triangle, barycentrics)` in order, and the harmonic-mean
    /// distance seen from each.
    fn probe_distances(
        &self,
        candidates: &[(u32, Vec<Probe>)],
        summary: &mut RefineSummary,
    ) -> (Vec<(u32, [f64; 3])>, Vec<f64>) {
        let s = &self.bake.settings;
        let probes: Vec<(u32, [f64; 3])> = candidates
            .iter()
            .flat_map(|(t, ps)| {
                ps.iter()
                    .map(|h| (*t, crate::bake::gather::bary::bary(h.u, h.v)))
            })
            .collect();
        let probe_r: Vec<f64> = probes
            .par_iter()
            .enumerate()
            .map(|(i, &(t, b))| {
                let Some(h) = self.bake.surface_point(t as usize, b) else {
                    return f64::INFINITY;
                };
                let seeds =
                    sampling::scramble_seeds(s.seed, i as u32, 0, sampling::Stream::RefineProbe);
                let rays = cosine_rays(s.strategy, seeds, h.origin, h.normal, DISTANCE_RAYS);
                harmonic_mean(self.tracer, &rays).0
            })
            .collect();
        summary.rays += (probes.len() * DISTANCE_RAYS) as u64;
        (probes, probe_r)
    }
}

/// The pilot's result: per bake point its harmonic-mean distance, all pilot hits in point
/// order, and where each point's start.
struct Pilot {
    point_r: Vec<f64>,
    by_tri: Vec<Probe>,
    pilot_offsets: Vec<u32>,
}

/// The longest edge of a triangle.
fn longest(p: [DVec3; 3]) -> f64 {
    (p[1] - p[0])
        .length()
        .max((p[2] - p[1]).length())
        .max((p[0] - p[2]).length())
}

/// The gather mesh as it grows level by level.
struct Growing {
    mesh: GatherMesh,
    /// The hidden point of every edge midpoint made so far, by triangle and quantised
    /// barycentrics (neighbouring nodes share it).
    midpoint: HashMap<(u32, u32, u32), u32>,
    /// Per triangle: split at least once.
    refined: Vec<bool>,
}

impl Growing {
    /// A root node per candidate triangle, open, with its probes (numbered as in `probes`).
    fn roots(
        &mut self,
        bake: &Bake,
        candidates: &[(u32, Vec<Probe>)],
        probes: &[(u32, [f64; 3])],
    ) -> Vec<Open> {
        let ident = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut open: Vec<Open> = Vec::new();
        let mut next_probe = 0;
        for (t, ps) in candidates {
            self.mesh.root[*t as usize] = self.mesh.nodes.len() as u32;
            self.mesh.nodes.push(Node {
                corners: bake.points.corner_points[*t as usize],
                children: NONE,
            });
            let idx = (next_probe..next_probe + ps.len())
                .map(|i| (i, probes[i].1))
                .collect();
            next_probe += ps.len();
            open.push(Open {
                tri: *t,
                node: self.mesh.nodes.len() as u32 - 1,
                depth: 0,
                bc: ident,
                probes: idx,
            });
        }
        open
    }

    /// Splits node `o` into four at its edge midpoints (hidden points, made once per edge) and
    /// hands its probes to the children: the children, open.
    fn split(&mut self, bake: &Bake, o: Open) -> Vec<Open> {
        let np = bake.points.len();
        let key_scale = (1u64 << 24) as f64;
        let corners = self.mesh.nodes[o.node as usize].corners;
        let [b0, b1, b2] = o.bc;
        let mid = |a: [f64; 3], b: [f64; 3]| {
            [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ]
        };
        let mb = [mid(b0, b1), mid(b1, b2), mid(b2, b0)];
        let mut m = [0u32; 3];
        for (k, b) in mb.iter().enumerate() {
            let key = (
                o.tri,
                (b[1] * key_scale).round() as u32,
                (b[2] * key_scale).round() as u32,
            );
            let mesh = &mut self.mesh;
            m[k] = *self.midpoint.entry(key).or_insert_with(|| {
                let h = bake
                    .surface_point(o.tri as usize, *b)
                    .expect("candidates are not degenerate");
                mesh.hidden.push(h);
                (np + mesh.hidden.len() - 1) as u32
            });
        }
        self.refined[o.tri as usize] = true;
        let first = self.mesh.nodes.len() as u32;
        self.mesh.nodes[o.node as usize].children = first;
        let cc = children_corners(corners, m);
        let cb = [
            [b0, mb[0], mb[2]],
            [mb[0], b1, mb[1]],
            [mb[2], mb[1], b2],
            [mb[1], mb[2], mb[0]],
        ];
        let mut kids: Vec<Open> = (0..4)
            .map(|k| Open {
                tri: o.tri,
                node: first + k as u32,
                depth: o.depth + 1,
                bc: cb[k],
                probes: Vec::new(),
            })
            .collect();
        for c in cc {
            self.mesh.nodes.push(Node {
                corners: c,
                children: NONE,
            });
        }
        for (i, b) in o.probes {
            let (k, c) = child_of(b);
            kids[k].probes.push((i, c));
        }
        kids
    }
}
