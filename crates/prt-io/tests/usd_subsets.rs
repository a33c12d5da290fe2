//! `GeomSubset` material bindings (`prt_io::usd::material`, "GeomSubsets"): the subsets read,
//! the per-face albedo of the merged bake mesh, a bake's exit radiance under a uniform probe,
//! and the warnings for what the reader cannot honour.

use prt_core::bake::{Albedo, Bake, BakeSettings, Bounces, TransferKind};
use prt_core::tracer::ObvhsTracer;
use prt_io::asset::{merge_with, AlbedoChoice};
use prt_io::usd::{read_scene, MaterialColor, Scene};
use prt_io::IoError;

/// Binary fractions: exact in color3f and through the merge.
const RED: [f64; 3] = [0.75, 0.125, 0.25];
const BLUE: [f64; 3] = [0.0625, 0.5, 0.875];
const GREY: [f64; 3] = [0.5; 3];

/// A `UsdPreviewSurface` material `/World/Looks/<name>` with a constant `diffuseColor`.
fn material(name: &str, c: [f64; 3]) -> String {
    format!(
        "        def Material \"{name}\"\n        {{\n            \
         token outputs:surface.connect = </World/Looks/{name}/PBR.outputs:surface>\n            \
         def Shader \"PBR\"\n            {{\n                \
         uniform token info:id = \"UsdPreviewSurface\"\n                \
         color3f inputs:diffuseColor = ({}, {}, {})\n                \
         token outputs:surface\n            }}\n        }}\n",
        c[0], c[1], c[2]
    )
}

/// A `GeomSubset` child `name` of family `family` over `indices`, with `extra` lines.
fn subset(name: &str, family: &str, indices: &str, extra: &str) -> String {
    format!(
        "        def GeomSubset \"{name}\"\n        {{\n            \
         uniform token familyName = \"{family}\"\n            \
         int[] indices = [{indices}]\n{extra}        }}\n"
    )
}

fn bind(m: &str) -> String {
    format!("            rel material:binding = </World/Looks/{m}>\n")
}

/// A strip of three unit quads in z = 0 (faces 0, 1, 2 from x = 0 to 3), bound to Grey, with
/// `children` (GeomSubsets) and `mesh` (more mesh lines); materials Red, Blue, Grey and a
/// MaterialX-only one, `Other`.
fn strip(mesh: &str, children: &str) -> String {
    format!(
        r#"#usda 1.0
def Xform "World"
{{
    def Mesh "Strip"
    {{
        int[] faceVertexCounts = [4, 4, 4]
        int[] faceVertexIndices = [0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0), (3, 1, 0)]
        rel material:binding = </World/Looks/Grey>
{mesh}
{children}    }}
    def Scope "Looks"
    {{
{red}{blue}{grey}        def Material "Other"
        {{
            token outputs:surface.connect = </World/Looks/Other/PBR.outputs:surface>
            def Shader "PBR"
            {{
                uniform token info:id = "ND_standard_surface_surfaceshader"
                token outputs:surface
            }}
        }}
    }}
}}
"#,
        red = material("Red", RED),
        blue = material("Blue", BLUE),
        grey = material("Grey", GREY),
    )
}

fn read(text: &str) -> Result<Scene, IoError> {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("strip.usda");
    std::fs::write(&p, text).unwrap();
    read_scene(&p, None)
}

/// The merged per-triangle albedo, the albedo words and the warnings.
fn merged(text: &str) -> (Albedo, Vec<String>, Vec<String>) {
    let s = read(text).unwrap();
    let (mesh, _, words) = merge_with(&s, [0.375; 3], AlbedoChoice::Asset).unwrap();
    (mesh.albedo().clone(), words, s.warnings)
}

/// Triangles per face: each quad is a fan of two.
fn per_triangle(faces: [[f64; 3]; 3]) -> Albedo {
    Albedo::PerFace(faces.iter().flat_map(|&c| [c, c]).collect())
}

#[test]
fn subset_materials_give_per_face_albedo() {
    let children = subset("Left", "materialBind", "0", &bind("Red"))
        + &subset("Middle", "materialBind", "1", &bind("Blue"));
    let text = strip("", &children);
    let s = read(&text).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let m = &s.meshes[0];
    let subsets: Vec<(&str, &[u32], &MaterialColor)> = m
        .subsets
        .iter()
        .map(|s| (s.path.as_str(), &s.faces[..], &s.material.source))
        .collect();
    assert_eq!(
        subsets,
        [
            (
                "/World/Strip/Left",
                &[0u32][..],
                &MaterialColor::Constant(RED)
            ),
            (
                "/World/Strip/Middle",
                &[1][..],
                &MaterialColor::Constant(BLUE)
            ),
        ]
    );
    // Face 2 is in no subset: the mesh's own material.
    let (albedo, words, _) = merged(&text);
    assert_eq!(albedo, per_triangle([RED, BLUE, GREY]));
    assert_eq!(
        words,
        [
            "material /World/Looks/Grey: UsdPreviewSurface diffuseColor (0.5, 0.5, 0.5); \
          GeomSubset /World/Strip/Left (1 faces): material /World/Looks/Red: UsdPreviewSurface \
          diffuseColor (0.75, 0.125, 0.25); GeomSubset /World/Strip/Middle (1 faces): material \
          /World/Looks/Blue: UsdPreviewSurface diffuseColor (0.0625, 0.5, 0.875)"
        ]
    );
}

