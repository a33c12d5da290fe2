//! `prtbake converge`: how fast the bake's transfer converges with the sample count, per sampling
//! strategy, measured against a high-sample reference bake of the same asset.
//!
//! Every run uses the same settings and seed set (`--seed`), changing only the sample count and
//! the strategy; the reference is a Sobol bake with `--reference-samples` and a different seed
//! (`seed + REFERENCE_SEED_OFFSET`), so that its scrambles are independent of the runs' (a Sobol
//! run with the reference's seed would be a prefix of the reference and look too good). The
//! measured error of a run is, over the bake points `p`,
//!
//! - transfer: `e_p = |T_run(p) - T_ref(p)|_2` over all channels and coefficients, reported as
//!   RMS and max over points;
//! - exit radiance (with `--probe`): `e_p = |L_run(p) - L_ref(p)|_2` over RGB under the probe.
//!
//! The reference's own standard error (its report) is the floor below which measured errors stop
//! meaning anything; it is written with the table. Wall time is the bake alone (the tracer is
//! built once, its build time reported separately).
//!
//! Outputs: `PREFIX.csv` (one row per run), `PREFIX.json` (settings, reference, runs) and
//! `PREFIX.png` ([`plot`]): measured transfer RMS error against wall time, log-log, one solid
//! line per strategy, with the bake's own reported standard error (RMS over points) as a dashed
//! line of the same colour.
//!
//! With `--reference-radiance KIND=FILE` the reference is an independent renderer's exit
//! radiance instead, and the errors are the bake's total error, measured and reported
//! ([`external`]).

mod external;
mod plot;

use crate::args::{parse_albedo, AlbedoArg, LatLongProbeArgs, TransferArg};
use crate::error::CliError;
use crate::job::read_bake_mesh;
use crate::log;
use crate::probe::read_latlong_sh;
use clap::Args;
use prt_core::bake::{Bake, BakeMesh, BakeOutput, BakeSettings, SampleCount, Strategy};
use prt_core::tracer::{ObvhsTracer, Tracer};
use prt_io::output::write_atomic;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Added to `--seed` for the reference bake (independent scrambles).
pub const REFERENCE_SEED_OFFSET: u64 = 0x9E37_79B9;

/// Arguments of `prtbake converge`.
#[derive(Debug, Args)]
#[command(
    about = "Error of the bake against a high-sample reference, per sample count and sampling strategy",
    after_help = "Example:\n  prtbake converge bunny.obj --probe sky.exr --samples-list 16,64,256,1024 \\\n      \
        --strategies sobol,random --reference-samples 16384 -o bunny_converge\n  \
        writes bunny_converge.csv, bunny_converge.json and bunny_converge.png\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct ConvergeArgs {
    /// The mesh (.obj or .off).
    pub asset: PathBuf,
    /// Optional light probe (lat-long OpenEXR): adds the exit-radiance error under it.
    #[arg(long)]
    pub probe: Option<PathBuf>,
    #[command(flatten)]
    pub probe_args: LatLongProbeArgs,
    #[arg(long, default_value_t = 4)]
    pub bands: usize,
    #[arg(long, value_enum, default_value = "shadowed")]
    pub transfer: TransferArg,
    /// Albedo, grey `R` or `R,G,B` in [0, 1].
    #[arg(long, default_value = "0.8", value_parser = parse_albedo)]
    pub albedo: AlbedoArg,
    /// Sample counts per point to sweep.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "16,32,64,128,256,512,1024"
    )]
    pub samples_list: Vec<usize>,
    /// Sampling strategies to sweep: sobol, random.
    #[arg(long, value_delimiter = ',', default_value = "sobol,random")]
    pub strategies: Vec<String>,
    /// Samples per point of the reference bake (Sobol).
    #[arg(long, default_value_t = 16384)]
    pub reference_samples: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Measure against an independent renderer instead of a reference bake: `KIND=FILE`,
    /// repeatable (KIND shadowed or interreflected; FILE JSON {"vertices": [...], "radiance":
    /// [[r,g,b], ...], "noise": x} of exit radiance at mesh vertices under --probe). Each KIND
    /// is swept with its file; the figure is the total error measured and reported.
    #[arg(long, value_name = "KIND=FILE")]
    pub reference_radiance: Vec<String>,
    /// Output prefix: writes PREFIX.csv, PREFIX.json, PREFIX.png.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// One run of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Run {
    pub strategy: &'static str,
    pub samples: usize,
    /// Wall time of the bake.
    pub seconds: f64,
    pub rays: u64,
    pub transfer_rms: f64,
    pub transfer_max: f64,
    pub exit_rms: Option<f64>,
    pub exit_max: Option<f64>,
    /// The bake's own standard error of the transfer (RMS and max over traced points).
    pub reported_stderr_rms: f64,
    pub reported_stderr_max: f64,
}

