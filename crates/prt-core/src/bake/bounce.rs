//! The bounce operator `H` of the interreflection solve, kept as the points' raw bounce hits.
//!
//! Row `p` of `H` is `(1/m_p) Σ_k Σ_j w_kj e_{q_kj}`: every occluded sample `k` of point `p`'s
//! `m_p` samples spreads its weight over the points `q_kj` it interpolates with barycentric
//! weights `w_kj` (the hit triangle's corners, or a refined leaf's, [`GatherMesh::locate`]).
//! Instead of storing those `(point, weight)` entries (three per hit, 24 bytes in f32), the bake
//! keeps each hit as a [`PackedHit`] (8 bytes) and interpolates at it on every product: the
//! memory of `H` is the memory of the hits, the solve reads `x` at the same points it would have
//! read from a sparse row. Row sums are exactly the occluded fractions `hits / m_p` (each hit's
//! weights sum to 1), so everything [`super::solver`] proves about `H` still holds.
//!
//! A product sums hit by hit in stored order (replicate, then sample): deterministic. The
//! weights are rounded to f32 (`2^-24` relative, below the `2^-17` of the quantised `(u, v)`),
//! so the solve may keep every hit located ([`MortonHits::locate_all`], 24 bytes per hit) where
//! memory allows, with the same result.

use super::gather::{bary, PackedHit};
use super::gather_mesh::{GatherMesh, NONE};
use super::morton::morton_order;
use super::shard::PointDirect;
use super::solver::{BounceRows, VectorElement};
use rayon::prelude::*;

/// `H` over the phase-1 results of every solve point, on the gather mesh.
pub(crate) struct BounceHits<'a> {
    pub results: &'a [PointDirect],
    pub gather: &'a GatherMesh,
    pub corner_points: &'a [[u32; 3]],
}

impl BounceHits<'_> {
    /// `out = (1/m_p) Σ_{hits} Σ_j w_j x_{q_j}` over `hits` (a part of point `p`'s hits).
    #[inline]
    pub fn gather_hits<T: VectorElement>(
        &self,
        p: usize,
        hits: &[PackedHit],
        x: &[T],
        ncols: usize,
        out: &mut [f64],
    ) {
        out.fill(0.0);
        let m = self.results[p].samples;
        if hits.is_empty() || m == 0 {
            return;
        }
        for h in hits {
            let (cp, w) = h.locate(self.gather, self.corner_points);
            add_entries(&cp, &w.map(|x| x as f32), x, ncols, out);
        }
        scale(out, 1.0 / m as f64);
    }
}

impl BounceRows for BounceHits<'_> {
    fn rows(&self) -> usize {
        self.results.len()
    }

    fn row_sum(&self, p: usize) -> f64 {
        let d = &self.results[p];
        if d.samples == 0 {
            0.0
        } else {
            d.hits.len() as f64 / d.samples as f64
        }
    }

    fn gather<T: VectorElement>(&self, p: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        self.gather_hits(p, &self.results[p].hits, x, ncols, out);
    }
}

/// `H` with its points renumbered along a Morton (Z-order) curve of their positions, for the
/// solve. Points that are close in space see nearly the same geometry, so consecutive rows read
/// `x` at nearby points; with `x` in the same order, those reads share cache lines and pages
/// instead of jumping across the whole vector (the asset's vertex order is arbitrary: subdivision
/// appends its new vertices at the end). Row `i` is point `order[i]`; a point's rank is its row.
pub(crate) struct MortonHits<'a> {
    hits: &'a BounceHits<'a>,
    order: Vec<u32>,
    rank: Vec<u32>,
    /// Per triangle: its corner points as ranks, and its quadtree root in `gather` (or
    /// `NONE`): one cache line read per hit instead of two.
    tris: Vec<[u32; 4]>,
    /// The gather mesh with its nodes' corners as ranks.
    gather: GatherMesh,
    /// Every hit located once ([`MortonHits::locate_all`]), or `None`: interpolate on the fly.
    located: Option<LocatedRows>,
}

