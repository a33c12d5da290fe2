//! prt-io: everything prtbake reads and writes, and the glue between an asset and the bake.
//!
//! - [`probe`]: light probes and the bad-pixel policy. [`probe`] holds the image type, the size
//!   limit and the policy, and dispatches by format to [`probe::exr`] (OpenEXR, pure Rust),
//!   [`probe::hdr`] (Radiance RGBE, pure Rust) and `probe::oiio` (feature `oiio`: every format
//!   OpenImageIO reads; the only module with `unsafe`).
//! - [`mesh`]: single-mesh formats (OBJ, OFF, PLY), read by extension, every polygon through the
//!   one triangulator [`mesh::triangulate`].
//! - [`usd`]: scenes (the [`usd::Scene`] model, read from USD or a [`mesh`] format), the transfer
//!   primvars contract ([`usd::primvars`]), the layer writer ([`usd::write`]) and the reader of
//!   baked layers ([`usd::prt_read`], for `prtbake render`).
//! - [`asset`]: a multi-mesh [`usd::Scene`] to the one [`prt_core::bake::BakeMesh`] the bake
//!   traces, and the bake's results back per prim.
//! - [`asset_texels`]: a texture bake's texels (the bake's surface points) from every prim's UV
//!   set, and the baked texels back as per-prim planes with gutters; [`texel_memory`] what a
//!   texture bake holds in memory, from the UV triangles alone (checked before the texels).
//! - [`gltf`]: glTF 2.0 export of baked transfer (`_PRT_T*` attributes, `extras.prtbake`) and
//!   its reader; [`viewer`]: the self-contained WebGL2 page of `prtbake view`.
//! - [`output`]: atomic file output (temporary file, fsync, rename).
//! - [`texture`]: texture images: named f32 channels to OpenEXR ([`texture::write_exr`]) and back
//!   ([`texture::read_exr_channels`]), and albedo textures (EXR, PNG, OpenImageIO) read in a
//!   `UsdUVTexture` colour space and sampled with its wrap modes ([`texture::TextureImage`]).
//!
//! Every error names the file and the fault ([`IoError`]); messages name settings (the bad-pixel
//! policy, the prim path), never a command-line flag: the CLI adds those when it reports.
//!
//! The library has no process-wide side effect: [`guarded`] turns a decoder's panic into an
//! error by itself; a program that wants those handled panics to print nothing calls
//! [`install_quiet_panic_hook`] once.
// `deny`, not `forbid`: the `probe::oiio` module (feature `oiio`) alone allows it, to wrap the FFI.
#![deny(unsafe_code)]
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod asset;
pub mod asset_texels;
mod finite;
pub mod gltf;
pub mod mesh;
pub mod output;
pub mod probe;
pub mod texel_memory;
pub mod texture;
pub mod usd;
pub mod viewer;

use std::path::{Path, PathBuf};

/// An I/O error naming the file. The variants map to the CLI's exit codes (docs/reliability.md).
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

/// The extension of `path` in lower case, empty when it has none (or it is not UTF-8): what
/// every reader and writer dispatches on.
pub fn lowercase_extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Runs a third-party decoder as the last line of defence against its panics: a panic becomes an
/// [`IoError::Input`] naming the file and the reader. This needs no panic hook; the default hook
/// still prints the panic's message (and a backtrace if enabled) unless the program installed
/// [`install_quiet_panic_hook`]. Size limits checked before calling the decoder remain the first
/// line (a forged header must not allocate).
pub fn guarded<T>(
    path: &Path,
    reader: &str,
    f: impl FnOnce() -> Result<T, IoError>,
) -> Result<T, IoError> {
    use std::sync::atomic::Ordering::SeqCst;
    GUARDED_IN_PROGRESS.fetch_add(1, SeqCst);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    GUARDED_IN_PROGRESS.fetch_sub(1, SeqCst);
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

/// Number of [`guarded`] calls in progress (on any thread: decoders may use worker threads).
static GUARDED_IN_PROGRESS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Opt-in, process-wide: installs a panic hook that stays silent while a [`guarded`] call runs
/// (on any thread) and defers to the previously installed hook otherwise, so that a decoder's
/// panic that [`guarded`] reports as an error does not also print a message and backtrace.
/// Idempotent (installs once per process). A program calls it at start-up (the `prtbake` CLI does
/// in `main`); a library embedding prt-io need not, and keeps its own hook.
///
/// While a guarded call runs, a panic on another thread that is unrelated to it is silenced too:
/// the hook cannot tell them apart.
pub fn install_quiet_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if GUARDED_IN_PROGRESS.load(std::sync::atomic::Ordering::SeqCst) == 0 {
                prev(info);
            }
        }));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guarded_turns_a_panic_into_an_input_error_without_the_hook() {
        // No hook installed in this test binary: the panic message goes to the default hook, and
        // the error still names the file, the reader and the fault.
        let e = guarded::<()>(Path::new("f.bin"), "test reader", || panic!("boom")).unwrap_err();
        assert!(matches!(e, IoError::Input { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "f.bin: malformed file: the test reader failed on it (boom)"
        );
        assert_eq!(guarded(Path::new("f"), "r", || Ok(7)).unwrap(), 7);
    }
}
