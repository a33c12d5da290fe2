//! Shard files (`.prtshard`): what `prtbake bake --shard I/N` computed, for `prtbake merge`.
//!
//! # Format, version 3 (all integers and floats little-endian)
//! ```text
//! offset  size  content
//! 0       8     magic "PRTSHARD"
//! 8       4     u32 format version (3)
//! 12      8     u64 header length H
//! 20      H     header, UTF-8 JSON (`Header`: shard I/N, point and coefficient counts, the
//!               bake's replayable arguments and folder, its settings, input fingerprints, timings)
//! 20+H    8     u64 payload length P
//! 28+H    P     payload: per point of the shard, increasing:
//!                 u32 point, u64 samples, u64 rays, f64 tracer seconds, f64 seconds,
//!                 u32 n + n f64 transfer, u32 n + n f64 standard error,
//!                 f32 replicate quantum, u32 n + n i16 replicate deviations,
//!                 u32 n + n u32 replicate offsets of the bounce hits,
//!                 u32 n + n × (u32 triangle, u32 packed u, v) bounce hits
//!               (points: the bake points, then the hidden gather points)
//!               then, if the header's glossy_len > 0, per point of the shard, increasing:
//!                 u32 point, u64 rays, f64 tracer seconds, f64 seconds,
//!                 u32 n + n f64 matrices, u32 n + n f64 standard errors
//! 28+H+P  16    XXH3-128 of every byte before it
//! ```
//! Floats are stored as their bits, so a merge sees exactly what the shard computed.
//!
//! # Fingerprints
//! XXH3-128 (hex) of the asset file's bytes, of the probe file's bytes, of the baked scene (the
//! merged mesh's positions and triangles and every bake point's vertex, normal, albedo and corner
//! map: covers what a USD asset composes from other layers) and of the probe's SH coefficients.
//! A merge recomputes them from the inputs it re-reads and refuses shards that disagree.

use crate::error::CliError;
use prt_core::bake::{
    BakeMesh, BakePoints, BakeSettings, PackedHit, PointDirect, PointGlossy, Shard, ShardResult,
};
use prt_io::output::write_atomic;
use prt_io::IoError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use twox_hash::XxHash3_128;

const MAGIC: &[u8; 8] = b"PRTSHARD";
/// Version of the binary layout above.
pub const FORMAT_VERSION: u32 = 3;

/// The JSON header of a shard file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// "prtbake-shard".
    pub format: String,
    /// prtbake version that baked it (a merge needs the same: the numbers must be the same code's).
    pub prtbake: String,
    pub shard: Shard,
    /// Bake points of the whole bake, and `bands²`.
    pub points: usize,
    pub coefficients: usize,
    /// Glossy entries per point stored in the payload (0: none; interreflected glossy is
    /// computed by the merge).
    pub glossy_len: usize,
    /// The bake's `prtbake bake` arguments in canonical form, without `-o`, `--shard`
    /// and `--report` (`--quiet`/`--json` are global log flags): the merge replays them to
    /// read the same inputs and write the same output. The file format only stores them.
    pub args: Vec<String>,
    /// The folder the bake ran in: relative paths in `args` are resolved against it.
    pub cwd: PathBuf,
    pub settings: BakeSettings,
    pub fingerprints: Fingerprints,
    pub timings: ShardTimings,
}

/// XXH3-128 hex digests of the inputs (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fingerprints {
    pub asset_file: String,
    pub probe_file: String,
    pub scene: String,
    pub probe_sh: String,
    /// The other files the scene was read from (composed layers, albedo textures) as (path,
    /// hash), in reading order, so that a merge names the file that changed (empty in shards of
    /// earlier versions).
    #[serde(default)]
    pub files: Vec<(String, String)>,
}

/// Wall seconds of the shard's passes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShardTimings {
    pub direct: f64,
    pub glossy: f64,
    pub total: f64,
    /// Peak resident bytes of the shard's direct pass (0: not measured).
    #[serde(default)]
    pub direct_memory: u64,
}

/// What a shard's header records about its bake besides the shard itself, as plain data: the
/// caller (the CLI's `bake --shard`) derives it from its arguments and inputs.
#[derive(Debug, Clone)]
pub struct BakeRecord {
    /// The replayable `prtbake bake` arguments (see [`Header::args`]).
    pub args: Vec<String>,
    /// The folder the bake ran in.
    pub cwd: PathBuf,
    pub settings: BakeSettings,
    pub fingerprints: Fingerprints,
    /// Glossy entries per point stored in the payload ([`Header::glossy_len`]).
    pub glossy_len: usize,
}

