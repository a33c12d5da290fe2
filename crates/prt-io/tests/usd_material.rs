//! The bound material's albedo (`prt_io::usd::material`): the binding, the `UsdPreviewSurface`
//! network, texture sampling, and the merge's choice between material, `displayColor` and the
//! default (`prt_io::asset::merge_with`).

mod usd_stage;

use prt_core::bake::Albedo;
use prt_io::asset::{merge, merge_with, AlbedoChoice};
use prt_io::texture::Wrap;
use prt_io::usd::{MaterialColor, MeshUv};
use prt_io::IoError;
use usd_stage::*;

#[test]
fn checker_texture_per_vertex_and_at_texel_centres_in_each_colour_space() {
    let d = tempfile::tempdir().unwrap();
    write_checker(&d.path().join("checker.png"));
    for (cs, srgb) in [("", true), ("auto", true), ("sRGB", true), ("raw", false)] {
        let tex = if cs.is_empty() {
            CLAMP.to_string()
        } else {
            format!("{CLAMP}\n                token inputs:sourceColorSpace = \"{cs}\"")
        };
        let s = read_in(d.path(), &texture_stage(&tex, "rgb", VERTEX_UV));
        assert!(s.warnings.is_empty(), "{cs}: {:?}", s.warnings);
        let m = &s.meshes[0];
        // The bake's UV set (st) is not authored; the material's (uv0) is read apart.
        assert_eq!(m.uv, MeshUv::None);
        let mat = m.material.as_ref().expect("material");
        assert_eq!(mat.material, "/World/Looks/Mat");
        let MaterialColor::Texture(t) = &mat.source else {
            panic!("{:?}", mat.source)
        };
        assert_eq!(
            (t.file.as_path(), t.uv_name.as_str(), t.output.as_str()),
            (d.path().join("checker.png").as_path(), "uv0", "rgb")
        );
        assert_eq!(t.wrap, [Wrap::Clamp; 2]);
        assert_eq!(
            (t.scale, t.bias, t.fallback),
            ([1.0; 4], [0.0; 4], [0.0, 0.0, 0.0, 1.0])
        );
        let (a, b) = (linear(A, srgb), linear(B, srgb));
        let loaded = mat.load().unwrap();
        // Clamp: each corner of the unit square reads its corner texel alone. Bottom-left
        // (0,0) and top-right are B, the others A.
        let (pv, clamped) = loaded.per_vertex_counted(m);
        assert_eq!(clamped, 0);
        for (v, want) in pv.iter().zip([b, a, b, a]) {
            assert!(close(*v, want), "{cs}: {pv:?}");
        }
        // Texel centres (the middle of each quarter) read that texel exactly. Triangles
        // [0 1 2] and [0 2 3] (a fan); barycentrics of (0.25, 0.25), (0.75, 0.25),
        // (0.75, 0.75) in the first, (0.25, 0.75) in the second.
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        for (tri, bary, want) in [
            (0, [0.75, 0.0, 0.25], b),
            (0, [0.25, 0.5, 0.25], a),
            (0, [0.25, 0.0, 0.75], b),
            (1, [0.25, 0.25, 0.5], a),
        ] {
            let got = loaded.at(m, tri, bary);
            assert!(close(got, want), "{cs} {bary:?}: {got:?} vs {want:?}");
        }
        // The merge takes the per-vertex samples (RGB) and says where they come from.
        let (mesh, _, sources) =
            prt_io::asset::merge_with(&s, [0.5; 3], prt_io::asset::AlbedoChoice::Asset).unwrap();
        assert_eq!(
            mesh.albedo(),
            &prt_core::bake::Albedo::PerVertex(pv.clone())
        );
        assert!(!mesh.albedo().is_grey());
        assert_eq!(
            sources,
            [format!(
                "material /World/Looks/Mat: UsdPreviewSurface diffuseColor texture {} (uv0)",
                d.path().join("checker.png").display()
            )]
        );
    }
}