#[derive(Serialize)]
struct Reference {
    samples: usize,
    strategy: &'static str,
    seed: u64,
    seconds: f64,
    rays: u64,
    stderr_rms: f64,
    stderr_max: f64,
}

#[derive(Serialize)]
struct Summary<'a> {
    tool: &'static str,
    version: &'static str,
    format: &'static str,
    asset: String,
    probe: Option<String>,
    bands: usize,
    settings: &'a BakeSettings,
    points: usize,
    tracer: &'static str,
    tracer_build_seconds: f64,
    reference: Reference,
    runs: &'a [Run],
}

fn strategy_of(s: &str) -> Result<(Strategy, &'static str), CliError> {
    match s.trim() {
        "sobol" => Ok((Strategy::Sobol, "sobol")),
        "random" => Ok((Strategy::Random, "random")),
        o => Err(CliError::Usage(format!(
            "--strategies: unknown strategy '{o}' (sobol, random)"
        ))),
    }
}

/// RMS and max over points of `|a_p - b_p|_2`, points of `stride` values.
fn point_errors(a: &[f64], b: &[f64], stride: usize) -> (f64, f64) {
    let (mut s2, mut mx, mut n) = (0.0, 0.0f64, 0usize);
    for (x, y) in a.chunks_exact(stride).zip(b.chunks_exact(stride)) {
        let e2: f64 = x.iter().zip(y).map(|(p, q)| (p - q) * (p - q)).sum();
        s2 += e2;
        mx = mx.max(e2.sqrt());
        n += 1;
    }
    ((s2 / n.max(1) as f64).sqrt(), mx)
}

/// Exit radiance RGB of every point under `light` (RGB SH), flattened.
fn exit_radiance(out: &BakeOutput, light: &[[f64; 3]]) -> Vec<f64> {
    (0..out.points.len())
        .flat_map(|p| out.exit_radiance_rgb(p, light))
        .collect()
}

