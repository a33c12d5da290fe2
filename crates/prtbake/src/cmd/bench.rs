//! `prtbake bench-bake`: the scale benchmark. One real `prtbake bake` of a mesh per tracer, in one
//! process, each timed and measured: wall time per phase, rays per second, the solve's share,
//! peak resident memory (per phase, from the bake report, and of the whole run) and, with `-o`,
//! the output's write time and size.
//!
//! The bake is exactly `prtbake bake ASSET --probe P --tracer T --samples N --bands B --transfer K
//! [EXTRA] -o OUT` (the same code path, the extra flags after `--` passed through), so what it
//! measures is what a pipeline runs. The dense meshes of docs/performance.md come from
//! `tools/fetch_assets_meshes` (the CGAL armadillo) and `tools/densify_mesh` (midpoint
//! subdivision to 104k, 416k and 1.66M vertices).
//!
//! Prints one JSON object per tracer on stdout (an array), and a table on stderr.

use crate::args::{BakeArgs, TracerArg, TransferArg};
use crate::error::CliError;
use crate::{job, log, outputs};
use clap::{Args, ValueEnum};
use prt_core::bake::memory;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `prtbake bench-bake`.
#[derive(Debug, Args)]
#[command(
    about = "Scale benchmark: time and measure one bake of a mesh per tracer (wall, rays/s, solve share, peak memory, output size)",
    after_help = "Example:\n  tools/fetch_assets_meshes && tools/densify_mesh tests/fixtures/fetched/meshes/armadillo.off 2 /tmp/arm416k.ply\n  prtbake bench-bake /tmp/arm416k.ply --transfer interreflected --samples 256 --tracer obvhs,embree,embree-triangles -o /tmp/out.usdc\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct BenchArgs {
    /// The mesh (.obj, .off, .ply) or USD asset.
    pub asset: PathBuf,
    /// The probe (transfer does not depend on it; the output's exit radiance error does).
    #[arg(long, default_value = "tests/fixtures/assets/probes/courtyard.exr")]
    pub probe: PathBuf,
    /// Tracers to compare, in turn (comma separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "obvhs")]
    pub tracer: Vec<TracerArg>,
    #[arg(long, default_value_t = 1024)]
    pub samples: usize,
    #[arg(long, default_value_t = 4)]
    pub bands: usize,
    #[arg(long, value_enum, default_value = "shadowed")]
    pub transfer: TransferArg,
    /// Also write the output here (.usda, .usdc, .usd, .json) and time it; none by default.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Skip the untimed warm-up bake. By default the first tracer bakes once, untimed, before
    /// the timed runs, so that no tracer pays the process's first-touch costs (the allocator's
    /// per-thread arenas, page faults): at 2 threads the first of two tracers measured 10-25%
    /// slower than the same tracer run second.
    #[arg(long)]
    pub no_warmup: bool,
    /// More `prtbake bake` flags, after `--` (e.g. `-- --glossy --gather-refine off`).
    #[arg(last = true)]
    pub bake_args: Vec<String>,
}

fn name<T: ValueEnum>(v: &T) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

impl BenchArgs {
    /// The `prtbake bake` arguments of the run with `tracer`.
    fn bake_args(&self, tracer: TracerArg) -> Result<BakeArgs, CliError> {
        let scratch =
            std::env::temp_dir().join(format!("prtbake-bench-{}.json", std::process::id()));
        let out = self.output.clone().unwrap_or(scratch);
        let mut line: Vec<String> = vec![
            self.asset.display().to_string(),
            "--probe".into(),
            self.probe.display().to_string(),
            "--tracer".into(),
            name(&tracer),
            "--samples".into(),
            self.samples.to_string(),
            "--bands".into(),
            self.bands.to_string(),
            "--transfer".into(),
            name(&self.transfer),
            "-o".into(),
            out.display().to_string(),
        ];
        line.extend(self.bake_args.iter().cloned());
        BakeArgs::parse_line(&line)
            .map_err(|e| CliError::Usage(format!("bench-bake: the bake flags: {e}")))
    }
}

