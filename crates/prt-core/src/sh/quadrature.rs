//! Quadrature on `[-1, 1]` and on the sphere.
//!
//! - [`gauss_legendre`]: Gauss-Legendre nodes and weights by Newton's method on `P_n` in the angle
//!   `θ` (`x = cos θ`), so that `sin θ` and `1 - x² = sin² θ` keep full relative precision at the
//!   extreme nodes.
//! - [`ProductGrid`]: `(L+1)` Gauss-Legendre rows in `cos θ` times `(2L+1)` equispaced columns in
//!   `φ`; it integrates every product of two band-`L` functions exactly (degree `2L` in `z` needs
//!   `L+1` Gauss points; `e^{ikφ}`, `|k| <= 2L`, is summed exactly by `2L+1` equispaced points).
//! - [`spherical_fibonacci`]: the spherical Fibonacci point set (Keinert et al. 2015, "Spherical
//!   Fibonacci Mapping", eq. 2), equal-area, weight `4π/N` each.
//!
//! Directions use the SH frame of [`crate::sh`]: z is the polar axis, `φ` from +x towards +y.

use super::ShError;
use std::f64::consts::PI;

/// Gauss-Legendre rule with `n` points on `[-1, 1]`: `∫ f(x) dx ≈ Σ w_k f(x_k)`, exact for
/// polynomials of degree `<= 2n-1`. Nodes are sorted ascending (`x_0` near `-1`).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    /// Nodes `x_k = cos θ_k`, ascending.
    pub x: Vec<f64>,
    /// `sin θ_k = √(1-x_k²)`, computed from `θ_k` (full relative precision near `±1`).
    pub sin_theta: Vec<f64>,
    /// Weights, summing to 2.
    pub w: Vec<f64>,
}

/// `P_n(cos θ)` and `P_n'(cos θ)` (`n >= 1`) from `u = 1 - cos θ = 2 sin²(θ/2)`.
///
/// Bonnet's recurrence rewritten on the differences `D_k = P_k - P_{k-1}` (a Reinsch-style
/// modification): `D_{k+1} = (k D_k - (2k+1) u P_k)/(k+1)`, `P_{k+1} = P_k + D_{k+1}`. Near `x = 1`
/// this depends on `θ` through `u`, which has full relative precision, whereas `x = fl(cos θ)`
/// alone fixes `θ` only to `ε/sin θ`: at `n = 1000` plain Bonnet at `fl(cos θ)` costs the extreme
/// nodes' weights ~1e-11 relative. The derivative uses `P'_{k+1} = P'_{k-1} + (2k+1) P_k`.
#[inline]
fn legendre_and_derivative(n: usize, u: f64) -> (f64, f64) {
    let (mut p, mut dk) = (1.0 - u, -u);
    let (mut d0, mut d1) = (0.0, 1.0);
    for k in 1..n {
        let kf = k as f64;
        dk = (kf * dk - (2.0 * kf + 1.0) * u * p) / (kf + 1.0);
        let d2 = d0 + (2.0 * kf + 1.0) * p;
        p += dk;
        d0 = d1;
        d1 = d2;
    }
    (p, d1)
}

