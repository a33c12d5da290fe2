//! What a bake is parameterised by ([`BakeSettings`]), the checks [`Bake::new`](crate::bake::Bake::new)
//! runs on it before anything else, and the sample counts it implies.

use crate::bake::error::BakeError;
use crate::bake::sampling;
use crate::bake::solve::SolveSettings;
use serde::{Deserialize, Serialize};

/// Which diffuse transfer to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransferKind {
    Unshadowed,
    Shadowed,
    Interreflected,
}

/// Samples per point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleCount {
    /// This many per point (rounded up to a multiple of the replicate count).
    Fixed(usize),
    /// Double the count per point until the standard error of its transfer (see
    /// [`BakeReport::stderr`](crate::bake::BakeReport::stderr)) is at most `target`, between `min` and
    /// `max` samples.
    Adaptive { target: f64, min: usize, max: usize },
}

/// Interreflection bounces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bounces {
    /// Solve to the solver tolerance.
    Auto,
    /// Exactly this many bounces (0 = shadowed).
    Fixed(usize),
}

/// Everything a bake is parameterised by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeSettings {
    pub bands: usize,
    pub kind: TransferKind,
    /// Also compute glossy transfer matrices.
    pub glossy: bool,
    pub samples: SampleCount,
    /// Sample generator (Sobol by default).
    #[serde(default)]
    pub strategy: sampling::Strategy,
    /// Independent scrambles per point (>= 2), for the standard error.
    pub replicates: usize,
    pub bounces: Bounces,
    pub solver: SolveSettings,
    pub seed: u64,
    /// Tolerance of the "nothing above the tangent plane" test, relative to the bounding-box
    /// diagonal.
    pub plane_tolerance: f64,
    /// Hidden gather points where a bounce cannot trust its triangle's corners
    /// ([`crate::bake::gather::refine`]).
    #[serde(default)]
    pub refine: RefineSettings,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            bands: 4,
            kind: TransferKind::Interreflected,
            glossy: false,
            samples: SampleCount::Fixed(256),
            strategy: sampling::Strategy::Sobol,
            replicates: 8,
            bounces: Bounces::Auto,
            solver: SolveSettings::default(),
            seed: 0,
            plane_tolerance: 1e-6,
            refine: RefineSettings::default(),
        }
    }
}

/// Most bands a bake accepts: transfer grows as `bands²` per point, glossy as `bands⁴`.
pub const MAX_BANDS: usize = 32;

impl BakeSettings {
    /// Checks every setting's range; the error names the first setting out of range.
    pub fn validate(&self) -> Result<(), BakeError> {
        let bad =
            |setting: &'static str, reason: String| Err(BakeError::BadSetting { setting, reason });
        if self.bands == 0 {
            return bad("bands", "invalid band count 0: need at least 1".into());
        }
        if self.bands > MAX_BANDS {
            return bad("bands", format!("{} bands is more than the {MAX_BANDS} supported (transfer grows as bands^2, glossy as bands^4)", self.bands));
        }
        if self.replicates < 2 || self.replicates > 64 {
            return bad(
                "replicates",
                format!(
                    "replicates must be in 2..=64 (got {}): the standard error needs at least two",
                    self.replicates
                ),
            );
        }
        match self.samples {
            SampleCount::Fixed(n) if n < 2 => {
                return bad("samples", format!("{n} samples per point; need at least 2"))
            }
            SampleCount::Adaptive { target, min, max } => {
                if !(target.is_finite() && target > 0.0) {
                    return bad(
                        "samples",
                        format!("target standard error {target} must be positive and finite"),
                    );
                }
                if min < 2 || max < min {
                    return bad(
                        "samples",
                        format!("adaptive sample range {min}..{max} is empty or below 2"),
                    );
                }
            }
            _ => {}
        }
        let s = &self.solver;
        if !(s.tolerance.is_finite() && s.tolerance > 0.0) || s.restart == 0 {
            return bad(
                "solver",
                format!(
                    "solver tolerance {} must be positive and restart {} non-zero",
                    s.tolerance, s.restart
                ),
            );
        }
        let r = &self.refine;
        if !(r.edge_ratio.is_finite() && r.edge_ratio > 0.0) {
            return bad(
                "refine",
                format!(
                    "gather refinement edge ratio {} must be positive and finite",
                    r.edge_ratio
                ),
            );
        }
        if r.max_depth > 16 {
            return bad(
                "refine",
                format!("gather refinement depth {} is more than 16", r.max_depth),
            );
        }
        if !(r.hidden_budget.is_finite() && r.hidden_budget >= 0.0) {
            return bad(
                "refine",
                format!(
                    "gather refinement budget {} hidden points per traced point must be >= 0 and finite",
                    r.hidden_budget
                ),
            );
        }
        if !(self.plane_tolerance.is_finite() && self.plane_tolerance >= 0.0) {
            return bad(
                "plane_tolerance",
                format!("plane tolerance {} must be >= 0", self.plane_tolerance),
            );
        }
        Ok(())
    }

    /// `(diffuse, glossy)` samples per point these settings can use at most: the fixed count
    /// rounded up to a multiple of the replicates, or the largest adaptive count (the per-replicate
    /// count doubles from `min / replicates`, rounded up to a power of two, while it stays within
    /// `max`).
    pub(crate) fn samples_bounds(&self) -> (usize, usize) {
        let r = self.replicates;
        match self.samples {
            SampleCount::Fixed(k) => (k.div_ceil(r) * r, k.div_ceil(r) * r),
            SampleCount::Adaptive { min, max, .. } => {
                let mut m = min.div_ceil(r).next_power_of_two();
                while 2 * m * r <= max {
                    m *= 2;
                }
                (m * r, m * r)
            }
        }
    }
}

/// How the bake refines the gather mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefineSettings {
    /// Refine at all (off: every hit interpolates its triangle's corners).
    pub enabled: bool,
    /// Split while the longest edge exceeds this times the harmonic-mean distance.
    pub edge_ratio: f64,
    /// Levels of midpoint subdivision at most (each halves the edges).
    pub max_depth: u32,
    /// Hidden gather points at most, per traced bake point (at least 1024 in all).
    #[serde(default = "default_hidden_budget")]
    pub hidden_budget: f64,
    /// With a target error (adaptive samples), rounds at most that deepen the refinement where
    /// the gather's discretisation is the larger part of the error missing the target
    /// (`bake/target.rs`); 0: none.
    #[serde(default)]
    pub deepen_rounds: u32,
}

fn default_hidden_budget() -> f64 {
    0.5
}

impl Default for RefineSettings {
    fn default() -> Self {
        RefineSettings {
            enabled: true,
            edge_ratio: 0.5,
            max_depth: 7,
            hidden_budget: default_hidden_budget(),
            deepen_rounds: 0,
        }
    }
}
