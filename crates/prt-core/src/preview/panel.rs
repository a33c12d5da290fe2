//! One rendered panel: `aa x aa` samples per pixel, rows in parallel, missed rays shaded by the
//! background (the probe looked up at `Rᵀ d`, its rotated SH reconstruction, or a constant).

use crate::envmap::LatLongConvention;
use crate::preview::{primary, shade, Baked, Camera, Lit, Quantity};
use crate::sh::{self, Evaluator64, ShError};
use crate::tracer::Tracer;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// The background of missed rays.
pub enum Background<'a> {
    /// The lat-long probe looked up (bilinear) at `Rᵀ d`.
    Probe {
        pixels: &'a [[f32; 3]],
        width: usize,
        height: usize,
        conv: LatLongConvention,
        inverse: DMat3,
    },
    /// The rotated SH reconstruction at `d`.
    Sh(&'a [[f64; 3]]),
    Constant([f32; 3]),
}

impl Background<'_> {
    fn at(&self, d: DVec3, ev: &Evaluator64, y: &mut [f64]) -> [f32; 3] {
        match self {
            Background::Constant(c) => *c,
            Background::Sh(l) => {
                ev.eval_unit_unchecked(d.to_array(), &mut y[..l.len()]);
                let mut o = [0.0; 3];
                for (c, yi) in l.iter().zip(y.iter()) {
                    (0..3).for_each(|k| o[k] += c[k] * yi);
                }
                o.map(|x| x as f32)
            }
            Background::Probe {
                pixels,
                width,
                height,
                conv,
                inverse,
            } => {
                let Ok((s, t)) = conv.st_of_dir((*inverse * d).to_array()) else {
                    return [0.0; 3];
                };
                bilinear_latlong(pixels, *width, *height, s, t)
            }
        }
    }
}

/// Bilinear lookup of a lat-long image at `(s, t)`: wraps in `s`, clamps in `t`.
pub fn bilinear_latlong(pixels: &[[f32; 3]], w: usize, h: usize, s: f64, t: f64) -> [f32; 3] {
    let x = s * w as f64 - 0.5;
    let y = (t * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let xi = |k: f64| (k.rem_euclid(w as f64) as usize).min(w - 1);
    let (xa, xb) = (xi(x0), xi(x0 + 1.0));
    let (ya, yb) = (y0 as usize, (y0 as usize + 1).min(h - 1));
    let p = |x: usize, y: usize| pixels[y * w + x];
    std::array::from_fn(|k| {
        let top = p(xa, ya)[k] as f64 * (1.0 - fx) + p(xb, ya)[k] as f64 * fx;
        let bot = p(xa, yb)[k] as f64 * (1.0 - fx) + p(xb, yb)[k] as f64 * fx;
        (top * (1.0 - fy) + bot * fy) as f32
    })
}

/// One rendered panel (`width x height` of the camera, row 0 on top): linear RGB and coverage.
pub struct Panel {
    pub rgb: Vec<[f32; 3]>,
    pub alpha: Vec<f32>,
}

/// What a panel shows of a bake: the light it is lit by, the quantity drawn and what is seen
/// where no surface is hit.
pub struct Look<'a> {
    pub lit: &'a Lit,
    pub quantity: Quantity,
    pub background: &'a Background<'a>,
}

/// Renders one panel (`aa x aa` samples per pixel, rows in parallel).
pub fn render(
    b: &Baked,
    tracer: &dyn Tracer,
    cam: &Camera,
    look: &Look,
    aa: usize,
) -> Result<Panel, ShError> {
    let Look {
        lit,
        quantity: q,
        background: bg,
    } = *look;
    let (w, h) = (cam.width, cam.height);
    let bands = lit.bands.max(match bg {
        Background::Sh(l) => sh::bands_of_len(l.len()).unwrap_or(1),
        _ => 1,
    });
    let ev = Evaluator64::new(bands)?;
    let nc = bands * bands;
    let aa = aa.max(1);
    let inv = 1.0 / (aa * aa) as f64;
    let rows: Vec<(Vec<[f32; 3]>, Vec<f32>)> = (0..h)
        .into_par_iter()
        .map(|py| {
            let mut y = vec![0.0; nc];
            let mut ml = vec![[0.0; 3]; nc];
            let mut rgb = Vec::with_capacity(w);
            let mut alpha = Vec::with_capacity(w);
            for px in 0..w {
                let (mut acc, mut cov) = ([0.0f64; 3], 0usize);
                for sy in 0..aa {
                    for sx in 0..aa {
                        let (fx, fy) = (
                            px as f64 + (sx as f64 + 0.5) / aa as f64,
                            py as f64 + (sy as f64 + 0.5) / aa as f64,
                        );
                        let v = match primary(b, tracer, cam, fx, fy) {
                            Ok(s) => {
                                cov += 1;
                                shade(b, lit, q, &s, &ev, &mut y, &mut ml)
                            }
                            Err(d) => bg.at(d, &ev, &mut y).map(f64::from),
                        };
                        (0..3).for_each(|k| acc[k] += v[k]);
                    }
                }
                rgb.push(acc.map(|x| (x * inv) as f32));
                alpha.push((cov as f64 * inv) as f32);
            }
            (rgb, alpha)
        })
        .collect();
    let (mut rgb, mut alpha) = (Vec::with_capacity(w * h), Vec::with_capacity(w * h));
    for (r, a) in rows {
        rgb.extend(r);
        alpha.extend(a);
    }
    Ok(Panel { rgb, alpha })
}
