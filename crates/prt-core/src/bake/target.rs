//! A target on the *total* error (`--target-error`): adaptive sampling brings every point's
//! noise to the target, and the gather refinement deepens where noise is not what misses it.
//!
//! # Rounds
//! Adaptive sampling ([`SampleCount::Adaptive`]) stops each point when its own standard error
//! meets the target. What more samples cannot reduce is the gather's discretisation: the
//! transfer at a bounce hit interpolated from the points around it, estimated a posteriori per
//! point (`estimate/discretisation.rs`). After phase 2 the bake looks at the points whose total
//! error (`primvars:prt:transferError`) misses the target. Where the discretisation is the larger
//! part there (`Σ bias² > Σ noise²` over those points), it deepens the gather mesh: half the edge
//! ratio, twice the hidden-point budget. The bake points' phase-1 results are kept (their
//! samples and bounce hits do not depend on the gather mesh: a hit finds its gather node when the
//! solve locates it), the new mesh's hidden points are traced, and phase 2 runs again. It stops
//! when the target is met (`met`), when noise is the larger part (`noise`: more
//! `--max-samples` would help, not refinement), after `deepen_rounds` rounds (`rounds`, the
//! budget), when the refinement cannot deepen (`no-deeper`: no node splits further, or the
//! depth limit) or when the discretisation did not fall (`no-gain`). The report gives every
//! round's figures and the reason, and the output is the last round's.
//!
//! Each round is deterministic, so a farm's merge (which finishes the bake on one machine, with
//! the shards' phase-1 results) deepens exactly as a single-machine bake does.

use crate::bake::estimate::parts::{with_solve_error, worst_channel_norm};
use crate::bake::finish::PhaseTwo;
use crate::bake::memory::PhasePeak;
use crate::bake::progress::Progress;
use crate::bake::settings::SampleCount;
use crate::bake::shard::{Shard, ShardResult};
use crate::bake::target_summary::{TargetRound, TargetStop, TargetSummary};
use crate::bake::{Bake, BakeError, BakeOutput};
use crate::sh::Evaluator64;
use crate::tracer::Tracer;
use std::sync::OnceLock;
use std::time::Instant;

impl<'m> Bake<'m> {
    /// The target error, if this bake deepens its refinement towards it (adaptive samples,
    /// deepening rounds, refinement on, interreflection).
    pub(super) fn deepening(&self) -> Option<f64> {
        let r = &self.settings.refine;
        match self.settings.samples {
            SampleCount::Adaptive { target, .. }
                if r.deepen_rounds > 0 && r.enabled && self.interreflects() =>
            {
                Some(target)
            }
            _ => None,
        }
    }

    /// The rounds of the module docs from the first phase 2 (`two`), then the output of the
    /// last round's bake.
    pub(super) fn deepen(
        &self,
        tracer: &dyn Tracer,
        mut two: PhaseTwo,
        progress: &(dyn Fn(Progress) + Sync),
        (t_start, target): (Instant, f64),
    ) -> Result<BakeOutput, BakeError> {
        let mut summary = TargetSummary {
            target,
            rounds: Vec::new(),
            stopped: TargetStop::Met,
        };
        let mut deepest: Option<Bake<'m>> = None;
        let mut t_round = t_start;
        loop {
            let bake = deepest.as_ref().unwrap_or(self);
            let round = bake.judge(tracer, &two, target, t_round.elapsed().as_secs_f64());
            summary.rounds.push(round);
            if let Some(stop) = stop_reason(&summary.rounds, self.settings.refine.deepen_rounds) {
                summary.stopped = stop;
                break;
            }
            t_round = Instant::now();
            let deeper = bake.deepened();
            let had = bake.refinement(tracer).mesh.hidden.len();
            if deeper.refinement(tracer).mesh.hidden.len() <= had {
                summary.stopped = TargetStop::NoDeeper;
                break;
            }
            let part = deeper.retrace_hidden(tracer, two, progress)?;
            two = deeper.phase_two(tracer, vec![part], 0, progress)?;
            deepest = Some(deeper);
        }
        let bake = deepest.as_ref().unwrap_or(self);
        bake.output_stage(tracer, two, progress, t_start, Some(summary))
    }

