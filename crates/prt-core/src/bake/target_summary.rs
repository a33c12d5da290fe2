//! What the rounds of a target on the total error did (`bake/target.rs`): each round's
//! refinement and errors, and why the rounds stopped, for the report and the log.

use serde::{Deserialize, Serialize};

/// Why the deepening rounds stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetStop {
    /// Every traced point's total error meets the target.
    Met,
    /// Where the target is missed, noise is the larger part (more samples would help).
    Noise,
    /// The rounds' budget (`deepen_rounds`) is spent.
    Rounds,
    /// The refinement split nothing more (or the depth limit holds it).
    NoDeeper,
    /// The last round did not lower the discretisation where the target is missed.
    NoGain,
}

impl TargetStop {
    /// What the reason means, for a log line.
    pub fn describe(self) -> &'static str {
        match self {
            TargetStop::Met => "the target is met",
            TargetStop::Noise => {
                "noise is the larger part where the target is missed (raise --max-samples)"
            }
            TargetStop::Rounds => "the deepening rounds are spent (raise --refine-rounds)",
            TargetStop::NoDeeper => {
                "the refinement splits nothing more (raise --gather-max-depth, lower --gather-edge-ratio)"
            }
            TargetStop::NoGain => "the last round did not lower the discretisation",
        }
    }
}

/// One round: the gather refinement it ran with and the errors it left.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TargetRound {
    pub edge_ratio: f64,
    pub hidden_budget: f64,
    pub hidden_points: usize,
    /// Traced bake points whose total error misses the target.
    pub missing: usize,
    pub total_max: f64,
    /// Over the points that miss the target: RMS of the noise and of the discretisation.
    pub missing_noise_rms: f64,
    pub missing_discretisation_rms: f64,
    /// Wall seconds of the round (its hidden points, solve and error estimate; for the first,
    /// its solve and estimate).
    pub seconds: f64,
}

/// What the deepening rounds did (in the report when they ran).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetSummary {
    pub target: f64,
    pub rounds: Vec<TargetRound>,
    pub stopped: TargetStop,
}

impl TargetSummary {
    /// One line for the log.
    pub fn note(&self) -> String {
        let last = self.rounds.last().copied().unwrap_or_default();
        format!(
            "target error {:.3e} on the total: {} deepening round(s), {} hidden gather points; {} of the traced points miss it (total max {:.3e}); stopped: {}",
            self.target,
            self.rounds.len().saturating_sub(1),
            last.hidden_points,
            last.missing,
            last.total_max,
            self.stopped.describe()
        )
    }
}
