//! `prtbake bake`: per-vertex (or per-face-corner) diffuse transfer vectors and optional glossy
//! transfer matrices of a scene (USD, OBJ, OFF, PLY), written as USD primvars (the contract in
//! `prt_io::usd::primvars`) or as a documented JSON result.

use crate::error::CliError;
use crate::log;
use crate::project::{self as project_cli, LatLongArg, Layout, BASIS, FRAME};
use clap::{Args, ValueEnum};
use prt_core::bake::{self, Bake, BakeMesh, BakeSettings, Bounces, SampleCount, TransferKind};
use prt_core::envmap::{self, LatLongConvention};
use prt_core::sh::expansion;
use prt_core::tracer::{ObvhsTracer, Tracer};
use prt_io::asset;
use prt_io::output::write_atomic;
use prt_io::probe::{self, BadPixels};
use prt_io::usd::{self, write as usd_write};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransferArg {
    Unshadowed,
    Shadowed,
    Interreflected,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TracerArg {
    /// Pure-Rust CWBVH (obvhs), the default.
    Obvhs,
    /// Intel Embree 3's BVH with prt-core's watertight triangle test (hits bit-identical to
    /// obvhs), in builds with `--features embree`.
    #[cfg(feature = "embree")]
    Embree,
    /// Intel Embree 3's own robust triangles: 1.5-2x faster than `embree`, but about 3e-4 of
    /// the rays aimed exactly at a vertex slip through (README "Tracers").
    #[cfg(feature = "embree")]
    EmbreeTriangles,
}

/// Arguments of `prtbake bake`.
#[derive(Debug, Args)]
#[command(
    about = "Bake per-vertex SH transfer (diffuse vectors, optional glossy matrices) of a mesh",
    after_help = "Examples:\n  prtbake bake bunny.obj --probe sky.exr -o bunny_prt.json\n  \
        prtbake bake armadillo.off --probe studio.exr --convention blender --bands auto \\\n      \
        --transfer interreflected --albedo 0.8,0.6,0.5 --target-error 1e-3 --report report.json\n  \
        prtbake bake room.obj --probe sky.exr -o room.json --glossy --samples 1024 --seed 7\n  \
        prtbake bake hero.usdc --probe sky.exr -o hero_prt.usda            # override layer\n  \
        prtbake bake hero.usdc --prim /World/Hero --probe sky.exr -o hero_flat.usda --flatten\n  \
        prtbake bake cow.off --probe sky.exr --shard 2/4 -o cow_2.prtshard   # farm: shard 2 of 4\n  \
        prtbake merge cow_0.prtshard cow_1.prtshard cow_2.prtshard cow_3.prtshard -o cow.usda\n  \
        prtbake --json bake hero.usdc --probe sky.hdr -o hero_prt.usda 2> log.jsonl   # for wrappers\n\n\
        Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, \
        5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct BakeArgs {
    /// The asset: USD (.usd, .usda, .usdc, .usdz: every Mesh prim under the default prim), or a
    /// mesh (.obj, .off, .ply).
    pub asset: PathBuf,
    /// USD: bake the Mesh prims at or under this prim path instead of the default prim.
    #[arg(long)]
    pub prim: Option<String>,
    /// USD output: write a self-contained stage (geometry and primvars) instead of an override
    /// layer that sublayers the asset. Always on for non-USD assets.
    #[arg(long)]
    pub flatten: bool,
    /// The light probe (OpenEXR or Radiance .hdr; more formats with the `oiio` feature): chooses `--bands auto` and lights the exit radiance
    /// written next to the transfer.
    #[arg(long)]
    pub probe: PathBuf,
    /// Probe layout (as for `prtbake project`).
    #[arg(long, value_enum, default_value = "latlong")]
    pub layout: Layout,
    /// Lat-long convention of the probe.
    #[arg(long, value_enum, default_value = "openexr")]
    pub convention: LatLongArg,
    /// NaN/Inf probe texels: reject, zero or clamp.
    #[arg(long, value_parser = crate::project::bad_pixels_arg(), default_value = "reject")]
    pub bad_pixels: BadPixels,
    /// Output file, by extension: .usda/.usd (USD primvars) or .json (written atomically).
    #[arg(short, long)]
    pub output: PathBuf,
    /// SH bands, or `auto`: the smallest count whose irradiance truncation error for this probe
    /// is at most --bands-error.
    #[arg(long, default_value = "4")]
    pub bands: String,
    /// Relative L2 irradiance error target of `--bands auto`.
    #[arg(long, default_value_t = 0.01)]
    pub bands_error: f64,
    #[arg(long, value_enum, default_value = "interreflected")]
    pub transfer: TransferArg,
    /// Also bake glossy transfer matrices (n² x n² per point).
    #[arg(long)]
    pub glossy: bool,
    /// Albedo, grey `R` or `R,G,B` in [0, 1]. Grey gives scalar transfer, RGB gives RGB transfer.
    #[arg(long, default_value = "0.8")]
    pub albedo: String,
    /// Samples per point (cosine-weighted, scrambled Sobol).
    #[arg(long, conflicts_with = "target_error")]
    pub samples: Option<usize>,
    /// Adaptive sampling: double the samples of a point until its transfer's standard error is at
    /// most this (up to --max-samples).
    #[arg(long)]
    pub target_error: Option<f64>,
    /// Cap of adaptive sampling.
    #[arg(long, default_value_t = 16384)]
    pub max_samples: usize,
    /// Interreflection bounces: a number, or `auto` (solve to --solver-tolerance).
    #[arg(long, default_value = "auto")]
    pub bounces: String,
    /// Relative tolerance of the interreflection solve.
    #[arg(long, default_value_t = 1e-6)]
    pub solver_tolerance: f64,
    /// Seed of the sample scrambles (same inputs and seed: bit-identical output).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, value_enum, default_value = "obvhs")]
    pub tracer: TracerArg,
    /// Also write the plan and report (settings, timings, rays, error figures) as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Farm bake: compute only shard I of N (the points p with p % N == I) and write it to
    /// `-o NAME.prtshard`; `prtbake merge` combines the N shards into the output a single
    /// process writes, bit for bit.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

/// The transfer kind a `--transfer` names.
pub fn kind(t: TransferArg) -> TransferKind {
    match t {
        TransferArg::Unshadowed => TransferKind::Unshadowed,
        TransferArg::Shadowed => TransferKind::Shadowed,
        TransferArg::Interreflected => TransferKind::Interreflected,
    }
}

/// The SH layout convention a `--convention` names.
pub fn convention(c: LatLongArg) -> LatLongConvention {
    c.convention()
}

/// Reads an OBJ/OFF mesh (split normals kept as per-corner normals) with a constant albedo.
pub fn read_bake_mesh(path: &Path, albedo: [f64; 3]) -> Result<BakeMesh, CliError> {
    let scene_in = usd::read_scene(path, None)?;
    Ok(asset::merge(&scene_in, albedo)
        .map_err(|e| CliError::data(path, e))?
        .0)
}

/// The probe's RGB SH to `bands` bands (NaN/Inf texels handled by `bad`).
pub fn read_probe_sh(
    path: &Path,
    conv: LatLongArg,
    bad: BadPixels,
    bands: usize,
) -> Result<Vec<[f64; 3]>, CliError> {
    let mut img = probe::read_probe(path)?;
    probe::sanitize(path, &mut img, bad)?;
    envmap::project_latlong(bands, &img.pixels, img.width, img.height, convention(conv))
        .map_err(|e| CliError::data(path, e))
}

pub fn parse_albedo(s: &str) -> Result<[f64; 3], CliError> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| CliError::Usage(format!("--albedo '{s}': expected R or R,G,B numbers")))?;
    let rgb = match v.as_slice() {
        [g] => [*g; 3],
        [r, g, b] => [*r, *g, *b],
        _ => {
            return Err(CliError::Usage(format!(
                "--albedo '{s}': expected 1 or 3 values"
            )))
        }
    };
    if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(CliError::Usage(format!(
            "--albedo '{s}': values must be in [0, 1]"
        )));
    }
    Ok(rgb)
}