/// `prtbake converge`.
pub fn run(a: &ConvergeArgs) -> Result<(), CliError> {
    if !a.reference_radiance.is_empty() {
        return external::run(a);
    }
    let strategies = check_sweep(a)?;
    // Outputs are written at the end (atomically); check the folder before any work.
    let paths = ["csv", "json", "png"].map(|e| with_ext(&a.output, e));
    if let Some(p) = a.output.parent().filter(|p| !p.as_os_str().is_empty()) {
        if !p.is_dir() {
            return Err(CliError::output(
                &a.output,
                format!("folder {} does not exist", p.display()),
            ));
        }
    }
    let light = a
        .probe
        .as_ref()
        .map(|p| read_latlong_sh(p, a.probe_args.convention, a.probe_args.bad_pixels, a.bands))
        .transpose()?;
    let mesh = read_bake_mesh(&a.asset, a.albedo.0)?;
    let t = Instant::now();
    let tracer = ObvhsTracer::build(mesh.triangles()).map_err(|e| CliError::data(&a.asset, e))?;
    let tracer_build_seconds = t.elapsed().as_secs_f64();
    let baker = Baker {
        mesh: &mesh,
        tracer: &tracer,
        base: BakeSettings {
            bands: a.bands,
            kind: a.transfer.kind(),
            seed: a.seed,
            ..BakeSettings::default()
        },
    };

    let ref_seed = a.seed.wrapping_add(REFERENCE_SEED_OFFSET);
    log::info(&format!(
        "reference: {} samples per point (sobol, seed {ref_seed})",
        a.reference_samples
    ));
    let (reference, ref_seconds) = baker.bake(a.reference_samples, Strategy::Sobol, ref_seed)?;
    let against = Against {
        ref_exit: light.as_ref().map(|l| exit_radiance(&reference, l)),
        reference: &reference,
        light: light.as_deref(),
    };
    let mut runs = Vec::new();
    for &(strategy, name) in &strategies {
        for &n in &a.samples_list {
            let (out, seconds) = baker.bake(n, strategy, a.seed)?;
            runs.push(against.measure(&out, seconds, name, n));
        }
    }

    let summary = Summary {
        tool: "prtbake",
        version: env!("CARGO_PKG_VERSION"),
        format: "prtbake-converge-json-1",
        asset: a.asset.display().to_string(),
        probe: a.probe.as_ref().map(|p| p.display().to_string()),
        bands: a.bands,
        settings: &baker.base,
        points: reference.points.len(),
        tracer: tracer.name(),
        tracer_build_seconds,
        reference: Reference {
            samples: a.reference_samples,
            strategy: "sobol",
            seed: ref_seed,
            seconds: ref_seconds,
            rays: reference.report.rays,
            stderr_rms: reference.report.stderr.rms,
            stderr_max: reference.report.stderr.max,
        },
        runs: &runs,
    };
    let json =
        serde_json::to_string_pretty(&summary).map_err(|e| CliError::Internal(e.to_string()))?;
    let png = plot_runs(&runs, &mesh, a.bands, reference.report.stderr.rms)
        .map_err(CliError::Internal)?;
    write_all(&paths, csv(&runs).as_bytes(), json.as_bytes(), &png)
}

/// The sweep's arguments checked before any work: sample counts of at least 2, a reference of
/// at least twice the largest, some strategies (returned), bands in 1..=32.
fn check_sweep(a: &ConvergeArgs) -> Result<Vec<(Strategy, &'static str)>, CliError> {
    if a.samples_list.is_empty() || a.samples_list.iter().any(|&n| n < 2) {
        return Err(CliError::Usage(
            "--samples-list: counts must be at least 2".into(),
        ));
    }
    if a.reference_samples < 2 * a.samples_list.iter().copied().max().unwrap_or(0) {
        return Err(CliError::Usage(format!(
            "--reference-samples {} should be at least twice the largest swept count",
            a.reference_samples
        )));
    }
    let strategies = a
        .strategies
        .iter()
        .map(|s| strategy_of(s))
        .collect::<Result<Vec<_>, _>>()?;
    if strategies.is_empty() {
        return Err(CliError::Usage("--strategies: none given".into()));
    }
    if a.bands == 0 || a.bands > 32 {
        return Err(CliError::Usage(format!(
            "--bands {} must be in 1..=32",
            a.bands
        )));
    }
    Ok(strategies)
}

/// Bakes the one mesh with settings that differ only in samples, strategy and seed.
struct Baker<'a> {
    mesh: &'a BakeMesh,
    tracer: &'a ObvhsTracer,
    base: BakeSettings,
}

impl Baker<'_> {
    /// The bake and its wall time.
    fn bake(
        &self,
        samples: usize,
        strategy: Strategy,
        seed: u64,
    ) -> Result<(BakeOutput, f64), CliError> {
        let s = BakeSettings {
            samples: SampleCount::Fixed(samples),
            strategy,
            seed,
            ..self.base.clone()
        };
        let t = Instant::now();
        let job = Bake::new(self.mesh, s).map_err(|e| CliError::Usage(e.to_string()))?;
        let out = job
            .run(self.tracer)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        Ok((out, t.elapsed().as_secs_f64()))
    }
}

/// What a run is measured against: the reference bake, and with a probe its exit radiance.
struct Against<'a> {
    reference: &'a BakeOutput,
    light: Option<&'a [[f64; 3]]>,
    ref_exit: Option<Vec<f64>>,
}

