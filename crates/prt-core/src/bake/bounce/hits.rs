//! The bounce operator `H` of the interreflection solve, kept as the points' raw bounce hits.
//!
//! Row `p` of `H` is `(1/m_p) Σ_k Σ_j w_kj e_{q_kj}`: every occluded sample `k` of point `p`'s
//! `m_p` samples spreads its weight over the points `q_kj` it interpolates with barycentric
//! weights `w_kj` (the hit triangle's corners, or a refined leaf's, [`GatherMesh::locate`]).
//! Instead of storing those `(point, weight)` entries (three per hit, 24 bytes in f32), the bake
//! keeps each hit as a [`PackedHit`] (8 bytes) and interpolates at it on every product: the
//! memory of `H` is the memory of the hits, the solve reads `x` at the same points it would have
//! read from a sparse row. Row sums are exactly the occluded fractions `hits / m_p` (each hit's
//! weights sum to 1), so everything [`crate::bake::solve`] proves about `H` still holds.
//!
//! The solve's form, [`MortonHits`], adds a row's entries in a canonical order, by column,
//! the entries of one column merged first (their weights added in stored order: replicate,
//! then sample, then corner), a block of rows at a time (`bounce/block_product.rs`): deterministic,
//! and the same whether the entries were located once or are located on the fly. The weights are rounded to f32 (`2^-24` relative, below the `2^-17`
//! of the quantised `(u, v)`), so the solve may keep every hit located
//! ([`MortonHits::locate_all`], 24 bytes per hit) where memory allows, with the same result.

use crate::bake::bounce::block_product::{BlockLayout, Entry};
use crate::bake::gather::bary::bary;
use crate::bake::gather::hit::PackedHit;
use crate::bake::gather::mesh::{GatherMesh, Node, NONE};
use crate::bake::pass::direct::PointDirect;
use crate::bake::points::morton::morton_order;
use crate::bake::solve::rows::{BounceRows, VectorElement};
use rayon::prelude::*;
use std::cell::RefCell;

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
    /// How a product's blocks of rows pack their entries (`bounce/block_product.rs`).
    layout: BlockLayout,
}

/// The rows of `H` with every hit already located: per hit its three points (as ranks) and
/// their f32 weights, 24 bytes, each block's entries sorted and merged in the canonical order
/// (`bounce/block_product.rs`). A product then reads one entry and one row of `x` per point a hit
/// interpolates, where the on-the-fly form also reads the hit, its triangle and the refined
/// quadtree, divides for the barycentrics and sorts (the solve of the 416k-vertex armadillo:
/// 9.3 s on the fly, 3.9 s located). Both forms round the weights to f32 and add every row's
/// entries in the same order, so a solve gives the same bits whichever form it runs on: the
/// form may depend on the memory a machine has.
struct LocatedRows {
    /// Row `i`'s hits are `start[i] .. start[i + 1]` (a prefix sum), so the block of rows
    /// `a..b` starts at entry `3 * start[a]`.
    start: Vec<u64>,
    /// Per block, its entries after merging (at most `3 * (start[b] - start[a])`).
    len: Vec<usize>,
    /// The entries ([`BlockLayout::entry`]). A product streams through them in order, so they
    /// lie on normal pages, unlike the vectors it reads at random (`solve/line_aligned.rs`): on the
    /// 2-core VM of the README the products took as long either way, while writing fresh
    /// huge pages for the first time cost 2.5x as much as normal pages (memory the host has
    /// taken back: 0.75-1.1 s per GiB against 0.3 s), 0.2 s of locating at 416k.
    entries: Vec<Entry>,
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
        // Only the nodes (`tris` holds the roots; the hidden points, ~100 bytes each, are not
        // needed to locate a hit).
        let gather = GatherMesh {
            root: Vec::new(),
            nodes: (hits.gather.nodes.iter())
                .map(|n| Node {
                    corners: n.corners.map(|q| rank[q as usize]),
                    ..*n
                })
                .collect(),
            hidden: Vec::new(),
        };
        MortonHits {
            hits,
            order,
            rank,
            tris,
            gather,
            located: None,
            layout: BlockLayout::new(np),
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
        let n = self.order.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut total = 0u64;
        start.push(0);
        for &p in &self.order {
            total += self.hits.results[p as usize].hits.len() as u64;
            start.push(total);
        }
        let mut entries = vec![0; 3 * total as usize];
        // Split the array into the blocks' disjoint parts, then fill the blocks in parallel.
        let rows = self.layout.rows();
        let mut parts = Vec::with_capacity(n.div_ceil(rows));
        let mut c = &mut entries[..];
        for first in (0..n).step_by(rows) {
            let last = (first + rows).min(n);
            let len = 3 * (start[last] - start[first]) as usize;
            let (cb, cr) = std::mem::take(&mut c).split_at_mut(len);
            parts.push((first..last, cb));
            c = cr;
        }
        let len = parts
            .into_par_iter()
            .map_init(Vec::new, |scratch, (block, cb)| {
                let mut at = 0;
                for i in block.clone() {
                    at += self.locate_row(i, i - block.start, &mut cb[at..]);
                }
                self.layout.sort_merge(cb, scratch)
            })
            .collect();
        self.located = Some(LocatedRows {
            start,
            len,
            entries,
        });
        true
    }

