//! The harmonic-mean distance a surface point sees (Ward, Rubinstein & Clear, SIGGRAPH 1988,
//! eq. 3: rays that escape count as infinitely far), the refinement's measure of how fast the
//! irradiance can vary around it, and the cheap way to learn only what a split decision needs.
//!
//! # Cut rays
//! A node of edge `L` splits where `L > k R` (`k` the edge ratio), i.e. where
//! `Σ 1/tᵢ > n k / L` over the `n` rays. Rays cut at `T` (closest hit within `[0, T]`) find every
//! hit nearer than `T` exactly (same triangle, same `t`); a ray that finds none adds to the sum
//! between 0 and `1/T`. So cut rays bound the distance: `R ∈ [n / (S + m/T), n / S]`, `S` the sum
//! over the hits found and `m` the rays that found none. On a dense mesh most of a node's rays
//! travel far (to the other side of the model) and the node keeps its size: cut at
//! [`REACH`] times the distance that would split it, they stop long before, and the bound alone
//! says "keep". Where it cannot decide ([`Verdict::Unknown`], within [`MARGIN`] of the threshold
//! or with too few hits inside `T`), the same rays are traced uncut, which gives exactly the
//! distance the uncut measurement gives. The decisions, and so the gather mesh, are therefore the
//! ones measuring every distance uncut would give.

use crate::bake::{sampling, Bake};
use crate::tracer::{Hit, Ray, Tracer};
use glam::{DVec3, Vec3};

/// Rays per harmonic-mean distance measurement (probes and hidden points).
pub const DISTANCE_RAYS: usize = 16;

/// Cut rays reach this many times the distance that would split the node that asks.
const REACH: f64 = 2.0;

/// Relative margin around the split threshold inside which a bound does not decide: covers the
/// rounding of the sums (16 terms, ~1e-15) and a hit within a rounding of the cut that the cut
/// ray's box tests may drop (f32, ~1e-7).
const MARGIN: f64 = 1e-5;

/// Harmonic mean of the distances of `hits` (escaping rays count as infinitely far): `∞` when
/// every ray escapes.
pub(crate) fn harmonic_mean(hits: &[Option<Hit>]) -> f64 {
    let inv = inverse_sum(hits);
    if inv > 0.0 {
        hits.len() as f64 / inv
    } else {
        f64::INFINITY
    }
}

/// `Σ 1/t` over the rays of `hits` that hit (in order: a cut measurement whose rays all hit sums
/// exactly as the uncut one).
fn inverse_sum(hits: &[Option<Hit>]) -> f64 {
    hits.iter()
        .flatten()
        .map(|h| 1.0 / (h.t as f64).max(1e-30))
        .sum()
}

/// `n` cosine-weighted rays from `origin` around `normal`, scrambled by `seeds`.
pub(crate) fn cosine_rays(
    strategy: sampling::Strategy,
    seeds: [u32; 2],
    origin: Vec3,
    normal: DVec3,
    n: usize,
) -> Vec<Ray> {
    let (t, b) = normal.any_orthonormal_pair();
    (0..n)
        .map(|i| {
            let l = sampling::cosine_hemisphere(strategy.point(i as u32, seeds));
            Ray::new(origin, (t * l.x + b * l.y + normal * l.z).as_vec3())
        })
        .collect()
}

/// A harmonic-mean distance known to lie in `[lo, hi]`: equal bounds once measured uncut, NaN
/// before anything is measured.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bound {
    pub lo: f64,
    pub hi: f64,
}

/// What a distance says about splitting a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Verdict {
    Split,
    Keep,
    /// Only the uncut distance can tell (or nothing is measured yet).
    Unknown,
}

impl Bound {
    pub const UNMEASURED: Bound = Bound {
        lo: f64::NAN,
        hi: f64::NAN,
    };

    pub fn exact(r: f64) -> Self {
        Bound { lo: r, hi: r }
    }

    pub fn is_measured(&self) -> bool {
        !self.lo.is_nan()
    }

    pub fn is_exact(&self) -> bool {
        self.lo == self.hi
    }

    /// Whether a node of longest edge `l` splits at edge ratio `k` (`l > k R`) by this distance.
    /// An exact distance decides exactly as the uncut measurement; a bound only outside the
    /// margin.
    pub fn verdict(&self, l: f64, k: f64) -> Verdict {
        if !self.is_measured() {
            Verdict::Unknown
        } else if self.is_exact() {
            if l > k * self.hi {
                Verdict::Split
            } else {
                Verdict::Keep
            }
        } else if l > k * self.hi * (1.0 + MARGIN) {
            Verdict::Split
        } else if l < k * self.lo * (1.0 - MARGIN) {
            Verdict::Keep
        } else {
            Verdict::Unknown
        }
    }
}

/// Where a distance is measured from: the rays of `stream`, id `id`, from `origin` over
/// `normal`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Viewpoint {
    pub stream: sampling::Stream,
    pub id: u32,
    pub origin: Vec3,
    pub normal: DVec3,
}

