//! Sharded bakes at the library level: `run_shard` on every shard of a split, then `finish`,
//! against `run`. The oracle is `run` itself and the comparison is bitwise (no tolerance): a
//! point's samples are seeded by the point, and the solve's reductions are sequential.

use prt_core::bake::*;
use prt_core::tracer::ObvhsTracer;

fn settings(kind: TransferKind, glossy: bool) -> BakeSettings {
    BakeSettings {
        bands: 3,
        kind,
        glossy,
        samples: SampleCount::Fixed(32),
        seed: 11,
        ..Default::default()
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Everything but the wall-clock timings and the measured memory.
fn assert_same(a: &BakeOutput, b: &BakeOutput, what: &str) {
    assert_eq!(bits(&a.transfer), bits(&b.transfer), "{what}: transfer");
    assert_eq!(
        a.direct.as_deref().map(bits),
        b.direct.as_deref().map(bits),
        "{what}: direct"
    );
    assert_eq!(bits(&a.stderr), bits(&b.stderr), "{what}: stderr");
    assert_eq!(
        a.glossy.as_deref().map(bits),
        b.glossy.as_deref().map(bits),
        "{what}: glossy"
    );
    assert_eq!(
        a.glossy_stderr.as_deref().map(bits),
        b.glossy_stderr.as_deref().map(bits),
        "{what}: glossy stderr"
    );
    let (mut ra, mut rb) = (a.report.clone(), b.report.clone());
    ra.timings = Timings::default();
    rb.timings = Timings::default();
    // Peak memory is a measurement of the process, like the timings.
    ra.memory = Default::default();
    rb.memory = Default::default();
    assert_eq!(ra, rb, "{what}: report");
    assert_eq!(a.plan, b.plan, "{what}: plan");
}

#[test]
fn shards_in_any_order_finish_to_the_single_run() {
    // 80 points (5 faces x 16 vertices); 3 and 7 do not divide 80. Per-face RGB albedo.
    let rgb = Albedo::PerFace(vec![
        [0.9, 0.5, 0.2],
        [0.3, 0.8, 0.6],
        [0.7, 0.7, 0.1],
        [0.2, 0.4, 0.9],
        [0.6, 0.1, 0.5],
    ]);
    let mesh = analytic_scenes::open_box(3, rgb);
    let tr = ObvhsTracer::build(mesh.triangles()).unwrap();
    for (kind, glossy) in [
        (TransferKind::Shadowed, false),
        (TransferKind::Shadowed, true),
        (TransferKind::Interreflected, false),
        (TransferKind::Interreflected, true),
    ] {
        let job = Bake::new(&mesh, settings(kind, glossy)).unwrap();
        let want = job.run(&tr).unwrap();
        assert_eq!(want.points.len(), 80);
        for n in [1, 3, 7] {
            let mut parts: Vec<ShardResult> = (0..n)
                .map(|i| {
                    job.run_shard(&tr, Shard::new(i, n).unwrap(), &|_| {})
                        .unwrap()
                })
                .collect();
            // Every solve point once: the bake points and the hidden gather points.
            assert_eq!(
                parts.iter().map(|p| p.direct.len()).sum::<usize>(),
                job.solve_points(&tr)
            );
            parts.rotate_left(n / 2);
            let got = job.finish(&tr, parts, &|_| {}).unwrap();
            assert_same(
                &want,
                &got,
                &format!("{kind:?} glossy {glossy}, {n} shards"),
            );
        }
    }
}

#[test]
fn finish_refuses_incomplete_and_foreign_sets() {
    let mesh = analytic_scenes::open_box(2, Albedo::grey(0.7));
    let tr = ObvhsTracer::build(mesh.triangles()).unwrap();
    let job = Bake::new(&mesh, settings(TransferKind::Interreflected, false)).unwrap();
    let part = |i, n| {
        job.run_shard(&tr, Shard::new(i, n).unwrap(), &|_| {})
            .unwrap()
    };
    let err = |parts: Vec<ShardResult>| job.finish(&tr, parts, &|_| {}).unwrap_err().to_string();
    assert!(err(vec![part(0, 3), part(2, 3)]).contains("1/3 is missing"));
    assert!(err(vec![part(0, 2), part(1, 2), part(1, 2)]).contains("twice"));
    assert!(err(vec![part(0, 2), part(1, 3)]).contains("2-way"));
    assert!(err(vec![]).contains("no shards"));
    // A shard of another bake (other band count), and a damaged bounce row.
    let other = Bake::new(
        &mesh,
        BakeSettings {
            bands: 2,
            ..settings(TransferKind::Interreflected, false)
        },
    )
    .unwrap();
    let foreign = other.run_shard(&tr, Shard::ALL, &|_| {}).unwrap();
    assert!(err(vec![foreign]).contains("coefficients"));
    let mut bad = part(0, 1);
    let p = bad
        .direct
        .iter()
        .position(|d| !d.hits.is_empty())
        .expect("a box wall point sees walls");
    bad.direct[p].hits[0].tri = 10_000;
    assert!(err(vec![bad]).contains("bounce hit on triangle 10000"));
}
