//! The reader of the glTF files the export writes (`.glb`, or `.gltf` with its buffer as a data
//! URI): the geometry and the `_PRT_*` attributes back into a [`GltfAsset`], checked against
//! `extras.prtbake`. Other glTF files are refused with what they lack.

use super::{attribute_name, check_bands, GltfAsset, GltfMesh, ERROR_ATTRIBUTE, FORMAT};
use crate::IoError;
use serde_json::Value;
use std::path::Path;

/// Reads `path` (`.glb` or `.gltf`): [`IoError::Input`] for an unreadable or malformed file,
/// [`IoError::Data`] for a glTF without prtbake's transfer or with an unsupported band count.
pub fn read_gltf(path: &Path) -> Result<GltfAsset, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    let input = |m: String| IoError::input(path, m);
    let (doc, bin) = if bytes.starts_with(b"glTF") {
        glb_chunks(&bytes).map_err(input)?
    } else {
        let doc: Value = serde_json::from_slice(&bytes)
            .map_err(|e| input(format!("neither a GLB nor glTF JSON: {e}")))?;
        let uri = doc["buffers"][0]["uri"].as_str().unwrap_or("");
        let bin = match uri.strip_prefix("data:application/octet-stream;base64,") {
            Some(b64) => decode_base64(b64).ok_or_else(|| input("buffer 0: bad base64 data URI".into()))?,
            None if uri.is_empty() => Vec::new(),
            None => return Err(input(format!("buffer 0 is an external file ({uri}): only the single-file glTF prtbake writes is read"))),
        };
        (doc, bin)
    };
    asset(&doc, &bin).map_err(|(data, m)| {
        if data {
            IoError::data(path, m)
        } else {
            input(m)
        }
    })
}

/// The JSON and BIN chunks of a GLB.
fn glb_chunks(b: &[u8]) -> Result<(Value, Vec<u8>), String> {
    let u32_at = |o: usize| -> Result<usize, String> {
        b.get(o..o + 4)
            .map(|s| u32::from_le_bytes(s.try_into().unwrap()) as usize)
            .ok_or_else(|| "truncated GLB".to_string())
    };
    if u32_at(4)? != 2 {
        return Err("GLB version is not 2".into());
    }
    let jlen = u32_at(12)?;
    if b.get(16..20) != Some(b"JSON") {
        return Err("GLB: the first chunk is not JSON".into());
    }
    let text = b.get(20..20 + jlen).ok_or("truncated GLB JSON chunk")?;
    let doc: Value = serde_json::from_slice(text).map_err(|e| format!("GLB JSON chunk: {e}"))?;
    let o = 20 + jlen;
    let bin = if o + 8 <= b.len() {
        let blen = u32_at(o)?;
        b.get(o + 8..o + 8 + blen)
            .ok_or("truncated GLB BIN chunk")?
            .to_vec()
    } else {
        Vec::new()
    };
    Ok((doc, bin))
}

/// `(is a data error, message)`.
type Fault = (bool, String);

fn asset(doc: &Value, bin: &[u8]) -> Result<GltfAsset, Fault> {
    let data = |m: String| (true, m);
    let ex = &doc["extras"]["prtbake"];
    if ex.is_null() {
        return Err(data("no baked transfer: the glTF has no extras.prtbake (not written by prtbake bake -o X.glb)".into()));
    }
    if ex["format"].as_str() != Some(FORMAT) {
        return Err(data(format!("extras.prtbake.format is not {FORMAT}")));
    }
    let uint = |k: &str| {
        ex[k]
            .as_u64()
            .map(|x| x as usize)
            .ok_or_else(|| data(format!("extras.prtbake.{k} missing or not a count")))
    };
    let text = |k: &str| ex[k].as_str().unwrap_or("").to_string();
    let (bands, channels) = (uint("bands")?, uint("channels")?);
    check_bands(bands).map_err(data)?;
    if channels != 1 && channels != 3 {
        return Err(data(format!(
            "extras.prtbake.channels is {channels}, not 1 or 3"
        )));
    }
    let probe_sh: Vec<[f64; 3]> = serde_json::from_value(ex["probeSh"].clone())
        .map_err(|e| data(format!("extras.prtbake.probeSh: {e}")))?;
    let mut a = GltfAsset {
        meshes: Vec::new(),
        bands,
        channels,
        kind: text("kind"),
        up_axis: text("upAxis"),
        basis: text("basis"),
        frame: text("frame"),
        probe: text("probe"),
        probe_sh,
        generator: text("version"),
    };
    let acc = Accessors { doc, bin };
    for (i, m) in doc["meshes"].as_array().into_iter().flatten().enumerate() {
        a.meshes
            .push(mesh(&a, &acc, m).map_err(|(d, e)| (d, format!("mesh {i}: {e}")))?);
    }
    if a.meshes.is_empty() {
        return Err(data("no meshes".into()));
    }
    Ok(a)
}