/// Measures distances for a bake with its tracer.
pub(crate) struct Meter<'a> {
    pub bake: &'a Bake<'a>,
    pub tracer: &'a dyn Tracer,
}

impl Meter<'_> {
    fn rays(&self, at: &Viewpoint) -> Vec<Ray> {
        let s = &self.bake.settings;
        let seeds = sampling::scramble_seeds(s.seed, at.id, 0, at.stream);
        cosine_rays(s.strategy, seeds, at.origin, at.normal, DISTANCE_RAYS)
    }

    /// The uncut distance (every ray to its closest hit).
    pub fn exact(&self, at: &Viewpoint) -> Bound {
        let rays = self.rays(at);
        let mut hits = vec![None; rays.len()];
        self.tracer.intersect_batch(&rays, &mut hits);
        Bound::exact(harmonic_mean(&hits))
    }

    /// The distance bounded by rays cut at [`REACH`] times `split_at`, the distance below which
    /// the asking node splits (see the module docs).
    pub fn cut(&self, at: &Viewpoint, split_at: f64) -> Bound {
        let cut = (REACH * split_at) as f32;
        if !(cut.is_finite() && cut > 0.0) {
            return self.exact(at);
        }
        let mut rays = self.rays(at);
        for r in &mut rays {
            r.tmax = cut;
        }
        let mut hits = vec![None; rays.len()];
        self.tracer.intersect_batch(&rays, &mut hits);
        let found = inverse_sum(&hits);
        let missed = hits.iter().filter(|h| h.is_none()).count() as f64;
        let n = hits.len() as f64;
        Bound {
            lo: n / (found + missed / cut as f64),
            hi: if found > 0.0 {
                n / found
            } else {
                f64::INFINITY
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::{Albedo, BakeMesh, BakeSettings, Normals, TransferKind};
    use crate::tracer::ObvhsTracer;
    use prt_test_support::mesh::{icosphere, plane};

    #[test]
    fn cut_rays_bound_the_uncut_distance_and_decide_as_it_does() {
        // A sphere over a floor: floor points under it see it close by, the others see far.
        let mut m = icosphere(3, Vec3::new(0.0, 0.55, 0.0), 0.5);
        m.append(&plane(Vec3::ZERO, Vec3::Y, 2.0, 4));
        let mesh =
            BakeMesh::from_parts(m.positions, m.indices, Normals::Computed, Albedo::grey(0.8))
                .unwrap();
        let settings = BakeSettings {
            kind: TransferKind::Interreflected,
            ..Default::default()
        };
        let bake = Bake::new(&mesh, settings).unwrap();
        let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
        let meter = Meter {
            bake: &bake,
            tracer: &tracer,
        };
        let k = 0.5;
        let (mut asked, mut decided) = (0, 0);
        for i in 0..400u32 {
            let (x, z) = ((i % 20) as f32 / 10.0 - 0.95, (i / 20) as f32 / 10.0 - 0.95);
            let at = Viewpoint {
                stream: sampling::Stream::RefineProbe,
                id: i,
                origin: Vec3::new(x, 1e-4, z),
                normal: DVec3::Y,
            };
            let exact = meter.exact(&at).hi;
            for split_at in [0.05, 0.2, 0.5, 1.0, 3.0] {
                let b = meter.cut(&at, split_at);
                // The bound holds the uncut distance (to the rounding of a 16-term sum).
                assert!(
                    b.lo <= exact * (1.0 + 1e-12),
                    "{i} {split_at}: {b:?} {exact}"
                );
                assert!(
                    exact <= b.hi * (1.0 + 1e-12),
                    "{i} {split_at}: {b:?} {exact}"
                );
                // Where the bound decides, it decides as the uncut distance does.
                let l = k * split_at;
                asked += 1;
                let v = b.verdict(l, k);
                if v != Verdict::Unknown {
                    decided += 1;
                    assert_eq!(v, Bound::exact(exact).verdict(l, k), "{i} {split_at}");
                }
            }
        }
        // The cut is worth it: it decides nearly everywhere on its own.
        assert!(decided * 10 >= asked * 9, "{decided} of {asked}");
    }

    #[test]
    fn verdicts_of_exact_values_and_bounds() {
        // l = 1, k = 0.5: splits where R < 2.
        assert_eq!(Bound::exact(1.999).verdict(1.0, 0.5), Verdict::Split);
        assert_eq!(Bound::exact(2.0).verdict(1.0, 0.5), Verdict::Keep);
        assert_eq!(Bound::UNMEASURED.verdict(1.0, 0.5), Verdict::Unknown);
        let b = |lo, hi| Bound { lo, hi };
        assert_eq!(b(1.0, 1.5).verdict(1.0, 0.5), Verdict::Split);
        assert_eq!(b(2.5, f64::INFINITY).verdict(1.0, 0.5), Verdict::Keep);
        assert_eq!(b(1.0, 3.0).verdict(1.0, 0.5), Verdict::Unknown);
        // Within the margin of the threshold a bound never decides.
        assert_eq!(b(2.0, 2.0 + 1e-9).verdict(1.0, 0.5), Verdict::Unknown);
    }
}
