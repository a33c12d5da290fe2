//! What the bake gets wrong, per point, besides the direct transfer's noise: the noise carried
//! through the bounce gather, and the discretisation error of the gather (the transfer at a
//! bounce hit is interpolated from the points around it, not traced there).
//!
//! # Noise of the interreflected transfer
//! The solved transfer of point `p` is `T_p = ρ_p (D_p + H_p T)`: its direct part and the solved
//! transfer gathered at its bounce hits. Each replicate `r` of `p` has its own direct estimate
//! `D_{p,r}` and its own bounce row `H_{p,r}` (the replicate's part of `H_p`, scaled by `R`), so
//! `X_r = ρ_p (D_{p,r} + H_{p,r} T)` are `R` independent estimates of `T_p` given `T`, and their
//! spread is the standard error of `T_p` with both the direct and the gathered noise (the
//! randomised-QMC replicate estimator of [`crate::bake::sampling::replicates`]). It leaves out the noise of the
//! gathered `T` itself, which the gather averages over the many points it interpolates.
//!
//! # Discretisation of the gather (a posteriori)
//! At *error probes* (pilot hits of [`crate::bake::gather::refine`]: a random subset of where bounce rays land)
//! the transfer is traced with a one-bounce final gather, `T*(x) = ρ(x) (D(x) + H(x) T)` with
//! [`ERROR_SAMPLES`](crate::bake::gather::refine::ERROR_SAMPLES) samples, and compared with the interpolation the bake uses there,
//! `T̃(x) = Σ_k w_k T_k`. The difference `δ(x) = T̃(x) - T*(x)` is the gather's bias at `x` (its
//! second-order part, the interpolation at `x`'s own hits, is smaller by `ρ H`). The probes' `δ`
//! are averaged per cell of a virtual 8 x 8 subdivision of each triangle (and per triangle),
//! shrunk towards 0 by their own noise (positive-part James-Stein: `b (1 - var/b²)⁺`). The bias
//! of a bake point's `T_p` is `ρ_p h_p` times the mean of those cell values at the point's own
//! pilot hits (`h_p` its occluded fraction; the pilot hits sample where its bounces land, so
//! the bias follows the point: the underside of an object over a coarse floor gathers the
//! floor right under it). Hidden points share the probes' `δ` among the points each probe
//! interpolates instead, `ρ_p Σ_q H_pq b_q`. The bias is signed, per channel and coefficient:
//! exit radiance errors of different coefficients add coherently.

use crate::bake::bounce::hits::BounceHits;
use crate::bake::gather::hit::interpolate_transfer;
use crate::bake::gather::refine::{Refinement, ERROR_SAMPLES};
use crate::bake::pass::direct::DirectSampler;
use crate::bake::pass::PassContext;
use crate::bake::sampling;
use crate::bake::sampling::replicates::replicate_mean;
use crate::bake::solve::rows::BounceRows;
use rayon::prelude::*;
use std::collections::HashMap;

/// What the replicate noise ([`ReplicateNoise::noise`]) reads of the bake.
pub(crate) struct ReplicateNoise<'a> {
    /// The bounce hits (by replicate, `hit_offsets`), counted when `bounced`.
    pub hits: &'a BounceHits<'a>,
    pub albedo: &'a (dyn Fn(usize) -> [f64; 3] + Sync),
    /// Each solve point's position: points are taken in Morton order of it.
    pub position: &'a (dyn Fn(usize) -> glam::Vec3 + Sync),
    pub bounced: bool,
    /// The solved transfer, `[point][channel][coefficient]`.
    pub transfer: &'a [f64],
    pub channels: usize,
    pub nc: usize,
    pub reps: usize,
}

