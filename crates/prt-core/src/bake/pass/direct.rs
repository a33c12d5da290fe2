//! Phase 1 of the bake at one point: the direct (shadowed, no bounce) diffuse transfer for unit
//! albedo, its standard error, and the point's bounce row when the bake interreflects.
//!
//! # Estimator
//! With cosine-weighted directions `ω_k` (density `cos θ / π`) over the point's upper hemisphere,
//! the unit-albedo shadowed transfer `T_i = (1/π) ∫_H V(ω) y_i(ω) cos θ dω` is estimated by
//! `(1/m) Σ_k V(ω_k) y_i(ω_k)`: the `cos θ / π` cancels, unoccluded samples add `y(ω_k)`. Each of
//! the `R` replicates does this with its own scramble; [`crate::bake::sampling::replicates`] turns them into a
//! mean and a standard error. Adaptive sampling doubles `m` per replicate (the new samples are
//! the next points of the same sequences) until the error norm, scaled by the point's largest
//! albedo channel, is at most the target or the next step would pass `max`.
//!
//! Points that trace nothing get the exact unshadowed transfer ([`crate::bake::analytic::transfer::unshadowed`]),
//! zero for zero albedo or without a normal.

use crate::bake::gather::hit::{pack_hits, PackedHit};
use crate::bake::pass::PassContext;
use crate::bake::sampling::replicates::replicate_mean;
use crate::bake::settings::SampleCount;
use crate::bake::{analytic::transfer, sampling};
use crate::sh::Evaluator64;
use crate::tracer::{Hit, Ray, Tracer};
use glam::{DVec3, Vec3};
use std::time::Instant;

/// Phase-1 result of one point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointDirect {
    /// Direct (shadowed, no bounce) diffuse transfer for unit albedo, `bands²` coefficients (the
    /// bake scales it by the point's albedo).
    pub transfer: Vec<f64>,
    /// Standard error of every coefficient of `transfer` over the replicates (empty when
    /// computed exactly).
    pub std_error: Vec<f64>,
    /// Per-replicate means of the unit-albedo transfer minus `transfer`, `R` blocks of
    /// `bands²`, quantised: `replicate_scale * q` (empty when computed exactly). With the
    /// replicates' bounce hits they give the noise of the interreflected transfer; a noise
    /// estimate needs no more than 16 bits of each deviation (2 bytes instead of 8 per entry,
    /// the largest per-point array of a million-point bake).
    pub replicate_deviation: Vec<i16>,
    /// The quantum of `replicate_deviation` (largest |deviation| / 32767).
    pub replicate_scale: f32,
    /// Bounce hits (the point's row of the bounce operator, `bounce/hits.rs`): every
    /// replicate's occluded samples in turn, in sample order; each carries `1/samples` of the
    /// row (empty unless the bake interreflects).
    pub hits: Vec<PackedHit>,
    /// Where each replicate's part of `hits` starts, then `hits.len()` (empty without hits).
    pub hit_offsets: Vec<u32>,
    /// Diffuse samples taken (0 when not traced).
    pub samples: usize,
    /// Rays traced for the point.
    pub rays: u64,
    /// Thread seconds in tracer calls (report only, never in the output).
    pub tracer_seconds: f64,
    /// Thread seconds of the whole point (report only, never in the output).
    pub seconds: f64,
}

/// Phase 1 over the solve points: the context, and whether the points record their bounce hits.
pub(crate) struct DirectPass<'a> {
    pub cx: PassContext<'a>,
    /// Record the bounce hits (the bake interreflects).
    pub record_hits: bool,
}

