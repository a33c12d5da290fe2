//! Bounces off a coarse receiver (a geodesic sphere 5 cm above a floor of two triangles) and the
//! bake's error estimate.
//!
//! Oracles: the same scene with the floor tessellated 32 x 32 (where interpolating the floor's
//! transfer is accurate; that scene agrees with an independent path tracer within 0.25% on average,
//! tests/python/pathtrace), and the spread of the bake over independent seeds for the reported noise.
//! Lighting: a uniform sky of radiance 1. Albedo 0.8 grey.

use glam::Vec3;
use prt_core::bake::*;
use prt_core::tracer::ObvhsTracer;
use prt_test_support::mesh::{icosphere, plane};

fn scene(floor_cells: u32) -> BakeMesh {
    let mut m = icosphere(3, Vec3::new(0.0, 0.55, 0.0), 0.5);
    m.append(&plane(Vec3::ZERO, Vec3::Y, 2.0, floor_cells));
    BakeMesh::from_parts(m.positions, m.indices, Normals::Computed, Albedo::grey(0.8)).unwrap()
}

/// Sphere vertices facing down (where the floor's bounce matters): the first 642 points are
/// the sphere's.
fn lower_points(mesh: &BakeMesh) -> Vec<usize> {
    (0..642)
        .filter(|&v| mesh.positions()[v][1] < 0.45)
        .collect()
}