#[derive(Serialize)]
struct BakeFile<'a> {
    tool: &'static str,
    version: &'static str,
    format: &'static str,
    asset: String,
    probe: String,
    bands: usize,
    basis: &'static str,
    frame: &'static str,
    kind: TransferKind,
    /// 1 (grey albedo: scalar transfer) or 3 (RGB).
    channels: usize,
    points: usize,
    /// Source vertex of every point.
    point_vertex: &'a [u32],
    /// Point of every face corner, `[triangle][corner]`.
    corner_points: &'a [[u32; 3]],
    /// `[point][channel][coefficient]`, flattened.
    transfer: &'a [f64],
    /// Per point: standard error of its transfer.
    transfer_error: Vec<f64>,
    glossy_channels: usize,
    /// `[point][channel][row][column]`, flattened, row-major (out x in), if baked.
    transfer_matrix: Option<&'a [f64]>,
    /// The probe's SH (RGB, `bands²`) and the exit radiance it gives every point (RGB).
    probe_sh: &'a [[f64; 3]],
    exit_radiance: Vec<[f64; 3]>,
    plan: &'a bake::BakePlan,
    /// The bake report without its wall-clock `timings` (those go to `--report`), so that the
    /// same inputs and seed give a byte-identical file.
    report: serde_json::Value,
}

