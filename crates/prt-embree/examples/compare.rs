//! Embree against obvhs on the same meshes and the same rays, and in the bake.
//!
//! ```text
//! tools/fetch_assets_meshes    # CGAL armadillo into tests/fixtures/fetched/meshes
//! cargo run --release -p prt-embree --example compare -- [--rays N] [--out DIR] [--no-bake] [--batch N] [mesh.off|mesh.obj ...]
//! ```
//! Default meshes: tests/fixtures/assets/meshes/cow.off, tests/fixtures/fetched/meshes/armadillo.off
//! and the armadillo after two 4-1 midpoint splits (16x the triangles, > 500k; generated here,
//! watertight like its source). Writes `DIR/compare.{json,md}` and `DIR/error_vs_time.png` (default
//! DIR: docs/tracer-compare).
//!
//! Tracer figures are single-threaded and timed in thread CPU time (the machine this ran on is
//! shared, so wall time would mostly measure the neighbours); each is the best of 5 passes. Bakes
//! run on rayon's pool and report wall and process CPU time; rays/s and the error-vs-time plot
//! use CPU time. Builds use each
//! library's defaults: obvhs single-threaded, Embree on its TBB pool.
//!
//! Ray sets, identical for both tracers:
//! - `closest`: incoherent, origins uniform in the mesh box grown by 20%, directions uniform on
//!   the sphere (closest hit);
//! - `occlusion`: bake-like, 32 (`--batch N`) cosine-distributed rays per surface point (random triangle,
//!   random barycentrics, origin offset by `spawn_ray_from_triangle`), in batches of that size; also
//!   traced for closest hits (`points_*`, the interreflected bake's query). obvhs is timed one
//!   ray at a time and through `*_batch` (its packet traversal, the bake's path).
//!
//! `--no-bake` skips the bake table (the tracer table alone).
#![warn(clippy::undocumented_unsafe_blocks)]

use embree3_sys as sys;
use glam::{DVec3, Vec3};
use prt_core::bake::{Albedo, Bake, BakeMesh, BakeOutput, BakeSettings, Normals, SampleCount};
use prt_core::tracer::ray_offset::spawn_ray_from_triangle;
use prt_core::tracer::validation::geometric_normal;
use prt_core::tracer::{Hit, ObvhsTracer, Ray, Tracer, Triangles};
use prt_embree::denormals::FlushDenormals;
use prt_embree::{BatchMode, EmbreeTracer, Kernel};
use prt_test_support::Rng;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Rays per surface point of the occlusion set, traced as one batch (`--batch N`, default 32;
/// the bake's batches are a point's samples of one round, all replicates).
static BATCH: std::sync::OnceLock<usize> = std::sync::OnceLock::new();

fn batch() -> usize {
    *BATCH.get().unwrap_or(&32)
}

/// Uniform on the unit sphere: `z = 1 - 2 u1`, `φ = 2π u2`.
fn sphere(g: &mut Rng) -> DVec3 {
    let z = 1.0 - 2.0 * g.f64();
    let ph = 2.0 * std::f64::consts::PI * g.f64();
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * ph.cos(), r * ph.sin(), z)
}

/// Two-pass 4-1 midpoint split, `levels` times (shared edges share their midpoint: watertight).
fn subdivide(
    mut p: Vec<[f32; 3]>,
    mut t: Vec<[u32; 3]>,
    levels: usize,
) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(t.len() * 2);
        let mut m = |a: u32, b: u32, p: &mut Vec<[f32; 3]>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (x, y) = (Vec3::from(p[a as usize]), Vec3::from(p[b as usize]));
                p.push(((x + y) * 0.5).to_array());
                (p.len() - 1) as u32
            })
        };
        let mut g = Vec::with_capacity(t.len() * 4);
        for &[a, b, c] in &t {
            let (ab, bc, ca) = (m(a, b, &mut p), m(b, c, &mut p), m(c, a, &mut p));
            g.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        t = g;
    }
    (p, t)
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}
extern "C" {
    fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
}
/// Linux `CLOCK_PROCESS_CPUTIME_ID`, `CLOCK_THREAD_CPUTIME_ID`.
const PROCESS_CPU: i32 = 2;
const THREAD_CPU: i32 = 3;

