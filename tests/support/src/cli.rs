//! Helpers of the command-line tests (`crates/prtbake/tests/cli_*.rs`): run a binary, check how
//! it ended, find the repository's test assets, write the probes and meshes the tests feed it and
//! read back the files it wrote.
//!
//! The binary is the caller's: Cargo sets `CARGO_BIN_EXE_<name>` only for the integration tests
//! of the package that builds it, so each test file names it once,
//! `const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));`.
//!
//! Enabled by this crate's `cli` feature (it brings the image and JSON crates).

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A binary under test.
#[derive(Debug, Clone, Copy)]
pub struct Bin {
    path: &'static str,
}

impl Bin {
    /// The binary at `path` (a test's `env!("CARGO_BIN_EXE_...")`).
    pub const fn new(path: &'static str) -> Bin {
        Bin { path }
    }

    /// A command running the binary, to add arguments to.
    pub fn cmd(&self) -> Command {
        Command::new(self.path)
    }

    /// Runs the binary with `args` and returns its exit code (None: killed by a signal), after
    /// asserting that nothing panicked.
    pub fn code<S: AsRef<OsStr> + std::fmt::Debug>(&self, args: &[S]) -> Option<i32> {
        let o = self.cmd().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        o.status.code()
    }

    /// Runs the binary with `args` and asserts that it exits with `code`, that stderr contains
    /// `needle`, and that nothing panicked.
    pub fn fails_with<S: AsRef<OsStr> + std::fmt::Debug>(
        &self,
        args: &[S],
        code: i32,
        needle: &str,
    ) {
        let o = self.cmd().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: stderr: {err}");
        assert!(err.contains(needle), "expected '{needle}' in: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `o`, after asserting that it succeeded (`what` and stderr in the message otherwise).
pub fn succeeded(o: Output, what: &str) -> Output {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// `o`, after asserting that it succeeded (stderr in the message otherwise).
pub fn ok(o: Output) -> Output {
    succeeded(o, "stderr")
}

/// The repository's root folder.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file under `tests/fixtures/assets` (probes, meshes).
pub fn asset(rel: &str) -> PathBuf {
    repo().join("tests/fixtures/assets").join(rel)
}

/// A file of the broken-input corpus, `tests/fixtures/broken`.
pub fn broken(rel: &str) -> PathBuf {
    repo().join("tests/fixtures/broken").join(rel)
}

/// The names in folder `d`, sorted.
pub fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// Writes a `w x h` RGB OpenEXR (32-bit float) whose texel `(x, y)` (row 0 on top) is `px(x, y)`.
pub fn write_exr(path: &Path, w: usize, h: usize, px: impl Fn(usize, usize) -> [f32; 3] + Sync) {
    exr::prelude::write_rgb_file(path, w, h, |x, y| {
        let p = px(x, y);
        (p[0], p[1], p[2])
    })
    .unwrap();
}

/// The first RGBA layer of an OpenEXR file: (width, height, RGB, alpha).
pub fn read_exr_rgba(path: &Path) -> (usize, usize, Vec<[f32; 3]>, Vec<f32>) {
    use exr::prelude::*;
    let img = read_first_rgba_layer_from_file(
        path,
        |res, _| {
            (
                res.width(),
                res.height(),
                vec![[0.0f32; 4]; res.width() * res.height()],
            )
        },
        |(w, _, px), p, (r, g, b, a): (f32, f32, f32, f32)| px[p.1 * *w + p.0] = [r, g, b, a],
    )
    .unwrap();
    let (w, h, px) = img.layer_data.channel_data.pixels;
    (
        w,
        h,
        px.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        px.iter().map(|p| p[3]).collect(),
    )
}

/// A decoded PNG, asserted to be 8-bit RGB: (width, height, packed RGB).
pub fn read_png(path: &Path) -> (usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// The JSON a successful run printed on stdout.
pub fn json_stdout(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON on stdout")
}

/// The JSON file `path` a successful run wrote.
pub fn json_file(out: &Output, path: &Path) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&std::fs::read(path).unwrap()).expect("valid JSON")
}

/// A JSON array of numbers.
pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// A convex UV sphere of radius 1 as OFF text: poles on ±z, `seg` segments and `rings` rings
/// (even: the equator is a ring, and (1, 0, 0) is a vertex), outward winding.
pub fn uv_sphere_off(seg: usize, rings: usize) -> String {
    use std::f64::consts::PI;
    let mut v = vec![[0.0, 0.0, 1.0]];
    for r in 1..rings {
        let th = PI * r as f64 / rings as f64;
        for k in 0..seg {
            let ph = 2.0 * PI * k as f64 / seg as f64;
            v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    v.push([0.0, 0.0, -1.0]);
    let south = v.len() - 1;
    let id = |r: usize, k: usize| 1 + (r - 1) * seg + k % seg;
    let mut f = Vec::new();
    for k in 0..seg {
        f.push([0, id(1, k), id(1, k + 1)]);
        f.push([south, id(rings - 1, k + 1), id(rings - 1, k)]);
    }
    for r in 1..rings - 1 {
        for k in 0..seg {
            f.push([id(r, k), id(r + 1, k), id(r + 1, k + 1)]);
            f.push([id(r, k), id(r + 1, k + 1), id(r, k + 1)]);
        }
    }
    let mut t = format!("OFF\n{} {} 0\n", v.len(), f.len());
    for p in &v {
        t += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for q in &f {
        t += &format!("3 {} {} {}\n", q[0], q[1], q[2]);
    }
    t
}

/// The texture file `<prefix>.<tag>.exr` of a texture bake in `dir` (the tag, eight hex digits,
/// is the file's content hash: `prt_io::texture::transfer_files`), e.g.
/// `texture(d, "out.World.Floor.transfer")`. Panics unless exactly one file matches.
pub fn texture(dir: &Path, prefix: &str) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            let Some(rest) = name.strip_prefix(&format!("{prefix}.")) else {
                return false;
            };
            let tag = rest.strip_suffix(".exr").unwrap_or("");
            tag.len() == 8 && tag.chars().all(|c| c.is_ascii_hexdigit())
        })
        .collect();
    assert_eq!(
        found.len(),
        1,
        "{prefix}.<tag>.exr in {}: {found:?}",
        dir.display()
    );
    found.into_iter().next().unwrap()
}

/// The file name of [`texture`].
pub fn texture_name(dir: &Path, prefix: &str) -> String {
    texture(dir, prefix)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}