impl ReplicateNoise<'_> {
    /// Per solve point, channel and coefficient: the 1-sigma noise of the transfer (see the
    /// module docs), `[point][channel][coefficient]`. Points go in Morton order of their
    /// positions: neighbours' bounces land on the same surfaces, so the transfer rows they
    /// gather are read while still in cache (one gather of every hit: a solve iteration's work).
    pub(crate) fn noise(&self) -> Vec<f64> {
        let len = self.channels * self.nc;
        let np = self.hits.results.len();
        let mut out = vec![0.0; np * len];
        if len == 0 {
            return out;
        }
        let order = crate::bake::points::morton::morton_order(np, self.position);
        // A batch at a time through a small buffer, then into place: no second full array.
        let mut buf = vec![0.0; NOISE_BATCH.min(np) * len];
        for batch in order.chunks(NOISE_BATCH) {
            let buf = &mut buf[..batch.len() * len];
            buf.par_chunks_mut(len)
                .zip(batch.par_iter())
                .for_each(|(o, &p)| self.point(p, o));
            for (k, &p) in batch.iter().enumerate() {
                out[p * len..(p + 1) * len].copy_from_slice(&buf[k * len..(k + 1) * len]);
            }
        }
        out
    }

    /// Point `p`'s 1-sigma noise into `out` (`len` values; zero without replicates).
    fn point(&self, p: usize, out: &mut [f64]) {
        let (channels, nc, reps) = (self.channels, self.nc, self.reps);
        let len = channels * nc;
        let h = self.hits;
        let d = &h.results[p];
        out.fill(0.0);
        if d.replicate_deviation.len() != reps * nc {
            return;
        }
        let q = d.replicate_scale as f64;
        let a = (self.albedo)(p);
        // X_r = ρ (D_r + R H_r T), all channels at once (`transfer` rows are `len` long), less
        // the common ρ D, which leaves their spread unchanged: D_r - D is what is stored.
        let mut x = vec![0.0; reps * len];
        let mut gathered = vec![0.0; len];
        for r in 0..reps {
            let xr = &mut x[r * len..(r + 1) * len];
            let dr = &d.replicate_deviation[r * nc..(r + 1) * nc];
            if self.bounced && d.hit_offsets.len() == reps + 1 {
                let (s, e) = (d.hit_offsets[r] as usize, d.hit_offsets[r + 1] as usize);
                h.gather_hits(p, &d.hits[s..e], self.transfer, len, &mut gathered);
            }
            for c in 0..channels {
                for i in 0..nc {
                    let g = reps as f64 * gathered[c * nc + i];
                    xr[c * nc + i] = a[c] * (q * dr[i] as f64 + g);
                }
            }
        }
        out.copy_from_slice(&replicate_mean(&x, reps, len, 1).1);
    }
}

/// Points per batch of [`ReplicateNoise::noise`].
const NOISE_BATCH: usize = 1 << 16;

/// What the discretisation estimate measured.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DiscretisationStats {
    pub probes: usize,
    pub rays: u64,
}

/// One error probe's measurement: the points its hit interpolates, their weights, `δ` and its
/// variance (`[channel][coefficient]` each).
struct Probe {
    corners: [u32; 3],
    weights: [f64; 3],
    delta: Vec<f64>,
    var: Vec<f64>,
}

/// The gather's bias per solve point, `[point][channel][coefficient]`, signed (see the module
/// docs), from the error probes and pilot hits of `refinement` on its gather mesh (the
/// context's), given the solved `transfer` and the bounce operator `h`.
pub(crate) fn discretisation(
    cx: &PassContext,
    refinement: &Refinement,
    h: &BounceHits,
    transfer: &[f64],
) -> (Vec<f64>, DiscretisationStats, GatherBias) {
    let probes = &refinement.error_probes;
    let s = &cx.bake.settings;
    let reps = s.replicates;
    let m = ERROR_SAMPLES.div_ceil(reps).max(2);
    let measured: Vec<Option<Probe>> = probes
        .par_iter()
        .enumerate()
        .map(|(i, &(tri, u, v))| measure_probe(cx, transfer, i, (tri, u, v), m))
        .collect();
    let stats = DiscretisationStats {
        probes: measured.iter().flatten().count(),
        rays: (measured.iter().flatten().count() * m * reps) as u64,
    };
    let len = cx.bake.plan.channels * cx.ev.len();
    let gather_bias = GatherBias::of(probes, &measured, len);
    let bias_at = shrunk_probe_bias(&measured, h.rows(), len);
    let out = point_bias(cx, refinement, h, &gather_bias, &bias_at);
    (out, stats, gather_bias)
}