fn settings(samples: usize, seed: u64, refine: bool) -> BakeSettings {
    BakeSettings {
        bands: 3,
        kind: TransferKind::Interreflected,
        samples: SampleCount::Fixed(samples),
        seed,
        refine: RefineSettings {
            enabled: refine,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn sky() -> Vec<f64> {
    let mut l = vec![0.0; 9];
    l[0] = (4.0 * std::f64::consts::PI).sqrt();
    l
}

fn bake(mesh: &BakeMesh, s: BakeSettings) -> BakeOutput {
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    Bake::new(mesh, s).unwrap().run(&tracer).unwrap()
}

/// Mean |a - b| / mean b over the lower sphere points.
fn mean_difference(a: &BakeOutput, b: &BakeOutput, pts: &[usize]) -> f64 {
    let l = sky();
    let (mut d, mut s) = (0.0, 0.0);
    for &p in pts {
        let (x, y) = (a.exit_radiance(p, &l)[0], b.exit_radiance(p, &l)[0]);
        d += (x - y).abs();
        s += y;
    }
    d / s
}

#[test]
fn a_refined_two_triangle_floor_bounces_like_a_finely_tessellated_one() {
    let coarse = scene(1);
    let fine = scene(32);
    let pts = lower_points(&coarse);
    let reference = bake(&fine, settings(1024, 1, true));
    let refined = bake(&coarse, settings(1024, 2, true));
    let unrefined = bake(&coarse, settings(1024, 2, false));
    let r = &refined.report.refinement;
    assert_eq!(r.refined_triangles, 2, "{r:?}");
    assert!(r.hidden_points > 50, "{r:?}");
    // Noise at 1024 samples is ~0.3% per point (both bakes), so 1% is well above it; without
    // refinement the floor under the sphere is gathered as if lit by the open sky: ~6% too bright.
    let on = mean_difference(&refined, &reference, &pts);
    let off = mean_difference(&unrefined, &reference, &pts);
    assert!(on < 0.01, "refined: {on}");
    assert!(off > 0.03, "unrefined: {off}");
    // And the discretisation estimate sees it: the unrefined bake reports a bias of the size it
    // makes (within a factor 2, RMS over the lower points), the refined one a small one.
    let l: Vec<[f64; 3]> = sky().iter().map(|&x| [x; 3]).collect();
    let rms = |v: Vec<f64>| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let measured = rms(pts
        .iter()
        .map(|&p| unrefined.exit_radiance(p, &sky())[0] - reference.exit_radiance(p, &sky())[0])
        .collect());
    let reported = rms(pts
        .iter()
        .map(|&p| unrefined.exit_radiance_error(p, &l)[0])
        .collect());
    assert!(
        (0.5..=2.0).contains(&(measured / reported)),
        "unrefined: measured {measured}, reported {reported}"
    );
    assert!(
        refined.report.errors.discretisation.rms < 0.3 * unrefined.report.errors.discretisation.rms
    );
}

#[test]
fn a_dense_receiver_needs_almost_no_refinement() {
    // The 32 x 32 floor: only cells near the sphere are refined; the hidden points (an eighth of
    // the samples each) cost under 10% of the bake's samples.
    let fine = scene(32);
    let out = bake(&fine, settings(512, 1, true));
    let r = &out.report.refinement;
    let points = out.points.len() as f64;
    let extra = r.hidden_points as f64 * r.hidden_samples as f64 / (points * 512.0);
    assert!(extra < 0.1, "{r:?}: {extra}");
}

#[test]
fn reported_noise_matches_the_spread_over_seeds() {
    // 8 independent bakes (seeds) of the refined coarse scene at 256 samples: the RMS over the
    // lower points of the per-point standard deviation over seeds of the exit radiance, against
    // the RMS of the reported noise (the bake's estimate of one bake's 1-sigma error; the bias
    // part is the same in every seed and taken out by using the noise alone). A factor 2 either
    // way: 8 seeds estimate a standard deviation to about 25%.
    let coarse = scene(1);
    let pts = lower_points(&coarse);
    let runs: Vec<BakeOutput> = (0..8)
        .map(|s| bake(&coarse, settings(256, 100 + s, true)))
        .collect();
    let l = sky();
    let mut spread2 = 0.0;
    let mut reported2 = 0.0;
    for &p in &pts {
        let x: Vec<f64> = runs.iter().map(|o| o.exit_radiance(p, &l)[0]).collect();
        let m = x.iter().sum::<f64>() / 8.0;
        spread2 += x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 7.0;
        let nc = 9;
        let noise = &runs[0].noise[p * nc..(p + 1) * nc];
        reported2 += noise
            .iter()
            .zip(&l)
            .map(|(n, li)| (n * li).powi(2))
            .sum::<f64>();
    }
    let ratio = (spread2 / reported2).sqrt();
    assert!((0.5..=2.0).contains(&ratio), "spread / reported = {ratio}");
}

#[test]
fn refined_bakes_are_identical_across_shards_and_thread_counts() {
    let coarse = scene(1);
    let tracer = ObvhsTracer::build(coarse.triangles()).unwrap();
    let job = Bake::new(&coarse, settings(64, 3, true)).unwrap();
    let whole = job.run(&tracer).unwrap();
    let parts: Vec<ShardResult> = (0..3)
        .map(|i| {
            Bake::new(&coarse, settings(64, 3, true))
                .unwrap()
                .run_shard(&tracer, Shard::new(i, 3).unwrap(), &|_| {})
                .unwrap()
        })
        .collect();
    let merged = Bake::new(&coarse, settings(64, 3, true))
        .unwrap()
        .finish(&tracer, parts, &|_| {})
        .unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&whole.transfer), bits(&merged.transfer));
    assert_eq!(bits(&whole.noise), bits(&merged.noise));
    assert_eq!(bits(&whole.bias), bits(&merged.bias));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            Bake::new(&coarse, settings(64, 3, true))
                .unwrap()
                .run(&tracer)
                .unwrap()
        });
    assert_eq!(bits(&whole.transfer), bits(&one.transfer));
    assert_eq!(bits(&whole.bias), bits(&one.bias));
}

