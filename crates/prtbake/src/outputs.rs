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
use prt_io::output::write_atomic;
use prt_io::usd::primvars::Interpolation;
use prt_io::usd::write as usd_write;
use prt_io::usd::MeshUv;
use serde::Serialize;
use std::path::Path;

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
                "total transfer error max {:.3e} exceeds --target-error {t:.3e}: noise max {:.3e} (more --max-samples), gather discretisation max {:.3e} (lower --gather-edge-ratio), solve bound {:.3e} per coefficient (lower --solver-tolerance)",
                e.total.max, e.noise.max, e.discretisation.max, e.solve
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
    if let Some(r) = &a.report {
        let rep = serde_json::json!({ "plan": &out.plan, "report": &out.report, "probe_pixels": prep.pixels, "band_truncation": prep.band_truncation });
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
        .unwrap_or(Path::new("."));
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
            "prtbake:maxTransferError".into(),
            usd_write::Meta::Double(r.errors.total.max),
        ),
        (
            "prtbake:rmsTransferError".into(),
            usd_write::Meta::Double(r.errors.total.rms),
        ),
        (
            "prtbake:rmsNoise".into(),
            usd_write::Meta::Double(r.errors.noise.rms),
        ),
        (
            "prtbake:rmsDiscretisationError".into(),
            usd_write::Meta::Double(r.errors.discretisation.rms),
        ),
        (
            "prtbake:maxDiscretisationError".into(),
            usd_write::Meta::Double(r.errors.discretisation.max),
        ),
        (
            "prtbake:solveErrorBound".into(),
            usd_write::Meta::Double(r.errors.solve),
        ),
        (
            "prtbake:bandTruncationError".into(),
            usd_write::Meta::Double(prep.band_truncation),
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
    let mut prims = asset::split(scene_in, spans, out, flatten);
    if let Some(tx) = &prep.texels {
        write_textures(a, prep, out, tx, out_dir, &mut prims)?;
    }
    let kind = match out.plan.kind {
        TransferKind::Unshadowed => "unshadowed",
        TransferKind::Shadowed => "shadowed",
        TransferKind::Interreflected => "interreflected",
    };
    let meta = usd_write::TransferMeta {
        bands: out.bands,
        kind: kind.into(),
    };
    // `.usd` may hold either form; it is written binary, like `.usdc`.
    if prt_io::lowercase_extension(&a.output) == "usda" {
        usd_write::write_usda(&a.output, &layer, &prims, &meta)?;
    } else {
        prt_io::usd::usdc::write_usdc(&a.output, &layer, &prims, &meta)?;
    }
    Ok(())
}

/// Writes every prim's texture files of a texture bake beside the USD output (before the layer
/// that references them) and records in `prims` how USD shading reads them.
fn write_textures(
    a: &BakeArgs,
    prep: &Prepared,
    out: &bake::BakeOutput,
    tx: &prt_io::asset_texels::AssetTexels,
    out_dir: &Path,
    prims: &mut [usd_write::PrimTransfer],
) -> Result<(), CliError> {
    let surface = out
        .surface
        .as_ref()
        .ok_or_else(|| CliError::Internal("a texture bake without surface transfer".into()))?;
    let stem = a
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "prtbake".into());
    let def = prt_io::texture::transfer_files::write_shader_definition(out_dir)?;
    log::wrote(&def, false);
    for (k, p) in tx.prims.iter().enumerate() {
        let path = &prep.scene_in.meshes[p.prim].path;
        let planes = tx
            .planes(k, surface, a.gutter)
            .map_err(|m| CliError::Internal(format!("{path}: {m}")))?;
        let glossy = tx
            .glossy_planes(k, surface, a.gutter)
            .map_err(|m| CliError::Internal(format!("{path}: {m}")))?;
        let binding = prt_io::texture::transfer_files::write_prim_textures(
            out_dir,
            &stem,
            path,
            &tx.uv,
            tx.width,
            tx.height,
            planes,
            glossy,
            surface.channels,
            surface.coefficients,
        )?;
        for f in std::iter::once(&binding.full)
            .chain(&binding.glossy)
            .chain(binding.files.iter().map(|f| &f.asset))
        {
            log::wrote(&out_dir.join(f.trim_start_matches("./")), false);
        }
        if let Some(prim) = prims.iter_mut().find(|q| &q.path == path) {
            // A self-contained stage carries the UV set the textures are baked in.
            if let Some(g) = prim.geometry.as_mut() {
                g.uv = match &prep.scene_in.meshes[p.prim].uv {
                    MeshUv::None => None,
                    MeshUv::Vertex(v) => Some((tx.uv.clone(), v.clone(), Interpolation::Vertex)),
                    MeshUv::Corner(c) => {
                        Some((tx.uv.clone(), c.clone(), Interpolation::FaceVarying))
                    }
                };
            }
            prim.texture = Some(binding);
        }
    }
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