impl Header {
    /// The header of `part`, computed for the bake `record` describes.
    pub fn new(record: BakeRecord, part: &ShardResult) -> Self {
        let BakeRecord {
            args,
            cwd,
            settings,
            fingerprints,
            glossy_len,
        } = record;
        Header {
            format: "prtbake-shard".into(),
            prtbake: env!("CARGO_PKG_VERSION").into(),
            shard: part.shard,
            points: part.points,
            coefficients: part.coefficients,
            glossy_len,
            args,
            cwd,
            settings,
            fingerprints,
            timings: ShardTimings {
                direct: part.direct_seconds,
                glossy: part.glossy_seconds,
                total: part.total_seconds,
                direct_memory: part.direct_memory,
            },
        }
    }

    /// The first field (JSON key) in which `self` and `other` describe different bakes, if any
    /// (the shard index and timings are allowed to differ, and so is the folder: the
    /// fingerprints say whether relative paths name the same files).
    pub fn differs_from(&self, other: &Header) -> Option<String> {
        let (a, b) = (
            serde_json::to_value(self).ok()?,
            serde_json::to_value(other).ok()?,
        );
        let (a, b) = (a.as_object()?, b.as_object()?);
        for (k, va) in a {
            if matches!(k.as_str(), "timings" | "cwd") {
                continue;
            }
            if k == "shard" {
                if va.get("count") != b.get(k).and_then(|v| v.get("count")) {
                    return Some("shard count".into());
                }
                continue;
            }
            if Some(va) != b.get(k) {
                if k == "args" {
                    return Some(args_difference(&self.args, &other.args));
                }
                return Some(k.clone());
            }
        }
        None
    }
}

/// What [`Fingerprints::of`] hashes.
#[derive(Clone, Copy)]
pub struct FingerprintInputs<'a> {
    pub asset_file: &'a Path,
    pub probe_file: &'a Path,
    /// The other files the scene was read from.
    pub read: &'a [PathBuf],
    pub mesh: &'a BakeMesh,
    pub points: &'a BakePoints,
    pub probe_sh: &'a [[f64; 3]],
}

/// The first argument in which two recorded bake command lines differ, in words: `argument
/// --samples (32 here, 16 there)`, or the differing flag itself.
fn args_difference(here: &[String], there: &[String]) -> String {
    let at = here
        .iter()
        .zip(there)
        .position(|(a, b)| a != b)
        .unwrap_or(here.len().min(there.len()));
    let word = |v: &[String]| v.get(at).cloned().unwrap_or_else(|| "nothing".into());
    let is_value = |v: &[String]| v.get(at).is_some_and(|w| !w.starts_with('-'));
    // A value that differs: name the flag before it.
    let flag = at
        .checked_sub(1)
        .and_then(|i| here.get(i))
        .filter(|f| f.starts_with('-') && (is_value(here) || is_value(there)));
    match flag {
        Some(f) => format!("argument {f} ({} here, {} there)", word(here), word(there)),
        None => format!("arguments ({} here, {} there)", word(here), word(there)),
    }
}