impl DirectPass<'_> {
    /// Direct transfer (unit albedo) of solve point `p` (a bake point, or a hidden point of the
    /// gather mesh), its standard error and, if `record_hits`, its bounce hits (hits on
    /// triangle ids the mesh does not have occlude but transport nothing).
    pub(crate) fn point(&self, p: usize) -> PointDirect {
        let PassContext {
            bake, tracer, ev, ..
        } = self.cx;
        let nc = ev.len();
        let site = bake.site(self.cx.gather, p);
        let Some(n) = site.normal else {
            return PointDirect {
                transfer: vec![0.0; nc],
                ..Default::default()
            };
        };
        if !site.traced {
            let mut u = vec![0.0; nc];
            if site.albedo.iter().any(|&a| a != 0.0) {
                transfer::unshadowed(ev, n, &mut u);
            }
            return PointDirect {
                transfer: u,
                ..Default::default()
            };
        }
        let s = &bake.settings;
        let reps = s.replicates;
        let ntri = bake.mesh.indices().len();
        let record_hits = self.record_hits;
        let (mut m, target, max_total) = match site.samples {
            SampleCount::Fixed(k) => (k.div_ceil(reps), None, 0),
            SampleCount::Adaptive { target, min, max } => {
                (min.div_ceil(reps).next_power_of_two(), Some(target), max)
            }
        };
        let amax = site.albedo.iter().copied().fold(0.0, f64::max);
        let mut sampler = DirectSampler::new(tracer, ev, site.origin, n, record_hits, ntri, reps);
        let mut acc = vec![0.0; reps * nc];
        let mut start = 0usize;
        let seeds: Vec<[u32; 2]> = (0..reps)
            .map(|r| {
                sampling::scramble_seeds(s.seed, p as u32, r as u32, sampling::Stream::Diffuse)
            })
            .collect();
        let (u, se) = loop {
            // All replicates' new samples in one batch (the tracer's packets fill up).
            sampler.trace_round(s.strategy, &seeds, start..m);
            for (r, &sd) in seeds.iter().enumerate() {
                let a = &mut acc[r * nc..(r + 1) * nc];
                sampler.add_samples(s.strategy, sd, r, start..m, a);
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
        let (hits, hit_offsets) = pack_hits(&sampler.hits);
        let (replicate_deviation, replicate_scale) = quantise_deviations(&acc, &u, m);
        PointDirect {
            transfer: u,
            std_error: se,
            replicate_deviation,
            replicate_scale,
            hits,
            hit_offsets,
            samples: m * reps,
            rays: sampler.rays,
            tracer_seconds: sampler.tracer_seconds,
            seconds: 0.0,
        }
    }
}

/// The diffuse sampling of one point (a bake point, hidden point or error probe): its ray origin
/// and frame, reusable batch buffers, and what it has traced so far.
pub(crate) struct DirectSampler<'a> {
    tracer: &'a dyn Tracer,
    ev: &'a Evaluator64,
    origin: Vec3,
    /// Tangent, bitangent and normal.
    frame: [DVec3; 3],
    record_hits: bool,
    /// Triangles of the mesh: hits on other ids occlude but transport nothing.
    ntri: usize,
    /// Hits `(triangle, u, v)` of every sample so far per replicate, in sample order (with
    /// `record_hits`).
    pub hits: Vec<Vec<(u32, f32, f32)>>,
    /// Samples so far that left the scene (all replicates).
    pub escaped: u64,
    rays: u64,
    tracer_seconds: f64,
    y: Vec<f64>,
    batch: Vec<Ray>,
    dirs: Vec<DVec3>,
    occluded: Vec<bool>,
    closest: Vec<Option<Hit>>,
    /// What `dirs`/`batch` and the results hold: the seeds of each replicate traced together and
    /// the sample range (see [`DirectSampler::trace_round`]).
    round_seeds: Vec<[u32; 2]>,
    round_range: std::ops::Range<usize>,
}

impl<'a> DirectSampler<'a> {
    pub fn new(
        tracer: &'a dyn Tracer,
        ev: &'a Evaluator64,
        origin: Vec3,
        n: DVec3,
        record_hits: bool,
        ntri: usize,
        reps: usize,
    ) -> Self {
        let (t, b) = n.any_orthonormal_pair();
        DirectSampler {
            tracer,
            ev,
            origin,
            frame: [t, b, n],
            record_hits,
            ntri,
            hits: vec![Vec::new(); reps],
            escaped: 0,
            rays: 0,
            tracer_seconds: 0.0,
            y: vec![0.0; ev.len()],
            batch: Vec::new(),
            dirs: Vec::new(),
            occluded: Vec::new(),
            closest: Vec::new(),
            round_seeds: Vec::new(),
            round_range: 0..0,
        }
    }

