//! How honest the reported error is point by point, in a stiff case with a closed form: the
//! closed sphere with a small opening (albedo 0.995, opening 0.36% of the sphere, 20001 points,
//! 1 band, uniform white light, interreflected, gather refinement off so the oracle is the
//! mesh's own discrete system).
//!
//! Oracle: inside a sphere the form factor from any point to an area `dA` of the wall is
//! `dA / 4πR²`, whatever the point, so with escape fraction `f_x` (the form factor to the rim
//! polygon) and the area-mean escape fraction `f`, the wall radiance is
//! `B(x) = ρ f_x + ρ (1 - f) B̄`, with `B̄ = ρ f / (1 - ρ (1 - f))`.
//!
//! Prints, per sample count: the RMS of the measured and of the reported (1σ) exit-radiance
//! error, their correlation, the share of points where twice the reported error covers the
//! measured one (a Gaussian estimate covers 95%), and the mean signed error (the part common to
//! every point, which the interreflection carries from wall to wall).
//!
//! `cargo run --release -p prt-core --example error_coverage [SAMPLES...]` (default 256);
//! `SMALL=1` bakes the same opening on a 5001-point sphere, `SEED=N` another seed (default 0).

use prt_core::bake::analytic_scenes::{open_sphere, open_sphere_escape};
use prt_core::bake::{Bake, BakeSettings, RefineSettings, SampleCount};
use prt_core::tracer::ObvhsTracer;

const SQRT_4PI: f64 = 3.544_907_701_811_032;
const RHO: f64 = 0.995;

fn main() {
    let counts: Vec<usize> = match std::env::args().skip(1).map(|a| a.parse()).collect() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error_coverage: sample counts are whole numbers ({e})");
            std::process::exit(2);
        }
    };
    let counts = if counts.is_empty() { vec![256] } else { counts };
    // The same opening on a coarser sphere (5001 points, as `tests/error_coverage.rs`).
    let (mesh, f_cap) = if std::env::var_os("SMALL").is_some() {
        open_sphere(100, 52, 2, RHO)
    } else {
        open_sphere(200, 104, 4, RHO)
    };
    let seed = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let tracer = ObvhsTracer::build(mesh.triangles()).expect("the sphere builds");
    println!(
        "open sphere: {} triangles, opening {f_cap:.5} of the sphere",
        mesh.indices().len()
    );
    println!("samples  points  rms_measured  rms_reported  ratio  correlation  coverage_2sigma  mean_signed");
    for samples in counts {
        let settings = BakeSettings {
            bands: 1,
            seed,
            samples: SampleCount::Fixed(samples),
            refine: RefineSettings {
                enabled: false,
                ..Default::default()
            },
            ..Default::default()
        };
        let out = Bake::new(&mesh, settings)
            .and_then(|b| b.run(&tracer))
            .expect("the bake runs");
        let (f, area) = open_sphere_escape(&mesh, &out.points);
        let fbar = f.iter().zip(&area).map(|(a, w)| a * w).sum::<f64>() / area.iter().sum::<f64>();
        let wall = RHO * fbar / (1.0 - RHO * (1.0 - fbar));
        let light = [[SQRT_4PI; 3]];
        let (measured, reported): (Vec<f64>, Vec<f64>) = (0..out.points.len())
            .map(|p| {
                let exact = RHO * f[p] + RHO * (1.0 - fbar) * wall;
                let got = out.exit_radiance_rgb(p, &light)[0];
                (got - exact, out.exit_radiance_error(p, &light)[0])
            })
            .unzip();
        let common = measured.iter().sum::<f64>() / measured.len() as f64;
        let measured: Vec<f64> = measured.iter().map(|e| e.abs()).collect();
        let s = Stats::of(&measured, &reported);
        println!(
            "{samples:7}  {:6}  {:12.3e}  {:12.3e}  {:5.2}  {:11.2}  {:14.1}%  {:11.2e}",
            measured.len(),
            s.rms_measured,
            s.rms_reported,
            s.rms_reported / s.rms_measured,
            s.correlation,
            100.0 * s.coverage,
            common
        );
    }
}

/// The figures of one bake.
struct Stats {
    rms_measured: f64,
    rms_reported: f64,
    /// Pearson correlation of the measured and the reported error over the points.
    correlation: f64,
    /// Share of points with `measured <= 2 reported`.
    coverage: f64,
}

impl Stats {
    fn of(measured: &[f64], reported: &[f64]) -> Stats {
        let n = measured.len() as f64;
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
        let (mm, mr) = (mean(measured), mean(reported));
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for (x, y) in measured.iter().zip(reported) {
            sxy += (x - mm) * (y - mr);
            sxx += (x - mm).powi(2);
            syy += (y - mr).powi(2);
        }
        let covered = measured
            .iter()
            .zip(reported)
            .filter(|(m, r)| **m <= 2.0 * **r);
        Stats {
            rms_measured: rms(measured),
            rms_reported: rms(reported),
            correlation: sxy / (sxx * syy).sqrt().max(f64::MIN_POSITIVE),
            coverage: covered.count() as f64 / n,
        }
    }
}
