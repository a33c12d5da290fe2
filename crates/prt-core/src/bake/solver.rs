//! The interreflection solve `(I - K) T = T_direct`.
//!
//! `K = diag(ρ_c) H`, where `H` is the sparse *hit matrix* recorded during the shadowed pass:
//! row `p` holds, for every occluded sample of point `p`, the barycentric weights of the points of
//! the hit triangle divided by `p`'s sample count. Row sums of `H` are the occluded fractions, so
//! `‖K‖_∞ = q <= max ρ`: the transport is non-expansive and for `q < 1` the Neumann series (plain
//! bounce iteration) converges like `q^k`.
//!
//! Plain bounces need `~ln(tol)/ln(q)` iterations: ~1400 at `q = 0.99`, `tol = 1e-6`. The default
//! solver is restarted GMRES (Saad & Schultz 1986) on `I - K`, run in lockstep on every
//! right-hand side (one per SH coefficient and colour channel): it resolves the few slowly
//! decaying modes of stiff cavities in a handful of iterations. The error bound reported is
//! rigorous in the `∞`-norm: `‖T - T*‖_∞ <= β ‖r‖_∞` with the true residual
//! `r = T_direct - (I - K) T` and `β >= ‖(I - K)⁻¹‖_∞`. Since `K >= 0`, `‖K^j‖_∞ = max(K^j 1)`
//! is computable, and `‖(I - K)⁻¹‖ <= (Σ_{j<m} ‖K^j‖) / (1 - ‖K^m‖)` for any `m` with
//! `‖K^m‖ < 1`; we take the best `m <= 32`. This stays finite where single rows sum to 1 (a
//! point that sees only geometry) as long as light escapes within a few bounces.
//!
//! [`Method::Jacobi`] is the plain bounce iteration `T_{k+1} = T_direct + K T_k` (fixed bounce
//! counts, and for comparison); it stops when the tail estimate `q̂/(1 - q̂) ‖ΔT_k‖_∞` falls
//! below the tolerance, with `q̂ = ‖ΔT_k‖/‖ΔT_{k-1}‖` the observed contraction.
//!
//! Everything is deterministic: matrix-vector products are parallel over rows (each row is
//! computed independently), and every reduction runs sequentially in a fixed order.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The hit matrix `H` in compressed sparse row form.
#[derive(Debug, Clone, Default)]
pub struct HitMatrix {
    offsets: Vec<usize>,
    cols: Vec<u32>,
    weights: Vec<f64>,
}

impl HitMatrix {
    /// Builds from per-row `(column, weight)` lists (already merged and sorted by column).
    pub fn from_rows(rows: Vec<Vec<(u32, f64)>>) -> Self {
        let mut m = HitMatrix {
            offsets: Vec::with_capacity(rows.len() + 1),
            ..Default::default()
        };
        m.offsets.push(0);
        for r in rows {
            for (c, w) in r {
                m.cols.push(c);
                m.weights.push(w);
            }
            m.offsets.push(m.cols.len());
        }
        m
    }

    /// Number of rows (points).
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Stored non-zeros.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }

    /// Row `p`: its columns and weights.
    pub fn row(&self, p: usize) -> (&[u32], &[f64]) {
        let (s, e) = (self.offsets[p], self.offsets[p + 1]);
        (&self.cols[s..e], &self.weights[s..e])
    }

    /// Row sum (the occluded fraction of the point's samples).
    pub fn row_sum(&self, p: usize) -> f64 {
        self.weights[self.offsets[p]..self.offsets[p + 1]]
            .iter()
            .sum()
    }

    /// `out = x - diag(scale) H x` (`scale` per row) for `ncols` interleaved columns
    /// (`x[p * ncols + c]`), or `out = diag(scale) H x` with `identity = false`.
    fn apply(&self, scale: &[f64], x: &[f64], ncols: usize, identity: bool, out: &mut [f64]) {
        out.par_chunks_mut(ncols).enumerate().for_each(|(p, o)| {
            o.fill(0.0);
            let s = scale[p];
            if s != 0.0 {
                for k in self.offsets[p]..self.offsets[p + 1] {
                    let j = self.cols[k] as usize;
                    let w = self.weights[k];
                    for (oc, xc) in o.iter_mut().zip(&x[j * ncols..(j + 1) * ncols]) {
                        *oc += w * xc;
                    }
                }
                for oc in o.iter_mut() {
                    *oc *= -s;
                }
            }
            if identity {
                for (oc, xc) in o.iter_mut().zip(&x[p * ncols..(p + 1) * ncols]) {
                    *oc += xc;
                }
            } else {
                for oc in o.iter_mut() {
                    *oc = -*oc;
                }
            }
        });
    }
}