/// CPU time of this thread or process, seconds: on a shared machine wall time mostly measures
/// the neighbours, CPU time what we ran.
fn cpu_time(clock: i32) -> f64 {
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec (two i64 on x86_64 Linux) to a live local.
    let rc = unsafe { clock_gettime(clock, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Best of 5 thread-CPU times of `f`, in seconds, and its last result.
fn best_of<R>(mut f: impl FnMut() -> R) -> (f64, R) {
    let mut best = f64::INFINITY;
    let mut r = None;
    for _ in 0..5 {
        let t = cpu_time(THREAD_CPU);
        let x = f();
        best = best.min(cpu_time(THREAD_CPU) - t);
        r = Some(x);
    }
    (best, r.unwrap())
}

fn mrays(n: usize, s: f64) -> f64 {
    n as f64 / s / 1e6
}

#[derive(Serialize, Default)]
struct MeshRow {
    mesh: String,
    /// Embree's ray/triangle kernel: `watertight` (prt-core's test in user-geometry callbacks,
    /// the default) or `embree` (Embree's robust triangles).
    kernel: String,
    triangles: usize,
    build_s_obvhs: f64,
    build_s_embree: f64,
    rays: usize,
    /// Mrays/s, single thread.
    closest_obvhs: f64,
    closest_embree: f64,
    closest_embree_stream: f64,
    occlusion_obvhs: f64,
    /// obvhs through `occluded_batch` (packet traversal), batches of 32 (one point each).
    occlusion_obvhs_batch: f64,
    /// Closest hits on the occlusion rays: obvhs single, obvhs `intersect_batch`, Embree single.
    points_closest_obvhs: f64,
    points_closest_obvhs_batch: f64,
    points_closest_embree: f64,
    occlusion_embree_single: f64,
    occlusion_embree_stream: f64,
    occlusion_embree_packet8: f64,
    occlusion_embree_packet16: f64,
    /// Raw `rtcOccluded1` loop over pre-converted rays: the harness figure.
    occlusion_raw_rtc_occluded1: f64,
    /// The bake's path (`occluded_batch` over batches of 32 through `&dyn Tracer`, single
    /// mode) / raw harness: best of 5 each.
    embree_vs_raw: f64,
    /// The same ratio from 7 interleaved pass pairs (tracer pass, raw pass): min, median, max.
    embree_vs_raw_spread: [f64; 3],
    /// Fraction of closest-hit rays whose `Hit` (id, t, u, v) is not bit-identical to obvhs's.
    hit_not_identical_closest: f64,
    /// Embree / obvhs, occlusion (best Embree path).
    occlusion_speedup: f64,
    closest_speedup: f64,
    /// Fraction of rays whose hit/miss differs between the tracers.
    hitmiss_diff_closest: f64,
    hitmiss_diff_occlusion: f64,
    /// Largest fraction of rays whose answer differs between Embree's batch paths and its
    /// single-ray path (packets and streams run other kernels).
    embree_stream_vs_single_diff: f64,
}

#[derive(Serialize, Clone)]
struct BakeRow {
    mesh: String,
    samples: usize,
    tracer: String,
    wall_s: f64,
    /// CPU time of the process (all threads) during the bake.
    cpu_s: f64,
    rays: u64,
    mrays_per_s: f64,
    /// The bake's own error estimate: RMS and max over points of the transfer's standard error.
    stderr_rms: f64,
    stderr_max: f64,
    /// Transfer difference to the obvhs bake with the same samples (L2 over coefficients per
    /// point; RMS and max over points). 0 for obvhs itself.
    diff_rms: f64,
    diff_max: f64,
}

fn closest_rays(tris: &Triangles, n: usize, g: &mut Rng) -> Vec<Ray> {
    let (lo, hi) = tris
        .positions
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| {
            (l.min(Vec3::from(*p)), h.max(Vec3::from(*p)))
        });
    let (c, e) = ((lo + hi) * 0.5, (hi - lo) * 0.6);
    (0..n)
        .map(|_| {
            let o = c + e * Vec3::new(
                g.f64() as f32 * 2.0 - 1.0,
                g.f64() as f32 * 2.0 - 1.0,
                g.f64() as f32 * 2.0 - 1.0,
            );
            Ray::new(o, sphere(g).as_vec3())
        })
        .collect()
}

fn occlusion_rays(tris: &Triangles, n: usize, g: &mut Rng) -> Vec<Ray> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let k = (g.f64() * tris.indices.len() as f64) as usize;
        let p = tris.indices[k].map(|i| Vec3::from(tris.positions[i as usize]));
        let Some(nrm) = geometric_normal(&p) else {
            continue;
        };
        let (mut u, mut v) = (g.f64() as f32, g.f64() as f32);
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let nd = nrm.as_dvec3();
        for _ in 0..batch() {
            // Cosine-distributed about the normal: normalise(n + uniform sphere).
            let d = (nd + sphere(g)).normalize_or_zero();
            if let Some(r) = spawn_ray_from_triangle(&p, u, v, d.as_vec3()) {
                out.push(r);
            }
        }
    }
    out.truncate(n);
    out
}

