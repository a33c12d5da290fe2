//! `prtbake render`: relit previews of baked transfer (the run-time half of PRT, see
//! [`prt_core::preview`] for the shading formulas and the camera).
//!
//! Outputs: a tone-mapped sRGB PNG and optionally a linear OpenEXR (`R`, `G`, `B` radiance and
//! `A` coverage, 32-bit float, lossless). Several baked inputs give side-by-side panels of
//! `--width x --height` each, with one shared exposure. PNG layout: a white label bar of
//! [`LABEL_BAR`] pixels on top (unless `--no-labels`), the panels left to right below it, and
//! for `--show error` a colour bar at the right ([`COLOUR_BAR`] pixels). The EXR holds the panels
//! only (`n·W x H`): PNG pixel `(x, y + bar)` is the tone map of EXR pixel `(x, y)`.
//!
//! Tone map: [`crate::draw::tone::ToneMap`] keyed on the probe's mean luminance (the same for every
//! panel and every light rotation), times `2^EV` (`--exposure EV`).
//!
//! Transfer source (`--transfer-source`, [`crate::baked`]): by default (`auto`) a prim of a
//! texture bake shades from its per-texel transfer (the multi-channel EXR its
//! `material:binding:prtbake` names, looked up bilinearly at the interpolated UV, see
//! [`prt_core::preview`]), every other prim from its primvars; `texture` requires the textures,
//! `primvars` ignores them. `--show error` reads the error of the same source (the texture's
//! `error` channel). The log says which source every prim used.
//!
//! Background of missed rays: the probe itself (bilinear lookup at `Rᵀ d`, lat-long probes) by
//! default, or `--background sh`, the rotated SH reconstruction the objects are lit with (the
//! only choice for other probe layouts), or `black`. `--show error` uses a dark grey.

use crate::args::{Layout, ProbeArgs};
use crate::baked::{BakedInput, TransferSource};
use crate::draw::encode::{encode_exr_rgba, encode_png};
use crate::draw::font::draw_labels;
use crate::draw::heat::{colour_bar, heat};
use crate::draw::image::Rgb8;
use crate::draw::tone::{luminance, ToneMap};
use crate::error::CliError;
use crate::log;
use crate::probe::{project_layout, read_layout};
use crate::view_args::{parse_camera, parse_rotations, UpArg};
use clap::{Args, ValueEnum};
use prt_core::preview::{self, Background, Camera, Lens, Look, Orbit, Quantity, Up};
use prt_core::sh::ShRotation;
use prt_core::tracer::{ObvhsTracer, Triangles};
use prt_io::output::write_atomic;
use prt_io::probe::{self, Image};
use std::path::{Path, PathBuf};