/// Solver choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Restarted GMRES on `I - K` (default).
    Gmres,
    /// Plain bounce iteration.
    Jacobi,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveSettings {
    pub method: Method,
    /// Stop when the estimated max error is below `tolerance * max |T_direct|`.
    pub tolerance: f64,
    /// Iteration cap (matrix-vector products, i.e. bounces for Jacobi).
    pub max_iterations: usize,
    /// GMRES restart length.
    pub restart: usize,
}

impl Default for SolveSettings {
    fn default() -> Self {
        SolveSettings {
            method: Method::Gmres,
            tolerance: 1e-6,
            max_iterations: 5000,
            restart: 30,
        }
    }
}

/// What the solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveStats {
    /// Matrix-vector products (bounces for Jacobi), summed over column blocks.
    pub iterations: usize,
    /// `‖T_direct - (I - K) T‖_∞` of the returned solution.
    pub residual: f64,
    /// Bound on the max error of the returned solution, `β residual`; the tail estimate where
    /// no power `K^m`, `m <= 32`, has norm below 1 (a closed cavity of albedo 1); else `None`.
    pub error_bound: Option<f64>,
    /// `q = ‖K‖_∞`, the largest row sum of the bounce operator.
    pub contraction: f64,
    /// `β`, the bound on `‖(I - K)⁻¹‖_∞` (see the module docs).
    pub inverse_bound: Option<f64>,
    /// Jacobi only: the stopping rule's estimate of the remaining tail, `q̂/(1-q̂) ‖ΔT‖_∞`.
    pub tail_estimate: Option<f64>,
    /// True if the tolerance was met within the iteration cap.
    pub converged: bool,
}

impl SolveStats {
    /// The stats of two solves taken together (column blocks of one bake): iterations summed,
    /// residuals and bounds the larger, converged if both did.
    pub fn combine(self, other: SolveStats) -> SolveStats {
        SolveStats {
            iterations: self.iterations + other.iterations,
            residual: self.residual.max(other.residual),
            error_bound: self
                .error_bound
                .zip(other.error_bound)
                .map(|(x, y)| x.max(y)),
            contraction: self.contraction.max(other.contraction),
            inverse_bound: self
                .inverse_bound
                .zip(other.inverse_bound)
                .map(|(x, y)| x.max(y)),
            tail_estimate: self
                .tail_estimate
                .zip(other.tail_estimate)
                .map(|(x, y)| x.max(y)),
            converged: self.converged && other.converged,
        }
    }
}