#[test]
fn repeat_scale_bias_grey_output_and_clamping() {
    let d = tempfile::tempdir().unwrap();
    write_checker(&d.path().join("checker.png"));
    let (a, b) = (linear(A, true), linear(B, true));
    // Unauthored wrap (useMetadata = repeat): the corner (0, 0) is the mean of the four
    // texels around it, two A and two B.
    let s = read_in(d.path(), &texture_stage("", "rgb", VERTEX_UV));
    let m = &s.meshes[0];
    let pv = m.material.as_ref().unwrap().load().unwrap().per_vertex(m);
    let mean: [f64; 3] = std::array::from_fn(|j| (a[j] + b[j]) / 2.0);
    assert!(pv.iter().all(|v| close(*v, mean)), "{pv:?} vs {mean:?}");
    // value * scale + bias per channel.
    let tex = format!(
        "{CLAMP}\n                float4 inputs:scale = (0.5, 0.25, 2, 1)\n                \
             float4 inputs:bias = (0.125, 0.25, -0.5, 0)"
    );
    let s = read_in(d.path(), &texture_stage(&tex, "rgb", VERTEX_UV));
    let m = &s.meshes[0];
    let loaded = m.material.as_ref().unwrap().load().unwrap();
    let want = |c: [f64; 3]| {
        [
            c[0] * 0.5 + 0.125,
            c[1] * 0.25 + 0.25,
            (c[2] * 2.0 - 0.5).clamp(0.0, 1.0),
        ]
    };
    let (pv, clamped) = loaded.per_vertex_counted(m);
    for (v, w) in pv.iter().zip([want(b), want(a), want(b), want(a)]) {
        assert!(close(*v, w), "{pv:?}");
    }
    // B's blue 250 -> 0.956 * 2 - 0.5 > 1 at vertices 0 and 2; A's blue 50 -> 0.032 * 2 - 0.5
    // < 0 at 1 and 3: all four clamped.
    assert_eq!(clamped, 4);
    let (_, _, sources) =
        prt_io::asset::merge_with(&s, [0.5; 3], prt_io::asset::AlbedoChoice::Asset).unwrap();
    assert!(
            sources[0].ends_with(
                "scale [0.5, 0.25, 2.0, 1.0] bias [0.125, 0.25, -0.5, 0.0], 4 channels clamped to [0, 1]"
            ),
            "{sources:?}"
        );
    // Output g: the green channel as grey.
    let s = read_in(d.path(), &texture_stage(CLAMP, "g", VERTEX_UV));
    let m = &s.meshes[0];
    let pv = m.material.as_ref().unwrap().load().unwrap().per_vertex(m);
    for (v, w) in pv.iter().zip([b[1], a[1], b[1], a[1]]) {
        assert!(close(*v, [w; 3]), "{pv:?}");
    }
    // Every sample grey: the merged albedo is grey (the bake traces one channel).
    let (mesh, _, sources) =
        prt_io::asset::merge_with(&s, [0.5; 3], prt_io::asset::AlbedoChoice::Asset).unwrap();
    assert!(mesh.albedo().is_grey(), "{:?}", mesh.albedo());
    assert!(
        sources[0].ends_with("checker.png output g (uv0)"),
        "{sources:?}"
    );
}

#[test]
fn face_varying_uvs_average_a_points_corners() {
    // Two triangles sharing points 0 and 2. Point 0 has UV (0.25, 0.25) (texel B) in the
    // first and (0.75, 0.25) (texel A) in the second: its albedo is the mean.
    let d = tempfile::tempdir().unwrap();
    write_checker(&d.path().join("checker.png"));
    let text = texture_stage(
        CLAMP,
        "rgb",
        "        texCoord2f[] primvars:uv0 = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), \
             (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)] (\n            \
             interpolation = \"faceVarying\"\n        )",
    )
    .replace(
        "int[] faceVertexCounts = [4]",
        "int[] faceVertexCounts = [3, 3]",
    )
    .replace(
        "int[] faceVertexIndices = [0, 1, 2, 3]",
        "int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]",
    );
    let s = read_in(d.path(), &text);
    let m = &s.meshes[0];
    let loaded = m.material.as_ref().unwrap().load().unwrap();
    let (a, b) = (linear(A, true), linear(B, true));
    let pv = loaded.per_vertex(m);
    let mean: [f64; 3] = std::array::from_fn(|j| (a[j] + b[j]) / 2.0);
    // Point 2 has (0.75, 0.75) (texel B) at both its corners; point 3 (0.25, 0.75) is A.
    for (v, w) in pv.iter().zip([mean, a, b, a]) {
        assert!(close(*v, w), "{pv:?}");
    }
    // at() uses the triangle's own corners: point 0 of triangle 1 is A.
    assert!(close(loaded.at(m, 1, [1.0, 0.0, 0.0]), a));
}

#[test]
fn missing_texture_names_the_file_and_the_material() {
    let d = tempfile::tempdir().unwrap();
    let s = read_in(d.path(), &texture_stage(CLAMP, "rgb", VERTEX_UV));
    let mat = s.meshes[0].material.as_ref().unwrap();
    let MaterialColor::Texture(t) = &mat.source else {
        panic!()
    };
    // openusd did not find it: anchored to the layer's folder by hand.
    assert_eq!(t.file, d.path().join("./checker.png"));
    let e = mat.load().unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, IoError::Input { .. })
            && msg.contains("checker.png")
            && msg.contains("no such texture file")
            && msg.contains("material /World/Looks/Mat"),
        "{msg}"
    );
}

