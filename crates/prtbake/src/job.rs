//! A bake prepared from its arguments: what `prtbake bake` and `prtbake merge` read and decide
//! before any ray (the probe's SH at the band count, the scene and its merged mesh, the tracer,
//! the settings), and the mesh reading `converge` and `bench-bake` share.
//!
//! `--bands auto` projects the probe onto [`AUTO_PROBE_BANDS`] bands and keeps the smallest
//! count `n` whose relative L2 irradiance truncation error is at most `--bands-error`
//! ([`prt_core::bake::auto_bands`]); the first `n²` coefficients of the longer projection are the
//! `n`-band projection (orthogonality of the basis).

use crate::args::{BakeArgs, BandsArg, GatherRefineArg, TracerArg};
use crate::error::CliError;
use crate::log;
use crate::probe;
use crate::shard::{FingerprintInputs, Fingerprints};
use prt_core::bake::{self, Bake, BakeMesh, BakeSettings, SampleCount};
use prt_core::sh::expansion;
use prt_core::tracer::{ObvhsTracer, Tracer};
use prt_io::asset;
use prt_io::probe::{sanitize, PixelReport};
use prt_io::usd;
use std::path::{Path, PathBuf};

/// Bands of the projection `--bands auto` chooses from.
pub const AUTO_PROBE_BANDS: usize = 17;

/// What a bake reads and decides before any ray.
pub struct Prepared {
    pub bands: usize,
    pub probe_sh: Vec<[f64; 3]>,
    /// Relative irradiance error of truncating the probe to `bands` (the `--bands auto`
    /// figure, from a 17-band projection).
    pub band_truncation: f64,
    pub pixels: PixelReport,
    pub scene_in: usd::Scene,
    pub spans: Vec<asset::Span>,
    pub mesh: BakeMesh,
    pub tracer: Box<dyn Tracer>,
    pub settings: BakeSettings,
    /// `--texture-size`: every prim's texels (the bake's surface points, until
    /// [`Prepared::take_surface_points`] hands them to the bake).
    pub texels: Option<prt_io::asset_texels::AssetTexels>,
    /// `--texture-size`: the texture part's expected memory, checked before the texels were set
    /// up ([`crate::texture_memory`]).
    pub texture_budget: Option<crate::texture_memory::TextureBudget>,
    /// Where the asset and probe were read: as given, or resolved against the shards' folder
    /// by a merge replaying their bake.
    pub asset_path: PathBuf,
    pub probe_path: PathBuf,
}

impl Prepared {
    /// The texels' surface points, moved out for [`new_bake`] (a texture's points are its
    /// largest per-texel data: one copy, owned by the bake). Empty for a vertex bake.
    pub fn take_surface_points(&mut self) -> Vec<prt_core::bake::SurfacePoint> {
        self.texels
            .as_mut()
            .map_or_else(Vec::new, |t| t.take_points())
    }

    /// The fingerprints of the inputs this read, for the bake `job` (a shard file records them,
    /// a merge compares them with the inputs it reads again).
    pub fn fingerprints(&self, job: &Bake) -> Result<Fingerprints, CliError> {
        Fingerprints::of(&FingerprintInputs {
            asset_file: &self.asset_path,
            probe_file: &self.probe_path,
            read: &self.read_files(),
            mesh: &self.mesh,
            points: job.points(),
            probe_sh: &self.probe_sh,
        })
    }

    /// The files the scene was read from besides the asset: the layers it composes and the
    /// albedo textures of its materials.
    pub fn read_files(&self) -> Vec<PathBuf> {
        let layers = self.scene_in.layers.iter().skip(1).cloned();
        // Mesh-level and GeomSubset materials.
        let textures = self
            .scene_in
            .meshes
            .iter()
            .flat_map(|m| {
                m.material
                    .iter()
                    .chain(m.subsets.iter().map(|s| &s.material))
            })
            .filter_map(|a| match &a.source {
                usd::MaterialColor::Texture(t) => Some(t.file.clone()),
                usd::MaterialColor::Constant(_) => None,
            });
        let mut files: Vec<PathBuf> = Vec::new();
        // (A texture inside a usdz is no file of its own: the package is among the layers.)
        for f in layers.chain(textures).filter(|f| f.is_file()) {
            if !files.contains(&f) {
                files.push(f);
            }
        }
        files
    }
}

