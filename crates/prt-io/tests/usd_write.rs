//! The usda writer (`prt_io::usd::write`) against exact text: override and self-contained
//! layers, the per-texel transfer material, errors, relative paths; and the text and binary
//! writers against each other.

use prt_core::transfer::{Layout, Transfer};
use prt_io::usd::primvars::Interpolation;
use prt_io::usd::transfer_primvars::TransferPrimvars;
use prt_io::usd::write::*;
use std::path::Path;

/// One-band transfer primvars without matrices (grey or constant values: the same in memory
/// and in the file).
fn one_band(
    interpolation: Interpolation,
    channels: usize,
    transfer: Vec<f32>,
    error: Option<Vec<f32>>,
) -> TransferPrimvars {
    TransferPrimvars {
        interpolation,
        transfer: Transfer::new(Layout::vectors(1, channels), transfer).unwrap(),
        matrix: None,
        error,
    }
}

fn layer(sub: Option<&str>) -> LayerInfo {
    LayerInfo {
        sublayer: sub.map(Into::into),
        up_axis: "Y".into(),
        meters_per_unit: 0.01,
        default_prim: Some("World".into()),
        custom: vec![
            ("prtbake:version".into(), Meta::Str("0.1.0 \"q\"".into())),
            ("prtbake:rays".into(), Meta::Int(7)),
        ],
        replaces: Default::default(),
    }
}

#[test]
fn override_layer_text() {
    let p = PrimTransfer {
        path: "/World/Mesh".into(),
        primvars: one_band(
            Interpolation::Vertex,
            1,
            vec![0.1, 1e-7],
            Some(vec![0.25, 0.5]),
        ),
        geometry: None,
        texture: None,
    };
    let t = to_usda(
        &layer(Some("./a.usdc")),
        &[p],
        &TransferMeta {
            bands: 1,
            kind: "shadowed".into(),
            light: None,
        },
    )
    .unwrap();
    assert!(t.starts_with("#usda 1.0\n"));
    assert!(
        t.contains("subLayers = [\n        @./a.usdc@\n    ]"),
        "{t}"
    );
    assert!(
        t.contains("over \"World\"\n{\n    over \"Mesh\"\n    {\n"),
        "{t}"
    );
    // Shortest round-trip floats.
    assert!(
        t.contains("float[] primvars:prt:transfer = [0.1, 0.0000001] ("),
        "{t}"
    );
    assert!(t.contains("elementSize = 1\n"), "{t}");
    assert!(
        t.contains(r#"string "prtbake:version" = "0.1.0 \"q\"""#),
        "{t}"
    );
    assert!(!t.contains("def "), "{t}");
}

#[test]
fn flattened_stage_and_errors() {
    let g = Geometry {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        face_vertex_counts: vec![3],
        face_vertex_indices: vec![0, 1, 2],
        normals: None,
        uv: None,
    };
    let p = PrimTransfer {
        path: "/Root/Mesh".into(),
        primvars: one_band(Interpolation::FaceVarying, 3, vec![0.5; 9], None),
        geometry: Some(g),
        texture: None,
    };
    let meta = TransferMeta {
        bands: 1,
        kind: "unshadowed".into(),
        light: None,
    };
    let t = to_usda(&layer(None), std::slice::from_ref(&p), &meta).unwrap();
    assert!(
        t.contains("def Xform \"Root\"\n{\n    def Mesh \"Mesh\""),
        "{t}"
    );
    assert!(
        t.contains(
            "float3[] primvars:prt:transfer = [(0.5, 0.5, 0.5), (0.5, 0.5, 0.5), (0.5, 0.5, 0.5)]"
        ),
        "{t}"
    );
    assert!(
        t.contains("uniform token subdivisionScheme = \"none\""),
        "{t}"
    );
    assert!(t.contains("interpolation = \"faceVarying\""), "{t}");
    // Non-finite values and wrong lengths are errors, not output.
    let mut bad = p.clone();
    bad.primvars.transfer[4] = f32::NAN;
    assert!(to_usda(&layer(None), &[bad], &meta)
        .unwrap_err()
        .contains("non-finite"));
    let mut bad = p.clone();
    bad.primvars.transfer = Transfer::new(Layout::vectors(1, 3), vec![0.5; 6]).unwrap();
    assert!(to_usda(&layer(None), &[bad], &meta).is_err());
    let mut bad = p;
    bad.path = "/Root/1x".into();
    assert!(to_usda(&layer(None), &[bad], &meta)
        .unwrap_err()
        .contains("not a valid prim name"));
}

fn binding() -> TextureBinding {
    TextureBinding {
        uv_primvar: "st".into(),
        width: 16,
        height: 8,
        full: "./Mesh.exr".into(),
        glossy: None,
        files: vec![
            TextureFile {
                asset: "./Mesh_0.exr".into(),
                inputs: vec!["c0".into(), "c1".into(), "c2".into(), "c3".into()],
            },
            TextureFile {
                asset: "./Mesh_1.exr".into(),
                inputs: vec!["error".into()],
            },
        ],
    }
}

fn textured_prim(geometry: Option<Geometry>) -> PrimTransfer {
    PrimTransfer {
        path: "/World/Geo/Mesh".into(),
        primvars: one_band(Interpolation::Vertex, 1, vec![0.5, 0.25, 0.125], None),
        geometry,
        texture: Some(binding()),
    }
}

fn tri(uv: Option<&str>) -> Geometry {
    Geometry {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        face_vertex_counts: vec![3],
        face_vertex_indices: vec![0, 1, 2],
        normals: None,
        uv: uv.map(|n| {
            let uv = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 0.5]];
            (n.to_string(), uv, Interpolation::Vertex)
        }),
    }
}