/// What `prtbake bake` and `prtbake merge` read and decide before any ray: the probe's SH, the
/// scene and its merged mesh, the tracer and the bake settings.
pub struct Prepared {
    pub bands: usize,
    pub probe_sh: Vec<[f64; 3]>,
    pub pixels: probe::PixelReport,
    pub scene_in: usd::Scene,
    pub spans: Vec<asset::Span>,
    pub mesh: BakeMesh,
    pub tracer: Box<dyn Tracer>,
    pub settings: BakeSettings,
    /// Where the asset and probe were read: as given, or resolved against the shards' folder
    /// by a merge replaying their bake.
    pub asset_path: PathBuf,
    pub probe_path: PathBuf,
}

/// What `-o` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    Usd,
    Json,
    /// A `--shard` result (`.prtshard`).
    Shard,
}

/// Checks `-o` (its folder exists, it is not a folder) and returns the kind its extension asks
/// for among `allowed`.
pub fn output_kind(output: &Path, allowed: &[OutputKind]) -> Result<OutputKind, CliError> {
    prt_io::output::check_target(output)?;
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let kind = match ext.as_str() {
        "usda" | "usd" => Some(OutputKind::Usd),
        "json" => Some(OutputKind::Json),
        "prtshard" => Some(OutputKind::Shard),
        _ => None,
    };
    match kind {
        Some(k) if allowed.contains(&k) => Ok(k),
        _ => {
            let names: Vec<&str> = allowed
                .iter()
                .map(|k| match k {
                    OutputKind::Usd => ".usda, .usd",
                    OutputKind::Json => ".json",
                    OutputKind::Shard => ".prtshard",
                })
                .collect();
            Err(CliError::Usage(format!(
                "-o {}: the output's extension must be {}",
                output.display(),
                names.join(" or ")
            )))
        }
    }
}

/// Parses `--shard I/N`.
pub fn parse_shard(s: &str) -> Result<bake::Shard, CliError> {
    let bad = || {
        CliError::Usage(format!(
            "--shard '{s}': expected I/N with 0 <= I < N, e.g. 2/8"
        ))
    };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    bake::Shard::new(i, n).map_err(|_| bad())
}

/// `p` as given, or under `base` when relative (a merge replaying a shard's bake).
fn resolve(base: Option<&Path>, p: &Path) -> PathBuf {
    match base {
        Some(b) if p.is_relative() => b.join(p),
        _ => p.to_path_buf(),
    }
}

