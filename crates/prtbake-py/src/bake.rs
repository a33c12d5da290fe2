//! `prtbake.bake`: the CLI's bake (`prtbake::job::prepare`, `prtbake::session`) from Python
//! settings, parsed as the CLI parses its flags, and its result as numpy arrays; `write` runs the
//! CLI's output code, so the files are the bytes `prtbake bake` writes.

use crate::errors;
use crate::probe::ProbeImage;
use crate::run::{self, Callbacks, Outcome};
use clap::Parser;
use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use prt_core::bake::BakeOutput;
use prt_core::transfer::Transfer;
use prtbake::args::BakeArgs;
use prtbake::error::CliError;
use prtbake::job::{self, Prepared};
use prtbake::session;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The output path a bake is planned for before `write` names one (its extension decides the
/// memory estimate of writing: text, the larger).
const PLANNED_OUTPUT: &str = "prtbake-python.usda";

#[derive(Parser)]
#[command(name = "prtbake bake", no_binary_name = true)]
struct BakeCli {
    #[command(flatten)]
    a: BakeArgs,
}

/// Parses `argv` (the asset, then the flags of `prtbake bake` without `-o`) with `output`.
fn parse(
    py: Python<'_>,
    argv: &[String],
    output: &str,
    report: Option<&str>,
) -> PyResult<BakeArgs> {
    let mut full: Vec<String> = argv.to_vec();
    full.extend(["-o".into(), output.into()]);
    if let Some(r) = report {
        full.extend(["--report".into(), r.into()]);
    }
    BakeCli::try_parse_from(full)
        .map(|c| c.a)
        .map_err(|e| errors::clap(py, e))
}

/// A finished bake: what was read and decided, and the result.
#[pyclass(module = "prtbake._prtbake", frozen)]
pub struct BakeResult {
    argv: Vec<String>,
    flatten: bool,
    prep: Prepared,
    out: BakeOutput,
}

/// Bakes `argv` (the asset and the flags of `prtbake bake`); with `probe`, that probe (already
/// read, its SH turned by `rotation` if given) instead of reading `--probe` again.
#[pyfunction]
#[pyo3(signature = (argv, progress=None, log=None, threads=None, probe=None, rotation=None))]
pub fn bake(
    py: Python<'_>,
    argv: Vec<String>,
    progress: Option<Bound<'_, PyAny>>,
    log: Option<Bound<'_, PyAny>>,
    threads: Option<usize>,
    probe: Option<PyRef<'_, ProbeImage>>,
    rotation: Option<PyReadonlyArray2<'_, f64>>,
) -> PyResult<BakeResult> {
    let rotation = match rotation {
        Some(m) => Some(crate::sh::matrix3("rotation", &m)?),
        None => None,
    };
    let given = probe.as_ref().map(|p| p.given(rotation));
    let a = parse(py, &argv, PLANNED_OUTPUT, None)?;
    if a.shard.is_some() {
        let m = "shard: a bake from Python is whole; farm shards are the CLI's (`prtbake bake --shard`)";
        return Err(errors::cli(py, CliError::Usage(m.into())));
    }
    let cb = Callbacks {
        progress: progress.as_ref(),
        log: log.as_ref(),
        threads,
    };
    let (prep, out) = run::run(py, &cb, errors::cli, |ctl| {
        let mut prep = match job::prepare_with(&a, None, given.as_ref()) {
            Ok(p) => p,
            Err(e) => return Outcome::Failed(e),
        };
        if ctl.checkpoint().is_err() {
            return Outcome::Cancelled;
        }
        let tick = |p: prt_core::bake::Progress| ctl.tick(p.phase, p.done, p.total);
        match session::run(&a, &mut prep, &tick) {
            Ok(out) => Outcome::Done((prep, out)),
            Err(e) => Outcome::Failed(e),
        }
    })?;
    Ok(BakeResult {
        argv,
        flatten: a.flatten || !prep.scene_in.is_usd,
        prep,
        out,
    })
}

/// `[point][channel][value]` transfer as `(points, channels, n²)` or, for matrices,
/// `(points, channels, n², n²)` (a copy: the result keeps its own for `write`).
fn transfer_array<'py, T: numpy::Element + prt_core::transfer::Value>(
    py: Python<'py>,
    t: &Transfer<T>,
) -> PyResult<Bound<'py, PyAny>> {
    to_array(py, t.layout(), t.points(), t.to_vec())
}

