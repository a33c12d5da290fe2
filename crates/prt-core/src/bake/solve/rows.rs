//! What the solver needs of the bounce operator: its rows ([`BounceRows`]) and the elements of
//! the vectors a product reads ([`VectorElement`]).

/// An element of the vectors a bounce product reads: f64 (solutions, residuals) or f32 (the
/// Krylov basis). A product sums a row in the element's own precision, `Sum`: the f32 sums of
/// a Krylov product halve its arithmetic, and their rounding (about `√n ε_f32` relative over `n`
/// entries) stays below what the f32 basis already holds (see the module docs); the true
/// residual behind the error bound reads f64 and sums in f64.
pub trait VectorElement: Copy + Into<f64> + Send + Sync {
    /// The type a row sum accumulates in.
    type Sum: Copy;
    /// `v` as a sum (exact for a value that came from [`VectorElement::sum_to_f64`]).
    fn sum_from_f64(v: f64) -> Self::Sum;
    /// `sum + w x`, rounded to `Sum` (a separate multiply and add: the same bits on every CPU).
    fn add_weighted(sum: Self::Sum, w: f32, x: Self) -> Self::Sum;
    fn sum_to_f64(sum: Self::Sum) -> f64;
}

impl VectorElement for f64 {
    type Sum = f64;
    #[inline(always)]
    fn sum_from_f64(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn add_weighted(sum: f64, w: f32, x: f64) -> f64 {
        sum + f64::from(w) * x
    }
    #[inline(always)]
    fn sum_to_f64(sum: f64) -> f64 {
        sum
    }
}

impl VectorElement for f32 {
    type Sum = f32;
    #[inline(always)]
    fn sum_from_f64(v: f64) -> f32 {
        v as f32
    }
    #[inline(always)]
    fn add_weighted(sum: f32, w: f32, x: f32) -> f32 {
        sum + w * x
    }
    #[inline(always)]
    fn sum_to_f64(sum: f32) -> f64 {
        f64::from(sum)
    }
}

/// The bounce operator `H`, row by row: what the solver needs of it. The bake's is
/// `BounceHits` of `bounce/hits.rs` (interpolated at the stored hits on the fly); `HitMatrix` (`bounce/hit_matrix.rs`) is
/// the plain sparse form (tests, small systems).
pub trait BounceRows: Sync {
    /// Number of rows (points).
    fn rows(&self) -> usize;
    /// Row sum (the occluded fraction of the point's samples).
    fn row_sum(&self, p: usize) -> f64;
    /// `out = Σ_q H_pq x_q` for `ncols` interleaved columns (`x[q * ncols + c]`, f64, or f32
    /// for the solver's Krylov vectors: half the bytes read), `out` of length `ncols`, summed
    /// in a fixed order (determinism), in `T::Sum` where the rows store f32 weights.
    fn gather<T: VectorElement>(&self, p: usize, x: &[T], ncols: usize, out: &mut [f64]);
    /// Rows a product computes at once ([`BounceRows::gather_block`]); 1 by default.
    fn block_rows(&self) -> usize {
        1
    }
    /// `gather` for the rows `first..` of `out` (`ncols` per row), `first` a multiple of
    /// [`BounceRows::block_rows`]: the same values as row by row.
    fn gather_block<T: VectorElement>(&self, first: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        for (r, o) in out.chunks_mut(ncols).enumerate() {
            self.gather(first + r, x, ncols, o);
        }
    }
}
