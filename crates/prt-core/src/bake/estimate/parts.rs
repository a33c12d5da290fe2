//! The error of the diffuse transfer by part (noise, discretisation, solve) and their total: the
//! per-point arithmetic behind `primvars:prt:transferError` and the report's aggregates.

use serde::{Deserialize, Serialize};

/// Aggregate of a per-point error figure.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Root mean square over the points that were estimated (traced).
    pub rms: f64,
    pub max: f64,
    /// Points aggregated.
    pub points: usize,
}

impl ErrorStats {
    pub(crate) fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut s2, mut mx, mut n) = (0.0, 0.0f64, 0);
        for v in values {
            s2 += v * v;
            mx = mx.max(v);
            n += 1;
        }
        ErrorStats {
            rms: if n > 0 { (s2 / n as f64).sqrt() } else { 0.0 },
            max: mx,
            points: n,
        }
    }
}

/// The error of the diffuse transfer per traced point, by part: each the L2 norm over the
/// coefficients of the point's largest channel, aggregated over the traced points.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorParts {
    /// Noise of the direct transfer (the standard error of phase 1, [`BakeReport::stderr`](crate::bake::BakeReport::stderr)).
    pub direct_noise: ErrorStats,
    /// Noise of the final transfer: the direct part and the bounce gather (1 sigma).
    pub noise: ErrorStats,
    /// Bias of the bounce gather from interpolating the transfer at hits (estimated a
    /// posteriori, signed per coefficient; its norm here).
    pub discretisation: ErrorStats,
    /// Bound on every coefficient's error from stopping the interreflection solve (its
    /// rigorous max-norm bound `β ‖r‖_∞`, the same for every point; 0 without a solve and for
    /// fixed bounce counts, which compute the bounces asked for).
    #[serde(default)]
    pub solve: f64,
    /// `sqrt(noise² + discretisation² + solve²)` per coefficient: `primvars:prt:transferError`.
    pub total: ErrorStats,
}

/// The per-point error arrays of a bake: `noise` and `bias` `[point][channel][coefficient]`,
/// `stderr` `[point][coefficient]`, and the solve's bound `solve_error` on every coefficient.
pub(crate) struct ErrorArrays<'a> {
    pub noise: &'a [f64],
    pub bias: &'a [f64],
    pub stderr: &'a [f64],
    pub channels: usize,
    pub nc: usize,
    pub solve_error: f64,
}

impl ErrorParts {
    /// The parts over the points `p` with `traced(p)` of `arrays`.
    pub(crate) fn of(arrays: &ErrorArrays, traced: impl Fn(usize) -> bool) -> Self {
        let ErrorArrays {
            noise,
            bias,
            stderr,
            channels,
            nc,
            solve_error: solve,
        } = *arrays;
        let np = stderr.len() / nc.max(1);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let worst = |p: usize, parts: &[&[f64]]| worst_channel_norm(parts, channels, nc, p);
        let pts = || (0..np).filter(|&p| traced(p));
        ErrorParts {
            direct_noise: ErrorStats::of(pts().map(|p| norm(&stderr[p * nc..(p + 1) * nc]))),
            noise: ErrorStats::of(pts().map(|p| worst(p, &[noise]))),
            discretisation: ErrorStats::of(pts().map(|p| worst(p, &[bias]))),
            solve,
            total: ErrorStats::of(
                pts().map(|p| with_solve_error(worst(p, &[noise, bias]), nc, solve)),
            ),
        }
    }
}

/// A point's error norm over `nc` coefficients with the solve's bound `solve` added to every
/// coefficient in quadrature: `sqrt(norm² + nc solve²)`.
pub(crate) fn with_solve_error(norm: f64, nc: usize, solve: f64) -> f64 {
    (norm * norm + nc as f64 * solve * solve).sqrt()
}

/// Point `p`'s error figure from `parts` (each `[point][channel][coefficient]`): the largest over
/// the channels of the L2 norm over the coefficients of all the parts together,
/// `max_c sqrt(Σ_parts Σ_i x²)`.
pub(crate) fn worst_channel_norm<T: Copy + Into<f64>>(
    parts: &[&[T]],
    channels: usize,
    nc: usize,
    p: usize,
) -> f64 {
    (0..channels)
        .map(|c| {
            let o = (p * channels + c) * nc;
            parts
                .iter()
                .flat_map(|v| &v[o..o + nc])
                .map(|&x| {
                    let x: f64 = x.into();
                    x * x
                })
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}