/// Reads the probe and the scene, builds the tracer and the settings of the bake `a` describes.
pub fn prepare(a: &BakeArgs, base: Option<&Path>) -> Result<Prepared, CliError> {
    let say = |s: &str| log::info(s);
    let albedo = parse_albedo(&a.albedo)?;
    let asset_path = resolve(base, &a.asset);
    let probe_path = resolve(base, &a.probe);

    // Probe first: it decides the band count.
    let mut img = project_cli::read_layout(&probe_path, a.layout)?;
    let pixels = probe::sanitize(&probe_path, &mut img, a.bad_pixels)?;
    let project_probe = |n: usize| {
        project_cli::project_layout(&probe_path, n, &img, a.layout, a.convention).map(|r| r.0)
    };
    const AUTO_PROBE_BANDS: usize = 17;
    let (bands, probe_sh) = if a.bands == "auto" {
        let sh = project_probe(AUTO_PROBE_BANDS)?;
        let ch: Vec<Vec<f64>> = (0..3)
            .map(|k| expansion::rgb_channel(&sh, k))
            .collect::<Result<_, _>>()
            .map_err(|e| CliError::data(&probe_path, e))?;
        let refs: Vec<&[f64]> = ch.iter().map(|c| c.as_slice()).collect();
        let pick =
            bake::auto_bands(&refs, a.bands_error).map_err(|e| CliError::data(&probe_path, e))?;
        say(&format!(
            "bands auto: {} bands (relative irradiance truncation error {:.2e} <= {:.2e}, from a {AUTO_PROBE_BANDS}-band projection)",
            pick.bands, pick.relative_error, a.bands_error
        ));
        (pick.bands, sh[..pick.bands * pick.bands].to_vec())
    } else {
        let n: usize = a
            .bands
            .parse()
            .map_err(|_| CliError::Usage(format!("--bands '{}': a number or auto", a.bands)))?;
        if n == 0 || n > 32 {
            return Err(CliError::Usage(format!(
                "--bands {n} must be in 1..=32 for a bake"
            )));
        }
        let sh = project_probe(n)?;
        (n, sh)
    };
    if pixels.non_finite + pixels.negative > 0 {
        say(&format!(
            "probe: {} non-finite and {} negative texel channels set to 0",
            pixels.non_finite, pixels.negative
        ));
    }

    // Scene (every mesh merged: they shadow each other) and tracer.
    if a.prim.is_some() && asset_path.is_file() && !usd::is_usd_path(&asset_path) {
        return Err(
            prt_io::IoError::input(&asset_path, "--prim applies to USD assets only").into(),
        );
    }
    let scene_in = usd::read_scene(&asset_path, a.prim.as_deref())?;
    for w in &scene_in.warnings {
        log::warning(&asset_path, w);
    }
    say(&format!(
        "{}: {} mesh(es), upAxis {}, metersPerUnit {} (kept: points stay in stage space)",
        a.asset.display(),
        scene_in.meshes.len(),
        scene_in.up_axis,
        scene_in.meters_per_unit
    ));
    let (mesh, spans) =
        asset::merge(&scene_in, albedo).map_err(|e| CliError::data(&asset_path, e))?;
    let tracer: Box<dyn Tracer> = match a.tracer {
        TracerArg::Obvhs => Box::new(
            ObvhsTracer::build(mesh.triangles()).map_err(|e| CliError::data(&asset_path, e))?,
        ),
        #[cfg(feature = "embree")]
        TracerArg::Embree => Box::new(
            prt_embree::EmbreeTracer::build(mesh.triangles())
                .map_err(|e| CliError::data(&asset_path, e))?,
        ),
        #[cfg(feature = "embree")]
        TracerArg::EmbreeTriangles => Box::new(
            prt_embree::EmbreeTracer::build_kernel(mesh.triangles(), prt_embree::Kernel::Embree)
                .map_err(|e| CliError::data(&asset_path, e))?,
        ),
    };

    let samples = match (a.samples, a.target_error) {
        (_, Some(t)) => SampleCount::Adaptive {
            target: t,
            min: 64,
            max: a.max_samples,
        },
        (Some(n), None) => SampleCount::Fixed(n),
        (None, None) => SampleCount::Fixed(256),
    };
    let bounces = match a.bounces.as_str() {
        "auto" => Bounces::Auto,
        s => Bounces::Fixed(
            s.parse()
                .map_err(|_| CliError::Usage(format!("--bounces '{s}': a number or auto")))?,
        ),
    };
    let mut settings = BakeSettings {
        bands,
        kind: kind(a.transfer),
        glossy: a.glossy,
        samples,
        bounces,
        seed: a.seed,
        ..BakeSettings::default()
    };
    settings.solver.tolerance = a.solver_tolerance;
    Ok(Prepared {
        bands,
        probe_sh,
        pixels,
        scene_in,
        spans,
        mesh,
        tracer,
        settings,
        asset_path,
        probe_path,
    })
}

