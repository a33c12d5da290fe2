//! Transfer at arbitrary surface points (texels of a texture bake, [`crate::texture`]): a
//! one-bounce *final gather* from each point over the solved transfer of the bake points.
//!
//! # Method
//! A surface point `x` on triangle `t` at barycentrics `b` gets its position, shading normal
//! (the corners' normals interpolated) and albedo (the corners' interpolated, or its own, e.g.
//! sampled from a texture) as the bake's error probes do, and its transfer is estimated as
//! `T(x) = ρ(x) (D(x) + H(x) T)`: the bake's own cosine-weighted sampler for the unit-albedo
//! direct part `D`, and at every occluded sample the solved transfer `T` interpolated on the
//! gather mesh where the ray lands (the same interpolation the solve uses, so the hidden gather
//! points refine coarse receivers for texels too). Sloan et al. (2002) compute texture-space
//! PRT the same way, the vertex solve serving as the radiosity basis and each texel gathering
//! from it (cf. the final gather of photon mapping, Jensen 1996).
//!
//! Shadowed transfer is the same estimator without the gathered term; unshadowed transfer is
//! the closed form ([`crate::bake::analytic::transfer::unshadowed`]), traced nowhere. Glossy matrices, when the
//! bake has them, are the bake points' estimator (`pass/glossy.rs`) from the surface point.
//!
//! # Error
//! - *Noise*: the `R` replicates of each point (their own scrambles, seeded by point index on
//!   their own sample stream) include both the direct and the gathered noise, as a bake point's
//!   replicates do ([`crate::bake::estimate::discretisation`]).
//! - *Discretisation*: the gather's bias `δ` measured at the error probes is looked up at every
//!   hit of the point's own rays: `ρ(x) Σ_hits δ(hit) / m` (the bias of the interpolated `T` the
//!   gather reads; its second-order part, `T`'s own bias, is smaller by `ρ H`).
//!
//! # Determinism
//! Points are independent (seeded by index) and collected in order: bit-identical for any
//! thread count.

use crate::bake::estimate::discretisation::GatherBias;
use crate::bake::estimate::parts::{ErrorParts, ErrorStats};
use crate::bake::estimate::pooling::{self, NoisePool};
use crate::bake::gather::mesh::HiddenPoint;
use crate::bake::pass::direct::DirectSampler;
use crate::bake::pass::glossy::{GlossyLight, GlossyPass, GlossySite, PointGlossy};
use crate::bake::pass::PassContext;
use crate::bake::sampling::replicates::replicate_mean;
use crate::bake::settings::{SampleCount, TransferKind};
use crate::bake::{analytic::transfer, sampling};
use crate::transfer::{Layout, Transfer};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Surface points estimated per parallel block (their `f64` estimates are alive at once).
pub const SURFACE_BLOCK: usize = 1 << 14;

/// A point on the mesh where transfer is wanted: triangle `triangle` of the bake mesh at
/// barycentrics `bary` (of its corners 0, 1, 2; non-negative, summing to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    pub triangle: u32,
    pub bary: [f64; 3],
    /// Its own albedo (a texture's texel), else the corners' albedo interpolated.
    pub albedo: Option<[f64; 3]>,
}

/// The transfer of every [`SurfacePoint`] of a bake, in their order.
#[derive(Debug, Clone, Default)]
pub struct SurfaceTransfer {
    /// Diffuse transfer with the bake points' channels (f32: a texture holds many points, and
    /// is written as 32-bit floats).
    pub transfer: Transfer<f32>,
    /// 1-sigma noise, same layout.
    pub noise: Transfer<f32>,
    /// Signed discretisation bias, same layout.
    pub bias: Transfer<f32>,
    /// Bound on every coefficient's error from the interreflection solve, as the bake points'
    /// ([`crate::bake::BakeOutput::solve_error`]): a final gather adds at most that much.
    pub solve_error: f64,
    /// Glossy matrices when the bake has them (f32), as the bake points'
    /// ([`crate::bake::BakeOutput::glossy`]): traced from the point with its own samples, gathering
    /// the solved transfer at hits when interreflected.
    pub glossy: Option<Transfer<f32>>,
    /// 1-sigma noise of every glossy entry, same layout as `glossy` (pooled as the diffuse
    /// noise is, `estimate/pooling.rs`).
    pub glossy_noise: Option<Transfer<f32>>,
    /// Matrices per point (1, or the transfer's channels when interreflected).
    pub glossy_channels: usize,
    /// Points whose triangle has no area (their transfer is zero).
    pub degenerate: usize,
    pub summary: SurfaceSummary,
}