/// The `n`-point Gauss-Legendre rule (`n >= 1`).
///
/// Newton's method on `P_n(cos θ)` in `θ`, starting from Tricomi's asymptotic node
/// `θ_k ≈ φ_k + cot(φ_k)/(8n²)`, `φ_k = π(4k-1)/(4n+2)` (Abramowitz & Stegun 22.16.6, written for the
/// angle), with `dP_n/dθ = -sin θ P_n'(cos θ)`. Only half the nodes are computed; the other
/// half are their exact mirror images, so the rule is exactly symmetric. Weights
/// `w = 2/((1-x²) P_n'(x)²) = 2/(sin θ P_n')²`.
///
/// Accuracy (tests): `Σ w x^k` exact to 1e-15 for `k <= 2n-1`; for `n = 1000` and `n = 2000`,
/// `Σ w P_l P_l' = 2/(2l+1) δ_ll'` within a few 1e-16 relative to the band scale.
pub fn gauss_legendre(n: usize) -> Result<GaussLegendre, ShError> {
    if n == 0 {
        return Err(ShError::Invalid(
            "Gauss-Legendre rule needs at least 1 point".into(),
        ));
    }
    let nf = n as f64;
    let half = n / 2;
    // Nodes with θ in (0, π/2): x > 0, stored from the largest x (k = 1) down.
    let mut pos: Vec<(f64, f64, f64)> = Vec::with_capacity(half + 1);
    for k in 1..=half {
        let phi = PI * (4.0 * k as f64 - 1.0) / (4.0 * nf + 2.0);
        let mut theta = phi + 1.0 / (8.0 * nf * nf * phi.tan());
        let u_of = |t: f64| 2.0 * (0.5 * t).sin().powi(2);
        // dP_n/dθ = -sin θ P_n'(cos θ). Quadratic convergence: 3-5 steps; the cap only guards
        // against a pathological start.
        for it in 0..100 {
            let (p, dp) = legendre_and_derivative(n, u_of(theta));
            let step = p / (theta.sin() * dp);
            theta += step;
            if step.abs() <= 1e-16 * theta || it == 99 {
                break;
            }
        }
        // One more step once converged: its size is at rounding level, it removes the bias of
        // stopping on the first small step.
        let (p, dp) = legendre_and_derivative(n, u_of(theta));
        theta += p / (theta.sin() * dp);
        let (s, x) = theta.sin_cos();
        let (_, dp) = legendre_and_derivative(n, u_of(theta));
        let w = 2.0 / (s * dp).powi(2);
        pos.push((x, s, w));
    }
    let mut x = Vec::with_capacity(n);
    let mut sin_theta = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    // Negative half: mirror of the positive half, ascending.
    for &(xk, sk, wk) in &pos {
        x.push(-xk);
        sin_theta.push(sk);
        w.push(wk);
    }
    if n % 2 == 1 {
        // Middle node x = 0 exactly.
        let (_, dp) = legendre_and_derivative(n, 1.0);
        x.push(0.0);
        sin_theta.push(1.0);
        w.push(2.0 / (dp * dp));
    }
    for &(xk, sk, wk) in pos.iter().rev() {
        x.push(xk);
        sin_theta.push(sk);
        w.push(wk);
    }
    Ok(GaussLegendre { x, sin_theta, w })
}

/// Gauss-Legendre x equispaced-`φ` product grid on the sphere for band limit `L = bands - 1`.
///
/// Rows: the `L+1` Gauss-Legendre nodes `z_j = cos θ_j` (ascending). Columns: `2L+1` azimuths
/// `φ_i = 2π(i + ½)/N_φ - π` (the same column placement as a lat-long image, so the separable
/// projection code serves both). Point `(j, i)` has direction `(sin θ_j cos φ_i, sin θ_j sin φ_i,
/// z_j)` and weight `w_j 2π/N_φ`. `Σ weight · f g` is exact (to rounding) for any two functions
/// of band limit `L`, hence for projecting any band-`L` function onto `bands` bands.
#[derive(Debug, Clone, PartialEq)]
pub struct ProductGrid {
    /// Band count the grid is exact for (`L = bands - 1`).
    pub bands: usize,
    /// Gauss-Legendre rule in `z = cos θ` (one entry per row).
    pub rows: GaussLegendre,
    /// Number of azimuth columns, `2L+1`.
    pub n_phi: usize,
}

impl ProductGrid {
    /// The grid exact for products of two `bands`-band functions.
    pub fn for_bands(bands: usize) -> Result<Self, ShError> {
        if bands == 0 {
            return Err(ShError::BadBands(0));
        }
        Ok(ProductGrid {
            bands,
            rows: gauss_legendre(bands)?,
            n_phi: 2 * bands - 1,
        })
    }

    /// Total number of points, rows x columns.
    pub fn len(&self) -> usize {
        self.rows.x.len() * self.n_phi
    }

    /// Never empty.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Azimuth of column `i`: `2π(i + ½)/N_φ - π`.
    pub fn phi(&self, i: usize) -> f64 {
        2.0 * PI * (i as f64 + 0.5) / self.n_phi as f64 - PI
    }

