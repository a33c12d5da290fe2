//! A product of the bounce operator a block of rows at a time, its entries in column order.
//!
//! Row `i` of a product `H x` reads `x` at every point its hits interpolate. In Morton order
//! (`bounce.rs`) neighbouring rows see nearly the same geometry, so they read largely the same
//! points: on the 416k-vertex armadillo of the README, the 256 rows of a block read 35% distinct
//! points among their entries (66% for 16 rows). Row by row, those `x` rows come back from
//! memory again and again (the vector, 36 MB of f32 there, does not fit the cache). A block's
//! entries sorted by column read each distinct row of `x` once, while it is in cache, and in
//! increasing address order, which the hardware prefetcher follows; the block's sums (256 rows
//! of 16 columns) stay in the first-level cache.
//!
//! The order is canonical: every row adds its entries in order of column, ties in their stored
//! order. That is a property of the row alone, whatever block holds it, so the stored located
//! form (sorted once, in blocks of [`BlockLayout::rows`]), the on-the-fly form (located and
//! sorted on every product, in smaller blocks that fit the cache) and a single row give the same
//! sums to the bit, in f32 or f64.
//!
//! An entry is a `u32`: the column (a rank) shifted left by the block's row bits, the row within
//! the block below it. A stable sort of the packed entries is then by column, then row, then
//! stored order: exactly the canonical order of every row.

use super::solver::VectorElement;

/// The second buffers of [`BlockLayout::sort`] (entries and weights packed in a `u64`).
pub(crate) type SortScratch = (Vec<u64>, Vec<u64>);

/// The packing of a block's entries (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BlockLayout {
    /// Bits of the row within a block: 8 (256 rows), fewer where the column needs more than 24.
    row_bits: u32,
    /// Bits of a packed entry in use (column and row).
    key_bits: u32,
}

impl BlockLayout {
    /// The layout for an operator of `rows` rows (and as many columns).
    pub fn new(rows: usize) -> Self {
        let col_bits = usize::BITS - rows.saturating_sub(1).leading_zeros();
        let row_bits = 8u32.min(32u32.saturating_sub(col_bits));
        BlockLayout {
            row_bits,
            key_bits: col_bits + row_bits,
        }
    }

    /// Rows per block.
    pub fn rows(&self) -> usize {
        1 << self.row_bits
    }

    /// The entry of column `col` in row `row` of a block.
    #[inline]
    pub fn pack(&self, col: u32, row: usize) -> u32 {
        debug_assert!(row < self.rows());
        (col << self.row_bits) | row as u32
    }

    #[inline(always)]
    fn unpack(&self, e: u32) -> (usize, usize) {
        (
            (e >> self.row_bits) as usize,
            (e & ((1 << self.row_bits) - 1)) as usize,
        )
    }

    /// Sorts `(entries, weights)` stably by column. Given in row order (rows ascending, each
    /// in stored order), that is the canonical order: by column, then row, then stored order.
    /// An LSD radix sort on the column (11-bit digits, two passes up to 4M columns) over the
    /// pairs packed in a `u64`, with `scratch` as its buffers; insertion sort for a few entries.
    pub fn sort(&self, e: &mut [u32], w: &mut [f32], scratch: &mut SortScratch) {
        let n = e.len();
        if n <= 32 {
            for i in 1..n {
                let (ei, wi) = (e[i], w[i]);
                let mut j = i;
                while j > 0 && e[j - 1] >> self.row_bits > ei >> self.row_bits {
                    e[j] = e[j - 1];
                    w[j] = w[j - 1];
                    j -= 1;
                }
                e[j] = ei;
                w[j] = wi;
            }
            return;
        }
        const DIGIT: u32 = 11;
        const MASK: u64 = (1 << DIGIT) - 1;
        let (src, dst) = scratch;
        src.clear();
        src.extend(
            e.iter()
                .zip(w.iter())
                .map(|(&e, &w)| u64::from(e) | u64::from(w.to_bits()) << 32),
        );
        dst.resize(n, 0);
        let col_bits = self.key_bits - self.row_bits;
        let mut shift = self.row_bits;
        while shift < self.row_bits + col_bits {
            let mut count = [0usize; 1 << DIGIT];
            for &k in src.iter() {
                count[((k >> shift) & MASK) as usize] += 1;
            }
            if count.iter().all(|&c| c == 0 || c == n) {
                shift += DIGIT; // one digit value throughout: the pass would copy
                continue;
            }
            let mut next = 0;
            for c in count.iter_mut() {
                (*c, next) = (next, next + *c);
            }
            for &k in src.iter() {
                let d = &mut count[((k >> shift) & MASK) as usize];
                dst[*d] = k;
                *d += 1;
            }
            std::mem::swap(src, dst);
            shift += DIGIT;
        }
        for ((e, w), &k) in e.iter_mut().zip(w.iter_mut()).zip(src.iter()) {
            *e = k as u32;
            *w = f32::from_bits((k >> 32) as u32);
        }
    }

