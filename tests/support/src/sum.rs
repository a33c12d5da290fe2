//! Compensated summation for oracles: the test side of a comparison must add no rounding error of
//! its own, so sums of many terms use Neumaier's variant of Kahan summation (Neumaier 1974), whose
//! error is O(eps) independent of the number of terms for well-conditioned sums.

/// Neumaier-compensated sum of `values`.
pub fn compensated_sum(values: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for v in values {
        let t = s + v;
        c += if s.abs() >= v.abs() {
            (s - t) + v
        } else {
            (v - t) + s
        };
        s = t;
    }
    s + c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_what_naive_summation_loses() {
        // 1 + 1e-16 ten million times + (-1): naive f64 summation returns 0 (each 1e-16 is below
        // half an ulp of 1); the exact sum is 1e-9. The compensation term itself is summed naively
        // over 1e7 terms, so 1e-6 relative (n eps = 2e-9) is the stated bound.
        let v = std::iter::once(1.0)
            .chain(std::iter::repeat_n(1e-16, 10_000_000))
            .chain(std::iter::once(-1.0));
        let s = compensated_sum(v.clone());
        assert!((s - 1e-9).abs() < 1e-15, "{s:e}");
        assert_eq!(v.sum::<f64>(), 0.0);
    }
}