const META: TransferMeta = TransferMeta {
    bands: 1,
    kind: String::new(),
    light: None,
};

/// The override layer: the material under an `over` of the default prim, the binding with
/// purpose prtbake, every shader and connection of the contract.
#[test]
fn texture_binding_text() {
    let meta = TransferMeta {
        kind: "shadowed".into(),
        ..META
    };
    let t = to_usda(&layer(Some("./a.usd")), &[textured_prim(None)], &meta).unwrap();
    let m = "/World/PrtBakeMaterials/PrtTransfer_Mesh";
    for want in [
        "over \"World\"\n{\n    over \"Geo\"\n    {\n        over \"Mesh\" (\n            \
         prepend apiSchemas = [\"MaterialBindingAPI\"]\n        )\n        {\n"
            .to_string(),
        format!("        rel material:binding:prtbake = <{m}>\n"),
        "    }\n\n    def Scope \"PrtBakeMaterials\"\n    {\n        def Material \
         \"PrtTransfer_Mesh\"\n        {\n"
            .into(),
        format!("token outputs:prtbake:surface.connect = <{m}/Transfer.outputs:surface>\n"),
        "uniform token info:id = \"UsdPrimvarReader_float2\"\n".into(),
        "string inputs:varname = \"st\"\n".into(),
        "float2 outputs:result\n".into(),
        "def Shader \"Tex0\"".into(),
        "def Shader \"Tex1\"".into(),
        "asset inputs:file = @./Mesh_0.exr@\n".into(),
        "token inputs:sourceColorSpace = \"raw\"\n".into(),
        "token inputs:wrapS = \"clamp\"\n".into(),
        "token inputs:wrapT = \"clamp\"\n".into(),
        format!("float2 inputs:st.connect = <{m}/UV.outputs:result>\n"),
        "uniform token info:id = \"PrtBakeTransfer\"\n".into(),
        "int inputs:bands = 1\n".into(),
        "asset inputs:full = @./Mesh.exr@\n".into(),
        "token inputs:kind = \"shadowed\"\n".into(),
        "int2 inputs:resolution = (16, 8)\n".into(),
        "token outputs:surface\n".into(),
        format!("float inputs:c3.connect = <{m}/Tex0.outputs:a>\n"),
        format!("float inputs:error.connect = <{m}/Tex1.outputs:r>\n"),
    ] {
        assert!(t.contains(&want), "{want}\n---\n{t}");
    }
    // Tex1 feeds one input: only its r output is declared.
    let tex1 = &t[t.find("def Shader \"Tex1\"").unwrap()..];
    let tex1 = &tex1[..tex1.find('}').unwrap()];
    assert!(tex1.contains("float outputs:r\n") && !tex1.contains("outputs:g"));
    assert_eq!(t.matches("def Material").count(), 1);
    assert!(
        !t.contains("material:binding ="),
        "never the all-purpose binding"
    );
    // openusd parses it; the shading prims are there with their types.
    let d = openusd::usda::parse(&t).unwrap();
    use openusd::sdf::AbstractData;
    let ty = |p: &str| {
        d.get_field(&openusd::sdf::path(p).unwrap(), "typeName")
            .unwrap()
            .into_owned()
    };
    assert_eq!(ty(m), openusd::sdf::Value::Token("Material".into()));
    assert_eq!(
        ty(&format!("{m}/Tex1")),
        openusd::sdf::Value::Token("Shader".into())
    );
}

