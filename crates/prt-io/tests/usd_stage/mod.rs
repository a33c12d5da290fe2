//! Small usda stages for the material and GeomSubset tests: a quad bound to one material, the
//! texture network around it, and a 2x2 checker PNG with its decoding oracle.
#![allow(dead_code)] // Each test binary uses its own part.

use prt_io::usd::{read_scene, Scene};
use std::path::Path;

/// A stage: `/World` (authoring `parent`), the unit quad `/World/Quad` (points 0..3 at
/// (0,0) (1,0) (1,1) (0,1), one face, authoring `mesh`), and the Material
/// `/World/Looks/Mat` whose `outputs:surface` connects to the shader `/World/Looks/Mat/PBR`
/// (`pbr`: its info:id and inputs), with `more` as further children of the Material.
pub fn stage(parent: &str, mesh: &str, pbr: &str, more: &str) -> String {
    format!(
        r#"#usda 1.0
def Xform "World"
{{
{parent}
    def Mesh "Quad"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
{mesh}
    }}
    def Scope "Looks"
    {{
        def Material "Mat"
        {{
            token outputs:surface.connect = </World/Looks/Mat/PBR.outputs:surface>
            def Shader "PBR"
            {{
{pbr}
                token outputs:surface
            }}
{more}
        }}
    }}
}}
"#
    )
}

pub const BIND: &str = "        rel material:binding = </World/Looks/Mat>";
pub const PREVIEW: &str = "                uniform token info:id = \"UsdPreviewSurface\"";

pub fn read_in(dir: &Path, text: &str) -> Scene {
    let p = dir.join("a.usda");
    std::fs::write(&p, text).unwrap();
    read_scene(&p, None).unwrap()
}

/// The checker's two colours (8-bit sRGB-encoded), A at the top-left and bottom-right
/// texels, B at the others.
pub const A: [u8; 3] = [200, 100, 50];
pub const B: [u8; 3] = [20, 150, 250];

/// Writes the 2x2 checker as an 8-bit RGB PNG (no gAMA chunk: `auto` is sRGB).
pub fn write_checker(path: &Path) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, 2, 2);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = [A, B, B, A].concat();
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

/// The oracle of an 8-bit channel: IEC 61966-2-1 decoding (or none), rounded to f32 as the
/// texture is stored (the comparisons allow 1e-6: the decoder may round one ulp apart).
pub fn linear(c: [u8; 3], srgb: bool) -> [f64; 3] {
    c.map(|v| {
        let x = f64::from(v) / 255.0;
        let y = if !srgb {
            x
        } else if x <= 0.04045 {
            x / 12.92
        } else {
            ((x + 0.055) / 1.055).powf(2.4)
        };
        f64::from(y as f32)
    })
}

pub fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
}

/// A texture network: UsdUVTexture `Tex` reading `./checker.png` with `tex` inputs, its st
/// from a primvar reader whose varname connects to the Material's interface input
/// `inputs:frame:stPrimvarName = "uv0"` (the usual Pixar layout).
pub fn texture_stage(tex: &str, output: &str, mesh_uv: &str) -> String {
    let pbr = format!(
        "{PREVIEW}\n                color3f inputs:diffuseColor.connect = \
             </World/Looks/Mat/Tex.outputs:{output}>"
    );
    let more = format!(
        r#"            string inputs:frame:stPrimvarName = "uv0"
            def Shader "Tex"
            {{
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./checker.png@
                float2 inputs:st.connect = </World/Looks/Mat/Reader.outputs:result>
{tex}
                float3 outputs:rgb
                float outputs:r
                float outputs:g
            }}
            def Shader "Reader"
            {{
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname.connect = </World/Looks/Mat.inputs:frame:stPrimvarName>
                float2 outputs:result
            }}"#
    );
    stage("", &format!("{BIND}\n{mesh_uv}"), &pbr, &more)
}

pub const VERTEX_UV: &str =
    "        texCoord2f[] primvars:uv0 = [(0, 0), (1, 0), (1, 1), (0, 1)] (\n            \
                             interpolation = \"vertex\"\n        )";
pub const CLAMP: &str = "                token inputs:wrapS = \"clamp\"\n                \
                         token inputs:wrapT = \"clamp\"";
