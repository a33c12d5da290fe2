//! `prtbake project --layout cube|cross|angular|mirrorball`: a probe with one bright texel in a
//! known direction, written as OpenEXR, must project to a band-1 vector pointing at it.

use prt_core::envmap::{CrossLayout, CubeConvention, CubeFace, DiskLayout};
use std::path::Path;

use prt_test_support::cli::{json_stdout, write_exr, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// Runs `prtbake project <probe> --layout <layout> --bands 2 --json` and returns band 1 as a unit
/// direction: c_1,-1 = -k y, c_10 = k z, c_11 = -k x.
fn band1_dir(probe: &Path, layout: &str) -> [f64; 3] {
    let out = PRTBAKE
        .cmd()
        .arg("project")
        .arg(probe)
        .args(["--layout", layout, "--bands", "2", "--json"])
        .output()
        .unwrap();
    let v = json_stdout(&out);
    let c = |i: usize| v["coefficients"][i]["rgb"][0].as_f64().unwrap();
    let d = [-c(3), -c(1), c(2)];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    d.map(|x| x / n)
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = (0..3).map(|k| a[k] * b[k]).sum();
    dot.clamp(-1.0, 1.0).acos()
}

const TARGET: [f64; 3] = [0.48, -0.6, 0.64]; // unit, away from cube edges and from -z

// The texel centre is within half a texel diagonal of TARGET; band 1 points at the centre up to
// f32 output rounding in the JSON (printed f64, so ~1e-12). Tolerances below: one texel pitch.

#[test]
fn cube_six_files_and_strip() {
    let dir = tempfile::tempdir().unwrap();
    let n = 16;
    let t = CubeConvention::OpenGl.texel_of_dir(n, TARGET).unwrap();
    for (names, ext) in [
        (["px", "nx", "py", "ny", "pz", "nz"], "exr"),
        (["posx", "negx", "posy", "negy", "posz", "negz"], "exr"),
    ] {
        let sub = dir.path().join(names[0]);
        std::fs::create_dir(&sub).unwrap();
        for (f, name) in CubeFace::ALL.iter().zip(names) {
            write_exr(&sub.join(format!("sky_{name}.{ext}")), n, n, |x, y| {
                if *f == t.face && (x, y) == (t.x, t.y) {
                    [100.0; 3]
                } else {
                    [0.0; 3]
                }
            });
        }
        let d = band1_dir(&sub.join(format!("sky_{{face}}.{ext}")), "cube");
        assert!(angle(d, TARGET) < 2.0 / n as f64, "{names:?}: {d:?}");
    }
    // Same cube as one OIIO 3x2 image.
    let p = dir.path().join("strip.exr");
    write_exr(&p, 3 * n, 2 * n, |x, y| {
        let i = CubeConvention::Oiio3x2.index_of_texel(n, t);
        if y * 3 * n + x == i {
            [100.0; 3]
        } else {
            [0.0; 3]
        }
    });
    assert!(angle(band1_dir(&p, "cube"), TARGET) < 2.0 / n as f64);
}

#[test]
fn crosses() {
    let dir = tempfile::tempdir().unwrap();
    let n = 16;
    for cross in CrossLayout::ALL {
        let (w, h) = cross.image_size(n);
        let (bx, by) = cross.pixel_of_dir(n, TARGET).unwrap();
        let p = dir.path().join(format!("{cross:?}.exr"));
        write_exr(&p, w, h, |x, y| {
            if (x, y) == (bx, by) {
                [50.0; 3]
            } else {
                [0.0; 3]
            }
        });
        let d = band1_dir(&p, "cross");
        assert!(angle(d, TARGET) < 2.0 / n as f64, "{cross:?}: {d:?}");
    }
}

#[test]
fn angular_and_mirror_ball() {
    let dir = tempfile::tempdir().unwrap();
    let n = 128;
    for (disk, name) in [
        (DiskLayout::Angular, "angular"),
        (DiskLayout::MirrorBall, "mirrorball"),
    ] {
        let (bx, by) = disk.texel_of_dir(n, TARGET).unwrap();
        let p = dir.path().join(format!("{name}.exr"));
        write_exr(&p, n, n, |x, y| {
            if (x, y) == (bx, by) {
                [50.0; 3]
            } else {
                [0.0; 3]
            }
        });
        let d = band1_dir(&p, name);
        // dθ/dρ is π (angular) and 2/√(1-ρ²) <= 3 here (mirror ball): within 3 pitches 2/N.
        assert!(angle(d, TARGET) < 3.0 * 2.0 / n as f64, "{name}: {d:?}");
        assert!(angle(d, disk.dir_of_texel(n, bx, by)) < 1e-9, "{name}");
    }
}