/// A flattened stage carries the UV set; the scope's ancestors are defined; two prims of
/// the same name get distinct materials; without a default prim the scope is at the root.
#[test]
fn texture_binding_flattened_and_names() {
    let mut b = textured_prim(Some(tri(Some("st"))));
    b.path = "/World/Other/Mesh".into();
    let prims = [textured_prim(Some(tri(Some("st")))), b];
    let t = to_usda(&layer(None), &prims, &META).unwrap();
    assert!(
        t.contains(
            "texCoord2f[] primvars:st = [(0, 0), (1, 0), (0, 0.5)] (\n                \
         interpolation = \"vertex\"\n            )"
        ),
        "{t}"
    );
    assert!(
        t.contains("def Xform \"World\"\n{\n    def Xform \"Geo\""),
        "{t}"
    );
    assert!(t.contains("    def Scope \"PrtBakeMaterials\"\n"), "{t}");
    assert!(t.contains("def Material \"PrtTransfer_Mesh\""), "{t}");
    assert!(t.contains("def Material \"PrtTransfer_Mesh_2\""), "{t}");
    assert!(
        t.contains("rel material:binding:prtbake = </World/PrtBakeMaterials/PrtTransfer_Mesh_2>")
    );
    let no_default = LayerInfo {
        default_prim: None,
        ..layer(None)
    };
    let t = to_usda(&no_default, &prims, &META).unwrap();
    assert!(t.contains("\ndef Scope \"PrtBakeMaterials\"\n{\n"), "{t}");
    assert!(t.contains("= </PrtBakeMaterials/PrtTransfer_Mesh>"), "{t}");
    // Without a binding nothing changes: no scope, no schema.
    let plain = PrimTransfer {
        texture: None,
        ..prims[0].clone()
    };
    let t = to_usda(&layer(None), &[plain], &META).unwrap();
    assert!(
        !t.contains("PrtBakeMaterials") && !t.contains("apiSchemas"),
        "{t}"
    );
}

/// Bindings the layer cannot carry are errors naming the prim.
#[test]
fn texture_binding_errors() {
    let l = layer(Some("./a.usd"));
    let err = |p: PrimTransfer| to_usda(&l, &[p], &META).unwrap_err();
    let with = |f: &dyn Fn(&mut TextureBinding)| {
        let mut p = textured_prim(None);
        f(p.texture.as_mut().unwrap());
        p
    };
    let e = err(with(&|b| b.files[1].inputs.clear()));
    assert!(
        e.contains("/World/Geo/Mesh") && e.contains("not 1 to 4"),
        "{e}"
    );
    let e = err(with(&|b| b.files[1].inputs = vec!["c0".into()]));
    assert!(e.contains("'c0' is fed twice"), "{e}");
    let e = err(with(&|b| b.files[1].inputs = vec!["bands".into()]));
    assert!(e.contains("reserved"), "{e}");
    let e = err(with(&|b| b.files[0].inputs.push("c4".into())));
    assert!(e.contains("feeds 5 inputs"), "{e}");
    assert!(err(with(&|b| b.width = 0)).contains("texture size 0x8"));
    let e = err(with(&|b| b.full = "a\x1bb.exr".into()));
    assert!(
        e.contains("character 2 is the control character 0x1b"),
        "{e}"
    );
    assert!(err(with(&|b| b.uv_primvar = "1st".into())).contains("valid primvar name"));
    assert!(err(with(&|b| b.files[0].inputs[0] = "c 0".into())).contains("input name"));
    assert!(err(with(&|b| b.files.clear())).contains("no texture files"));
    // A flattened prim must carry the UV set the textures are baked in, of the right length.
    let flat = layer(None);
    let e = to_usda(&flat, &[textured_prim(Some(tri(None)))], &META).unwrap_err();
    assert!(e.contains("lacks the UV set primvars:st"), "{e}");
    let e = to_usda(&flat, &[textured_prim(Some(tri(Some("uv"))))], &META).unwrap_err();
    assert!(e.contains("lacks the UV set primvars:st"), "{e}");
    let mut g = tri(Some("st"));
    g.uv.as_mut().unwrap().1.pop();
    let e = to_usda(&flat, &[textured_prim(Some(g))], &META).unwrap_err();
    assert!(e.contains("2 UVs for 3 vertex elements"), "{e}");
    let mut g = tri(Some("st"));
    g.uv.as_mut().unwrap().1[1][0] = f32::NAN;
    let e = to_usda(&flat, &[textured_prim(Some(g))], &META).unwrap_err();
    assert!(e.contains("primvars:st") && e.contains("non-finite"), "{e}");
    let mut p = textured_prim(Some(tri(Some("prt:transfer"))));
    p.texture.as_mut().unwrap().uv_primvar = "prt:transfer".into();
    let e = to_usda(&flat, &[p], &META).unwrap_err();
    assert!(e.contains("may not be named primvars:prt:transfer"), "{e}");
    // A baked prim may not take the scope's name.
    let mut p = textured_prim(None);
    p.path = "/World/PrtBakeMaterials".into();
    assert!(err(p).contains("name of the material scope"));
}

