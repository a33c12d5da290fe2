//! The per-point noise estimate made robust to rare events by pooling it over neighbouring points.
//!
//! # Why
//! A point's noise is the spread of its `R` replicates ([`crate::bake::sampling::replicates`]).
//! Where the light arrives through a small solid angle `Ω` (a keyhole, a crevice, a small bright
//! source in a glossy lobe), each sample sees it with a small probability `p`, and with
//! probability `(1 - p)^N` none of the point's `N` samples does: the replicates agree, the
//! estimate reports almost no noise, and the point's error is the whole contribution it missed.
//! A point whose one sample saw it reports a large spread and has a small error. The estimate
//! is unbiased on average (`E[σ̂²] = σ²`) but its value at one point is nearly uninformative:
//! coverage at 2σ falls to ~60% (measured: the open-sphere cavity of the `error_coverage`
//! example, about one escaping sample per point).
//!
//! # What
//! The variance itself is smooth over a surface where the visibility changes smoothly, even where
//! its per-point estimate is not. So each point's variance is also estimated from its `K`
//! nearest points that face the same way and see about as much of the outside (normals within
//! 60°, escape fractions within 0.05; [`POOL_POINTS`] including itself):
//! `σ̂²_pool(p) = (1/K) Σ_{q∈N(p)} σ̂²_q` per channel and coefficient. The mean of unbiased
//! estimates is unbiased for the neighbourhood's mean variance, and it counts a rare event at
//! the rate it happens over `K N` samples instead of `N`.
//!
//! - A point whose own estimate can have missed a rare event ([`rare`]: its samples split into
//!   the two visibility classes, left the scene and hit it, with fewer than `2R` in the smaller
//!   class, under two per replicate) reports `σ̂ = sqrt(max(σ̂²_own, σ̂²_pool))`: the pool never
//!   hides its own measured spread.
//! - Any other point reports `σ̂_pool`: the same variance with `K` times the degrees of freedom
//!   (with `R = 8` replicates alone, twice the estimate covers 91% of Gaussian errors, Student's
//!   `t_7`, not 95%). The visibility test keeps the pool to points of the same variance: the
//!   bottom of a well does not pool with the foot of its wall.
//!
//! Neighbours come from a uniform grid with cells of the size `K` points cover on average
//! (`sqrt(K S / N)` for `N` points over area `S`), searched ring by ring. Deterministic: the
//! neighbours of a point depend only on the positions, ties broken by index.

use glam::Vec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// Points a pool averages over, the point itself included.
pub const POOL_POINTS: usize = 32;

/// Neighbours must face within 60° of the point (`n·n' ≥ cos 60°`): the two walls of a crevice
/// see different light.
const MIN_COSINE: f32 = 0.5;

/// Neighbours must see about as much of the scene's outside (escape fractions within 0.05): the
/// variance of a visibility estimate follows the visible fraction, so a point at the bottom of a
/// well does not pool with the foot of its wall.
const MAX_ESCAPE_DIFFERENCE: f32 = 0.05;

/// Rings of grid cells searched at most around a point's cell.
const MAX_RING: i64 = 3;

/// A point's position, unit normal and escape fraction (the share of its cosine-weighted samples
/// that left the scene), or `None` for a point that is not pooled (untraced, degenerate): it
/// neither lends nor receives. `f32`: a texture bake pools millions of texels.
pub(crate) type PoolSite = Option<(Vec3, Vec3, f32)>;

/// The pools of a set of points: their sites hashed into a grid, and which points take the
/// pooled estimate. Neighbours are found when the pool is applied (nothing per point is stored
/// but the grid's index).
pub(crate) struct NoisePool {
    sites: Vec<PoolSite>,
    grid: Grid,
    /// Points whose own estimate may have missed a rare event ([`rare`]); every site lends.
    rare: Vec<bool>,
}

/// True when a point's `samples` split into the two visibility classes (left the scene, hit
/// it) with fewer than two of the smaller class per replicate (`replicates`) on average: then
/// its replicates may all have missed the same event, and its own spread is not to be trusted
/// alone. With more, the replicate estimate of an indicator's variance is reliable (the
/// module docs), and a point keeps its own (at the bottom of a well, smooth visibility and
/// randomised QMC give a legitimately small spread that its neighbours at the wall's foot do
/// not share).
pub(crate) fn rare(escaped: u64, samples: u64, replicates: usize) -> bool {
    escaped.min(samples.saturating_sub(escaped)) < 2 * replicates as u64
}

impl NoisePool {
    /// The pools of `sites` spread over a surface of area `area` (for the grid's cell size);
    /// `rare[p]`: point `p`'s samples may have missed a rare event.
    pub(crate) fn new(sites: Vec<PoolSite>, rare: Vec<bool>, area: f64) -> NoisePool {
        let active = sites.iter().filter(|s| s.is_some()).count();
        let cell = (POOL_POINTS as f64 * area / active.max(1) as f64).sqrt() as f32;
        let grid = Grid::new(&sites, cell);
        NoisePool { sites, grid, rare }
    }