/// Reads an OBJ/OFF mesh (split normals kept as per-corner normals) with a constant albedo.
pub fn read_bake_mesh(path: &Path, albedo: [f64; 3]) -> Result<BakeMesh, CliError> {
    let scene_in = usd::read_scene(path, None)?;
    Ok(asset::merge(&scene_in, albedo)
        .map_err(|e| CliError::data(path, e))?
        .0)
}

/// `p` as given, or under `base` when relative (a merge replaying a shard's bake).
fn resolve(base: Option<&Path>, p: &Path) -> PathBuf {
    match base {
        Some(b) if p.is_relative() => b.join(p),
        _ => p.to_path_buf(),
    }
}

/// The band count and the probe's SH at it (module docs for `auto`).
fn probe_bands(
    a: &BakeArgs,
    path: &Path,
    project_probe: impl Fn(usize) -> Result<Vec<[f64; 3]>, CliError>,
) -> Result<(usize, Vec<[f64; 3]>, f64), CliError> {
    let channels = |sh: &[[f64; 3]]| -> Result<Vec<Vec<f64>>, CliError> {
        (0..3)
            .map(|k| expansion::rgb_channel(sh, k))
            .collect::<Result<_, _>>()
            .map_err(|e| CliError::data(path, e))
    };
    match a.bands {
        BandsArg::Auto => {
            let sh = project_probe(AUTO_PROBE_BANDS)?;
            let ch = channels(&sh)?;
            let refs: Vec<&[f64]> = ch.iter().map(|c| c.as_slice()).collect();
            let pick =
                bake::auto_bands(&refs, a.bands_error).map_err(|e| CliError::data(path, e))?;
            log::info(&format!(
                "bands auto: {} bands (relative irradiance truncation error {:.2e} <= {:.2e}, from a {AUTO_PROBE_BANDS}-band projection)",
                pick.bands, pick.relative_error, a.bands_error
            ));
            Ok((
                pick.bands,
                sh[..pick.bands * pick.bands].to_vec(),
                pick.relative_error,
            ))
        }
        BandsArg::Fixed(n) => {
            if n == 0 || n > 32 {
                return Err(CliError::Usage(format!(
                    "--bands {n} must be in 1..=32 for a bake"
                )));
            }
            if n >= AUTO_PROBE_BANDS {
                // Beyond the auto projection's bands: the figure would be 0 of what is seen.
                return Ok((n, project_probe(n)?, 0.0));
            }
            // One projection to AUTO_PROBE_BANDS gives both the bake's first n² coefficients
            // (as `--bands auto` takes its own) and the truncation figure.
            let wide = project_probe(AUTO_PROBE_BANDS)?;
            let ch = channels(&wide)?;
            let refs: Vec<&[f64]> = ch.iter().map(|c| c.as_slice()).collect();
            let truncation =
                bake::truncation_error(&refs, n).map_err(|e| CliError::data(path, e))?;
            Ok((n, wide[..n * n].to_vec(), truncation))
        }
    }
}

/// The tracer `--tracer` names, over `mesh`.
fn build_tracer(
    tracer: TracerArg,
    mesh: &BakeMesh,
    asset_path: &Path,
) -> Result<Box<dyn Tracer>, CliError> {
    let data = |e: prt_core::tracer::TracerError| CliError::data(asset_path, e);
    Ok(match tracer {
        TracerArg::Obvhs => Box::new(ObvhsTracer::build(mesh.triangles()).map_err(data)?),
        #[cfg(feature = "embree")]
        TracerArg::Embree => {
            Box::new(prt_embree::EmbreeTracer::build(mesh.triangles()).map_err(data)?)
        }
        #[cfg(feature = "embree")]
        TracerArg::EmbreeTriangles => Box::new(
            prt_embree::EmbreeTracer::build_kernel(mesh.triangles(), prt_embree::Kernel::Embree)
                .map_err(data)?,
        ),
    })
}

/// A probe read before the bake (the Python module's `prtbake.Probe`, from a file or an array):
/// its sanitised image in the layout of `a.probe_args`, what the bad-pixel policy changed, and a
/// rotation `R` of its SH (`L'(R d) = L(d)`), if any. `--probe` names it in messages and the report.
pub struct GivenProbe<'a> {
    pub img: &'a prt_io::probe::Image,
    pub pixels: PixelReport,
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// Reads the probe and the scene, builds the tracer and the settings of the bake `a` describes
/// (relative paths under `base` when given).
pub fn prepare(a: &BakeArgs, base: Option<&Path>) -> Result<Prepared, CliError> {
    prepare_with(a, base, None)
}

