//! What a bake will do ([`BakePlan`], decided before any ray is traced; what it did is the
//! [`BakeReport`](crate::bake::BakeReport)). Serialises to JSON (serde) and prints as text.

use crate::bake::points::mesh::{BakeMesh, BakePoints};
use crate::bake::points::work::PointWork;
use crate::bake::settings::{BakeSettings, Bounces, SampleCount, TransferKind};
use crate::bake::solve::Method;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The plan: what is computed, what is skipped and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakePlan {
    pub bands: usize,
    pub coefficients: usize,
    pub kind: TransferKind,
    pub glossy: bool,
    /// 1 (grey albedo: scalar transfer) or 3 (RGB).
    pub channels: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Bake points (vertices, plus extra points where a vertex is split).
    pub points: usize,
    /// Vertices split into several points by split normals or per-face albedo.
    pub split_vertices: usize,
    /// Points with no defined normal (isolated vertices): zero transfer.
    pub points_without_normal: usize,
    /// Points of zero albedo: zero diffuse transfer, no diffuse rays.
    pub points_zero_albedo: usize,
    /// Points whose tangent half-space holds no geometry: shadowed = unshadowed, no rays.
    pub points_unoccluded: usize,
    /// Points that trace diffuse (cosine-weighted) rays.
    pub points_traced: usize,
    /// Points that trace glossy (uniform hemisphere) rays.
    pub points_traced_glossy: usize,
    pub samples: SampleCount,
    pub replicates: usize,
    pub sampling: String,
    /// Upper bound on the rays the bake traces.
    pub max_rays: u64,
    pub bounces: BouncePlan,
    pub seed: u64,
    /// One line per decision, for people.
    pub notes: Vec<String>,
}

/// How interreflection is handled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "mode")]
pub enum BouncePlan {
    /// No bounces, with the reason.
    None { reason: String },
    /// Exactly this many bounces (plain iteration).
    Fixed { bounces: usize },
    /// Solve to tolerance.
    Solve {
        method: Method,
        tolerance: f64,
        max_iterations: usize,
        /// See [`crate::bake::SolveSettings::noise_fraction`].
        #[serde(default)]
        noise_fraction: Option<f64>,
    },
}

impl BouncePlan {
    /// How the bake handles interreflection, with `points_traced` points tracing diffuse rays:
    /// none unless the transfer is interreflected, some albedo is non-zero, some point sees other
    /// geometry and bounces are requested.
    fn decide(mesh: &BakeMesh, settings: &BakeSettings, points_traced: usize) -> Self {
        if settings.kind != TransferKind::Interreflected {
            BouncePlan::None {
                reason: format!("{:?} transfer", settings.kind).to_lowercase(),
            }
        } else if mesh.albedo().is_zero() {
            BouncePlan::None {
                reason: "albedo is zero everywhere".into(),
            }
        } else if points_traced == 0 {
            BouncePlan::None {
                reason: "no point sees other geometry".into(),
            }
        } else {
            match settings.bounces {
                Bounces::Fixed(0) => BouncePlan::None {
                    reason: "0 bounces requested".into(),
                },
                Bounces::Fixed(n) => BouncePlan::Fixed { bounces: n },
                Bounces::Auto => BouncePlan::Solve {
                    method: settings.solver.method,
                    tolerance: settings.solver.tolerance,
                    max_iterations: settings.solver.max_iterations,
                    noise_fraction: settings.solver.noise_fraction,
                },
            }
        }
    }
}

