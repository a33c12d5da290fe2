//! What a finished bake writes: `-o` (USD primvars, the contract in `prt_io::usd::primvars`, or the
//! documented JSON result `prtbake-transfer-json-1`) and `--report`. Shared by `bake` and
//! `merge`, so that a merged bake writes exactly what the single-process bake writes.
//!
//! The exit radiance written next to the transfer is `L_o(p) = Σ_i T_i(p) L_i` per colour channel
//! (grey transfer uses its one vector for all three), with `L` the probe's SH at the bake's band
//! count. A point's error figure (`transfer_error`, `primvars:prt:transferError`) is the bake's
//! total transfer error estimate (noise of the direct part and of the bounce gather, the
//! gather's discretisation bias and the solve's bound; `BakeOutput::transfer_error`); `exit_radiance_error` is the same
//! estimate in exit radiance for this probe. The probe's band truncation (the irradiance error of
//! cutting it to the bake's bands, the `--bands auto` figure) is reported separately: it is the
//! probe's, not the transfer's.

use crate::args::BakeArgs;
use crate::error::CliError;
use crate::job::Prepared;
use crate::log;
use crate::probe::{BASIS, FRAME};
use prt_core::bake::{self, TransferKind};
use prt_io::asset;
use prt_io::output::{check_distinct, Committed, Role, Transaction};
use prt_io::texture::transfer_files;
use prt_io::usd::primvars::Interpolation;
use prt_io::usd::prior_bake::PriorBake;
use prt_io::usd::write as usd_write;
use prt_io::usd::MeshUv;
use serde::Serialize;
use std::path::{Path, PathBuf};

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
    /// Per point: the total error estimate of its transfer (L2 norm over coefficients).
    transfer_error: Vec<f64>,
    glossy_channels: usize,
    /// `[point][channel][row][column]`, flattened, row-major (out x in), if baked.
    transfer_matrix: Option<&'a [f64]>,
    /// The probe's SH (RGB, `bands²`) and the exit radiance it gives every point (RGB).
    probe_sh: &'a [[f64; 3]],
    exit_radiance: Vec<[f64; 3]>,
    /// Per point: 1-sigma error estimate of `exit_radiance` (RGB).
    exit_radiance_error: Vec<[f64; 3]>,
    /// Relative irradiance error of truncating the probe to `bands`.
    band_truncation: f64,
    plan: &'a bake::BakePlan,
    /// The bake report without its wall-clock `timings` and measured peak `memory` (those go
    /// to `--report`), so that the same inputs and seed give a byte-identical file.
    report: serde_json::Value,
}

/// What `-o` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    Usd,
    Json,
    /// glTF 2.0 (`.glb`, `.gltf`): the meshes with the transfer as `_PRT_T*` attributes
    /// ([`prt_io::gltf`]).
    Gltf,
    /// A `--shard` result (`.prtshard`).
    Shard,
}

