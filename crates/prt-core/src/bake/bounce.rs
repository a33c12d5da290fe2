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
//! A product sums hit by hit in stored order (replicate, then sample): deterministic.

use super::gather::{bary, PackedHit};
use super::gather_mesh::{GatherMesh, NONE};
use super::morton::morton_order;
use super::shard::PointDirect;
use super::solver::BounceRows;

/// `H` over the phase-1 results of every solve point, on the gather mesh.
pub(crate) struct BounceHits<'a> {
    pub results: &'a [PointDirect],
    pub gather: &'a GatherMesh,
    pub corner_points: &'a [[u32; 3]],
}

impl BounceHits<'_> {
    /// `out = (1/m_p) Σ_{hits} Σ_j w_j x_{q_j}` over `hits` (a part of point `p`'s hits).
    #[inline]
    pub fn gather_hits<T: Copy + Into<f64>>(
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
            add_interpolated(cp, w, x, ncols, out);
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

    fn gather<T: Copy + Into<f64>>(&self, p: usize, x: &[T], ncols: usize, out: &mut [f64]) {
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
        }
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

    fn gather<T: Copy + Into<f64>>(&self, i: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        let p = self.order[i] as usize;
        let d = &self.hits.results[p];
        out.fill(0.0);
        if d.hits.is_empty() || d.samples == 0 {
            return;
        }
        for h in &d.hits {
            let t = self.tris[h.tri as usize];
            let (u, v) = h.uv();
            let (cp, w) = if t[3] == NONE {
                ([t[0], t[1], t[2]], bary(u, v))
            } else {
                self.gather.descend(t[3], bary(u, v))
            };
            add_interpolated(cp, w, x, ncols, out);
        }
        scale(out, 1.0 / d.samples as f64);
    }
}

/// `out += Σ_j w_j x_{q_j}` over the points `q` a hit interpolates.
#[inline]
fn add_interpolated<T: Copy + Into<f64>>(
    q: [u32; 3],
    w: [f64; 3],
    x: &[T],
    ncols: usize,
    out: &mut [f64],
) {
    for (q, wq) in q.iter().zip(w) {
        if wq > 0.0 {
            let xq = &x[*q as usize * ncols..(*q as usize + 1) * ncols];
            for (o, xv) in out.iter_mut().zip(xq) {
                *o += wq * (*xv).into();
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