impl Fingerprints {
    /// The fingerprints of a bake's inputs: the asset and probe files (read again here), the
    /// other files the scene was read from (`read`), the merged `mesh` with the bake's `points`,
    /// and the probe's SH `probe_sh`.
    pub fn of(inputs: &FingerprintInputs<'_>) -> Result<Fingerprints, CliError> {
        let FingerprintInputs {
            asset_file,
            probe_file,
            read,
            mesh,
            points,
            probe_sh,
        } = *inputs;
        let file = |p: &Path| -> Result<String, CliError> {
            let bytes = std::fs::read(p).map_err(|e| IoError::input(p, e))?;
            Ok(hex(XxHash3_128::oneshot(&bytes)))
        };
        let mut h = XxHash3_128::new();
        let mut put = |b: &[u8]| h.write(b);
        put(&(mesh.positions().len() as u64).to_le_bytes());
        for p in mesh.positions() {
            p.iter().for_each(|x| put(&x.to_bits().to_le_bytes()));
        }
        put(&(mesh.indices().len() as u64).to_le_bytes());
        for t in mesh.indices() {
            t.iter().for_each(|x| put(&x.to_le_bytes()));
        }
        let pts = points;
        put(&(pts.len() as u64).to_le_bytes());
        for p in 0..pts.len() {
            put(&pts.vertex[p].to_le_bytes());
            match pts.normal[p] {
                Some(n) => n
                    .to_array()
                    .iter()
                    .for_each(|x| put(&x.to_bits().to_le_bytes())),
                None => put(&[0xff; 24]),
            }
            pts.albedo[p]
                .iter()
                .for_each(|x| put(&x.to_bits().to_le_bytes()));
        }
        for c in &pts.corner_points {
            c.iter().for_each(|x| put(&x.to_le_bytes()));
        }
        let scene = hex(h.finish_128());
        let mut h = XxHash3_128::new();
        for c in probe_sh {
            c.iter().for_each(|x| h.write(&x.to_bits().to_le_bytes()));
        }
        let files = read
            .iter()
            .map(|p| Ok((p.display().to_string(), file(p)?)))
            .collect::<Result<_, CliError>>()?;
        Ok(Fingerprints {
            asset_file: file(asset_file)?,
            probe_file: file(probe_file)?,
            scene,
            probe_sh: hex(h.finish_128()),
            files,
        })
    }

    /// The first of the other files read whose content differs from `recorded`'s (module docs of
    /// `files`), as this run names it.
    pub fn changed_file(&self, recorded: &Fingerprints) -> Option<&str> {
        self.files
            .iter()
            .zip(&recorded.files)
            .find(|(now, then)| now.1 != then.1)
            .map(|(now, _)| now.0.as_str())
    }
}

fn hex(x: u128) -> String {
    format!("{x:032x}")
}

/// Writes `part` with `header` to `path` (atomically).
pub fn write(path: &Path, header: &Header, part: &ShardResult) -> Result<(), CliError> {
    let json = serde_json::to_vec(header).map_err(|e| CliError::Internal(e.to_string()))?;
    let mut pay = Vec::new();
    let f64s = |b: &mut Vec<u8>, v: &[f64]| {
        b.extend_from_slice(&(v.len() as u32).to_le_bytes());
        v.iter()
            .for_each(|x| b.extend_from_slice(&x.to_bits().to_le_bytes()));
    };
    let points: Vec<usize> = part.shard.points(part.points).collect();
    for (&p, d) in points.iter().zip(&part.direct) {
        pay.extend_from_slice(&(p as u32).to_le_bytes());
        pay.extend_from_slice(&(d.samples as u64).to_le_bytes());
        pay.extend_from_slice(&d.rays.to_le_bytes());
        pay.extend_from_slice(&d.tracer_seconds.to_bits().to_le_bytes());
        pay.extend_from_slice(&d.seconds.to_bits().to_le_bytes());
        f64s(&mut pay, &d.transfer);
        f64s(&mut pay, &d.std_error);
        pay.extend_from_slice(&d.replicate_scale.to_bits().to_le_bytes());
        pay.extend_from_slice(&(d.replicate_deviation.len() as u32).to_le_bytes());
        d.replicate_deviation
            .iter()
            .for_each(|x| pay.extend_from_slice(&x.to_le_bytes()));
        pay.extend_from_slice(&(d.hit_offsets.len() as u32).to_le_bytes());
        for o in &d.hit_offsets {
            pay.extend_from_slice(&o.to_le_bytes());
        }
        pay.extend_from_slice(&(d.hits.len() as u32).to_le_bytes());
        for h in &d.hits {
            pay.extend_from_slice(&h.tri.to_le_bytes());
            pay.extend_from_slice(&h.uv.to_le_bytes());
        }
    }
    for (&p, g) in points.iter().zip(&part.glossy) {
        pay.extend_from_slice(&(p as u32).to_le_bytes());
        pay.extend_from_slice(&g.rays.to_le_bytes());
        pay.extend_from_slice(&g.tracer_seconds.to_bits().to_le_bytes());
        pay.extend_from_slice(&g.seconds.to_bits().to_le_bytes());
        f64s(&mut pay, &g.matrices);
        f64s(&mut pay, &g.std_error);
    }
    let mut out = Vec::with_capacity(44 + json.len() + pay.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(pay.len() as u64).to_le_bytes());
    out.extend_from_slice(&pay);
    let sum = XxHash3_128::oneshot(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    write_atomic(path, &out)?;
    Ok(())
}

/// A bounds-checked little-endian cursor.
struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("truncated payload")?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or_default(),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or_default(),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.u32()? as usize;
        let raw = self.take(n.checked_mul(8).ok_or("truncated payload")?)?;
        Ok(raw
            .chunks_exact(8)
            .map(|c| f64::from_bits(u64::from_le_bytes(c.try_into().unwrap_or_default())))
            .collect())
    }
}

