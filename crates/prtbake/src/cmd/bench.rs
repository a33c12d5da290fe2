//! `prtbake bench-bake`: one timed bake of a mesh, for throughput figures (rays per second, and
//! the fraction of the per-point work spent in the tracer, which the bake measures itself).
//!
//! The reference figure is the CGAL armadillo (26k vertices) at 1024 samples and 4 bands:
//! `tools/fetch_assets_meshes && prtbake bench-bake tools/.cache/meshes/armadillo.off`. No probe is needed:
//! transfer does not depend on the lighting.

use crate::args::TransferArg;
use crate::error::CliError;
use crate::job::read_bake_mesh;
use clap::Args;
use prt_core::bake::{Bake, BakeSettings, SampleCount};
use prt_core::tracer::{ObvhsTracer, Tracer};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `prtbake bench-bake`.
#[derive(Debug, Args)]
#[command(
    about = "Time one bake of a mesh: rays per second and the tracer's share of the work",
    after_help = "Example:\n  tools/fetch_assets_meshes && prtbake bench-bake tools/.cache/meshes/armadillo.off --samples 1024 --bands 4\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct BenchArgs {
    /// The mesh (.obj or .off), e.g. tools/.cache/meshes/armadillo.off from tools/fetch_assets_meshes.
    pub asset: PathBuf,
    #[arg(long, default_value_t = 1024)]
    pub samples: usize,
    #[arg(long, default_value_t = 4)]
    pub bands: usize,
    #[arg(long, value_enum, default_value = "shadowed")]
    pub transfer: TransferArg,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `prtbake bench-bake`: prints one JSON object on stdout.
pub fn run(a: &BenchArgs) -> Result<(), CliError> {
    if !a.asset.exists() {
        return Err(prt_io::IoError::input(
            &a.asset,
            "no such file (the armadillo comes from tools/fetch_assets_meshes)",
        )
        .into());
    }
    let mesh = read_bake_mesh(&a.asset, [0.8; 3])?;
    let t = Instant::now();
    let tracer = ObvhsTracer::build(mesh.triangles()).map_err(|e| CliError::data(&a.asset, e))?;
    let build = t.elapsed().as_secs_f64();
    let settings = BakeSettings {
        bands: a.bands,
        kind: a.transfer.kind(),
        samples: SampleCount::Fixed(a.samples),
        seed: a.seed,
        ..BakeSettings::default()
    };
    let job = Bake::new(&mesh, settings).map_err(|e| CliError::Usage(e.to_string()))?;
    let t = Instant::now();
    let out = job
        .run(&tracer)
        .map_err(|e| CliError::Internal(e.to_string()))?;
    let wall = t.elapsed().as_secs_f64();
    let r = &out.report;
    let v = serde_json::json!({
        "asset": a.asset.display().to_string(),
        "vertices": mesh.positions().len(),
        "triangles": mesh.indices().len(),
        "points": out.points.len(),
        "points_traced": out.plan.points_traced,
        "samples": a.samples,
        "bands": a.bands,
        "transfer": out.plan.kind,
        "threads": rayon::current_num_threads(),
        "tracer": tracer.name(),
        "tracer_build_seconds": build,
        "bake_seconds": wall,
        "rays": r.rays,
        "rays_per_second": r.rays as f64 / wall,
        "rays_per_second_per_thread": r.rays as f64 / wall / rayon::current_num_threads() as f64,
        "tracer_fraction": r.timings.tracer_fraction,
        "timings": r.timings,
        "stderr_rms": r.stderr.rms,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&v).map_err(|e| CliError::Internal(e.to_string()))?
    );
    Ok(())
}