#[test]
fn unshadowed_exit_radiance_under_a_uniform_probe_is_the_subset_albedo() {
    // An unoccluded plane, unshadowed diffuse transfer, no bounces: T_0 = rho/pi * int Y_0 cos
    // = rho / (2 sqrt(pi)) and a uniform probe of radiance 1 has L_0 = 2 sqrt(pi), so the exit
    // radiance T_0 L_0 is the albedo itself, per colour channel and per face.
    let children = subset("Left", "materialBind", "0", &bind("Red"))
        + &subset("Middle", "materialBind", "1", &bind("Blue"));
    let s = read(&strip("", &children)).unwrap();
    let (mesh, _, _) = merge_with(&s, [0.375; 3], AlbedoChoice::Asset).unwrap();
    let settings = BakeSettings {
        bands: 2,
        kind: TransferKind::Unshadowed,
        bounces: Bounces::Fixed(0),
        ..BakeSettings::default()
    };
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    let out = Bake::new(&mesh, settings).unwrap().run(&tracer).unwrap();
    assert_eq!(out.channels, 3);
    let l0 = 2.0 * std::f64::consts::PI.sqrt();
    let faces = [RED, RED, BLUE, BLUE, GREY, GREY];
    for (t, corners) in out.points.corner_points.iter().enumerate() {
        for &p in corners {
            for (c, want) in faces[t].iter().enumerate() {
                let got = out.transfer_of(p as usize, c)[0] * l0;
                // The estimator of a constant over the hemisphere: exact up to f32 storage
                // and the sample sum's rounding.
                assert!(
                    (got - want).abs() < 1e-5,
                    "triangle {t} channel {c}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn overlapping_subsets_first_wins_with_a_warning() {
    // Face 1 is in both: Left (first in namespace order) keeps it.
    let children = subset("Left", "materialBind", "0, 1", &bind("Red"))
        + &subset("Middle", "materialBind", "1, 2", &bind("Blue"));
    let (albedo, _, warnings) = merged(&strip("", &children));
    assert_eq!(albedo, per_triangle([RED, RED, BLUE]));
    assert_eq!(
        warnings,
        [
            "/World/Strip: 1 faces are in both materialBind GeomSubsets /World/Strip/Left and \
          /World/Strip/Middle (subsetFamily:materialBind:familyType unrestricted; materialBind \
          subsets should not overlap): they take /World/Strip/Left's material, the first in \
          namespace order"
        ]
    );
}

#[test]
fn subsets_that_cannot_be_honoured_warn_naming_the_prim() {
    let cases = [
        // Another family: USD ignores its binding.
        (
            subset("Left", "other", "0", &bind("Red")),
            "/World/Strip/Left: the GeomSubset binds a material but its familyName is \"other\", \
             not \"materialBind\": the binding is ignored, as USD ignores it",
        ),
        // Another element type.
        (
            subset(
                "Left",
                "materialBind",
                "0",
                &format!(
                    "{}            uniform token elementType = \"point\"\n",
                    bind("Red")
                ),
            ),
            "/World/Strip/Left: materialBind GeomSubset of elementType \"point\": only face \
             subsets bind materials: ignored, its elements take the mesh's albedo",
        ),
        // A network this reader does not model.
        (
            subset("Left", "materialBind", "0", &bind("Other")),
            "/World/Strip/Left: bound material /World/Looks/Other: outputs:surface connects to \
             /World/Looks/Other/PBR (info:id ND_standard_surface_surfaceshader), not a \
             UsdPreviewSurface: material albedo not used",
        ),
    ];
    for (children, want) in cases {
        let (albedo, _, warnings) = merged(&strip("", &children));
        // Every face takes the mesh's material (constant: per vertex, the merge's layout).
        assert_eq!(albedo, Albedo::PerVertex(vec![GREY; 8]), "{want}");
        assert_eq!(warnings.first().map(String::as_str), Some(want));
    }
    // A partition that leaves a face out, and a subset without its own binding (inherits the
    // mesh's: no subset material, no warning of its own).
    let children = subset("Left", "materialBind", "0", &bind("Red"))
        + &subset("Middle", "materialBind", "1", "");
    let mesh = "        uniform token subsetFamily:materialBind:familyType = \"partition\"";
    let (albedo, _, warnings) = merged(&strip(mesh, &children));
    assert_eq!(albedo, per_triangle([RED, GREY, GREY]));
    assert_eq!(
        warnings,
        ["/World/Strip: subsetFamily:materialBind:familyType is partition but 1 faces are in no \
          materialBind GeomSubset: they take the mesh's albedo"]
    );
}

#[test]
fn subset_index_out_of_range_is_a_data_error() {
    let e = read(&strip(
        "",
        &subset("Left", "materialBind", "0, 3", &bind("Red")),
    ))
    .unwrap_err();
    assert!(
        matches!(e, IoError::Data { .. })
            && e.to_string().contains("strip.usda")
            && e.to_string().contains(
                "/World/Strip: GeomSubset /World/Strip/Left: indices[1] = 3 is not a face of \
                 the mesh (0..3)"
            ),
        "{e}"
    );
}