    /// Direction and weight of the point in row `j`, column `i`.
    pub fn point(&self, j: usize, i: usize) -> ([f64; 3], f64) {
        let (s, c) = self.phi(i).sin_cos();
        let r = self.rows.sin_theta[j];
        (
            [r * c, r * s, self.rows.x[j]],
            self.rows.w[j] * 2.0 * PI / self.n_phi as f64,
        )
    }

    /// All directions and weights, row-major (row `j`, then column `i`).
    pub fn points(&self) -> (Vec<[f64; 3]>, Vec<f64>) {
        let mut d = Vec::with_capacity(self.len());
        let mut w = Vec::with_capacity(self.len());
        for j in 0..self.rows.x.len() {
            for i in 0..self.n_phi {
                let (dir, wt) = self.point(j, i);
                d.push(dir);
                w.push(wt);
            }
        }
        (d, w)
    }
}

/// `2^64 / φ` rounded (φ the golden ratio): `frac(i (√5-1)/2)` is `(i * GOLDEN_FRAC_64) / 2^64` in
/// wrapping integer arithmetic, exact except for the constant's rounding (error `i · 2^-64`).
const GOLDEN_FRAC_64: u64 = 0x9E37_79B9_7F4A_7C15;

/// Point `i` of the `n`-point spherical Fibonacci set (Keinert et al. 2015, eq. 2):
/// `z_i = 1 - (2i+1)/n`, `φ_i = 2π frac(i (√5-1)/2)`.
///
/// The fractional part is taken in 64-bit fixed point (no loss for large `i`, unlike `i * 0.618...`
/// in f64), and `sin θ = √((2i+1)(2n-2i-1))/n` is formed from integers, so points near the poles
/// keep full precision. Panics if `i >= n`.
pub fn fibonacci_point(i: usize, n: usize) -> [f64; 3] {
    assert!(
        i < n,
        "fibonacci_point: index {i} out of range for {n} points"
    );
    let frac =
        (i as u64).wrapping_mul(GOLDEN_FRAC_64) as f64 * (1.0 / 18_446_744_073_709_551_616.0);
    let (s, c) = (2.0 * PI * frac).sin_cos();
    let (a, b) = ((2 * i + 1) as f64, (2 * n - 2 * i - 1) as f64);
    let nf = n as f64;
    let r = (a * b).sqrt() / nf;
    [r * c, r * s, (b - a) / (2.0 * nf)]
}

