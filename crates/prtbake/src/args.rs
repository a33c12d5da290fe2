//! The command-line pieces several subcommands share: the probe flags ([`ProbeArgs`],
//! [`LatLongProbeArgs`]), the bake's flags ([`BakeArgs`], read by `bake` and replayed by
//! `merge`), the value enums, and the value parsers of the flags with a syntax of their own
//! (`--bands`, `--albedo`, `--bounces`, `--shard`), so that clap hands out typed values and
//! reports a bad one as a usage error (exit 2).
//!
//! A subcommand that words a shared flag's help differently says so with `mut_arg` on its own
//! struct: the flag is declared once, its help text per subcommand.

use clap::{Args, ValueEnum};
use prt_core::bake::{self, Bounces, TransferKind};
use prt_core::envmap::LatLongConvention;
use prt_io::probe::BadPixels;
use serde::Serialize;
use std::path::PathBuf;

/// How the probe image maps to directions (docs/probes.md, "Layouts"; conventions in
/// `prt_core::envmap`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// Equirectangular (latitude-longitude), see --convention.
    Latlong,
    /// Cube map. Six files: a probe path containing `{face}`, replaced by px nx py ny pz nz (or
    /// posx negx ..., or +x -x ...), OpenGL face orientation. One image, told apart by its shape:
    /// OIIO 3x2 (px nx py / ny pz nz) or 6x1 (px nx py ny pz nz) strips, or a 1x6 vertical strip
    /// of OpenGL/KTX faces (+X -X +Y -Y +Z -Z).
    Cube,
    /// Cube cross, by shape: horizontal 4x3 (. +Y . . / -X +Z +X -Z / . -Y . .) or vertical 3x4
    /// (. +Y . / -X +Z +X / . -Y . / . -Z . with -Z upside down).
    Cross,
    /// Debevec angular map (square, centre +z, rim -z, radius proportional to the angle).
    Angular,
    /// Orthographic mirror ball seen from +z (square, radius sin(θ/2)).
    Mirrorball,
}

/// Lat-long conventions (docs/probes.md, "Layouts").
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LatLongArg {
    /// OpenEXR/OIIO, y up: +z at the centre column, +x at s = 0.25, +y on the top row.
    Openexr,
    /// RenderMan/OIIO z-up: s = atan2(y, x)/2π + 0.5, +z on the top row.
    Renderman,
    /// Blender/Cycles world textures (z up, centre column faces +x; Blender's studio lights).
    Blender,
}

impl LatLongArg {
    /// The layout this names.
    pub fn convention(self) -> LatLongConvention {
        match self {
            LatLongArg::Openexr => LatLongConvention::OpenExrYUp,
            LatLongArg::Renderman => LatLongConvention::RenderManZUp,
            LatLongArg::Blender => LatLongConvention::BlenderZUp,
        }
    }
}

/// The `--bad-pixels` value parser: prt-io has no clap dependency, so the policy's names and
/// one-line descriptions come from [`BadPixels`] (`reject`, `zero`, `clamp`).
pub fn bad_pixels_arg() -> impl clap::builder::TypedValueParser<Value = BadPixels> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        BadPixels::ALL.map(|p| PossibleValue::new(p.name()).help(p.description())),
    )
    .map(|s| s.parse::<BadPixels>().expect("clap checked the name"))
}

/// The lat-long probe flags: convention and bad texels (`converge`, and part of [`ProbeArgs`]).
#[derive(Debug, Clone, Args)]
pub struct LatLongProbeArgs {
    #[arg(long, value_enum, default_value = "openexr")]
    pub convention: LatLongArg,
    #[arg(long, value_parser = bad_pixels_arg(), default_value = "reject")]
    pub bad_pixels: BadPixels,
}

/// The probe flags of `project`, `bake` and `render`: layout, lat-long convention, bad texels.
#[derive(Debug, Clone, Args)]
pub struct ProbeArgs {
    #[arg(long, value_enum, default_value = "latlong")]
    pub layout: Layout,
    #[command(flatten)]
    pub latlong: LatLongProbeArgs,
}

