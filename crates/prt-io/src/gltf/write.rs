//! The glTF writer: one binary buffer, one buffer view per accessor (tightly packed, 4-byte
//! aligned, no `byteStride`), `POSITION` with its `min`/`max`, indices `u16` up to 65535
//! vertices else `u32`; `.glb` (JSON and BIN chunks) or `.gltf` with the buffer as a base64 data
//! URI (a single file either way).

use super::{attribute_name, GltfAsset, GltfMesh, ERROR_ATTRIBUTE, FORMAT, LAYOUT};
use serde_json::{json, Value};

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
/// The root node's rotation for a Z-up stage: `(x, y, z) -> (x, z, -y)`.
const Z_UP_TO_Y_UP: [f64; 4] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
];

/// The binary GLB of `a`.
pub fn to_glb(a: &GltfAsset) -> Result<Vec<u8>, String> {
    let (doc, bin) = document(a, None)?;
    let mut text = serde_json::to_vec(&doc).map_err(|e| e.to_string())?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let total = u32::try_from(total).map_err(|_| "the glTF is over 4 GiB".to_string())?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// The `.gltf` JSON text of `a`, its buffer embedded as a base64 data URI.
pub fn to_gltf(a: &GltfAsset) -> Result<String, String> {
    let (doc, _) = document(a, Some(()))?;
    serde_json::to_string(&doc).map_err(|e| e.to_string())
}

/// The binary buffer being filled and the views and accessors into it.
struct Buffer {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Buffer {
    /// Appends `bytes` as a new buffer view and returns its index.
    fn view(&mut self, bytes: &[u8], target: u32) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        self.views.push(json!({
            "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len(), "target": target
        }));
        self.bin.extend_from_slice(bytes);
        self.views.len() - 1
    }

    /// A float accessor of `count` elements of `kind` (`VEC3`, ...) over `values`.
    fn floats(&mut self, values: &[f32], kind: &str, width: usize, min_max: bool) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, ARRAY_BUFFER);
        let mut acc = json!({
            "bufferView": view, "componentType": FLOAT, "count": values.len() / width, "type": kind
        });
        if min_max {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for v in values.chunks_exact(width) {
                for k in 0..width {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// The index accessor of `tris` over `vertices` vertices.
    fn indices(&mut self, tris: &[[u32; 3]], vertices: usize) -> usize {
        let flat = tris.iter().flatten();
        let (bytes, ty): (Vec<u8>, u32) = if vertices <= 65535 {
            (
                flat.flat_map(|&i| (i as u16).to_le_bytes()).collect(),
                UNSIGNED_SHORT,
            )
        } else {
            (flat.flat_map(|&i| i.to_le_bytes()).collect(), UNSIGNED_INT)
        };
        let view = self.view(&bytes, ELEMENT_ARRAY_BUFFER);
        self.accessors.push(json!({
            "bufferView": view, "componentType": ty, "count": tris.len() * 3, "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }
}

/// The glTF JSON and the binary buffer; `embed` puts the buffer in the JSON as a data URI.
fn document(a: &GltfAsset, embed: Option<()>) -> Result<(Value, Vec<u8>), String> {
    super::check_bands(a.bands)?;
    let mut b = Buffer {
        bin: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let mut meshes = Vec::new();
    for m in &a.meshes {
        meshes.push(mesh(a, m, &mut b)?);
    }
    while b.bin.len() % 4 != 0 {
        b.bin.push(0);
    }
    let nodes: Vec<Value> = std::iter::once({
        let mut root =
            json!({ "name": "prtbake", "children": (1..=meshes.len()).collect::<Vec<_>>() });
        if a.up_axis.eq_ignore_ascii_case("z") {
            root["rotation"] = json!(Z_UP_TO_Y_UP);
        }
        root
    })
    .chain(
        a.meshes
            .iter()
            .enumerate()
            .map(|(i, m)| json!({ "name": m.name, "mesh": i })),
    )
    .collect();
    let mut buffer = json!({ "byteLength": b.bin.len() });
    if embed.is_some() {
        buffer["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            base64(&b.bin)
        ));
    }
    let doc = json!({
        "asset": { "version": "2.0", "generator": format!("prtbake {}", a.generator) },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": nodes,
        "meshes": meshes,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [buffer],
        "extras": { "prtbake": extras(a) },
    });
    Ok((doc, b.bin))
}

/// `extras.prtbake` (module docs of [`super`]).
fn extras(a: &GltfAsset) -> Value {
    let names: Vec<Vec<String>> = (0..a.channels)
        .map(|c| {
            (0..a.vec4s())
                .map(|j| attribute_name(j, c, a.channels))
                .collect()
        })
        .collect();
    json!({
        "format": FORMAT,
        "version": a.generator,
        "bands": a.bands,
        "coefficients": a.coefficients(),
        "basis": a.basis,
        "frame": a.frame,
        "kind": a.kind,
        "channels": a.channels,
        "upAxis": a.up_axis,
        "attributes": { "transfer": names, "error": ERROR_ATTRIBUTE, "layout": LAYOUT },
        "probe": a.probe,
        "probeSh": a.probe_sh,
    })
}

/// One glTF mesh (one primitive) of `m`, its accessors appended to `b`.
fn mesh(a: &GltfAsset, m: &GltfMesh, b: &mut Buffer) -> Result<Value, String> {
    let nv = m.positions.len();
    let (nc, ch) = (a.coefficients(), a.channels);
    if m.transfer.len() != nv * nc * ch || m.normals.len() != nv {
        return Err(format!("{}: per-vertex data of the wrong length", m.name));
    }
    let flat3 = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let mut attrs = serde_json::Map::new();
    attrs.insert(
        "POSITION".into(),
        json!(b.floats(&flat3(&m.positions), "VEC3", 3, true)),
    );
    attrs.insert(
        "NORMAL".into(),
        json!(b.floats(&flat3(&m.normals), "VEC3", 3, false)),
    );
    if let Some(uv) = &m.uv {
        let flat: Vec<f32> = uv.iter().flatten().copied().collect();
        attrs.insert(
            "TEXCOORD_0".into(),
            json!(b.floats(&flat, "VEC2", 2, false)),
        );
    }
    for c in 0..ch {
        for j in 0..a.vec4s() {
            let mut v = Vec::with_capacity(nv * 4);
            for x in 0..nv {
                let t = &m.transfer[(x * ch + c) * nc..(x * ch + c + 1) * nc];
                v.extend((0..4).map(|k| t.get(4 * j + k).copied().unwrap_or(0.0)));
            }
            attrs.insert(
                attribute_name(j, c, ch),
                json!(b.floats(&v, "VEC4", 4, false)),
            );
        }
    }
    if let Some(e) = &m.error {
        attrs.insert(
            ERROR_ATTRIBUTE.into(),
            json!(b.floats(e, "SCALAR", 1, false)),
        );
    }
    let indices = b.indices(&m.triangles, nv);
    Ok(json!({
        "name": m.name,
        "primitives": [{ "attributes": attrs, "indices": indices, "mode": 4 }],
        "extras": { "prtbake": { "prim": m.name, "interpolation": m.interpolation } },
    }))
}

/// Standard base64 (RFC 4648, padded).
pub(crate) fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc4648_vectors() {
        // RFC 4648 section 10 test vectors.
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(super::base64(i.as_bytes()), o);
        }
    }
}