/// Probe `i` at the hit `(tri, u, v)`: the one-bounce final gather `T*` with `m` samples per
/// replicate against the interpolation `T̃` the bake uses there (None off a triangle with area).
fn measure_probe(
    cx: &PassContext,
    transfer: &[f64],
    i: usize,
    (tri, u, v): (u32, f32, f32),
    m: usize,
) -> Option<Probe> {
    let PassContext {
        bake,
        tracer,
        ev,
        gather: g,
    } = *cx;
    let s = &bake.settings;
    let reps = s.replicates;
    let channels = bake.plan.channels;
    let nc = ev.len();
    let len = channels * nc;
    let ntri = bake.mesh.indices().len();
    let cp = &bake.points.corner_points;
    let site = bake.surface_point(tri as usize, crate::bake::gather::bary::bary(u, v))?;
    let (corners, w) = g.locate(cp, tri, u, v);
    let mut interp = vec![0.0; len];
    let mut tmp = vec![0.0; nc];
    for c in 0..channels {
        interpolate_transfer(transfer, channels, &corners, w, c, &mut tmp);
        interp[c * nc..(c + 1) * nc].copy_from_slice(&tmp);
    }
    // The final gather: the bake's own diffuse sampler from the probe, then the
    // solved transfer interpolated at each replicate's hits.
    let mut sampler = DirectSampler::new(tracer, ev, site.origin, site.normal, true, ntri, reps);
    let mut x = vec![0.0; reps * len];
    let mut escaped = vec![0.0; nc];
    let round: Vec<[u32; 2]> = (0..reps)
        .map(|r| sampling::scramble_seeds(s.seed, i as u32, r as u32, sampling::Stream::ErrorProbe))
        .collect();
    // All replicates in one batch (the tracer's packets fill up).
    sampler.trace_round(s.strategy, &round, 0..m);
    for (r, &seeds) in round.iter().enumerate() {
        escaped.fill(0.0);
        sampler.add_samples(s.strategy, seeds, r, 0..m, &mut escaped);
        let xr = &mut x[r * len..(r + 1) * len];
        for c in 0..channels {
            xr[c * nc..(c + 1) * nc].copy_from_slice(&escaped);
        }
        for &(tri, u, v) in &sampler.hits[r] {
            let (q, wq) = g.locate(cp, tri, u, v);
            for c in 0..channels {
                interpolate_transfer(transfer, channels, &q, wq, c, &mut tmp);
                for (xi, ti) in xr[c * nc..(c + 1) * nc].iter_mut().zip(&tmp) {
                    *xi += ti;
                }
            }
        }
        for c in 0..channels {
            let a = site.albedo[c] / m as f64;
            for xi in &mut xr[c * nc..(c + 1) * nc] {
                *xi *= a;
            }
        }
    }
    let (mean, se) = replicate_mean(&x, reps, len, 1);
    let delta: Vec<f64> = interp.iter().zip(&mean).map(|(a, b)| a - b).collect();
    let var: Vec<f64> = se.iter().map(|e| e * e).collect();
    Some(Probe {
        corners,
        weights: w,
        delta,
        var,
    })
}

/// Per solve point of `np` (rows `len` long): the weighted mean of the `δ` of the probes that
/// interpolate it, shrunk by its variance (positive-part James-Stein).
fn shrunk_probe_bias(measured: &[Option<Probe>], np: usize, len: usize) -> Vec<f64> {
    let mut sum = vec![0.0; np * len];
    let mut sum_var = vec![0.0; np * len];
    let mut wsum = vec![0.0; np];
    for pr in measured.iter().flatten() {
        for (q, wq) in pr.corners.iter().zip(&pr.weights) {
            let q = *q as usize;
            wsum[q] += wq;
            for j in 0..len {
                sum[q * len + j] += wq * pr.delta[j];
                sum_var[q * len + j] += wq * wq * pr.var[j];
            }
        }
    }
    let mut bias_at = vec![0.0; np * len];
    for q in 0..np {
        if wsum[q] <= 0.0 {
            continue;
        }
        for j in 0..len {
            let b = sum[q * len + j] / wsum[q];
            let v = sum_var[q * len + j] / (wsum[q] * wsum[q]);
            let shrink = if b * b > 0.0 {
                (1.0 - v / (b * b)).max(0.0)
            } else {
                0.0
            };
            bias_at[q * len + j] = b * shrink;
        }
    }
    bias_at
}

/// The bias of each point's gather: for a bake point, its occluded fraction times the mean
/// bias at its own pilot hits (a sample of where its bounces land; the cell's, else the
/// triangle's); for a hidden point, ρ_p Σ_q H_pq b_q (`bias_at` the probes' `b_q`).
fn point_bias(
    cx: &PassContext,
    refinement: &Refinement,
    h: &BounceHits,
    gather_bias: &GatherBias,
    bias_at: &[f64],
) -> Vec<f64> {
    let bake = cx.bake;
    let g = cx.gather;
    let channels = bake.plan.channels;
    let nc = cx.ev.len();
    let len = channels * nc;
    let np = h.rows();
    let real = bake.points.len();
    let pilot = |p: usize| {
        let o = &refinement.pilot_offsets;
        if p + 1 < o.len() {
            &refinement.pilot_hits[o[p] as usize..o[p + 1] as usize]
        } else {
            &refinement.pilot_hits[..0]
        }
    };
    let mut out = vec![0.0; np * len];
    out.par_chunks_mut(len.max(1))
        .enumerate()
        .for_each(|(p, o)| {
            let hits = pilot(p);
            if p < real && !hits.is_empty() {
                let scale = h.row_sum(p) / hits.len() as f64;
                for &(tri, u, v) in hits {
                    if let Some(b) = gather_bias.at(tri, u, v) {
                        for (oj, bj) in o.iter_mut().zip(b) {
                            *oj += scale * bj;
                        }
                    }
                }
            } else {
                h.gather(p, bias_at, len, o);
            }
            let a = if p < real {
                bake.points.albedo[p]
            } else {
                g.hidden[p - real].albedo
            };
            for c in 0..channels {
                for oj in &mut o[c * nc..(c + 1) * nc] {
                    *oj *= a[c];
                }
            }
        });
    out
}

