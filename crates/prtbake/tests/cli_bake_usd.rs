//! End-to-end tests of `prtbake bake` with USD output: output by extension, flattened stage for a
//! non-USD mesh, usage and input errors with no partial output.

use std::process::Command;

fn prtbake() -> Command {
    Command::new(env!("CARGO_BIN_EXE_prtbake"))
}

const PROBE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/assets/probes/studio.exr");

/// A closed tetrahedron (OFF) so that every point is traced.
const TET: &str = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

#[test]
fn off_to_flattened_usda() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("tet.off");
    std::fs::write(&mesh, TET).unwrap();
    let out = d.path().join("tet.usda");
    let r = prtbake()
        .args(["bake", mesh.to_str().unwrap(), "--probe", PROBE, "-q", "--bands", "2", "--samples", "16"])
        .args(["--transfer", "unshadowed", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let t = std::fs::read_to_string(&out).unwrap();
    assert!(t.starts_with("#usda 1.0\n"));
    assert!(t.contains("def Xform \"Root\"") && t.contains("def Mesh \"Mesh\""), "{t}");
    assert!(t.contains("uniform token subdivisionScheme = \"none\""));
    assert!(t.contains("defaultPrim = \"Root\""));
    assert!(!t.contains("subLayers"));
    // Flat faces, computed normals: vertices are not split (area-weighted vertex normals), so
    // vertex interpolation with 4 points x 4 coefficients.
    let line = t.lines().find(|l| l.contains("float[] primvars:prt:transfer")).unwrap();
    let n = line.split('[').nth(2).unwrap().split(']').next().unwrap().split(',').count();
    assert_eq!(n, 16, "{line}");
    assert!(t.contains("interpolation = \"vertex\""));
    assert!(!t.contains("inf") && !t.contains("NaN"));
}

#[test]
fn bad_extension_and_prim_on_non_usd_leave_nothing() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("tet.off");
    std::fs::write(&mesh, TET).unwrap();
    let run = |out: &str, extra: &[&str]| {
        prtbake()
            .args(["bake", mesh.to_str().unwrap(), "--probe", PROBE, "-q", "--samples", "4"])
            .args(["-o", d.path().join(out).to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let r = run("x.txt", &[]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains(".usda, .usd or .json"));
    let r = run("x.usda", &["--prim", "/A"]);
    assert_eq!(r.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&r.stderr).contains("tet.off: --prim applies to USD assets only"));
    let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("tet.off")]);
}