    /// Replaces every entry of `sigma` (`len` standard deviations per point) by the root of the
    /// mean of `σ²` over the point's pool, or of the larger of that and its own `σ²` where the
    /// point is rare (see the module docs).
    pub(crate) fn apply<T: PoolValue>(&self, sigma: &mut [T], len: usize) {
        if len == 0 {
            return;
        }
        let own: Vec<T> = sigma.to_vec();
        sigma.par_chunks_mut(len).enumerate().for_each(|(p, out)| {
            let pool = self.grid.neighbours(&self.sites, p);
            if pool.len() < 2 {
                return;
            }
            let k = 1.0 / pool.len() as f64;
            for (i, o) in out.iter_mut().enumerate() {
                let mean = k * pool
                    .iter()
                    .map(|&q| own[q as usize * len + i].to_f64().powi(2))
                    .sum::<f64>();
                let pooled = mean.sqrt();
                *o = T::from_f64(if self.rare[p] {
                    o.to_f64().max(pooled)
                } else {
                    pooled
                });
            }
        });
    }
}

/// The float types a pool applies to (the points' `f64` estimates, the texels' `f32`).
pub(crate) trait PoolValue: Copy + Send + Sync {
    fn to_f64(self) -> f64;
    fn from_f64(x: f64) -> Self;
}

impl PoolValue for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(x: f64) -> Self {
        x
    }
}

impl PoolValue for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn from_f64(x: f64) -> Self {
        x as f32
    }
}

/// The active sites hashed into cubic cells of side `cell`.
struct Grid {
    cell: f32,
    /// Per occupied cell, its range of `members`.
    cells: FxHashMap<[i64; 3], (u32, u32)>,
    /// The sites grouped by cell, in index order within one (copied: a search reads its cells
    /// in sequence instead of jumping through `sites`).
    members: Vec<Member>,
}

/// A site in the grid: position, normal, escape fraction and index.
#[derive(Clone, Copy)]
struct Member {
    x: Vec3,
    n: Vec3,
    escape: f32,
    index: u32,
}

/// The pool's order on candidates: nearer first, ties by index (a total order: every site is
/// one candidate, so the nearest `POOL_POINTS` are one set, whatever order they were found in).
fn nearer(a: &(f32, u32), b: &(f32, u32)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

impl Grid {
    fn new(sites: &[PoolSite], cell: f32) -> Grid {
        let cell = if cell > 0.0 && cell.is_finite() {
            cell
        } else {
            1.0
        };
        let mut keyed: Vec<([i64; 3], u32)> = sites
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|(x, ..)| (key(x, cell), i as u32)))
            .collect();
        keyed.par_sort_unstable();
        let member = |i: u32| {
            let (x, n, escape) = sites[i as usize].expect("keyed sites are active");
            Member {
                x,
                n,
                escape,
                index: i,
            }
        };
        let mut cells = FxHashMap::default();
        let mut start = 0;
        for run in keyed.chunk_by(|a, b| a.0 == b.0) {
            let end = start + run.len() as u32;
            cells.insert(run[0].0, (start, end));
            start = end;
        }
        let members = keyed.into_iter().map(|(_, i)| member(i)).collect();
        Grid {
            cell,
            cells,
            members,
        }
    }

    /// The `POOL_POINTS` nearest sites facing like site `p` (itself first), searched ring by ring
    /// until a ring's inner distance exceeds the `POOL_POINTS`-th candidate's; empty for an
    /// inactive site.
    fn neighbours(&self, sites: &[PoolSite], p: usize) -> Vec<u32> {
        let Some((x, n, e)) = sites[p] else {
            return Vec::new();
        };
        let c = key(x, self.cell);
        let mut found: Vec<(f32, u32)> = Vec::new();
        for ring in 0..=MAX_RING {
            self.visit_ring(c, ring, |q| {
                if n.dot(q.n) >= MIN_COSINE && (e - q.escape).abs() <= MAX_ESCAPE_DIFFERENCE {
                    found.push((x.distance_squared(q.x), q.index));
                }
            });
            if found.len() >= POOL_POINTS {
                // Every site beyond this ring is at least `ring * cell` away.
                let kth = found.select_nth_unstable_by(POOL_POINTS - 1, nearer).1 .0;
                if kth <= (ring as f32 * self.cell).powi(2) {
                    break;
                }
            }
        }
        if found.len() > POOL_POINTS {
            found.select_nth_unstable_by(POOL_POINTS - 1, nearer);
            found.truncate(POOL_POINTS);
        }
        found.sort_unstable_by(nearer);
        found.into_iter().map(|(_, q)| q).collect()
    }

    /// Calls `f` on every site in the cells at Chebyshev distance `ring` from cell `c`.
    fn visit_ring(&self, c: [i64; 3], ring: i64, mut f: impl FnMut(&Member)) {
        for dx in -ring..=ring {
            for dy in -ring..=ring {
                // Inside the ring's shell only its two z faces; on its x or y faces every z.
                let shell = dx.abs().max(dy.abs()) == ring;
                let step = if shell || ring == 0 { 1 } else { 2 * ring };
                let mut dz = -ring;
                while dz <= ring {
                    if let Some(&(a, b)) = self.cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        self.members[a as usize..b as usize].iter().for_each(&mut f);
                    }
                    dz += step;
                }
            }
        }
    }
}

