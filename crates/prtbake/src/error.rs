//! CLI errors and their exit codes (documented in docs/reliability.md; pipeline wrappers rely on them).

use std::path::Path;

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
    /// Interrupted by SIGINT (Ctrl-C), SIGTERM or SIGHUP: temporary files removed, nothing
    /// partial left behind (128 + SIGINT, the shell's convention).
    pub const INTERRUPTED: i32 = 130;
}

/// An error with the file it concerns and the exit code it maps to. File errors are prt-io's
/// [`prt_io::IoError`] (input, data, output), shared rather than copied.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Io(#[from] prt_io::IoError),
    #[error("{0}")]
    Usage(String),
    #[error("internal error: {0}")]
    Internal(String),
}

impl CliError {
    pub fn data(path: &Path, msg: impl std::fmt::Display) -> Self {
        CliError::Io(prt_io::IoError::data(path, msg))
    }
    pub fn output(path: &Path, msg: impl std::fmt::Display) -> Self {
        CliError::Io(prt_io::IoError::output(path, msg))
    }
    /// The file the error concerns, if any.
    pub fn file(&self) -> Option<&Path> {
        match self {
            CliError::Io(prt_io::IoError::Input { path, .. })
            | CliError::Io(prt_io::IoError::Data { path, .. })
            | CliError::Io(prt_io::IoError::Output { path, .. }) => Some(path),
            _ => None,
        }
    }
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Io(prt_io::IoError::Input { .. }) => exit::INPUT,
            CliError::Io(prt_io::IoError::Data { .. }) => exit::DATA,
            CliError::Io(prt_io::IoError::Output { .. }) => exit::OUTPUT,
            CliError::Usage(_) => exit::USAGE,
            CliError::Internal(_) => exit::INTERNAL,
        }
    }
}