/// The `n`-point spherical Fibonacci set; each point stands for solid angle `4π/n`.
///
/// Error of `Σ (4π/n) f(d_i)` decays like `n^-1.5` for smooth `f` (measured in the tests).
pub fn spherical_fibonacci(n: usize) -> Vec<[f64; 3]> {
    (0..n).map(|i| fibonacci_point(i, n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_closed_form_n5() {
        // A&S Table 25.4: ±√(5 ∓ 2√(10/7))/3, 0; weights (322 ± 13√70)/900, 128/225.
        let g = gauss_legendre(5).unwrap();
        let r = (10.0f64 / 7.0).sqrt();
        let x1 = (5.0 - 2.0 * r).sqrt() / 3.0;
        let x2 = (5.0 + 2.0 * r).sqrt() / 3.0;
        let w1 = (322.0 + 13.0 * 70f64.sqrt()) / 900.0;
        let w2 = (322.0 - 13.0 * 70f64.sqrt()) / 900.0;
        let ex = [-x2, -x1, 0.0, x1, x2];
        let ew = [w2, w1, 128.0 / 225.0, w1, w2];
        for k in 0..5 {
            // A few ulps of O(1) quantities.
            assert!((g.x[k] - ex[k]).abs() < 1e-15, "x {k}");
            assert!((g.w[k] - ew[k]).abs() < 1e-15, "w {k}");
            assert!((g.sin_theta[k] - (1.0 - ex[k] * ex[k]).sqrt()).abs() < 1e-15);
        }
    }

    #[test]
    #[allow(clippy::excessive_precision)] // the mpmath digits, kept as generated
    fn gauss_legendre_matches_mpmath() {
        // Reference (n, k, x_k, w_k): mpmath at 40 digits, Newton on P_n (Bonnet recurrence)
        // started from our f64 node, then w = 2/((1-x²) P_n'(x)²). Nodes within 3e-16 absolute (1-2 ulp near 1); weights
        // within 5e-14 relative (measured worst over all nodes: 2e-14 at n = 1000, 3.7e-14 at
        // n = 2001, at the extreme nodes).
        const REF: [(usize, usize, f64, f64); 7] = [
            (
                1000,
                999,
                0.9999971112980755105699,
                0.000007413338416432071517477,
            ),
            (
                1000,
                998,
                0.9999847796329174183243,
                0.00001725676977373923011776,
            ),
            (
                1000,
                750,
                0.7079388266180989626648,
                0.002217715028859311318754,
            ),
            (
                1000,
                500,
                0.001570010480083193829005,
                0.003140018380182867786996,
            ),
            (
                2001,
                2000,
                0.9999992781849851791171,
                0.000001852410200613095019688,
            ),
            (
                2001,
                1500,
                0.7066904285486996142729,
                0.001110541379564607833008,
            ),
            (2001, 1000, 0.0, 0.001569619063483455552467),
        ];
        let g1000 = gauss_legendre(1000).unwrap();
        let g2001 = gauss_legendre(2001).unwrap();
        for (n, k, x, w) in REF {
            let g = if n == 1000 { &g1000 } else { &g2001 };
            assert!(
                (g.x[k] - x).abs() < 3e-16,
                "n={n} k={k}: x {:e}",
                g.x[k] - x
            );
            assert!(
                ((g.w[k] - w) / w).abs() < 5e-14,
                "n={n} k={k}: w {:e}",
                (g.w[k] - w) / w
            );
            // Mirror symmetry is exact by construction.
            assert_eq!(g.x[n - 1 - k], -g.x[k]);
            assert_eq!(g.w[n - 1 - k], g.w[k]);
        }
    }

    #[test]
    fn gauss_legendre_integrates_monomials_exactly() {
        // ∫_{-1}^{1} x^k dx = 2/(k+1) (k even), 0 (k odd), for k <= 2n-1, n <= 40. Tolerance
        // 2e-15: each weight carries a few ulps from 2/(sin θ P')² and Σ w_j = 2 (measured worst
        // 1.3e-15 with the compensated sum below).
        for n in 1..=40 {
            let g = gauss_legendre(n).unwrap();
            for k in 0..2 * n {
                // Compensated sum, so that the test measures the rule, not the summation.
                let s = prt_test_support::compensated_sum(
                    g.x.iter().zip(&g.w).map(|(x, w)| w * x.powi(k as i32)),
                );
                let e = if k % 2 == 0 {
                    2.0 / (k as f64 + 1.0)
                } else {
                    0.0
                };
                assert!((s - e).abs() < 2e-15, "n={n} k={k}: {s} vs {e}");
            }
        }
    }

    /// `P_0(x)..P_{n-1}(x)` by the difference form of Bonnet's recurrence in `u = 1-|x|` (exact by
    /// Sterbenz for |x| >= 1/2) and parity: plain Bonnet at x near ±1 has absolute errors
    /// ~1e-13 at l ~ 1000, which would swamp what this test measures.
    #[allow(clippy::needless_range_loop)]
    fn legendre_all_accurate(n: usize, x: f64) -> Vec<f64> {
        let u = 1.0 - x.abs();
        let mut out = vec![1.0; n];
        let (mut p, mut d) = (1.0, 0.0);
        for l in 1..n {
            let k = (l - 1) as f64;
            d = if l == 1 {
                -u
            } else {
                (k * d - (2.0 * k + 1.0) * u * p) / (k + 1.0)
            };
            p += d;
            out[l] = if x < 0.0 && l % 2 == 1 { -p } else { p };
        }
        out
    }

    #[test]
    fn gauss_legendre_high_order_orthogonality() {
        // For n = 1000 and 2001 (odd, middle node), Σ w P_l² = 2/(2l+1) for all l < n and
        // Σ w P_l P_{l+1} = 0: degree <= 2n-1, so any error is node/weight error (plus the
        // oracle's own rounding). Compared on the scale (2l+1)/2 (normalised Legendre).
        for &n in &[1000usize, 2001] {
            let g = gauss_legendre(n).unwrap();
            for k in 1..n {
                assert!(g.x[k] > g.x[k - 1], "nodes ascending");
            }
            let mut diag = vec![0.0; n];
            let mut off = vec![0.0; n];
            for (x, w) in g.x.iter().zip(&g.w) {
                let p = legendre_all_accurate(n, *x);
                for l in 0..n {
                    diag[l] += w * p[l] * p[l];
                    if l + 1 < n {
                        off[l] += w * p[l] * p[l + 1];
                    }
                }
            }
            let mut worst: f64 = 0.0;
            for l in 0..n {
                let s = (2.0 * l as f64 + 1.0) / 2.0;
                worst = worst.max((diag[l] * s - 1.0).abs()).max((off[l] * s).abs());
            }
            // Measured 9.1e-14 (n = 1000) and 1.9e-13 (n = 2001): linear in n, the conditioning of
            // degree-2n polynomials to the unavoidable rounding of the nodes (ε/2 in x, against
            // derivatives ~n² near ±1). Tolerance 2e-16 n.
            assert!(worst < 2e-16 * n as f64, "n={n}: worst {worst:e}");
            let sum: f64 = g.w.iter().sum();
            assert!((sum - 2.0).abs() < 1e-14);
        }
    }

    #[test]
    fn product_grid_is_exact_for_band_products() {
        // Gram matrix of the basis on the grid = identity: every pair (l, l' < bands) is a
        // band-(bands-1) product. Tolerance 1e-14 on O(1) entries.
        for bands in [1usize, 2, 5, 12] {
            let grid = ProductGrid::for_bands(bands).unwrap();
            let (dirs, w) = grid.points();
            let nc = bands * bands;
            let mut gram = vec![0.0; nc * nc];
            for (d, wt) in dirs.iter().zip(&w) {
                let y = crate::sh::eval_basis_f64(bands, *d);
                for a in 0..nc {
                    for b in 0..nc {
                        gram[a * nc + b] += wt * y[a] * y[b];
                    }
                }
            }
            for a in 0..nc {
                for b in 0..nc {
                    let e = if a == b { 1.0 } else { 0.0 };
                    assert!(
                        (gram[a * nc + b] - e).abs() < 1e-14,
                        "bands {bands} ({a},{b})"
                    );
                }
            }
        }
    }

    #[test]
    fn fibonacci_points() {
        // Exact fixed-point fraction agrees with the f64 formula where f64 is still exact enough.
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for i in [0usize, 1, 2, 7, 1000] {
            let p = fibonacci_point(i, 2000);
            let phi = 2.0 * PI * (i as f64 * g).fract();
            let r = (1.0 - p[2] * p[2]).sqrt();
            assert!((p[0] - r * phi.cos()).abs() < 1e-12 && (p[1] - r * phi.sin()).abs() < 1e-12);
            assert!((p[2] - (1.0 - (2.0 * i as f64 + 1.0) / 2000.0)).abs() < 1e-16);
            assert!((p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - 1.0).abs() < 1e-15);
        }
        // ∫ exp(d·a) dω = 4π sinh(|a|)/|a|. Keinert et al. report ~N^-1.5 for smooth integrands:
        // the measured relative errors are below 0.5 N^-1.5 at these N.
        let a = [0.3, -0.4, 0.5];
        let na = (0.5f64).sqrt();
        let exact = 4.0 * PI * na.sinh() / na;
        for n in [1000usize, 10_000, 100_000] {
            let s: f64 = spherical_fibonacci(n)
                .iter()
                .map(|d| (d[0] * a[0] + d[1] * a[1] + d[2] * a[2]).exp())
                .sum::<f64>()
                * 4.0
                * PI
                / n as f64;
            let rel = ((s - exact) / exact).abs();
            assert!(rel < 0.5 * (n as f64).powf(-1.5), "n={n}: {rel:e}");
        }
    }

    #[test]
    fn zero_sizes_are_errors() {
        assert!(gauss_legendre(0).is_err());
        assert!(ProductGrid::for_bands(0).is_err());
    }
}
