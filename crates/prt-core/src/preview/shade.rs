//! Primary hits and their shading: barycentric interpolation of the lit elements, or a
//! bilinear lookup of the lit texels at the interpolated UV, the reflection direction for the
//! glossy term, and the error map (module docs of [`crate::preview`]).

use crate::preview::{glossy_at, Baked, Camera, Lit};
use crate::sh::Evaluator64;
use crate::texture::Bilinear;
use crate::tracer::{Ray, Tracer};
use glam::{DVec3, Vec3};

/// What the pixels show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantity {
    /// Exit radiance: diffuse and/or glossy terms with these weights.
    Exit { diffuse: bool, glossy: Option<f64> },
    /// The per-element (or per-texel) standard error.
    Error,
}

/// Where a primary ray hit, with what the shading needs.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub tri: u32,
    pub weights: [f64; 3],
    /// Unit interpolated shading normal, facing the eye.
    pub normal: DVec3,
    /// Unit direction towards the eye.
    pub view: DVec3,
}

/// Traces the primary ray through `(px, py)`.
pub fn primary(
    b: &Baked,
    tracer: &dyn Tracer,
    cam: &Camera,
    px: f64,
    py: f64,
) -> Result<Sample, DVec3> {
    let d = cam.dir(px, py);
    let Some(h) = tracer.intersect(&Ray::new(cam.eye.as_vec3(), d.as_vec3())) else {
        return Err(d);
    };
    let (u, v) = (h.u as f64, h.v as f64);
    let weights = [1.0 - u - v, u, v];
    let cn = b.corner_normals[h.tri as usize];
    let mut n = DVec3::ZERO;
    for k in 0..3 {
        n += weights[k] * Vec3::from(cn[k]).as_dvec3();
    }
    let view = -d;
    let mut n = n.try_normalize().unwrap_or(view);
    if n.dot(view) < 0.0 {
        // The back of an open surface: mirror about the view for the reflection direction.
        n = -n;
    }
    Ok(Sample {
        tri: h.tri,
        weights,
        normal: n,
        view,
    })
}

/// The value of a hit sample.
pub fn shade(
    b: &Baked,
    lit: &Lit,
    q: Quantity,
    s: &Sample,
    ev: &Evaluator64,
    y: &mut [f64],
    ml: &mut [[f64; 3]],
) -> [f64; 3] {
    let el = b.corner_elem[s.tri as usize];
    let tex = b.texture_uv(s.tri, s.weights);
    match q {
        Quantity::Error => {
            let e = match tex {
                Some((k, uv)) => {
                    let t = &b.textures[k];
                    t.error
                        .as_ref()
                        .map_or(0.0, |err| lookup::<1>(t.width, t.height, err, uv)[0])
                }
                None => b.error.as_ref().map_or(0.0, |err| {
                    (0..3)
                        .map(|k| s.weights[k] * err[el[k] as usize] as f64)
                        .sum()
                }),
            };
            [e; 3]
        }
        Quantity::Exit { diffuse, glossy } => {
            let mut o = [0.0; 3];
            if diffuse {
                match tex {
                    // Bilinear of T·L' = (bilinear of T)·L' (linearity).
                    Some((k, uv)) => {
                        let t = &b.textures[k];
                        o = lookup::<3>(t.width, t.height, &lit.texel_exit[k], uv);
                    }
                    None => {
                        for (w, &e) in s.weights.iter().zip(&el) {
                            let e = lit.exit[e as usize];
                            (0..3).for_each(|c| o[c] += w * e[c]);
                        }
                    }
                }
            }
            if let (Some(ks), Some(g)) = (glossy, lit.glossy.as_ref()) {
                let nc = lit.bands * lit.bands;
                ml[..nc].fill([0.0; 3]);
                for k in 0..3 {
                    let src = &g[el[k] as usize * nc..][..nc];
                    for (m, v) in ml.iter_mut().zip(src) {
                        (0..3).for_each(|c| m[c] += s.weights[k] * v[c]);
                    }
                }
                let r = 2.0 * s.normal.dot(s.view) * s.normal - s.view;
                let r = r.try_normalize().unwrap_or(s.normal);
                let gl = glossy_at(lit, &ml[..nc], r, ev, y);
                (0..3).for_each(|c| o[c] += ks * gl[c]);
            }
            o
        }
    }
}

/// Bilinear lookup of an `N`-channel texel-major image at `uv` ([`crate::texture::bilinear()`]);
/// 0 for an image of the wrong size or a non-finite UV, which [`crate::preview::light`] and the
/// readers rule out.
fn lookup<const N: usize>(
    w: u32,
    h: u32,
    values: &[impl crate::texture::TexelValue],
    uv: [f64; 2],
) -> [f64; N] {
    let mut o = [0.0; N];
    if let Ok(look) = Bilinear::new(w, h, values, N) {
        if look.sample_into(uv, &mut o).is_err() {
            o = [0.0; N];
        }
    }
    o
}