#[test]
fn texture_authored_in_a_sublayer_is_anchored_to_that_layer() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("sub")).unwrap();
    write_checker(&d.path().join("sub/checker.png"));
    std::fs::write(
        d.path().join("sub/looks.usda"),
        "#usda 1.0\nover \"World\"\n{\n    over \"Looks\"\n    {\n        over \"Mat\"\n        \
             {\n            over \"Tex\"\n            {\n                \
             asset inputs:file = @./checker.png@\n            }\n        }\n    }\n}\n",
    )
    .unwrap();
    let text = texture_stage(CLAMP, "rgb", VERTEX_UV)
        .replace("                asset inputs:file = @./checker.png@\n", "")
        .replace(
            "#usda 1.0\n",
            "#usda 1.0\n(\n    subLayers = [@sub/looks.usda@]\n)\n",
        );
    let s = read_in(d.path(), &text);
    let MaterialColor::Texture(t) = &s.meshes[0].material.as_ref().unwrap().source else {
        panic!("{:?}", s.meshes[0].material)
    };
    assert_eq!(t.file, d.path().join("sub/checker.png"));
}

#[test]
fn unmodelled_networks_warn_and_give_no_material_albedo() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        // Another surface shader.
        (
            stage(
                "",
                BIND,
                "                uniform token info:id = \"ND_standard_surface_surfaceshader\"",
                "",
            ),
            "info:id ND_standard_surface_surfaceshader), not a UsdPreviewSurface",
        ),
        // The binding targets a Shader.
        (
            stage(
                "",
                "        rel material:binding = </World/Looks/Mat/PBR>",
                PREVIEW,
                "",
            ),
            "the binding targets a Shader prim, not a Material",
        ),
        // The material's UV primvar is not on the mesh.
        (
            texture_stage(CLAMP, "rgb", ""),
            "the texture's UV primvar primvars:uv0 is not read on the mesh",
        ),
        // Alpha is not a colour.
        (
            texture_stage(CLAMP, "a", VERTEX_UV),
            "/World/Looks/Mat/Tex.outputs:a, not rgb, r, g or b",
        ),
    ];
    for (text, why) in cases {
        let s = read_in(d.path(), &text);
        assert!(s.meshes[0].material.is_none(), "{why}");
        assert!(
            s.warnings.len() == 1
                && s.warnings[0].starts_with("/World/Quad: bound material /World/Looks/Mat")
                && s.warnings[0].contains(why)
                && s.warnings[0].ends_with("material albedo not used"),
            "{why}: {:?}",
            s.warnings
        );
    }
}

/// Binary fractions: exact in color3f.
const RED: [f64; 3] = [0.5, 0.25, 0.125];
const DIFFUSE: &str = "                color3f inputs:diffuseColor = (0.5, 0.25, 0.125)";
const GREY: &str = "        color3f[] primvars:displayColor = [(0.75, 0.75, 0.75)]";

fn merged(text: &str, choice: AlbedoChoice) -> (Albedo, Vec<String>, Vec<String>) {
    let d = tempfile::tempdir().unwrap();
    let s = read_in(d.path(), text);
    let (mesh, _, sources) = merge_with(&s, [0.375; 3], choice).unwrap();
    (mesh.albedo().clone(), sources, s.warnings)
}

#[test]
fn constant_material_bound_on_the_mesh_or_inherited_from_the_parent() {
    let want_words = "material /World/Looks/Mat: UsdPreviewSurface diffuseColor \
                              (0.5, 0.25, 0.125)";
    for (parent, mesh) in [("", BIND), (BIND, "")] {
        let text = stage(parent, mesh, &format!("{PREVIEW}\n{DIFFUSE}"), "");
        let (albedo, sources, warnings) = merged(&text, AlbedoChoice::Asset);
        // One prim with a constant: per vertex (the merge's layout), the colour at all 4.
        assert_eq!(albedo, Albedo::PerVertex(vec![RED; 4]), "parent {parent:?}");
        assert_eq!(sources, [want_words]);
        assert!(warnings.is_empty(), "{warnings:?}");
    }
    // color3f 0.8 is the f32 0.800000011920929 widened: the plan says 0.8.
    let pbr = format!("{PREVIEW}\n                color3f inputs:diffuseColor = (0.8, 0.8, 0.8)");
    let (albedo, sources, _) = merged(&stage("", BIND, &pbr, ""), AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![[f64::from(0.8f32); 3]; 4]));
    assert!(albedo.is_grey());
    assert!(
        sources[0].ends_with("diffuseColor (0.8, 0.8, 0.8)"),
        "{sources:?}"
    );
    // Unauthored diffuseColor: the UsdPreviewSurface fallback 0.18.
    let (albedo, _, _) = merged(&stage("", BIND, PREVIEW, ""), AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![[0.18; 3]; 4]));
}

