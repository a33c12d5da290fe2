//! `prtbake bake`: per-vertex (or per-face-corner) diffuse transfer vectors and optional glossy
//! transfer matrices of a scene (USD, OBJ, OFF, PLY), written as USD primvars (the contract in
//! `prt_io::usd::primvars`) or as a documented JSON result; with `--shard I/N`, one shard of a farm
//! bake as a `.prtshard` file for `prtbake merge`.

use crate::args::BakeArgs;
use crate::error::CliError;
use crate::job::{self, Prepared};
use crate::log;
use crate::outputs::{self, OutputKind};
use crate::shard::{self, BakeRecord};
use prt_core::bake::{self, Bake};
use prtbake::session;

/// `prtbake bake`.
pub fn run(a: &BakeArgs) -> Result<(), CliError> {
    let allowed: &[OutputKind] = if a.shard.is_some() {
        &[OutputKind::Shard]
    } else {
        &[OutputKind::Usd, OutputKind::Json, OutputKind::Gltf]
    };
    outputs::check_request(a, allowed)?;
    outputs::check_overlap(a, &outputs::given_inputs(a))?;
    if a.shard.is_some() && a.report.is_some() {
        return Err(CliError::Usage("--report with --shard: the report of a sharded bake is written by `prtbake merge --report`".into()));
    }
    let mut prep = job::prepare(a, None)?;
    let read = prep.read_files();
    outputs::check_overlap(a, &outputs::read_inputs(&prep, &read))?;
    let bar = job::progress_log();
    let progress = |p: bake::Progress| bar.set(p.phase, p.done, p.total);
    let Some(sh) = a.shard else {
        // The whole bake: the library's, as the Python module runs it.
        let out = session::run(a, &mut prep, &progress)?;
        bar.finish();
        return outputs::write_outputs(a, &prep, &out);
    };
    let points = prep.take_surface_points();
    let (job, _) = job::plan(a, &prep, points, a.shard)?;
    let part = job
        .run_shard(prep.tracer.as_ref(), sh, &progress)
        .map_err(|e| CliError::Internal(e.to_string()))?;
    bar.finish();
    let header = shard::Header::new(record(a, &prep, &job)?, &part);
    shard::write(&a.output, &header, &part)?;
    log::info(&format!(
        "shard {sh}: {} of {} points in {:.2} s",
        part.direct.len(),
        part.points,
        part.total_seconds
    ));
    log::wrote(&a.output, false);
    Ok(())
}

/// What the shard file records about the bake `a` (read as `prep`, planned as `job`).
fn record(a: &BakeArgs, prep: &Prepared, job: &Bake) -> Result<BakeRecord, CliError> {
    let cwd =
        std::env::current_dir().map_err(|e| CliError::Internal(format!("current folder: {e}")))?;
    Ok(BakeRecord {
        args: a.replay(),
        cwd,
        settings: prep.settings.clone(),
        fingerprints: prep.fingerprints(job)?,
        glossy_len: job.shard_glossy_len(),
    })
}