fn to_array<'py, T: numpy::Element>(
    py: Python<'py>,
    l: prt_core::transfer::Layout,
    points: usize,
    values: Vec<T>,
) -> PyResult<Bound<'py, PyAny>> {
    let nc = l.coefficients();
    let shape_err =
        |e: numpy::ndarray::ShapeError| pyo3::exceptions::PyValueError::new_err(e.to_string());
    Ok(match l.shape {
        prt_core::transfer::Shape::Vectors => {
            Array3::from_shape_vec((points, l.channels, nc), values)
                .map_err(shape_err)?
                .into_pyarray(py)
                .into_any()
        }
        prt_core::transfer::Shape::Matrices => {
            Array4::from_shape_vec((points, l.channels, nc, nc), values)
                .map_err(shape_err)?
                .into_pyarray(py)
                .into_any()
        }
    })
}

/// Texel planes `(planes, height, width)` with their channel names.
fn planes<'py>(
    py: Python<'py>,
    p: prt_io::asset_texels::TexelPlanes,
    w: usize,
    h: usize,
) -> PyResult<(Vec<String>, Bound<'py, PyAny>)> {
    let k = p.values.len();
    let flat: Vec<f32> = p.values.into_iter().flatten().collect();
    let arr = Array3::from_shape_vec((k, h, w), flat)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    Ok((p.names, arr.into_pyarray(py).into_any()))
}

#[pymethods]
impl BakeResult {
    /// Writes the outputs `prtbake bake -o path [--report report]` writes (same bytes for the
    /// same settings and seed), atomically.
    #[pyo3(signature = (path, report=None, log=None))]
    fn write(
        &self,
        py: Python<'_>,
        path: PathBuf,
        report: Option<PathBuf>,
        log: Option<Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let text = |p: &PathBuf| p.to_string_lossy().into_owned();
        let a = parse(
            py,
            &self.argv,
            &text(&path),
            report.as_ref().map(text).as_deref(),
        )?;
        run::install();
        let r = py.detach(|| session::write(&a, &self.prep, &self.out));
        run::drain(py, log.as_ref())?;
        r.map_err(|e| errors::cli(py, e))
    }

    #[getter]
    fn bands(&self) -> usize {
        self.out.bands
    }

    #[getter]
    fn channels(&self) -> usize {
        self.out.channels
    }

    #[getter]
    fn band_truncation(&self) -> f64 {
        self.prep.band_truncation
    }

    fn plan_json(&self) -> String {
        serde_json::to_string(&self.out.plan).unwrap_or_default()
    }

    fn report_json(&self) -> String {
        serde_json::to_string(&self.out.report).unwrap_or_default()
    }

    fn probe_pixels_json(&self) -> String {
        serde_json::to_string(&self.prep.pixels).unwrap_or_default()
    }