/// `prtbake bench-bake`.
pub fn run(a: &BenchArgs) -> Result<(), CliError> {
    if !a.asset.exists() {
        return Err(prt_io::IoError::input(
            &a.asset,
            "no such file (the dense armadillos come from tools/fetch_assets_meshes and tools/densify_mesh)",
        )
        .into());
    }
    if let (false, Some(&first)) = (a.no_warmup, a.tracer.first()) {
        let b = a.bake_args(first)?;
        let mut prep = job::prepare(&b, None)?;
        let points = prep.take_surface_points();
        let (job, _) = job::plan(&b, &prep, points, None)?;
        job.run(prep.tracer.as_ref())
            .map_err(|e| CliError::Internal(e.to_string()))?;
    }
    let mut runs = Vec::new();
    for &tracer in &a.tracer {
        let b = a.bake_args(tracer)?;
        memory::reset_peak();
        let t0 = Instant::now();
        let mut prep = job::prepare(&b, None)?;
        let prepare_seconds = t0.elapsed().as_secs_f64();
        // Resets by the bake's phases would hide the reading and BVH build: keep their peak.
        let prepare_peak = memory::peak_rss();
        let t = Instant::now();
        let points = prep.take_surface_points();
        let (job, estimate) = job::plan(&b, &prep, points, None)?;
        let refined = job.refine(prep.tracer.as_ref()).clone();
        let out = job
            .run(prep.tracer.as_ref())
            .map_err(|e| CliError::Internal(e.to_string()))?;
        let bake_seconds = t.elapsed().as_secs_f64();
        let peak_bake = memory::peak_rss()
            .max(out.report.memory.peak)
            .max(prepare_peak);
        let (write_seconds, output_bytes) = match &a.output {
            Some(path) => {
                let t = Instant::now();
                outputs::write_outputs(&b, &prep, &out)?;
                let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
                (t.elapsed().as_secs_f64(), bytes)
            }
            None => (0.0, 0),
        };
        let r = &out.report;
        let wall = prepare_seconds + bake_seconds + write_seconds;
        let solve_share = r.timings.solve / bake_seconds.max(1e-9);
        let peak = peak_bake.max(memory::peak_rss()); // with the writing
        let rays_per_second = r.rays as f64 / bake_seconds.max(1e-9);
        let v = serde_json::json!({
            "asset": a.asset.display().to_string(),
            "tracer": prep.tracer.name(),
            "vertices": prep.mesh.positions().len(),
            "triangles": prep.mesh.indices().len(),
            "points": out.points.len(),
            "points_traced": out.plan.points_traced,
            "samples": a.samples,
            "bands": out.bands,
            "transfer": out.plan.kind,
            "glossy": prep.settings.glossy,
            "threads": rayon::current_num_threads(),
            "wall_seconds": wall,
            "prepare_seconds": prepare_seconds,
            "bake_seconds": bake_seconds,
            "write_seconds": write_seconds,
            "write_share": write_seconds / wall.max(1e-9),
            "solve_share": solve_share,
            "rays": r.rays,
            "rays_per_second": rays_per_second,
            "tracer_fraction": r.timings.tracer_fraction,
            "timings": r.timings,
            "solver": r.solver,
            "peak_rss_bytes": peak,
            "memory": r.memory,
            "memory_estimate": estimate,
            "refinement": refined,
            "output": a.output.as_ref().map(|p| p.display().to_string()),
            "output_bytes": output_bytes,
            "transfer_error_rms": r.errors.total.rms,
        });
        log::info(&format!(
            "bench-bake {}: {} points, {:.1} s ({:.1} s bake, solve {:.0}%, write {:.2} s), {:.2} Mrays/s, peak {:.2} GB, output {:.1} MB",
            prep.tracer.name(),
            out.points.len(),
            wall,
            bake_seconds,
            100.0 * solve_share,
            write_seconds,
            rays_per_second / 1e6,
            peak as f64 / 1e9,
            output_bytes as f64 / 1e6,
        ));
        runs.push(v);
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&runs).map_err(|e| CliError::Internal(e.to_string()))?
    );
    Ok(())
}