impl ProbeArgs {
    /// `--convention`.
    pub fn convention(&self) -> LatLongArg {
        self.latlong.convention
    }
    /// `--bad-pixels`.
    pub fn bad_pixels(&self) -> BadPixels {
        self.latlong.bad_pixels
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransferArg {
    Unshadowed,
    Shadowed,
    Interreflected,
}

impl TransferArg {
    /// The transfer kind this names.
    pub fn kind(self) -> TransferKind {
        match self {
            TransferArg::Unshadowed => TransferKind::Unshadowed,
            TransferArg::Shadowed => TransferKind::Shadowed,
            TransferArg::Interreflected => TransferKind::Interreflected,
        }
    }
}

/// `--gather-refine`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GatherRefineArg {
    Auto,
    Off,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TracerArg {
    /// Pure-Rust CWBVH (obvhs), the default.
    Obvhs,
    /// Intel Embree 3's BVH with prt-core's watertight triangle test (hits bit-identical to
    /// obvhs), in builds with `--features embree`.
    #[cfg(feature = "embree")]
    Embree,
    /// Intel Embree 3's own robust triangles: 1.5-2x faster than `embree`, but about 3e-4 of
    /// the rays aimed exactly at a vertex slip through (docs/tracers.md).
    #[cfg(feature = "embree")]
    EmbreeTriangles,
}

/// `--bands` of a bake: a count, or `auto` (chosen from the probe).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandsArg {
    Auto,
    Fixed(usize),
}

impl std::fmt::Display for BandsArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BandsArg::Auto => f.write_str("auto"),
            BandsArg::Fixed(n) => write!(f, "{n}"),
        }
    }
}

/// Parses `--bands`: a number or `auto` (the range is the bake's to check).
pub fn parse_bands(s: &str) -> Result<BandsArg, String> {
    if s == "auto" {
        return Ok(BandsArg::Auto);
    }
    s.parse()
        .map(BandsArg::Fixed)
        .map_err(|_| "a number or auto".into())
}

/// `--albedo`: grey `R` or `R,G,B`, each in `[0, 1]`.
///
/// The bake's albedo where `--albedo` is not given and a prim has no albedo of its own.
pub const DEFAULT_ALBEDO: [f64; 3] = [0.8; 3];
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlbedoArg(pub [f64; 3]);

impl std::fmt::Display for AlbedoArg {
    /// Grey as one number, else `R,G,B`, in Rust's shortest round-trip form (parses back to the
    /// same bits).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [r, g, b] = self.0;
        if r == g && g == b {
            write!(f, "{r}")
        } else {
            write!(f, "{r},{g},{b}")
        }
    }
}

/// Parses `--albedo`.
pub fn parse_albedo(s: &str) -> Result<AlbedoArg, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| "expected R or R,G,B numbers".to_string())?;
    let rgb = match v.as_slice() {
        [g] => [*g; 3],
        [r, g, b] => [*r, *g, *b],
        _ => return Err("expected 1 or 3 values".into()),
    };
    if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err("values must be in [0, 1]".into());
    }
    Ok(AlbedoArg(rgb))
}

/// Parses `--bounces`: a number or `auto`.
pub fn parse_bounces(s: &str) -> Result<Bounces, String> {
    match s {
        "auto" => Ok(Bounces::Auto),
        s => s
            .parse()
            .map(Bounces::Fixed)
            .map_err(|_| "a number or auto".into()),
    }
}

/// `--solver-tolerance`: a relative tolerance, or `auto`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverTolerance {
    Auto,
    Fixed(f64),
}

impl SolverTolerance {
    /// The fraction of the noise `auto` solves to.
    pub const AUTO_NOISE_FRACTION: f64 = 0.1;

    /// Sets `s`'s tolerance (and noise fraction) to this.
    pub fn apply(self, s: &mut prt_core::bake::SolveSettings) {
        match self {
            SolverTolerance::Auto => {
                s.tolerance = 1e-6;
                s.noise_fraction = Some(Self::AUTO_NOISE_FRACTION);
            }
            SolverTolerance::Fixed(t) => {
                s.tolerance = t;
                s.noise_fraction = None;
            }
        }
    }
}

impl std::fmt::Display for SolverTolerance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolverTolerance::Auto => f.write_str("auto"),
            SolverTolerance::Fixed(t) => write!(f, "{t}"),
        }
    }
}

/// Parses `--solver-tolerance`: `auto` or a positive number.
pub fn parse_solver_tolerance(s: &str) -> Result<SolverTolerance, String> {
    if s == "auto" {
        return Ok(SolverTolerance::Auto);
    }
    match s.parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 => Ok(SolverTolerance::Fixed(t)),
        _ => Err("a positive number or auto".into()),
    }
}

