//! A product of the bounce operator a block of rows at a time, its entries in column order.
//!
//! Row `i` of a product `H x` reads `x` at every point its hits interpolate. In Morton order
//! (`bounce/hits.rs`) neighbouring rows see nearly the same geometry, so they read largely the same
//! points: on the 416k-vertex armadillo of the README, the 512 rows of a block read 28% distinct
//! points among their entries (35% for 256 rows, 66% for 16). Row by row, those `x` rows come
//! back from memory again and again (the vector, 36 MB of f32 there, does not fit the cache). A
//! block's entries sorted by column read each distinct row of `x` once, while it is in cache,
//! and in increasing address order, which the hardware prefetcher follows; the block's sums
//! (512 rows of 16 f32, 32 KiB) stay in the first-level cache, and its entries with the sort's
//! second buffer (~1 MiB there) in the second. 512 rows beat 256 on that mesh (the solve 3.32
//! → 3.18 s, mean of three alternating runs: the products gain more than the sort loses);
//! 1024 rows gave the same solve, their sort no longer in cache.
//!
//! The order is canonical: every row adds its entries in order of column, and the entries of
//! one row and column (hits on triangles that share a point; 11% of the entries on that
//! armadillo) are merged first, their weights added in f32 in stored order, so the row adds
//! `(w_1 + w_2 + ...) x_q` once. That is a property of the row alone, whatever block holds it,
//! so the stored located form (sorted once, in blocks of [`BlockLayout::rows`]), the on-the-fly
//! form (located and sorted on every product, in smaller blocks that fit the cache) and a
//! single row give the same sums to the bit, in f32 or f64.
//!
//! An entry is a `u64`: the weight's f32 bits in the high half; in the low half the column (a
//! rank) shifted left by the block's row bits, the row within the block below it. A stable sort
//! on the column is then by column, then row, then stored order: entries to merge are adjacent.
//!
//! The accumulation is dispatched at run time to the widest vector instructions the CPU has
//! (AVX2 where present, through `pulp`: 16 f32 sums are two registers instead of four). It is
//! a separate multiply and add per term either way, never a fused one, so every CPU computes
//! the same bits.

use crate::bake::solve::rows::VectorElement;

/// One entry of a block (see the module docs).
pub(crate) type Entry = u64;

/// The packing of a block's entries (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BlockLayout {
    /// Bits of the row within a block: 9 (512 rows), fewer where the column needs more than 23.
    row_bits: u32,
    /// Bits of a packed key in use (column and row).
    key_bits: u32,
}

/// The entry of packed key `key` (column and row) with weight `w`.
#[inline(always)]
fn with_weight(key: u32, w: f32) -> Entry {
    u64::from(key) | u64::from(w.to_bits()) << 32
}

/// The weight of an entry.
#[inline(always)]
fn weight(e: Entry) -> f32 {
    f32::from_bits((e >> 32) as u32)
}

/// Bits per digit of [`BlockLayout::sort_merge`]'s radix sort (two passes up to 4M columns).
const DIGIT: u32 = 11;

impl BlockLayout {
    /// The layout for an operator of `rows` rows (and as many columns).
    pub fn new(rows: usize) -> Self {
        let col_bits = usize::BITS - rows.saturating_sub(1).leading_zeros();
        let row_bits = 9u32.min(32u32.saturating_sub(col_bits));
        BlockLayout {
            row_bits,
            key_bits: col_bits + row_bits,
        }
    }

    /// Rows per block.
    pub fn rows(&self) -> usize {
        1 << self.row_bits
    }

    /// The entry of column `col` in row `row` of a block, with weight `w`.
    #[inline]
    pub fn entry(&self, col: u32, row: usize, w: f32) -> Entry {
        debug_assert!(row < self.rows());
        with_weight((col << self.row_bits) | row as u32, w)
    }

    /// Column, row and weight of an entry.
    #[inline(always)]
    fn unpack(&self, e: Entry) -> (usize, usize, f32) {
        let key = e as u32;
        (
            (key >> self.row_bits) as usize,
            (key & ((1 << self.row_bits) - 1)) as usize,
            weight(e),
        )
    }

    #[inline(always)]
    fn column(&self, e: Entry) -> u32 {
        e as u32 >> self.row_bits
    }