/// Solves `(I - diag(scale) H) x = b` for `ncols` interleaved right-hand sides (`b[p * ncols + c]`).
/// With `fixed_bounces = Some(n)` computes exactly `n` bounces (`Σ_{k<=n} K^k b`) by Jacobi.
pub fn solve(
    h: &HitMatrix,
    scale: &[f64],
    b: &[f64],
    ncols: usize,
    settings: &SolveSettings,
    fixed_bounces: Option<usize>,
) -> (Vec<f64>, SolveStats) {
    let np = h.rows();
    assert_eq!(b.len(), np * ncols);
    let q = (0..np).map(|p| scale[p] * h.row_sum(p)).fold(0.0, f64::max);
    let bmax = b.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    let tol = settings.tolerance * bmax;
    let inverse_bound = inverse_norm_bound(h, scale, 32);
    let (x, iterations, converged, tail) = match (fixed_bounces, settings.method) {
        (Some(n), _) => jacobi(h, scale, b, ncols, 0.0, n),
        (None, Method::Jacobi) => jacobi(h, scale, b, ncols, tol, settings.max_iterations),
        (None, Method::Gmres) => {
            // ‖r‖_∞ <= ‖r‖_2 per column, so ‖r‖_2 <= tol/β bounds the error by tol.
            let tol2 = inverse_bound.map_or(tol * 1e-6, |beta| tol / beta);
            let (x, it, conv) = gmres(h, scale, b, ncols, tol2, settings);
            (x, it, conv, None)
        }
    };
    let mut r = vec![0.0; b.len()];
    h.apply(scale, &x, ncols, true, &mut r);
    let residual = r
        .iter()
        .zip(b)
        .fold(0.0f64, |a, (ri, bi)| a.max((bi - ri).abs()));
    let bound = inverse_bound.map(|beta| beta * residual);
    // The rigorous bound where it exists; the tail estimate otherwise (Jacobi only).
    let error_bound = bound.or(tail);
    let converged = match fixed_bounces {
        Some(_) => error_bound.is_some_and(|e| e <= tol.max(f64::MIN_POSITIVE)) || bmax == 0.0,
        None => converged,
    };
    (
        x,
        SolveStats {
            iterations,
            residual,
            error_bound,
            contraction: q,
            inverse_bound,
            tail_estimate: tail,
            converged,
        },
    )
}

/// `min_m (Σ_{j<m} ‖K^j‖_∞) / (1 - ‖K^m‖_∞)` over `m <= max_power` with `‖K^m‖ < 1`, where
/// `‖K^j‖_∞ = max(K^j 1)` because `K >= 0`.
fn inverse_norm_bound(h: &HitMatrix, scale: &[f64], max_power: usize) -> Option<f64> {
    let np = h.rows();
    let mut u = vec![1.0; np];
    let mut next = vec![0.0; np];
    let mut partial = 1.0; // Σ_{j<m} ‖K^j‖, starting with ‖K^0‖ = 1
    let mut best: Option<f64> = None;
    for _ in 0..max_power {
        h.apply(scale, &u, 1, false, &mut next);
        std::mem::swap(&mut u, &mut next);
        let norm = u.iter().fold(0.0f64, |a, &v| a.max(v));
        if norm < 1.0 {
            let b = partial / (1.0 - norm);
            best = Some(best.map_or(b, |x: f64| x.min(b)));
        }
        if norm == 0.0 {
            break;
        }
        partial += norm;
    }
    best
}

/// Plain bounces. Returns `(x, bounces, converged, tail estimate)`.
fn jacobi(
    h: &HitMatrix,
    scale: &[f64],
    b: &[f64],
    ncols: usize,
    tol: f64,
    max_bounces: usize,
) -> (Vec<f64>, usize, bool, Option<f64>) {
    let mut x = b.to_vec();
    let mut u = b.to_vec();
    let mut next = vec![0.0; b.len()];
    let mut prev_norm: Option<f64> = None;
    let mut tail = None;
    let mut k = 0;
    while k < max_bounces {
        h.apply(scale, &u, ncols, false, &mut next);
        std::mem::swap(&mut u, &mut next);
        k += 1;
        let norm = u.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        for (xi, ui) in x.iter_mut().zip(&u) {
            *xi += ui;
        }
        if norm == 0.0 {
            return (x, k, true, Some(0.0));
        }
        if let Some(pn) = prev_norm {
            let qh = (norm / pn).min(1.0);
            tail = (qh < 1.0).then(|| qh / (1.0 - qh) * norm);
            if tail.is_some_and(|t| t <= tol) {
                return (x, k, true, tail);
            }
        }
        prev_norm = Some(norm);
    }
    (x, k, false, tail)
}