/// As [`prepare`], with the probe `given` instead of read from `--probe`.
pub fn prepare_with(
    a: &BakeArgs,
    base: Option<&Path>,
    given: Option<&GivenProbe<'_>>,
) -> Result<Prepared, CliError> {
    // `--albedo` overrides the asset's albedo; without it each prim's material or displayColor
    // decides, the default where it has neither.
    let (albedo, choice) = match a.albedo {
        Some(x) => (x.0, asset::AlbedoChoice::Override),
        None => (crate::args::DEFAULT_ALBEDO, asset::AlbedoChoice::Asset),
    };
    let asset_path = resolve(base, &a.asset);
    let probe_path = resolve(base, &a.probe);
    // Probe first: it decides the band count.
    let probe = match given {
        Some(g) => bake_probe(a, &probe_path, g.img, g.pixels, g.rotation)?,
        None => read_bake_probe(a, &probe_path)?,
    };
    // Scene (every mesh merged: they shadow each other) and tracer.
    let scene_in = read_asset(a, &asset_path)?;
    let (mesh, spans) = merge_scene(&scene_in, albedo, choice, &asset_path)?;
    let tracer = build_tracer(a.tracer, &mesh, &asset_path)?;
    let settings = bake_settings(a, probe.bands);
    // A texture bake: its memory checked before any texel is allocated, then its texels.
    let (texels, texture_budget) = match a.texture_size {
        None => (None, None),
        Some(t) => {
            let job = crate::texture_memory::TextureJob {
                args: a,
                scene: &scene_in,
                mesh: &mesh,
                settings: &settings,
                size: t,
                asset_path: &asset_path,
            };
            let budget = crate::texture_memory::check(&job, |k| skip_prim(a, &scene_in, k))?;
            let tx = texels(
                a,
                &scene_in,
                &spans,
                t,
                &asset_path,
                choice == asset::AlbedoChoice::Asset,
            )?;
            (Some(tx), Some(budget))
        }
    };
    Ok(Prepared {
        bands: probe.bands,
        probe_sh: probe.sh,
        band_truncation: probe.band_truncation,
        pixels: probe.pixels,
        scene_in,
        spans,
        mesh,
        tracer,
        settings,
        texels,
        texture_budget,
        asset_path,
        probe_path,
    })
}

/// The probe as the bake uses it: its SH projection to the band count it decided.
struct BakeProbe {
    bands: usize,
    sh: Vec<[f64; 3]>,
    band_truncation: f64,
    pixels: PixelReport,
}

/// Reads and sanitizes the probe and projects it to the band count (`--bands`, or the one
/// `auto` picks), saying how many texel channels were set to 0.
fn read_bake_probe(a: &BakeArgs, probe_path: &Path) -> Result<BakeProbe, CliError> {
    let pa = &a.probe_args;
    let mut img = probe::read_layout(probe_path, pa.layout)?;
    let pixels = sanitize(probe_path, &mut img, pa.bad_pixels())?;
    bake_probe(a, probe_path, &img, pixels, None)
}

/// The [`BakeProbe`] of a read and sanitised probe image, its SH turned by `rotation` if given.
fn bake_probe(
    a: &BakeArgs,
    probe_path: &Path,
    img: &prt_io::probe::Image,
    pixels: PixelReport,
    rotation: Option<[[f64; 3]; 3]>,
) -> Result<BakeProbe, CliError> {
    let pa = &a.probe_args;
    let (bands, sh, band_truncation) = probe_bands(a, probe_path, |n| {
        let mut c = probe::project_layout(probe_path, n, img, pa.layout, pa.convention())?.0;
        if let Some(r) = &rotation {
            probe::rotate(probe_path, r, &mut c)?;
        }
        Ok(c)
    })?;
    if pixels.non_finite + pixels.negative > 0 {
        log::info(&format!(
            "probe: {} non-finite and {} negative texel channels set to 0",
            pixels.non_finite, pixels.negative
        ));
    }
    Ok(BakeProbe {
        bands,
        sh,
        band_truncation,
        pixels,
    })
}

