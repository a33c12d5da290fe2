//! `prtbake view`: a self-contained browser page of a bake relit by a probe's SH
//! ([`prt_io::viewer`]: plain WebGL2, no network), the light rotated by dragging, with exposure
//! and the error heat map. The camera, light rotation and exposure are those of `prtbake render`
//! with the same flags, so the page draws the picture `render` draws (docs/runtime-viewer.md).
//!
//! Inputs: a baked USD layer (read as `render` reads it, [`crate::baked`], transfer from the
//! primvars), a bake JSON, or the `.glb`/`.gltf` of `prtbake bake -o X.glb`. Bands 1..=4 (the
//! runtime's limit). Everything is read and checked before the output folder is created.

use crate::args::{Layout, ProbeArgs};
use crate::baked::{BakedInput, TransferSource};
use crate::draw::tone::{ToneMap, NEGATIVE_TOLERANCE};
use crate::error::CliError;
use crate::log;
use crate::probe::{project_layout, read_layout, BASIS, FRAME};
use crate::view_args::{parse_camera, parse_rotations, UpArg};
use clap::Args;
use prt_core::preview::Up;
use prt_io::gltf::{self, GltfAsset};
use prt_io::probe;
use std::path::{Path, PathBuf};

/// Arguments of `prtbake view`.
#[derive(Debug, Args)]
#[command(
    about = "Write a self-contained web page (WebGL2) showing a bake relit by a probe: drag to rotate the light",
    after_help = "Examples:\n  prtbake view cow_prt.usda --probe courtyard.exr --convention blender -o cow_view\n  \
        prtbake view cow.glb --probe sky.exr -o view --rotate-light z:90 --camera 30,20\n\
        Open DIR/index.html in a browser (no server needed)."
)]
pub struct ViewArgs {
    /// The bake: a .usda/.usdc/.usd layer, a bake .json, or the .glb/.gltf of `prtbake bake -o X.glb`.
    #[arg(value_name = "BAKED")]
    pub baked: PathBuf,
    /// The light probe (projected to the bake's band count).
    #[arg(long)]
    pub probe: PathBuf,
    #[command(flatten)]
    pub probe_args: ProbeArgs,
    /// Output folder (created if missing; its parent must exist): DIR/index.html.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// The initial light rotation, as `render --rotate-light` (repeatable, in order).
    #[arg(
        long = "rotate-light",
        value_name = "AXIS:DEG",
        allow_hyphen_values = true
    )]
    pub rotate_light: Vec<String>,
    /// Camera azimuth and elevation in degrees, and distance factor, as `render --camera`.
    #[arg(long, value_name = "AZ,EL[,DIST]", allow_hyphen_values = true)]
    pub camera: Option<String>,
    /// Vertical field of view, degrees.
    #[arg(long, default_value_t = 30.0)]
    pub fov: f64,
    /// Canvas size in pixels.
    #[arg(long, default_value_t = 480)]
    pub width: usize,
    #[arg(long, default_value_t = 360)]
    pub height: usize,
    /// Exposure adjustment in stops (EV) on top of the automatic exposure (the page's slider
    /// starts at 0 on top of this).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f64,
    /// The camera's up axis.
    #[arg(long, value_enum, default_value = "auto")]
    pub up: UpArg,
}

