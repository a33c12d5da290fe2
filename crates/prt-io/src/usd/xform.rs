//! Transforms of USD prims to stage space: `xformOpOrder` composed over the prim and its
//! ancestors (up to a `!resetXformStack!`), at the default time (the first time sample when only
//! samples are authored).
//!
//! Conventions: USD writes row vectors (`p' = p M`) with the first op of `xformOpOrder` outermost;
//! glam uses column vectors (`p' = M p`), so a stack `[op_0, op_1, ..., op_n]` is the product
//! `op_0 * op_1 * ... * op_n` and a prim's world matrix is `parent * local`. Rotations are in
//! degrees; `rotateXYZ` applies X first (USD's definition): `Rz Ry Rx`. A USD `matrix4d` is
//! row-major for row vectors with the translation in the last row: the same 16 numbers are glam's
//! column-major array for column vectors. Normals transform by the inverse transpose of the
//! upper 3x3 (the reader applies it).

use super::attr::{scalar, value, value_kind, vec3, Fault};
use glam::{DMat4, DVec3};
use openusd::{sdf, usd};

/// The prim's local-to-world (stage space) transform, column-vector convention.
pub(super) fn world_transform(stage: &usd::Stage, path: &sdf::Path) -> Result<DMat4, Fault> {
    let mut m = DMat4::IDENTITY;
    let mut cur = Some(path.clone());
    while let Some(p) = cur {
        if p.is_abs_root() {
            break;
        }
        let prim = stage.prim(p.clone());
        let (local, reset) = local_transform(&prim)?;
        m = local * m;
        if reset {
            break;
        }
        cur = p.parent();
    }
    Ok(m)
}

/// Composes `xformOpOrder` (USD row-vector convention: the first op is outermost, so with column
/// vectors the product is op_0 * op_1 * ... * op_n). Returns the matrix and whether the stack
/// resets its parents' transforms.
fn local_transform(prim: &usd::Prim) -> Result<(DMat4, bool), Fault> {
    let order: Vec<String> = match value(prim, "xformOpOrder")? {
        Some(sdf::Value::TokenVec(v)) => v.iter().map(|t| t.as_str().to_string()).collect(),
        Some(sdf::Value::StringVec(v)) => v,
        _ => return Ok((DMat4::IDENTITY, false)),
    };
    let mut m = DMat4::IDENTITY;
    let mut reset = false;
    for (i, op) in order.iter().enumerate() {
        if op == "!resetXformStack!" {
            if i != 0 {
                return Err(Fault::Data(
                    "xformOpOrder: !resetXformStack! is only valid first".into(),
                ));
            }
            reset = true;
            continue;
        }
        let (inverted, name) = match op.strip_prefix("!invert!") {
            Some(s) => (true, s),
            None => (false, op.as_str()),
        };
        let Some(v) = value(prim, name)? else {
            return Err(Fault::Data(format!(
                "xformOpOrder names {name}, which has no value"
            )));
        };
        let kind = name.strip_prefix("xformOp:").unwrap_or(name);
        let kind = kind.split(':').next().unwrap_or(kind);
        let mut op_m = op_matrix(kind, &v).ok_or_else(|| {
            Fault::Data(format!(
                "{name}: unsupported xformOp or value type {}",
                value_kind(&v)
            ))
        })?;
        if inverted {
            if op_m.determinant().abs() < 1e-300 {
                return Err(Fault::Data(format!(
                    "{op}: singular matrix cannot be inverted"
                )));
            }
            op_m = op_m.inverse();
        }
        m *= op_m;
    }
    Ok((m, reset))
}

/// One xformOp as a column-vector matrix. Rotations are in degrees; `rotateXYZ` applies X first
/// (USD's definition), i.e. M = Rz Ry Rx for column vectors.
fn op_matrix(kind: &str, v: &sdf::Value) -> Option<DMat4> {
    let rot = |axis: char, deg: f64| match axis {
        'X' => DMat4::from_rotation_x(deg.to_radians()),
        'Y' => DMat4::from_rotation_y(deg.to_radians()),
        _ => DMat4::from_rotation_z(deg.to_radians()),
    };
    Some(match kind {
        "translate" => DMat4::from_translation(vec3(v)?),
        "scale" => DMat4::from_scale(vec3(v)?),
        "translateX" | "translateY" | "translateZ" | "scaleX" | "scaleY" | "scaleZ" => {
            let s = scalar(v)?;
            let axis = kind.as_bytes()[kind.len() - 1];
            let idx = (axis - b'X') as usize;
            if kind.starts_with("translate") {
                let mut t = DVec3::ZERO;
                t[idx] = s;
                DMat4::from_translation(t)
            } else {
                let mut t = DVec3::ONE;
                t[idx] = s;
                DMat4::from_scale(t)
            }
        }
        "rotateX" | "rotateY" | "rotateZ" => rot(kind.chars().last()?, scalar(v)?),
        k if k.len() == 9 && k.starts_with("rotate") => {
            let a = vec3(v)?;
            let axes: Vec<char> = k[6..].chars().collect();
            let angle = |c: char| a[(c as u8 - b'X') as usize];
            // The first letter's rotation applies first (innermost).
            rot(axes[2], angle(axes[2]))
                * rot(axes[1], angle(axes[1]))
                * rot(axes[0], angle(axes[0]))
        }
        "orient" => {
            let (w, x, y, z) = match v {
                sdf::Value::Quatd(q) => {
                    let a = <[f64; 4]>::from(*q);
                    (a[0], a[1], a[2], a[3])
                }
                sdf::Value::Quatf(q) => (q.w as f64, q.x as f64, q.y as f64, q.z as f64),
                sdf::Value::Quath(q) => (q.w.to_f64(), q.x.to_f64(), q.y.to_f64(), q.z.to_f64()),
                _ => return None,
            };
            DMat4::from_quat(glam::DQuat::from_xyzw(x, y, z, w).normalize())
        }
        // USD matrices are row-major for row vectors, translation in the last row: the same 16
        // numbers are glam's column-major array for column vectors.
        "transform" => match v {
            sdf::Value::Matrix4d(m) => DMat4::from_cols_array(&m.0),
            _ => return None,
        },
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xform_ops_compose_like_usd() {
        // translate then rotateZ 90 (listed order translate, rotateZ: rotate applies first).
        let t = op_matrix("translate", &sdf::Value::Vec3d([1.0, 2.0, 3.0].into())).unwrap();
        let r = op_matrix("rotateZ", &sdf::Value::Float(90.0)).unwrap();
        let p = (t * r).transform_point3(DVec3::X);
        assert!((p - DVec3::new(1.0, 3.0, 3.0)).length() < 1e-12, "{p}");
        // rotateXYZ (90, 0, 90): X first, then Z. +y -> (X) +z -> (Z) +z.
        let m = op_matrix("rotateXYZ", &sdf::Value::Vec3f([90.0, 0.0, 90.0].into())).unwrap();
        let p = m.transform_point3(DVec3::Y);
        assert!((p - DVec3::Z).length() < 1e-12, "{p}");
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::Y).length() < 1e-12, "{p}");
    }
}