/// The rows of `H` with every hit already located: per hit its three points (as ranks) and
/// their f32 weights, 24 bytes, in the hits' stored order. A product then reads one entry and
/// one row of `x` per point a hit interpolates, where the on-the-fly form also reads the hit,
/// its triangle and the refined quadtree, and divides for the barycentrics (measured on the
/// 104k-vertex armadillo: the whole solve 4.6 s on the fly, 2.8 s located). Both forms round the
/// weights to f32 and add every entry in the same order, so a solve gives the same bits
/// whichever form it runs on: the form may depend on the memory a machine has.
struct LocatedRows {
    /// Row `i`'s entries are `3 * start[i] .. 3 * start[i + 1]` (its hits' prefix sum).
    start: Vec<u64>,
    cols: Vec<u32>,
    weights: Vec<f32>,
}

/// Bytes of [`LocatedRows`] for `hits` hits over `rows` rows (the plan's estimate uses it too).
pub(crate) fn located_hits_bytes(rows: usize, hits: u64) -> u64 {
    8 * (rows as u64 + 1) + 24 * hits
}

impl<'a> MortonHits<'a> {
    /// Orders the points of `hits` by the Morton code of `position(p)` (deterministic).
    pub fn new(hits: &'a BounceHits<'a>, position: impl Fn(usize) -> glam::Vec3) -> Self {
        let np = hits.results.len();
        let order: Vec<u32> = morton_order(np, position)
            .into_iter()
            .map(|p| p as u32)
            .collect();
        let mut rank = vec![0u32; np];
        for (i, &p) in order.iter().enumerate() {
            rank[p as usize] = i as u32;
        }
        let tris = hits
            .corner_points
            .iter()
            .enumerate()
            .map(|(t, c)| {
                let r = c.map(|q| rank[q as usize]);
                [r[0], r[1], r[2], hits.gather.root_of(t as u32)]
            })
            .collect();
        let mut gather = hits.gather.clone();
        for n in &mut gather.nodes {
            n.corners = n.corners.map(|q| rank[q as usize]);
        }
        MortonHits {
            hits,
            order,
            rank,
            tris,
            gather,
            located: None,
        }
    }

    /// Bytes [`MortonHits::locate_all`] would take for these hits.
    pub fn located_bytes(&self) -> u64 {
        let hits: u64 = self.hits.results.iter().map(|d| d.hits.len() as u64).sum();
        located_hits_bytes(self.order.len(), hits)
    }

    /// Locates every hit once and keeps the result for the products, if that takes at most
    /// `budget` bytes ([`LocatedRows`]; the products' results do not change). Returns whether
    /// it did.
    pub fn locate_all(&mut self, budget: u64) -> bool {
        if self.located_bytes() > budget {
            return false;
        }
        let mut start = Vec::with_capacity(self.order.len() + 1);
        let mut total = 0u64;
        start.push(0);
        for &p in &self.order {
            total += self.hits.results[p as usize].hits.len() as u64;
            start.push(total);
        }
        let mut cols = vec![0u32; 3 * total as usize];
        let mut weights = vec![0f32; 3 * total as usize];
        // Split both arrays into the rows' disjoint parts, then fill the rows in parallel.
        let mut parts = Vec::with_capacity(self.order.len());
        let (mut c, mut w) = (&mut cols[..], &mut weights[..]);
        for i in 0..self.order.len() {
            let n = 3 * (start[i + 1] - start[i]) as usize;
            let (ci, cr) = std::mem::take(&mut c).split_at_mut(n);
            let (wi, wr) = std::mem::take(&mut w).split_at_mut(n);
            parts.push((i, ci, wi));
            (c, w) = (cr, wr);
        }
        parts.into_par_iter().for_each(|(i, ci, wi)| {
            let d = &self.hits.results[self.order[i] as usize];
            for (k, h) in d.hits.iter().enumerate() {
                let (q, wq) = self.locate(*h);
                ci[3 * k..3 * k + 3].copy_from_slice(&q);
                wi[3 * k..3 * k + 3].copy_from_slice(&wq);
            }
        });
        self.located = Some(LocatedRows {
            start,
            cols,
            weights,
        });
        true
    }

