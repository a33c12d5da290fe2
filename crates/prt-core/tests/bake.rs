//! Bake accuracy on analytic scenes (closed-form oracles), through the obvhs tracer; one test
//! checks that the brute-force reference gives the same bake bit for bit.
//!
//! `bake_common::tracer()` is the single place to switch backends. Sizes are chosen to keep the whole file
//! at a few seconds of CPU; the open sphere is the long one.

use glam::DVec3;
use prt_core::bake::analytic_scenes::{self, polygon_form_factor};
use prt_core::bake::transfer::unshadowed_glossy;
use prt_core::bake::*;
use prt_core::sh::legendre::legendre_p;
use prt_core::sh::quadrature::gauss_legendre;
use prt_core::sh::{eval_basis_f64, Evaluator64};
use prt_core::tracer::BruteForceTracer;
use std::f64::consts::PI;

mod bake_common;

use bake_common::*;

#[test]
fn brute_force_and_obvhs_bake_identically() {
    // Both tracers validate triangles the same way and share the watertight kernel and the
    // smaller-id tie-break, so every hit (id, t, u, v) and every occlusion answer is the same:
    // the whole bake (interreflected, glossy, adaptive) must agree bit for bit, not merely
    // within its error estimate.
    let mesh = analytic_scenes::well(1.0, 1.5, 16, 2, 0.8);
    let s = BakeSettings {
        bands: 3,
        glossy: true,
        samples: SampleCount::Adaptive {
            target: 5e-3,
            min: 32,
            max: 256,
        },
        seed: 9,
        ..Default::default()
    };
    let brute = BruteForceTracer::build(mesh.triangles());
    let a = bake_with(&brute, &mesh, s.clone());
    let b = bake(&mesh, s);
    assert!(a.report.rays > 0 && a.report.solver.is_some());
    assert_eq!(
        (a.report.tracer.as_str(), b.report.tracer.as_str()),
        ("brute", "obvhs")
    );
    assert_eq!(a.report.rays, b.report.rays);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.transfer), bits(&b.transfer));
    assert_eq!(bits(&a.stderr), bits(&b.stderr));
    assert_eq!(
        bits(a.glossy.as_ref().unwrap()),
        bits(b.glossy.as_ref().unwrap())
    );
}

/// Independent oracle for unshadowed transfer: the clamped cosine's ZH coefficients
/// `z_l = 2π ∫_0^1 t sqrt((2l+1)/4π) P_l(t) dt` by Gauss-Legendre (exact: the integrand is a
/// polynomial), rotated to `n` by `f_lm = sqrt(4π/(2l+1)) z_l y_lm(n)`, times `ρ/π`.
fn zh_oracle(bands: usize, n: DVec3, rho: f64) -> Vec<f64> {
    let g = gauss_legendre(bands + 2).expect("at least 1 point");
    let (x, w) = (g.x, g.w);
    let y = eval_basis_f64(bands, n.to_array());
    let mut out = vec![0.0; bands * bands];
    for l in 0..bands {
        let k = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
        let z: f64 = x
            .iter()
            .zip(&w)
            .map(|(xi, wi)| {
                let t = 0.5 * (xi + 1.0);
                0.5 * wi * 2.0 * PI * t * k * legendre_p(l, t)
            })
            .sum();
        for m in 0..2 * l + 1 {
            let i = l * l + m;
            out[i] = rho / PI * (4.0 * PI / (2 * l + 1) as f64).sqrt() * z * y[i];
        }
    }
    out
}