/// `--bounces` as it parses back.
pub fn bounces_text(b: Bounces) -> String {
    match b {
        Bounces::Auto => "auto".into(),
        Bounces::Fixed(n) => n.to_string(),
    }
}

/// Parses `--shard I/N`.
pub fn parse_shard(s: &str) -> Result<bake::Shard, String> {
    let bad = || "expected I/N with 0 <= I < N, e.g. 2/8".to_string();
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    bake::Shard::new(i, n).map_err(|_| bad())
}

/// Arguments of `prtbake bake` (and the recorded bake a `prtbake merge` replays).
#[derive(Debug, Args)]
#[command(
    about = "Bake per-vertex SH transfer (diffuse vectors, optional glossy matrices) of a mesh",
    after_help = "Examples:\n  prtbake bake bunny.obj --probe sky.exr -o bunny_prt.json\n  \
        prtbake bake armadillo.off --probe studio.exr --convention blender --bands auto \\\n      \
        --transfer interreflected --albedo 0.8,0.6,0.5 --target-error 1e-3 --report report.json\n  \
        prtbake bake room.obj --probe sky.exr -o room.json --glossy --samples 1024 --seed 7\n  \
        prtbake bake hero.usdc --probe sky.exr -o hero_prt.usda            # override layer\n  \
        prtbake bake hero.usdc --prim /World/Hero --probe sky.exr -o hero_flat.usda --flatten\n  \
        prtbake bake cow.off --probe sky.exr --shard 2/4 -o cow_2.prtshard   # farm: shard 2 of 4\n  \
        prtbake merge cow_0.prtshard cow_1.prtshard cow_2.prtshard cow_3.prtshard -o cow.usda\n  \
        prtbake --json bake hero.usdc --probe sky.hdr -o hero_prt.usda 2> log.jsonl   # for wrappers\n\n\
        Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, \
        5 output not writable, 130 interrupted (nothing partial left).",
    mut_arg("layout", |a| a.help("Probe layout (as for `prtbake project`)")),
    mut_arg("convention", |a| a.help("Lat-long convention of the probe")),
    mut_arg("bad_pixels", |a| a.help("NaN/Inf probe texels: reject, zero or clamp"))
)]
pub struct BakeArgs {
    /// The asset: USD (.usd, .usda, .usdc, .usdz: every Mesh prim under the default prim), or a
    /// mesh (.obj, .off, .ply).
    pub asset: PathBuf,
    /// USD: bake the Mesh prims at or under this prim path instead of the default prim.
    #[arg(long)]
    pub prim: Option<String>,
    /// USD output: write a self-contained stage (geometry and primvars) instead of an override
    /// layer that sublayers the asset. Always on for non-USD assets.
    #[arg(long)]
    pub flatten: bool,
    /// The light probe (OpenEXR or Radiance .hdr; more formats with the `oiio` feature): chooses `--bands auto` and lights the exit radiance
    /// written next to the transfer.
    #[arg(long)]
    pub probe: PathBuf,
    #[command(flatten)]
    pub probe_args: ProbeArgs,
    /// Output file, by extension: .usda (USD primvars as text), .usdc or .usd (binary USD),
    /// .json, or .glb/.gltf (glTF 2.0, the transfer as _PRT_T* attributes, 1-4 bands; written
    /// atomically).
    #[arg(short, long)]
    pub output: PathBuf,
    /// SH bands, or `auto`: the smallest count whose irradiance truncation error for this probe
    /// is at most --bands-error.
    #[arg(long, default_value = "4", value_parser = parse_bands)]
    pub bands: BandsArg,
    /// Relative L2 irradiance error target of `--bands auto`.
    #[arg(long, default_value_t = 0.01)]
    pub bands_error: f64,
    #[arg(long, value_enum, default_value = "interreflected")]
    pub transfer: TransferArg,
    /// Also bake glossy transfer matrices (n² x n² per point).
    #[arg(long)]
    pub glossy: bool,
    /// Albedo for every prim, grey `R` or `R,G,B` in [0, 1], overriding the asset's. Without it
    /// each prim takes its bound material's UsdPreviewSurface diffuseColor (constant or
    /// texture), else its displayColor, else 0.8. Grey gives scalar transfer, RGB gives RGB.
    #[arg(long, value_parser = parse_albedo)]
    pub albedo: Option<AlbedoArg>,
    /// Samples per point (cosine-weighted, scrambled Sobol).
    #[arg(long, conflicts_with = "target_error")]
    pub samples: Option<usize>,
    /// Adaptive sampling: double the samples of a point until its transfer's standard error is at
    /// most this (up to --max-samples).
    #[arg(long)]
    pub target_error: Option<f64>,
    /// Cap of adaptive sampling.
    #[arg(long, default_value_t = 16384)]
    pub max_samples: usize,
    /// Interreflection bounces: a number, or `auto` (solve to --solver-tolerance).
    #[arg(long, default_value = "auto", value_parser = parse_bounces)]
    pub bounces: Bounces,
    /// Tolerance of the interreflection solve: relative to the largest direct transfer, or
    /// `auto` (1e-6, loosened to 10% of the direct transfer's noise where that is larger: the
    /// solve's rigorous max-norm error bound then adds at most 0.5% to the bake's RMS error).
    #[arg(long, default_value = "auto", value_parser = parse_solver_tolerance)]
    pub solver_tolerance: SolverTolerance,
    /// Seed of the sample scrambles (same inputs and seed: bit-identical output).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Hidden gather points on triangles too coarse for the bounces that land on them (`auto`),
    /// or none (`off`: every bounce hit interpolates its triangle's corners).
    #[arg(long, value_enum, default_value = "auto")]
    pub gather_refine: GatherRefineArg,
    /// Gather refinement splits a triangle while its longest edge exceeds this times the
    /// harmonic-mean distance to what it sees.
    #[arg(long, default_value_t = 0.5)]
    pub gather_edge_ratio: f64,
    /// Levels of gather refinement at most (each halves the edges; 0..=16).
    #[arg(long, default_value_t = 7)]
    pub gather_max_depth: u32,
    /// With --target-error: rounds at most that deepen the gather refinement (each halves the
    /// edge ratio and doubles the hidden-point budget) where the gather's discretisation, not
    /// noise, is the larger part of the error missing the target; the bake says why it stopped.
    /// 0: none.
    #[arg(long, default_value_t = 3)]
    pub refine_rounds: u32,
    #[arg(long, value_enum, default_value = "obvhs")]
    pub tracer: TracerArg,
    /// Refuse (exit 4, before the bake's rays) a bake the plan expects to need more memory than
    /// this: bytes, or with a unit (`512M`, `8G`, `8GiB`; powers of 1024). Default: the memory
    /// the machine has available when the bake starts.
    #[arg(long, value_name = "SIZE", value_parser = parse_memory_size)]
    pub max_memory: Option<u64>,
    /// Texture-space bake: also bake transfer per texel of a W x H texture (`W` alone: square)
    /// in each mesh's UV set (--uv), written as OpenEXR files beside the USD output and wired
    /// into it as a Material (docs/texture-bakes.md).
    #[arg(long, value_name = "W[xH]", value_parser = parse_texture_size)]
    pub texture_size: Option<TextureSize>,
    /// UV set of a texture bake (and TEXCOORD_0 of a glTF export): the primvar name (`st` reads `primvars:st`; OBJ `vt` and PLY
    /// `s,t` / `u,v` are read as `st`).
    #[arg(long, default_value = "st")]
    pub uv: String,
    /// Texture bakes: texels outside every chart filled from their covered neighbours, this
    /// many texels deep (bilinear lookups at a chart's border then never read an unbaked texel).
    #[arg(long, default_value_t = 2)]
    pub gutter: u32,
    /// Also write the plan and report (settings, timings, rays, error figures) as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Farm bake: compute only shard I of N (the points p with p % N == I) and write it to
    /// `-o NAME.prtshard`; `prtbake merge` combines the N shards into the output a single
    /// process writes, bit for bit.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<bake::Shard>,
}