fn to_rtc(r: &Ray) -> sys::RTCRay {
    sys::RTCRay {
        org_x: r.origin.x,
        org_y: r.origin.y,
        org_z: r.origin.z,
        tnear: r.tmin.max(0.0),
        dir_x: r.dir.x,
        dir_y: r.dir.y,
        dir_z: r.dir.z,
        time: 0.0,
        tfar: r.tmax,
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

/// The bake's occlusion path: `occluded_batch` over batches of [`batch()`] through `&dyn Tracer`.
fn batch_pass(t: &dyn Tracer, rays: &[Ray]) -> Vec<bool> {
    let mut out = vec![false; rays.len()];
    for (r, h) in rays.chunks(batch()).zip(out.chunks_mut(batch())) {
        t.occluded_batch(r, h);
    }
    out
}

/// The raw harness: the same occlusion rays, pre-converted, straight into `rtcOccluded1`, its
/// rate and its spread against the tracer's single-ray path (`row`), checked against the
/// tracer's answers `oe`.
fn raw_harness(e: &mut EmbreeTracer, orays: &[Ray], oe: &[bool], row: &mut MeshRow) {
    let n = orays.len();
    let raw: Vec<sys::RTCRay> = orays.iter().map(to_rtc).collect();
    let scene = e.raw_scene();
    let raw_pass = || {
        // The raw loop calls Embree directly: FTZ/DAZ as Embree asks, as the tracer does.
        let _mode = FlushDenormals::enter();
        let mut ctx = sys::rtc_intersect_context();
        let mut hits = 0usize;
        for r in &raw {
            let mut q = *r;
            // SAFETY: `scene` is the committed scene of `e`, alive for this loop; `ctx` and `q`
            // are live locals (RTCRay is 16-byte aligned by its type).
            unsafe { sys::rtcOccluded1(scene, &mut ctx, &mut q) };
            hits += (q.tfar == f32::NEG_INFINITY) as usize;
        }
        hits
    };
    let (t, raw_hits) = best_of(raw_pass);
    row.occlusion_raw_rtc_occluded1 = mrays(n, t);
    assert_eq!(
        raw_hits,
        oe.iter().filter(|x| **x).count(),
        "raw harness vs tracer"
    );
    e.set_batch_mode(BatchMode::Single);
    // Spread of the ratio: 7 interleaved pairs, so both see the same neighbours' load.
    let mut ratios: Vec<f64> = (0..7)
        .map(|_| {
            let t0 = cpu_time(THREAD_CPU);
            std::hint::black_box(batch_pass(e, orays));
            let t1 = cpu_time(THREAD_CPU);
            std::hint::black_box(raw_pass());
            (cpu_time(THREAD_CPU) - t1) / (t1 - t0)
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    row.embree_vs_raw_spread = [ratios[0], ratios[3], ratios[6]];
}

fn compare_mesh(
    name: &str,
    p: &[[f32; 3]],
    i: &[[u32; 3]],
    nrays: usize,
    kernel: Kernel,
) -> MeshRow {
    let tris = Triangles {
        positions: p,
        indices: i,
    };
    let o = ObvhsTracer::build(tris).expect("obvhs build");
    let mut e = EmbreeTracer::build_kernel(tris, kernel).expect("embree build");
    let mut g = Rng::new(0xC0FFEE);
    let cr = closest_rays(&tris, nrays, &mut g);
    let orays = occlusion_rays(&tris, nrays, &mut g);
    let n = nrays;
    let mut row = MeshRow {
        mesh: name.into(),
        kernel: format!("{kernel:?}").to_lowercase(),
        triangles: o.build_report().triangles,
        build_s_obvhs: o.build_time().as_secs_f64(),
        build_s_embree: e.build_time().as_secs_f64(),
        rays: n,
        ..Default::default()
    };
    // Closest hit.
    let (t, ho) = best_of(|| cr.iter().map(|r| o.intersect(r)).collect::<Vec<_>>());
    row.closest_obvhs = mrays(n, t);
    let (t, he) = best_of(|| cr.iter().map(|r| e.intersect(r)).collect::<Vec<_>>());
    row.closest_embree = mrays(n, t);
    e.set_batch_mode(BatchMode::Stream);
    let (t, hs) = best_of(|| {
        let mut out: Vec<Option<Hit>> = vec![None; n];
        for (r, h) in cr.chunks(batch()).zip(out.chunks_mut(batch())) {
            e.intersect_batch(r, h);
        }
        out
    });
    row.closest_embree_stream = mrays(n, t);
    row.hitmiss_diff_closest = ho
        .iter()
        .zip(&he)
        .filter(|(a, b)| a.is_some() != b.is_some())
        .count() as f64
        / n as f64;
    row.hit_not_identical_closest =
        ho.iter().zip(&he).filter(|(a, b)| a != b).count() as f64 / n as f64;
    row.embree_stream_vs_single_diff = he
        .iter()
        .zip(&hs)
        .filter(|(a, b)| a.is_some() != b.is_some())
        .count() as f64
        / n as f64;
    // Occlusion.
    let (t, oo) = best_of(|| orays.iter().map(|r| o.occluded(r)).collect::<Vec<_>>());
    row.occlusion_obvhs = mrays(n, t);
    let (t, ob) = best_of(|| batch_pass(&o, &orays));
    row.occlusion_obvhs_batch = mrays(n, t);
    assert_eq!(ob, oo, "obvhs packets vs single rays (occlusion)");
    // Closest hits on the bake-like rays (the interreflected bake's query).
    let (t, po) = best_of(|| orays.iter().map(|r| o.intersect(r)).collect::<Vec<_>>());
    row.points_closest_obvhs = mrays(n, t);
    let (t, pb) = best_of(|| {
        let mut out: Vec<Option<Hit>> = vec![None; n];
        for (r, h) in orays.chunks(batch()).zip(out.chunks_mut(batch())) {
            o.intersect_batch(r, h);
        }
        out
    });
    row.points_closest_obvhs_batch = mrays(n, t);
    assert_eq!(pb, po, "obvhs packets vs single rays (closest)");
    let (t, _) = best_of(|| orays.iter().map(|r| e.intersect(r)).collect::<Vec<_>>());
    row.points_closest_embree = mrays(n, t);
    // The bake's path: occluded_batch over batches of 32 through the trait object.
    e.set_batch_mode(BatchMode::Single);
    let (t, oe) = best_of(|| batch_pass(&e, &orays));
    row.occlusion_embree_single = mrays(n, t);
    for mode in [BatchMode::Stream, BatchMode::Packet8, BatchMode::Packet16] {
        e.set_batch_mode(mode);
        let dt: &dyn Tracer = &e;
        let (t, ob) = best_of(|| {
            let mut out = vec![false; n];
            for (r, h) in orays.chunks(batch()).zip(out.chunks_mut(batch())) {
                dt.occluded_batch(r, h);
            }
            out
        });
        let d = ob.iter().zip(&oe).filter(|(a, b)| a != b).count() as f64 / n as f64;
        row.embree_stream_vs_single_diff = row.embree_stream_vs_single_diff.max(d);
        let v = mrays(n, t);
        match mode {
            BatchMode::Stream => row.occlusion_embree_stream = v,
            BatchMode::Packet8 => row.occlusion_embree_packet8 = v,
            _ => row.occlusion_embree_packet16 = v,
        }
    }
    raw_harness(&mut e, &orays, &oe, &mut row);
    let best = row
        .occlusion_embree_single
        .max(row.occlusion_embree_stream)
        .max(row.occlusion_embree_packet8)
        .max(row.occlusion_embree_packet16);
    row.embree_vs_raw = row.occlusion_embree_single / row.occlusion_raw_rtc_occluded1;
    row.occlusion_speedup = best / row.occlusion_obvhs.max(row.occlusion_obvhs_batch);
    row.closest_speedup = row.closest_embree.max(row.closest_embree_stream) / row.closest_obvhs;
    row.hitmiss_diff_occlusion =
        oo.iter().zip(&oe).filter(|(a, b)| a != b).count() as f64 / n as f64;
    eprintln!("{}", serde_json::to_string(&row).unwrap());
    row
}

fn bake_rows(name: &str, mesh: &BakeMesh, samples: &[usize]) -> Vec<BakeRow> {
    let o = ObvhsTracer::build(mesh.triangles()).unwrap();
    let e = EmbreeTracer::build(mesh.triangles()).unwrap();
    let et = EmbreeTracer::build_kernel(mesh.triangles(), Kernel::Embree).unwrap();
    let mut rows = Vec::new();
    for &m in samples {
        let s = BakeSettings {
            bands: 4,
            samples: SampleCount::Fixed(m),
            ..Default::default()
        };
        let b = Bake::new(mesh, s).unwrap();
        let run = |t: &dyn Tracer| -> (f64, f64, BakeOutput) {
            let (t0, c0) = (Instant::now(), cpu_time(PROCESS_CPU));
            let out = b.run(t).unwrap();
            (t0.elapsed().as_secs_f64(), cpu_time(PROCESS_CPU) - c0, out)
        };
        let (to, co, oo) = run(&o);
        let (te, ce, oe) = run(&e);
        let (tt, ct, ot) = run(&et);
        let nc = oo.coefficients() * oo.channels;
        let np = oo.points.len();
        let diff = |oe: &BakeOutput| {
            let diffs: Vec<f64> = (0..np)
                .map(|p| {
                    oo.transfer[p * nc..(p + 1) * nc]
                        .iter()
                        .zip(&oe.transfer[p * nc..(p + 1) * nc])
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            let drms = (diffs.iter().map(|d| d * d).sum::<f64>() / np as f64).sqrt();
            (drms, diffs.iter().cloned().fold(0.0, f64::max))
        };
        let ((drms, dmax), (trms, tmax)) = (diff(&oe), diff(&ot));
        for (tr, t, c, out, dr, dm) in [
            ("obvhs", to, co, &oo, 0.0, 0.0),
            ("embree", te, ce, &oe, drms, dmax),
            ("embree-triangles", tt, ct, &ot, trms, tmax),
        ] {
            let r = BakeRow {
                mesh: name.into(),
                samples: m,
                tracer: tr.into(),
                wall_s: t,
                cpu_s: c,
                rays: out.report.rays,
                mrays_per_s: out.report.rays as f64 / c / 1e6,
                stderr_rms: out.report.stderr.rms,
                stderr_max: out.report.stderr.max,
                diff_rms: dr,
                diff_max: dm,
            };
            eprintln!("{}", serde_json::to_string(&r).unwrap());
            rows.push(r);
        }
    }
    rows
}

fn plot(path: &Path, rows: &[BakeRow], mesh: &str) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let font = ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"]
        .iter()
        .find_map(|f| std::fs::read(f).ok())
        .ok_or("no DejaVuSans.ttf (Debian: fonts-dejavu-core) for the plot labels")?;
    plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        Box::leak(font.into_boxed_slice()),
    )
    .map_err(|_| "bad font")?;
    let rows: Vec<&BakeRow> = rows.iter().filter(|r| r.mesh == mesh).collect();
    let (x0, x1) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.cpu_s), b.max(r.cpu_s))
    });
    let (y0, y1) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.stderr_rms), b.max(r.stderr_rms))
    });
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut ch = ChartBuilder::on(&root)
        .caption(
            format!("Bake of {mesh}: error estimate vs CPU time"),
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (x0 * 0.8..x1 * 1.25).log_scale(),
            (y0 * 0.8..y1 * 1.25).log_scale(),
        )?;
    ch.configure_mesh()
        .x_desc("CPU time of the bake [s] (all threads)")
        .y_desc("RMS standard error of the transfer")
        .label_style(("sans-serif", 16))
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| format!("{y:.3}"))
        .draw()?;
    for (tr, col) in [
        ("obvhs", RED),
        ("embree", BLUE),
        ("embree-triangles", GREEN),
    ] {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.tracer == tr)
            .map(|r| (r.cpu_s, r.stderr_rms))
            .collect();
        ch.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
            .label(tr)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        ch.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))?;
    }
    ch.configure_series_labels()
        .background_style(WHITE)
        .border_style(BLACK)
        .label_font(("sans-serif", 18))
        .draw()?;
    root.present()?;
    Ok(())
}