/// Reads a shard file. A missing, truncated, corrupt (checksum) or foreign file is an input
/// error (exit 3) naming it.
pub fn read(path: &Path) -> Result<(Header, ShardResult), CliError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    parse(&bytes).map_err(|m| {
        CliError::Io(IoError::input(
            path,
            format!("not a readable prtbake shard: {m}"),
        ))
    })
}

fn parse(bytes: &[u8]) -> Result<(Header, ShardResult), String> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err("no PRTSHARD signature".into());
    }
    if bytes.len() < 20 + 8 + 16 {
        return Err("truncated header".into());
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or_default());
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, this prtbake reads version {FORMAT_VERSION}"
        ));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 16);
    if XxHash3_128::oneshot(body).to_le_bytes() != sum {
        return Err("checksum mismatch (truncated or damaged file)".into());
    }
    let mut c = Cursor { b: body, at: 12 };
    let h = c.u64()? as usize;
    let header: Header = serde_json::from_slice(c.take(h)?).map_err(|e| format!("header: {e}"))?;
    let plen = c.u64()? as usize;
    let pay = c.take(plen)?;
    if c.at != body.len() {
        return Err("bytes after the payload".into());
    }
    let shard = Shard::new(header.shard.index, header.shard.count).map_err(|e| e.to_string())?;
    let mut c = Cursor { b: pay, at: 0 };
    let points: Vec<usize> = shard.points(header.points).collect();
    let mut direct = Vec::with_capacity(points.len());
    for &p in &points {
        if c.u32()? as usize != p {
            return Err(format!("point records out of order at point {p}"));
        }
        let samples = c.u64()? as usize;
        let rays = c.u64()?;
        let (tracer_seconds, seconds) = (c.f64()?, c.f64()?);
        let (u, se) = (c.f64s()?, c.f64s()?);
        let replicate_scale = f32::from_bits(c.u32()?);
        let nr = c.u32()? as usize;
        let raw = c.take(nr.checked_mul(2).ok_or("truncated payload")?)?;
        let replicate_deviation = raw
            .chunks_exact(2)
            .map(|r| i16::from_le_bytes(r.try_into().unwrap_or_default()))
            .collect();
        let no = c.u32()? as usize;
        let raw = c.take(no.checked_mul(4).ok_or("truncated payload")?)?;
        let hit_offsets = raw
            .chunks_exact(4)
            .map(|r| u32::from_le_bytes(r.try_into().unwrap_or_default()))
            .collect();
        let nh = c.u32()? as usize;
        let raw = c.take(nh.checked_mul(8).ok_or("truncated payload")?)?;
        let hits = raw
            .chunks_exact(8)
            .map(|r| PackedHit {
                tri: u32::from_le_bytes(r[..4].try_into().unwrap_or_default()),
                uv: u32::from_le_bytes(r[4..].try_into().unwrap_or_default()),
            })
            .collect();
        direct.push(PointDirect {
            transfer: u,
            std_error: se,
            replicate_deviation,
            replicate_scale,
            hits,
            hit_offsets,
            samples,
            rays,
            tracer_seconds,
            seconds,
        });
    }
    let mut glossy = Vec::new();
    if header.glossy_len > 0 {
        for &p in &points {
            if c.u32()? as usize != p {
                return Err(format!("glossy records out of order at point {p}"));
            }
            let rays = c.u64()?;
            let (tracer_seconds, seconds) = (c.f64()?, c.f64()?);
            let (m, se) = (c.f64s()?, c.f64s()?);
            glossy.push(PointGlossy {
                matrices: m,
                std_error: se,
                rays,
                tracer_seconds,
                seconds,
            });
        }
    }
    if c.at != pay.len() {
        return Err("bytes after the last point record".into());
    }
    let part = ShardResult {
        shard,
        points: header.points,
        coefficients: header.coefficients,
        direct,
        glossy,
        direct_memory: header.timings.direct_memory,
        direct_seconds: header.timings.direct,
        glossy_seconds: header.timings.glossy,
        total_seconds: header.timings.total,
    };
    Ok((header, part))
}
