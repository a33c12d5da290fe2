//! The page `prtbake view` writes: one self-contained HTML file (no network at view time, no
//! JavaScript dependency: plain WebGL2) that draws a baked asset relit by a probe's SH, the light
//! rotated by dragging (the SH rotation of the light coefficients, the rotation of
//! `prtbake render --rotate-light`), an exposure slider and the error heat map.
//!
//! The page carries the asset as the GLB the glTF export writes ([`crate::gltf`], base64 in a
//! JSON block) and reads its `_PRT_T*` attributes as any glTF consumer would; its shading is the
//! run-time dot product `Σ_i T_i L'_i` per channel in the vertex shader (linear in `T`, so equal
//! to interpolating `T`), with the camera, tone curve and heat map of `prtbake render`
//! (`prt_core::preview`; the tone map and heat map of the CLI's `draw` module, restated in the
//! shader). `window.prtbake.renderLinear({width, height, camera, rotateLight})` returns the
//! linear radiance and coverage read back from a float render target, for scripts (the browser
//! test of tests/python/runtime).

use crate::gltf::{self, GltfAsset};
use serde_json::json;

const TEMPLATE: &str = include_str!("viewer.html");
const SCRIPT: &str = include_str!("viewer.js");

/// What the page shows, besides the asset.
#[derive(Debug, Clone)]
pub struct PageSettings {
    pub title: String,
    /// The probe's RGB SH at the asset's band count (asset frame), before the light rotation.
    pub light_sh: Vec<[f64; 3]>,
    /// `--rotate-light` arguments: the initial light rotation.
    pub rotate_light: Vec<String>,
    /// The tone curve's exposure `k` (`1 - exp(-k x)`) and the key luminance it came from.
    pub exposure: f64,
    pub key_luminance: f64,
    /// Negatives below this fraction of the key luminance are drawn magenta (ringing).
    pub negative_tolerance: f64,
    /// The error heat map's top (the largest error of the bake).
    pub error_max: f64,
    /// `Y` or `Z`.
    pub up: String,
    /// The box the camera frames (the triangles' bounds).
    pub bounds: ([f64; 3], [f64; 3]),
    /// Azimuth, elevation (degrees) and distance factor, as `prtbake render --camera`.
    pub camera: [f64; 3],
    pub fov_deg: f64,
    pub width: usize,
    pub height: usize,
}

/// The page's HTML.
pub fn page_html(asset: &GltfAsset, s: &PageSettings) -> Result<String, String> {
    let glb = gltf::to_glb(asset)?;
    let data = json!({
        "title": s.title,
        "glb": gltf::base64(&glb),
        "lightSh": s.light_sh,
        "rotateLight": s.rotate_light,
        "exposure": s.exposure,
        "keyLuminance": s.key_luminance,
        "negativeTolerance": s.negative_tolerance,
        "errorMax": s.error_max,
        "up": s.up,
        "bounds": [s.bounds.0, s.bounds.1],
        "camera": s.camera,
        "fov": s.fov_deg,
    });
    // `</` cannot close the JSON block: JSON allows `<\/`.
    let data = serde_json::to_string(&data)
        .map_err(|e| e.to_string())?
        .replace("</", "<\\/");
    Ok(TEMPLATE
        .replace("__TITLE__", &html_escape(&s.title))
        .replace("__WIDTH__", &s.width.to_string())
        .replace("__HEIGHT__", &s.height.to_string())
        .replace("__SCRIPT__", SCRIPT)
        .replace("__DATA__", &data))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