impl BakeArgs {
    /// Parses a `prtbake bake` command line without the binary and subcommand names (a
    /// recorded bake replayed by a merge, the bake a benchmark runs).
    pub fn parse_line<S: AsRef<str>>(line: &[S]) -> Result<BakeArgs, clap::Error> {
        #[derive(clap::Parser)]
        #[command(no_binary_name = true)]
        struct Line {
            #[command(flatten)]
            bake: BakeArgs,
        }
        <Line as clap::Parser>::try_parse_from(line.iter().map(|a| a.as_ref())).map(|l| l.bake)
    }

    /// The canonical `prtbake bake` arguments that decide the output (not `-o`, `--shard`,
    /// `--report`), for a shard file to record and a merge to replay. Floats print in Rust's
    /// shortest round-trip form, so they parse back to the same bits. `BakeArgs` is destructured
    /// without `..`: a new bake flag does not compile until it is replayed here (or listed as
    /// output-only).
    pub fn replay(&self) -> Vec<String> {
        fn name<T: ValueEnum>(v: &T) -> String {
            v.to_possible_value()
                .map(|p| p.get_name().to_string())
                .unwrap_or_default()
        }
        let BakeArgs {
            asset,
            prim,
            flatten,
            probe,
            probe_args:
                ProbeArgs {
                    layout,
                    latlong:
                        LatLongProbeArgs {
                            convention,
                            bad_pixels,
                        },
                },
            output: _,
            bands,
            bands_error,
            transfer,
            glossy,
            albedo,
            samples,
            target_error,
            max_samples,
            bounces,
            solver_tolerance,
            seed,
            gather_refine,
            gather_edge_ratio,
            gather_max_depth,
            refine_rounds,
            tracer,
            max_memory: _,
            texture_size,
            uv,
            gutter,
            report: _,
            shard: _,
        } = self;
        let mut v = vec![asset.display().to_string()];
        let mut opt = |k: &str, x: String| {
            v.push(k.to_string());
            v.push(x);
        };
        if let Some(p) = prim {
            opt("--prim", p.clone());
        }
        opt("--probe", probe.display().to_string());
        opt("--layout", name(layout));
        opt("--convention", name(convention));
        opt("--bad-pixels", bad_pixels.to_string());
        opt("--bands", bands.to_string());
        opt("--bands-error", bands_error.to_string());
        opt("--transfer", name(transfer));
        if let Some(x) = albedo {
            opt("--albedo", x.to_string());
        }
        if let Some(n) = samples {
            opt("--samples", n.to_string());
        }
        if let Some(t) = target_error {
            opt("--target-error", t.to_string());
        }
        opt("--max-samples", max_samples.to_string());
        opt("--bounces", bounces_text(*bounces));
        opt("--solver-tolerance", solver_tolerance.to_string());
        opt("--seed", seed.to_string());
        opt("--gather-refine", name(gather_refine));
        opt("--gather-edge-ratio", gather_edge_ratio.to_string());
        opt("--gather-max-depth", gather_max_depth.to_string());
        opt("--refine-rounds", refine_rounds.to_string());
        opt("--tracer", name(tracer));
        if let Some(t) = texture_size {
            opt("--texture-size", t.to_string());
        }
        opt("--uv", uv.clone());
        opt("--gutter", gutter.to_string());
        if *flatten {
            v.push("--flatten".into());
        }
        if *glossy {
            v.push("--glossy".into());
        }
        v
    }
}

