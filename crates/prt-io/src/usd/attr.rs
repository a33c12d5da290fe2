//! Typed attribute values of openusd 0.6.0 prims: the value at the default time (or the first
//! time sample), arrays of 2- and 3-vectors and ints whatever their precision, metadata tokens,
//! and primvars with their `:indices` resolved. Faults are [`Fault`]s: the caller names the file
//! and the prim.

use glam::DVec3;
use openusd::{sdf, usd};

/// A fault reading a prim: unreadable (input) or invalid (data).
pub(super) enum Fault {
    Input(String),
    Data(String),
}

pub(super) fn input(e: impl std::fmt::Display) -> Fault {
    Fault::Input(e.to_string())
}

/// Value of an attribute at the default time, or its first time sample.
pub(super) fn value(prim: &usd::Prim, name: &str) -> Result<Option<sdf::Value>, Fault> {
    let a = prim.attribute(name);
    if let Some(v) = a
        .get::<sdf::Value>()
        .map_err(|e| input(format!("{name}: {e:#}")))?
    {
        if !matches!(v, sdf::Value::ValueBlock) {
            return Ok(Some(v));
        }
        return Ok(None);
    }
    let times = a.time_sample_times().unwrap_or_default();
    match times.first() {
        Some(&t) => a
            .get_at::<sdf::Value>(usd::TimeCode::new(t))
            .map_err(|e| input(format!("{name}: {e:#}"))),
        None => Ok(None),
    }
}

pub(super) fn metadata_token(prim: &usd::Prim, name: &str, key: &str) -> Option<String> {
    prim.attribute(name)
        .get_metadata::<sdf::Value>(key)
        .ok()
        .flatten()
        .and_then(|v| {
            v.clone()
                .try_as_token()
                .map(|t| t.as_str().to_string())
                .or_else(|| v.try_as_string())
        })
}

pub(super) fn vec3s(v: sdf::Value, what: &str) -> Result<Vec<[f64; 3]>, Fault> {
    Ok(match v {
        sdf::Value::Vec3fVec(a) => a
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect(),
        sdf::Value::Vec3dVec(a) => a.iter().map(|p| <[f64; 3]>::from(*p)).collect(),
        sdf::Value::Vec3hVec(a) => a
            .iter()
            .map(|p| [p.x.to_f64(), p.y.to_f64(), p.z.to_f64()])
            .collect(),
        other => {
            return Err(Fault::Data(format!(
                "{what}: expected a 3-vector array, found {}",
                value_kind(&other)
            )))
        }
    })
}

/// 2-vector arrays (`texCoord2f[]`, `float2[]`, their double and half forms).
pub(super) fn vec2s(v: sdf::Value, what: &str) -> Result<Vec<[f64; 2]>, Fault> {
    Ok(match v {
        sdf::Value::Vec2fVec(a) => a.iter().map(|p| [p.x as f64, p.y as f64]).collect(),
        sdf::Value::Vec2dVec(a) => a.iter().map(|p| [p.x, p.y]).collect(),
        sdf::Value::Vec2hVec(a) => a.iter().map(|p| [p.x.to_f64(), p.y.to_f64()]).collect(),
        other => {
            return Err(Fault::Data(format!(
                "{what}: expected a 2-vector array, found {}",
                value_kind(&other)
            )))
        }
    })
}

pub(super) fn ints(v: sdf::Value, what: &str) -> Result<Vec<i64>, Fault> {
    Ok(match v {
        sdf::Value::IntVec(a) => a.iter().map(|&i| i as i64).collect(),
        sdf::Value::Int64Vec(a) => a,
        sdf::Value::UintVec(a) => a.iter().map(|&i| i as i64).collect(),
        other => {
            return Err(Fault::Data(format!(
                "{what}: expected an int array, found {}",
                value_kind(&other)
            )))
        }
    })
}

pub(super) fn value_kind(v: &sdf::Value) -> String {
    let s = format!("{v:?}");
    s.split(['(', ' ', '{']).next().unwrap_or("?").to_string()
}

