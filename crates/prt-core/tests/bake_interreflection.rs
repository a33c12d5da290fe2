//! Interreflection on analytic scenes: the open sphere (a stiff cavity with a closed form), fixed
//! bounce counts against the solve, a closed box, and the solve's stopping rule.

mod bake_common;

use bake_common::*;
use prt_core::bake::analytic_scenes;
use prt_core::bake::*;

/// Area-weighted mean and its standard error (independent per-point errors).
fn weighted_mean(v: &[f64], sigma: &[f64], w: &[f64]) -> (f64, f64) {
    let ws: f64 = w.iter().sum();
    let m = v.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() / ws;
    let s = sigma
        .iter()
        .zip(w)
        .map(|(s, b)| (s * b).powi(2))
        .sum::<f64>()
        .sqrt()
        / ws;
    (m, s)
}

#[test]
fn open_sphere_stiff_interreflection() {
    // Inside a unit sphere (16 x 16 UV mesh, the polar cap of one ring removed: a 16-gon opening
    // with escape fraction f = 0.0094; the ideal spherical cap would be 0.0096), albedo 0.99,
    // uniform sky 1: wall radiance rho f / (1 - rho (1 - f)) = 0.481, q = rho (1 - f) = 0.981.
    // dB/df = 24 here, so 1e-3 in B needs f to 4e-5: 241 points x 65536 samples = 15.8 M rays
    // put the sampling sigma of B at ~1.5e-4, the 1e-3 target at ~6.7 sigma (asserted >= 5
    // below). Bounded time: a fixed sample count and at most 20 GMRES iterations (6 used); ~15 s
    // wall with obvhs on this 2-core machine shared with other jobs (~1.1 M rays/s).
    let rho = 0.99;
    let (mesh, f_cap) = analytic_scenes::open_sphere(16, 16, 1, rho);
    // Gather refinement off: check (2)'s oracle is the discrete system of the mesh's own points
    // (hidden gather points would solve a finer one; tests/gather_refine.rs covers those).
    let out = bake(
        &mesh,
        BakeSettings {
            bands: 1,
            samples: SampleCount::Fixed(65536),
            refine: RefineSettings {
                enabled: false,
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let st = out.report.solver.unwrap();
    println!("{}", out.report);
    assert!(st.converged && st.iterations <= 20, "{st:?}");
    let b = |f: f64| rho * f / (1.0 - rho * (1.0 - f));
    let np = out.points.len();
    let (fi, wi) = analytic_scenes::open_sphere_escape(&mesh, &out.points);
    let (fbar, _) = weighted_mean(&fi, &vec![0.0; np], &wi);
    // (1) Sampling: the bake's escape fractions match the exact ones within 3 reported sigma.
    let direct = out.direct.as_ref().unwrap();
    let v: Vec<f64> = (0..np).map(|p| direct[p] * SQRT_4PI / rho).collect();
    let sv: Vec<f64> = (0..np).map(|p| out.stderr[p] * SQRT_4PI / rho).collect();
    let (vbar, svbar) = weighted_mean(&v, &sv, &wi);
    // (2) Transport: given its own escape fractions, the discrete answer is B(vbar) (the
    // sphere's uniform form factors; second-order terms are ~1e-6).
    let e: Vec<f64> = (0..np)
        .map(|p| out.exit_radiance(p, &uniform_light(1))[0])
        .collect();
    let (ebar, _) = weighted_mean(&e, &vec![0.0; np], &wi);
    println!("f_cap {f_cap} f_mesh {fbar} f_bake {vbar} +- {svbar:e}; B {ebar} vs B(f_bake) {} vs B(f_mesh) {}", b(vbar), b(fbar));
    assert!(
        (vbar - fbar).abs() <= 3.0 * svbar,
        "escape {vbar} vs {fbar} (sigma {svbar:e})"
    );
    assert!(
        (ebar - b(vbar)).abs() < 1e-4,
        "transport: {ebar} vs {}",
        b(vbar)
    );
    // (3) End to end: within 1e-3 of the closed form, with the sampling sigma of B (dB/df times
    // that of the mean escape fraction) at most 1e-3 / 5: the target is met with margin.
    let db_df = rho * (1.0 - rho) / (1.0 - rho * (1.0 - fbar)).powi(2);
    let sigma_b = db_df * svbar;
    println!("B error {:e}, sigma_B {sigma_b:e}", (ebar - b(fbar)).abs());
    assert!(
        sigma_b <= 2e-4,
        "sigma_B {sigma_b:e}: too few samples for a 5-sigma margin"
    );
    assert!((ebar - b(fbar)).abs() < 1e-3, "{ebar} vs {}", b(fbar));
    // Every point: its own escape fraction plus the common bounce term, within 2e-3 (1e-3
    // common error plus ~4 sigma of the point's own escape estimate).
    for p in 0..np {
        let want = rho * fi[p] + rho * (1.0 - fi[p]) * b(fbar);
        assert!((e[p] - want).abs() < 2e-3, "point {p}: {} vs {want}", e[p]);
    }
}

#[test]
fn fixed_bounces_increase_monotonically_to_the_solve() {
    // K >= 0 and the direct exit radiance under uniform light is >= 0, so every added bounce adds
    // light: shadowed <= 1 bounce <= 2 bounces <= converged, pointwise; 0 bounces is shadowed.
    let mesh = analytic_scenes::open_box(3, Albedo::grey(0.8));
    let base = BakeSettings {
        bands: 2,
        samples: SampleCount::Fixed(64),
        ..Default::default()
    };
    let l = uniform_light(2);
    let run = |kind, bounces| {
        bake(
            &mesh,
            BakeSettings {
                kind,
                bounces,
                ..base.clone()
            },
        )
    };
    let sh = run(TransferKind::Shadowed, Bounces::Auto);
    let b0 = run(TransferKind::Interreflected, Bounces::Fixed(0));
    assert!(matches!(b0.plan.bounces, BouncePlan::None { .. }) && b0.report.solver.is_none());
    assert_eq!(sh.transfer, b0.transfer);
    let b1 = run(TransferKind::Interreflected, Bounces::Fixed(1));
    let b2 = run(TransferKind::Interreflected, Bounces::Fixed(2));
    let auto = run(TransferKind::Interreflected, Bounces::Auto);
    assert_eq!(b1.report.solver.unwrap().iterations, 1);
    // A fixed count computes exactly the bounces asked for: no solve error in its figures.
    assert_eq!((b1.solve_error, b2.report.errors.solve), (0.0, 0.0));
    assert!(auto.solve_error > 0.0);
    for p in 0..sh.points.len() {
        let e = [&sh, &b1, &b2, &auto].map(|o| o.exit_radiance(p, &l)[0]);
        assert!(
            e[0] < e[1] && e[1] < e[2] && e[2] < e[3] + 1e-12 && e[3] <= 0.8 + 1e-9,
            "point {p}: {e:?}"
        );
    }
}

#[test]
fn closed_box_lets_no_light_in() {
    // Albedo 1 inside a closed box: T_direct = 0 exactly (every ray hits: no leaks through
    // edges or corners), the singular system returns 0, and no error bound is claimed.
    let mesh = analytic_scenes::box_interior(3, Albedo::grey(1.0), true);
    let out = bake(
        &mesh,
        BakeSettings {
            bands: 2,
            samples: SampleCount::Fixed(128),
            ..Default::default()
        },
    );
    assert!(
        out.direct.as_ref().unwrap().iter().all(|&x| x == 0.0),
        "light leaked in"
    );
    assert!(out.transfer.iter().all(|&x| x == 0.0));
    let st = out.report.solver.unwrap();
    assert_eq!(st.contraction, 1.0);
    assert!(
        st.converged && st.error_bound.is_none() && st.inverse_bound.is_none(),
        "{st:?}"
    );
}

/// `SolveSettings::noise_fraction`: the solve stops once its rigorous bound is 10% of the direct
/// noise (the CLI's `auto`), in fewer iterations, and its answer differs from the 1e-6 solve by
/// no more than that bound (the bound is rigorous for both). The bound is part of the reported
/// error: every coefficient's, in quadrature.
#[test]
fn noise_fraction_stops_the_solve_at_a_fraction_of_the_noise() {
    let mesh = analytic_scenes::open_box(6, Albedo::grey(0.9));
    let tr = tracer(&mesh);
    let base = BakeSettings {
        bands: 3,
        kind: TransferKind::Interreflected,
        samples: SampleCount::Fixed(64),
        ..Default::default()
    };
    let tight = bake_with(tr.as_ref(), &mesh, base.clone());
    let mut loose_settings = base;
    loose_settings.solver.noise_fraction = Some(0.1);
    let loose = bake_with(tr.as_ref(), &mesh, loose_settings);
    let (st, sl) = (tight.report.solver.unwrap(), loose.report.solver.unwrap());
    println!("tight {st:?}\nloose {sl:?}");
    assert!(
        sl.iterations < st.iterations,
        "{} vs {}",
        sl.iterations,
        st.iterations
    );
    let noise = tight.report.stderr.rms / 3.0; // per coefficient: the norm over 9 coefficients
    let bound = sl.error_bound.unwrap();
    assert!(
        bound <= 0.101 * noise + 1e-6,
        "{bound:e} vs noise {noise:e}"
    );
    // The bound in the error figures: sqrt(|noise|² + |bias|² + 9 bound²) per point (grey: one
    // channel; 9 coefficients), to rounding.
    assert_eq!(loose.solve_error, bound);
    assert_eq!(loose.report.errors.solve, bound);
    assert!(bound > 0.0);
    for p in 0..loose.points.len() {
        let sq = |v: &[f64]| v[p * 9..(p + 1) * 9].iter().map(|x| x * x).sum::<f64>();
        let want = (sq(&loose.noise) + sq(&loose.bias) + 9.0 * bound * bound).sqrt();
        let got = loose.transfer_error(p);
        assert!(
            (got - want).abs() <= 1e-12 * want,
            "{p}: {got:e} vs {want:e}"
        );
    }
    let diff = tight
        .transfer
        .iter()
        .zip(&loose.transfer)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        diff <= bound + st.error_bound.unwrap(),
        "{diff:e} > {bound:e}"
    );
}
