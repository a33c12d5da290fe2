//! USD output as a binary crate file (`.usdc`, and `.usd`): the same layer as the `.usda`
//! writer ([`super::write`]), same prims, primvars, customData and customLayerData, in the
//! binary form usd-core reads with no text parsing (4 bytes per float instead of ~10).
//!
//! **Why our own writer.** openusd 0.6.0, the version this workspace pins, writes usdc, but it
//! has no way to write a `TfTokenVector`: `primChildren` and `properties` go out as `token[]`
//! arrays, which usd-core ignores, so every prim of its output is missing there. That is in
//! the crate's value encoding, not in the layer data we would hand it, so it cannot be worked
//! around from our side. The openusd releases that fix it need a newer Rust than this
//! workspace's toolchain. Our layers need a small, fixed subset of the format (four spec
//! types, a score of value types, list ops only for `apiSchemas`, relationship targets and
//! shader connections, no time samples or composition arcs besides the sublayer), so this module
//! writes exactly that, byte for byte under our control, checked against usd-core by the
//! Python tests and read back by openusd 0.6.0's usdc reader in the unit tests.
//!
//! - `layer`: the layer as Sdf specs and fields.
//! - `crate_file`: the crate-file tables, value encoding, sections and TOC (version 0.8.0).
//! - `coding`: integer coding and LZ4 framing of the compressed parts.
//!
//! Float arrays are written uncompressed (valid in every version). A non-finite value is an
//! error, never written, as in the text writer. The file is built in memory and written
//! atomically (temporary file, then rename).

mod coding;
mod crate_file;
mod layer;

use super::write::{LayerInfo, PrimTransfer, TransferMeta};
use crate::IoError;
use std::path::Path;