/// What the surface gather did (in [`crate::bake::BakeReport::surface`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SurfaceSummary {
    pub points: usize,
    pub rays: u64,
    pub seconds: f64,
    /// The surface points' transfer error and its parts (as the bake points' in the report):
    /// norms over the coefficients, largest channel, over the points with transfer.
    pub errors: ErrorParts,
    /// Frobenius norm of the glossy matrices' noise (largest channel), over the points with
    /// transfer; absent without glossy.
    #[serde(default)]
    pub glossy_noise: Option<ErrorStats>,
}

impl SurfaceTransfer {
    /// 1 (grey) or 3 (RGB), as the bake points'.
    pub fn channels(&self) -> usize {
        self.transfer.channels()
    }

    /// `n²`.
    pub fn coefficients(&self) -> usize {
        self.transfer.coefficients()
    }

    /// Transfer of point `p`, channel `c` (grey transfer: the one vector for every `c`).
    pub fn transfer_of(&self, p: usize, c: usize) -> &[f32] {
        self.transfer.of_rgb(p, c)
    }

    /// Total error of point `p`'s transfer, as [`crate::bake::BakeOutput::transfer_error`]: the L2
    /// norm over the coefficients of `sqrt(noise² + bias² + solve_error²)`, largest channel.
    pub fn transfer_error(&self, p: usize) -> f64 {
        let norm = self.worst_channel_norm(p, &[&self.noise, &self.bias]);
        crate::bake::estimate::parts::with_solve_error(norm, self.coefficients(), self.solve_error)
    }

    /// The L2 norm over the coefficients of `parts` (in quadrature) at point `p`, largest channel.
    fn worst_channel_norm(&self, p: usize, parts: &[&[f32]]) -> f64 {
        crate::bake::estimate::parts::worst_channel_norm(
            parts,
            self.channels(),
            self.coefficients(),
            p,
        )
    }

    /// Frobenius norm of the noise of point `p`'s glossy matrix of the largest channel (0
    /// without glossy).
    pub fn glossy_error(&self, p: usize) -> f64 {
        self.glossy_noise.as_ref().map_or(0.0, |g| {
            let n2 = g.coefficients() * g.coefficients();
            crate::bake::estimate::parts::worst_channel_norm(&[&g[..]], g.channels(), n2, p)
        })
    }

    /// True where the point's transfer is not zero (degenerate or black points estimate
    /// nothing).
    fn estimated(&self, p: usize) -> bool {
        self.transfer.point(p).iter().any(|&x| x != 0.0)
    }

    /// Error statistics over the points whose transfer is not zero.
    fn error_parts(&self) -> ErrorParts {
        let pts = || (0..self.transfer.points()).filter(|&p| self.estimated(p));
        let stats =
            |parts: &[&[f32]]| ErrorStats::of(pts().map(|p| self.worst_channel_norm(p, parts)));
        ErrorParts {
            direct_noise: ErrorStats::default(),
            noise: stats(&[&self.noise]),
            discretisation: stats(&[&self.bias]),
            solve: self.solve_error,
            total: ErrorStats::of(pts().map(|p| self.transfer_error(p))),
        }
    }
}

/// One point's estimate, `[channel][coefficient]` each.
struct PointEstimate {
    transfer: Vec<f64>,
    noise: Vec<f64>,
    bias: Vec<f64>,
    /// `[channel][row][column]`, empty without glossy.
    glossy: Vec<f64>,
    /// Standard error of every glossy entry, same layout.
    glossy_noise: Vec<f64>,
    rays: u64,
    degenerate: bool,
    /// Samples taken and those that left the scene (`estimate/pooling.rs`).
    samples: u64,
    escaped: u64,
}

/// The final gather at surface points: the context, the solved transfer of all solve points
/// (bake points, then hidden points of the gather mesh) and what the gather needs with it.
pub(crate) struct SurfacePass<'a> {
    cx: PassContext<'a>,
    transfer: &'a [f64],
    /// The gather's bias (empty without interreflection).
    gather_bias: &'a GatherBias,
    interreflects: bool,
    solve_error: f64,
    /// The variance of the noise the bake points gather from each other,
    /// `[solve point][channel][coefficient]` (empty without interreflection).
    gathered_noise: &'a [f64],
}

impl<'a> SurfacePass<'a> {
    pub(crate) fn new(
        cx: PassContext<'a>,
        transfer: &'a [f64],
        gather_bias: &'a GatherBias,
        interreflects: bool,
        solve_error: f64,
    ) -> Self {
        SurfacePass {
            cx,
            transfer,
            gather_bias,
            interreflects,
            solve_error,
            gathered_noise: &[],
        }
    }