#[test]
fn located_hits_solve_to_the_same_bits_as_hits_located_per_product() {
    // The solve keeps every bounce hit located when its budget allows (`located_memory`) and
    // locates them on every product otherwise; both add the same f32 weights in the same order,
    // so a bake gives the same bits either way, here with hits on refined leaves (the quadtree
    // path) and on plain triangles, for the solve's 9- and 16-column paths and the generic one.
    let coarse = scene(1);
    for bands in [3, 4, 5] {
        let s = BakeSettings {
            bands,
            ..settings(64, 5, true)
        };
        let mut per_product = s.clone();
        per_product.solver.located_memory = 0;
        let (a, b) = (bake(&coarse, s), bake(&coarse, per_product));
        assert!(a.report.refinement.hidden_points > 50, "{bands} bands");
        let solver = a.report.solver.unwrap();
        assert!(solver.converged && solver.iterations > 1, "{solver:?}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.transfer), bits(&b.transfer), "{bands} bands");
        assert_eq!(bits(&a.stderr), bits(&b.stderr), "{bands} bands");
    }
}

/// Adaptive sampling to `target`, starting from the edge ratio `edge_ratio`, with `rounds`
/// deepening rounds of the refinement (`bake/target.rs`).
fn target_settings(target: f64, edge_ratio: f64, rounds: u32) -> BakeSettings {
    BakeSettings {
        samples: SampleCount::Adaptive {
            target,
            min: 512,
            max: 1024,
        },
        refine: RefineSettings {
            edge_ratio,
            deepen_rounds: rounds,
            ..Default::default()
        },
        ..settings(0, 2, true)
    }
}

#[test]
fn a_target_on_the_total_deepens_the_refinement_where_discretisation_misses_it() {
    // Started from a refinement 16x too coarse (edge ratio 8), the coarse floor's discretisation
    // is the larger part of the error where the target is missed; each round halves the edge
    // ratio, so the bake's distance to the finely tessellated floor must fall (the oracle of the
    // first test), and the reason it stops must be what its last round's figures say.
    let coarse = scene(1);
    let pts = lower_points(&coarse);
    let reference = bake(&scene(32), settings(1024, 1, true));
    let target = 0.02;
    let flat = bake(&coarse, target_settings(target, 8.0, 0));
    let deep = bake(&coarse, target_settings(target, 8.0, 3));
    assert!(flat.report.target.is_none());
    let t = deep.report.target.clone().expect("rounds ran");
    for (k, r) in t.rounds.iter().enumerate() {
        eprintln!("round {k}: {r:?}");
        assert_eq!(r.edge_ratio, 8.0 / 2f64.powi(k as i32));
    }
    eprintln!("stopped: {:?}", t.stopped);
    let first = t.rounds[0];
    let last = *t.rounds.last().unwrap();
    assert!(
        first.missing_discretisation_rms > first.missing_noise_rms,
        "{first:?}"
    );
    assert!(t.rounds.len() >= 2, "{t:?}");
    assert!(last.hidden_points > first.hidden_points, "{t:?}");
    let (on, off) = (
        mean_difference(&deep, &reference, &pts),
        mean_difference(&flat, &reference, &pts),
    );
    eprintln!("mean difference to the fine floor: deepened {on:.4}, not {off:.4}");
    assert!(on < 0.7 * off, "deepened {on}, not {off}");
    match t.stopped {
        TargetStop::Met => assert_eq!(last.missing, 0),
        TargetStop::Noise => {
            assert!(last.missing_noise_rms >= last.missing_discretisation_rms)
        }
        TargetStop::Rounds => assert_eq!(t.rounds.len(), 4),
        TargetStop::NoDeeper | TargetStop::NoGain => {}
    }
    // The output is the last round's: its reported total error is what the round judged.
    assert!((deep.report.errors.total.max - last.total_max).abs() <= 1e-12 * last.total_max);
}

#[test]
fn deepened_bakes_are_identical_across_shards() {
    // A farm's merge deepens as a single-machine bake does (the rounds run in the finish).
    let coarse = scene(1);
    let tracer = ObvhsTracer::build(coarse.triangles()).unwrap();
    let s = target_settings(0.02, 8.0, 2);
    let whole = Bake::new(&coarse, s.clone()).unwrap().run(&tracer).unwrap();
    assert!(whole.report.target.as_ref().unwrap().rounds.len() >= 2);
    let parts: Vec<ShardResult> = (0..2)
        .map(|i| {
            Bake::new(&coarse, s.clone())
                .unwrap()
                .run_shard(&tracer, Shard::new(i, 2).unwrap(), &|_| {})
                .unwrap()
        })
        .collect();
    let merged = Bake::new(&coarse, s)
        .unwrap()
        .finish(&tracer, parts, &|_| {})
        .unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&whole.transfer), bits(&merged.transfer));
    assert_eq!(bits(&whole.bias), bits(&merged.bias));
    assert_eq!(
        whole.report.target,
        merged.report.target.map(|mut t| {
            // Wall seconds differ between runs; everything else is the same.
            for (r, w) in t
                .rounds
                .iter_mut()
                .zip(&whole.report.target.as_ref().unwrap().rounds)
            {
                r.seconds = w.seconds;
            }
            t
        })
    );
}