fn mesh(a: &GltfAsset, acc: &Accessors, m: &Value) -> Result<GltfMesh, Fault> {
    let p = &m["primitives"][0];
    let attrs = &p["attributes"];
    let get = |name: &str, width: usize| -> Result<Vec<f32>, Fault> {
        let i = attrs[name]
            .as_u64()
            .ok_or_else(|| (true, format!("no attribute {name}")))?;
        acc.floats(i as usize, width)
    };
    let positions = chunks3(&get("POSITION", 3)?);
    let nv = positions.len();
    let normals = chunks3(&get("NORMAL", 3)?);
    let uv = match attrs.get("TEXCOORD_0") {
        Some(_) => Some(
            get("TEXCOORD_0", 2)?
                .chunks_exact(2)
                .map(|c| [c[0], c[1]])
                .collect(),
        ),
        None => None,
    };
    let (nc, ch, k) = (a.coefficients(), a.channels, a.vec4s());
    let mut transfer = vec![0.0f32; nv * ch * nc];
    for c in 0..ch {
        for j in 0..k {
            let v = get(&attribute_name(j, c, ch), 4)?;
            for x in 0..nv.min(v.len() / 4) {
                for q in 0..4 {
                    if 4 * j + q < nc {
                        transfer[(x * ch + c) * nc + 4 * j + q] = v[4 * x + q];
                    }
                }
            }
        }
    }
    let error = match attrs.get(ERROR_ATTRIBUTE) {
        Some(_) => Some(get(ERROR_ATTRIBUTE, 1)?),
        None => None,
    };
    let idx = acc.indices(
        p["indices"]
            .as_u64()
            .ok_or((true, "no indices".to_string()))? as usize,
    )?;
    if idx.len() % 3 != 0 || idx.iter().any(|&i| i as usize >= nv) || normals.len() != nv {
        return Err((
            true,
            "indices out of range or attributes of different lengths".into(),
        ));
    }
    Ok(GltfMesh {
        name: m["name"].as_str().unwrap_or("").to_string(),
        positions,
        normals,
        uv,
        triangles: idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        transfer,
        error,
        interpolation: m["extras"]["prtbake"]["interpolation"]
            .as_str()
            .unwrap_or("vertex")
            .to_string(),
    })
}

fn chunks3(v: &[f32]) -> Vec<[f32; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

struct Accessors<'a> {
    doc: &'a Value,
    bin: &'a [u8],
}

impl Accessors<'_> {
    /// The bytes of accessor `i`: `(bytes per element, count, component type, the data from the
    /// first element, the stride)`.
    fn raw(&self, i: usize, elem: usize) -> Result<(usize, u64, &[u8], usize), Fault> {
        let bad = |m: &str| (false, format!("accessor {i}: {m}"));
        let a = &self.doc["accessors"][i];
        let count = a["count"].as_u64().ok_or_else(|| bad("no count"))? as usize;
        let ty = a["componentType"]
            .as_u64()
            .ok_or_else(|| bad("no componentType"))?;
        let v = &self.doc["bufferViews"][a["bufferView"]
            .as_u64()
            .ok_or_else(|| bad("no bufferView"))?
            as usize];
        let off = v["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = v["byteStride"].as_u64().map(|s| s as usize).unwrap_or(elem);
        let end = if count == 0 {
            off
        } else {
            off + stride * (count - 1) + elem
        };
        let data = self
            .bin
            .get(off..end)
            .ok_or_else(|| bad("outside the buffer"))?;
        Ok((count, ty, data, stride))
    }

    fn floats(&self, i: usize, width: usize) -> Result<Vec<f32>, Fault> {
        let (count, ty, data, stride) = self.raw(i, 4 * width)?;
        if ty != 5126 {
            return Err((false, format!("accessor {i}: not FLOAT")));
        }
        let mut out = Vec::with_capacity(count * width);
        for e in 0..count {
            for k in 0..width {
                let o = e * stride + 4 * k;
                let x = f32::from_le_bytes(data[o..o + 4].try_into().unwrap());
                if !x.is_finite() {
                    return Err((true, format!("accessor {i}: element {e} is not finite")));
                }
                out.push(x);
            }
        }
        Ok(out)
    }

    fn indices(&self, i: usize) -> Result<Vec<u32>, Fault> {
        let ty = self.doc["accessors"][i]["componentType"]
            .as_u64()
            .unwrap_or(0);
        let size = match ty {
            5123 => 2,
            5125 => 4,
            _ => {
                return Err((
                    false,
                    format!("accessor {i}: indices are neither u16 nor u32"),
                ))
            }
        };
        let (count, _, data, stride) = self.raw(i, size)?;
        Ok((0..count)
            .map(|e| {
                let o = e * stride;
                if size == 2 {
                    u16::from_le_bytes([data[o], data[o + 1]]) as u32
                } else {
                    u32::from_le_bytes(data[o..o + 4].try_into().unwrap())
                }
            })
            .collect())
    }
}

/// Decodes standard padded base64; `None` on a bad character.
fn decode_base64(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let s = s.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    for c in s.chunks(4) {
        let mut n = 0u32;
        for (k, &b) in c.iter().enumerate() {
            n |= val(b)? << (18 - 6 * k);
        }
        let bytes = n.to_be_bytes();
        out.extend_from_slice(&bytes[1..c.len()]);
    }
    Some(out)
}