    /// Sorts `e` stably by column and merges the entries of one row and column; returns the
    /// merged length (`e[..len]` holds the result). Given in row order (rows ascending, each in
    /// stored order), that is the canonical order of the module docs. An LSD radix sort on the
    /// column (every digit's histogram from one read; a pass is skipped where one digit value
    /// holds every entry), with `scratch` as its second buffer; insertion sort for a few entries.
    pub fn sort_merge(&self, e: &mut [Entry], scratch: &mut Vec<Entry>) -> usize {
        let n = e.len();
        if n <= 32 {
            for i in 1..n {
                let ei = e[i];
                let mut j = i;
                while j > 0 && self.column(e[j - 1]) > self.column(ei) {
                    e[j] = e[j - 1];
                    j -= 1;
                }
                e[j] = ei;
            }
        } else {
            self.radix_sort(e, scratch);
        }
        // Merge: equal keys (column and row) are adjacent, in stored order.
        let mut len = 0;
        for i in 0..n {
            let k = e[i];
            if len > 0 && e[len - 1] as u32 == k as u32 {
                e[len - 1] = with_weight(k as u32, weight(e[len - 1]) + weight(k));
            } else {
                e[len] = k;
                len += 1;
            }
        }
        len
    }

    fn radix_sort(&self, e: &mut [Entry], scratch: &mut Vec<Entry>) {
        const MASK: u32 = (1 << DIGIT) - 1;
        let n = e.len();
        let col_bits = self.key_bits - self.row_bits;
        let digits = col_bits.div_ceil(DIGIT) as usize; // at most 3 (32-bit keys)
        let digit =
            |k: Entry, d: usize| ((k as u32 >> (self.row_bits + d as u32 * DIGIT)) & MASK) as usize;
        let mut count = [[0u32; 1 << DIGIT]; 3];
        for &k in e.iter() {
            for (d, c) in count.iter_mut().enumerate().take(digits) {
                c[digit(k, d)] += 1;
            }
        }
        scratch.resize(n, 0);
        let mut in_scratch = false; // where the entries are now
        for (d, c) in count.iter_mut().enumerate().take(digits) {
            if c.iter().any(|&m| m as usize == n) {
                continue; // one digit value throughout: the pass would copy
            }
            let mut next = 0u32;
            for m in c.iter_mut() {
                (*m, next) = (next, next + *m);
            }
            let (src, dst): (&[Entry], &mut [Entry]) = if in_scratch {
                (scratch, e)
            } else {
                (e, scratch)
            };
            for &k in src {
                let at = &mut c[digit(k, d)];
                dst[*at as usize] = k;
                *at += 1;
            }
            in_scratch = !in_scratch;
        }
        if in_scratch {
            e.copy_from_slice(scratch);
        }
    }

    /// `acc[row * ncols + k] += w x[col * ncols + k]` over the entries, in their order, in
    /// `T::Sum` (specialised for the solve's block widths 16, 9 and 1, the sums in registers
    /// per entry; vectorised for the CPU at run time: see the module docs).
    #[inline]
    pub fn accumulate<T: VectorElement>(
        &self,
        e: &[Entry],
        x: &[T],
        ncols: usize,
        acc: &mut [T::Sum],
    ) {
        pulp::Arch::new().dispatch(Accumulate {
            l: self,
            e,
            x,
            ncols,
            acc,
        })
    }
}

/// [`BlockLayout::accumulate`] as an operation `pulp` compiles for each instruction set (it is
/// inlined into a function with that target's features).
struct Accumulate<'a, T: VectorElement> {
    l: &'a BlockLayout,
    e: &'a [Entry],
    x: &'a [T],
    ncols: usize,
    acc: &'a mut [T::Sum],
}

