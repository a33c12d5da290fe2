//! prt-io: everything prtbake reads and writes.
//!
//! - [`probe`]: light probes (OpenEXR through the pure-Rust `exr` crate; every format OpenImageIO
//!   reads with the `oiio` feature) and the bad-pixel policy.
//! - [`probe_hdr`]: Radiance RGBE `.hdr` (flat and run-length scanlines), pure Rust.
//! - `oiio` (feature `oiio`): the safe wrapper over `oiio-sys`, the only module with `unsafe`.
//! - [`mesh`]: meshes (OBJ, OFF, PLY).
//! - [`usd_read`]: scenes (USD through openusd, and the [`mesh`] formats) with their topology.
//! - [`usd_write`]: the transfer primvars as a USD layer (the output contract).
//! - [`prt_read`]: the transfer primvars read back with their geometry (for `prtbake render`).
//! - [`output`]: atomic file output (temporary file, fsync, rename).
//!
//! Every error names the file and the fault ([`IoError`]).
// `deny`, not `forbid`: the `oiio` module (feature `oiio`) alone allows it, to wrap the FFI.
#![deny(unsafe_code)]

pub mod mesh;
#[cfg(feature = "oiio")]
pub mod oiio;
pub mod output;
pub mod probe;
pub mod probe_hdr;
pub mod prt_read;
pub mod usd_read;
pub mod usd_write;

use std::path::{Path, PathBuf};

/// An I/O error naming the file. The variants map to the CLI's exit codes (README).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Missing, unreadable, truncated, corrupt or unsupported file.
    #[error("{}: {msg}", path.display())]
    Input { path: PathBuf, msg: String },
    /// Read, but the data is invalid (NaN pixels under `reject`, out-of-range indices, ...).
    #[error("{}: {msg}", path.display())]
    Data { path: PathBuf, msg: String },
    /// An output could not be written.
    #[error("{}: cannot write: {msg}", path.display())]
    Output { path: PathBuf, msg: String },
}

impl IoError {
    pub fn input(path: &Path, msg: impl std::fmt::Display) -> Self {
        IoError::Input {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }
    pub fn data(path: &Path, msg: impl std::fmt::Display) -> Self {
        IoError::Data {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }
    pub fn output(path: &Path, msg: impl std::fmt::Display) -> Self {
        IoError::Output {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }
}

/// Runs a third-party decoder as the last line of defence against its panics: a panic becomes an
/// [`IoError::Input`] naming the file and the reader (and prints nothing: [`quiet_panics`] keeps
/// the default hook from writing a backtrace for a panic that is handled). Size limits checked
/// before calling the decoder remain the first line (a forged header must not allocate).
pub fn guarded<T>(
    path: &Path,
    reader: &str,
    f: impl FnOnce() -> Result<T, IoError>,
) -> Result<T, IoError> {
    quiet_panics::install();
    quiet_panics::ACTIVE.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    quiet_panics::ACTIVE.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
    r.unwrap_or_else(|p| {
        let why = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown fault".into());
        Err(IoError::input(
            path,
            format!("malformed file: the {reader} failed on it ({why})"),
        ))
    })
}

/// A panic hook that stays silent while a [`guarded`] call runs (on any thread: decoders may use
/// worker threads) and defers to the previous hook otherwise.
pub mod quiet_panics {
    use std::sync::atomic::AtomicUsize;
    use std::sync::Once;

    /// Number of [`super::guarded`] calls in progress.
    pub static ACTIVE: AtomicUsize = AtomicUsize::new(0);

    /// Installs the hook once per process.
    pub fn install() {
        static ONCE: Once = Once::new();
        ONCE.call_once(|| {
            let prev = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if ACTIVE.load(std::sync::atomic::Ordering::SeqCst) == 0 {
                    prev(info);
                }
            }));
        });
    }
}