/// Reads the asset's scene (`--prim`; the UV set only for a texture bake), logging its warnings
/// and what it holds.
fn read_asset(a: &BakeArgs, asset_path: &Path) -> Result<usd::Scene, CliError> {
    if a.prim.is_some() && asset_path.is_file() && !usd::is_usd_path(asset_path) {
        return Err(prt_io::IoError::input(asset_path, "--prim applies to USD assets only").into());
    }
    let scene_in = usd::read_scene_with(
        asset_path,
        &usd::ReadOptions {
            prim: a.prim.clone(),
            // UVs only for a texture bake and a glTF export (TEXCOORD_0): a vertex bake does not
            // fail on a UV set it never uses.
            uv_primvar: if a.texture_size.is_some()
                || matches!(
                    prt_io::lowercase_extension(&a.output).as_str(),
                    "glb" | "gltf"
                ) {
                a.uv.clone()
            } else {
                String::new()
            },
            // A USD output replaces what an earlier bake authored in the asset
            // (`outputs::prior_bake`): read it from the stage opened here, not a second time.
            prior_bake: usd::is_usd_path(&a.output),
        },
    )?;
    for w in &scene_in.warnings {
        log::warning(asset_path, w);
    }
    log::info(&format!(
        "{}: {} mesh(es), upAxis {}, metersPerUnit {} (kept: points stay in stage space)",
        a.asset.display(),
        scene_in.meshes.len(),
        scene_in.up_axis,
        scene_in.meters_per_unit
    ));
    Ok(scene_in)
}

/// The scene's meshes merged into the bake mesh, with each prim's span of it; logs where each
/// prim's albedo came from.
fn merge_scene(
    scene_in: &usd::Scene,
    albedo: [f64; 3],
    choice: asset::AlbedoChoice,
    asset_path: &Path,
) -> Result<(BakeMesh, Vec<asset::Span>), CliError> {
    let (mesh, spans, sources) =
        asset::merge_with(scene_in, albedo, choice).map_err(|e| match e {
            asset::MergeError::Texture(e) => CliError::Io(e),
            asset::MergeError::Bake(e) => CliError::data(asset_path, e),
        })?;
    for (m, src) in scene_in.meshes.iter().zip(&sources) {
        log::event(
            "albedo",
            &format!("albedo: {}: {src}", m.path),
            serde_json::json!({ "prim": m.path, "albedo": src }),
        );
    }
    Ok((mesh, spans))
}

/// The bake's settings from the arguments: sample count (fixed, or adaptive to
/// `--target-error`), transfer kind, bounces, solver and gather refinement.
fn bake_settings(a: &BakeArgs, bands: usize) -> BakeSettings {
    let samples = match (a.samples, a.target_error) {
        (_, Some(t)) => SampleCount::Adaptive {
            target: t,
            min: 64,
            max: a.max_samples,
        },
        (Some(n), None) => SampleCount::Fixed(n),
        (None, None) => SampleCount::Fixed(256),
    };
    let mut settings = BakeSettings {
        bands,
        kind: a.transfer.kind(),
        glossy: a.glossy,
        samples,
        bounces: a.bounces,
        seed: a.seed,
        ..BakeSettings::default()
    };
    a.solver_tolerance.apply(&mut settings.solver);
    settings.refine = bake::RefineSettings {
        enabled: a.gather_refine == GatherRefineArg::Auto,
        edge_ratio: a.gather_edge_ratio,
        max_depth: a.gather_max_depth,
        deepen_rounds: if a.target_error.is_some() {
            a.refine_rounds
        } else {
            0
        },
        ..bake::RefineSettings::default()
    };
    settings
}

/// Whether prim `k` gets no texels: its transfer goes nowhere (an instance proxy in an override
/// layer).
fn skip_prim(a: &BakeArgs, scene: &usd::Scene, k: usize) -> bool {
    scene.meshes[k].instance_proxy && !a.flatten && scene.is_usd
}

