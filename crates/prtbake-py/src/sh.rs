//! `prtbake.sh`: the SH routines of `prt_core::sh` on numpy arrays. Directions are `(N, 3)`
//! (normalised by the routines), coefficients `(n²,)` (scalar) or `(n², 3)` (RGB), index
//! `l(l+1)+m`, real orthonormal with the Condon-Shortley phase, z the polar axis. The Python
//! wrappers (`prtbake/sh.py`) check dtypes and shapes and name the argument; these functions
//! take C-contiguous float64 arrays (float32 too for `eval`).

use crate::errors;
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArrayDyn, PyReadonlyArray2, PyReadonlyArrayDyn, PyReadwriteArray2,
    PyUntypedArrayMethods,
};
use prt_core::sh::{self, expansion, window::Window, zonal, Evaluator, ShRotation};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Coefficients of one expansion, scalar or RGB.
enum Coeffs {
    Scalar(Vec<f64>),
    Rgb(Vec<[f64; 3]>),
}

impl Coeffs {
    /// From a `(n²,)` or `(n², 3)` float64 array named `arg`.
    fn read(arg: &str, a: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<Coeffs> {
        let v = a.as_array();
        let data: Vec<f64> = v.iter().copied().collect();
        match v.shape() {
            [_] => Ok(Coeffs::Scalar(data)),
            [_, 3] => Ok(Coeffs::Rgb(bytemuck::cast_slice(&data).to_vec())),
            s => Err(errors::shape(arg, "(n²,) or (n², 3)", s)),
        }
    }

    fn into_py(self, py: Python<'_>) -> PyResult<Bound<'_, PyArrayDyn<f64>>> {
        Ok(match self {
            Coeffs::Scalar(v) => Array1::from_vec(v).into_dyn().into_pyarray(py),
            Coeffs::Rgb(v) => {
                let n = v.len();
                Array2::from_shape_vec((n, 3), bytemuck::cast_slice(&v).to_vec())
                    .map_err(|e| PyValueError::new_err(e.to_string()))?
                    .into_dyn()
                    .into_pyarray(py)
            }
        })
    }
}

/// `(N, 3)` directions as `[T; 3]` rows, without a copy (the wrapper made them C-contiguous).
fn rows<'a, T: numpy::Element + bytemuck::Pod>(
    arg: &str,
    a: &'a PyReadonlyArray2<'_, T>,
) -> PyResult<&'a [[T; 3]]> {
    let s = a.shape();
    if s[1] != 3 {
        return Err(errors::shape(arg, "(N, 3)", s));
    }
    let flat = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{arg}: not C-contiguous")))?;
    Ok(bytemuck::cast_slice(flat))
}

/// The basis at every direction, `(N, n²)` in the dtype of `dirs`, evaluated with the GIL
/// released (parallel over directions, bit-identical to one at a time), into `out` when given
/// (C-contiguous, same dtype and shape: no allocation) or a new array.
fn eval_typed<'py, T>(
    py: Python<'py>,
    dirs: PyReadonlyArray2<'py, T>,
    bands: usize,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>>
where
    T: numpy::Element + bytemuck::Pod + prt_core::sh::Real + Send + Sync,
{
    let ev = Evaluator::<T>::new(bands).map_err(errors::sh)?;
    let d = rows("dirs", &dirs)?;
    let nc = ev.len();
    if let Some(o) = out {
        let mut w = o
            .extract::<PyReadwriteArray2<'py, T>>()
            .map_err(|_| errors::dtype("out", "a writeable array of the dtype of dirs", o))?;
        if w.shape() != [d.len(), nc] {
            return Err(errors::shape("out", "(N, bands²)", w.shape()));
        }
        let buf = w
            .as_slice_mut()
            .map_err(|_| PyValueError::new_err("out: not C-contiguous"))?;
        py.detach(|| ev.eval_batch(d, buf)).map_err(errors::sh)?;
        return Ok(o.clone());
    }
    let mut buf = vec![T::zeroed(); d.len() * nc];
    py.detach(|| ev.eval_batch(d, &mut buf))
        .map_err(errors::sh)?;
    let arr = Array2::from_shape_vec((d.len(), nc), buf)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py).into_any())
}