    /// `acc[row * ncols + k] += w x[col * ncols + k]` over the packed entries, in their order,
    /// in `T::Sum` (specialised for the solve's block widths 16, 9 and 1, the sums in registers
    /// per entry).
    #[inline]
    pub fn accumulate<T: VectorElement>(
        &self,
        e: &[u32],
        w: &[f32],
        x: &[T],
        ncols: usize,
        acc: &mut [T::Sum],
    ) {
        #[inline(always)]
        fn fixed<T: VectorElement, const N: usize>(
            l: &BlockLayout,
            e: &[u32],
            w: &[f32],
            x: &[T],
            acc: &mut [T::Sum],
        ) {
            for (&e, &w) in e.iter().zip(w) {
                let (q, r) = l.unpack(e);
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
        match ncols {
            16 => fixed::<T, 16>(self, e, w, x, acc),
            9 => fixed::<T, 9>(self, e, w, x, acc),
            1 => fixed::<T, 1>(self, e, w, x, acc),
            _ => {
                for (&e, &w) in e.iter().zip(w) {
                    let (q, r) = self.unpack(e);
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
    fn the_layout_packs_column_and_row_and_fits_32_bits() {
        let l = BlockLayout::new(416_002);
        assert_eq!(l.rows(), 256);
        assert_eq!(l.unpack(l.pack(416_001, 255)), (416_001, 255));
        // 2^26 columns leave 6 row bits; 2^32 leave none (a block is a row).
        assert_eq!(BlockLayout::new(1 << 26).rows(), 64);
        assert_eq!(BlockLayout::new(1 << 32).rows(), 1);
        assert_eq!(BlockLayout::new(1).rows(), 256);
    }

    #[test]
    fn the_sort_is_stable_and_by_column_then_row() {
        // Pseudo-random entries with many ties (columns < 50, rows < 256), weights numbering
        // the stored order: the result must be the stable sort of the std library.
        let l = BlockLayout::new(50);
        for n in [0, 1, 5, 32, 33, 1000, 20_000] {
            let mut state = 12345u64 + n as u64;
            let mut next = move || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 33) as usize
            };
            let mut e: Vec<u32> = (0..n)
                .map(|_| l.pack((next() % 50) as u32, next() % 256))
                .collect();
            let mut w: Vec<f32> = (0..n).map(|i| i as f32).collect();
            let mut want: Vec<(u32, f32)> = e.iter().copied().zip(w.iter().copied()).collect();
            // Given in row order (what the products pass), a sort by column is by column, row
            // and stored order.
            want.sort_by_key(|p| p.0 & 255);
            e = want.iter().map(|p| p.0).collect();
            w = want.iter().map(|p| p.1).collect();
            want.sort_by_key(|p| p.0);
            l.sort(&mut e, &mut w, &mut (Vec::new(), Vec::new()));
            let got: Vec<(u32, f32)> = e.into_iter().zip(w).collect();
            assert_eq!(got, want, "n = {n}");
        }
    }

    #[test]
    fn accumulating_a_block_sums_each_row_in_entry_order() {
        // Two rows of 16 columns over 3 points: acc[r] = Σ w x[col], in f32 for f32 x, against
        // the same sums written out (the same operations in the same order: exact equality).
        let l = BlockLayout::new(3);
        let x: Vec<f32> = (0..48).map(|i| (i as f32 * 0.37).sin()).collect();
        let e = [l.pack(2, 1), l.pack(0, 0), l.pack(2, 0), l.pack(1, 1)];
        let w = [0.25f32, 0.5, 0.125, 1.0 / 3.0];
        let mut acc = vec![0f32; 32];
        l.accumulate(&e, &w, &x, 16, &mut acc);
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
        l.accumulate(&e, &w, &x7, 7, &mut acc7);
        assert_eq!(acc7[0], 0.0 + 0.5 * x7[0] + 0.125 * x7[14]);
        assert_eq!(
            acc7[7 + 6],
            0.0 + 0.25 * x7[14 + 6] + (1.0 / 3.0) * x7[7 + 6]
        );
    }
}