/// The texels of a texture bake (`--texture-size`): every prim's, with the albedo of its
/// material's texture at every texel when `material_albedo`, logged per prim with what its
/// UV layout holds (overlaps and UVs outside [0, 1] are warned about: overlapping texels
/// take the triangle that covers most of them). Prims whose transfer goes nowhere (instance
/// proxies in an override layer) get none.
fn texels(
    a: &BakeArgs,
    scene: &usd::Scene,
    spans: &[asset::Span],
    t: crate::args::TextureSize,
    asset_path: &Path,
    material_albedo: bool,
) -> Result<prt_io::asset_texels::AssetTexels, CliError> {
    let mut tx = prt_io::asset_texels::texels(scene, spans, t.width, t.height, &a.uv, |k| {
        skip_prim(a, scene, k)
    })
    .map_err(|m| CliError::data(asset_path, m))?;
    if material_albedo {
        tx.sample_material_albedo(scene)?;
    }
    for p in &tx.prims {
        let st = &p.stats;
        let path = &scene.meshes[p.prim].path;
        log::event(
            "texels",
            &format!(
                "texels: {path}: {t} in primvars:{}, {} covered ({} triangles; {} texels in overlapping charts, {} triangles with UVs outside [0, 1], {} with no UV area)",
                a.uv, st.covered, st.triangles, st.overlapping, st.outside_uvs, st.degenerate_uv
            ),
            serde_json::json!({ "prim": path, "width": t.width, "height": t.height, "covered": st.covered, "triangles": st.triangles, "overlapping": st.overlapping, "outside_uvs": st.outside_uvs, "degenerate_uv": st.degenerate_uv }),
        );
        if st.overlapping > 0 || st.outside_uvs > 0 {
            log::warning(
                asset_path,
                &format!(
                    "{path}: {} texels where UV charts overlap (each takes the triangle covering most of it), {} triangles with UVs outside [0, 1] (not wrapped: only their part inside the texture is baked)",
                    st.overlapping, st.outside_uvs
                ),
            );
        }
        if st.covered == 0 {
            return Err(CliError::data(
                asset_path,
                format!(
                    "{path}: no texel of the {t} texture is covered by its UVs (primvars:{})",
                    a.uv
                ),
            ));
        }
    }
    Ok(tx)
}

/// Progress of a bake: a bar on a terminal, JSON `progress` events under `--json`, nothing under
/// `--quiet` (see [`log::Progress`]).
pub fn progress_log() -> log::Progress {
    log::Progress::new("points")
}

/// The bake of `prep`: its mesh and settings, and the texels of a texture bake as surface points
/// `points` ([`Prepared::take_surface_points`]; for `bake` and for `merge`, which gathers the
/// texels in its finish).
pub fn new_bake(
    prep: &Prepared,
    points: Vec<prt_core::bake::SurfacePoint>,
) -> Result<Bake<'_>, CliError> {
    let job =
        Bake::new(&prep.mesh, prep.settings.clone()).map_err(|e| CliError::Usage(e.to_string()))?;
    if prep.texels.is_none() {
        return Ok(job);
    }
    job.with_surface_points(points)
        .map_err(|e| CliError::data(&prep.asset_path, e))
}

/// Plans the bake of `prep` (`a` its arguments, `points` its texels' surface points, `shard` the
/// part this process computes): the
/// plan and the gather refinement, each logged as an event (`plan`, `refine`), then the memory
/// check ([`check_memory`]). Nothing of the bake's own rays has run yet.
pub fn plan<'p>(
    a: &BakeArgs,
    prep: &'p Prepared,
    points: Vec<prt_core::bake::SurfacePoint>,
    shard: Option<prt_core::bake::Shard>,
) -> Result<(Bake<'p>, prt_core::bake::MemoryEstimate), CliError> {
    let mut job = new_bake(prep, points)?;
    log::event(
        "plan",
        &job.plan().to_string(),
        serde_json::json!({ "plan": job.plan() }),
    );
    let refined = job.refine(prep.tracer.as_ref());
    log::event(
        "refine",
        &refined.note(&prep.settings.refine),
        serde_json::json!({ "refine": refined }),
    );
    let estimate = check_memory(a, prep, &mut job, shard)?;
    Ok((job, estimate))
}