/// The command line: `[--rays N] [--out DIR] [--no-bake] [MESH...]`.
struct Options {
    nrays: usize,
    bake: bool,
    out: PathBuf,
    meshes: Vec<PathBuf>,
    /// No meshes given: the cow and the armadillo, and the armadillo subdivided.
    default: bool,
}

fn parse_args() -> Options {
    let mut args = std::env::args().skip(1);
    let mut nrays = 500_000usize;
    let mut out = PathBuf::from("docs/tracer-compare");
    let mut meshes: Vec<PathBuf> = Vec::new();
    let mut bake = true;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--no-bake" => bake = false,
            "--batch" => {
                let b = args.next().and_then(|s| s.parse().ok()).expect("--batch N");
                BATCH.set(b).expect("--batch given once");
            }
            "--rays" => nrays = args.next().and_then(|s| s.parse().ok()).expect("--rays N"),
            "--out" => out = args.next().expect("--out DIR").into(),
            _ => meshes.push(a.into()),
        }
    }
    let default = meshes.is_empty();
    if default {
        meshes = vec![
            "tests/fixtures/assets/meshes/cow.off".into(),
            "tests/fixtures/fetched/meshes/armadillo.off".into(),
        ];
    }
    Options {
        nrays,
        bake,
        out,
        meshes,
        default,
    }
}

