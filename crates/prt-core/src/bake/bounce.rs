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
    /// Orders the points of `hits` by the Morton code of `position(p)` (ties by index: the
    /// order, hence the solve, is deterministic).
    pub fn new(hits: &'a BounceHits<'a>, position: impl Fn(usize) -> glam::Vec3 + Sync) -> Self {
        let np = hits.results.len();
        let pos: Vec<glam::Vec3> = (0..np).map(&position).collect();
        let (lo, hi) = pos.iter().fold(
            (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let extent = (hi - lo).max_element().max(f32::MIN_POSITIVE);
        let mut keyed: Vec<(u64, u32)> = pos
            .iter()
            .enumerate()
            .map(|(p, x)| (morton3(((*x - lo) / extent).to_array()), p as u32))
            .collect();
        keyed.sort_unstable();
        let order: Vec<u32> = keyed.into_iter().map(|(_, p)| p).collect();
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

/// The 63-bit Morton code of a point of the unit cube (21 bits per axis, x lowest).
fn morton3(p: [f32; 3]) -> u64 {
    fn spread(v: u64) -> u64 {
        // Moves bit k of a 21-bit value to bit 3k.
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let q = |c: f32| ((c.clamp(0.0, 1.0) * 2_097_151.0) as u64).min(2_097_151);
    spread(q(p[0])) | spread(q(p[1])) << 1 | spread(q(p[2])) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_code_interleaves_the_axes() {
        assert_eq!(morton3([0.0; 3]), 0);
        // The top bit of x, y and z: bits 60, 61 and 62.
        let half = 1_048_576.0 / 2_097_151.0;
        assert_eq!(morton3([half, 0.0, 0.0]), 1 << 60);
        assert_eq!(morton3([0.0, half, 0.0]), 1 << 61);
        assert_eq!(morton3([0.0, 0.0, half]), 1 << 62);
        assert_eq!(morton3([1.0; 3]), (1 << 63) - 1);
    }
}
