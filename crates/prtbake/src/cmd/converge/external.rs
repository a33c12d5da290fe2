//! `prtbake converge --reference-radiance KIND=FILE`: the bake's total error against an
//! independent renderer (e.g. a path tracer), per transfer kind, sample count and strategy,
//! next to the total error the bake reports.
//!
//! `FILE` is JSON: `{"vertices": [v, ...], "radiance": [[r, g, b], ...], "noise": x}` with the exit
//! radiance of the reference at mesh vertices `v` (of the merged scene, in prim order) under the
//! probe, and optionally `noise`, the reference's own relative RMS noise (drawn as the floor).
//! Errors are those of the path-tracer tests (tests/python/pathtrace): per vertex, the mean over RGB of
//! `|bake - reference|`, relative to the mean reference radiance; the reported error is the mean
//! over RGB of the bake's `exit_radiance_error` (its 1-sigma total: noise and gather
//! discretisation) on the same scale. Lines: RMS over the vertices.

use super::{plot, strategy_of, with_ext, write_all, ConvergeArgs};
use crate::error::CliError;
use crate::job::read_bake_mesh;
use crate::log;
use crate::probe::read_latlong_sh;
use prt_core::bake::{
    Bake, BakeMesh, BakeOutput, BakeSettings, SampleCount, Strategy, TransferKind,
};
use prt_core::tracer::ObvhsTracer;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A reference file.
#[derive(Deserialize)]
struct ReferenceFile {
    vertices: Vec<u32>,
    radiance: Vec<[f64; 3]>,
    #[serde(default)]
    noise: Option<f64>,
}

/// One run against the reference.
#[derive(Debug, Clone, Serialize)]
pub struct ExternalRun {
    pub kind: TransferKind,
    pub strategy: &'static str,
    pub samples: usize,
    pub seconds: f64,
    pub rays: u64,
    pub hidden_points: usize,
    /// Measured relative error, RMS and max over the reference's vertices.
    pub measured_rms: f64,
    pub measured_max: f64,
    /// The bake's reported relative error, RMS and max over the same vertices.
    pub reported_rms: f64,
    pub reported_max: f64,
    /// Share of the reference's vertices where twice the reported error covers the measured one
    /// (a Gaussian 1-sigma estimate covers 95%; the measured error includes the reference's own
    /// noise).
    pub coverage_2sigma: f64,
}

/// Parses `KIND=FILE`.
fn parse(s: &str) -> Result<(TransferKind, PathBuf), CliError> {
    let bad = || {
        CliError::Usage(format!(
            "--reference-radiance {s}: expected KIND=FILE with KIND shadowed or interreflected"
        ))
    };
    let (k, f) = s.split_once('=').ok_or_else(bad)?;
    let kind = match k {
        "shadowed" => TransferKind::Shadowed,
        "interreflected" => TransferKind::Interreflected,
        _ => return Err(bad()),
    };
    Ok((kind, PathBuf::from(f)))
}

