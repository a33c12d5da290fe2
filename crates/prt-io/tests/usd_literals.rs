//! The literals both USD writers emit for asset paths, strings and names the input or the
//! command line supplies: exactly the text usd-core 26.11 parses back to the same value
//! (`usd::usda_text` states the rules; tests/python/usd checks whole bakes with usd-core itself).

use prt_core::transfer::{Layout, Transfer};
use prt_io::usd::primvars::Interpolation;
use prt_io::usd::transfer_primvars::TransferPrimvars;
use prt_io::usd::usdc::to_usdc;
use prt_io::usd::write::{
    relative_path, to_usda, LayerInfo, Meta, PrimTransfer, TextureBinding, TextureFile,
    TransferMeta,
};

fn layer(sub: Option<&str>, custom: Vec<(String, Meta)>) -> LayerInfo {
    LayerInfo {
        sublayer: sub.map(Into::into),
        up_axis: "Y".into(),
        meters_per_unit: 1.0,
        default_prim: Some("World".into()),
        custom,
        replaces: Default::default(),
    }
}

fn meta() -> TransferMeta {
    TransferMeta {
        bands: 1,
        kind: "shadowed".into(),
        light: None,
    }
}

/// A textured prim at `path` whose one texture file is `file`.
fn textured(path: &str, file: &str) -> PrimTransfer {
    PrimTransfer {
        path: path.into(),
        primvars: TransferPrimvars {
            interpolation: Interpolation::Vertex,
            transfer: Transfer::new(Layout::vectors(1, 1), vec![0.5, 0.25, 0.125]).unwrap(),
            matrix: None,
            error: None,
        },
        geometry: None,
        texture: Some(TextureBinding {
            uv_primvar: "st".into(),
            width: 4,
            height: 4,
            full: "./full.exr".into(),
            glossy: None,
            files: vec![TextureFile {
                asset: file.into(),
                inputs: vec!["c0".into()],
            }],
        }),
    }
}

/// An `@` in the sublayer or a texture path is written in the triple form usd-core reads
/// (today's `@./src dir\@x@` is not usda); backslashes stay literal; the shader definition's
/// path goes through the same function.
#[test]
fn asset_paths_with_at_signs_are_triple_delimited() {
    let l = layer(Some(r"../src @\dir/scene.usda"), vec![]);
    let p = textured("/World/Mesh", "./o@ut #é.0.exr");
    let t = to_usda(&l, &[p], &meta()).unwrap();
    assert!(
        t.contains("subLayers = [\n        @@@../src @\\dir/scene.usda@@@\n    ]"),
        "{t}"
    );
    assert!(
        t.contains("asset inputs:file = @@@./o@ut #é.0.exr@@@\n"),
        "{t}"
    );
    assert!(
        t.contains("uniform asset info:prtbake:sourceAsset = @./PrtBakeTransfer.usda@\n"),
        "{t}"
    );
}

/// A path usd-core refuses (a control character) or usda cannot hold is an error naming it, in
/// both writers (the binary one wrote the control character).
#[test]
fn unwritable_asset_paths_are_errors() {
    let e = to_usda(&layer(Some("./a\tb.usda"), vec![]), &[], &meta()).unwrap_err();
    assert!(e.starts_with("sublayer: ") && e.contains("0x09"), "{e}");
    let e = to_usdc(&layer(Some("./a\u{85}b.usda"), vec![]), &[], &meta()).unwrap_err();
    assert!(e.starts_with("sublayer: ") && e.contains("0x85"), "{e}");
    let e = to_usda(&layer(Some(r"./a@\"), vec![]), &[], &meta()).unwrap_err();
    assert!(e.contains("no usda form"), "{e}");
    let e = to_usda(
        &layer(None, vec![]),
        &[textured("/World/M", "./a\x07.exr")],
        &meta(),
    )
    .unwrap_err();
    assert!(e.contains("/World/M") && e.contains("0x07"), "{e}");
}

/// Control characters in customLayerData strings (a probe path may hold any byte but NUL and
/// `/`) are hex escapes, never raw bytes in the file.
#[test]
fn control_characters_in_strings_are_escaped() {
    let v = "p\x1b[31m\x01\x7f\"\\\n".to_string();
    let l = layer(None, vec![("prtbake:probe".into(), Meta::Str(v))]);
    let t = to_usda(&l, &[], &meta()).unwrap();
    assert!(
        t.contains(r#"string "prtbake:probe" = "p\x1b[31m\x01\x7f\"\\\n""#),
        "{t}"
    );
    assert!(!t.bytes().any(|b| b < b' ' && b != b'\n'), "{t:?}");
}

/// UTF-8 prim names usd-core accepts (a decomposed accent: `XID_Continue`, not alphabetic) are
/// written, and their material names derived from them; names it refuses are errors.
#[test]
fn utf8_prim_names() {
    let name = "Cafe\u{301}";
    let p = textured(&format!("/World/{name}"), "./t.exr");
    let l = layer(Some("./a.usda"), vec![]);
    let t = to_usda(&l, std::slice::from_ref(&p), &meta()).unwrap();
    assert!(t.contains(&format!("over \"{name}\" (")), "{t}");
    assert!(
        t.contains(&format!("def Material \"PrtTransfer_{name}\"")),
        "{t}"
    );
    // The binary writer takes the same names (usd-core reads them back: tests/python/usd).
    to_usdc(&l, &[p], &meta()).unwrap();
    // `½` is numeric but not XID_Continue: usd-core refuses the name, so must we.
    let e = to_usda(&l, &[textured("/World/x½", "./t.exr")], &meta()).unwrap_err();
    assert!(e.contains("not a valid prim name"), "{e}");
}

/// A folder name that is not UTF-8 is refused, naming the file, never replaced by U+FFFD
/// (which would make the sublayer name another file).
#[test]
fn relative_path_refuses_non_utf8() {
    use std::os::unix::ffi::OsStrExt;
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join(std::ffi::OsStr::from_bytes(b"bad\xff"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("x.usda"), b"").unwrap();
    let e = relative_path(&dir.join("x.usda"), d.path()).unwrap_err();
    assert!(
        e.contains("x.usda") && e.contains("not a UTF-8 path"),
        "{e}"
    );
}

/// A folder whose name starts with `..` is not a parent: its path is anchored with `./` (a bare
/// `..x/...` would be a USD search path).
#[test]
fn relative_path_of_a_dotdot_named_folder() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("..x")).unwrap();
    std::fs::write(d.path().join("..x/s.usda"), b"").unwrap();
    let r = relative_path(&d.path().join("..x/s.usda"), d.path()).unwrap();
    assert_eq!(r, "./..x/s.usda");
}