#[test]
fn material_beats_display_color_override_beats_both() {
    let text = stage(
        "",
        &format!("{BIND}\n{GREY}"),
        &format!("{PREVIEW}\n{DIFFUSE}"),
        "",
    );
    let (albedo, sources, _) = merged(&text, AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![RED; 4]));
    assert!(
        sources[0].starts_with("material /World/Looks/Mat"),
        "{sources:?}"
    );
    // Override: the default, whatever the asset says.
    let (albedo, sources, _) = merged(&text, AlbedoChoice::Override);
    assert_eq!(albedo, Albedo::Constant([0.375; 3]));
    assert_eq!(sources, ["default 0.375 (override)"]);
    // merge() keeps reading displayColor only.
    let d = tempfile::tempdir().unwrap();
    let (mesh, _) = merge(&read_in(d.path(), &text), [0.375; 3]).unwrap();
    assert_eq!(mesh.albedo(), &Albedo::PerVertex(vec![[0.75; 3]; 4]));
    // No material, no displayColor: the default, in words.
    let (albedo, sources, _) = merged(&stage("", "", PREVIEW, ""), AlbedoChoice::Asset);
    assert_eq!(
        (albedo, sources),
        (
            Albedo::Constant([0.375; 3]),
            vec!["default 0.375".to_string()]
        )
    );
}

#[test]
fn all_purpose_binding_first_then_preview() {
    // Only a preview binding: used.
    let preview = "        rel material:binding:preview = </World/Looks/Mat>";
    let pbr = format!("{PREVIEW}\n{DIFFUSE}");
    let (albedo, _, _) = merged(&stage("", preview, &pbr, ""), AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![RED; 4]));
    // An allPurpose binding on the parent beats a preview binding on the mesh: the
    // parent's targets a second material, green.
    let green = "        def Material \"Green\"\n        {\n            \
                         token outputs:surface.connect = </World/Looks/Green/PBR.outputs:surface>\n            \
                         def Shader \"PBR\"\n            {\n                \
                         uniform token info:id = \"UsdPreviewSurface\"\n                \
                         color3f inputs:diffuseColor = (0, 1, 0)\n                \
                         token outputs:surface\n            }\n        }";
    let text = stage(
        "        rel material:binding = </World/Looks/Green>",
        preview,
        &pbr,
        "",
    )
    .replace(
        "        def Material \"Mat\"",
        &format!("{green}\n        def Material \"Mat\""),
    );
    let (albedo, sources, _) = merged(&text, AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![[0.0, 1.0, 0.0]; 4]));
    assert!(
        sources[0].starts_with("material /World/Looks/Green:"),
        "{sources:?}"
    );
}

#[test]
fn unmodelled_material_falls_back_to_display_color_with_a_warning() {
    let text = stage(
        "",
        &format!("{BIND}\n{GREY}"),
        "                uniform token info:id = \"ND_standard_surface_surfaceshader\"",
        "",
    );
    let (albedo, sources, warnings) = merged(&text, AlbedoChoice::Asset);
    assert_eq!(albedo, Albedo::PerVertex(vec![[0.75; 3]; 4]));
    assert_eq!(sources, ["displayColor (constant)"]);
    assert!(
        warnings.len() == 1 && warnings[0].contains("not a UsdPreviewSurface"),
        "{warnings:?}"
    );
}

#[test]
fn missing_texture_fails_the_merge_naming_file_and_material() {
    let d = tempfile::tempdir().unwrap();
    let more = "            def Shader \"Tex\"\n            {\n                \
                        uniform token info:id = \"UsdUVTexture\"\n                \
                        asset inputs:file = @gone.png@\n                \
                        float2 inputs:st.connect = </World/Looks/Mat/Reader.outputs:result>\n                \
                        float3 outputs:rgb\n            }\n            \
                        def Shader \"Reader\"\n            {\n                \
                        uniform token info:id = \"UsdPrimvarReader_float2\"\n                \
                        token inputs:varname = \"st\"\n                \
                        float2 outputs:result\n            }";
    let st = "        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (\n            \
                      interpolation = \"vertex\"\n        )";
    let pbr = format!(
        "{PREVIEW}\n                color3f inputs:diffuseColor.connect = \
                 </World/Looks/Mat/Tex.outputs:rgb>"
    );
    let s = read_in(d.path(), &stage("", &format!("{BIND}\n{st}"), &pbr, more));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let e = merge_with(&s, [0.5; 3], AlbedoChoice::Asset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&d.path().join("gone.png").display().to_string())
            && e.contains("material /World/Looks/Mat"),
        "{e}"
    );
    // Override does not read the texture.
    assert!(merge_with(&s, [0.5; 3], AlbedoChoice::Override).is_ok());
}

