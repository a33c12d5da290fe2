//! End-to-end tests of `prtbake bake` with USD output: output by extension, flattened stage for a
//! non-USD mesh, usage and input errors with no partial output.

use prt_test_support::cli::{asset, listing, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// The probe every bake here uses.
fn probe() -> String {
    asset("probes/studio.exr").to_str().unwrap().to_string()
}

/// A closed tetrahedron (OFF) so that every point is traced.
const TET: &str = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

#[test]
fn off_to_flattened_usda() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("tet.off");
    std::fs::write(&mesh, TET).unwrap();
    let out = d.path().join("tet.usda");
    let r = PRTBAKE
        .cmd()
        .args([
            "bake",
            mesh.to_str().unwrap(),
            "--probe",
            &probe(),
            "-q",
            "--bands",
            "2",
            "--samples",
            "16",
        ])
        .args(["--transfer", "unshadowed", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let t = std::fs::read_to_string(&out).unwrap();
    assert!(t.starts_with("#usda 1.0\n"));
    assert!(
        t.contains("def Xform \"Root\"") && t.contains("def Mesh \"Mesh\""),
        "{t}"
    );
    assert!(t.contains("uniform token subdivisionScheme = \"none\""));
    assert!(t.contains("defaultPrim = \"Root\""));
    assert!(!t.contains("subLayers"));
    // Flat faces, computed normals: vertices are not split (area-weighted vertex normals), so
    // vertex interpolation with 4 points x 4 coefficients.
    let line = t
        .lines()
        .find(|l| l.contains("float[] primvars:prt:transfer"))
        .unwrap();
    let n = line
        .split('[')
        .nth(2)
        .unwrap()
        .split(']')
        .next()
        .unwrap()
        .split(',')
        .count();
    assert_eq!(n, 16, "{line}");
    assert!(t.contains("interpolation = \"vertex\""));
    // No non-finite number (the shaders' `info:*` attribute names aside).
    let values: String = t.lines().filter(|l| !l.contains("info:")).collect();
    assert!(!values.contains("inf") && !values.contains("NaN"));
}

/// `.usdc` and `.usd` are written as binary crate files holding the same mesh.
#[test]
fn off_to_usdc_and_usd() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("tet.off");
    std::fs::write(&mesh, TET).unwrap();
    for name in ["tet.usdc", "tet.usd", "TET.USD"] {
        let out = d.path().join(name);
        let r = PRTBAKE
            .cmd()
            .args(["bake", mesh.to_str().unwrap(), "--probe", &probe(), "-q"])
            .args([
                "--bands",
                "2",
                "--samples",
                "4",
                "-o",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(&bytes[..8], b"PXR-USDC", "{name}");
        let scene = prt_io::usd::read_scene(&out, None).unwrap();
        assert_eq!(scene.meshes.len(), 1);
        assert_eq!(scene.meshes[0].path, "/Root/Mesh");
        assert_eq!(scene.meshes[0].positions.len(), 4);
    }
}

#[test]
fn bad_extension_and_prim_on_non_usd_leave_nothing() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("tet.off");
    std::fs::write(&mesh, TET).unwrap();
    let run = |out: &str, extra: &[&str]| {
        PRTBAKE
            .cmd()
            .args([
                "bake",
                mesh.to_str().unwrap(),
                "--probe",
                &probe(),
                "-q",
                "--samples",
                "4",
            ])
            .args(["-o", d.path().join(out).to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let r = run("x.txt", &[]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains(".usda, .usdc, .usd or .json"));
    let r = run("x.usda", &["--prim", "/A"]);
    assert_eq!(r.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("tet.off: --prim applies to USD assets only")
    );
    assert_eq!(listing(d.path()), ["tet.off"]);
}

/// Two instances of one instanceable prototype (a downward card, half-size 1) at height 1 above
/// two ground patches, 40 apart; each patch has a vertex right below its card's centre.
const INSTANCED: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Ground"
    {
        int[] faceVertexCounts = [3, 3, 3, 3, 3, 3, 3, 3]
        int[] faceVertexIndices = [0, 2, 3, 0, 3, 4, 0, 4, 5, 0, 5, 2, 1, 6, 7, 1, 7, 8, 1, 8, 9, 1, 9, 6]
        point3f[] points = [(-20, 0, 0), (20, 0, 0),
            (-24, -4, 0), (-16, -4, 0), (-16, 4, 0), (-24, 4, 0),
            (16, -4, 0), (24, -4, 0), (24, 4, 0), (16, 4, 0)]
    }
    def Xform "CardA" (
        instanceable = true
        references = </Proto>
    )
    {
        double3 xformOp:translate = (-20, 0, 1)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "CardB" (
        instanceable = true
        references = </Proto>
    )
    {
        double3 xformOp:translate = (20, 0, 1)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}

class Xform "Proto"
{
    def Mesh "Card"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 3, 2, 1]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    }
}
"#;

#[test]
fn instanced_meshes_shadow_and_flatten_gets_their_transfer() {
    let d = tempfile::tempdir().unwrap();
    let asset = d.path().join("instanced.usda");
    std::fs::write(&asset, INSTANCED).unwrap();
    let bake = |out: &str, extra: &[&str]| {
        let r = PRTBAKE
            .cmd()
            .args([
                "bake",
                asset.to_str().unwrap(),
                "--probe",
                &probe(),
                "--bands",
                "2",
                "--samples",
                "4096",
            ])
            .args([
                "--transfer",
                "shadowed",
                "--albedo",
                "1",
                "-o",
                d.path().join(out).to_str().unwrap(),
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    // Oracle: the vertex below a card's centre sees the sky but for the card, so its DC transfer
    // is Y00 (1 - F) with F the form factor of a parallel unit-distance 2x2 square seen from below
    // its centre: four corner rectangles A = B = 1, F = 4 (1/2pi) 2 (1/sqrt 2) atan(1/sqrt 2)
    // (Howell's catalogue, B-3). The other card, 40 away, adds ~2e-5 (below the tolerance).
    bake("instanced.json", &[]);
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("instanced.json")).unwrap()).unwrap();
    let f = 4.0 / (2.0 * std::f64::consts::PI) * 2.0 / 2f64.sqrt() * (1.0 / 2f64.sqrt()).atan();
    let y00 = 0.5 / std::f64::consts::PI.sqrt();
    let pv: Vec<u64> = j["point_vertex"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    for v in [0u64, 1] {
        let p = pv.iter().position(|&x| x == v).unwrap();
        let t00 = j["transfer"][p * 4].as_f64().unwrap();
        let se = j["transfer_error"][p].as_f64().unwrap();
        // 5 standard errors of the bake's own estimate (about 1.6e-3 at 4096 samples).
        assert!(
            (t00 - y00 * (1.0 - f)).abs() < 5.0 * se + 1e-4,
            "vertex {v}: {t00} vs {} (se {se})",
            y00 * (1.0 - f)
        );
        assert!(se > 0.0 && se < 5e-3, "{se}");
    }
    // An override layer cannot hold an instance's own primvars: the ground only, and a warning.
    let log = bake("over.usda", &[]);
    assert!(
        log.contains("2 instanced mesh(es)") && log.contains("--flatten"),
        "{log}"
    );
    let t = std::fs::read_to_string(d.path().join("over.usda")).unwrap();
    assert!(
        t.contains("over \"Ground\"") && !t.contains("\"CardA\"") && !t.contains("\"Card\""),
        "{t}"
    );
    // A flattened stage de-instances: every instance's card gets its own transfer.
    bake("flat.usda", &["--flatten"]);
    let t = std::fs::read_to_string(d.path().join("flat.usda")).unwrap();
    assert_eq!(t.matches("def Mesh \"Card\"").count(), 2, "{t}");
    assert_eq!(t.matches("primvars:prt:transfer =").count(), 3, "{t}");
    assert!(!t.contains("instanceable"));
}