/// Checks `-o` (its folder exists, it is not a folder) and returns the kind its extension asks
/// for among `allowed`.
pub fn output_kind(output: &Path, allowed: &[OutputKind]) -> Result<OutputKind, CliError> {
    prt_io::output::check_target(output)?;
    let ext = prt_io::lowercase_extension(output);
    let kind = match ext.as_str() {
        "usda" | "usdc" | "usd" => Some(OutputKind::Usd),
        "json" => Some(OutputKind::Json),
        "glb" | "gltf" => Some(OutputKind::Gltf),
        "prtshard" => Some(OutputKind::Shard),
        _ => None,
    };
    match kind {
        Some(k) if allowed.contains(&k) => Ok(k),
        _ => {
            let names: Vec<&str> = allowed
                .iter()
                .map(|k| match k {
                    OutputKind::Usd => ".usda, .usdc, .usd",
                    OutputKind::Json => ".json",
                    OutputKind::Gltf => ".glb, .gltf",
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

/// Checks what `a` asks to write, before any work: `-o`'s kind among `allowed`, and that a texture
/// bake writes USD (its textures are wired into the layer). Shared by `bake` and `merge`, so
/// that a merge refuses what the bake refuses, with the same exit code.
pub fn check_request(a: &BakeArgs, allowed: &[OutputKind]) -> Result<OutputKind, CliError> {
    let kind = output_kind(&a.output, allowed)?;
    if a.texture_size.is_some() && matches!(kind, OutputKind::Json | OutputKind::Gltf) {
        return Err(CliError::Usage(format!(
            "-o {}: --texture-size writes OpenEXR textures wired into a USD output: -o must be .usda, .usdc or .usd",
            a.output.display()
        )));
    }
    if let (OutputKind::Gltf, crate::args::BandsArg::Fixed(n)) = (kind, a.bands) {
        prt_io::gltf::check_bands(n)
            .map_err(|m| CliError::Usage(format!("-o {}: {m}", a.output.display())))?;
    }
    if kind == OutputKind::Usd {
        check_recordable(a)?;
    }
    Ok(kind)
}

/// Refuses, before the bake, a USD output whose layer could not record the asset's and probe's
/// paths or the sublayer exactly (the same checks the writers make at the end; exit 5).
fn check_recordable(a: &BakeArgs) -> Result<(), CliError> {
    path_text(&a.asset, &a.output)?;
    path_text(&a.probe, &a.output)?;
    if a.flatten || !prt_io::usd::is_usd_path(&a.asset) {
        return Ok(());
    }
    let dir = prt_io::output::target_dir(&a.output);
    usd_write::relative_path(&a.asset, dir)
        .and_then(|rel| usd_write::check_asset_literal(&rel))
        .map_err(|m| CliError::output(&a.output, format!("the sublayer: {m}")))
}

/// The inputs `a` names, as given (before they are read).
pub fn given_inputs(a: &BakeArgs) -> Vec<Role<'_>> {
    vec![
        Role {
            what: "the input asset",
            path: &a.asset,
        },
        Role {
            what: "the probe",
            path: &a.probe,
        },
    ]
}

/// The inputs a prepared bake read: the asset, the probe, and `files`, the other files the scene
/// was read from ([`Prepared::read_files`]: composed layers, albedo textures).
pub fn read_inputs<'a>(prep: &'a Prepared, files: &'a [PathBuf]) -> Vec<Role<'a>> {
    let mut ins = vec![
        Role {
            what: "the input asset",
            path: &prep.asset_path,
        },
        Role {
            what: "the probe",
            path: &prep.probe_path,
        },
    ];
    ins.extend(files.iter().map(|l| Role {
        what: "a file the input asset composes or reads",
        path: l,
    }));
    ins
}

/// Refuses outputs that would overwrite one of `inputs` or one another (`-o`, `--report`, a
/// texture bake's shader definition): a usage error naming both.
pub fn check_overlap(a: &BakeArgs, inputs: &[Role<'_>]) -> Result<(), CliError> {
    let def = prt_io::output::target_dir(&a.output)
        .join(prt_io::usd::primvars::TRANSFER_SHADER_DEFINITION_FILE);
    let mut outs = vec![Role {
        what: "-o",
        path: &a.output,
    }];
    if let Some(r) = &a.report {
        outs.push(Role {
            what: "--report",
            path: r,
        });
    }
    if a.texture_size.is_some() {
        outs.push(Role {
            what: "the texture bake's shader definition",
            path: &def,
        });
    }
    check_distinct(&outs, inputs).map_err(CliError::Usage)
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
    let out_kind = output_kind(
        &a.output,
        &[OutputKind::Usd, OutputKind::Json, OutputKind::Gltf],
    )?;
    let usd_out = out_kind == OutputKind::Usd;

    // The exit radiance the probe gives each point (RGB), and the per-point error figure.
    let exit_radiance = (0..out.points.len())
        .map(|p| out.exit_radiance_rgb(p, probe_sh))
        .collect();
    let transfer_error = (0..out.points.len())
        .map(|p| out.transfer_error(p))
        .collect();
    let exit_radiance_error = (0..out.points.len())
        .map(|p| out.exit_radiance_error(p, probe_sh))
        .collect();
    // The error parts are in the report logged above; the probe's truncation is not the bake's.
    log::event(
        "band_truncation",
        &format!(
            "probe band truncation at {bands} bands: {:.2e} of the irradiance",
            prep.band_truncation
        ),
        serde_json::json!({ "band_truncation": prep.band_truncation }),
    );
    let e = &out.report.errors;
    if let Some(t) = a.target_error.filter(|&t| e.total.max > t) {
        log::warning(
            &prep.asset_path,
            &format!(
                "total transfer error max {:.3e} exceeds --target-error {t:.3e}: noise max {:.3e} (more --max-samples), gather discretisation max {:.3e} (lower --gather-edge-ratio, more --refine-rounds), solve bound {:.3e} per coefficient (lower --solver-tolerance){}",
                e.total.max, e.noise.max, e.discretisation.max, e.solve,
                out.report.target.as_ref().map_or(String::new(), |s| format!("; refinement rounds stopped: {}", s.stopped.describe()))
            ),
        );
    }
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
        exit_radiance_error,
        band_truncation: prep.band_truncation,
        plan: &out.plan,
        report: {
            let mut r =
                serde_json::to_value(&out.report).map_err(|e| CliError::Internal(e.to_string()))?;
            if let Some(m) = r.as_object_mut() {
                m.remove("timings");
                m.remove("memory");
            }
            r
        },
    };
    let replaces = prior_bake(prep, usd_out)?;
    // Every output as one transaction: the report, then the layer and its files, the layer last.
    let mut tx = transaction();
    if let Some(r) = &a.report {
        let rep = serde_json::json!({ "plan": &out.plan, "report": &out.report, "probe_pixels": prep.pixels, "band_truncation": prep.band_truncation, "replaced": replaced_json(&replaces) });
        let text =
            serde_json::to_string_pretty(&rep).map_err(|e| CliError::Internal(e.to_string()))?;
        tx.stage(r, text.as_bytes())?;
    }
    if usd_out {
        stage_usd(&mut tx, &Run { a, prep, out }, replaces)?;
    } else if out_kind == OutputKind::Gltf {
        stage_gltf(&mut tx, &Run { a, prep, out })?;
    } else {
        let text = serde_json::to_vec(&file).map_err(|e| CliError::Internal(e.to_string()))?;
        tx.stage(&a.output, &text)?;
    }
    let done = tx.commit()?;
    log_commit(&done);
    Ok(())
}

/// A transaction for a run's outputs, with the test-only fault hook when asked for
/// ([`crate::fault`]).
pub fn transaction() -> Transaction {
    match crate::fault::hook() {
        Some(h) => Transaction::new().with_hook(h),
        None => Transaction::new(),
    }
}

/// Logs what a commit put in place and what it removed or could not remove.
pub fn log_commit(done: &Committed) {
    for f in done.written.iter().chain(&done.unchanged) {
        log::wrote(f, false);
    }
    for f in &done.removed {
        log::event(
            "removed",
            &format!(
                "removed {} (an earlier bake's, no longer named)",
                f.display()
            ),
            serde_json::json!({ "file": f.display().to_string() }),
        );
    }
    for (f, why) in &done.left {
        log::warning(
            f,
            &format!("an earlier bake's file, no longer named, could not be removed: {why}"),
        );
    }
}

/// What a finished bake writes from: its arguments, what was read and decided, its result.
#[derive(Clone, Copy)]
struct Run<'a> {
    a: &'a BakeArgs,
    prep: &'a Prepared,
    out: &'a bake::BakeOutput,
}

/// The layer's provenance and error figures (`customLayerData`, the contract in
/// `prt_io::usd::primvars`).
fn custom_layer_data(run: &Run<'_>) -> Result<Vec<(String, usd_write::Meta)>, CliError> {
    use usd_write::Meta::{Double, Int, Str};
    let Run { a, prep, out } = *run;
    let json = |v: &dyn erased::Ser| v.json();
    let (r, e) = (&out.report, &out.report.errors);
    let entries = [
        ("version", Str(env!("CARGO_PKG_VERSION").into())),
        ("asset", Str(path_text(&a.asset, &a.output)?)),
        ("probe", Str(path_text(&a.probe, &a.output)?)),
        ("settings", Str(json(&out.plan))),
        ("report", Str(json(r))),
        ("seed", Int(a.seed as i64)),
        ("seconds", Double(r.timings.total)),
        ("rays", Int(r.rays as i64)),
        ("maxStandardError", Double(r.stderr.max)),
        ("rmsStandardError", Double(r.stderr.rms)),
        ("maxTransferError", Double(e.total.max)),
        ("rmsTransferError", Double(e.total.rms)),
        ("rmsNoise", Double(e.noise.rms)),
        ("rmsDiscretisationError", Double(e.discretisation.rms)),
        ("maxDiscretisationError", Double(e.discretisation.max)),
        ("solveErrorBound", Double(e.solve)),
        ("bandTruncationError", Double(prep.band_truncation)),
        ("sourceUpAxis", Str(prep.scene_in.up_axis.clone())),
    ];
    Ok(entries
        .into_iter()
        .map(|(k, v)| (format!("prtbake:{k}"), v))
        .collect())
}

/// Stages the USD layer (last) and its texture files: an override layer over a USD asset unless
/// `--flatten`, else (and for non-USD assets) a self-contained stage. The texture files the
/// previous layer at `-o` named go once the new layer is in place.
fn stage_usd(tx: &mut Transaction, run: &Run<'_>, replaces: PriorBake) -> Result<(), CliError> {
    let Run { a, prep, out } = *run;
    let (scene_in, spans) = (&prep.scene_in, &prep.spans);
    let flatten = a.flatten || !scene_in.is_usd;
    let out_dir = prt_io::output::target_dir(&a.output);
    let sublayer = if flatten {
        None
    } else {
        Some(
            usd_write::relative_path(&prep.asset_path, out_dir)
                .map_err(|e| CliError::output(&a.output, e))?,
        )
    };
    let custom = custom_layer_data(run)?;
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
        replaces,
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
    let mut prims = asset::split(scene_in, spans, out, flatten);
    if let Some(texels) = &prep.texels {
        stage_textures(tx, run, texels, out_dir, &mut prims)?;
    }
    // The mtlx render context is lit by the probe's SH (prt_io::usd::shading_mtlx).
    let light: Vec<[f32; 3]> = prep.probe_sh.iter().map(|c| c.map(|x| x as f32)).collect();
    let meta = usd_write::TransferMeta {
        bands: out.bands,
        kind: kind_name(out.plan.kind).into(),
        light: Some(light),
    };
    if prt_io::usd::shading_mtlx::writes_mtlx(&meta) {
        prt_io::usd::shading_mtlx::stage_mtlx_library(tx, out_dir)?;
    }
    // `.usd` may hold either form; it is written binary, like `.usdc`.
    let bytes = if prt_io::lowercase_extension(&a.output) == "usda" {
        usd_write::to_usda(&layer, &prims, &meta).map(String::into_bytes)
    } else {
        prt_io::usd::usdc::to_usdc(&layer, &prims, &meta)
    }
    .map_err(|m| CliError::output(&a.output, m))?;
    for f in prt_io::usd::layer_files::earlier_texture_files(&a.output) {
        tx.remove_after_commit(f);
    }
    tx.stage(&a.output, &bytes)?;
    Ok(())
}

/// Stages the glTF export of the bake (every prim, split where its transfer is faceVarying).
fn stage_gltf(tx: &mut Transaction, run: &Run<'_>) -> Result<(), CliError> {
    let Run { a, prep, out } = *run;
    prt_io::gltf::check_bands(out.bands).map_err(|m| CliError::data(&a.output, m))?;
    if out.glossy.is_some() {
        log::warning(
            &a.output,
            "the glossy transfer matrices are not exported to glTF (the diffuse transfer is)",
        );
    }
    let prims = asset::split(&prep.scene_in, &prep.spans, out, true);
    let info = prt_io::gltf::ExportInfo {
        bands: out.bands,
        kind: kind_name(out.plan.kind),
        basis: BASIS,
        frame: FRAME,
        probe: &a.probe.display().to_string(),
        probe_sh: &prep.probe_sh,
        generator: env!("CARGO_PKG_VERSION"),
    };
    let asset = prt_io::gltf::from_bake(&prep.scene_in, &prims, &info);
    let bytes = if prt_io::lowercase_extension(&a.output) == "gltf" {
        prt_io::gltf::to_gltf(&asset).map(String::into_bytes)
    } else {
        prt_io::gltf::to_glb(&asset)
    }
    .map_err(|m| CliError::output(&a.output, m))?;
    tx.stage(&a.output, &bytes)?;
    Ok(())
}

/// The USD contract's name of a transfer kind.
fn kind_name(k: TransferKind) -> &'static str {
    match k {
        TransferKind::Unshadowed => "unshadowed",
        TransferKind::Shadowed => "shadowed",
        TransferKind::Interreflected => "interreflected",
    }
}

/// A rebake: what an earlier bake authored in the USD asset (`prt_io::usd::prior_bake`), which
/// the output replaces or blocks, logged as the `replaced` event (an info line in text mode).
/// Empty for a first bake and for non-USD assets or outputs.
fn prior_bake(prep: &Prepared, usd_out: bool) -> Result<PriorBake, CliError> {
    if !usd_out || !prep.scene_in.is_usd {
        return Ok(PriorBake::default());
    }
    // Read with the scene, from the same stage (`job::prepare`: the output is USD).
    let prior = prep.scene_in.prior_bake.clone();
    if !prior.is_empty() {
        let by = prior
            .version
            .as_ref()
            .map(|v| format!(" (prtbake {v})"))
            .unwrap_or_default();
        // The text line names the prims with their counts; the names are in the JSON field.
        let ops = prior.opinions();
        let mut prims: Vec<String> = (ops.iter().take(8))
            .map(|(p, names)| format!("{p} ({})", names.len()))
            .collect();
        if ops.len() > 8 {
            prims.push(format!("{} more", ops.len() - 8));
        }
        log::event(
            "replaced",
            &format!(
                "rebake: {} earlier prtbake opinion(s){by} on {} prim(s) of {} are replaced or blocked: {}",
                prior.count(),
                ops.len(),
                prep.asset_path.display(),
                prims.join(", ")
            ),
            serde_json::json!({ "replaced": replaced_json(&prior) }),
        );
    }
    Ok(prior)
}

/// The `replaced` field of the log event and of `--report`: per prim, the earlier opinions
/// replaced or blocked, their count and names (`(prim)`: a prim of the material scope taken out).
fn replaced_json(prior: &PriorBake) -> serde_json::Value {
    let prims: Vec<_> = prior
        .opinions()
        .into_iter()
        .map(|(p, names)| serde_json::json!({ "prim": p, "count": names.len(), "names": names }))
        .collect();
    serde_json::json!({ "version": prior.version, "count": prior.count(), "prims": prims })
}

/// Stages every prim's texture files of a texture bake beside the USD output (before the layer
/// that references them) and records in `prims` how USD shading reads them.
fn stage_textures(
    tx: &mut Transaction,
    run: &Run<'_>,
    texels: &prt_io::asset_texels::AssetTexels,
    out_dir: &Path,
    prims: &mut [usd_write::PrimTransfer],
) -> Result<(), CliError> {
    let Run { a, prep, out } = *run;
    let surface = out
        .surface
        .as_ref()
        .ok_or_else(|| CliError::Internal("a texture bake without surface transfer".into()))?;
    let stem = a
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "prtbake".into());
    transfer_files::stage_shader_definition(tx, out_dir)?;
    for (k, p) in texels.prims.iter().enumerate() {
        let path = &prep.scene_in.meshes[p.prim].path;
        let internal = |m: String| CliError::Internal(format!("{path}: {m}"));
        let planes = texels.planes(k, surface, a.gutter).map_err(internal)?;
        let glossy = texels
            .glossy_planes(k, surface, a.gutter)
            .map_err(internal)?;
        let set = transfer_files::PrimTextures {
            stem: &stem,
            prim: path,
            uv: &texels.uv,
            width: texels.width,
            height: texels.height,
            planes,
            glossy,
            channels: surface.channels(),
            nc: surface.coefficients(),
        };
        let binding = transfer_files::stage_prim_textures(tx, out_dir, set)?;
        if let Some(prim) = prims.iter_mut().find(|q| &q.path == path) {
            // A self-contained stage carries the UV set the textures are baked in.
            if let Some(g) = prim.geometry.as_mut() {
                g.uv = match &prep.scene_in.meshes[p.prim].uv {
                    MeshUv::None => None,
                    MeshUv::Vertex(v) => {
                        Some((texels.uv.clone(), v.clone(), Interpolation::Vertex))
                    }
                    MeshUv::Corner(c) => {
                        Some((texels.uv.clone(), c.clone(), Interpolation::FaceVarying))
                    }
                };
            }
            prim.texture = Some(binding);
        }
    }
    Ok(())
}

/// `p` as the USD layer records it (customLayerData): exactly, or an error naming it and the
/// layer. USD strings are UTF-8; a lossy U+FFFD would record another file.
fn path_text(p: &Path, layer: &Path) -> Result<String, CliError> {
    p.to_str().map(str::to_string).ok_or_else(|| {
        CliError::output(
            layer,
            format!(
                "{}: not a UTF-8 path, which the layer cannot record",
                p.display()
            ),
        )
    })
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
