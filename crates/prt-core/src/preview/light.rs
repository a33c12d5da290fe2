//! Lighting the elements of a bake once per lighting: exit radiance `T·L'` and, for glossy
//! transfer, `M L'`, and the glossy lobe evaluated at a reflection direction (formulas in the
//! module docs of [`crate::preview`]).

use crate::preview::Baked;
use crate::sh::{zonal, Evaluator64, ShError};
use crate::transfer::Transfer;
use glam::DVec3;
use rayon::prelude::*;

/// Per-element shading inputs for one lighting: exit radiance `T·L'` (RGB) and, for glossy,
/// `M L'` (`n²` RGB coefficients); per texel of every texture, `T·L'` too.
pub struct Lit {
    pub exit: Vec<[f64; 3]>,
    /// Per texture of [`Baked::textures`]: `T·L'` of every texel, RGB, texel-major (3 values per
    /// texel), for bilinear lookups.
    pub texel_exit: Vec<Vec<f64>>,
    pub glossy: Option<Vec<[f64; 3]>>,
    /// Band factors `G_l` of the glossy lobe.
    pub lobe: Vec<f64>,
    pub bands: usize,
}

/// Lights every element of `b` with the rotated SH `light` (`bands²` RGB coefficients).
pub fn light(b: &Baked, light: &[[f64; 3]], glossy_exponent: f64) -> Result<Lit, ShError> {
    let nc = b.transfer.coefficients();
    if light.len() < nc {
        return Err(ShError::BadLength {
            what: "lighting SH",
            expected: nc,
            got: light.len(),
        });
    }
    // T·L' of point `p` of a transfer, RGB.
    let dot = |t: &Transfer<f32>, p: usize| -> [f64; 3] {
        let mut o = [0.0; 3];
        for (k, ok) in o.iter_mut().enumerate() {
            let t = t.of_rgb(p, k);
            *ok = t.iter().zip(light).map(|(t, l)| *t as f64 * l[k]).sum();
        }
        o
    };
    let exit = (0..b.elements())
        .into_par_iter()
        .map(|e| dot(&b.transfer, e))
        .collect();
    let mut texel_exit = Vec::with_capacity(b.textures.len());
    let per = b.transfer.layout().stride();
    for t in &b.textures {
        let n = t.texels();
        if t.transfer.layout() != b.transfer.layout() || t.transfer.points() != n {
            return Err(ShError::BadLength {
                what: "per-texel transfer",
                expected: n * per,
                got: t.transfer.points() * t.transfer.layout().stride(),
            });
        }
        if t.error.as_ref().is_some_and(|e| e.len() != n) {
            return Err(ShError::BadLength {
                what: "per-texel error",
                expected: n,
                got: t.error.as_ref().map_or(0, Vec::len),
            });
        }
        texel_exit.push(
            (0..n)
                .into_par_iter()
                .flat_map_iter(|k| dot(&t.transfer, k))
                .collect(),
        );
    }
    if !b.triangle_texture.is_empty() && b.triangle_texture.len() != b.triangles.len() {
        return Err(ShError::BadLength {
            what: "per-triangle texture map",
            expected: b.triangles.len(),
            got: b.triangle_texture.len(),
        });
    }
    if let Some(k) = b
        .triangle_texture
        .iter()
        .flatten()
        .map(|(k, _)| *k as usize)
        .find(|&k| k >= b.textures.len())
    {
        return Err(ShError::BadLength {
            what: "textures (a triangle names a texture past the end)",
            expected: k + 1,
            got: b.textures.len(),
        });
    }
    let glossy = b.matrix.as_ref().map(|m| {
        (0..b.elements())
            .into_par_iter()
            .flat_map_iter(|e| {
                (0..nc).map(move |row| {
                    let mut o = [0.0; 3];
                    for (k, ok) in o.iter_mut().enumerate() {
                        let r = &m.of_rgb(e, k)[row * nc..][..nc];
                        *ok = r.iter().zip(light).map(|(a, l)| *a as f64 * l[k]).sum();
                    }
                    o
                })
            })
            .collect()
    });
    let lobe = zonal::zh_to_band_factors(&zonal::normalized_phong_zh(b.bands(), glossy_exponent)?);
    Ok(Lit {
        exit,
        texel_exit,
        glossy,
        lobe,
        bands: b.bands(),
    })
}

/// The glossy term at a hit: `Σ_lm G_l (M L')_lm y_lm(r)` (module docs).
pub fn glossy_at(
    lit: &Lit,
    ml: &[[f64; 3]],
    r: DVec3,
    ev: &Evaluator64,
    y: &mut [f64],
) -> [f64; 3] {
    let nc = lit.bands * lit.bands;
    ev.eval_unit_unchecked(r.to_array(), &mut y[..nc]);
    let mut o = [0.0; 3];
    for l in 0..lit.bands {
        let g = lit.lobe[l];
        for i in l * l..(l + 1) * (l + 1) {
            (0..3).for_each(|k| o[k] += g * ml[i][k] * y[i]);
        }
    }
    o
}
