//! The solver against dense elimination and closed forms on small and stiff systems.

use super::*;
use crate::bake::bounce::hit_matrix::HitMatrix;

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

/// A random sparse non-negative operator (8 entries per row, row sums `q`): small enough to
/// solve densely by Gaussian elimination, the oracle.
fn random_rows(np: usize, q: f64, seed: u64) -> HitMatrix {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as f64 / (1u64 << 31) as f64
    };
    HitMatrix::from_rows(
        (0..np)
            .map(|_| {
                let mut cols: Vec<u32> = (0..8).map(|_| (next() * np as f64) as u32).collect();
                cols.sort_unstable();
                cols.dedup();
                let w: Vec<f64> = cols.iter().map(|_| 0.1 + next()).collect();
                let sum: f64 = w.iter().sum();
                cols.into_iter()
                    .zip(w.into_iter().map(|x| q * x / sum))
                    .collect()
            })
            .collect(),
    )
}

#[test]
fn gmres_error_is_within_its_rigorous_bound_against_a_dense_solve() {
    let (np, nc) = (300, 3);
    let h = random_rows(np, 0.97, 7);
    let scale = vec![1.0; np];
    let b: Vec<f64> = (0..np * nc)
        .map(|i| ((i * 37 % 101) as f64 / 101.0) - 0.3)
        .collect();
    // Dense (I - K) per column, eliminated with partial pivoting.
    let mut a = vec![0.0; np * np];
    for p in 0..np {
        a[p * np + p] = 1.0;
        let (cols, w) = h.row(p);
        for (&c, &wc) in cols.iter().zip(w) {
            a[p * np + c as usize] -= wc;
        }
    }
    let mut exact = vec![0.0; np * nc];
    for c in 0..nc {
        let mut m = a.clone();
        let mut rhs: Vec<f64> = (0..np).map(|p| b[p * nc + c]).collect();
        for k in 0..np {
            let piv = (k..np)
                .max_by(|&i, &j| m[i * np + k].abs().total_cmp(&m[j * np + k].abs()))
                .unwrap();
            for j in 0..np {
                m.swap(k * np + j, piv * np + j);
            }
            rhs.swap(k, piv);
            for i in k + 1..np {
                let f = m[i * np + k] / m[k * np + k];
                for j in k..np {
                    m[i * np + j] -= f * m[k * np + j];
                }
                rhs[i] -= f * rhs[k];
            }
        }
        for k in (0..np).rev() {
            let mut acc = rhs[k];
            for j in k + 1..np {
                acc -= m[k * np + j] * exact[j * nc + c];
            }
            exact[k * nc + c] = acc / m[k * np + k];
        }
    }
    // A tight Krylov budget (restart 4 of f32 vectors) must still meet the tolerance.
    let s = SolveSettings {
        krylov_memory: 5 * np * nc * 4,
        ..Default::default()
    };
    assert_eq!(restart_length(&s, np * nc), 4);
    let (x, st) = solve(&h, &scale, &b, nc, &s, None);
    let err = x
        .iter()
        .zip(&exact)
        .fold(0.0f64, |m, (a, e)| m.max((a - e).abs()));
    let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let bound = st.error_bound.unwrap();
    println!("{st:?} err {err:e}");
    assert!(st.converged, "{st:?}");
    // The bound is rigorous (the error is below it, up to the dense oracle's own rounding)
    // and meets the 1e-6 relative tolerance.
    assert!(err <= bound + 1e-12, "{err:e} > {bound:e}");
    assert!(bound <= 1e-6 * bmax, "{bound:e}");
}

/// `solve_with_progress` reports every iteration, so a caller cancelling from its progress
/// callback (the Python module on Ctrl-C) is heard within one product: GMRES, Jacobi to a
/// tolerance and fixed bounces each tick exactly `iterations` times, counting 1, 2, ... of
/// their cap; and a callback that unwinds at iteration 3 stops the solve there.
#[test]
fn the_solve_reports_every_iteration_and_stops_when_its_progress_unwinds() {
    use std::sync::Mutex;
    let (np, rho, f) = (200, 0.99, 0.01);
    let h = uniform(np, f);
    let (scale, b) = (vec![rho; np], vec![rho * f; np]);
    let jacobi = SolveSettings {
        method: Method::Jacobi,
        ..Default::default()
    };
    let cases = [
        (SolveSettings::default(), None),
        (jacobi, None),
        (SolveSettings::default(), Some(40)),
    ];
    for (settings, fixed) in cases {
        let ticks = Mutex::new(Vec::new());
        let (_, st) = solve_with_progress(&h, &scale, &b, 1, &settings, fixed, &|p| {
            ticks.lock().unwrap().push(p)
        });
        let ticks = ticks.into_inner().unwrap();
        let cap = fixed.unwrap_or(settings.max_iterations);
        assert_eq!(ticks.len(), st.iterations, "{settings:?} {fixed:?}");
        for (k, p) in ticks.iter().enumerate() {
            assert_eq!((p.phase, p.done, p.total), ("solve", k + 1, cap));
        }
    }
    let seen = std::sync::atomic::AtomicUsize::new(0);
    let r = std::panic::catch_unwind(|| {
        solve_with_progress(&h, &scale, &b, 1, &jacobi, Some(40), &|p| {
            seen.store(p.done, std::sync::atomic::Ordering::Relaxed);
            if p.done == 3 {
                std::panic::panic_any("cancelled");
            }
        })
    });
    assert!(r.is_err());
    assert_eq!(seen.into_inner(), 3);
}