/// Progress of a bake: a bar on a terminal, JSON `progress` events under `--json`, nothing under
/// `--quiet` (see [`log::Progress`]).
pub fn progress_log() -> log::Progress {
    log::Progress::new("points")
}

/// `prtbake bake`.
pub fn run(a: &BakeArgs) -> Result<(), CliError> {
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let allowed: &[OutputKind] = if shard.is_some() {
        &[OutputKind::Shard]
    } else {
        &[OutputKind::Usd, OutputKind::Json]
    };
    output_kind(&a.output, allowed)?;
    if shard.is_some() && a.report.is_some() {
        return Err(CliError::Usage("--report with --shard: the report of a sharded bake is written by `prtbake merge --report`".into()));
    }
    let prep = prepare(a, None)?;
    let job =
        Bake::new(&prep.mesh, prep.settings.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    log::event(
        "plan",
        &job.plan().to_string(),
        serde_json::json!({ "plan": job.plan() }),
    );
    let bar = progress_log();
    let progress = |p: bake::Progress| bar.set(p.phase, p.done, p.total);
    if let Some(sh) = shard {
        let part = job
            .run_shard(prep.tracer.as_ref(), sh, &progress)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        bar.finish();
        let header = crate::shard::Header::new(a, &prep, &job, &part)?;
        crate::shard::write(&a.output, &header, &part)?;
        log::info(&format!(
            "shard {sh}: {} of {} points in {:.2} s",
            part.direct.len(),
            part.points,
            part.total_seconds
        ));
        log::wrote(&a.output, false);
        return Ok(());
    }
    let out = job
        .run_with_progress(prep.tracer.as_ref(), &progress)
        .map_err(|e| CliError::Internal(e.to_string()))?;
    bar.finish();
    write_outputs(a, &prep, &out)
}

/// Writes what a finished bake produces: `-o` (USD or JSON) and `--report`. Shared by `bake`
/// and `merge`, so that a merged bake writes exactly what the single-process bake writes.
pub fn write_outputs(
    a: &BakeArgs,
    prep: &Prepared,
    out: &bake::BakeOutput,
) -> Result<(), CliError> {
    log::event(
        "report",
        &out.report.to_string(),
        serde_json::json!({ "report": &out.report }),
    );
    let (bands, probe_sh) = (prep.bands, &prep.probe_sh);
    let usd_out = output_kind(&a.output, &[OutputKind::Usd, OutputKind::Json])? == OutputKind::Usd;

    // The exit radiance the probe gives each point (RGB), and the per-point error figure.
    let nc = bands * bands;
    let exit_radiance = (0..out.points.len())
        .map(|p| {
            let mut e = [0.0; 3];
            for (k, ek) in e.iter_mut().enumerate() {
                let t = out.transfer_of(p, k.min(out.channels - 1));
                *ek = t.iter().zip(probe_sh).map(|(t, l)| t * l[k]).sum();
            }
            e
        })
        .collect();
    let transfer_error = out
        .stderr
        .chunks_exact(nc)
        .map(|s| s.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let file = BakeFile {
        tool: "prtbake",
        version: env!("CARGO_PKG_VERSION"),
        format: "prtbake-transfer-json-1",
        asset: a.asset.display().to_string(),
        probe: a.probe.display().to_string(),
        bands,
        basis: BASIS,
        frame: FRAME,
        kind: out.plan.kind,
        channels: out.channels,
        points: out.points.len(),
        point_vertex: &out.points.vertex,
        corner_points: &out.points.corner_points,
        transfer: &out.transfer,
        transfer_error,
        glossy_channels: out.glossy_channels,
        transfer_matrix: out.glossy.as_deref(),
        probe_sh,
        exit_radiance,
        plan: &out.plan,
        report: {
            let mut r =
                serde_json::to_value(&out.report).map_err(|e| CliError::Internal(e.to_string()))?;
            if let Some(m) = r.as_object_mut() {
                m.remove("timings");
            }
            r
        },
    };
    if let Some(r) = &a.report {
        let rep = serde_json::json!({ "plan": &out.plan, "report": &out.report, "probe_pixels": prep.pixels });
        write_atomic(
            r,
            serde_json::to_string_pretty(&rep)
                .unwrap_or_default()
                .as_bytes(),
        )?;
    }
    if usd_out {
        write_usd(a, prep, out)?;
    } else {
        let text = serde_json::to_vec(&file).map_err(|e| CliError::Internal(e.to_string()))?;
        write_atomic(&a.output, &text)?;
    }
    if let Some(r) = &a.report {
        log::wrote(r, false);
    }
    log::wrote(&a.output, false);
    Ok(())
}

/// Writes the USD layer: an override layer over a USD asset unless `--flatten`, else (and for
/// non-USD assets) a self-contained stage.
fn write_usd(a: &BakeArgs, prep: &Prepared, out: &bake::BakeOutput) -> Result<(), CliError> {
    let (scene_in, spans) = (&prep.scene_in, &prep.spans);
    let flatten = a.flatten || !scene_in.is_usd;
    let out_dir = a
        .output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let sublayer = if flatten {
        None
    } else {
        Some(
            usd_write::relative_path(&prep.asset_path, out_dir)
                .map_err(|e| CliError::output(&a.output, e))?,
        )
    };
    let json = |v: &dyn erased::Ser| v.json();
    let r = &out.report;
    let custom = vec![
        (
            "prtbake:version".to_string(),
            usd_write::Meta::Str(env!("CARGO_PKG_VERSION").into()),
        ),
        (
            "prtbake:asset".into(),
            usd_write::Meta::Str(a.asset.display().to_string()),
        ),
        (
            "prtbake:probe".into(),
            usd_write::Meta::Str(a.probe.display().to_string()),
        ),
        (
            "prtbake:settings".into(),
            usd_write::Meta::Str(json(&out.plan)),
        ),
        ("prtbake:report".into(), usd_write::Meta::Str(json(r))),
        ("prtbake:seed".into(), usd_write::Meta::Int(a.seed as i64)),
        (
            "prtbake:seconds".into(),
            usd_write::Meta::Double(r.timings.total),
        ),
        ("prtbake:rays".into(), usd_write::Meta::Int(r.rays as i64)),
        (
            "prtbake:maxStandardError".into(),
            usd_write::Meta::Double(r.stderr.max),
        ),
        (
            "prtbake:rmsStandardError".into(),
            usd_write::Meta::Double(r.stderr.rms),
        ),
        (
            "prtbake:sourceUpAxis".into(),
            usd_write::Meta::Str(scene_in.up_axis.clone()),
        ),
    ];
    let default_prim = scene_in.default_prim.clone().or_else(|| {
        scene_in
            .meshes
            .first()
            .and_then(|m| m.path.split('/').nth(1))
            .map(str::to_string)
    });
    let layer = usd_write::LayerInfo {
        sublayer,
        up_axis: scene_in.up_axis.clone(),
        meters_per_unit: scene_in.meters_per_unit,
        default_prim,
        custom,
    };
    let proxies = scene_in.meshes.iter().filter(|m| m.instance_proxy).count();
    if proxies > 0 && !flatten {
        log::warning(
            &prep.asset_path,
            &format!(
                "{proxies} instanced mesh(es) (instance proxies) shadow and light the scene but get no primvars in \
                 this override layer: USD shares one prototype between instances and ignores opinions under \
                 them; --flatten writes every instance's own transfer"
            ),
        );
    }
    let prims = asset::split(scene_in, spans, out, flatten);
    let kind = match out.plan.kind {
        TransferKind::Unshadowed => "unshadowed",
        TransferKind::Shadowed => "shadowed",
        TransferKind::Interreflected => "interreflected",
    };
    let meta = usd_write::TransferMeta {
        bands: out.bands,
        kind: kind.into(),
    };
    usd_write::write_usda(&a.output, &layer, &prims, &meta)?;
    Ok(())
}

/// JSON text of the plan and report for customLayerData.
mod erased {
    pub trait Ser {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Ser for T {
        fn json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}
