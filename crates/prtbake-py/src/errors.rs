//! Rust errors as Python exceptions: the CLI's error kinds become the `prtbake.BakeError` family
//! (defined in Python, `prtbake/_errors.py`, so that they can also derive from `ValueError` and
//! `FileNotFoundError`), with the CLI's message, exit code and file.

use prt_core::sh::ShError;
use prtbake::error::CliError;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The exception `prtbake._errors.make` builds for `kind` (a class name of that module).
fn make(py: Python<'_>, kind: &str, msg: &str, code: i32, file: Option<String>) -> PyErr {
    let built = py
        .import("prtbake._errors")
        .and_then(|m| m.getattr("make"))
        .and_then(|f| f.call1((kind, msg, code, file)));
    match built {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// The exception of a CLI error: `UsageError` (also a `ValueError`) for bad settings,
/// `InputError` (`MissingFileError`, also a `FileNotFoundError`, when the file does not exist),
/// `DataError` (also a `ValueError`), `OutputError`, `InternalError`.
pub fn cli(py: Python<'_>, e: CliError) -> PyErr {
    let file = e.file().map(|p| p.display().to_string());
    let kind = match &e {
        CliError::Io(prt_io::IoError::Input { path, .. }) if !path.exists() => "MissingFileError",
        CliError::Io(prt_io::IoError::Input { .. }) => "InputError",
        CliError::Io(prt_io::IoError::Data { .. }) => "DataError",
        CliError::Io(prt_io::IoError::Output { .. }) => "OutputError",
        CliError::Usage(_) => "UsageError",
        CliError::Internal(_) => "InternalError",
    };
    make(py, kind, &e.to_string(), e.exit_code(), file)
}

/// A settings error of the CLI's parser: a `UsageError` with its first line (clap's message).
pub fn clap(py: Python<'_>, e: clap::Error) -> PyErr {
    let text = e.to_string();
    let first = text.lines().next().unwrap_or("bad settings");
    cli(
        py,
        CliError::Usage(first.trim_start_matches("error: ").to_string()),
    )
}

/// A prt-io error (probe reading) as [`cli`] maps it.
pub fn io(py: Python<'_>, e: prt_io::IoError) -> PyErr {
    cli(py, CliError::Io(e))
}

/// An SH routine's error: a `ValueError` with its message (which names the argument).
pub fn sh(e: ShError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `TypeError`: `arg` is not an array of `want`.
pub fn dtype(arg: &str, want: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let got = got
        .getattr("dtype")
        .map(|d| format!("dtype {d}"))
        .or_else(|_| got.get_type().name().map(|n| n.to_string()))
        .unwrap_or_else(|_| "another type".into());
    PyTypeError::new_err(format!("{arg}: expected {want}, got {got}"))
}

/// `ValueError`: `arg` has shape `got`, not `want`.
pub fn shape(arg: &str, want: &str, got: &[usize]) -> PyErr {
    PyValueError::new_err(format!("{arg}: expected shape {want}, got {got:?}"))
}