/// Height of the PNG's label bar.
pub const LABEL_BAR: usize = 22;
/// Width of the colour bar of `--show error`.
pub const COLOUR_BAR: usize = 120;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Show {
    /// Exit radiance under the (rotated) probe.
    Exit,
    /// The bake's standard error as a heat map: per element (transferError), or per texel (the
    /// `error` channel) for prims shading from their textures.
    Error,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShadingArg {
    /// Diffuse, plus --specular times the glossy term where the bake wrote transfer matrices.
    Auto,
    Diffuse,
    /// The glossy term alone (unweighted).
    Glossy,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackgroundArg {
    /// The probe image, rotated with the light (lat-long only; else the SH reconstruction).
    Probe,
    /// The rotated SH reconstruction of the probe at the bake's band count.
    Sh,
    Black,
}

/// Arguments of `prtbake render`.
#[derive(Debug, Args)]
#[command(
    about = "Render baked transfer relit by a probe (PNG, optional linear EXR); several inputs side by side",
    after_help = "Examples:\n  prtbake render cow_prt.usda --probe courtyard.exr --convention blender -o preview.png --exr preview.exr\n  \
        prtbake render un.usda sh.usda ir.usda --probe sky.exr -o compare.png --rotate-light z:90 --camera 30,20\n  \
        prtbake render cow.json --probe sky.exr -o error.png --show error"
)]
pub struct RenderArgs {
    /// Bake outputs: the .usda/.usdc/.usd layer (flattened or override) or the .json of `prtbake bake`.
    #[arg(required = true, value_name = "BAKED")]
    pub baked: Vec<PathBuf>,
    /// The light probe (projected to each input's band count).
    #[arg(long)]
    pub probe: PathBuf,
    #[command(flatten)]
    pub probe_args: ProbeArgs,
    /// Output PNG (tone-mapped sRGB).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the linear radiance (RGB) and coverage (A) as OpenEXR.
    #[arg(long, value_name = "OUT.exr")]
    pub exr: Option<PathBuf>,
    /// Rotate the lighting (and the background) by DEG degrees about x, y, z or up; repeatable,
    /// applied in the order given.
    #[arg(
        long = "rotate-light",
        value_name = "AXIS:DEG",
        allow_hyphen_values = true
    )]
    pub rotate_light: Vec<String>,
    /// Camera azimuth and elevation in degrees, and distance as a multiple of the auto-framed one.
    #[arg(long, value_name = "AZ,EL[,DIST]", allow_hyphen_values = true)]
    pub camera: Option<String>,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 30.0)]
    pub fov: f64,
    /// Width of each panel in pixels.
    #[arg(long, default_value_t = 480)]
    pub width: usize,
    /// Height of each panel in pixels.
    #[arg(long, default_value_t = 360)]
    pub height: usize,
    /// Anti-aliasing: aa x aa samples per pixel.
    #[arg(long, default_value_t = 2)]
    pub aa: usize,
    #[arg(long, value_enum, default_value = "exit")]
    pub show: Show,
    #[arg(long, value_enum, default_value = "auto")]
    pub shading: ShadingArg,
    /// Exponent s of the normalised Phong lobe (s+1)/2π max(cos, 0)^s of the glossy term. Its
    /// band factors fall like exp(-l²/2s): n bands hold lobes up to about s = n²/2 (sharper
    /// lobes ring, shown in magenta where negative).
    #[arg(long, default_value_t = 8.0)]
    pub glossy_exponent: f64,
    /// Weight of the glossy term in `--shading auto`.
    #[arg(long, default_value_t = 0.25)]
    pub specular: f64,
    /// Exposure adjustment in stops (EV) on top of the automatic exposure.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f64,
    /// The camera's up axis.
    #[arg(long, value_enum, default_value = "auto")]
    pub up: UpArg,
    #[arg(long, value_enum, default_value = "probe")]
    pub background: BackgroundArg,
    /// Where each prim's diffuse transfer comes from: auto (the per-texel textures where the
    /// layer binds them, else the primvars), texture (required), or primvars.
    #[arg(long, value_enum, default_value = "auto")]
    pub transfer_source: TransferSource,
    /// No label bar (the PNG then has the EXR's size).
    #[arg(long)]
    pub no_labels: bool,
    /// Panel label instead of the bake's kind; repeatable, one per BAKED in order.
    #[arg(long, value_name = "TEXT")]
    pub label: Vec<String>,
}

/// Checks an output path: the extension and the existing folder.
fn check_output(p: &Path, ext: &str, flag: &str) -> Result<(), CliError> {
    if prt_io::lowercase_extension(p) != ext {
        return Err(CliError::Usage(format!(
            "{flag} {}: the file name must end in .{ext}",
            p.display()
        )));
    }
    Ok(prt_io::output::check_target(p)?)
}

/// `prtbake render`.
pub fn run(a: &RenderArgs) -> Result<(), CliError> {
    let (az, el, dist) = check_args(a)?;
    // Inputs: the probe, then every baked file (all read before anything is drawn or written).
    let mut img = read_layout(&a.probe, a.probe_args.layout)?;
    let px = probe::sanitize(&a.probe, &mut img, a.probe_args.bad_pixels())?;
    if px.non_finite + px.negative > 0 {
        log::info(&format!(
            "probe: {} non-finite and {} negative texel channels set to 0",
            px.non_finite, px.negative
        ));
    }
    let baked: Vec<BakedInput> = a
        .baked
        .iter()
        .map(|p| BakedInput::read_with(p, a.transfer_source))
        .collect::<Result<_, _>>()?;
    let max_bands = baked.iter().map(|b| b.baked.bands()).max().unwrap_or(1);
    let layout = a.probe_args.layout;
    let probe_sh = project_layout(&a.probe, max_bands, &img, layout, a.probe_args.convention())?.0;
    if a.show == Show::Error {
        if let Some(b) = baked.iter().find(|b| b.baked.error.is_none()) {
            return Err(CliError::data(
                &b.path,
                "--show error: no transferError in this bake",
            ));
        }
    }
    let lighting = Lighting::new(a, &img, &baked, &probe_sh)?;
    let ctx = PanelContext {
        a,
        light: &lighting.light,
        background: lighting.background(a, &img),
        up: lighting.up,
        camera: (az, el, dist),
    };
    let mut panels = Vec::with_capacity(baked.len());
    let mut labels = Vec::with_capacity(baked.len());
    for input in &baked {
        let (panel, what) = ctx.panel(input)?;
        labels.push(a.label.get(labels.len()).cloned().unwrap_or(what));
        panels.push(panel);
    }
    let image = compose(a, &panels, &labels, &baked, &lighting.tone)?;
    write_outputs(a, &image)
}