/// The layer as crate-file bytes. Errors on non-finite values or inconsistent lengths (bugs in
/// the caller, reported rather than written).
pub fn to_usdc(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<Vec<u8>, String> {
    layer::to_crate(layer, prims, meta)
}

/// Builds and writes the layer atomically.
pub fn write_usdc(
    path: &Path,
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<(), IoError> {
    let bytes = to_usdc(layer, prims, meta).map_err(|m| IoError::output(path, m))?;
    crate::output::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::usd::primvars::Interpolation;
    use crate::usd::transfer_primvars::TransferPrimvars;
    use crate::usd::write::{to_usda, Geometry, Meta, TextureBinding, TextureFile};
    use openusd::sdf::{self, AbstractData};
    use prt_core::transfer::{Layout, Transfer};
    use std::collections::BTreeMap;

    fn layer(sub: Option<&str>, version: &str) -> LayerInfo {
        LayerInfo {
            sublayer: sub.map(Into::into),
            up_axis: "Z".into(),
            meters_per_unit: 0.01,
            default_prim: Some("World".into()),
            custom: vec![
                ("prtbake:version".into(), Meta::Str(version.into())),
                ("prtbake:rays".into(), Meta::Int(-(1 << 40))),
                ("prtbake:seconds".into(), Meta::Double(1.0 / 3.0)),
            ],
            replaces: Default::default(),
        }
    }

    fn meta() -> TransferMeta {
        TransferMeta {
            bands: 2,
            kind: "interreflected".into(),
            light: None,
        }
    }

    /// A self-contained stage: two meshes under one Xform, one with normals and a glossy
    /// matrix, faceVertexIndices long enough to be written compressed.
    fn flat_prims() -> Vec<PrimTransfer> {
        let n = 20usize;
        let points: Vec<[f32; 3]> = (0..n)
            .map(|i| [i as f32 * 0.1, (i * i) as f32 / 7.0, -1e-30 * i as f32])
            .collect();
        let tris: Vec<u32> = (0..n as u32 - 2).flat_map(|i| [0, i + 1, i + 2]).collect();
        let g = Geometry {
            points: points.clone(),
            face_vertex_counts: vec![3; n - 2],
            face_vertex_indices: tris.clone(),
            normals: Some((vec![[0.0, 0.0, 1.0]; n], Interpolation::Vertex)),
            uv: None,
        };
        let vals = |k: usize| (0..k).map(|i| (i as f32).sin() * 1e3).collect::<Vec<f32>>();
        // Values in the USD layout, as the file holds them.
        let usd = |l: Layout, k: usize| Transfer::from_usd(l, &vals(k)).unwrap();
        let a = PrimTransfer {
            path: "/World/Group/A".into(),
            primvars: TransferPrimvars {
                interpolation: Interpolation::Vertex,
                transfer: usd(Layout::vectors(2, 3), n * 4 * 3),
                matrix: Some(usd(Layout::matrices(2, 1), n * 16)),
                error: Some(vals(n)),
            },
            geometry: Some(g.clone()),
            texture: None,
        };
        let b = PrimTransfer {
            path: "/World/B".into(),
            primvars: TransferPrimvars {
                interpolation: Interpolation::FaceVarying,
                transfer: usd(Layout::vectors(2, 1), tris.len() * 4),
                matrix: None,
                error: Some(vals(tris.len())),
            },
            geometry: Some(Geometry { normals: None, ..g }),
            texture: None,
        };
        vec![a, b]
    }

    /// Per-texel bindings on both prims (two of them named `A`, so the material names get a
    /// suffix), with the UV set on the flattened meshes.
    pub(crate) fn textured(mut prims: Vec<PrimTransfer>) -> Vec<PrimTransfer> {
        let binding = |k: usize| TextureBinding {
            uv_primvar: "st".into(),
            width: 64,
            height: 32 + k as u32,
            full: format!("./tex/A{k}.exr"),
            glossy: None,
            files: vec![
                TextureFile {
                    asset: format!("./tex/A{k}_0.exr"),
                    inputs: vec!["c0".into(), "c1".into(), "c2".into()],
                },
                TextureFile {
                    asset: format!("./tex/A{k}_1.exr"),
                    inputs: vec!["c3".into()],
                },
            ],
        };
        for (k, p) in prims.iter_mut().enumerate() {
            p.texture = Some(binding(k));
            if let Some(g) = &mut p.geometry {
                let n = match p.primvars.interpolation {
                    Interpolation::Vertex => g.points.len(),
                    Interpolation::FaceVarying => g.face_vertex_indices.len(),
                };
                let uv = (0..n)
                    .map(|i| [i as f32 / 7.0, 1.0 - i as f32 * 0.01])
                    .collect();
                g.uv = Some(("st".into(), uv, p.primvars.interpolation));
            }
        }
        prims[1].path = "/World/Group2/A".into();
        prims
    }

    fn override_prims() -> Vec<PrimTransfer> {
        flat_prims()
            .into_iter()
            .map(|p| PrimTransfer {
                geometry: None,
                texture: None,
                ..p
            })
            .collect()
    }

    type Specs = BTreeMap<String, (sdf::SpecType, BTreeMap<String, sdf::Value>)>;

    fn specs(d: &dyn AbstractData) -> Specs {
        d.spec_paths()
            .into_iter()
            .map(|p| {
                let fields = d
                    .list_fields(&p)
                    .unwrap_or_default()
                    .into_iter()
                    .map(|f| {
                        let v = d.get_field(&p, &f).unwrap().into_owned();
                        (f, v)
                    })
                    .collect();
                (p.to_string(), (d.spec_type(&p).unwrap(), fields))
            })
            .collect()
    }

    fn read_back(bytes: Vec<u8>) -> Specs {
        let d = openusd::usdc::CrateData::open(std::io::Cursor::new(bytes), true).unwrap();
        specs(&d)
    }

    /// Every spec, field and value of the usdc output, read by openusd 0.6.0's usdc reader,
    /// equals what its usda parser reads from the text writer's output of the same layer.
    #[test]
    fn same_specs_and_values_as_the_usda_output() {
        let no_default = LayerInfo {
            default_prim: None,
            ..layer(Some("a.usd"), "0.1.0")
        };
        for (l, prims) in [
            (layer(None, "0.1.0"), flat_prims()),
            (layer(Some("../src/a b.usd"), "0.1.0"), override_prims()),
            (layer(None, "0.1.0"), textured(flat_prims())),
            (
                layer(Some("../src/a b.usd"), "0.1.0"),
                textured(override_prims()),
            ),
            (no_default, textured(override_prims())),
        ] {
            let bin = to_usdc(&l, &prims, &meta()).unwrap();
            assert_eq!(&bin[..8], b"PXR-USDC");
            assert_eq!(&bin[8..11], &[0, 8, 0]);
            let text = to_usda(&l, &prims, &meta()).unwrap();
            let want = specs(&openusd::usda::parse(&text).unwrap());
            let got = read_back(bin);
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                want.keys().collect::<Vec<_>>()
            );
            for (path, (ty, fields)) in &want {
                let (gty, gfields) = &got[path];
                assert_eq!(gty, ty, "{path}");
                // The usda parser leaves the attribute fields `custom` and `variability` out at
                // their fallbacks; usd-core's authors them, and so does the usdc writer.
                let mut gfields = gfields.clone();
                // Relationships alike: the usdc writer authors them uniform, as usd-core's
                // text reader does (`rel` in the text).
                if *ty == sdf::SpecType::Relationship {
                    assert_eq!(gfields.remove("custom"), Some(sdf::Value::Bool(false)));
                    let v = gfields.remove("variability");
                    assert_eq!(v, Some(sdf::Value::Variability(sdf::Variability::Uniform)));
                }
                if *ty == sdf::SpecType::Attribute {
                    assert_eq!(gfields.remove("custom"), Some(sdf::Value::Bool(false)));
                    let v = gfields.remove("variability").unwrap();
                    let want_v = fields
                        .get("variability")
                        .cloned()
                        .unwrap_or(sdf::Value::Variability(sdf::Variability::Varying));
                    assert_eq!(v, want_v, "{path}");
                    gfields.extend(
                        fields
                            .get_key_value("variability")
                            .map(|(k, v)| (k.clone(), v.clone())),
                    );
                }
                // `elementSize` is an `int` field in USD; the usda parser reads it as `int64`.
                let mut fields = fields.clone();
                if let Some(sdf::Value::Int64(n)) = fields.get("elementSize") {
                    let n = sdf::Value::Int(i32::try_from(*n).unwrap());
                    fields.insert("elementSize".into(), n);
                }
                assert_eq!(gfields, fields, "{path}");
            }
        }
    }

    /// The values read back equal the source data exactly (not only through the text).
    #[test]
    fn values_read_back_exactly() {
        let prims = flat_prims();
        let got = read_back(to_usdc(&layer(None, "v"), &prims, &meta()).unwrap());
        let a = &got["/World/Group/A.primvars:prt:transfer"].1["default"];
        let rgb: Vec<_> = prims[0]
            .primvars
            .transfer
            .to_usd()
            .chunks_exact(3)
            .map(|c| openusd::gf::Vec3f {
                x: c[0],
                y: c[1],
                z: c[2],
            })
            .collect();
        assert_eq!(a, &sdf::Value::Vec3fVec(rgb));
        let m = &got["/World/Group/A.primvars:prt:transferMatrix"].1["default"];
        assert_eq!(
            m,
            &sdf::Value::FloatVec(prims[0].primvars.matrix.as_ref().unwrap().to_usd())
        );
        let g = prims[1].geometry.as_ref().unwrap();
        let idx = &got["/World/B.faceVertexIndices"].1["default"];
        let want: Vec<i32> = g.face_vertex_indices.iter().map(|&i| i as i32).collect();
        assert!(want.len() >= 16, "written compressed");
        assert_eq!(idx, &sdf::Value::IntVec(want));
        let pts = &got["/World/B.points"].1["default"];
        let want = g.points.iter().map(|p| openusd::gf::Vec3f {
            x: p[0],
            y: p[1],
            z: p[2],
        });
        assert_eq!(pts, &sdf::Value::Vec3fVec(want.collect()));
        let sdf::Value::Dictionary(d) = &got["/"].1["customLayerData"] else {
            panic!("no customLayerData")
        };
        assert_eq!(d["prtbake:rays"], sdf::Value::Int64(-(1 << 40)));
        assert_eq!(d["prtbake:seconds"], sdf::Value::Double(1.0 / 3.0));
        let s = &got["/World/B.subdivisionScheme"].1;
        assert_eq!(
            s["variability"],
            sdf::Value::Variability(sdf::Variability::Uniform)
        );
    }

    /// Strings are stored as they are (openusd 0.6.0's usda parser keeps text escapes, so the
    /// comparison above uses plain strings).
    #[test]
    fn strings_are_stored_verbatim() {
        let v = "0.1.0 \"q\" \\ \n\t é";
        let got = read_back(to_usdc(&layer(None, v), &flat_prims(), &meta()).unwrap());
        let sdf::Value::Dictionary(d) = &got["/"].1["customLayerData"] else {
            panic!("no customLayerData")
        };
        assert_eq!(d["prtbake:version"], sdf::Value::String(v.into()));
    }

    /// Non-finite values and inconsistent data are errors, and nothing is written.
    #[test]
    fn refuses_non_finite_values_and_bad_layers() {
        let l = layer(None, "0.1.0");
        let err = |l: &LayerInfo, prims: &[PrimTransfer]| to_usdc(l, prims, &meta()).unwrap_err();
        let mut p = flat_prims();
        p[1].primvars.transfer[5] = f32::NAN; // grey: the file's value 5 too
        let e = err(&l, &p);
        assert!(
            e.contains("/World/B") && e.contains("primvars:prt:transfer"),
            "{e}"
        );
        assert!(e.contains("element 5: non-finite value NaN"), "{e}");
        let mut p = flat_prims();
        p[0].geometry.as_mut().unwrap().points[3][1] = f32::INFINITY;
        let e = err(&l, &p);
        assert!(
            e.contains("points") && e.contains("element 3: non-finite value inf"),
            "{e}"
        );
        let mut p = flat_prims();
        p[0].primvars.matrix.as_mut().unwrap()[0] = f32::NEG_INFINITY;
        assert!(err(&l, &p).contains("non-finite"));
        let mut bad = l.clone();
        bad.meters_per_unit = f64::NAN;
        assert!(err(&bad, &flat_prims()).contains("metersPerUnit: non-finite"));
        let mut bad = l.clone();
        bad.custom.push(("x".into(), Meta::Double(f64::INFINITY)));
        assert!(err(&bad, &flat_prims()).contains("non-finite"));
        let mut p = flat_prims();
        // One element fewer than the geometry's points.
        let t = &p[0].primvars.transfer;
        let short = t[..t.len() - t.layout().stride()].to_vec();
        p[0].primvars.transfer = Transfer::new(t.layout(), short).unwrap();
        assert!(err(&l, &p).contains("do not fill whole elements"));
        let mut p = flat_prims();
        p[1].path = "/World/1x".into();
        assert!(err(&l, &p).contains("not a valid prim name"));
        let mut p = flat_prims();
        p[1].path = p[0].path.clone();
        assert!(err(&l, &p).contains("appears twice"));
        // Texture bindings are checked as in the text writer.
        let mut p = textured(flat_prims());
        p[0].texture.as_mut().unwrap().files[1].inputs = vec!["c0".into()];
        assert!(err(&l, &p).contains("/World/Group/A: texture binding: shader input 'c0'"));
        let mut p = textured(flat_prims());
        p[1].geometry.as_mut().unwrap().uv.as_mut().unwrap().1[2][1] = f32::NAN;
        let e = err(&l, &p);
        assert!(
            e.contains("primvars:st") && e.contains("element 2: non-finite"),
            "{e}"
        );

        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("x.usdc");
        let mut p = flat_prims();
        p[0].primvars.error.as_mut().unwrap()[0] = f32::NAN;
        assert!(write_usdc(&out, &l, &p, &meta()).is_err());
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
        write_usdc(&out, &l, &flat_prims(), &meta()).unwrap();
        assert_eq!(
            std::fs::read(&out).unwrap(),
            to_usdc(&l, &flat_prims(), &meta()).unwrap()
        );
    }

    /// Write time at studio scale: a flattened 1.66M-vertex, 3.3M-triangle mesh with RGB
    /// transfer at 4 bands (16 coefficients), normals and the error primvar. Run with
    /// `cargo test --profile test -p prt-io --lib usdc_write_time -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn usdc_write_time() {
        let n = 1_660_000usize;
        let nt = 2 * n - 4;
        let p = PrimTransfer {
            path: "/Root/Mesh".into(),
            primvars: TransferPrimvars {
                interpolation: Interpolation::Vertex,
                transfer: Transfer::new(
                    Layout::vectors(4, 3),
                    (0..n * 48).map(|i| (i % 1013) as f32 * 1e-3).collect(),
                )
                .unwrap(),
                matrix: None,
                error: Some(vec![1e-3; n]),
            },
            geometry: Some(Geometry {
                points: (0..n).map(|i| [i as f32, 1.0, 2.0]).collect(),
                face_vertex_counts: vec![3; nt],
                face_vertex_indices: (0..nt as u32)
                    .flat_map(|t| [t / 2, t / 2 + 1, t / 2 + 2])
                    .collect(),
                normals: Some((vec![[0.0, 0.0, 1.0]; n], Interpolation::Vertex)),
                uv: None,
            }),
            texture: None,
        };
        let l = layer(None, "0.1.0");
        let m = TransferMeta {
            bands: 4,
            kind: "interreflected".into(),
            light: None,
        };
        let d = tempfile::tempdir().unwrap();
        let t = std::time::Instant::now();
        let encode = to_usdc(&l, std::slice::from_ref(&p), &m).unwrap().len();
        let encode_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        write_usdc(&d.path().join("big.usdc"), &l, std::slice::from_ref(&p), &m).unwrap();
        let usdc = t.elapsed().as_secs_f64();
        println!("usdc in memory: {encode_s:.2} s ({encode} bytes)");
        let usdc_size = std::fs::metadata(d.path().join("big.usdc")).unwrap().len();
        let t = std::time::Instant::now();
        crate::usd::write::write_usda(&d.path().join("big.usda"), &l, &[p], &m).unwrap();
        let usda = t.elapsed().as_secs_f64();
        let usda_size = std::fs::metadata(d.path().join("big.usda")).unwrap().len();
        println!(
            "usdc: {usdc:.2} s, {:.0} MB; usda: {usda:.2} s, {:.0} MB",
            usdc_size as f64 / 1e6,
            usda_size as f64 / 1e6
        );
    }
}