    /// This bake with a deeper gather refinement (half the edge ratio, twice the hidden-point
    /// budget), not built yet.
    fn deepened(&self) -> Bake<'m> {
        let mut b = self.clone();
        b.settings.refine.edge_ratio *= 0.5;
        b.settings.refine.hidden_budget *= 2.0;
        b.refinement = OnceLock::new();
        b
    }

    /// The figures of a round from its phase 2: the points that miss `target`, and the parts
    /// of their error.
    fn judge(&self, tracer: &dyn Tracer, two: &PhaseTwo, target: f64, seconds: f64) -> TargetRound {
        let ch = self.plan.channels;
        let nc = self.plan.coefficients;
        let (noise, bias) = (&two.estimates.noise, &two.estimates.bias);
        let solve = two.solved.error;
        let mut round = TargetRound {
            edge_ratio: self.settings.refine.edge_ratio,
            hidden_budget: self.settings.refine.hidden_budget,
            hidden_points: self.refinement(tracer).mesh.hidden.len(),
            seconds,
            ..Default::default()
        };
        let (mut n2, mut d2) = (0.0, 0.0);
        for p in (0..self.points.len()).filter(|&p| self.work.traced[p]) {
            let total = with_solve_error(worst_channel_norm(&[noise, bias], ch, nc, p), nc, solve);
            round.total_max = round.total_max.max(total);
            if total > target {
                round.missing += 1;
                n2 += worst_channel_norm(&[noise], ch, nc, p).powi(2);
                d2 += worst_channel_norm(&[bias], ch, nc, p).powi(2);
            }
        }
        let m = round.missing.max(1) as f64;
        round.missing_noise_rms = (n2 / m).sqrt();
        round.missing_discretisation_rms = (d2 / m).sqrt();
        round
    }

    /// The phase-1 results for this bake's solve points: the bake points' from `two` (a bake
    /// with another gather mesh), the hidden points traced now.
    fn retrace_hidden(
        &self,
        tracer: &dyn Tracer,
        two: PhaseTwo,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<ShardResult, BakeError> {
        let real = self.points.len();
        let hidden = self.refinement(tracer).mesh.hidden.len();
        let t = Instant::now();
        let phase = PhasePeak::start();
        let ev = Evaluator64::new(self.settings.bands)?;
        let collected = two.collected;
        let mut direct = collected.results;
        direct.truncate(real);
        let mine: Vec<usize> = (real..real + hidden).collect();
        direct.extend(self.trace_direct(tracer, &ev, &mine, progress));
        let seconds = t.elapsed().as_secs_f64();
        let s = collected.shard_seconds;
        Ok(ShardResult {
            shard: Shard::ALL,
            points: real + hidden,
            coefficients: self.plan.coefficients,
            direct,
            glossy: Vec::new(),
            direct_seconds: s.direct + seconds,
            glossy_seconds: s.glossy,
            total_seconds: s.total + seconds,
            direct_memory: collected.direct_memory.max(phase.end()),
        })
    }
}

/// Why to stop after `rounds` (the last just judged), if at all, with `budget` deepening rounds.
fn stop_reason(rounds: &[TargetRound], budget: u32) -> Option<TargetStop> {
    let last = rounds.last()?;
    if last.missing == 0 {
        return Some(TargetStop::Met);
    }
    if last.missing_discretisation_rms <= last.missing_noise_rms {
        return Some(TargetStop::Noise);
    }
    if let [.., before, _] = rounds {
        if last.missing_discretisation_rms >= before.missing_discretisation_rms
            && last.missing >= before.missing
        {
            return Some(TargetStop::NoGain);
        }
    }
    if rounds.len() > budget as usize {
        return Some(TargetStop::Rounds);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round(missing: usize, noise: f64, disc: f64) -> TargetRound {
        TargetRound {
            missing,
            missing_noise_rms: noise,
            missing_discretisation_rms: disc,
            ..Default::default()
        }
    }

    #[test]
    fn stops_for_the_reason_the_figures_give() {
        assert_eq!(stop_reason(&[round(0, 1.0, 2.0)], 3), Some(TargetStop::Met));
        assert_eq!(
            stop_reason(&[round(5, 2.0, 1.0)], 3),
            Some(TargetStop::Noise)
        );
        assert_eq!(stop_reason(&[round(5, 1.0, 2.0)], 3), None);
        let gain = [round(5, 1.0, 3.0), round(4, 1.0, 2.0)];
        assert_eq!(stop_reason(&gain, 3), None);
        assert_eq!(stop_reason(&gain, 1), Some(TargetStop::Rounds));
        let none = [round(5, 1.0, 2.0), round(5, 1.0, 2.5)];
        assert_eq!(stop_reason(&none, 3), Some(TargetStop::NoGain));
    }
}