/// The shipped Sdr definition declares the transfer shader's inputs with the types the
/// writer gives them (what usd-core's ShaderSdrCompliance compares).
#[test]
fn shader_definition_matches_the_written_types() {
    use openusd::sdf::{AbstractData, Value};
    use prt_io::usd::primvars::{TRANSFER_SHADER_DEFINITION, TRANSFER_SHADER_ID};
    let def = openusd::usda::parse(TRANSFER_SHADER_DEFINITION).unwrap();
    let layer_text = to_usda(&layer(Some("./a.usd")), &[textured_prim(None)], &META).unwrap();
    let out = openusd::usda::parse(&layer_text).unwrap();
    let shader = "/World/PrtBakeMaterials/PrtTransfer_Mesh/Transfer";
    let field = |d: &dyn AbstractData, p: &str, f: &str| {
        d.get_field(&openusd::sdf::path(p).unwrap(), f)
            .ok()
            .map(|v| v.into_owned())
    };
    let id = format!("/{TRANSFER_SHADER_ID}");
    assert_eq!(
        field(&def, &format!("{id}.info:id"), "default"),
        Some(Value::Token(TRANSFER_SHADER_ID.into()))
    );
    for input in [
        "inputs:bands",
        "inputs:kind",
        "inputs:full",
        "inputs:resolution",
        "outputs:surface",
    ] {
        let want = field(&def, &format!("{id}.{input}"), "typeName");
        assert!(want.is_some(), "{input} declared");
        assert_eq!(field(&out, &format!("{shader}.{input}"), "typeName"), want);
    }
}

/// Writes an asset (a mesh with UVs and its own look material), override and flattened
/// layers with a texture binding in both formats, and placeholder texture files, to
/// `/tmp/prtbake_usdtex` for a check with usd-core (see the module doc of `primvars`):
/// `cargo test -p prt-io --test usd_write write_texture_layers_to_tmp -- --ignored`.
#[test]
#[ignore]
fn write_texture_layers_to_tmp() {
    let d = Path::new("/tmp/prtbake_usdtex");
    std::fs::create_dir_all(d).unwrap();
    std::fs::write(
        d.join("asset.usda"),
        "#usda 1.0\n(\n    defaultPrim = \"World\"\n    metersPerUnit = 0.01\n    \
         upAxis = \"Y\"\n)\n\ndef Xform \"World\"\n{\n    def Xform \"Geo\"\n    {\n        \
         def Mesh \"Mesh\" (\n            prepend apiSchemas = [\"MaterialBindingAPI\"]\n        \
         )\n        {\n            int[] faceVertexCounts = [3]\n            \
         int[] faceVertexIndices = [0, 1, 2]\n            \
         point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n            \
         texCoord2f[] primvars:st = [(0, 0), (1, 0), (0, 0.5)] (\n                \
         interpolation = \"vertex\"\n            )\n            \
         rel material:binding = </World/Looks/Look>\n        }\n    }\n\n    \
         def Scope \"Looks\"\n    {\n        def Material \"Look\"\n        {\n            \
         token outputs:surface.connect = </World/Looks/Look/PS.outputs:surface>\n\n            \
         def Shader \"PS\"\n            {\n                \
         uniform token info:id = \"UsdPreviewSurface\"\n                \
         color3f inputs:diffuseColor = (0.5, 0.2, 0.1)\n                \
         token outputs:surface\n            }\n        }\n    }\n}\n",
    )
    .unwrap();
    let meta = TransferMeta {
        kind: "shadowed".into(),
        ..META
    };
    for f in ["Mesh.exr", "Mesh_0.exr", "Mesh_1.exr"] {
        std::fs::write(d.join(f), b"placeholder").unwrap();
    }
    let over = [textured_prim(None)];
    let flat = [textured_prim(Some(tri(Some("st"))))];
    for (name, l, prims) in [
        ("over", layer(Some("./asset.usda")), &over),
        ("flat", layer(None), &flat),
    ] {
        write_usda(&d.join(format!("{name}.usda")), &l, prims, &meta).unwrap();
        prt_io::usd::usdc::write_usdc(&d.join(format!("{name}.usdc")), &l, prims, &meta).unwrap();
    }
    std::fs::write(
        d.join("PrtBakeTransfer.usda"),
        prt_io::usd::primvars::TRANSFER_SHADER_DEFINITION,
    )
    .unwrap();
}

#[test]
fn relative_paths() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("a/b")).unwrap();
    std::fs::create_dir_all(d.path().join("c")).unwrap();
    std::fs::write(d.path().join("a/b/x.usdc"), b"").unwrap();
    assert_eq!(
        relative_path(&d.path().join("a/b/x.usdc"), &d.path().join("c")).unwrap(),
        "../a/b/x.usdc"
    );
    assert_eq!(
        relative_path(&d.path().join("a/b/x.usdc"), &d.path().join("a")).unwrap(),
        "./b/x.usdc"
    );
}