/// The sweep against every `--reference-radiance`.
pub fn run(a: &ConvergeArgs) -> Result<(), CliError> {
    let Some(probe) = &a.probe else {
        return Err(CliError::Usage(
            "--reference-radiance needs --probe (the light the reference was rendered under)"
                .into(),
        ));
    };
    let refs = a
        .reference_radiance
        .iter()
        .map(|s| parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let strategies = a
        .strategies
        .iter()
        .map(|s| strategy_of(s))
        .collect::<Result<Vec<_>, _>>()?;
    let paths = ["csv", "json", "png"].map(|e| with_ext(&a.output, e));
    prt_io::output::check_target(&paths[0])?;
    let light = read_latlong_sh(
        probe,
        a.probe_args.convention,
        a.probe_args.bad_pixels,
        a.bands,
    )?;
    let mesh = read_bake_mesh(&a.asset, a.albedo.0)?;
    let tracer = ObvhsTracer::build(mesh.triangles()).map_err(|e| CliError::data(&a.asset, e))?;
    let sweep = Sweep {
        a,
        mesh: &mesh,
        tracer: &tracer,
        light: &light,
        point_of: first_points(&mesh),
    };
    let mut runs = Vec::new();
    let mut floor = None;
    for (kind, file) in &refs {
        let r = read_reference(file, &mesh, a)?;
        floor = floor.or(r.noise);
        for &(strategy, name) in &strategies {
            for &n in &a.samples_list {
                runs.push(sweep.bake(*kind, &r, (strategy, name), n)?);
            }
        }
    }
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "tool": "prtbake",
        "version": env!("CARGO_PKG_VERSION"),
        "format": "prtbake-converge-external-json-1",
        "asset": a.asset.display().to_string(),
        "probe": probe.display().to_string(),
        "bands": a.bands,
        "references": a.reference_radiance,
        "reference_noise": floor,
        "runs": runs,
    }))
    .map_err(|e| CliError::Internal(e.to_string()))?;
    let title = format!(
        "prtbake converge vs an independent renderer: {} triangles, {} bands",
        mesh.indices().len(),
        a.bands
    );
    let png = plot::plot(
        &title,
        "exit radiance error / mean, RMS over vertices",
        &plot_lines(&runs),
        floor.map(|f| (f, "reference's own noise")),
    )
    .map_err(CliError::Internal)?;
    write_all(&paths, runs_csv(&runs).as_bytes(), json.as_bytes(), &png)
}

/// The first bake point of each vertex (one per vertex unless the asset splits it): the points
/// depend on the mesh alone, so every run shares them.
fn first_points(mesh: &BakeMesh) -> Vec<u32> {
    let mut point_of = vec![u32::MAX; mesh.positions().len()];
    for (p, &v) in mesh.bake_points().vertex.iter().enumerate().rev() {
        point_of[v as usize] = p as u32;
    }
    point_of
}

/// Reads a reference file and checks it against the mesh: as many radiance values as vertices
/// (at least one), vertices of the mesh, finite radiance.
fn read_reference(
    file: &Path,
    mesh: &BakeMesh,
    a: &ConvergeArgs,
) -> Result<ReferenceFile, CliError> {
    let text = std::fs::read(file).map_err(|e| prt_io::IoError::input(file, e))?;
    let r: ReferenceFile = serde_json::from_slice(&text)
        .map_err(|e| CliError::data(file, format!("not a reference radiance file: {e}")))?;
    if r.vertices.len() != r.radiance.len() || r.vertices.is_empty() {
        return Err(CliError::data(
            file,
            format!(
                "{} vertices but {} radiance values (need as many, at least one)",
                r.vertices.len(),
                r.radiance.len()
            ),
        ));
    }
    if let Some(v) = r
        .vertices
        .iter()
        .find(|&&v| v as usize >= mesh.positions().len())
    {
        return Err(CliError::data(
            file,
            format!(
                "vertex {v} is not in {} ({} vertices)",
                a.asset.display(),
                mesh.positions().len()
            ),
        ));
    }
    if r.radiance.iter().flatten().any(|x| !x.is_finite()) {
        return Err(CliError::data(file, "a radiance value is not finite"));
    }
    Ok(r)
}

/// What every run of the sweep shares: the arguments, the mesh and its tracer, the probe's SH
/// light and each vertex's bake point.
struct Sweep<'a> {
    a: &'a ConvergeArgs,
    mesh: &'a BakeMesh,
    tracer: &'a ObvhsTracer,
    light: &'a [[f64; 3]],
    point_of: Vec<u32>,
}