/// Checks the arguments that need no file, and returns `--camera`'s `(az, el, dist)`.
fn check_args(a: &RenderArgs) -> Result<(f64, f64, f64), CliError> {
    check_output(&a.output, "png", "-o")?;
    if let Some(e) = &a.exr {
        check_output(e, "exr", "--exr")?;
    }
    if a.width == 0 || a.height == 0 || a.width > 8192 || a.height > 8192 {
        return Err(CliError::Usage(format!(
            "--width {} --height {}: each must be in 1..=8192",
            a.width, a.height
        )));
    }
    if a.aa == 0 || a.aa > 8 {
        return Err(CliError::Usage(format!("--aa {}: must be in 1..=8", a.aa)));
    }
    if !(a.fov > 0.0 && a.fov < 170.0) {
        return Err(CliError::Usage(format!(
            "--fov {}: must be in (0, 170) degrees",
            a.fov
        )));
    }
    let non_negative = |x: f64| x.is_finite() && x >= 0.0;
    if !non_negative(a.glossy_exponent) || !non_negative(a.specular) {
        return Err(CliError::Usage(
            "--glossy-exponent and --specular must be finite and >= 0".into(),
        ));
    }
    if !a.exposure.is_finite() {
        return Err(CliError::Usage("--exposure must be finite".into()));
    }
    let camera = parse_camera(a.camera.as_deref())?;
    if !a.label.is_empty() && a.label.len() != a.baked.len() {
        return Err(CliError::Usage(format!(
            "{} --label for {} BAKED inputs: give one per input or none",
            a.label.len(),
            a.baked.len()
        )));
    }
    Ok(camera)
}

/// The probe as every panel is lit: its SH at the largest band count of the inputs, rotated by
/// `--rotate-light`, and the one exposure of all panels.
struct Lighting {
    /// Rotated RGB SH.
    light: Vec<[f64; 3]>,
    /// The light's rotation.
    rotation: glam::DQuat,
    up: Up,
    tone: ToneMap,
}

impl Lighting {
    /// From the probe's SH `probe_sh`, projected to the largest band count of `baked`.
    fn new(
        a: &RenderArgs,
        img: &Image,
        baked: &[BakedInput],
        probe_sh: &[[f64; 3]],
    ) -> Result<Lighting, CliError> {
        let max_bands = baked.iter().map(|b| b.baked.bands()).max().unwrap_or(1);
        let up = match a.up {
            UpArg::Y => Up::Y,
            UpArg::Z => Up::Z,
            UpArg::Auto => baked[0].up,
        };
        let rot = parse_rotations(&a.rotate_light, up).map_err(CliError::Usage)?;
        let rotation =
            ShRotation::from_quat(max_bands, rot).map_err(|e| CliError::Internal(e.to_string()))?;
        let mut light = vec![[0.0; 3]; probe_sh.len()];
        rotation
            .apply_rgb(probe_sh, &mut light)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        // One exposure for every panel: keyed on the probe's mean luminance (rotation-invariant).
        let tone = ToneMap::for_probe(a.probe_args.layout == Layout::Latlong, img, probe_sh);
        let tone = ToneMap {
            exposure: tone.exposure * 2f64.powf(a.exposure),
            ..tone
        };
        let bands_note = if baked.iter().any(|b| b.baked.bands() != max_bands) {
            " (each input lit at its own band count)"
        } else {
            ""
        };
        log::info(&format!(
            "probe {}: {}x{}, projected to {max_bands} bands{bands_note}; light rotation {}; exposure {:.4} (key luminance {:.4}, {:+} EV)",
            a.probe.display(),
            img.width,
            img.height,
            if a.rotate_light.is_empty() { "none".to_string() } else { a.rotate_light.join(" then ") },
            tone.exposure,
            tone.key_luminance,
            a.exposure
        ));
        Ok(Lighting {
            light,
            rotation: rot,
            up,
            tone,
        })
    }