impl Against<'_> {
    /// The run's transfer (and exit radiance) errors against the reference, logged.
    fn measure(&self, out: &BakeOutput, seconds: f64, name: &'static str, n: usize) -> Run {
        let stride = self.reference.channels * self.reference.coefficients();
        let (transfer_rms, transfer_max) =
            point_errors(&out.transfer, &self.reference.transfer, stride);
        let exit = self
            .light
            .zip(self.ref_exit.as_ref())
            .map(|(l, r)| point_errors(&exit_radiance(out, l), r, 3));
        let run = Run {
            strategy: name,
            samples: out.report.samples_max.max(n),
            seconds,
            rays: out.report.rays,
            transfer_rms,
            transfer_max,
            exit_rms: exit.map(|e| e.0),
            exit_max: exit.map(|e| e.1),
            reported_stderr_rms: out.report.stderr.rms,
            reported_stderr_max: out.report.stderr.max,
        };
        log::info(&format!(
            "{name:>6} {n:>7} samples: {seconds:.3} s, transfer error RMS {transfer_rms:.3e} (reported stderr {:.3e})",
            run.reported_stderr_rms
        ));
        run
    }
}

/// Writes the CSV, JSON and PNG to `paths` (each atomically; all three were produced before any
/// is written) and says so.
fn write_all(paths: &[PathBuf; 3], csv: &[u8], json: &[u8], png: &[u8]) -> Result<(), CliError> {
    for (p, bytes) in paths.iter().zip([csv, json, png]) {
        write_atomic(p, bytes)?;
    }
    log::info(&format!(
        "wrote {}, {}, {}",
        paths[0].display(),
        paths[1].display(),
        paths[2].display()
    ));
    Ok(())
}

fn with_ext(prefix: &Path, ext: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// The table, one row per run (empty exit columns without a probe).
pub fn csv(runs: &[Run]) -> String {
    let mut s = String::from(
        "strategy,samples,seconds,rays,transfer_rms,transfer_max,exit_rms,exit_max,reported_stderr_rms,reported_stderr_max\n",
    );
    // `{}` prints the shortest string that round-trips, as the JSON does.
    let opt = |x: Option<f64>| x.map(|v| format!("{v}")).unwrap_or_default();
    for r in runs {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.strategy,
            r.samples,
            r.seconds,
            r.rays,
            r.transfer_rms,
            r.transfer_max,
            opt(r.exit_rms),
            opt(r.exit_max),
            r.reported_stderr_rms,
            r.reported_stderr_max
        ));
    }
    s
}

/// The PNG of the runs: measured transfer RMS error and the reported standard error against
/// wall time, one line pair per strategy, over the reference's own standard error `floor`.
fn plot_runs(runs: &[Run], mesh: &BakeMesh, bands: usize, floor: f64) -> Result<Vec<u8>, String> {
    let mut names: Vec<&str> = runs.iter().map(|r| r.strategy).collect();
    names.dedup();
    let lines: Vec<plot::Line> = names
        .iter()
        .map(|name| {
            let rs: Vec<&Run> = runs.iter().filter(|r| r.strategy == *name).collect();
            plot::Line {
                name: name.to_string(),
                measured: rs.iter().map(|r| (r.seconds, r.transfer_rms)).collect(),
                reported: rs
                    .iter()
                    .map(|r| (r.seconds, r.reported_stderr_rms))
                    .collect(),
                reported_label: "reported stderr".into(),
            }
        })
        .collect();
    let title = format!(
        "prtbake converge: {} triangles, {bands} bands (dashed: reported standard error)",
        mesh.indices().len()
    );
    plot::plot(
        &title,
        "transfer error, RMS over points",
        &lines,
        Some((floor, "reference's own stderr")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_errors_are_rms_and_max_of_norms() {
        // Two points of 2 values: norms 5 (3-4-5) and 0: RMS sqrt(25/2), max 5.
        let (rms, max) = point_errors(&[3.0, 4.0, 1.0, 1.0], &[0.0, 0.0, 1.0, 1.0], 2);
        assert_eq!(max, 5.0);
        assert!((rms - 12.5f64.sqrt()).abs() < 1e-15);
    }
}