fn key(x: Vec3, cell: f32) -> [i64; 3] {
    let k = (x / cell).floor();
    [k.x as i64, k.y as i64, k.z as i64]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat grid of `n x n` points with unit spacing, facing +z.
    fn plane(n: usize) -> Vec<PoolSite> {
        (0..n * n)
            .map(|i| Some((Vec3::new((i % n) as f32, (i / n) as f32, 0.0), Vec3::Z, 0.5)))
            .collect()
    }

    #[test]
    fn neighbours_are_the_nearest_points_facing_alike() {
        let mut sites = plane(20);
        // A point facing away, right next to the centre: never a neighbour, and it pools alone.
        sites.push(Some((Vec3::new(10.0, 10.0, 0.1), -Vec3::Z, 0.5)));
        // Next to the centre too, facing alike, but seeing more of the outside.
        sites.push(Some((Vec3::new(10.0, 10.0, 0.2), Vec3::Z, 0.6)));
        let pool = NoisePool::new(sites.clone(), vec![true; 402], 400.0);
        let centre = 10 * 20 + 10;
        let nb = pool.grid.neighbours(&sites, centre);
        assert_eq!(nb.len(), POOL_POINTS);
        assert_eq!(nb[0] as usize, centre);
        assert!(!nb.contains(&400) && !nb.contains(&401));
        // The 32 nearest of a unit lattice: the 29 within squared distance 9, and 3 of the 8
        // at squared distance 10 (ties broken by index).
        let far = nb
            .iter()
            .map(|&q| {
                sites[q as usize]
                    .unwrap()
                    .0
                    .distance_squared(sites[centre].unwrap().0)
            })
            .fold(0.0, f32::max);
        assert_eq!(far, 10.0);
        assert_eq!(pool.grid.neighbours(&sites, 400), vec![400]);
    }

    /// The oracle: on a surface of equal variance where one point in `1/λ` sees a rare event,
    /// the pool gives every point the mean variance, `λ` times the event's.
    #[test]
    fn a_rare_event_is_pooled_at_the_rate_it_happens() {
        let n = 40;
        let sites = plane(n);
        // One point in 8 saw the event (σ² = 8), the others nothing (σ² = 0): mean σ² = 1.
        // The points that saw it are spread on a diagonal lattice (x + 3y = 0 mod 8).
        let saw = |i: usize| (i % n + 3 * (i / n)) % 8 == 0;
        let mut sigma: Vec<f64> = (0..n * n)
            .map(|i| if saw(i) { 8f64.sqrt() } else { 0.0 })
            .collect();
        NoisePool::new(sites, vec![true; n * n], (n * n) as f64).apply(&mut sigma, 1);
        for (i, s) in sigma.iter().enumerate() {
            if saw(i) {
                assert_eq!(*s, 8f64.sqrt()); // its own spread is kept
            } else {
                // 32 neighbours hold 4 ± 2 of the events: σ² in [2/32·8, 6/32·8].
                assert!((0.5..=1.5).contains(&(s * s)), "{i}: {s}");
            }
        }
    }

    /// Points that sampled both visibility classes well take the mean of their pool: the same
    /// variance estimated with 32 times the degrees of freedom.
    #[test]
    fn ordinary_points_take_the_mean_of_their_pool() {
        let sites = plane(20);
        // σ² alternates 1 and 3 by column: every pool holds about as many of each, mean 2.
        let mut sigma: Vec<f64> = (0..400)
            .map(|i| if i % 2 == 0 { 1.0 } else { 3f64.sqrt() })
            .collect();
        NoisePool::new(sites, vec![false; 400], 400.0).apply(&mut sigma, 1);
        for (i, s) in sigma.iter().enumerate() {
            assert!((1.75..=2.25).contains(&(s * s)), "{i}: {}", s * s);
        }
    }

    #[test]
    fn rare_means_fewer_than_two_events_of_either_class_per_replicate() {
        assert!(rare(0, 256, 8) && rare(15, 256, 8) && rare(241, 256, 8) && rare(256, 256, 8));
        assert!(!rare(16, 256, 8) && !rare(240, 256, 8));
    }

    #[test]
    fn inactive_points_are_left_alone_and_lend_nothing() {
        let mut sites = plane(10);
        sites[0] = None;
        let mut sigma = vec![1.0f32; 100];
        sigma[0] = 100.0;
        NoisePool::new(sites, vec![true; 100], 100.0).apply(&mut sigma, 1);
        assert_eq!(sigma[0], 100.0);
        assert!(sigma[1..].iter().all(|&s| s == 1.0));
    }
}