/// `--texture-size`: a texture's size in texels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextureSize {
    pub width: u32,
    pub height: u32,
}

impl std::fmt::Display for TextureSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// `--texture-size W[xH]`: each side in 1..=16384, at most 2^28 texels (the limits of
/// `prt_core::texture`), checked before anything is read or allocated.
pub fn parse_texture_size(s: &str) -> Result<TextureSize, String> {
    let side = |x: &str| -> Result<u32, String> {
        x.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{s}` is not a texture size (W or WxH, e.g. 512 or 1024x512)"))
    };
    let (w, h) = match s.split_once(['x', 'X']) {
        Some((w, h)) => (side(w)?, side(h)?),
        None => {
            let w = side(s)?;
            (w, w)
        }
    };
    prt_core::texture::texel_count(w, h).map_err(|e| format!("`{s}`: {e}"))?;
    Ok(TextureSize {
        width: w,
        height: h,
    })
}

/// `--max-memory`: bytes, or a number with K, M, G or T (optionally followed by `B` or `iB`),
/// all powers of 1024.
pub fn parse_memory_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let cut = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(cut);
    let x: f64 = num
        .parse()
        .map_err(|_| format!("`{s}` is not a size (e.g. 8G, 512M, 1073741824)"))?;
    let k = match unit
        .trim()
        .to_ascii_uppercase()
        .trim_end_matches("IB")
        .trim_end_matches('B')
    {
        "" => 1u64,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("`{s}`: unknown unit (K, M, G or T)")),
    };
    let bytes = x * k as f64;
    if !(bytes.is_finite() && bytes >= 1.0) || bytes > u64::MAX as f64 {
        return Err(format!("`{s}` is not a positive size"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solver_tolerance_is_auto_or_positive_and_prints_back() {
        assert_eq!(parse_solver_tolerance("auto"), Ok(SolverTolerance::Auto));
        assert_eq!(
            parse_solver_tolerance("1e-4"),
            Ok(SolverTolerance::Fixed(1e-4))
        );
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(parse_solver_tolerance(bad).is_err(), "{bad}");
        }
        for t in [SolverTolerance::Auto, SolverTolerance::Fixed(2.5e-7)] {
            assert_eq!(parse_solver_tolerance(&t.to_string()), Ok(t));
        }
        let mut s = prt_core::bake::SolveSettings::default();
        SolverTolerance::Auto.apply(&mut s);
        assert_eq!((s.tolerance, s.noise_fraction), (1e-6, Some(0.1)));
        SolverTolerance::Fixed(1e-3).apply(&mut s);
        assert_eq!((s.tolerance, s.noise_fraction), (1e-3, None));
    }

    #[test]
    fn texture_sizes_are_w_or_wxh_within_the_limits() {
        let t = |w, h| TextureSize {
            width: w,
            height: h,
        };
        assert_eq!(parse_texture_size("512"), Ok(t(512, 512)));
        assert_eq!(parse_texture_size("1024x256"), Ok(t(1024, 256)));
        assert_eq!(parse_texture_size("16384X16384"), Ok(t(16384, 16384)));
        for bad in ["0", "0x4", "4x0", "16385", "x", "-3", "1e3", "4x4x4"] {
            assert!(parse_texture_size(bad).is_err(), "{bad}");
        }
        assert_eq!(
            parse_texture_size(&t(640, 480).to_string()),
            Ok(t(640, 480))
        );
    }

    #[test]
    fn memory_sizes_parse_in_powers_of_1024() {
        assert_eq!(parse_memory_size("1073741824"), Ok(1 << 30));
        assert_eq!(parse_memory_size("8G"), Ok(8 << 30));
        assert_eq!(parse_memory_size("8GiB"), Ok(8 << 30));
        assert_eq!(parse_memory_size("8gb"), Ok(8 << 30));
        assert_eq!(parse_memory_size("512M"), Ok(512 << 20));
        assert_eq!(parse_memory_size("1.5K"), Ok(1536));
        for bad in ["", "G", "8X", "-1G", "0", "nan"] {
            assert!(parse_memory_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn value_parsers_accept_the_documented_syntax_and_print_it_back() {
        assert_eq!(parse_bands("auto"), Ok(BandsArg::Auto));
        assert_eq!(parse_bands("7"), Ok(BandsArg::Fixed(7)));
        assert!(parse_bands("x").is_err() && parse_bands("-1").is_err());
        for s in ["auto", "7"] {
            assert_eq!(parse_bands(s).unwrap().to_string(), s);
        }
        assert_eq!(parse_albedo("0.8"), Ok(AlbedoArg([0.8; 3])));
        assert_eq!(
            parse_albedo(" 0.1, 0.2 ,0.3"),
            Ok(AlbedoArg([0.1, 0.2, 0.3]))
        );
        for bad in ["", "a", "0.1,0.2", "1.5", "-0.1,0,0"] {
            assert!(parse_albedo(bad).is_err(), "{bad}");
        }
        for a in [[0.8; 3], [0.1, 0.2, 0.3], [1.0 / 3.0, 0.0, 1.0]] {
            assert_eq!(parse_albedo(&AlbedoArg(a).to_string()), Ok(AlbedoArg(a)));
        }
        assert_eq!(parse_bounces("auto"), Ok(Bounces::Auto));
        assert_eq!(parse_bounces("3"), Ok(Bounces::Fixed(3)));
        assert!(parse_bounces("three").is_err());
        assert_eq!(bounces_text(Bounces::Fixed(3)), "3");
        assert_eq!(parse_shard(" 2/ 8"), Ok(bake::Shard::new(2, 8).unwrap()));
        for bad in ["3/3", "1", "a/b", "0/0", "-1/2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