/// A mesh read: its name, positions and triangles.
type Loaded = (String, Vec<[f32; 3]>, Vec<[u32; 3]>);

/// The meshes that can be read (others skipped with a note); by default also the armadillo
/// subdivided twice, for a scene 16 times larger.
fn load_meshes(o: &Options) -> Vec<Loaded> {
    let mut loaded: Vec<Loaded> = Vec::new();
    for m in &o.meshes {
        match prt_io::mesh::read_mesh(m) {
            Ok(d) => loaded.push((
                m.file_name().unwrap().to_string_lossy().into(),
                d.positions,
                d.indices,
            )),
            Err(e) => eprintln!(
                "skipping {}: {e} (run tools/fetch_assets_meshes for the armadillo)",
                m.display()
            ),
        }
    }
    if o.default {
        if let Some((_, p, i)) = loaded
            .iter()
            .find(|(n, _, _)| n == "armadillo.off")
            .cloned()
        {
            let (p, i) = subdivide(p, i, 2);
            loaded.push(("armadillo.off x16 (2 midpoint 4-1 splits)".into(), p, i));
        }
    }
    loaded
}

/// Bakes: error against time on the first mesh (several sample counts), one count on the
/// second. Same settings and seed for both tracers: identical samples.
fn all_bakes(loaded: &[Loaded]) -> Vec<BakeRow> {
    let mut bakes = Vec::new();
    for (k, (n, p, i)) in loaded.iter().take(2).enumerate() {
        let mesh = BakeMesh::from_parts(p.clone(), i.clone(), Normals::Computed, Albedo::grey(0.8))
            .expect("mesh");
        let samples: &[usize] = if k == 0 {
            &[16, 32, 64, 128, 256, 512]
        } else {
            &[64]
        };
        bakes.extend(bake_rows(n, &mesh, samples));
    }
    bakes
}

