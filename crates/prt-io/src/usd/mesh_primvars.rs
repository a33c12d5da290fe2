//! The per-mesh primvars [`super::read`] reads from a `Mesh` prim: normals (into stage space),
//! `displayColor` (clamped to [0, 1]) and the UV set, each checked against the interpolation
//! it declares and the mesh's point, face and face-vertex counts.

use super::attr::{metadata_token, primvar2, primvar3, Fault, Primvar3};
use super::{MeshAlbedo, MeshNormals, MeshUv};
use crate::finite::first_non_finite;
use glam::{DMat3, DVec3};
use openusd::usd;

/// The sizes a primvar's length is checked against: points, face sizes and face-vertices.
pub(super) struct MeshShape<'a> {
    pub(super) points: usize,
    pub(super) counts: &'a [u32],
    pub(super) corners: usize,
}

impl MeshShape<'_> {
    pub(super) fn faces(&self) -> usize {
        self.counts.len()
    }
}

/// How authored normals reach stage space: the inverse transpose of the prim's transform, and
/// negated on a left-handed mesh (whose triangles were flipped to wind counter-clockwise).
pub(super) struct NormalFrame {
    pub(super) matrix: DMat3,
    pub(super) left: bool,
}

impl NormalFrame {
    fn apply(&self, n: &[f64; 3]) -> [f32; 3] {
        let v = self.matrix * DVec3::from(*n);
        let v = if self.left { -v } else { v };
        v.as_vec3().to_array()
    }
}

/// The mesh's normals in stage space: `primvars:normals`, else `normals`; a length that does
/// not fit the interpolation, or a zero or non-finite normal, drops them with a warning (the
/// bake then computes them).
pub(super) fn read_normals(
    prim: &usd::Prim,
    pname: &str,
    shape: &MeshShape,
    frame: &NormalFrame,
    warnings: &mut Vec<String>,
) -> Result<MeshNormals, Fault> {
    let Some((name, (vals, interp))) = normals_source(prim)? else {
        return Ok(MeshNormals::None);
    };
    let (np, nf, nc) = (shape.points, shape.faces(), shape.corners);
    let n = vals.len();
    let normals = match (interp.as_str(), n) {
        ("vertex" | "varying", n) if n == np => {
            MeshNormals::Vertex(vals.iter().map(|v| frame.apply(v)).collect())
        }
        ("faceVarying", n) if n == nc => {
            MeshNormals::Corner(vals.iter().map(|v| frame.apply(v)).collect())
        }
        ("uniform", n) if n == nf => {
            let mut c = Vec::with_capacity(nc);
            for (f, &k) in shape.counts.iter().enumerate() {
                c.extend(std::iter::repeat_n(frame.apply(&vals[f]), k as usize));
            }
            MeshNormals::Corner(c)
        }
        _ => {
            warnings.push(format!(
                "{pname}: {name} has {n} values with interpolation {interp} ({np} points, {nf} faces, {nc} face-vertices): ignored, normals computed"
            ));
            return Ok(MeshNormals::None);
        }
    };
    let bad = match &normals {
        MeshNormals::Vertex(v) | MeshNormals::Corner(v) => v
            .iter()
            .any(|n| n.iter().any(|c| !c.is_finite()) || n.iter().all(|&c| c == 0.0)),
        MeshNormals::None => false,
    };
    if bad {
        warnings.push(format!(
            "{pname}: {name} has zero or non-finite normals: ignored, normals computed"
        ));
        return Ok(MeshNormals::None);
    }
    Ok(normals)
}

/// The authored normals and their interpolation, with the attribute they came from.
fn normals_source(prim: &usd::Prim) -> Result<Option<(&'static str, Primvar3)>, Fault> {
    Ok(match primvar3(prim, "primvars:normals")? {
        Some(x) => Some(("primvars:normals", x)),
        None => primvar3(prim, "normals")?.map(|(v, i)| {
            // `normals` is not a primvar: its fallback interpolation is vertex.
            let i = metadata_token(prim, "normals", "interpolation")
                .map(|_| i)
                .unwrap_or_else(|| "vertex".into());
            ("normals", (v, i))
        }),
    })
}

