//! `--max-memory` for texture bakes: the texture part of the estimate is checked before any
//! texel is allocated (`prtbake::texture_memory`), so a bake over its budget is refused before
//! its texel setup, however large the texture.

use prt_test_support::cli::{write_exr, Bin};
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// One quad `[-1, 1]²` at z = 0 whose `st` covers the whole texture.
fn quad_usda(dir: &Path) -> PathBuf {
    let p = dir.join("quad.usda");
    std::fs::write(
        &p,
        r#"#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Quad"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
    }
}
"#,
    )
    .unwrap();
    p
}

/// The JSON log lines of `stderr`.
fn events(stderr: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(stderr)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
fn a_texture_bake_over_its_budget_is_refused_before_its_texels_are_set_up() {
    let dir = tempfile::tempdir().unwrap();
    let probe = dir.path().join("white.exr");
    write_exr(&probe, 64, 32, |_, _| [1.0; 3]);
    let asset = quad_usda(dir.path());
    let out = dir.path().join("out.usda");
    // 4096² texels: a bake of several GiB (the texel setup alone held ~3 GiB before it was
    // refused), under a 1 GiB budget.
    let o = PRTBAKE
        .cmd()
        .arg("--json")
        .arg("bake")
        .arg(&asset)
        .arg("--probe")
        .arg(&probe)
        .args(["--texture-size", "4096", "--samples", "16", "--bands", "3"])
        .args(["--max-memory", "1G", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let log = events(&o.stderr);
    let text = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{text}");
    let named = |e: &'static str| log.iter().filter(move |v| v["event"] == e);
    // The estimate, logged before the texels: the quad's bound is the full texture (exact for a
    // chart covering it), and the texture part alone exceeds the budget.
    let tex = named("texture").next().expect("a texture plan line");
    let m = &tex["texture_memory"];
    assert_eq!(m["texels"], 4096 * 4096, "{tex}");
    assert!(m["peak"].as_u64().unwrap() > 1 << 30, "{tex}");
    assert_eq!(tex["limit"], 1u64 << 30);
    // Refused before the texel setup (which logs a `texels` line per prim) and before the plan.
    assert_eq!(named("texels").count(), 0, "{text}");
    assert_eq!(named("plan").count(), 0, "{text}");
    let err = named("error").next().expect("an error event");
    let msg = err["message"].as_str().unwrap();
    assert!(msg.starts_with(&asset.display().to_string()), "{msg}");
    for want in [
        "the texture bake needs about",
        "dominates",
        "at most 16777216 texels of 4096x4096",
        "more than the 1.00 GiB of --max-memory",
    ] {
        assert!(msg.contains(want), "{want}: {msg}");
    }
    assert!(!out.exists());
}