    /// What missed rays see (module docs).
    fn background<'a>(&'a self, a: &RenderArgs, img: &'a Image) -> Background<'a> {
        match (a.show, a.background, a.probe_args.layout) {
            (Show::Error, _, _) => Background::Constant([0.0; 3]),
            (_, BackgroundArg::Black, _) => Background::Constant([0.0; 3]),
            (_, BackgroundArg::Probe, Layout::Latlong) => Background::Probe {
                pixels: &img.pixels,
                width: img.width,
                height: img.height,
                conv: a.probe_args.convention().convention(),
                inverse: glam::DMat3::from_quat(self.rotation.inverse()),
            },
            _ => Background::Sh(&self.light),
        }
    }
}

/// What every panel shares.
struct PanelContext<'a> {
    a: &'a RenderArgs,
    light: &'a [[f64; 3]],
    background: Background<'a>,
    up: Up,
    /// `(az, el, dist)` of `--camera`.
    camera: (f64, f64, f64),
}

impl PanelContext<'_> {
    /// The panel of one input and what it shows (the default label), logged.
    fn panel(&self, input: &BakedInput) -> Result<(preview::Panel, String), CliError> {
        let a = self.a;
        for n in &input.notes {
            log::info(&format!("{}: {n}", input.path.display()));
        }
        let b = &input.baked;
        let tracer = ObvhsTracer::build(Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .map_err(|e| CliError::data(&input.path, e))?;
        let (az, el, dist) = self.camera;
        let orbit = Orbit {
            up: self.up,
            azimuth: az,
            elevation: el,
            distance: dist,
        };
        let lens = Lens {
            fov_deg: a.fov,
            width: a.width,
            height: a.height,
        };
        let cam = Camera::framed(b.bounds(), orbit, lens);
        let nc = b.transfer.coefficients();
        let lit = preview::light(b, &self.light[..nc], a.glossy_exponent)
            .map_err(|e| CliError::data(&input.path, e))?;
        let q = self.quantity(input)?;
        let look = Look {
            lit: &lit,
            quantity: q,
            background: &self.background,
        };
        let panel = preview::render(b, &tracer, &cam, &look, a.aa)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        let cover = panel.alpha.iter().map(|&x| x as f64).sum::<f64>() / panel.alpha.len() as f64;
        let (lo, hi) = panel
            .rgb
            .iter()
            .zip(&panel.alpha)
            .filter(|(_, a)| **a > 0.0)
            .map(|(c, _)| luminance(*c))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            });
        let kind = if input.kind.is_empty() {
            "transfer".to_string()
        } else {
            input.kind.clone()
        };
        let what = match q {
            Quantity::Error => format!("{kind}: transferError"),
            Quantity::Exit {
                diffuse: true,
                glossy: Some(ks),
            } => format!("{kind} + {ks} x glossy (s={})", a.glossy_exponent),
            Quantity::Exit { diffuse: false, .. } => {
                format!("{kind}: glossy (s={})", a.glossy_exponent)
            }
            Quantity::Exit { .. } => kind.clone(),
        };
        log::info(&format!(
            "{}: {} bands, {} elements, {} triangles; {what}; object covers {:.1}% of the panel, luminance {lo:.4e}..{hi:.4e}",
            input.path.display(),
            b.bands(),
            b.elements(),
            b.triangles.len(),
            100.0 * cover
        ));
        Ok((panel, what))
    }

    /// What `--show` and `--shading` draw of `input`.
    fn quantity(&self, input: &BakedInput) -> Result<Quantity, CliError> {
        let glossy = input.baked.matrix.is_some();
        Ok(match (self.a.show, self.a.shading) {
            (Show::Error, _) => Quantity::Error,
            (_, ShadingArg::Diffuse) => Quantity::Exit {
                diffuse: true,
                glossy: None,
            },
            (_, ShadingArg::Glossy) => {
                if !glossy {
                    return Err(CliError::data(
                        &input.path,
                        "--shading glossy: this bake has no transferMatrix (bake with --glossy)",
                    ));
                }
                Quantity::Exit {
                    diffuse: false,
                    glossy: Some(1.0),
                }
            }
            (_, ShadingArg::Auto) => Quantity::Exit {
                diffuse: true,
                glossy: glossy.then_some(self.a.specular),
            },
        })
    }
}

/// The composed outputs: the PNG and the linear panels side by side (`n·W x H`).
struct Composed {
    png: Rgb8,
    linear: Vec<[f32; 3]>,
    alpha: Vec<f32>,
    /// `n·W`.
    width: usize,
}