/// A primvar's values (indices resolved) and its interpolation token.
pub(super) type Primvar3 = (Vec<[f64; 3]>, String);

/// Reads a primvar with its interpolation, resolving `:indices`.
pub(super) fn primvar3(prim: &usd::Prim, name: &str) -> Result<Option<Primvar3>, Fault> {
    let Some(v) = value(prim, name)? else {
        return Ok(None);
    };
    let vals = match v {
        // A single constant colour authored as a scalar.
        sdf::Value::Vec3f(p) => vec![[p.x as f64, p.y as f64, p.z as f64]],
        sdf::Value::Vec3d(p) => vec![<[f64; 3]>::from(p)],
        other => vec3s(other, name)?,
    };
    let interp = metadata_token(prim, name, "interpolation").unwrap_or_else(|| "constant".into());
    Ok(Some((resolve_indices(prim, name, vals)?, interp)))
}

/// A 2-vector primvar's values (indices resolved) and its interpolation token.
pub(super) type Primvar2 = (Vec<[f64; 2]>, String);

/// [`primvar3`] for 2-vectors (texture coordinates).
pub(super) fn primvar2(prim: &usd::Prim, name: &str) -> Result<Option<Primvar2>, Fault> {
    let Some(v) = value(prim, name)? else {
        return Ok(None);
    };
    let vals = match v {
        sdf::Value::Vec2f(p) => vec![[p.x as f64, p.y as f64]],
        sdf::Value::Vec2d(p) => vec![[p.x, p.y]],
        other => vec2s(other, name)?,
    };
    let interp = metadata_token(prim, name, "interpolation").unwrap_or_else(|| "constant".into());
    Ok(Some((resolve_indices(prim, name, vals)?, interp)))
}

/// The values of primvar `name` through its `:indices`, if authored.
fn resolve_indices<T: Copy>(prim: &usd::Prim, name: &str, vals: Vec<T>) -> Result<Vec<T>, Fault> {
    let Some(iv) = value(prim, &format!("{name}:indices"))? else {
        return Ok(vals);
    };
    let idx = ints(iv, &format!("{name}:indices"))?;
    idx.iter()
        .enumerate()
        .map(|(k, &i)| {
            vals.get(usize::try_from(i).unwrap_or(usize::MAX))
                .copied()
                .ok_or_else(|| {
                    Fault::Data(format!(
                        "{name}:indices[{k}] = {i} is out of range (0..{})",
                        vals.len()
                    ))
                })
        })
        .collect()
}

pub(super) fn scalar(v: &sdf::Value) -> Option<f64> {
    match v {
        sdf::Value::Double(d) => Some(*d),
        sdf::Value::Float(f) => Some(*f as f64),
        sdf::Value::Half(h) => Some(h.to_f64()),
        _ => None,
    }
}

pub(super) fn vec3(v: &sdf::Value) -> Option<DVec3> {
    match v {
        sdf::Value::Vec3d(a) => Some(DVec3::from(<[f64; 3]>::from(*a))),
        sdf::Value::Vec3f(a) => Some(DVec3::new(a.x as f64, a.y as f64, a.z as f64)),
        sdf::Value::Vec3h(a) => Some(DVec3::new(a.x.to_f64(), a.y.to_f64(), a.z.to_f64())),
        _ => None,
    }
}

/// A 4-vector value (`float4`, `double4`, `half4`).
pub(super) fn vec4(v: &sdf::Value) -> Option<[f64; 4]> {
    match v {
        sdf::Value::Vec4d(a) => Some([a.x, a.y, a.z, a.w]),
        sdf::Value::Vec4f(a) => Some([a.x, a.y, a.z, a.w].map(f64::from)),
        sdf::Value::Vec4h(a) => Some([a.x.to_f64(), a.y.to_f64(), a.z.to_f64(), a.w.to_f64()]),
        _ => None,
    }
}
