//! Phase 3 of a bake: the glossy matrices of every bake point (`pass/glossy.rs` per point),
//! traced after the solve when they need the interreflected transfer, or copied from the
//! shards that traced them, with their pooled standard errors.

use crate::bake::estimate::parts::ErrorStats;
use crate::bake::pass::direct::PointDirect;
use crate::bake::pass::glossy::{GlossyLight, GlossyPass, PointGlossy};
use crate::bake::pass::PassContext;
use crate::bake::progress::{tick, Progress};
use crate::bake::{Bake, BakeError};
use crate::transfer::{Layout, Transfer};
use rayon::prelude::*;
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

/// The glossy matrices of every point, and what computing them cost.
#[derive(Debug, Clone)]
pub(super) struct GlossyMatrices {
    /// `[point][channel][row][column]`.
    pub(super) matrices: Vec<f64>,
    /// Standard error of every entry, same layout.
    pub(super) std_error: Vec<f64>,
    /// Matrices per point.
    pub(super) channels: usize,
    /// Frobenius norms of the traced points' standard errors.
    pub(super) stats: ErrorStats,
    pub(super) rays: u64,
    /// Thread seconds in tracer calls and in the whole pass.
    pub(super) tracer_seconds: f64,
    pub(super) seconds: f64,
}

impl Bake<'_> {
    /// The glossy matrices of every bake point: the shards' when they computed them, else traced
    /// here against the (solved) `transfer` gathered on `gather`.
    pub(super) fn glossy_pass(
        &self,
        cx: &PassContext,
        results: &[PointDirect],
        shard_glossy: Vec<PointGlossy>,
        transfer: &[f64],
        progress: &(dyn Fn(Progress) + Sync),
    ) -> GlossyMatrices {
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
        let pass = GlossyPass { cx: *cx, light };
        let len = channels * nc * nc;
        // Written in place, point by point: the matrices are the largest output (n⁴ entries per
        // point and channel), so no per-point copy of them is ever held beside the result.
        let mut matrices = vec![0.0; np * len];
        let mut std_error = vec![0.0; np * len];
        // Per point: rays, tracer seconds, seconds.
        let copy = |r: &PointGlossy, m: &mut [f64], se: &mut [f64]| {
            m.copy_from_slice(&r.matrices);
            se.copy_from_slice(&r.std_error);
            (r.rays, r.tracer_seconds, r.seconds)
        };
        let chunks = matrices
            .par_chunks_mut(len.max(1))
            .zip(std_error.par_chunks_mut(len.max(1)));
        let per: Vec<(u64, f64, f64)> = if !shard_glossy.is_empty() {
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
                    let mut r = pass.point(p, results[p].samples);
                    r.seconds = t.elapsed().as_secs_f64();
                    tick(progress, &done, "glossy", np);
                    copy(&r, m, se)
                })
                .collect()
        };
        drop(shard_glossy);
        // Pooled as the diffuse noise is (a small bright source in the lobe is a rare event).
        self.noise_pool(&self.work.traced_glossy, results)
            .apply(&mut std_error, len);
        let frobenius = |p: usize| {
            let se = &std_error[p * len..(p + 1) * len];
            se.iter().map(|x| x * x).sum::<f64>().sqrt()
        };
        let stats = ErrorStats::of(
            (0..np)
                .filter(|&p| self.work.traced_glossy[p])
                .map(frobenius),
        );
        let mut out = GlossyMatrices {
            matrices,
            std_error,
            channels,
            stats,
            rays: 0,
            tracer_seconds: 0.0,
            seconds: 0.0,
        };
        for r in &per {
            out.rays += r.0;
            out.tracer_seconds += r.1;
            out.seconds += r.2;
        }
        out
    }
}

/// The glossy matrices and their standard errors as [`Transfer`]s, and their channels (1
/// without glossy).
pub(super) fn glossy_output(
    bands: usize,
    glossy: Option<GlossyMatrices>,
) -> Result<GlossyParts, BakeError> {
    Ok(match glossy {
        Some(g) => {
            let l = Layout::matrices(bands, g.channels);
            let m = Transfer::new(l, g.matrices)?;
            (Some(m), Some(Transfer::new(l, g.std_error)?), g.channels)
        }
        None => (None, None, 1),
    })
}

/// Glossy matrices, their standard errors, their channels.
type GlossyParts = (Option<Transfer<f64>>, Option<Transfer<f64>>, usize);