/// Lockstep restarted GMRES: one Krylov space per column, one shared sparse product per step.
/// Stops when every column's 2-norm residual is below `tol2` (which bounds its `∞`-norm).
fn gmres(
    h: &HitMatrix,
    scale: &[f64],
    b: &[f64],
    nc: usize,
    tol2: f64,
    s: &SolveSettings,
) -> (Vec<f64>, usize, bool) {
    let np = h.rows();
    let m = s.restart.max(1);
    let mut x = vec![0.0; b.len()];
    let mut iterations = 0;
    // Sequential, fixed-order column reductions keep the result independent of threads.
    let dots = |a: &[f64], c: &[f64]| -> Vec<f64> {
        let mut d = vec![0.0; nc];
        for p in 0..np {
            for k in 0..nc {
                d[k] += a[p * nc + k] * c[p * nc + k];
            }
        }
        d
    };
    let mut ax = vec![0.0; b.len()];
    loop {
        h.apply(scale, &x, nc, true, &mut ax);
        let r: Vec<f64> = b.iter().zip(&ax).map(|(bi, ai)| bi - ai).collect();
        let beta: Vec<f64> = dots(&r, &r).into_iter().map(f64::sqrt).collect();
        if beta.iter().all(|&bt| bt <= tol2) {
            return (x, iterations, true);
        }
        if iterations >= s.max_iterations {
            return (x, iterations, false);
        }
        let scale_cols = |v: &mut [f64], f: &[f64]| {
            for p in 0..np {
                for k in 0..nc {
                    v[p * nc + k] *= f[k];
                }
            }
        };
        let inv: Vec<f64> = beta
            .iter()
            .map(|&bt| if bt > 0.0 { 1.0 / bt } else { 0.0 })
            .collect();
        let mut v0 = r;
        scale_cols(&mut v0, &inv);
        let mut basis = vec![v0];
        // Hessenberg columns per RHS: hess[j][k] holds rows 0..=j+1 of column j for RHS k.
        let mut hess: Vec<Vec<Vec<f64>>> = Vec::with_capacity(m);
        let mut rot: Vec<Vec<(f64, f64)>> = Vec::with_capacity(m);
        let mut g: Vec<Vec<f64>> = beta.iter().map(|&bt| vec![bt]).collect();
        let mut steps = 0;
        for j in 0..m {
            let mut w = vec![0.0; b.len()];
            h.apply(scale, &basis[j], nc, true, &mut w);
            iterations += 1;
            let mut col = vec![vec![0.0; j + 2]; nc];
            // Modified Gram-Schmidt.
            for (i, vi) in basis.iter().enumerate() {
                let hij = dots(&w, vi);
                for p in 0..np {
                    for k in 0..nc {
                        w[p * nc + k] -= hij[k] * vi[p * nc + k];
                    }
                }
                for k in 0..nc {
                    col[k][i] = hij[k];
                }
            }
            let hn: Vec<f64> = dots(&w, &w).into_iter().map(f64::sqrt).collect();
            let inv: Vec<f64> = hn
                .iter()
                .map(|&x| if x > 1e-300 { 1.0 / x } else { 0.0 })
                .collect();
            scale_cols(&mut w, &inv);
            let mut rj = Vec::with_capacity(nc);
            for k in 0..nc {
                col[k][j + 1] = hn[k];
                // Apply the previous rotations, then a new one zeroing the subdiagonal.
                for (i, r) in rot.iter().enumerate() {
                    let (c, sn) = r[k];
                    let (a, bb) = (col[k][i], col[k][i + 1]);
                    col[k][i] = c * a + sn * bb;
                    col[k][i + 1] = -sn * a + c * bb;
                }
                let (a, bb) = (col[k][j], col[k][j + 1]);
                let den = a.hypot(bb);
                let (c, sn) = if den > 0.0 {
                    (a / den, bb / den)
                } else {
                    (1.0, 0.0)
                };
                col[k][j] = den;
                col[k][j + 1] = 0.0;
                let gj = g[k][j];
                g[k][j] = c * gj;
                g[k].push(-sn * gj);
                rj.push((c, sn));
            }
            rot.push(rj);
            hess.push(col);
            basis.push(w);
            steps = j + 1;
            let done = (0..nc).all(|k| g[k][j + 1].abs() <= tol2);
            if done || iterations >= s.max_iterations {
                break;
            }
        }
        // Back substitution per RHS, then x += V y.
        let mut y = vec![vec![0.0; steps]; nc];
        for k in 0..nc {
            for i in (0..steps).rev() {
                let mut acc = g[k][i];
                for jj in i + 1..steps {
                    acc -= hess[jj][k][i] * y[k][jj];
                }
                let d = hess[i][k][i];
                y[k][i] = if d != 0.0 { acc / d } else { 0.0 };
            }
        }
        for (i, vi) in basis.iter().take(steps).enumerate() {
            for p in 0..np {
                for k in 0..nc {
                    x[p * nc + k] += y[k][i] * vi[p * nc + k];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stiff "sphere" operator: every row sends occluded fraction `1 - f` uniformly to all points.
    fn uniform(np: usize, f: f64) -> HitMatrix {
        let w = (1.0 - f) / np as f64;
        HitMatrix::from_rows(
            (0..np)
                .map(|_| (0..np as u32).map(|j| (j, w)).collect())
                .collect(),
        )
    }

    #[test]
    fn gmres_solves_the_stiff_cavity_in_few_iterations() {
        // x = b + ρ(1-f) mean(x) with b = ρ f: x = ρ f / (1 - ρ (1 - f)).
        let (np, rho, f) = (200, 0.99, 0.01);
        let h = uniform(np, f);
        let scale = vec![rho; np];
        let b = vec![rho * f; np];
        let (x, st) = solve(&h, &scale, &b, 1, &SolveSettings::default(), None);
        let exact = rho * f / (1.0 - rho * (1.0 - f));
        for xi in &x {
            assert!((xi - exact).abs() < 1e-9, "{xi} vs {exact}");
        }
        println!("gmres {st:?}");
        assert!(st.converged && st.iterations <= 5, "{st:?}");
        assert!(st.error_bound.unwrap() < 1e-6 * rho * f);
        // Plain bounces at q = 0.9801 stop when q^k/(1-q) < 1e-6: ln(2e-8)/ln(q) ≈ 880 bounces.
        let js = SolveSettings {
            method: Method::Jacobi,
            ..Default::default()
        };
        let (xj, sj) = solve(&h, &scale, &b, 1, &js, None);
        println!("jacobi {sj:?}");
        assert!(
            sj.converged && (850..=900).contains(&sj.iterations),
            "{sj:?}"
        );
        // The tail estimate is honest: the true error is below twice the tolerance.
        assert!((xj[0] - exact).abs() < 2e-6 * rho * f, "{}", xj[0]);
    }

    #[test]
    fn fixed_bounces_are_a_truncated_neumann_series() {
        let h = uniform(3, 0.5);
        let scale = vec![0.5; 3];
        let b = vec![1.0, 0.0, 0.0, 2.0, 3.0, -1.0]; // 2 columns
        let (x, st) = solve(&h, &scale, &b, 2, &SolveSettings::default(), Some(2));
        // K = 0.5 * 0.5/3 * ones: K b per column = (1/12) * column sum.
        let kb = [(1.0 + 0.0 + 3.0) / 12.0, (0.0 + 2.0 - 1.0) / 12.0];
        let kkb = [kb[0] * 3.0 / 12.0, kb[1] * 3.0 / 12.0];
        for p in 0..3 {
            for c in 0..2 {
                let want = b[p * 2 + c] + kb[c] + kkb[c];
                assert!(
                    (x[p * 2 + c] - want).abs() < 1e-7,
                    "{} vs {want}",
                    x[p * 2 + c]
                );
            }
        }
        assert_eq!(st.iterations, 2);
    }
}