    /// The probe's SH at the bake's bands, `(n², 3)` float64.
    fn probe_sh<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = self.prep.probe_sh.iter().flatten().copied().collect();
        Ok(Array2::from_shape_vec((self.prep.probe_sh.len(), 3), v)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?
            .into_pyarray(py))
    }

    /// Per bake point, float64: `vertex`, `transfer`, `noise`, `bias`, `transfer_error`,
    /// `exit_radiance`, `exit_radiance_error`, `glossy`, and `corner_points` per triangle.
    fn point_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (o, sh) = (&self.out, &self.prep.probe_sh);
        let n = o.points.len();
        let d = PyDict::new(py);
        d.set_item("vertex", o.points.vertex.clone().into_pyarray(py))?;
        let corners: Vec<u32> = o.points.corner_points.iter().flatten().copied().collect();
        let corners = Array2::from_shape_vec((o.points.corner_points.len(), 3), corners)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        d.set_item("corner_points", corners.into_pyarray(py))?;
        d.set_item("transfer", transfer_array(py, &o.transfer)?)?;
        d.set_item("noise", transfer_array(py, &o.noise)?)?;
        d.set_item("bias", transfer_array(py, &o.bias)?)?;
        let glossy = o
            .glossy
            .as_ref()
            .map(|g| transfer_array(py, g))
            .transpose()?;
        d.set_item("glossy", glossy)?;
        let err: Vec<f64> = (0..n).map(|p| o.transfer_error(p)).collect();
        d.set_item("transfer_error", Array1::from_vec(err).into_pyarray(py))?;
        let rgb = |f: &dyn Fn(usize) -> [f64; 3]| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let v: Vec<f64> = (0..n).flat_map(f).collect();
            Ok(Array2::from_shape_vec((n, 3), v)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?
                .into_pyarray(py))
        };
        d.set_item("exit_radiance", rgb(&|p| o.exit_radiance_rgb(p, sh))?)?;
        d.set_item(
            "exit_radiance_error",
            rgb(&|p| o.exit_radiance_error(p, sh))?,
        )?;
        Ok(d)
    }

    /// Per prim, what the USD output writes (`prt_io::asset::split`, float32, in the USD
    /// element order): `path`, `interpolation`, `transfer` `(elements, channels, n²)`,
    /// `transfer_matrix` `(elements, channels, n², n²)` or None, `transfer_error` `(elements,)`
    /// or None, and for a texture bake `texels` (plane names and `(planes, height, width)`).
    fn prim_arrays<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let prims = prt_io::asset::split(
            &self.prep.scene_in,
            &self.prep.spans,
            &self.out,
            self.flatten,
        );
        let mut list = Vec::with_capacity(prims.len());
        for p in prims {
            let d = PyDict::new(py);
            d.set_item("path", &p.path)?;
            d.set_item("interpolation", p.primvars.interpolation.token())?;
            let t = p.primvars.transfer;
            d.set_item(
                "transfer",
                to_array(py, t.layout(), t.points(), t.into_values())?,
            )?;
            let m = match p.primvars.matrix {
                Some(m) => Some(to_array(py, m.layout(), m.points(), m.into_values())?),
                None => None,
            };
            d.set_item("transfer_matrix", m)?;
            d.set_item(
                "transfer_error",
                p.primvars.error.map(|e| e.into_pyarray(py)),
            )?;
            d.set_item("texels", self.texels_of(py, &p.path)?)?;
            list.push(d);
        }
        Ok(list)
    }
}

impl BakeResult {
    /// The texel planes of prim `path` in a texture bake (None otherwise).
    fn texels_of<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Option<Bound<'py, PyDict>>> {
        let (Some(tx), Some(surface)) = (&self.prep.texels, &self.out.surface) else {
            return Ok(None);
        };
        let Some(k) = tx
            .prims
            .iter()
            .position(|p| self.prep.scene_in.meshes[p.prim].path == path)
        else {
            return Ok(None);
        };
        let gutter = parse(py, &self.argv, PLANNED_OUTPUT, None)?.gutter;
        let internal = |m: String| errors::cli(py, CliError::Internal(format!("{path}: {m}")));
        let (w, h) = (tx.width as usize, tx.height as usize);
        let d = PyDict::new(py);
        let (names, arr) = planes(py, tx.planes(k, surface, gutter).map_err(internal)?, w, h)?;
        d.set_item("names", names)?;
        d.set_item("planes", arr)?;
        if let Some(g) = tx.glossy_planes(k, surface, gutter).map_err(internal)? {
            let (names, arr) = planes(py, g, w, h)?;
            d.set_item("glossy_names", names)?;
            d.set_item("glossy_planes", arr)?;
        }
        Ok(Some(d))
    }
}