    /// The ranks a hit interpolates and their weights (rounded to f32).
    #[inline]
    fn locate(&self, h: PackedHit) -> ([u32; 3], [f32; 3]) {
        let t = self.tris[h.tri as usize];
        let (u, v) = h.uv();
        let (cp, w) = if t[3] == NONE {
            ([t[0], t[1], t[2]], bary(u, v))
        } else {
            self.gather.descend(t[3], bary(u, v))
        };
        (cp, w.map(|x| x as f32))
    }

    /// Row-ordered `ncols` values per point, point `p`'s from `row(p)`.
    pub fn gather_rows<'v>(&self, ncols: usize, row: impl Fn(usize) -> &'v [f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.order.len() * ncols);
        for &p in &self.order {
            out.extend_from_slice(row(p as usize));
        }
        out
    }

    /// Row `rank[p]` of `rows` (`ncols` interleaved columns) as point `p`'s.
    pub fn point_row<'v>(&self, rows: &'v [f64], ncols: usize, p: usize) -> &'v [f64] {
        let i = self.rank[p] as usize;
        &rows[i * ncols..(i + 1) * ncols]
    }
}

impl BounceRows for MortonHits<'_> {
    fn rows(&self) -> usize {
        self.order.len()
    }

    fn row_sum(&self, i: usize) -> f64 {
        self.hits.row_sum(self.order[i] as usize)
    }

    fn gather<T: VectorElement>(&self, i: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        let p = self.order[i] as usize;
        let d = &self.hits.results[p];
        out.fill(0.0);
        if d.hits.is_empty() || d.samples == 0 {
            return;
        }
        match &self.located {
            Some(r) => {
                let (s, e) = (3 * r.start[i] as usize, 3 * r.start[i + 1] as usize);
                add_entries(&r.cols[s..e], &r.weights[s..e], x, ncols, out);
            }
            None => {
                for h in &d.hits {
                    let (q, w) = self.locate(*h);
                    add_entries(&q, &w, x, ncols, out);
                }
            }
        }
        scale(out, 1.0 / d.samples as f64);
    }
}

/// `out += Σ_k w_k x_{q_k}` in entry order, summed in `T::Sum` (which `out` holds exactly
/// between calls): one loop for both forms of [`MortonHits`], a row at once or a hit at a time
/// (the same operations in the same order give the same bits). Specialised for the solve's block
/// widths (16, the bound's single column, 9) so the sum stays in registers.
#[inline]
fn add_entries<T: VectorElement>(q: &[u32], w: &[f32], x: &[T], ncols: usize, out: &mut [f64]) {
    #[inline(always)]
    fn fixed<T: VectorElement, const N: usize>(q: &[u32], w: &[f32], x: &[T], out: &mut [f64]) {
        let mut acc: [T::Sum; N] = std::array::from_fn(|k| T::sum_from_f64(out[k]));
        for (&q, &w) in q.iter().zip(w) {
            let xq: &[T; N] = x[q as usize * N..][..N].try_into().unwrap();
            for (a, &xv) in acc.iter_mut().zip(xq) {
                *a = T::add_weighted(*a, w, xv);
            }
        }
        for (o, a) in out.iter_mut().zip(acc) {
            *o = T::sum_to_f64(a);
        }
    }
    match ncols {
        16 => fixed::<T, 16>(q, w, x, out),
        1 => fixed::<T, 1>(q, w, x, out),
        9 => fixed::<T, 9>(q, w, x, out),
        _ => {
            for (&q, &w) in q.iter().zip(w) {
                let xq = &x[q as usize * ncols..(q as usize + 1) * ncols];
                for (o, &xv) in out.iter_mut().zip(xq) {
                    *o = T::sum_to_f64(T::add_weighted(T::sum_from_f64(*o), w, xv));
                }
            }
        }
    }
}

#[inline]
fn scale(out: &mut [f64], f: f64) {
    for o in out.iter_mut() {
        *o *= f;
    }
}
