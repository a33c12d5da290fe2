//! CLI errors and their exit codes (documented in the README; pipeline wrappers rely on them).

use std::path::{Path, PathBuf};

/// Exit codes. 2 is clap's usage error.
pub mod exit {
    /// Success.
    pub const OK: i32 = 0;
    /// Internal error (a bug: please report).
    pub const INTERNAL: i32 = 1;
    /// Bad command line (clap's own code).
    pub const USAGE: i32 = 2;
    /// An input file is missing, unreadable, truncated or corrupt.
    pub const INPUT: i32 = 3;
    /// An input was read but its data is invalid (NaN/Inf pixels under `--bad-pixels reject`, ...).
    pub const DATA: i32 = 4;
    /// An output could not be written (nothing partial is left behind).
    pub const OUTPUT: i32 = 5;
}

/// An error with the file it concerns and the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{}: {msg}", path.display())]
    Input { path: PathBuf, msg: String },
    #[error("{}: {msg}", path.display())]
    Data { path: PathBuf, msg: String },
    #[error("{}: cannot write: {msg}", path.display())]
    Output { path: PathBuf, msg: String },
    #[error("{0}")]
    Usage(String),
    #[error("internal error: {0}")]
    Internal(String),
}

impl CliError {
    pub fn data(path: &Path, msg: impl std::fmt::Display) -> Self {
        CliError::Data { path: path.to_path_buf(), msg: msg.to_string() }
    }
    pub fn output(path: &Path, msg: impl std::fmt::Display) -> Self {
        CliError::Output { path: path.to_path_buf(), msg: msg.to_string() }
    }
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input { .. } => exit::INPUT,
            CliError::Data { .. } => exit::DATA,
            CliError::Output { .. } => exit::OUTPUT,
            CliError::Usage(_) => exit::USAGE,
            CliError::Internal(_) => exit::INTERNAL,
        }
    }
}

impl From<prt_io::IoError> for CliError {
    fn from(e: prt_io::IoError) -> Self {
        match e {
            prt_io::IoError::Input { path, msg } => CliError::Input { path, msg },
            prt_io::IoError::Data { path, msg } => CliError::Data { path, msg },
            prt_io::IoError::Output { path, msg } => CliError::Output { path, msg },
        }
    }
}