impl<T: VectorElement> pulp::WithSimd for Accumulate<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        #[inline(always)]
        fn fixed<T: VectorElement, const N: usize>(
            l: &BlockLayout,
            e: &[Entry],
            x: &[T],
            acc: &mut [T::Sum],
        ) {
            for &e in e {
                let (q, r, w) = l.unpack(e);
                let xq: &[T; N] = x[q * N..][..N].try_into().unwrap();
                let a: &mut [T::Sum; N] = (&mut acc[r * N..][..N]).try_into().unwrap();
                // Through a local copy: the sums then stay in vector registers (updating `a`
                // in place compiled to scalar loads and stores, 2.5x slower).
                let mut v = *a;
                for k in 0..N {
                    v[k] = T::add_weighted(v[k], w, xq[k]);
                }
                *a = v;
            }
        }
        let Accumulate {
            l,
            e,
            x,
            ncols,
            acc,
        } = self;
        match ncols {
            16 => fixed::<T, 16>(l, e, x, acc),
            9 => fixed::<T, 9>(l, e, x, acc),
            1 => fixed::<T, 1>(l, e, x, acc),
            _ => {
                for &e in e {
                    let (q, r, w) = l.unpack(e);
                    let a = &mut acc[r * ncols..(r + 1) * ncols];
                    for (a, &xv) in a.iter_mut().zip(&x[q * ncols..(q + 1) * ncols]) {
                        *a = T::add_weighted(*a, w, xv);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_packs_column_row_and_weight() {
        let l = BlockLayout::new(416_002);
        assert_eq!(l.rows(), 512);
        assert_eq!(l.unpack(l.entry(416_001, 511, 0.3)), (416_001, 511, 0.3));
        // 2^24 columns leave 8 row bits, 2^26 leave 6; 2^32 leave none (a block is a row).
        assert_eq!(BlockLayout::new(1 << 24).rows(), 256);
        assert_eq!(BlockLayout::new(1 << 26).rows(), 64);
        assert_eq!(BlockLayout::new(1 << 32).rows(), 1);
        assert_eq!(BlockLayout::new(1).rows(), 512);
        let l = BlockLayout::new(1 << 32);
        assert_eq!(
            l.unpack(l.entry(u32::MAX, 0, -1.5)),
            (u32::MAX as usize, 0, -1.5)
        );
    }

    /// The oracle of [`BlockLayout::sort_merge`]: the std library's stable sort by column of
    /// entries given in row order, then each run of one key merged, weights added in order.
    fn sorted_and_merged(l: &BlockLayout, e: &[Entry]) -> Vec<Entry> {
        let mut want = e.to_vec();
        want.sort_by_key(|&k| l.column(k));
        let mut out: Vec<Entry> = Vec::new();
        for k in want {
            match out.last_mut() {
                Some(last) if *last as u32 == k as u32 => {
                    let w = f32::from_bits((*last >> 32) as u32) + f32::from_bits((k >> 32) as u32);
                    *last = u64::from(k as u32) | u64::from(w.to_bits()) << 32;
                }
                _ => out.push(k),
            }
        }
        out
    }

    #[test]
    fn the_sort_is_stable_by_column_and_merges_each_rows_ties_in_order() {
        // Pseudo-random entries with many ties, weights that round differently in another
        // order (0.1 + i/7): equal to the bit to the oracle. Column ranges of one, two and
        // three radix digits, the last with 32-bit keys (the weight bits must not sort).
        for (cols, rows) in [
            (50usize, 512usize),
            (3000, 512),
            (1 << 24, 256),
            (1 << 32, 1),
        ] {
            let l = BlockLayout::new(cols);
            for n in [0, 1, 5, 32, 33, 1000, 20_000] {
                let mut state = 12345u64 + n as u64;
                let mut next = move || {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    state >> 16
                };
                // Columns drawn from 60 values spread over the range, so rows repeat them.
                let spread = (cols as u64 / 60).max(1);
                let mut e: Vec<Entry> = (0..n)
                    .map(|i| {
                        let col = ((next() % 60 * spread) % cols as u64) as u32;
                        let row = (next() % rows as u64) as usize;
                        l.entry(col, row, 0.1 + i as f32 / 7.0)
                    })
                    .collect();
                // Given in row order (what the products pass), stored order within a row.
                e.sort_by_key(|&k| l.unpack(k).1);
                let want = sorted_and_merged(&l, &e);
                let len = l.sort_merge(&mut e, &mut Vec::new());
                assert_eq!(&e[..len], &want[..], "{cols} columns, n = {n}");
                if n >= 1000 {
                    assert!(len < n, "no ties merged: the test lost its point");
                }
            }
        }
    }

    #[test]
    fn accumulating_a_block_sums_each_row_in_entry_order() {
        // Two rows of 16 columns over 3 points: acc[r] = Σ w x[col], in f32 for f32 x, against
        // the same sums written out (the same operations in the same order: exact equality).
        let l = BlockLayout::new(3);
        let x: Vec<f32> = (0..48).map(|i| (i as f32 * 0.37).sin()).collect();
        let w = [0.25f32, 0.5, 0.125, 1.0 / 3.0];
        let e = [
            l.entry(2, 1, w[0]),
            l.entry(0, 0, w[1]),
            l.entry(2, 0, w[2]),
            l.entry(1, 1, w[3]),
        ];
        let mut acc = vec![0f32; 32];
        l.accumulate(&e, &x, 16, &mut acc);
        for k in 0..16 {
            assert_eq!(acc[k], 0.0 + 0.5 * x[k] + 0.125 * x[32 + k]);
            assert_eq!(
                acc[16 + k],
                0.0 + 0.25 * x[32 + k] + (1.0 / 3.0) * x[16 + k]
            );
        }
        // The generic width gives the same as the specialised one.
        let mut acc7 = vec![0f32; 14];
        let x7: Vec<f32> = (0..21).map(|i| i as f32 * 0.1).collect();
        l.accumulate(&e, &x7, 7, &mut acc7);
        assert_eq!(acc7[0], 0.0 + 0.5 * x7[0] + 0.125 * x7[14]);
        assert_eq!(
            acc7[7 + 6],
            0.0 + 0.25 * x7[14 + 6] + (1.0 / 3.0) * x7[7 + 6]
        );
    }
}