/// Linear panels side by side, then the PNG (label bar, tone-mapped or heat-mapped body,
/// colour bar for `--show error`).
fn compose(
    a: &RenderArgs,
    panels: &[preview::Panel],
    labels: &[String],
    baked: &[BakedInput],
    tone: &ToneMap,
) -> Result<Composed, CliError> {
    let (w, h, n) = (a.width, a.height, panels.len());
    let mut linear = vec![[0.0f32; 3]; n * w * h];
    let mut alpha = vec![0.0f32; n * w * h];
    for (i, p) in panels.iter().enumerate() {
        for y in 0..h {
            let d = y * n * w + i * w;
            linear[d..d + w].copy_from_slice(&p.rgb[y * w..(y + 1) * w]);
            alpha[d..d + w].copy_from_slice(&p.alpha[y * w..(y + 1) * w]);
        }
    }
    let bar = if a.no_labels { 0 } else { LABEL_BAR };
    let (body, scale) = match a.show {
        Show::Exit => (tone.map_image(&linear), None),
        Show::Error => {
            let max = baked
                .iter()
                .flat_map(|b| {
                    b.baked
                        .error
                        .iter()
                        .chain(b.baked.textures.iter().filter_map(|t| t.error.as_ref()))
                })
                .flat_map(|e| e.iter().copied())
                .fold(0.0f32, f32::max) as f64;
            let max = if max > 0.0 { max } else { 1.0 };
            (error_body(&linear, &alpha, max), Some(max))
        }
    };
    let extra = if scale.is_some() { COLOUR_BAR } else { 0 };
    let mut png = Rgb8::filled(n * w + extra, h + bar, [255; 3]);
    png.blit(&body, n * w, h, 0, bar);
    let mut text = Vec::new();
    if bar > 0 {
        for (i, l) in labels.iter().enumerate() {
            text.push(((i * w + 6) as i32, 3, l.clone()));
        }
    }
    if let Some(max) = scale {
        colour_bar(&mut png, n * w, bar, h, max, &mut text);
    }
    if !text.is_empty() {
        draw_labels(&mut png, &text, 15.0).map_err(CliError::Internal)?;
    }
    Ok(Composed {
        png,
        linear,
        alpha,
        width: n * w,
    })
}

/// The heat map of `--show error` (the error scaled by `max`), coverage-weighted over the dark
/// background (the error itself is averaged over the pixel's samples).
fn error_body(linear: &[[f32; 3]], alpha: &[f32], max: f64) -> Vec<u8> {
    linear
        .iter()
        .zip(alpha)
        .flat_map(|(c, &cov)| {
            let v = if cov > 0.0 {
                c[0] as f64 / cov as f64
            } else {
                0.0
            };
            let col = heat(v / max);
            let bgc = BACKGROUND_GREY as f64;
            col.map(|x| (x as f64 * cov as f64 + bgc * (1.0 - cov as f64)).round() as u8)
        })
        .collect()
}

/// Writes the PNG and, with `--exr`, the linear EXR: both or neither.
fn write_outputs(a: &RenderArgs, c: &Composed) -> Result<(), CliError> {
    let h = a.height;
    let png_bytes =
        encode_png(&c.png).map_err(|e| CliError::Internal(format!("PNG encoding: {e}")))?;
    let exr_bytes = match &a.exr {
        Some(_) => Some(
            encode_exr_rgba(c.width, h, &c.linear, &c.alpha)
                .map_err(|e| CliError::Internal(format!("EXR encoding: {e}")))?,
        ),
        None => None,
    };
    write_atomic(&a.output, &png_bytes)?;
    if let (Some(p), Some(bytes)) = (&a.exr, exr_bytes) {
        if let Err(e) = write_atomic(p, &bytes) {
            // Both or neither: do not leave the PNG of a failed run.
            let _ = std::fs::remove_file(&a.output);
            return Err(e.into());
        }
    }
    log::info(&format!(
        "wrote {} ({}x{}){}",
        a.output.display(),
        c.png.width,
        c.png.height,
        a.exr
            .as_ref()
            .map(|p| format!(
                " and {} ({}x{}, linear RGB + coverage A)",
                p.display(),
                c.width,
                h
            ))
            .unwrap_or_default()
    ));
    Ok(())
}

/// Grey behind the error heat map.
const BACKGROUND_GREY: u8 = 40;