#[test]
fn non_finite_colours_are_data_errors_naming_file_prim_and_attribute() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("a.usda");
    let read = |text: &str| {
        std::fs::write(&p, text).unwrap();
        prt_io::usd::read_scene(&p, None)
    };
    for bad in ["inf", "-inf", "nan"] {
        // diffuseColor, also through a Material interface input.
        let pbr =
            format!("{PREVIEW}\n                color3f inputs:diffuseColor = ({bad}, 0.5, 0.5)");
        let e = read(&stage("", BIND, &pbr, "")).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, IoError::Data { .. })
                && msg.contains("a.usda")
                && msg.contains("/World/Quad: bound material /World/Looks/Mat: ")
                && msg.contains("/World/Looks/Mat/PBR.inputs:diffuseColor = [")
                && msg.contains("is not finite"),
            "{bad}: {msg}"
        );
        // displayColor.
        let dc = format!("        color3f[] primvars:displayColor = [(0.5, {bad}, 0.5)]");
        let e = read(&stage("", &dc, PREVIEW, "")).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, IoError::Data { .. })
                && msg.contains("a.usda")
                && msg.contains("/World/Quad: primvars:displayColor value 0 = [")
                && msg.contains("is not finite"),
            "{bad}: {msg}"
        );
    }
    // A finite value above 1 keeps the clamp with a count.
    let pbr = format!("{PREVIEW}\n                color3f inputs:diffuseColor = (2, 0.5, 0.5)");
    let s = read(&stage("", BIND, &pbr, "")).unwrap();
    assert_eq!(
        s.meshes[0].material.as_ref().unwrap().source,
        MaterialColor::Constant([1.0, 0.5, 0.5])
    );
    assert_eq!(
        s.warnings,
        ["/World/Quad: material /World/Looks/Mat: 1 diffuseColor channels clamped to [0, 1]"]
    );
}

#[test]
fn texture_packaged_inside_a_usdz_reads_as_the_unpackaged_one() {
    let d = tempfile::tempdir().unwrap();
    write_checker(&d.path().join("checker.png"));
    let text = texture_stage(CLAMP, "rgb", VERTEX_UV);
    let loose = read_in(d.path(), &text);
    let want = {
        let m = &loose.meshes[0];
        m.material.as_ref().unwrap().load().unwrap().per_vertex(m)
    };
    // The same layer and texture in a package (stored, 64-byte aligned, as the spec says); the
    // loose checker is removed so that only the packaged one can be read.
    let pkg = d.path().join("sub/pkg.usdz");
    std::fs::create_dir(d.path().join("sub")).unwrap();
    let mut w = openusd::usdz::ArchiveWriter::create(&pkg).unwrap();
    w.add_layer("scene.usda", text.as_bytes()).unwrap();
    w.add_layer(
        "checker.png",
        &std::fs::read(d.path().join("checker.png")).unwrap(),
    )
    .unwrap();
    w.finish().unwrap();
    std::fs::remove_file(d.path().join("checker.png")).unwrap();
    let s = prt_io::usd::read_scene(&pkg, None).unwrap();
    let m = &s.meshes[0];
    let mat = m.material.as_ref().unwrap();
    let MaterialColor::Texture(t) = &mat.source else {
        panic!("{:?}", mat.source)
    };
    assert!(
        t.file.to_string_lossy().ends_with("pkg.usdz[checker.png]"),
        "{}",
        t.file.display()
    );
    // The same texels: the same samples, bit for bit.
    assert_eq!(mat.load().unwrap().per_vertex(m), want);
    // A packaged texture that is not in the package names the entry.
    let pkg2 = d.path().join("sub/missing.usdz");
    let mut w = openusd::usdz::ArchiveWriter::create(&pkg2).unwrap();
    w.add_layer("scene.usda", text.as_bytes()).unwrap();
    w.finish().unwrap();
    let s = prt_io::usd::read_scene(&pkg2, None).unwrap();
    let e = s.meshes[0].material.as_ref().unwrap().load().unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("missing.usdz[checker.png]")
            && msg.contains("no such texture in the usdz package"),
        "{msg}"
    );
}
