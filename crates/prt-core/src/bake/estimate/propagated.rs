//! The noise the interreflection solve carries from point to point: the part of a point's error
//! that comes from the noise of the transfer it gathers.
//!
//! # Why
//! The solved transfer is `T = (I - K)^{-1} ρ D` with `K = ρ H`. Each point's own replicate
//! estimate ([`crate::bake::estimate::discretisation::ReplicateNoise`]) has the noise `ε_p` of its
//! own samples given the others' transfer; the noise of `T` itself is `δT = (I - K)^{-1} ε`, so
//! a point's error also holds `g_p = (M ε)_p` with `M = K (I - K)^{-1} = Σ_{k≥1} K^k`, the noise
//! of what it gathers. The gather averages the noise of many points, which is small unless `K`
//! is close to 1 on a large part of the scene: inside a closed cavity of albedo 0.995 with a
//! 0.4% opening, `1/(1 - ρ(1-f)) ≈ 117` amplifies the mean noise of all walls into an error
//! common to every point, as large as a point's own.
//!
//! # What
//! `Var g_p = Σ_q M_pq² σ_q²` for independent `ε_q` of variance `σ_q²`. Its unbiased stochastic
//! estimate (Hutchinson's, on the squared rows): with independent random signs `s_q`,
//! `z = s ∘ σ` and `x = (I - K)^{-1} z`, `E[(x - z)_p²] = Σ_q M_pq² σ_q²`. The bake draws
//! [`PROBES`] such `z` per channel and solves them together, as a block of right-hand sides of
//! the bake's own solve; the mean of `(x - z)_p²` is the estimate (`χ²` with `PROBES` degrees of
//! freedom where one mode dominates, as in the cavity; smoother where many do).
//!
//! The probes carry each point's total variance over the coefficients, `σ_q² = Σ_i σ_qi²`; the
//! result is shared among the coefficients as the points' variance is on average
//! (`Σ_q σ_qi² / Σ_q σ_q²`), which is exact when the variance's shape over the coefficients does
//! not change from point to point, and costs a solve of `PROBES` columns per channel rather than
//! one per coefficient.

use crate::bake::bounce::hits::{BounceHits, MortonHits};
use crate::bake::progress::Progress;
use crate::bake::solve::{self, SolveSettings};
use rayon::prelude::*;

/// Random right-hand sides per channel.
pub const PROBES: usize = 16;

/// What the estimate needs of the bake.
pub(crate) struct Propagation<'a> {
    pub hits: &'a BounceHits<'a>,
    /// Each solve point's position (for the solve's Morton order).
    pub position: &'a (dyn Fn(usize) -> glam::Vec3 + Sync),
    pub albedo: &'a (dyn Fn(usize) -> [f64; 3] + Sync),
    pub channels: usize,
    pub nc: usize,
    /// Points whose variance sets the coefficients' shares (the traced bake points).
    pub traced: &'a (dyn Fn(usize) -> bool + Sync),
    pub solver: SolveSettings,
    pub fixed_bounces: Option<usize>,
    pub seed: u64,
    /// The bake's progress: every iteration of the probes' solves reports to it (phase
    /// `"solve"`), where the bake can be cancelled.
    pub progress: &'a (dyn Fn(Progress) + Sync),
}

impl Propagation<'_> {
    /// The variance of the gathered noise `Var g_p` per solve point, channel and coefficient
    /// (`[point][channel][coefficient]`), from the points' own 1-sigma `noise` in that layout.
    pub(crate) fn variance(&self, noise: &[f64]) -> Vec<f64> {
        let (channels, nc) = (self.channels, self.nc);
        let len = channels * nc;
        let np = self.hits.results.len();
        let mut out = vec![0.0; np * len];
        // A variance estimate with `PROBES` degrees of freedom is uncertain by ~35%: a solve to
        // 1e-3 of the right-hand side adds nothing to that.
        let settings = SolveSettings {
            tolerance: self.solver.tolerance.max(1e-3),
            ..self.solver
        };
        let mut ranked = MortonHits::new(self.hits, self.position);
        ranked.locate_all(self.solver.located_memory);
        for c in 0..channels {
            let total: Vec<f64> = (0..np)
                .map(|p| {
                    noise[p * len + c * nc..p * len + (c + 1) * nc]
                        .iter()
                        .map(|x| x * x)
                        .sum()
                })
                .collect();
            let share = self.shares(noise, c);
            let albedo_c: Vec<f64> = (0..np).map(|p| (self.albedo)(p)[c]).collect();
            let scale = ranked.gather_rows(1, |p| &albedo_c[p..p + 1]);
            let z: Vec<f64> = (0..np * PROBES)
                .map(|k| {
                    let (p, j) = (k / PROBES, k % PROBES);
                    sign(self.seed, p, j, c) * total[p].sqrt()
                })
                .collect();
            let zr = ranked.gather_rows(PROBES, |p| &z[p * PROBES..(p + 1) * PROBES]);
            let fixed = self.fixed_bounces;
            let (x, _) = solve::solve_with_progress(
                &ranked,
                &scale,
                &zr,
                PROBES,
                &settings,
                fixed,
                self.progress,
            );
            out.par_chunks_mut(len).enumerate().for_each(|(p, o)| {
                let (xp, zp) = (
                    ranked.point_row(&x, PROBES, p),
                    &z[p * PROBES..(p + 1) * PROBES],
                );
                let v =
                    xp.iter().zip(zp).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / PROBES as f64;
                for (oi, s) in o[c * nc..(c + 1) * nc].iter_mut().zip(&share) {
                    *oi = v * s;
                }
            });
        }
        out
    }

    /// Each coefficient's share of channel `c`'s variance over the traced points.
    fn shares(&self, noise: &[f64], c: usize) -> Vec<f64> {
        let (len, nc) = (self.channels * self.nc, self.nc);
        let mut s = vec![0.0; nc];
        for p in (0..self.hits.results.len()).filter(|&p| (self.traced)(p)) {
            for (si, x) in s
                .iter_mut()
                .zip(&noise[p * len + c * nc..p * len + (c + 1) * nc])
            {
                *si += x * x;
            }
        }
        let sum: f64 = s.iter().sum();
        if sum > 0.0 {
            s.iter_mut().for_each(|x| *x /= sum);
        }
        s
    }
}

/// A random sign from `(seed, point, probe, channel)` (SplitMix64's finaliser).
fn sign(seed: u64, p: usize, j: usize, c: usize) -> f64 {
    let mut z = seed
        ^ (p as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ ((j * 4 + c) as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    if z & 1 == 0 {
        1.0
    } else {
        -1.0
    }
}