/// The machine the figures ran on: CPU model, logical CPUs and Embree version.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap().trim().to_string())
        })
        .unwrap_or_default();
    format!(
        "{cpu}, {} logical CPUs (shared with other jobs), Embree {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        prt_embree::Device::new().map(|d| d.version()).unwrap_or(0)
    )
}

/// What the Markdown report names: the machine, the command and the rays per set.
struct Provenance<'a> {
    machine: &'a str,
    command: &'a str,
    nrays: usize,
}

/// The Markdown report: the tracer table, then the bake table.
fn markdown(pv: &Provenance, rows: &[MeshRow], bakes: &[BakeRow]) -> String {
    let Provenance {
        machine,
        command,
        nrays,
    } = pv;
    let mut md = format!("# Embree vs obvhs\n\nMachine: {machine}. Command: `{command}` ({nrays} rays per set, {} rays per point and batch).\nTracer figures: Mrays/s of thread CPU time, one thread, best of 5.\n\n", batch());
    md += "Kernel `watertight`: prt-core's watertight test in Embree user-geometry callbacks (the default); `embree`: Embree's robust triangles. Tracer/raw: the bake's path (`occluded_batch`, batches of 32, single rays) over a raw `rtcOccluded1` loop on the same scene and rays, best of 5 each, then min / median / max of 7 interleaved pairs.\n\n";
    md += "| mesh | kernel | triangles | build obvhs [s] | build embree [s] | closest obvhs | closest embree (1 / 1M) | occl. obvhs single / batch | occl. embree single / 1M / 8 / 16 | points closest obvhs single / batch / embree | raw rtcOccluded1 | Tracer/raw | Tracer/raw spread | embree/obvhs occl. | embree/obvhs closest | hit/miss diff closest | hit/miss diff occl. | hits not bit-identical |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        md += &format!(
            "| {} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} / {:.2} / {:.2} | {:.2} / {:.2} / {:.2} | {:.2} | {:.1}% | {:.1} / {:.1} / {:.1}% | {:.2}x | {:.2}x | {:.1e} | {:.1e} | {:.1e} |\n",
            r.mesh, r.kernel, r.triangles, r.build_s_obvhs, r.build_s_embree, r.closest_obvhs, r.closest_embree, r.closest_embree_stream, r.occlusion_obvhs, r.occlusion_obvhs_batch,
            r.occlusion_embree_single, r.occlusion_embree_stream, r.occlusion_embree_packet8, r.occlusion_embree_packet16, r.points_closest_obvhs, r.points_closest_obvhs_batch, r.points_closest_embree, r.occlusion_raw_rtc_occluded1,
            100.0 * r.embree_vs_raw, 100.0 * r.embree_vs_raw_spread[0], 100.0 * r.embree_vs_raw_spread[1], 100.0 * r.embree_vs_raw_spread[2],
            r.occlusion_speedup, r.closest_speedup, r.hitmiss_diff_closest, r.hitmiss_diff_occlusion, r.hit_not_identical_closest
        );
    }
    md += "\n## Bake (4 bands, interreflected, albedo 0.8, rayon on all cores)\n\n`embree`: the watertight kernel (default); `embree-triangles`: Embree's triangles.\n\n| mesh | samples | tracer | wall [s] | CPU [s] | rays | Mrays/CPU-s | stderr RMS | stderr max | diff to obvhs RMS | diff max |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for b in bakes {
        md += &format!(
            "| {} | {} | {} | {:.3} | {:.3} | {} | {:.2} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |\n",
            b.mesh,
            b.samples,
            b.tracer,
            b.wall_s,
            b.cpu_s,
            b.rays,
            b.mrays_per_s,
            b.stderr_rms,
            b.stderr_max,
            b.diff_rms,
            b.diff_max
        );
    }
    md
}