    /// The variance of the noise the bake points gather (`estimate/propagated.rs`): a surface
    /// point gathers it too, interpolated from its triangle's corners and rescaled to its own
    /// albedo (the variance holds the gathering point's albedo squared).
    pub(crate) fn with_gathered_noise(mut self, gathered: &'a [f64]) -> Self {
        self.gathered_noise = gathered;
        self
    }

    /// Adds to `noise` (`[channel][coefficient]` variances, with albedo) the gathered noise at
    /// `sp` for albedo `albedo` (called only with gathered noise).
    fn add_gathered_noise(&self, sp: &SurfacePoint, albedo: [f64; 3], noise: &mut [f64]) {
        let bake = self.cx.bake;
        let nc = self.cx.ev.len();
        let len = bake.plan.channels * nc;
        let corners = bake.points.corner_points[sp.triangle as usize];
        for (c, chunk) in noise.chunks_exact_mut(nc).enumerate() {
            for (k, &q) in corners.iter().enumerate() {
                let rho = bake.points.albedo[q as usize][c];
                if rho <= 0.0 || sp.bary[k] == 0.0 {
                    continue;
                }
                let w = sp.bary[k] * (albedo[c] / rho).powi(2);
                let g = &self.gathered_noise[q as usize * len + c * nc..][..nc];
                for (n, gi) in chunk.iter_mut().zip(g) {
                    // Accumulated as variance; made a deviation again below.
                    *n += w * gi;
                }
            }
        }
    }

    /// The final gather at every surface point of `points` (see the module docs).
    pub(crate) fn run(&self, points: &[SurfacePoint]) -> SurfaceTransfer {
        let t0 = std::time::Instant::now();
        let bake = self.cx.bake;
        let channels = bake.plan.channels;
        let light = if self.interreflects {
            GlossyLight::Interreflected {
                transfer: self.transfer,
                channels,
            }
        } else {
            GlossyLight::Shadowed
        };
        let glossy = GlossyPass { cx: self.cx, light };
        let (bands, n) = (bake.settings.bands, points.len());
        let vectors = Layout::vectors(bands, channels);
        let mut out = SurfaceTransfer {
            transfer: Transfer::with_capacity(vectors, n),
            noise: Transfer::with_capacity(vectors, n),
            bias: Transfer::with_capacity(vectors, n),
            solve_error: self.solve_error,
            glossy: bake.settings.glossy.then(|| {
                Transfer::with_capacity(Layout::matrices(bands, glossy.light.channels()), n)
            }),
            glossy_channels: glossy.light.channels(),
            ..Default::default()
        };
        out.glossy_noise = out
            .glossy
            .as_ref()
            .map(|g| Transfer::with_capacity(g.layout(), n));
        let (mut rare, mut escapes) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let reps = bake.settings.replicates;
        // In blocks, so that the f64 estimates of only one block are alive at a time next to
        // the f32 output (a texture holds millions of points).
        for (b, block) in points.chunks(SURFACE_BLOCK).enumerate() {
            let est: Vec<PointEstimate> = block
                .par_iter()
                .enumerate()
                .map(|(j, sp)| {
                    let i = b * SURFACE_BLOCK + j;
                    let mut e = self.point_transfer(i, sp);
                    if bake.settings.glossy {
                        let g = self.point_glossy(&glossy, i, sp);
                        (e.glossy, e.glossy_noise) = (g.matrices, g.std_error);
                        e.rays += g.rays;
                    }
                    e
                })
                .collect();
            for e in est {
                let escape = e.escaped as f64 / e.samples.max(1) as f64;
                rare.push(pooling::rare(e.escaped, e.samples, reps));
                escapes.push(escape as f32);
                if let Some(gl) = out.glossy.as_mut() {
                    gl.push_point(e.glossy.iter().map(|&x| x as f32));
                }
                if let Some(gl) = out.glossy_noise.as_mut() {
                    gl.push_point(e.glossy_noise.iter().map(|&x| x as f32));
                }
                out.transfer
                    .push_point(e.transfer.iter().map(|&x| x as f32));
                out.noise.push_point(e.noise.iter().map(|&x| x as f32));
                out.bias.push_point(e.bias.iter().map(|&x| x as f32));
                out.summary.rays += e.rays;
                out.degenerate += usize::from(e.degenerate);
            }
        }
        self.pool_noise(points, (rare, escapes), &mut out);
        out.summary.points = points.len();
        out.summary.errors = out.error_parts();
        out.summary.glossy_noise = out.glossy_noise.as_ref().map(|_| {
            let pts = (0..out.transfer.points()).filter(|&p| out.estimated(p));
            ErrorStats::of(pts.map(|p| out.glossy_error(p)))
        });
        out.summary.seconds = t0.elapsed().as_secs_f64();
        out
    }

