//! Legendre polynomials `P_l(x)` (unnormalised, `P_l(1) = 1`) by Bonnet's recurrence
//! `(l+1) P_{l+1} = (2l+1) x P_l - l P_{l-1}`, stable for |x| <= 1 at any degree.

/// `P_0(x) .. P_{n-1}(x)`.
pub fn legendre_all(n: usize, x: f64) -> Vec<f64> {
    let mut p = Vec::with_capacity(n);
    if n > 0 {
        p.push(1.0);
    }
    if n > 1 {
        p.push(x);
    }
    for l in 1..n.saturating_sub(1) {
        let lf = l as f64;
        let next = ((2.0 * lf + 1.0) * x * p[l] - lf * p[l - 1]) / (lf + 1.0);
        p.push(next);
    }
    p
}

/// `P_l(x)`.
pub fn legendre_p(l: usize, x: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, x);
    if l == 0 {
        return 1.0;
    }
    for k in 1..l {
        let kf = k as f64;
        let p2 = ((2.0 * kf + 1.0) * x * p1 - kf * p0) / (kf + 1.0);
        p0 = p1;
        p1 = p2;
    }
    p1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms() {
        for &x in &[-1.0, -0.7, 0.0, 0.3, 0.99, 1.0] {
            let p = legendre_all(5, x);
            let x2: f64 = x * x;
            // Closed forms of P_2..P_4; tolerance is a few ulps of O(1) values.
            assert!((p[2] - (3.0 * x2 - 1.0) / 2.0).abs() < 1e-15);
            assert!((p[3] - (5.0 * x2 * x - 3.0 * x) / 2.0).abs() < 1e-15);
            assert!((p[4] - (35.0 * x2 * x2 - 30.0 * x2 + 3.0) / 8.0).abs() < 1e-15);
            assert_eq!(legendre_p(4, x), p[4]);
        }
        // P_l(1) = 1 and P_l(-1) = (-1)^l exactly in the recurrence's arithmetic, to rounding.
        assert!((legendre_p(1000, 1.0) - 1.0).abs() < 1e-12);
        assert!((legendre_p(1001, -1.0) + 1.0).abs() < 1e-12);
    }
}
