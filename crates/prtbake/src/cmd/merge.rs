//! `prtbake merge`: combines the shard files of a farm bake (`prtbake bake --shard I/N`) into
//! the output a single-process bake writes, bit for bit (see `prt_core::bake::shard`).
//!
//! The merge replays the bake's recorded arguments to re-read the asset and probe (relative paths
//! against the folder the shards were baked in), checks the inputs' fingerprints against the
//! shards', then runs what needs every point: the interreflection solve and, for interreflected
//! glossy bakes, the glossy matrices.

use crate::args::BakeArgs;
use crate::error::CliError;
use crate::job;
use crate::log;
use crate::outputs::{self, OutputKind};
use crate::shard::{self, Header};
use clap::Args;
use prt_core::bake::ShardResult;
use prt_io::output::Role;
use std::path::{Path, PathBuf};

/// Arguments of `prtbake merge`.
#[derive(Debug, Args)]
#[command(
    about = "Combine the shards of a farm bake (bake --shard I/N) into the single-process output",
    after_help = "Examples:\n  for i in 0 1 2 3; do prtbake bake cow.off --probe sky.exr --shard $i/4 -o cow_$i.prtshard; done\n  \
        prtbake merge cow_*.prtshard -o cow.json          # byte-identical to the one-process bake\n  \
        prtbake merge cow_*.prtshard -o cow.usda --report report.json\n\n\
        Exit codes: 3 a shard file is unreadable or corrupt, 4 the shards do not form one complete\n\
        bake (missing, duplicate, different settings or inputs, inputs changed since)."
)]
pub struct MergeArgs {
    /// The shard files, all N of one bake, any order.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output, as for `prtbake bake`: .usda, .usdc/.usd (binary) or .json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the plan and report as JSON here (as `prtbake bake --report`).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The shards, read, as one complete set of one bake: the first's header, or the data error
/// naming what is wrong (a different bake, a duplicate, missing shards).
fn complete_set(files: &[(PathBuf, Header, ShardResult)]) -> Result<Header, CliError> {
    let (first, h0) = (&files[0].0, files[0].1.clone());
    for (p, h, _) in &files[1..] {
        if let Some(field) = h.differs_from(&h0) {
            return Err(CliError::data(
                p,
                format!(
                    "shard of a different bake than {} (its {field} differs)",
                    first.display()
                ),
            ));
        }
    }
    let n = h0.shard.count;
    let mut owner: Vec<Option<&PathBuf>> = vec![None; n];
    for (p, h, _) in files {
        if let Some(q) = owner[h.shard.index].replace(p) {
            return Err(CliError::data(
                p,
                format!("duplicate: shard {} is also {}", h.shard, q.display()),
            ));
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|&i| owner[i].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(CliError::data(
            first,
            format!(
                "incomplete set: shard(s) {} missing ({} of {n} given)",
                missing.join(", "),
                files.len()
            ),
        ));
    }
    Ok(h0)
}

/// `prtbake merge`.
pub fn run(m: &MergeArgs) -> Result<(), CliError> {
    outputs::output_kind(
        &m.output,
        &[OutputKind::Usd, OutputKind::Json, OutputKind::Gltf],
    )?;
    let mut files: Vec<(PathBuf, Header, ShardResult)> = Vec::with_capacity(m.shards.len());
    for p in &m.shards {
        let (h, r) = shard::read(p)?;
        files.push((p.clone(), h, r));
    }
    let h0 = complete_set(&files)?;
    let (first, n) = (files[0].0.clone(), h0.shard.count);

    // Replay the bake's arguments with this merge's outputs.
    let mut argv = h0.args.clone();
    argv.extend(["-o".to_string(), m.output.display().to_string()]);
    if let Some(r) = &m.report {
        argv.extend(["--report".to_string(), r.display().to_string()]);
    }
    let a = BakeArgs::parse_line(&argv).map_err(|e| {
        CliError::data(&first, format!("recorded bake arguments do not parse: {e}"))
    })?;
    // What the bake of these arguments refuses, the merge refuses, before any work.
    outputs::check_request(&a, &[OutputKind::Usd, OutputKind::Json, OutputKind::Gltf])?;
    let mut prep = job::prepare(&a, Some(&h0.cwd))?;
    let read = prep.read_files();
    let mut inputs = outputs::read_inputs(&prep, &read);
    inputs.extend(m.shards.iter().map(|p| Role {
        what: "a shard file",
        path: p,
    }));
    outputs::check_overlap(&a, &inputs)?;
    let points = prep.take_surface_points();
    if prep.settings != h0.settings {
        return Err(CliError::data(
            &first,
            "the recorded arguments give other settings than the shards were baked with",
        ));
    }
    let mut job = job::new_bake(&prep, points)?;
    let now = prep.fingerprints(&job)?;
    let f0 = &h0.fingerprints;
    if now.asset_file != f0.asset_file {
        return Err(CliError::data(
            &prep.asset_path,
            "the asset changed since the shards were baked (content fingerprint differs)",
        ));
    }
    if let Some(f) = now.changed_file(f0) {
        return Err(CliError::data(
            Path::new(f),
            format!(
                "changed since the shards were baked (content fingerprint differs); the asset {} reads it",
                prep.asset_path.display()
            ),
        ));
    }
    if now.scene != f0.scene {
        return Err(CliError::data(
            &prep.asset_path,
            "the scene read from the asset differs from the shards' (content fingerprint), though the asset file itself did not change: a file it composes or reads changed",
        ));
    }
    if now.probe_file != f0.probe_file || now.probe_sh != f0.probe_sh {
        return Err(CliError::data(
            &prep.probe_path,
            "the probe changed since the shards were baked (content fingerprint differs)",
        ));
    }
    // The merge holds every shard's results and solves: the whole bake's memory (refused if it
    // exceeds the limit, and what is left over speeds up the solve).
    job::check_memory(&a, &prep, &mut job, None)?;
    let (np, nc) = (
        job.solve_points(prep.tracer.as_ref()),
        job.plan().coefficients,
    );
    let mut parts = Vec::with_capacity(files.len());
    for (p, _, r) in files {
        r.check(np, nc, job.shard_glossy_len(), job.triangles())
            .map_err(|e| CliError::data(&p, e))?;
        parts.push(r);
    }
    log::info(&format!(
        "merge: {n} shard(s) of {np} points; {}",
        a.asset.display()
    ));
    log::event(
        "plan",
        &job.plan().to_string(),
        serde_json::json!({ "plan": job.plan() }),
    );
    let bar = job::progress_log();
    let progress = |p: prt_core::bake::Progress| bar.set(p.phase, p.done, p.total);
    let out = job
        .finish(prep.tracer.as_ref(), parts, &progress)
        .map_err(|e| CliError::Internal(e.to_string()))?;
    bar.finish();
    outputs::write_outputs(&a, &prep, &out)
}