fn main() {
    let o = parse_args();
    let loaded = load_meshes(&o);
    let rows: Vec<MeshRow> = loaded
        .iter()
        .flat_map(|(n, p, i)| {
            [Kernel::Watertight, Kernel::Embree].map(|k| compare_mesh(n, p, i, o.nrays, k))
        })
        .collect();
    let bakes = if o.bake {
        all_bakes(&loaded)
    } else {
        Vec::new()
    };
    let out = &o.out;
    std::fs::create_dir_all(out).unwrap();
    let machine = machine();
    #[derive(Serialize)]
    struct All<'a> {
        machine: &'a str,
        command: &'a str,
        tracers: &'a [MeshRow],
        bakes: &'a [BakeRow],
    }
    let command = "cargo run --release -p prt-embree --example compare";
    let json = serde_json::to_string_pretty(&All {
        machine: &machine,
        command,
        tracers: &rows,
        bakes: &bakes,
    })
    .unwrap();
    std::fs::write(out.join("compare.json"), json).unwrap();
    let md = markdown(
        &Provenance {
            machine: &machine,
            command,
            nrays: o.nrays,
        },
        &rows,
        &bakes,
    );
    std::fs::write(out.join("compare.md"), &md).unwrap();
    if let Some((n, _, _)) = loaded.first().filter(|_| !bakes.is_empty()) {
        if let Err(e) = plot(&out.join("error_vs_time.png"), &bakes, n) {
            eprintln!("plot: {e}");
        }
    }
    println!("{md}");
}