    /// Writes the entries of row `i` (row `r` of its block) in stored order to the start of
    /// `e`; returns how many it wrote.
    #[inline]
    fn locate_row(&self, i: usize, r: usize, e: &mut [Entry]) -> usize {
        let d = &self.hits.results[self.order[i] as usize];
        // A hit's triangle is a random read of `tris` (cache and TLB misses): read a batch of
        // them first, in a loop without branches, so the misses overlap instead of waiting
        // behind the data-dependent branches of the quadtree descent.
        const BATCH: usize = 32;
        let mut at = 0;
        for hs in d.hits.chunks(BATCH) {
            let mut t = [[0u32; 4]; BATCH];
            for (tk, h) in t.iter_mut().zip(hs) {
                *tk = self.tris[h.tri as usize];
            }
            for (h, t) in hs.iter().zip(&t) {
                let (q, wq) = self.locate(*t, *h);
                for j in 0..3 {
                    e[at + j] = self.layout.entry(q[j], r, wq[j]);
                }
                at += 3;
            }
        }
        at
    }

    /// The block product of rows `first..first + out.len() / ncols` on the fly: the rows'
    /// hits located into a buffer and sorted in sub-blocks of about `SUB_BLOCK` entries (they
    /// stay in cache), then added (see `bounce/block_product.rs`).
    fn gather_on_the_fly<T: VectorElement>(
        &self,
        first: usize,
        x: &[T],
        ncols: usize,
        acc: &mut [T::Sum],
    ) {
        const SUB_BLOCK: usize = 1 << 14;
        thread_local! {
            static BUFFERS: RefCell<(Vec<Entry>, Vec<Entry>)> =
                const { RefCell::new((Vec::new(), Vec::new())) };
        }
        let rows = acc.len() / ncols;
        BUFFERS.with_borrow_mut(|(e, scratch)| {
            let mut r0 = 0;
            while r0 < rows {
                // Rows r0..r1: at least one, then while the buffer holds under SUB_BLOCK.
                let (mut r1, mut len) = (r0, 0);
                while r1 < rows && (r1 == r0 || len < SUB_BLOCK) {
                    len += 3 * self.hits.results[self.order[first + r1] as usize]
                        .hits
                        .len();
                    r1 += 1;
                }
                e.resize(len, 0);
                let mut at = 0;
                for r in r0..r1 {
                    at += self.locate_row(first + r, r, &mut e[at..]);
                }
                let merged = self.layout.sort_merge(e, scratch);
                self.layout.accumulate(&e[..merged], x, ncols, acc);
                r0 = r1;
            }
        });
    }

    /// The ranks a hit on the triangle of entry `t` (of `tris`) interpolates, and their
    /// weights (rounded to f32).
    #[inline]
    fn locate(&self, t: [u32; 4], h: PackedHit) -> ([u32; 3], [f32; 3]) {
        let (u, v) = h.uv();
        let (cp, w) = if t[3] == NONE {
            ([t[0], t[1], t[2]], bary(u, v))
        } else {
            self.gather.descend(t[3], bary(u, v))
        };
        (cp, w.map(|x| x as f32))
    }

    /// Row-ordered `ncols` values per point, point `p`'s from `row(p)`.
    pub fn gather_rows<'v>(
        &self,
        ncols: usize,
        row: impl Fn(usize) -> &'v [f64] + Sync,
    ) -> Vec<f64> {
        const ROWS: usize = 4096;
        let mut out = vec![0.0; self.order.len() * ncols];
        (out.par_chunks_mut(ROWS * ncols))
            .zip(self.order.par_chunks(ROWS))
            .for_each(|(o, ps)| {
                for (o, &p) in o.chunks_exact_mut(ncols).zip(ps) {
                    o.copy_from_slice(row(p as usize));
                }
            });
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
        // One row in canonical order: the same as in its block (`bounce/block_product.rs`).
        let mut acc = vec![T::sum_from_f64(0.0); ncols];
        self.gather_on_the_fly(i, x, ncols, &mut acc);
        self.finish_rows::<T>(i, ncols, &acc, out);
    }

    fn block_rows(&self) -> usize {
        self.layout.rows()
    }

    fn gather_block<T: VectorElement>(&self, first: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        let rows = out.len() / ncols;
        let mut acc = vec![T::sum_from_f64(0.0); rows * ncols];
        match &self.located {
            Some(r) if first % self.layout.rows() == 0 => {
                let s = 3 * r.start[first] as usize;
                let e = &r.entries[s..s + r.len[first / self.layout.rows()]];
                self.layout.accumulate(e, x, ncols, &mut acc);
            }
            _ => self.gather_on_the_fly(first, x, ncols, &mut acc),
        }
        self.finish_rows::<T>(first, ncols, &acc, out);
    }
}

