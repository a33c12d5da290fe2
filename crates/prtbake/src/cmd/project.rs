//! `prtbake project`: a probe's SH coefficients (`c_lm = ∫ L(ω) y_lm(ω) dω`, by the midpoint
//! rule over texels weighted by their solid angle), optionally windowed and converted to
//! irradiance `E_lm = A_l c_lm` (Ramamoorthi & Hanrahan 2001), and pictures of the
//! reconstruction `Σ c_lm y_lm`.

use crate::args::{Layout, ProbeArgs};
use crate::draw::encode::{write_exr, write_png};
use crate::draw::font::draw_labels;
use crate::draw::image::{resample, Rgb8};
use crate::draw::tone::ToneMap;
use crate::error::CliError;
use crate::log;
use crate::probe::{project_layout, read_layout, BASIS, FRAME};
use clap::{Args, ValueEnum};
use prt_core::envmap::{self, LatLongConvention};
use prt_core::sh::{self, dering, expansion, window, zonal};
use prt_io::output::write_atomic;
use prt_io::probe::{self, Image, PixelReport};
use serde::Serialize;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Windows for `--window`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowArg {
    None,
    Hann,
    Lanczos,
    Sinc4,
    /// The widest Gaussian window that makes the reconstruction non-negative everywhere
    /// (untouched if it already is).
    Auto,
}