impl Sweep<'_> {
    /// One bake of `kind` with `n` samples and the named strategy, measured against `r`.
    fn bake(
        &self,
        kind: TransferKind,
        r: &ReferenceFile,
        (strategy, name): (Strategy, &'static str),
        n: usize,
    ) -> Result<ExternalRun, CliError> {
        let s = BakeSettings {
            bands: self.a.bands,
            kind,
            samples: SampleCount::Fixed(n),
            strategy,
            seed: self.a.seed,
            ..BakeSettings::default()
        };
        let t = Instant::now();
        let job = Bake::new(self.mesh, s).map_err(|e| CliError::Usage(e.to_string()))?;
        let out = job
            .run(self.tracer)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        let seconds = t.elapsed().as_secs_f64();
        let (m, rep) = self.errors(&out, r);
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        let run = ExternalRun {
            kind,
            strategy: name,
            samples: n,
            seconds,
            rays: out.report.rays,
            hidden_points: out.report.refinement.hidden_points,
            measured_rms: rms(&m),
            measured_max: max(&m),
            reported_rms: rms(&rep),
            reported_max: max(&rep),
            coverage_2sigma: coverage(&m, &rep, 2.0),
        };
        log::info(&format!(
            "{kind:?} {name} {n} samples: {seconds:.3} s, error RMS {:.3e} (reported {:.3e}), max {:.3e}, covered at 2 sigma {:.1}%",
            run.measured_rms, run.reported_rms, run.measured_max, 100.0 * run.coverage_2sigma
        ));
        Ok(run)
    }

    /// Per reference vertex, the measured and the reported error (module docs), relative to
    /// the mean reference radiance.
    fn errors(&self, out: &BakeOutput, r: &ReferenceFile) -> (Vec<f64>, Vec<f64>) {
        let mean_ref = r.radiance.iter().flatten().sum::<f64>() / (3 * r.radiance.len()) as f64;
        let (mut m, mut rep) = (Vec::new(), Vec::new());
        for (&v, rad) in r.vertices.iter().zip(&r.radiance) {
            let p = self.point_of[v as usize] as usize;
            let got = out.exit_radiance_rgb(p, self.light);
            let e = out.exit_radiance_error(p, self.light);
            m.push((0..3).map(|k| (got[k] - rad[k]).abs()).sum::<f64>() / 3.0 / mean_ref);
            rep.push(e.iter().sum::<f64>() / 3.0 / mean_ref);
        }
        (m, rep)
    }
}

/// Share of the points where `k` times the reported error covers the measured one (1 with no
/// points).
fn coverage(measured: &[f64], reported: &[f64], k: f64) -> f64 {
    if measured.is_empty() {
        return 1.0;
    }
    let covered = measured
        .iter()
        .zip(reported)
        .filter(|(m, r)| **m <= k * **r);
    covered.count() as f64 / measured.len() as f64
}

/// The runs as CSV, one line each.
fn runs_csv(runs: &[ExternalRun]) -> String {
    let mut csv = String::from(
        "kind,strategy,samples,seconds,rays,hidden_points,measured_rms,measured_max,reported_rms,reported_max,coverage_2sigma\n",
    );
    for r in runs {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            format!("{:?}", r.kind).to_lowercase(),
            r.strategy,
            r.samples,
            r.seconds,
            r.rays,
            r.hidden_points,
            r.measured_rms,
            r.measured_max,
            r.reported_rms,
            r.reported_max,
            r.coverage_2sigma
        ));
    }
    csv
}

/// One plot line per (kind, strategy), in the order the runs came, error against time.
fn plot_lines(runs: &[ExternalRun]) -> Vec<plot::Line> {
    let mut keys: Vec<(TransferKind, &str)> = runs.iter().map(|r| (r.kind, r.strategy)).collect();
    keys.dedup();
    keys.iter()
        .map(|&(kind, strategy)| {
            let rs: Vec<&ExternalRun> = runs
                .iter()
                .filter(|r| r.kind == kind && r.strategy == strategy)
                .collect();
            plot::Line {
                name: format!("{} {strategy}", format!("{kind:?}").to_lowercase()),
                measured: rs.iter().map(|r| (r.seconds, r.measured_rms)).collect(),
                reported: rs.iter().map(|r| (r.seconds, r.reported_rms)).collect(),
                reported_label: "reported".into(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_counts_the_points_within_k_reported_errors() {
        // 1 <= 2·1, 2 > 2·0.5, 3 <= 2·1.5 (the bound itself counts), 0 <= 2·0.
        assert_eq!(
            coverage(&[1.0, 2.0, 3.0, 0.0], &[1.0, 0.5, 1.5, 0.0], 2.0),
            0.75
        );
        assert_eq!(coverage(&[], &[], 2.0), 1.0);
    }
}