/// `prtbake view`.
pub fn run(a: &ViewArgs) -> Result<(), CliError> {
    let camera = parse_camera(a.camera.as_deref())?;
    check_args(a)?;
    let page = a.output.join("index.html");
    let mut img = read_layout(&a.probe, a.probe_args.layout)?;
    probe::sanitize(&a.probe, &mut img, a.probe_args.bad_pixels())?;
    let (mut asset, up, notes) = read_baked(&a.baked)?;
    for n in &notes {
        log::info(&format!("{}: {n}", a.baked.display()));
    }
    let up = a.up.resolve(up);
    // The rotation is checked here (a bad AXIS:DEG is a usage error before anything is written).
    parse_rotations(&a.rotate_light, up).map_err(CliError::Usage)?;
    let (light, _) = project_layout(
        &a.probe,
        asset.bands,
        &img,
        a.probe_args.layout,
        a.probe_args.convention(),
    )?;
    let tone = ToneMap::for_probe(a.probe_args.layout == Layout::Latlong, &img, &light);
    let error_max = asset
        .meshes
        .iter()
        .flat_map(|m| m.error.iter().flatten())
        .fold(0.0f32, |m, &e| m.max(e)) as f64;
    let bounds = bounds(&asset);
    if asset.probe.is_empty() {
        asset.probe = a.probe.display().to_string();
    }
    let settings = prt_io::viewer::PageSettings {
        title: a
            .baked
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        light_sh: light,
        rotate_light: a.rotate_light.clone(),
        exposure: tone.exposure * 2f64.powf(a.exposure),
        key_luminance: tone.key_luminance,
        negative_tolerance: NEGATIVE_TOLERANCE,
        error_max: if error_max > 0.0 { error_max } else { 1.0 },
        up: match up {
            Up::Y => "Y".into(),
            Up::Z => "Z".into(),
        },
        bounds,
        camera: [camera.0, camera.1, camera.2],
        fov_deg: a.fov,
        width: a.width,
        height: a.height,
    };
    let html = prt_io::viewer::page_html(&asset, &settings).map_err(CliError::Internal)?;
    if !a.output.is_dir() {
        std::fs::create_dir(&a.output).map_err(|e| CliError::output(&a.output, e))?;
    }
    prt_io::output::write_atomic(&page, html.as_bytes())?;
    log::info(&format!(
        "{}: {} bands, {} transfer, {} mesh(es); exposure {:.4} (key luminance {:.4}, {:+} EV)",
        a.baked.display(),
        asset.bands,
        if asset.channels == 3 { "RGB" } else { "grey" },
        asset.meshes.len(),
        settings.exposure,
        tone.key_luminance,
        a.exposure
    ));
    log::wrote(&page, false);
    Ok(())
}

/// Checks what needs no file: sizes, the field of view, the exposure, the output folder.
fn check_args(a: &ViewArgs) -> Result<(), CliError> {
    if a.width == 0 || a.height == 0 || a.width > 8192 || a.height > 8192 {
        return Err(CliError::Usage(format!(
            "--width {} --height {}: each must be in 1..=8192",
            a.width, a.height
        )));
    }
    if !(a.fov > 0.0 && a.fov < 170.0) {
        return Err(CliError::Usage(format!(
            "--fov {}: must be in (0, 170) degrees",
            a.fov
        )));
    }
    if !a.exposure.is_finite() {
        return Err(CliError::Usage("--exposure must be finite".into()));
    }
    if a.output.exists() && !a.output.is_dir() {
        return Err(CliError::output(
            &a.output,
            "-o must be a folder (DIR/index.html is written)",
        ));
    }
    let parent = prt_io::output::target_dir(&a.output);
    if !parent.is_dir() {
        return Err(CliError::output(
            &a.output,
            format!("the parent folder {} does not exist", parent.display()),
        ));
    }
    Ok(())
}

/// The bake as the page's glTF asset, its up axis, and notes.
fn read_baked(path: &Path) -> Result<(GltfAsset, Up, Vec<String>), CliError> {
    let ext = prt_io::lowercase_extension(path);
    if ext == "glb" || ext == "gltf" {
        let asset = gltf::read_gltf(path)?;
        let up = if asset.up_axis.eq_ignore_ascii_case("z") {
            Up::Z
        } else {
            Up::Y
        };
        return Ok((asset, up, Vec::new()));
    }
    let input = BakedInput::read_with(path, TransferSource::Primvars)?;
    let b = &input.baked;
    gltf::check_bands(b.bands()).map_err(|m| CliError::data(path, m))?;
    let stride = b.transfer.channels() * b.transfer.coefficients();
    let mesh = gltf::from_corners(&gltf::CornerMesh {
        name: "baked",
        positions: &b.positions,
        triangles: &b.triangles,
        corner_normals: &b.corner_normals,
        corner_elem: &b.corner_elem,
        transfer: &b.transfer[..],
        stride,
        error: b.error.as_deref(),
    });
    let asset = GltfAsset {
        meshes: vec![mesh],
        bands: b.bands(),
        channels: b.transfer.channels(),
        kind: input.kind.clone(),
        up_axis: match input.up {
            Up::Y => "Y".into(),
            Up::Z => "Z".into(),
        },
        basis: BASIS.into(),
        frame: FRAME.into(),
        probe: String::new(),
        probe_sh: Vec::new(),
        generator: env!("CARGO_PKG_VERSION").into(),
    };
    Ok((asset, input.up, input.notes))
}

/// The triangles' bounding box (what `render` frames).
fn bounds(a: &GltfAsset) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for m in &a.meshes {
        for t in &m.triangles {
            for &v in t {
                let p = m.positions[v as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] as f64);
                    hi[k] = hi[k].max(p[k] as f64);
                }
            }
        }
    }
    (lo, hi)
}
