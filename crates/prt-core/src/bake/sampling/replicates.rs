//! The estimate of a point from its replicates: the bake takes `R` independently scrambled sample
//! sets per point (randomised QMC, see [`crate::bake::sampling`]) and reports their mean with the
//! standard error of that mean, `sqrt(Σ_r (x_r - x̄)² / (R ))` (the unbiased sample
//! variance of the replicates divided by `R`; Owen, "Monte Carlo theory, methods and examples",
//! ch. 17, on replicated randomised QMC).

/// Mean over `reps` replicates of `acc / m` (`acc` holds `reps` blocks of `len` sums over `m`
/// samples each), and the standard error of that mean per entry (see the module docs).
pub(crate) fn replicate_mean(
    acc: &[f64],
    reps: usize,
    len: usize,
    m: usize,
) -> (Vec<f64>, Vec<f64>) {
    let inv = 1.0 / m as f64;
    let mut mean = vec![0.0; len];
    for r in 0..reps {
        for (x, a) in mean.iter_mut().zip(&acc[r * len..(r + 1) * len]) {
            *x += a * inv;
        }
    }
    for x in &mut mean {
        *x /= reps as f64;
    }
    let mut var = vec![0.0; len];
    for r in 0..reps {
        for ((v, a), mu) in var.iter_mut().zip(&acc[r * len..(r + 1) * len]).zip(&mean) {
            let d = a * inv - mu;
            *v += d * d;
        }
    }
    let k = 1.0 / (reps * (reps - 1)) as f64;
    (mean, var.into_iter().map(|v| (v * k).sqrt()).collect())
}