    /// Pools the noise of the points that estimated something over their neighbours, as the
    /// bake points' is (`estimate/pooling.rs`).
    fn pool_noise(
        &self,
        points: &[SurfacePoint],
        (rare, escapes): (Vec<bool>, Vec<f32>),
        out: &mut SurfaceTransfer,
    ) {
        let bake = self.cx.bake;
        let sites = points
            .par_iter()
            .enumerate()
            .map(|(p, sp)| {
                let h = bake.surface_point(sp.triangle as usize, sp.bary)?;
                out.estimated(p)
                    .then(|| (h.origin, h.normal.as_vec3(), escapes[p]))
            })
            .collect();
        let pool = NoisePool::new(sites, rare, bake.mesh.area());
        let len = out.noise.layout().stride();
        pool.apply(out.noise.values_mut(), len);
        if let Some(g) = out.glossy_noise.as_mut() {
            let len = g.layout().stride();
            pool.apply(g.values_mut(), len);
        }
    }

    /// Zero transfer, noise and bias for one point.
    fn zero(&self, degenerate: bool) -> PointEstimate {
        let len = self.cx.bake.plan.channels * self.cx.ev.len();
        PointEstimate {
            transfer: vec![0.0; len],
            noise: vec![0.0; len],
            bias: vec![0.0; len],
            glossy: Vec::new(),
            glossy_noise: Vec::new(),
            rays: 0,
            degenerate,
            samples: 0,
            escaped: 0,
        }
    }

    /// The transfer, noise and bias at surface point `sp` (number `index`).
    fn point_transfer(&self, index: usize, sp: &SurfacePoint) -> PointEstimate {
        let bake = self.cx.bake;
        let nc = self.cx.ev.len();
        let channels = bake.plan.channels;
        let Some(mut site) = bake.surface_point(sp.triangle as usize, sp.bary) else {
            return self.zero(true);
        };
        if let Some(a) = sp.albedo {
            site.albedo = a;
        }
        let albedo = site.albedo;
        if albedo.iter().all(|&a| a == 0.0) {
            return self.zero(false);
        }
        let scale = |v: &mut [f64]| {
            for c in 0..channels {
                for x in &mut v[c * nc..(c + 1) * nc] {
                    *x *= albedo[c];
                }
            }
        };
        if bake.settings.kind == TransferKind::Unshadowed {
            let mut u = vec![0.0; nc];
            transfer::unshadowed(self.cx.ev, site.normal, &mut u);
            let mut t: Vec<f64> = (0..channels).flat_map(|_| u.iter().copied()).collect();
            scale(&mut t);
            return PointEstimate {
                transfer: t,
                ..self.zero(false)
            };
        }
        let gathered = self.gather_point(index, &site);
        let (mut t, mut noise) =
            replicate_mean(&gathered.acc, gathered.reps, gathered.len, gathered.m);
        let mut bias = gathered.bias;
        let inv = 1.0 / (gathered.m * gathered.reps) as f64;
        for b in &mut bias {
            *b *= inv;
        }
        scale(&mut t);
        scale(&mut noise);
        scale(&mut bias);
        if !self.gathered_noise.is_empty() {
            noise.iter_mut().for_each(|n| *n *= *n);
            self.add_gathered_noise(sp, albedo, &mut noise);
            noise.iter_mut().for_each(|n| *n = n.sqrt());
        }
        PointEstimate {
            transfer: t,
            noise,
            bias,
            glossy: Vec::new(),
            glossy_noise: Vec::new(),
            rays: (gathered.m * gathered.reps) as u64,
            degenerate: false,
            samples: (gathered.m * gathered.reps) as u64,
            escaped: gathered.escaped,
        }
    }

