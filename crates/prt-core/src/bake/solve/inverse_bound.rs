//! The bound `β >= ‖(I - K)⁻¹‖_∞` behind the interreflection solve's rigorous error bound
//! (`solve/mod.rs`, module docs): for `K >= 0`, `‖K^j‖_∞ = max(K^j 1)`, and
//! `‖(I - K)⁻¹‖_∞ <= (Σ_{j<m} ‖K^j‖) / (1 - ‖K^m‖)` for any `m` with `‖K^m‖ < 1` (the Neumann
//! series, its terms grouped by `m`). The powers `K^j 1` cost a sparse product each; this
//! module keeps the bound's state between them, and the solver runs the products.

use crate::bake::solve::line_aligned::LineAligned;

/// `β = min_m (Σ_{j<m} ‖K^j‖_∞) / (1 - ‖K^m‖_∞)` over `m <= max_power` with `‖K^m‖ < 1`,
/// where `‖K^j‖_∞ = max(K^j 1)` because `K >= 0` (within 2x of that minimum: see the early
/// stop), one power at a time: GMRES computes the powers in the passes of its first products
/// (`solver::apply`), [`InverseBound::finish`] any left.
pub(crate) struct InverseBound {
    /// `K^m 1`; a product reads it at random: on huge pages where large (`solve/line_aligned.rs`).
    u: LineAligned<f64>,
    next: LineAligned<f64>,
    m: usize,
    max_power: usize,
    /// `Σ_{j<=m} ‖K^j‖`, with `‖K^0‖ = 1`.
    partial: f64,
    /// The bound so far (it only decreases), `None` while no power has norm below 1.
    best: Option<f64>,
    /// No later power can improve `best` by more than 2x, or `max_power` is reached.
    pub done: bool,
}

impl InverseBound {
    /// From `k1 = K 1` (the first power needs no product).
    pub fn new(k1: LineAligned<f64>, max_power: usize) -> Self {
        let next = LineAligned::zeroed(k1.len());
        let mut b = InverseBound {
            u: k1,
            next,
            m: 0,
            max_power,
            partial: 1.0,
            best: None,
            done: false,
        };
        b.advance();
        b
    }

    /// Takes `u` as `K^(m+1) 1`.
    fn advance(&mut self) {
        self.m += 1;
        let norm = self.u.iter().fold(0.0f64, |a, &v| a.max(v));
        if norm < 1.0 {
            let b = self.partial / (1.0 - norm);
            self.best = Some(self.best.map_or(b, |x: f64| x.min(b)));
        }
        self.partial += norm;
        // Every later m gives at least Σ_{j<=m} ‖K^j‖ = `partial`: stop once the best bound is
        // within 2x of that (each power is a full sparse product, as costly as a solver
        // iteration on a big mesh; a 2x looser β costs the solve about one more iteration).
        self.done = norm == 0.0
            || self.m >= self.max_power
            || self.best.is_some_and(|b| b <= 2.0 * self.partial);
        if self.done {
            // Not held through the rest of the solve.
            (self.u, self.next) = (LineAligned::zeroed(0), LineAligned::zeroed(0));
        }
    }

    /// `u = K^m 1` and the vector for `K u`, while not [`InverseBound::done`].
    pub fn power_vectors(&mut self) -> (&[f64], &mut [f64]) {
        (&self.u, &mut self.next)
    }

    /// After the vector for `K u` was set.
    pub fn take_next(&mut self) {
        std::mem::swap(&mut self.u, &mut self.next);
        self.advance();
    }

    /// The error tolerance on the residual's max-norm: `‖r‖_∞ <= tol/β` bounds the error by
    /// `tol` (with the bound so far, which only tightens).
    pub fn residual_tolerance(&self, tol: f64) -> f64 {
        self.best.map_or(tol * 1e-6, |beta| tol / beta)
    }

    /// β, after computing the powers still needed with `product(u, next)`: `next = K u`.
    pub fn finish(mut self, mut product: impl FnMut(&[f64], &mut [f64])) -> Option<f64> {
        while !self.done {
            product(&self.u, &mut self.next);
            self.take_next();
        }
        self.best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound of a dense non-negative `k` (row-major, `n x n`), and the products it ran.
    fn bound_of(k: &[f64], n: usize) -> (Option<f64>, usize) {
        let mut k1 = LineAligned::zeroed(n);
        for (i, u) in k1.iter_mut().enumerate() {
            *u = k[i * n..(i + 1) * n].iter().sum();
        }
        let mut products = 0;
        let beta = InverseBound::new(k1, 32).finish(|u, next| {
            products += 1;
            for (i, o) in next.iter_mut().enumerate() {
                *o = (0..n).map(|j| k[i * n + j] * u[j]).sum();
            }
        });
        (beta, products)
    }

    #[test]
    fn a_uniform_operator_gives_the_neumann_sum_and_stops_within_2x() {
        // Every row sums to q: ‖K^j‖ = q^j, so every m gives 1/(1 - q). The early stop ends at
        // the first m with 1/(1 - q) <= 2 Σ_{j<=m} q^j: m = 1 for q = 0.5 (no product), m = 6
        // for q = 0.9 (5 products).
        for (q, want_products) in [(0.5, 0), (0.9, 5)] {
            let n = 4;
            let k = vec![q / n as f64; n * n];
            let (beta, products) = bound_of(&k, n);
            assert!((beta.unwrap() - 1.0 / (1.0 - q)).abs() < 1e-12, "{beta:?}");
            assert_eq!(products, want_products, "q = {q}");
        }
    }

    #[test]
    fn a_row_that_sums_to_one_needs_the_second_power() {
        // K = [[0, 1], [0.5, 0]]: ‖K‖ = 1 gives no bound, ‖K²‖ = 0.5 gives (1 + 1)/(1 - 0.5)
        // = 4, which is ‖(I - K)⁻¹‖_∞ exactly ((I - K)⁻¹ = [[2, 2], [1, 2]]).
        let (beta, products) = bound_of(&[0.0, 1.0, 0.5, 0.0], 2);
        assert_eq!(beta, Some(4.0));
        assert_eq!(products, 1);
        // A closed cavity (every row sums to 1) has no bound at any power.
        assert_eq!(bound_of(&[0.0, 1.0, 1.0, 0.0], 2).0, None);
    }
}
