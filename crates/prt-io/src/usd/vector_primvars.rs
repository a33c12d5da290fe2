//! The per-vertex transfer again as `float4[]` primvars, 4 coefficients each, so that shading
//! networks can read it (MaterialX `geompropvalue` and Hydra read float, vector2/3/4 and colour
//! primvars, not arrays of elementSize n²): `primvars:prt_transferV<k>` (grey) or
//! `primvars:prt_transferR|G|B<k>` (RGB, one per colour channel) holds coefficients `4k..4k+3`,
//! zero past the last, with `primvars:prt:transfer`'s interpolation and elementSize 1. The names
//! are `prt_runtime::mtlx::vector_primvar`'s (the MaterialX library reads them; no `:` in them,
//! since MaterialX code generators make shader identifiers of them). Always written with the
//! transfer (the contract in docs/usd-contract.md).

/// One vector primvar: its name and `float4` values.
pub(super) struct VectorPrimvar {
    pub name: String,
    pub values: Vec<f32>,
}

/// The vector primvars of the transfer `usd` (the USD element layout: per element `nc`
/// values, or `nc` RGB triples when `rgb`).
pub(super) fn vector_primvars(usd: &[f32], rgb: bool, nc: usize) -> Vec<VectorPrimvar> {
    let ch = if rgb { 3 } else { 1 };
    let elements = usd.len() / (nc * ch).max(1);
    let k_max = prt_runtime::mtlx::vectors(nc.isqrt());
    let mut out = Vec::with_capacity(ch * k_max);
    for c in 0..ch {
        for k in 0..k_max {
            let mut values = vec![0.0f32; 4 * elements];
            for (e, v) in values.chunks_exact_mut(4).enumerate() {
                for (j, x) in v.iter_mut().enumerate() {
                    let i = 4 * k + j;
                    if i < nc {
                        *x = usd[(e * nc + i) * ch + c];
                    }
                }
            }
            out.push(VectorPrimvar {
                name: format!(
                    "primvars:{}",
                    prt_runtime::mtlx::vector_primvar(rgb.then_some(c), k)
                ),
                values,
            });
        }
    }
    out
}

/// `customData.quantity` of a vector primvar.
pub(super) const VECTOR_QUANTITY: &str =
    "diffuse transfer coefficients 4k..4k+3 of primvars:prt:transfer (k in the name; one colour channel for RGB), zero past the last";