    /// Traces samples `range` of every replicate whose seeds `seeds` holds, in one tracer batch
    /// (one origin, `seeds.len() * range.len()` directions: the tracer's packets fill up); the
    /// following [`DirectSampler::add_samples`] calls with the same seeds and range consume the
    /// results. Same rays, per-ray answers and accumulation order as tracing each replicate in
    /// its own batch, so the bake does not change.
    pub fn trace_round(
        &mut self,
        strategy: sampling::Strategy,
        seeds: &[[u32; 2]],
        range: std::ops::Range<usize>,
    ) {
        let [t, b, n] = self.frame;
        self.dirs.clear();
        self.batch.clear();
        for &sd in seeds {
            for i in range.clone() {
                let l = sampling::cosine_hemisphere(strategy.point(i as u32, sd));
                let d = t * l.x + b * l.y + n * l.z;
                self.dirs.push(d);
                self.batch.push(Ray::new(self.origin, d.as_vec3()));
            }
        }
        self.rays += self.batch.len() as u64;
        let clock = Instant::now();
        if self.record_hits {
            self.closest.resize(self.batch.len(), None);
            self.tracer.intersect_batch(&self.batch, &mut self.closest);
        } else {
            self.occluded.resize(self.batch.len(), false);
            self.tracer.occluded_batch(&self.batch, &mut self.occluded);
        }
        self.tracer_seconds += clock.elapsed().as_secs_f64();
        self.round_seeds.clear();
        self.round_seeds.extend_from_slice(seeds);
        self.round_range = range;
    }

    /// Adds `y(ω)` of every unoccluded direction of samples `range` of replicate `rep` (below
    /// the `reps` of [`DirectSampler::new`]), scrambled by `seeds`, to `acc`: from the last
    /// [`DirectSampler::trace_round`] if it traced these, else traced now.
    pub fn add_samples(
        &mut self,
        strategy: sampling::Strategy,
        seeds: [u32; 2],
        rep: usize,
        range: std::ops::Range<usize>,
        acc: &mut [f64],
    ) {
        let k = match self.round_seeds.iter().position(|&sd| sd == seeds) {
            Some(k) if self.round_range == range => k,
            _ => {
                self.trace_round(strategy, &[seeds], range.clone());
                0
            }
        };
        let len = range.len();
        let dirs = &self.dirs[k * len..(k + 1) * len];
        if self.record_hits {
            for (d, h) in dirs.iter().zip(&self.closest[k * len..(k + 1) * len]) {
                match h {
                    None => {
                        accumulate(self.ev, *d, &mut self.y, acc);
                        self.escaped += 1;
                    }
                    Some(h) if (h.tri as usize) < self.ntri => {
                        self.hits[rep].push((h.tri, h.u, h.v));
                    }
                    Some(_) => {} // An id the mesh does not have: occludes, transports nothing.
                }
            }
        } else {
            for (d, &o) in dirs.iter().zip(&self.occluded[k * len..(k + 1) * len]) {
                if !o {
                    accumulate(self.ev, *d, &mut self.y, acc);
                    self.escaped += 1;
                }
            }
        }
    }
}

/// The replicates' means `acc_r / m` minus their mean `u`, as 16-bit multiples of one quantum
/// (the largest |deviation| / 32767): the noise estimate's input, 2 bytes per entry.
fn quantise_deviations(acc: &[f64], u: &[f64], m: usize) -> (Vec<i16>, f32) {
    let inv = 1.0 / m as f64;
    let dev = |k: usize| acc[k] * inv - u[k % u.len()];
    let max = (0..acc.len()).fold(0.0f64, |a, k| a.max(dev(k).abs()));
    if max == 0.0 {
        return (vec![0; acc.len()], 0.0);
    }
    let q = max / 32767.0;
    let scale = q as f32;
    // Quantised with the f32 quantum the reader multiplies by (so |q| <= 32767 holds for it).
    let qs = scale as f64;
    let deviations = (0..acc.len())
        .map(|k| (dev(k) / qs).round().clamp(-32767.0, 32767.0) as i16)
        .collect();
    (deviations, scale)
}

/// `acc += y(d)`, with `y` as scratch.
#[inline]
fn accumulate(ev: &Evaluator64, d: DVec3, y: &mut [f64], acc: &mut [f64]) {
    ev.eval_unit_unchecked(d.to_array(), y);
    for (a, v) in acc.iter_mut().zip(y.iter()) {
        *a += v;
    }
}