impl BakePlan {
    /// The plan as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plan serialises")
    }

    /// The plan of a bake of `mesh` with `settings`, given its points and their work.
    pub(crate) fn new(
        mesh: &BakeMesh,
        settings: &BakeSettings,
        points: &BakePoints,
        work: &PointWork,
    ) -> Self {
        let np = points.len();
        let rays_needed = settings.kind != TransferKind::Unshadowed;
        let count = |v: &[bool]| v.iter().filter(|&&b| b).count();
        let (per_point, glossy_per_point) = settings.samples_bounds();
        let max_rays = count(&work.traced) as u64 * per_point as u64
            + count(&work.traced_glossy) as u64 * glossy_per_point as u64;
        let mut plan = BakePlan {
            bands: settings.bands,
            coefficients: settings.bands * settings.bands,
            kind: settings.kind,
            glossy: settings.glossy,
            channels: if mesh.albedo().is_grey() { 1 } else { 3 },
            vertices: mesh.positions().len(),
            triangles: mesh.indices().len(),
            points: np,
            split_vertices: points.split_vertices,
            points_without_normal: points.normal.iter().filter(|n| n.is_none()).count(),
            points_zero_albedo: count(&work.zero_albedo),
            points_unoccluded: if rays_needed {
                (0..np)
                    .filter(|&p| work.unoccluded[p] && points.normal[p].is_some())
                    .count()
            } else {
                0
            },
            points_traced: count(&work.traced),
            points_traced_glossy: count(&work.traced_glossy),
            samples: settings.samples,
            replicates: settings.replicates,
            sampling: format!(
                "{}, concentric disk + Malley cosine-weighted; uniform hemisphere for glossy",
                settings.strategy.describe()
            ),
            max_rays,
            bounces: BouncePlan::decide(mesh, settings, count(&work.traced)),
            seed: settings.seed,
            notes: Vec::new(),
        };
        plan.build_notes();
        plan
    }

    pub(crate) fn build_notes(&mut self) {
        let mut n = Vec::new();
        let kind = match self.kind {
            TransferKind::Unshadowed => "unshadowed (analytic clamped-cosine ZH, no rays)",
            TransferKind::Shadowed => "shadowed",
            TransferKind::Interreflected => "interreflected",
        };
        n.push(format!(
            "diffuse transfer: {kind}, {} bands ({} coefficients)",
            self.bands, self.coefficients
        ));
        n.push(if self.channels == 1 {
            "albedo is grey: scalar transfer (one vector per point)".into()
        } else {
            "albedo is RGB: three transfer vectors per point".into()
        });
        n.push(if self.glossy {
            "glossy transfer matrices: on".into()
        } else {
            "glossy transfer matrices: off (not requested)".into()
        });
        if self.split_vertices > 0 {
            n.push(format!(
                "{} vertices split into {} extra points (split normals or per-face albedo): transfer per face corner there",
                self.split_vertices,
                self.points - self.vertices
            ));
        } else {
            n.push("no split vertices: transfer per vertex".into());
        }
        if self.points_without_normal > 0 {
            n.push(format!(
                "{} points without a normal (isolated vertices): zero transfer",
                self.points_without_normal
            ));
        }
        if self.kind != TransferKind::Unshadowed {
            n.push(format!(
                "{} of {} points have no geometry above their tangent plane: no rays, shadowed = unshadowed",
                self.points_unoccluded, self.points
            ));
            if self.points_zero_albedo > 0 {
                n.push(format!(
                    "{} points have zero albedo: zero diffuse transfer, no diffuse rays",
                    self.points_zero_albedo
                ));
            }
            let s = match self.samples {
                SampleCount::Fixed(k) => format!("{k} samples per point"),
                SampleCount::Adaptive { target, min, max } => {
                    format!(
                        "adaptive: standard error <= {target:e}, {min}..{max} samples per point"
                    )
                }
            };
            let glossy = if self.glossy {
                format!(", {} trace glossy rays", self.points_traced_glossy)
            } else {
                String::new()
            };
            n.push(format!(
                "{} points trace diffuse rays{glossy} ({s}, {} independent scrambles for the error estimate); at most {} rays",
                self.points_traced, self.replicates, self.max_rays
            ));
        }
        n.push(match &self.bounces {
            BouncePlan::None { reason } => format!("interreflection: none ({reason})"),
            BouncePlan::Fixed { bounces } => format!("interreflection: exactly {bounces} bounces"),
            BouncePlan::Solve { method, tolerance, max_iterations, noise_fraction } => format!(
                "interreflection: solve (I - K) T = T_direct by {method:?} to {tolerance:e} relative{}, at most {max_iterations} iterations",
                noise_fraction.map_or(String::new(), |f| format!(
                    " or {}% of the direct noise where larger",
                    100.0 * f
                ))
            ),
        });
        self.notes = n;
    }
}

impl fmt::Display for BakePlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "bake plan: {} vertices, {} triangles, {} points",
            self.vertices, self.triangles, self.points
        )?;
        for n in &self.notes {
            writeln!(f, "  - {n}")?;
        }
        Ok(())
    }
}