/// The memory a bake is expected to need in this process (the plan's estimate, plus writing the
/// output), logged as the plan's `memory` line; refuses (exit 4, before the bake's rays: only
/// the refinement pilot has run) one that exceeds `--max-memory`, by default the memory the
/// machine has available now. A shard holds its share of the per-point results and hits.
/// What the limit (without `--max-memory`: half the available memory) leaves beyond the
/// estimate becomes the solve's budget for located bounce hits (`SolveSettings::located_memory`:
/// faster products, same result), and the estimate counts them where they fit.
pub fn check_memory(
    a: &BakeArgs,
    prep: &Prepared,
    job: &mut Bake,
    shard: Option<prt_core::bake::Shard>,
) -> Result<prt_core::bake::MemoryEstimate, CliError> {
    let (limit, source) = crate::texture_memory::limit(a);
    if limit > 0 {
        // Located hits may take the bake up to `--max-memory`, or without it up to half the
        // available memory (a farm node runs other jobs too); an eighth of the estimate is
        // kept spare (on the 1.66M-vertex armadillo the estimate falls ~7% short).
        let room = if a.max_memory.is_some() {
            limit
        } else {
            limit / 2
        };
        job.set_located_memory(0);
        let without = expected_peak(a, prep, job, shard).0.peak;
        job.set_located_memory(room.saturating_sub(without + without / 8));
    }
    let (e, write, what) = expected_peak(a, prep, job, shard);
    let peak = e.peak;
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    log::event(
        "memory",
        &format!(
            "memory: {what} expects a peak of {:.2} GiB (bounce hits {:.2} GiB, solve {:.2}, error estimate {:.2}, glossy {:.2}, writing {:.2}, textures {:.2}); limit {:.2} GiB ({source})",
            gib(peak),
            gib(e.hits),
            gib(e.solve),
            gib(e.error),
            gib(e.glossy),
            gib(write),
            gib(prep.texture_budget.map_or(0, |b| b.peak())),
            gib(limit),
        ),
        serde_json::json!({ "memory": e, "writing": write, "limit": limit, "limit_source": source }),
    );
    if limit > 0 && peak > limit {
        let textures = prep
            .texture_budget
            .is_some_and(|b| shard.is_none() && b.peak() == peak);
        let hint = if textures {
            "the texture phases dominate: lower --texture-size"
        } else {
            "lower --samples, bake it in shards (--shard I/N holds a share of the per-point data)"
        };
        return Err(CliError::data(
            &prep.asset_path,
            format!(
                "the bake needs about {:.2} GiB, more than the {:.2} GiB of {source}: {hint}, or raise --max-memory",
                gib(peak),
                gib(limit)
            ),
        ));
    }
    Ok(e)
}

/// The plan's estimate for this process, its peak including writing the output: `(estimate,
/// writing, whose peak)`.
fn expected_peak(
    a: &BakeArgs,
    prep: &Prepared,
    job: &Bake,
    shard: Option<prt_core::bake::Shard>,
) -> (prt_core::bake::MemoryEstimate, u64, &'static str) {
    let mut e = job.memory_estimate(prep.tracer.as_ref());
    let plan = job.plan();
    // Writing: f32 copies of the transfer and matrices, and their encoding (usdc: 4 bytes per
    // float; text: ~12), while the bake's output arrays are alive.
    let nc = plan.coefficients as u64;
    let glossy = if plan.glossy {
        plan.channels as u64 * nc * nc
    } else {
        0
    };
    let floats = plan.points as u64 * (plan.channels as u64 * nc + glossy);
    let text = !matches!(
        prt_io::lowercase_extension(&a.output).as_str(),
        "usdc" | "usd"
    );
    let write = e.scene + floats * (4 + if text { 12 } else { 4 }) + floats * 8 * 2;
    // A texture bake (`crate::texture_memory`): what its texels keep is alive through the
    // per-vertex phases, and their output while the layer is written; its own phases (setup,
    // final gather, writing the textures) peak over what the process held before the texels.
    let tex = prep.texture_budget;
    let kept = tex.map_or(0, |b| b.memory.kept);
    let write = write + kept + tex.map_or(0, |b| b.memory.output);
    let (peak, what) = match shard {
        Some(s) => {
            let share = |b: u64| e.scene + (b.saturating_sub(e.scene)) / s.count as u64;
            let setup = tex.map_or(0, |b| b.resident + b.memory.setup);
            ((share(e.direct) + kept).max(setup), "this shard")
        }
        None => (
            (e.peak + kept).max(write).max(tex.map_or(0, |b| b.peak())),
            "the bake",
        ),
    };
    e.peak = peak;
    (e, write, what)
}
