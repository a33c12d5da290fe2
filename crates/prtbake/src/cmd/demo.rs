//! `prtbake demo`: the main job on embedded defaults. The binary carries a CC0 probe and a CC0
//! mesh; the demo writes them next to its outputs (so every step can be rerun by hand) and runs
//! the same `project`, `bake` and `render` a pipeline would, with the default obvhs tracer and exr reader.
//! This module writes the inputs and says what to run ([`steps`]) and what came out
//! ([`summary`]); the binary's dispatcher runs the steps as it runs any command line.

use crate::error::CliError;
use clap::Args;
use prt_io::output::write_atomic;
use std::ffi::OsString;
use std::path::PathBuf;

/// Arguments of `prtbake demo`.
#[derive(Debug, Args)]
#[command(
    about = "The main job on embedded defaults: bake the shipped CC0 cow under the shipped CC0 probe",
    after_help = "Examples:\n  prtbake demo --out-dir /tmp/prt-demo --samples 64\n  prtbake demo    # writes prtbake-demo/{cow_prt.usda, cow_report.json, cow_preview.png, probe_sh.json, probe_sh_strip.png}\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct DemoArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "prtbake-demo")]
    pub out_dir: PathBuf,
    /// Number of SH bands.
    #[arg(long, default_value_t = 3)]
    pub bands: usize,
    /// Samples per vertex.
    #[arg(long, default_value_t = 256)]
    pub samples: usize,
}

/// Blender studio light "courtyard" (Greg Zaal, CC0), Blender lat-long convention.
const PROBE: &[u8] = include_bytes!("../../../../tests/fixtures/assets/probes/courtyard.exr");
/// CGAL's cow (CC0), 2904 vertices.
const MESH: &[u8] = include_bytes!("../../../../tests/fixtures/assets/meshes/cow.off");

/// Writes the demo's inputs into `--out-dir` and returns the command lines of its steps
/// (without the program name), in order.
pub fn steps(a: &DemoArgs) -> Result<Vec<Vec<OsString>>, CliError> {
    let inputs = a.out_dir.join("inputs");
    std::fs::create_dir_all(&inputs).map_err(|e| CliError::output(&inputs, e))?;
    let probe = inputs.join("courtyard.exr");
    let mesh = inputs.join("cow.off");
    write_atomic(&probe, PROBE)?;
    write_atomic(&mesh, MESH)?;
    let out = |name: &str| a.out_dir.join(name).into_os_string();
    let bands = a.bands.to_string();
    let samples = a.samples.to_string();
    Ok(vec![
        vec![
            "project".into(),
            probe.clone().into_os_string(),
            "--bands".into(),
            bands.clone().into(),
            "--convention".into(),
            "blender".into(),
            "--window".into(),
            "auto".into(),
            "-o".into(),
            out("probe_sh.json"),
            "--reconstruct-all".into(),
            out("probe_sh_strip.png"),
        ],
        vec![
            "bake".into(),
            mesh.into_os_string(),
            "--probe".into(),
            probe.clone().into_os_string(),
            "--convention".into(),
            "blender".into(),
            "--bands".into(),
            bands.into(),
            "--samples".into(),
            samples.into(),
            "-o".into(),
            out("cow_prt.usda"),
            "--report".into(),
            out("cow_report.json"),
        ],
        // The preview of the baked layer. The cow mesh is y-up and Blender's studio lights are
        // z-up: the camera stands on +y and the light is turned by -90 degrees about x (z to y)
        // so that the sky is above the cow (transfer does not depend on the light).
        vec![
            "render".into(),
            out("cow_prt.usda"),
            "--probe".into(),
            probe.into_os_string(),
            "--convention".into(),
            "blender".into(),
            "--up".into(),
            "y".into(),
            "--rotate-light".into(),
            "x:-90".into(),
            "-o".into(),
            out("cow_preview.png"),
        ],
    ])
}

/// The closing line on stdout, once every step ran.
pub fn summary(a: &DemoArgs) {
    println!(
        "\nprtbake demo: wrote {dir}/cow_prt.usda (transfer primvars), {dir}/cow_report.json (plan, timings, \
         rays, error figures), {dir}/cow_preview.png (the baked cow relit by the probe), {dir}/probe_sh.json and {dir}/probe_sh_strip.png (the probe's SH and its \
         reconstructions); inputs in {dir}/inputs",
        dir = a.out_dir.display()
    );
}