#[pyfunction]
#[pyo3(signature = (dirs, bands, out=None))]
pub fn sh_eval<'py>(
    py: Python<'py>,
    dirs: &Bound<'py, PyAny>,
    bands: usize,
    out: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(d) = dirs.extract::<PyReadonlyArray2<'py, f64>>() {
        return eval_typed(py, d, bands, out.as_ref());
    }
    if let Ok(d) = dirs.extract::<PyReadonlyArray2<'py, f32>>() {
        return eval_typed(py, d, bands, out.as_ref());
    }
    Err(errors::dtype(
        "dirs",
        "a float32 or float64 array of shape (N, 3)",
        dirs,
    ))
}

#[pyfunction]
pub fn sh_project<'py>(
    py: Python<'py>,
    dirs: PyReadonlyArray2<'py, f64>,
    weights: PyReadonlyArrayDyn<'py, f64>,
    values: PyReadonlyArrayDyn<'py, f64>,
    bands: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let d = rows("dirs", &dirs)?;
    let w = weights.as_slice()?;
    let v = values.as_slice()?;
    let c = match values.shape() {
        [_] => Coeffs::Scalar(sh::project::project_samples(bands, d, w, v).map_err(errors::sh)?),
        [_, 3] => Coeffs::Rgb(
            sh::project::project_samples_rgb(bands, d, w, bytemuck::cast_slice(v))
                .map_err(errors::sh)?,
        ),
        s => return Err(errors::shape("values", "(N,) or (N, 3)", s)),
    };
    c.into_py(py)
}

#[pyfunction]
pub fn sh_reconstruct<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
    dirs: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let d = rows("dirs", &dirs)?;
    let out = match Coeffs::read("coeffs", &coeffs)? {
        Coeffs::Scalar(c) => {
            let mut o = vec![0.0; d.len()];
            py.detach(|| expansion::reconstruct_batch(&c, d, &mut o))
                .map_err(errors::sh)?;
            Coeffs::Scalar(o)
        }
        Coeffs::Rgb(c) => {
            let mut o = vec![[0.0; 3]; d.len()];
            py.detach(|| expansion::reconstruct_rgb_batch(&c, d, &mut o))
                .map_err(errors::sh)?;
            Coeffs::Rgb(o)
        }
    };
    out.into_py(py)
}

#[pyfunction]
pub fn sh_rotate<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
    matrix: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mat = matrix3("matrix", &matrix)?;
    let mut c = Coeffs::read("coeffs", &coeffs)?;
    let bands = match &c {
        Coeffs::Scalar(v) => sh::bands_of_len(v.len()),
        Coeffs::Rgb(v) => sh::bands_of_len(v.len()),
    }
    .ok_or_else(|| PyValueError::new_err("coeffs: the length is not a square n²"))?;
    let rot = ShRotation::new(bands, &mat).map_err(errors::sh)?;
    match &mut c {
        Coeffs::Scalar(v) => rot.apply_in_place(v),
        Coeffs::Rgb(v) => rot.apply_rgb_in_place(v),
    }
    .map_err(errors::sh)?;
    c.into_py(py)
}

/// A `(3, 3)` float64 array as a matrix (`name` in the error).
pub fn matrix3(name: &str, matrix: &PyReadonlyArray2<'_, f64>) -> PyResult<[[f64; 3]; 3]> {
    let m = matrix.as_array();
    if m.shape() != [3, 3] {
        return Err(errors::shape(name, "(3, 3)", m.shape()));
    }
    Ok(std::array::from_fn(|i| std::array::from_fn(|j| m[[i, j]])))
}

#[pyfunction]
pub fn sh_convolve<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
    kernel: Vec<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut c = Coeffs::read("coeffs", &coeffs)?;
    match &mut c {
        Coeffs::Scalar(v) => zonal::convolve(&kernel, v),
        Coeffs::Rgb(v) => zonal::convolve_rgb(&kernel, v),
    }
    .map_err(errors::sh)?;
    c.into_py(py)
}