impl MortonHits<'_> {
    /// `out` (`ncols` per row) of rows `first..` from their sums `acc`: `1/m_p` times the sum,
    /// 0 for a point without hits or samples.
    fn finish_rows<T: VectorElement>(
        &self,
        first: usize,
        ncols: usize,
        acc: &[T::Sum],
        out: &mut [f64],
    ) {
        for (r, (o, a)) in out.chunks_mut(ncols).zip(acc.chunks(ncols)).enumerate() {
            let d = &self.hits.results[self.order[first + r] as usize];
            if d.hits.is_empty() || d.samples == 0 {
                o.fill(0.0);
            } else {
                for (o, &a) in o.iter_mut().zip(a) {
                    *o = T::sum_to_f64(a);
                }
                scale(o, 1.0 / d.samples as f64);
            }
        }
    }
}

/// `out += Σ_k w_k x_{q_k}` in entry order, summed in `T::Sum` (which `out` holds exactly
/// between calls), for [`BounceHits`] (a hit at a time, in stored order). Specialised for the
/// solve's block widths (16, the bound's single column, 9) so the sum stays in registers.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic operator: `np` points on a line, triangles over random points, every point
    /// with a random number of hits (none for some, no samples for one), enough per block of
    /// 512 rows that the on-the-fly form splits blocks into several sorted sub-blocks.
    fn synthetic(np: usize) -> (Vec<PointDirect>, Vec<[u32; 3]>) {
        let mut state = 99u64;
        let mut next = move |n: usize| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as usize) % n
        };
        let tris: Vec<[u32; 3]> = (0..500)
            .map(|_| [next(np) as u32, next(np) as u32, next(np) as u32])
            .collect();
        let results = (0..np)
            .map(|p| {
                let hits = if p % 7 == 3 { 0 } else { next(300) };
                PointDirect {
                    hits: (0..hits)
                        .map(|_| PackedHit {
                            tri: next(500) as u32,
                            uv: (next(30000) | next(30000) << 16) as u32,
                        })
                        .collect(),
                    samples: if p == 10 { 0 } else { 400 },
                    ..Default::default()
                }
            })
            .collect();
        (results, tris)
    }

    #[test]
    fn block_products_equal_the_canonical_row_sums_located_or_not() {
        let np = 1300; // two full blocks of 512 rows and a partial one
        let (results, tris) = synthetic(np);
        let gather = GatherMesh::default();
        let hits = BounceHits {
            results: &results,
            gather: &gather,
            corner_points: &tris,
        };
        let mut located = MortonHits::new(&hits, |p| glam::Vec3::new(p as f32, 0.0, 0.0));
        let on_the_fly = MortonHits::new(&hits, |p| glam::Vec3::new(p as f32, 0.0, 0.0));
        assert!(located.locate_all(u64::MAX));
        let nc = 16;
        let x: Vec<f32> = (0..np * nc).map(|i| (i as f32 * 0.731).sin()).collect();
        let product = |h: &MortonHits| {
            let rows = h.block_rows();
            let mut out = vec![0.0; np * nc];
            for (b, o) in out.chunks_mut(rows * nc).enumerate() {
                h.gather_block(b * rows, &x, nc, o);
            }
            out
        };
        let (a, b) = (product(&located), product(&on_the_fly));
        // The oracle: each row's entries sorted by column (stable), the weights of one column
        // added in stored order, summed in f32 in that order, times 1/m; the same operations
        // as the block forms, so equal to the bit.
        for i in 0..np {
            let d = &results[located.order[i] as usize];
            let mut e: Vec<(u32, f32)> = Vec::new();
            for h in &d.hits {
                let (q, w) = located.locate(located.tris[h.tri as usize], *h);
                e.extend(q.into_iter().zip(w));
            }
            e.sort_by_key(|p| p.0);
            let mut merged: Vec<(u32, f32)> = Vec::new();
            for (q, w) in e {
                match merged.last_mut() {
                    Some(last) if last.0 == q => last.1 += w,
                    _ => merged.push((q, w)),
                }
            }
            let e = merged;
            let mut single = vec![0.0; nc];
            located.gather(i, &x, nc, &mut single);
            for k in 0..nc {
                let want = if d.hits.is_empty() || d.samples == 0 {
                    0.0
                } else {
                    let s = e
                        .iter()
                        .fold(0f32, |s, &(q, w)| s + w * x[q as usize * nc + k]);
                    f64::from(s) * (1.0 / d.samples as f64)
                };
                assert_eq!(a[i * nc + k].to_bits(), want.to_bits(), "row {i} col {k}");
                assert_eq!(b[i * nc + k].to_bits(), want.to_bits(), "row {i} col {k}");
                assert_eq!(single[k].to_bits(), want.to_bits(), "row {i} col {k}");
            }
        }
        // And the product is H x: against the point-order form (stored order, f64 sums), to
        // the f32 rounding of ~450 terms.
        let mut row = vec![0.0; nc];
        for i in 0..np {
            hits.gather(located.order[i] as usize, &x, nc, &mut row);
            for k in 0..nc {
                assert!((a[i * nc + k] - row[k]).abs() <= 1e-5, "row {i}");
            }
        }
    }
}
