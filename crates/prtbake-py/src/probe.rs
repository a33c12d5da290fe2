//! `prtbake.Probe`: a light probe read as the CLI reads one (`prtbake::probe`, every layout and
//! convention of the probe flags, parsed by clap as the CLI's), or given as a numpy image, and
//! its SH projection in the CLI's basis and frame.

use crate::errors;
use clap::Parser;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use prt_core::bake;
use prt_core::sh::expansion;
use prt_io::probe::{sanitize, Image, PixelReport};
use prtbake::args::ProbeArgs;
use prtbake::error::CliError;
use prtbake::job::AUTO_PROBE_BANDS;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(name = "prtbake probe", no_binary_name = true)]
struct ProbeCli {
    #[command(flatten)]
    p: ProbeArgs,
}

/// A read and sanitised probe image with its flags.
#[pyclass(module = "prtbake._prtbake", frozen)]
pub struct ProbeImage {
    img: Image,
    args: ProbeArgs,
    /// The file, or `<array>` for an image given as an array (named in messages).
    path: PathBuf,
    pixels: PixelReport,
}

fn parse(py: Python<'_>, argv: &[String]) -> PyResult<ProbeArgs> {
    ProbeCli::try_parse_from(argv)
        .map(|c| c.p)
        .map_err(|e| errors::clap(py, e))
}

/// Reads the probe at `path` (`argv`: `--layout`, `--convention`, `--bad-pixels` as the CLI
/// takes them).
#[pyfunction]
pub fn probe_load(py: Python<'_>, path: PathBuf, argv: Vec<String>) -> PyResult<ProbeImage> {
    let args = parse(py, &argv)?;
    let read = py.detach(|| -> Result<_, CliError> {
        let mut img = prtbake::probe::read_layout(&path, args.layout)?;
        let pixels = sanitize(&path, &mut img, args.bad_pixels())?;
        Ok((img, pixels))
    });
    let (img, pixels) = read.map_err(|e| errors::cli(py, e))?;
    Ok(ProbeImage {
        img,
        args,
        path,
        pixels,
    })
}

/// A probe from a `(height, width, 3)` float32 image in the layout `argv` names.
#[pyfunction]
pub fn probe_from_image(
    py: Python<'_>,
    image: PyReadonlyArray3<'_, f32>,
    argv: Vec<String>,
) -> PyResult<ProbeImage> {
    let args = parse(py, &argv)?;
    let s = image.shape();
    if s[2] != 3 || s[0] == 0 || s[1] == 0 {
        return Err(errors::shape("image", "(height, width, 3)", s));
    }
    let flat: Vec<f32> = image.as_array().iter().copied().collect();
    let mut img = Image {
        width: s[1],
        height: s[0],
        pixels: bytemuck::cast_slice(&flat).to_vec(),
    };
    let path = PathBuf::from("<array>");
    let pixels = sanitize(&path, &mut img, args.bad_pixels()).map_err(|e| errors::io(py, e))?;
    Ok(ProbeImage {
        img,
        args,
        path,
        pixels,
    })
}

impl ProbeImage {
    fn project(&self, bands: usize) -> Result<Vec<[f64; 3]>, CliError> {
        let a = &self.args;
        prtbake::probe::project_layout(&self.path, bands, &self.img, a.layout, a.convention())
            .map(|r| r.0)
    }

    fn path(&self) -> &Path {
        &self.path
    }

    /// This probe for `prtbake::job::prepare_with`, its SH turned by `rotation` if given.
    pub fn given(&self, rotation: Option<[[f64; 3]; 3]>) -> prtbake::job::GivenProbe<'_> {
        prtbake::job::GivenProbe {
            img: &self.img,
            pixels: self.pixels,
            rotation,
        }
    }
}

#[pymethods]
impl ProbeImage {
    /// The SH projection at `bands` bands, `(n², 3)` float64 (the CLI's `project`).
    fn sh<'py>(&self, py: Python<'py>, bands: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if bands == 0 || bands > 64 {
            return Err(PyValueError::new_err(format!(
                "bands: {bands} is not in 1..=64"
            )));
        }
        let c = py
            .detach(|| self.project(bands))
            .map_err(|e| errors::cli(py, e))?;
        let v: Vec<f64> = c.iter().flatten().copied().collect();
        Ok(Array2::from_shape_vec((c.len(), 3), v)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .into_pyarray(py))
    }

    /// The relative L2 irradiance error of truncating the probe to `bands` bands, from a
    /// 17-band projection (the bake's `band_truncation` figure).
    fn band_truncation(&self, py: Python<'_>, bands: usize) -> PyResult<f64> {
        let wide = py
            .detach(|| self.project(AUTO_PROBE_BANDS))
            .map_err(|e| errors::cli(py, e))?;
        let ch: Vec<Vec<f64>> = (0..3)
            .map(|k| expansion::rgb_channel(&wide, k))
            .collect::<Result<_, _>>()
            .map_err(errors::sh)?;
        let refs: Vec<&[f64]> = ch.iter().map(|c| c.as_slice()).collect();
        bake::truncation_error(&refs, bands).map_err(errors::sh)
    }

    /// The sanitised image, `(height, width, 3)` float32.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let flat: Vec<f32> = self.img.pixels.iter().flatten().copied().collect();
        Ok(
            Array3::from_shape_vec((self.img.height, self.img.width, 3), flat)
                .map_err(|e| PyValueError::new_err(e.to_string()))?
                .into_pyarray(py),
        )
    }

    /// Texel channels the bad-pixel policy changed: `(non_finite, negative)`.
    fn pixel_report(&self) -> (usize, usize) {
        (self.pixels.non_finite, self.pixels.negative)
    }

    /// The file read (`<array>` for an image given as an array).
    #[getter]
    fn file(&self) -> String {
        self.path().display().to_string()
    }
}