    /// The sampling loop of one surface point (at `site`, with its albedo): per replicate, the sums over its samples of the
    /// escaped `y(ω)` (every channel) and the gathered transfer, and the summed gathered bias,
    /// with as many samples as the bake points' rule asks for.
    fn gather_point(&self, index: usize, site: &HiddenPoint) -> Gathered {
        let PassContext {
            bake,
            tracer,
            ev,
            gather: g,
        } = self.cx;
        let nc = ev.len();
        let channels = bake.plan.channels;
        let len = channels * nc;
        let s = &bake.settings;
        let reps = s.replicates;
        let (mut m, target, max_total) = match s.samples {
            SampleCount::Fixed(k) => (k.div_ceil(reps), None, 0),
            SampleCount::Adaptive { target, min, max } => {
                (min.div_ceil(reps).next_power_of_two(), Some(target), max)
            }
        };
        let amax = site.albedo.iter().copied().fold(0.0, f64::max);
        let ntri = bake.mesh.indices().len();
        let cp = &bake.points.corner_points;
        let mut sampler = DirectSampler::new(
            tracer,
            ev,
            site.origin,
            site.normal,
            self.interreflects,
            ntri,
            reps,
        );
        // Per replicate: sums over its samples of the escaped y(ω) (every channel), the
        // gathered transfer and the gathered bias.
        let mut acc = vec![0.0; reps * len];
        let mut bias = vec![0.0; len];
        let mut escaped = vec![0.0; nc];
        let mut tmp = vec![0.0; nc];
        let mut start = 0usize;
        let round: Vec<[u32; 2]> = (0..reps)
            .map(|r| {
                sampling::scramble_seeds(s.seed, index as u32, r as u32, sampling::Stream::Surface)
            })
            .collect();
        loop {
            // All replicates' new samples in one batch (the tracer's packets fill up).
            sampler.trace_round(s.strategy, &round, start..m);
            for (r, &seeds) in round.iter().enumerate() {
                escaped.fill(0.0);
                let seen = sampler.hits[r].len();
                sampler.add_samples(s.strategy, seeds, r, start..m, &mut escaped);
                let xr = &mut acc[r * len..(r + 1) * len];
                for c in 0..channels {
                    for (x, e) in xr[c * nc..(c + 1) * nc].iter_mut().zip(&escaped) {
                        *x += e;
                    }
                }
                for &(tri, u, v) in &sampler.hits[r][seen..] {
                    let (q, wq) = g.locate(cp, tri, u, v);
                    for c in 0..channels {
                        crate::bake::gather::hit::interpolate_transfer(
                            self.transfer,
                            channels,
                            &q,
                            wq,
                            c,
                            &mut tmp,
                        );
                        for (x, t) in xr[c * nc..(c + 1) * nc].iter_mut().zip(&tmp) {
                            *x += t;
                        }
                    }
                    if let Some(d) = self.gather_bias.at(tri, u, v) {
                        for (b, d) in bias.iter_mut().zip(d) {
                            *b += d;
                        }
                    }
                }
            }
            let done = match target {
                None => true,
                Some(tg) => {
                    // The same rule as a bake point's (direct.rs): the error norm of the
                    // largest channel, scaled by the largest albedo.
                    let (_, se) = replicate_mean(&acc, reps, len, m);
                    let norm = amax
                        * (0..channels)
                            .map(|c| se[c * nc..(c + 1) * nc].iter().map(|x| x * x).sum::<f64>())
                            .fold(0.0, f64::max)
                            .sqrt();
                    norm <= tg || 2 * m * reps > max_total
                }
            };
            if done {
                break;
            }
            start = m;
            m *= 2;
        }
        Gathered {
            escaped: sampler.escaped,
            acc,
            bias,
            m,
            reps,
            len,
        }
    }

    /// The glossy matrices at surface point `sp` (number `index`), their noise and rays: the
    /// bake points' estimator (`pass/glossy.rs`) from the point's own origin and shading normal,
    /// with the bake's most samples. Zero at a point on a triangle without area.
    fn point_glossy(&self, glossy: &GlossyPass, index: usize, sp: &SurfacePoint) -> PointGlossy {
        let bake = self.cx.bake;
        let len = glossy.light.channels() * self.cx.ev.len() * self.cx.ev.len();
        let Some(site) = bake.surface_point(sp.triangle as usize, sp.bary) else {
            return PointGlossy {
                matrices: vec![0.0; len],
                std_error: vec![0.0; len],
                ..Default::default()
            };
        };
        glossy.at(
            GlossySite {
                origin: site.origin,
                normal: Some(site.normal),
                traced: bake.settings.kind != TransferKind::Unshadowed,
                index: index as u32,
                stream: sampling::Stream::SurfaceGlossy,
            },
            0,
        )
    }
}

/// What a surface point's sampling loop summed: per replicate (`reps` blocks of `len`) the
/// samples' sums, the gathered bias summed over all samples, and `m` samples per replicate.
struct Gathered {
    acc: Vec<f64>,
    /// Samples that left the scene.
    escaped: u64,
    bias: Vec<f64>,
    m: usize,
    reps: usize,
    len: usize,
}