#[pyfunction]
pub fn sh_clamped_cosine<'py>(py: Python<'py>, bands: usize) -> Bound<'py, PyArray1<f64>> {
    zonal::clamped_cosine_zh(bands).into_pyarray(py)
}

#[pyfunction]
pub fn sh_irradiance<'py>(
    py: Python<'py>,
    radiance: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    match Coeffs::read("radiance", &radiance)? {
        Coeffs::Scalar(v) => Coeffs::Scalar(zonal::irradiance(&v).map_err(errors::sh)?),
        Coeffs::Rgb(v) => Coeffs::Rgb(zonal::irradiance_rgb(&v).map_err(errors::sh)?),
    }
    .into_py(py)
}

/// The window `name` names with `width` (band units).
fn window(name: &str, width: f64) -> PyResult<Window> {
    Ok(match name {
        "identity" | "none" => Window::Identity,
        "hann" => Window::Hann { width },
        "lanczos" => Window::Lanczos { width },
        "sinc4" => Window::Sinc4 { width },
        "gaussian" => Window::Gaussian { width },
        _ => {
            return Err(PyValueError::new_err(format!(
                "window: {name:?} is none of identity, hann, lanczos, sinc4, gaussian"
            )))
        }
    })
}

#[pyfunction]
pub fn sh_window<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
    name: &str,
    width: f64,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let w = window(name, width)?;
    let mut c = Coeffs::read("coeffs", &coeffs)?;
    match &mut c {
        Coeffs::Scalar(v) => sh::window::apply_window(w, v),
        Coeffs::Rgb(v) => sh::window::apply_window_rgb(w, v),
    }
    .map_err(errors::sh)?;
    c.into_py(py)
}

#[pyfunction]
pub fn sh_window_factors<'py>(
    py: Python<'py>,
    name: &str,
    width: f64,
    bands: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let f = window(name, width)?.factors(bands).map_err(errors::sh)?;
    Ok(f.into_pyarray(py))
}

/// Automatic deringing (Gaussian window, the CLI's default family): the windowed coefficients
/// and the window's width.
#[pyfunction]
pub fn sh_dering<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Option<f64>)> {
    let opts = sh::dering::DeringOptions::default();
    let mut c = Coeffs::read("coeffs", &coeffs)?;
    let w = match &mut c {
        Coeffs::Scalar(v) => sh::dering::dering(v, &opts).map(|r| r.window),
        Coeffs::Rgb(v) => sh::dering::dering_rgb(v, &opts).map(|r| r.window),
    }
    .map_err(errors::sh)?;
    Ok((c.into_py(py)?, w.width()))
}

#[pyfunction]
pub fn sh_band_energy<'py>(
    py: Python<'py>,
    coeffs: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    match Coeffs::read("coeffs", &coeffs)? {
        Coeffs::Scalar(v) => Coeffs::Scalar(expansion::band_energy(&v).map_err(errors::sh)?),
        Coeffs::Rgb(v) => Coeffs::Rgb(expansion::band_energy_rgb(&v).map_err(errors::sh)?),
    }
    .into_py(py)
}

/// Registers the SH functions on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sh_eval, m)?)?;
    m.add_function(wrap_pyfunction!(sh_project, m)?)?;
    m.add_function(wrap_pyfunction!(sh_reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(sh_rotate, m)?)?;
    m.add_function(wrap_pyfunction!(sh_convolve, m)?)?;
    m.add_function(wrap_pyfunction!(sh_clamped_cosine, m)?)?;
    m.add_function(wrap_pyfunction!(sh_irradiance, m)?)?;
    m.add_function(wrap_pyfunction!(sh_window, m)?)?;
    m.add_function(wrap_pyfunction!(sh_window_factors, m)?)?;
    m.add_function(wrap_pyfunction!(sh_dering, m)?)?;
    m.add_function(wrap_pyfunction!(sh_band_energy, m)?)?;
    Ok(())
}