/// Arguments of `prtbake project`.
#[derive(Debug, Args)]
#[command(
    about = "Project a light probe onto SH and print the coefficients (RGB) with per-band energy",
    after_help = "Examples:\n  prtbake project probe.exr --bands 3\n  \
        prtbake project studio.exr --bands 9 --convention blender --window auto --json -o sh.json\n  \
        prtbake project cube.exr --layout cube --bands 5 --irradiance\n  \
        prtbake project courtyard.exr --convention blender --bands 3 --reconstruct sh3.exr --png sh3.png\n  \
        prtbake project courtyard.exr --convention blender --reconstruct-all strip.png\n  \
        prtbake project sky.hdr --bands 3 --json > sh.json    # JSON coefficients on stdout, JSON logs on stderr\n\n\
        --json (global): the coefficients as JSON on stdout instead of the table.\n\
        Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, \
        5 output not writable, 130 interrupted (nothing partial left).",
    mut_arg("convention", |a| a.help("Lat-long convention")),
    // Listed after -o, before --reconstruct, where this help always showed it (display order
    // ties are broken by name).
    mut_arg("bad_pixels", |a| a
        .help("NaN/Inf texels: reject (error), zero, or clamp. Negative texels are always set to 0 and counted")
        .display_order(8))
)]
pub struct ProjectArgs {
    /// The probe image (OpenEXR or Radiance .hdr; with the `oiio` feature any format OpenImageIO reads), or for
    /// `--layout cube` a pattern with `{face}` naming six files.
    pub probe: PathBuf,
    /// Number of SH bands n (l = 0..n-1, n² coefficients).
    #[arg(long, default_value_t = 3)]
    pub bands: usize,
    #[command(flatten)]
    pub probe_args: ProbeArgs,
    /// Window applied to the coefficients.
    #[arg(long, value_enum, default_value = "none")]
    pub window: WindowArg,
    /// Window width in bands for hann/lanczos/sinc4 (default: bands + 1, which keeps every band
    /// partly).
    #[arg(long)]
    pub window_width: Option<f64>,
    /// Output irradiance E_lm = A_l L_lm (Ramamoorthi-Hanrahan) instead of radiance.
    #[arg(long)]
    pub irradiance: bool,
    /// Write the JSON result to this file (atomically) as well.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Write the reconstruction of the (windowed) coefficients as an OpenEXR lat-long image of
    /// the input's size and convention (lat-long input only).
    #[arg(long, value_name = "OUT.exr")]
    pub reconstruct: Option<PathBuf>,
    /// Write the reconstruction tone-mapped to an sRGB PNG (exposure keyed on the input's mean
    /// luminance; negative lobes, i.e. ringing, in magenta).
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
    /// Write a PNG strip: the input beside its reconstructions with 1 to 6 bands (windowed as
    /// --window says, per band count), one exposure for all panels, negative lobes in magenta.
    #[arg(long, value_name = "OUT.png")]
    pub reconstruct_all: Option<PathBuf>,
    /// Width in pixels of each --reconstruct-all panel (height: half of it).
    #[arg(long, default_value_t = 256, value_name = "PIXELS")]
    pub panel_width: usize,
    /// Also give the coefficients in an engine's layout (docs/runtime.md): `threejs`
    /// (SphericalHarmonics3.coefficients) or `unity` (unity_SHAr..unity_SHC), 3 bands of
    /// radiance; `raw` (default) is prtbake's own.
    #[arg(long, value_enum, default_value = "raw")]
    pub format: EngineFormat,
    /// Mirror the light through x = 0 first (Unity's importers negate x of right-handed assets).
    #[arg(long)]
    pub mirror_x: bool,
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EngineFormat {
    Raw,
    Threejs,
    Unity,
}

#[derive(Serialize)]
struct Coefficient {
    index: usize,
    l: usize,
    m: i64,
    rgb: [f64; 3],
}

#[derive(Serialize)]
struct WindowInfo {
    kind: WindowArg,
    width: Option<f64>,
    /// For `auto`: minimum of the reconstruction per channel before and after, and what it cost.
    #[serde(skip_serializing_if = "Option::is_none")]
    min_before: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min_after: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    irradiance_loss: Option<[f64; 3]>,
}

#[derive(Serialize)]
struct ProjectResult {
    tool: &'static str,
    version: &'static str,
    probe: String,
    width: usize,
    height: usize,
    layout: Layout,
    convention: String,
    bands: usize,
    basis: &'static str,
    frame: &'static str,
    quantity: &'static str,
    window: WindowInfo,
    pixels: PixelReport,
    seconds: f64,
    coefficients: Vec<Coefficient>,
    band_energy: Vec<[f64; 3]>,
    /// `--format threejs|unity`: the coefficients in that engine's layout.
    #[serde(skip_serializing_if = "Option::is_none")]
    engine: Option<serde_json::Value>,
}

/// `prtbake project`.
pub fn run(a: &ProjectArgs) -> Result<(), CliError> {
    check_picture_args(a)?;
    let mut img = read_layout(&a.probe, a.probe_args.layout)?;
    let mut res = project_image(&a.probe, &mut img, a)?;
    res.engine = engine_layout(a, &res)?;
    emit(&res, log::json(), a.output.as_deref())?;
    write_pictures(a, &img, &res)
}

fn project_image(path: &Path, img: &mut Image, a: &ProjectArgs) -> Result<ProjectResult, CliError> {
    if a.bands == 0 || a.bands > 1000 {
        return Err(CliError::Usage(format!(
            "--bands {} must be in 1..=1000",
            a.bands
        )));
    }
    let t0 = std::time::Instant::now();
    let pixels = probe::sanitize(path, img, a.probe_args.bad_pixels())?;
    let sh_err = |e: sh::ShError| CliError::data(path, e);
    let (mut coeffs, convention) = project_layout(
        path,
        a.bands,
        img,
        a.probe_args.layout,
        a.probe_args.convention(),
    )?;
    let info = window_coeffs(
        path,
        &mut coeffs,
        a.window,
        a.window_width,
        a.bands,
        a.irradiance,
    )?;
    let band_energy = expansion::band_energy_rgb(&coeffs).map_err(sh_err)?;
    let coefficients = coeffs
        .iter()
        .enumerate()
        .map(|(i, &rgb)| {
            let (l, m) = sh::lm_of_index(i);
            Coefficient {
                index: i,
                l,
                m,
                rgb,
            }
        })
        .collect();
    Ok(ProjectResult {
        tool: "prtbake",
        version: env!("CARGO_PKG_VERSION"),
        probe: path.display().to_string(),
        width: img.width,
        height: img.height,
        layout: a.probe_args.layout,
        convention,
        bands: a.bands,
        basis: BASIS,
        frame: FRAME,
        quantity: if a.irradiance {
            "irradiance"
        } else {
            "radiance"
        },
        window: info,
        pixels,
        seconds: t0.elapsed().as_secs_f64(),
        coefficients,
        band_energy,
        engine: None,
    })
}

/// Applies `window` to `coeffs` (`bands` bands) and, with `irradiance`, converts radiance to
/// irradiance (before an `auto` window, which deringing the output quantity needs; after the
/// others).
fn window_coeffs(
    path: &Path,
    coeffs: &mut Vec<[f64; 3]>,
    window: WindowArg,
    window_width: Option<f64>,
    bands: usize,
    irradiance: bool,
) -> Result<WindowInfo, CliError> {
    let sh_err = |e: sh::ShError| CliError::data(path, e);
    let mut info = WindowInfo {
        kind: window,
        width: None,
        min_before: None,
        min_after: None,
        irradiance_loss: None,
    };
    let width = window_width.unwrap_or(bands as f64 + 1.0);
    let fixed =
        |w: window::Window, c: &mut Vec<[f64; 3]>| window::apply_window_rgb(w, c).map_err(sh_err);
    match window {
        WindowArg::None => {}
        WindowArg::Hann => {
            fixed(window::Window::Hann { width }, coeffs)?;
            info.width = Some(width);
        }
        WindowArg::Lanczos => {
            fixed(window::Window::Lanczos { width }, coeffs)?;
            info.width = Some(width);
        }
        WindowArg::Sinc4 => {
            fixed(window::Window::Sinc4 { width }, coeffs)?;
            info.width = Some(width);
        }
        WindowArg::Auto => {
            // Dering the quantity that is output: irradiance rings far less than radiance.
            if irradiance {
                *coeffs = zonal::irradiance_rgb(coeffs).map_err(sh_err)?;
            }
            let r =
                dering::dering_rgb(coeffs, &dering::DeringOptions::default()).map_err(sh_err)?;
            info.width = r.window.width();
            info.min_before = Some(r.min_before);
            info.min_after = Some(r.min_after);
            info.irradiance_loss = Some(r.irradiance_loss());
        }
    }
    if irradiance && window != WindowArg::Auto {
        *coeffs = zonal::irradiance_rgb(coeffs).map_err(sh_err)?;
    }
    Ok(info)
}

/// Band counts of the `--reconstruct-all` strip.
pub const STRIP_BANDS: std::ops::RangeInclusive<usize> = 1..=6;

/// The picture options make sense together (checked before any work is done).
/// The coefficients in `--format`'s layout (`prt_runtime::engines`), `--mirror-x` applied.
fn engine_layout(
    a: &ProjectArgs,
    res: &ProjectResult,
) -> Result<Option<serde_json::Value>, CliError> {
    use prt_runtime::engines::{mirror_x, to_threejs, to_unity};
    let mut light: Vec<[f64; 3]> = res.coefficients.iter().map(|c| c.rgb).collect();
    if a.mirror_x {
        light = mirror_x(&light);
    }
    let bad = |e: prt_runtime::engines::ConvertError| CliError::Internal(e.to_string());
    Ok(match a.format {
        EngineFormat::Raw if a.mirror_x => Some(serde_json::json!({ "raw": light })),
        EngineFormat::Raw => None,
        EngineFormat::Threejs => Some(serde_json::json!({
            "threejs": { "SphericalHarmonics3.coefficients": to_threejs(&light).map_err(bad)? }
        })),
        EngineFormat::Unity => {
            let u = to_unity(&light).map_err(bad)?;
            Some(serde_json::json!({ "unity": {
                "unity_SHAr": u.sh_a[0], "unity_SHAg": u.sh_a[1], "unity_SHAb": u.sh_a[2],
                "unity_SHBr": u.sh_b[0], "unity_SHBg": u.sh_b[1], "unity_SHBb": u.sh_b[2],
                "unity_SHC": u.sh_c,
            }}))
        }
    })
}

fn check_picture_args(a: &ProjectArgs) -> Result<(), CliError> {
    if a.format != EngineFormat::Raw && (a.bands != 3 || a.irradiance) {
        return Err(CliError::Usage(format!(
            "--format {:?}: engines take 3 bands of radiance (--bands 3, no --irradiance); got --bands {}{}",
            a.format,
            a.bands,
            if a.irradiance { " --irradiance" } else { "" }
        )
        .to_lowercase()));
    }
    let any = a.reconstruct.is_some() || a.png.is_some() || a.reconstruct_all.is_some();
    if any && a.probe_args.layout != Layout::Latlong {
        return Err(CliError::Usage(
            "--reconstruct, --png and --reconstruct-all draw lat-long images: they need --layout latlong".into(),
        ));
    }
    if a.reconstruct_all.is_some() && a.irradiance {
        return Err(CliError::Usage(
            "--reconstruct-all shows radiance beside the probe: drop --irradiance (or use --reconstruct)".into(),
        ));
    }
    if !(8..=4096).contains(&a.panel_width) || a.panel_width % 2 != 0 {
        return Err(CliError::Usage(format!(
            "--panel-width {} must be even and in 8..=4096",
            a.panel_width
        )));
    }
    Ok(())
}

/// `--reconstruct`, `--png`, `--reconstruct-all`. `img` is the sanitised probe, `res` its result.
fn write_pictures(a: &ProjectArgs, img: &Image, res: &ProjectResult) -> Result<(), CliError> {
    let conv = a.probe_args.convention().convention();
    let mut tone = ToneMap::from_latlong(&img.pixels, img.width, img.height);
    if a.irradiance {
        // The mean of irradiance is A_0 = π times that of radiance: expose for what is drawn.
        tone = tone.with_key(PI * tone.key_luminance);
    }
    let mut wrote = Vec::new();
    if a.reconstruct.is_some() || a.png.is_some() {
        let coeffs: Vec<[f64; 3]> = res.coefficients.iter().map(|c| c.rgb).collect();
        let rec = envmap::reconstruct_latlong(&coeffs, img.width, img.height, conv)
            .map_err(|e| CliError::data(&a.probe, e))?;
        if let Some(p) = &a.reconstruct {
            write_exr(p, img.width, img.height, &rec)?;
            wrote.push(p);
        }
        if let Some(p) = &a.png {
            write_png(
                p,
                &Rgb8 {
                    width: img.width,
                    height: img.height,
                    data: tone.map_image(&rec),
                },
            )?;
            wrote.push(p);
        }
    }
    if let Some(p) = &a.reconstruct_all {
        let strip = reconstruction_strip(a, img, conv, &tone)?;
        write_png(p, &strip)?;
        wrote.push(p);
    }
    for p in wrote {
        log::wrote(p, true);
    }
    Ok(())
}

/// The figure of `--reconstruct-all`: the probe, then its reconstructions with
/// [`STRIP_BANDS`] bands, all at `panel_width x panel_width/2` with one exposure, labelled.
fn reconstruction_strip(
    a: &ProjectArgs,
    img: &Image,
    conv: LatLongConvention,
    tone: &ToneMap,
) -> Result<Rgb8, CliError> {
    let sh_err = |e: sh::ShError| CliError::data(&a.probe, e);
    let (pw, ph) = (a.panel_width, a.panel_width / 2);
    let top = *STRIP_BANDS.end();
    // The n-band projection is the first n² coefficients of any longer one (orthogonality).
    let all =
        envmap::project_latlong(top, &img.pixels, img.width, img.height, conv).map_err(sh_err)?;
    let mut panels = vec![(
        "original".to_string(),
        tone.map_image(&resample(&img.pixels, img.width, img.height, pw, ph)),
    )];
    for n in STRIP_BANDS {
        let mut c = all[..n * n].to_vec();
        window_coeffs(&a.probe, &mut c, a.window, a.window_width, n, false)?;
        let rec = envmap::reconstruct_latlong(&c, pw, ph, conv).map_err(sh_err)?;
        let label = if n == 1 {
            "1 band (l = 0)".to_string()
        } else {
            format!("{n} bands (l <= {})", n - 1)
        };
        panels.push((label, tone.map_image(&rec)));
    }
    let (gap, head, foot) = (6, 22, 20);
    let width = panels.len() * (pw + gap) + gap;
    let height = head + ph + foot;
    let mut out = Rgb8::filled(width, height, [255; 3]);
    let mut labels = Vec::new();
    for (k, (label, px)) in panels.iter().enumerate() {
        let x = gap + k * (pw + gap);
        out.blit(px, pw, ph, x, head);
        labels.push((x as i32, 4, label.clone()));
    }
    let window = match a.window {
        WindowArg::None => "no window".to_string(),
        w => format!("window {w:?}").to_lowercase(),
    };
    labels.push((
        gap as i32,
        (head + ph + 3) as i32,
        format!(
            "{}: SH reconstructions, {window}; one exposure (key: mean luminance {:.4}); magenta = negative (ringing)",
            a.probe.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
            tone.key_luminance
        ),
    ));
    draw_labels(&mut out, &labels, 15.0).map_err(CliError::Internal)?;
    Ok(out)
}

fn emit(res: &ProjectResult, json: bool, out: Option<&Path>) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(res).map_err(|e| CliError::Internal(e.to_string()))?;
    if let Some(p) = out {
        write_atomic(p, format!("{text}\n").as_bytes())?;
        log::wrote(p, false);
    }
    if json {
        println!("{text}");
        return Ok(());
    }
    println!(
        "{}: {}x{} {:?} ({}), {} bands, {}{}",
        res.probe,
        res.width,
        res.height,
        res.layout,
        res.convention,
        res.bands,
        res.quantity,
        match res.window.width {
            Some(w) => format!(", window {:?} width {w:.4}", res.window.kind),
            None if res.window.kind == WindowArg::Auto =>
                ", window auto: none needed (no ringing)".into(),
            None => String::new(),
        }
    );
    println!("basis: {BASIS}; frame: {FRAME}");
    if res.pixels.non_finite + res.pixels.negative > 0 {
        println!(
            "bad texel channels: {} non-finite, {} negative (set to 0)",
            res.pixels.non_finite, res.pixels.negative
        );
    }
    if let (Some(b), Some(a), Some(loss)) = (
        res.window.min_before,
        res.window.min_after,
        res.window.irradiance_loss,
    ) {
        println!(
            "dering: min before {:.4e} {:.4e} {:.4e}, after {:.4e} {:.4e} {:.4e}; irradiance loss along the dominant direction {:.2}% {:.2}% {:.2}%",
            b[0], b[1], b[2], a[0], a[1], a[2], 100.0 * loss[0], 100.0 * loss[1], 100.0 * loss[2]
        );
    }
    println!(
        "{:>5} {:>4} {:>5} {:>14} {:>14} {:>14}",
        "index", "l", "m", "R", "G", "B"
    );
    for c in &res.coefficients {
        println!(
            "{:>5} {:>4} {:>5} {:>14.6e} {:>14.6e} {:>14.6e}",
            c.index, c.l, c.m, c.rgb[0], c.rgb[1], c.rgb[2]
        );
    }
    println!("per-band energy (sum over m of c_lm^2):");
    for (l, e) in res.band_energy.iter().enumerate() {
        println!("{:>5} {:>14.6e} {:>14.6e} {:>14.6e}", l, e[0], e[1], e[2]);
    }
    if let Some(e) = &res.engine {
        println!("{e}");
    }
    println!("projected in {:.3} s", res.seconds);
    Ok(())
}