#[test]
fn unshadowed_is_the_rotated_clamped_cosine() {
    // RGB per-face albedo on the open box: every point is exact (no rays), per channel.
    let faces = vec![
        [0.2, 0.5, 0.9],
        [1.0, 0.0, 0.3],
        [0.7, 0.7, 0.7],
        [0.1, 0.2, 0.3],
        [0.5, 0.5, 0.0],
    ];
    let mesh = analytic_scenes::open_box(3, Albedo::PerFace(faces));
    let settings = BakeSettings {
        bands: 6,
        kind: TransferKind::Unshadowed,
        ..Default::default()
    };
    let out = bake(&mesh, settings);
    assert_eq!(out.report.rays, 0);
    assert_eq!(out.channels, 3);
    for p in 0..out.points.len() {
        let n = out.points.normal[p].unwrap();
        for c in 0..3 {
            let want = zh_oracle(6, n, out.points.albedo[p][c]);
            for (a, b) in out.transfer_of(p, c).iter().zip(&want) {
                // Rounding only: both sides are sums of a few O(1) terms.
                assert!((a - b).abs() < 1e-14, "point {p} channel {c}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn convex_mesh_traces_no_rays_and_reflects_rho() {
    let rho = 0.7;
    let mesh = analytic_scenes::convex_sphere(24, 12, rho);
    let settings = BakeSettings {
        bands: 4,
        glossy: true,
        ..Default::default()
    };
    let b = Bake::new(&mesh, settings.clone()).unwrap();
    let plan = b.plan().clone();
    assert_eq!(plan.points_unoccluded, plan.points);
    assert_eq!(
        (plan.points_traced, plan.points_traced_glossy, plan.max_rays),
        (0, 0, 0)
    );
    assert!(
        matches!(plan.bounces, BouncePlan::None { .. }),
        "{:?}",
        plan.bounces
    );
    let tr = tracer(&mesh);
    let out = b.run(tr.as_ref()).unwrap();
    assert_eq!(out.report.rays, 0);
    assert!(out.report.solver.is_none());
    let unsh = bake(
        &mesh,
        BakeSettings {
            kind: TransferKind::Unshadowed,
            ..settings
        },
    );
    // Bit-identical to the unshadowed bake, and exit radiance under uniform light 1 is rho.
    assert_eq!(out.transfer, unsh.transfer);
    let ev = Evaluator64::new(4).unwrap();
    let mut g = vec![0.0; 256];
    for p in 0..out.points.len() {
        let e = out.exit_radiance(p, &uniform_light(4));
        assert!((e[0] - rho).abs() < 1e-14, "{}", e[0]);
        unshadowed_glossy(&ev, out.points.normal[p].unwrap(), &mut g);
        assert_eq!(out.glossy_of(p, 0).unwrap(), &g[..]);
    }
}

#[test]
fn split_normals_give_per_corner_transfer() {
    // A cube with faceVarying flat normals: each of the 8 corners splits into 3 points, every
    // point's tangent plane is a face plane (convex: no rays), transfer per corner is exact.
    let pos: Vec<[f32; 3]> = (0..8)
        .map(|k| [(k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32])
        .collect();
    let quads: [([u32; 4], [f32; 3]); 6] = [
        ([0, 2, 3, 1], [0., 0., -1.]),
        ([4, 5, 7, 6], [0., 0., 1.]),
        ([0, 1, 5, 4], [0., -1., 0.]),
        ([2, 6, 7, 3], [0., 1., 0.]),
        ([0, 4, 6, 2], [-1., 0., 0.]),
        ([1, 3, 7, 5], [1., 0., 0.]),
    ];
    let mut idx = Vec::new();
    let mut nrm = Vec::new();
    for (q, n) in quads {
        idx.push([q[0], q[1], q[2]]);
        idx.push([q[0], q[2], q[3]]);
        nrm.push([n; 3]);
        nrm.push([n; 3]);
    }
    let mesh =
        BakeMesh::from_parts(pos, idx, Normals::PerCorner(nrm.clone()), Albedo::grey(0.5)).unwrap();
    let b = Bake::new(
        &mesh,
        BakeSettings {
            bands: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let plan = b.plan();
    assert_eq!(
        (
            plan.vertices,
            plan.points,
            plan.split_vertices,
            plan.points_traced
        ),
        (8, 24, 8, 0)
    );
    let tr = tracer(&mesh);
    let out = b.run(tr.as_ref()).unwrap();
    assert_eq!(out.report.rays, 0);
    for (t, corners) in out.points.corner_points.iter().enumerate() {
        for (k, &p) in corners.iter().enumerate() {
            let n = DVec3::from_array(nrm[t][k].map(|x| x as f64));
            let want = zh_oracle(3, n, 0.5);
            for (a, b) in out.transfer_of(p as usize, 0).iter().zip(&want) {
                assert!((a - b).abs() < 1e-14);
            }
        }
    }
}

/// Top rim polygon of `analytic_scenes::well`, as the mesh stores it (f32).
fn well_rim(r: f64, h: f64, segments: usize) -> Vec<[f64; 3]> {
    (0..segments)
        .map(|s| {
            let a = 2.0 * PI * s as f64 / segments as f64;
            [
                (r * a.cos()) as f32 as f64,
                (r * a.sin()) as f32 as f64,
                h as f32 as f64,
            ]
        })
        .collect()
}

#[test]
fn well_bottom_sees_sin2_alpha() {
    // r = 1, h = 2: alpha = atan(1/2), sin^2 alpha = 0.2. The 64-gon opening is smaller than the
    // disk: its exact (Lambert) form factor is the tight oracle; sin^2 alpha differs by ~3e-4.
    // 193 points x 4096 samples: ~0.8 M rays.
    let (r, h, segs) = (1.0, 2.0, 64);
    let mesh = analytic_scenes::well(r, h, segs, 1, 1.0);
    let s = BakeSettings {
        bands: 3,
        kind: TransferKind::Shadowed,
        samples: SampleCount::Fixed(4096),
        ..Default::default()
    };
    let out = bake(&mesh, s);
    let sin2 = (r * r) / (r * r + h * h);
    let fpoly = polygon_form_factor([0.0; 3], [0.0, 0.0, 1.0], &well_rim(r, h, segs));
    let vis = out.transfer_of(0, 0)[0] * SQRT_4PI;
    let sigma = out.stderr[0] * SQRT_4PI;
    println!(
        "well: visible {vis} sigma {sigma:e} polygon {fpoly} sin2 {sin2} rays {}",
        out.report.rays
    );
    // Randomised QMC: well below the binomial sqrt(0.2 · 0.8 / 4096) = 6.25e-3 of independent
    // samples. (The reported noise is pooled with the bottom points of similar visibility,
    // `bake/estimate/pooling.rs`.)
    assert!(sigma > 0.0 && sigma < 2e-3, "sigma {sigma}");
    assert!(
        (vis - fpoly).abs() <= 3.0 * sigma,
        "{vis} vs polygon {fpoly} (3 sigma = {})",
        3.0 * sigma
    );
    assert!(
        (fpoly - sin2).abs() < 5e-4 && (vis - sin2).abs() <= 3.0 * sigma + (fpoly - sin2).abs()
    );
    // Coefficients odd in x or y vanish by the 64-gon's symmetry: within 4 of their own sigma.
    for i in [1, 3, 4, 5, 7] {
        let t = out.transfer_of(0, 0)[i];
        assert!(
            t.abs() <= 4.0 * out.stderr[i],
            "coefficient {i}: {t} vs sigma {}",
            out.stderr[i]
        );
    }
}

#[test]
fn adaptive_sampling_meets_its_target() {
    // Target 5e-3 on the norm of the transfer's standard error (3 bands). ~0.5 M rays.
    let (r, h, segs) = (1.0, 2.0, 64);
    let mesh = analytic_scenes::well(r, h, segs, 1, 1.0);
    let target = 5e-3;
    let s = BakeSettings {
        bands: 3,
        kind: TransferKind::Shadowed,
        samples: SampleCount::Adaptive {
            target,
            min: 64,
            max: 8192,
        },
        ..Default::default()
    };
    let out = bake(&mesh, s);
    println!("{}", out.report);
    // Each point samples until its own estimate meets the target; the reported noise of a
    // point whose samples may have missed a rare event (here the fully open rim) is pooled with
    // its neighbours' (`bake/estimate/pooling.rs`) and may exceed it a little.
    assert!(out.report.stderr.rms <= target, "{:?}", out.report.stderr);
    assert!(
        out.report.stderr.max <= 1.1 * target,
        "{:?}",
        out.report.stderr
    );
    assert!(out.report.samples_min >= 64 && out.report.samples_max <= 8192);
    assert!(
        out.report.samples_min < out.report.samples_max,
        "counts adapt per point: {:?}",
        out.report
    );
    let fpoly = polygon_form_factor([0.0; 3], [0.0, 0.0, 1.0], &well_rim(r, h, segs));
    let vis = out.transfer_of(0, 0)[0] * SQRT_4PI;
    assert!(
        (vis - fpoly).abs() <= 3.0 * out.stderr[0] * SQRT_4PI,
        "{vis} vs {fpoly}"
    );
}

#[test]
fn white_furnace_open_box() {
    // Albedo 1, uniform light 1: exit radiance 1 everywhere (exact for the discrete transport:
    // each sample either sees the sky or a point of radiance 1). 125 points x 64 samples.
    let mesh = analytic_scenes::open_box(4, Albedo::grey(1.0));
    let s = BakeSettings {
        bands: 3,
        samples: SampleCount::Fixed(64),
        glossy: true,
        ..Default::default()
    };
    let out = bake(&mesh, s.clone());
    let st = out.report.solver.unwrap();
    println!("furnace: {st:?}");
    assert!(st.converged);
    let l = uniform_light(3);
    let mut worst = 0.0f64;
    for p in 0..out.points.len() {
        worst = worst.max((out.exit_radiance(p, &l)[0] - 1.0).abs());
        // Transferred incident radiance is 1 over the whole hemisphere: M_00 = 2π y_00² = 1/2.
        let m = out.glossy_of(p, 0).unwrap();
        assert!((m[0] - 0.5).abs() < 1e-5, "glossy M_00 = {}", m[0]);
    }
    println!("furnace worst |L_out - 1| = {worst:e}");
    // Solver tolerance 1e-6 relative; the bound it reports must cover the true error.
    assert!(worst < 1e-5, "worst {worst}");
    assert!(
        worst <= st.error_bound.unwrap() * SQRT_4PI + 1e-12,
        "worst {worst} > bound {:?}",
        st.error_bound
    );
    // Plain bounces reach the same answer, with more iterations.
    let js = BakeSettings {
        glossy: false,
        solver: SolveSettings {
            method: Method::Jacobi,
            ..s.solver
        },
        ..s.clone()
    };
    let j = bake(&mesh, js);
    let sj = j.report.solver.unwrap();
    println!("furnace jacobi: {sj:?}");
    assert!(
        sj.converged && sj.iterations > st.iterations,
        "jacobi {sj:?} vs gmres {st:?}"
    );
    for p in 0..out.points.len() {
        assert!((j.exit_radiance(p, &l)[0] - 1.0).abs() < 1e-5);
    }
    // RGB albedo (1, 0.5, 0): red stays 1, blue is 0; green is at least its direct part and
    // at most 0.5 (radiance never exceeds albedo times the sky's 1). Three channels.
    let rgb = analytic_scenes::open_box(4, Albedo::Constant([1.0, 0.5, 0.0]));
    let o = bake(&rgb, s);
    assert_eq!((o.channels, o.glossy_channels), (3, 3));
    let d = o.direct.as_ref().unwrap();
    for p in 0..o.points.len() {
        let e = o.exit_radiance(p, &l);
        let direct_green = d[(p * 3 + 1) * 9] * SQRT_4PI;
        assert!((e[0] - 1.0).abs() < 1e-5 && e[2] == 0.0, "{e:?}");
        assert!(
            e[1] >= direct_green - 1e-12 && e[1] <= 0.5 + 1e-9 && e[1] > direct_green,
            "{e:?} direct {direct_green}"
        );
        // Red glossy: incident radiance 1 over the hemisphere again; blue sees only the sky.
        let (mr, mb) = (o.glossy_of(p, 0).unwrap()[0], o.glossy_of(p, 2).unwrap()[0]);
        assert!((mr - 0.5).abs() < 1e-5 && mb < mr, "red {mr} blue {mb}");
    }
}

#[test]
fn zero_albedo_skips_everything_diffuse() {
    let mesh = analytic_scenes::open_box(3, Albedo::grey(0.0));
    let b = Bake::new(&mesh, BakeSettings::default()).unwrap();
    assert_eq!(b.plan().points_traced, 0);
    assert_eq!(
        b.plan().bounces,
        BouncePlan::None {
            reason: "albedo is zero everywhere".into()
        }
    );
    let tr = tracer(&mesh);
    let out = b.run(tr.as_ref()).unwrap();
    assert_eq!(out.report.rays, 0);
    assert!(out.transfer.iter().all(|&x| x == 0.0));
    println!("{}", b.plan());
    let back: BakePlan = serde_json::from_str(&b.plan().to_json()).unwrap();
    assert_eq!(&back, b.plan());
}

#[test]
fn deterministic_across_thread_counts() {
    // Interreflected + glossy + adaptive on a small well: bit-identical with 1 and 2 threads.
    let mesh = analytic_scenes::well(1.0, 1.0, 16, 2, 0.8);
    let s = BakeSettings {
        bands: 3,
        glossy: true,
        samples: SampleCount::Adaptive {
            target: 5e-3,
            min: 32,
            max: 512,
        },
        seed: 42,
        ..Default::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| bake(&mesh, s.clone()))
    };
    let (a, b) = (run(1), run(2));
    assert!(a.report.rays > 0 && a.report.solver.is_some());
    assert_eq!(a.report.rays, b.report.rays);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.transfer), bits(&b.transfer));
    assert_eq!(bits(&a.stderr), bits(&b.stderr));
    assert_eq!(
        bits(a.glossy.as_ref().unwrap()),
        bits(b.glossy.as_ref().unwrap())
    );
    // A different seed gives different samples.
    let c = bake(&mesh, BakeSettings { seed: 43, ..s });
    assert_ne!(bits(&a.transfer), bits(&c.transfer));
}

/// Solid angle of a planar convex polygon seen from the origin (fan from its centroid, Van
/// Oosterom & Strackee 1983 per triangle).
fn polygon_solid_angle(verts: &[[f64; 3]]) -> f64 {
    let c = verts
        .iter()
        .fold(DVec3::ZERO, |a, v| a + DVec3::from_array(*v))
        / verts.len() as f64;
    (0..verts.len())
        .map(|i| {
            let (a, b) = (
                DVec3::from_array(verts[i]),
                DVec3::from_array(verts[(i + 1) % verts.len()]),
            );
            let num = c.dot(a.cross(b)).abs();
            let (lc, la, lb) = (c.length(), a.length(), b.length());
            let den = lc * la * lb + c.dot(a) * lb + c.dot(b) * la + a.dot(b) * lc;
            2.0 * num.atan2(den)
        })
        .sum()
}

#[test]
fn glossy_matrix_of_the_well_bottom() {
    // M_00 = ∫_H V y_00² dω = Ω_visible / 4π at the bottom centre, within 3 of its reported
    // standard errors. 97 points x 1024 samples, twice (diffuse and glossy).
    let (r, h, segs) = (1.0, 2.0, 32);
    let mesh = analytic_scenes::well(r, h, segs, 1, 1.0);
    let s = BakeSettings {
        bands: 2,
        kind: TransferKind::Shadowed,
        glossy: true,
        samples: SampleCount::Fixed(1024),
        ..Default::default()
    };
    let out = bake(&mesh, s);
    let m = out.glossy_of(0, 0).unwrap();
    let want = polygon_solid_angle(&well_rim(r, h, segs)) / (4.0 * PI);
    let sigma = out.glossy_stderr.as_ref().unwrap()[0];
    println!("glossy M_00 {} vs {want}, sigma {sigma:e}", m[0]);
    assert!(
        sigma > 0.0 && (m[0] - want).abs() <= 3.0 * sigma,
        "{} vs {want}",
        m[0]
    );
    // Symmetric: M_ij = M_ji up to rounding (the estimator sums y_i y_j).
    for i in 0..4 {
        for j in 0..4 {
            assert!((m[i * 4 + j] - m[j * 4 + i]).abs() < 1e-15);
        }
    }
    assert_eq!(out.report.rays_glossy, out.report.rays_diffuse);
}

#[test]
fn bad_settings_are_errors() {
    let mesh = analytic_scenes::open_box(2, Albedo::grey(0.5));
    let bad = [
        BakeSettings {
            bands: 0,
            ..Default::default()
        },
        BakeSettings {
            samples: SampleCount::Fixed(1),
            ..Default::default()
        },
        BakeSettings {
            replicates: 1,
            ..Default::default()
        },
        BakeSettings {
            samples: SampleCount::Adaptive {
                target: f64::NAN,
                min: 8,
                max: 64,
            },
            ..Default::default()
        },
        BakeSettings {
            samples: SampleCount::Adaptive {
                target: 1e-3,
                min: 64,
                max: 8,
            },
            ..Default::default()
        },
        BakeSettings {
            solver: SolveSettings {
                tolerance: 0.0,
                ..Default::default()
            },
            ..Default::default()
        },
        BakeSettings {
            refine: RefineSettings {
                edge_ratio: f64::NAN,
                ..Default::default()
            },
            ..Default::default()
        },
        BakeSettings {
            refine: RefineSettings {
                max_depth: 17,
                ..Default::default()
            },
            ..Default::default()
        },
    ];
    for s in bad {
        assert!(Bake::new(&mesh, s.clone()).is_err(), "{s:?}");
    }
}

#[test]
fn random_sampling_is_unbiased_and_noisier_than_sobol() {
    // Same well bottom, 1024 samples: both estimates within 3 sigma of the polygon oracle, and
    // plain Monte Carlo's reported sigma (≈ sqrt(F(1-F)/N) = 0.0125) well above the scrambled
    // net's. 97 points x 1024 samples, twice.
    let (r, h, segs) = (1.0, 2.0, 32);
    let mesh = analytic_scenes::well(r, h, segs, 1, 1.0);
    let fpoly = polygon_form_factor([0.0; 3], [0.0, 0.0, 1.0], &well_rim(r, h, segs));
    let mut sig = Vec::new();
    for strategy in [Strategy::Sobol, Strategy::Random] {
        let s = BakeSettings {
            bands: 1,
            kind: TransferKind::Shadowed,
            samples: SampleCount::Fixed(1024),
            strategy,
            ..Default::default()
        };
        let out = bake(&mesh, s);
        let vis = out.transfer_of(0, 0)[0] * SQRT_4PI;
        let sigma = out.stderr[0] * SQRT_4PI;
        println!("{strategy:?}: {vis} +- {sigma:e} vs {fpoly}");
        assert!(
            (vis - fpoly).abs() <= 3.0 * sigma,
            "{strategy:?}: {vis} vs {fpoly} (sigma {sigma:e})"
        );
        sig.push(sigma);
    }
    let mc = (fpoly * (1.0 - fpoly) / 1024.0).sqrt();
    assert!(
        sig[1] > 0.5 * mc && sig[1] < 2.0 * mc,
        "MC sigma {} vs sqrt(F(1-F)/N) {mc}",
        sig[1]
    );
    assert!(sig[1] > 2.0 * sig[0], "sobol {} random {}", sig[0], sig[1]);
}