/// The gather's bias `δ` where bounce rays land, from the error probes: per cell of a virtual
/// 8 x 8 subdivision of each triangle, else per triangle (shrunk means, see the module docs).
/// A final gather from any surface point (a texel, [`crate::bake::pass::surface`]) looks its hits up here.
#[derive(Debug, Clone, Default)]
pub(crate) struct GatherBias {
    bins: HashMap<(u32, u32), Vec<f64>>,
    whole: HashMap<u32, Vec<f64>>,
}

impl GatherBias {
    /// Bins: a virtual 8 x 8 subdivision of every triangle (64 cells in (u, v)), and the
    /// triangle as a whole, each with the mean δ of its probes (at `probes`, `measured` there),
    /// shrunk by that mean's variance.
    fn of(probes: &[(u32, f32, f32)], measured: &[Option<Probe>], len: usize) -> Self {
        let mut bins: HashMap<(u32, u32), Bin> = HashMap::new();
        let mut whole: HashMap<u32, Bin> = HashMap::new();
        for (&(tri, u, v), m) in probes.iter().zip(measured) {
            if let Some(pr) = m {
                bins.entry(cell(tri, u, v))
                    .or_insert_with(|| Bin::new(len))
                    .add(&pr.delta, &pr.var);
                whole
                    .entry(tri)
                    .or_insert_with(|| Bin::new(len))
                    .add(&pr.delta, &pr.var);
            }
        }
        GatherBias {
            bins: bins
                .into_iter()
                .map(|(k, b)| (k, b.shrunk_mean()))
                .collect(),
            whole: whole
                .into_iter()
                .map(|(k, b)| (k, b.shrunk_mean()))
                .collect(),
        }
    }

    /// `δ` at the hit `(tri, u, v)`, `[channel][coefficient]`, if a probe measured near it.
    pub(crate) fn at(&self, tri: u32, u: f32, v: f32) -> Option<&[f64]> {
        self.bins
            .get(&cell(tri, u, v))
            .or_else(|| self.whole.get(&tri))
            .map(Vec::as_slice)
    }
}

/// The cell of `(u, v)` in the virtual 8 x 8 subdivision of triangle `tri`.
fn cell(tri: u32, u: f32, v: f32) -> (u32, u32) {
    let (x, y) = (u.clamp(0.0, 1.0) * 8.0, v.clamp(0.0, 1.0) * 8.0);
    let (i, j) = ((x as u32).min(7), (y as u32).min(7));
    let upper = (x - i as f32) + (y - j as f32) > 1.0;
    (tri, i * 16 + j * 2 + upper as u32)
}

/// Probes' differences summed in one bin.
struct Bin {
    sum: Vec<f64>,
    var: Vec<f64>,
    n: usize,
}

impl Bin {
    fn new(len: usize) -> Self {
        Bin {
            sum: vec![0.0; len],
            var: vec![0.0; len],
            n: 0,
        }
    }

    fn add(&mut self, delta: &[f64], var: &[f64]) {
        for ((s, v), (d, dv)) in self
            .sum
            .iter_mut()
            .zip(&mut self.var)
            .zip(delta.iter().zip(var))
        {
            *s += d;
            *v += dv;
        }
        self.n += 1;
    }

    /// The mean, shrunk towards 0 by its own variance (positive-part James-Stein).
    fn shrunk_mean(self) -> Vec<f64> {
        let n = self.n as f64;
        self.sum
            .iter()
            .zip(&self.var)
            .map(|(s, v)| {
                let b = s / n;
                let var = v / (n * n);
                if b * b > 0.0 {
                    b * (1.0 - var / (b * b)).max(0.0)
                } else {
                    0.0
                }
            })
            .collect()
    }
}