/// `primvars:displayColor` clamped to [0, 1] (with a warning), by its interpolation; a
/// non-finite colour is refused, a length that does not fit is ignored with a warning
/// (`--albedo` is then used).
pub(super) fn read_display_color(
    prim: &usd::Prim,
    pname: &str,
    shape: &MeshShape,
    warnings: &mut Vec<String>,
) -> Result<MeshAlbedo, Fault> {
    let Some((vals, interp)) = primvar3(prim, "primvars:displayColor")? else {
        return Ok(MeshAlbedo::None);
    };
    if let Some((i, c)) = first_non_finite(&vals) {
        return Err(Fault::Data(format!(
            "primvars:displayColor value {i} = {c:?} is not finite: colours must be finite"
        )));
    }
    let (vals, clamped) = clamp_unit(&vals);
    if clamped > 0 {
        warnings.push(format!(
            "{pname}: {clamped} displayColor channels clamped to [0, 1]"
        ));
    }
    let (np, nf, nc) = (shape.points, shape.faces(), shape.corners);
    let n = vals.len();
    Ok(match (interp.as_str(), n) {
        ("constant", 1..) => MeshAlbedo::Constant(vals[0]),
        ("uniform", n) if n == nf => MeshAlbedo::Face(vals),
        ("vertex" | "varying", n) if n == np => MeshAlbedo::Vertex(vals),
        ("faceVarying", n) if n == nc => MeshAlbedo::Face(face_means(&vals, shape.counts)),
        _ => {
            warnings.push(format!(
                "{pname}: primvars:displayColor has {n} values with interpolation {interp}: ignored, --albedo used"
            ));
            MeshAlbedo::None
        }
    })
}

/// The colours clamped to [0, 1], and how many channels were clamped.
fn clamp_unit(vals: &[[f64; 3]]) -> (Vec<[f64; 3]>, usize) {
    let mut clamped = 0usize;
    let vals = vals
        .iter()
        .map(|c| {
            c.map(|x| {
                let y = x.clamp(0.0, 1.0);
                clamped += (y != x) as usize;
                y
            })
        })
        .collect();
    (vals, clamped)
}

/// Face-vertex colours averaged over each face (the bake's albedo is per face or per point).
fn face_means(vals: &[[f64; 3]], counts: &[u32]) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(counts.len());
    let mut o = 0usize;
    for &k in counts {
        let k = k as usize;
        let mut s = [0.0; 3];
        for c in &vals[o..o + k] {
            for j in 0..3 {
                s[j] += c[j];
            }
        }
        out.push(if k > 0 {
            s.map(|x| (x / k as f64).clamp(0.0, 1.0))
        } else {
            [0.0; 3]
        });
        o += k;
    }
    out
}

/// The UV primvar `name` (a leading `primvars:` tolerated; empty: none) of a mesh of `shape`,
/// and the name read (module docs of [`super`]).
pub(super) fn read_uv(
    prim: &usd::Prim,
    pname: &str,
    name: &str,
    shape: &MeshShape,
    warnings: &mut Vec<String>,
) -> Result<(MeshUv, String), Fault> {
    let (np, nf, nc) = (shape.points, shape.faces(), shape.corners);
    let name = name.strip_prefix("primvars:").unwrap_or(name);
    if name.is_empty() {
        return Ok((MeshUv::None, String::new()));
    }
    let attr = format!("primvars:{name}");
    let Some((vals, interp)) = primvar2(prim, &attr)? else {
        return Ok((MeshUv::None, String::new()));
    };
    let (expected, per) = match interp.as_str() {
        "vertex" | "varying" => (np, "point"),
        "faceVarying" => (nc, "face-vertex"),
        _ => {
            warnings.push(format!(
                "{pname}: {attr} has interpolation {interp} ({} values, {nf} faces): texture \
                 coordinates must vary over the surface (vertex, varying or faceVarying): ignored",
                vals.len()
            ));
            return Ok((MeshUv::None, String::new()));
        }
    };
    if vals.len() != expected {
        return Err(Fault::Data(format!(
            "{attr} (interpolation {interp}) has {} values, expected {expected} (one per {per})",
            vals.len()
        )));
    }
    let uvs: Vec<[f32; 2]> = vals.iter().map(|p| p.map(|c| c as f32)).collect();
    if let Some((i, p)) = first_non_finite(&uvs) {
        return Err(Fault::Data(format!(
            "{attr}: the texture coordinate of {per} {i} is not finite: {p:?}"
        )));
    }
    let uv = if per == "point" {
        MeshUv::Vertex(uvs)
    } else {
        MeshUv::Corner(uvs)
    };
    Ok((uv, name.to_string()))
}
