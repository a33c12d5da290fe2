//! The run-time half of PRT for `prtbake render`: a camera, primary visibility by the tracer, and
//! shading from the baked transfer under (rotated) SH lighting.
//!
//! # Shading (Sloan, Kautz & Snyder 2002, sections 4 and 6)
//!
//! With `L` the probe's SH (RGB, the bake's band count `n`, asset frame), rotated by the light
//! rotation `R` (`L' = B(R) L`, [`prt_core::sh::ShRotation`]: the lighting turns with `R`, a
//! lobe about `d` moves to `R d`):
//!
//! - **diffuse** exit radiance at a hit with barycentric weights `w_k` on the corners' elements
//!   `e_k`: `L_o = Σ_k w_k Σ_i T_i(e_k) L'_i` per colour channel (grey transfer uses its one
//!   vector for all three). Interpolating `T` and then taking the dot product is the same as
//!   interpolating the per-element dot products (linearity), which is what is computed: one
//!   dot product per element, not per pixel.
//! - **glossy** (when the bake wrote `primvars:prt:transferMatrix`): the transferred incident
//!   radiance `L_in = M L'` (row = exit coefficient), interpolated the same way, convolved with
//!   the normalised Phong lobe `g(t) = (s+1)/(2π) max(t, 0)^s` (ZH band factors `G_l`,
//!   [`prt_core::sh::zonal::normalized_phong_zh`], `s = --glossy-exponent`) and evaluated at the
//!   reflection direction `r = 2 (n·v) n - v` (`v` towards the eye, `n` the interpolated shading
//!   normal): `L_g = Σ_lm G_l (M L')_lm y_lm(r)`. Under constant light this is the lobe's
//!   integral over the visible hemisphere. The picture is `L_o + k_s L_g` (`--specular k_s`),
//!   or either term alone (`--shading diffuse|glossy`).
//! - **error**: `Σ_k w_k σ(e_k)`, the bake's per-element standard error (`transferError`).
//!
//! # Camera
//!
//! Perspective pinhole, vertical field of view `fov`. Position from azimuth `az` about the up
//! axis (Y or Z, from the stage) and elevation `el` above the horizontal plane:
//! `eye = c + d (cos el cos az h₁ + cos el sin az h₂ + sin el u)` with `(h₁, h₂, u) = (x, y, z)`
//! for Z-up and `(x, -z, y)` for Y-up (a right-handed turn of the Z-up frame), looking at the
//! bounding-box centre `c`. Auto framing: the smallest `d` at which all eight bounding-box
//! corners are inside the frame (5% margin); `--camera az,el,dist` scales that distance.
//!
//! Pixels are sampled on an `aa x aa` grid of sub-pixel centres (deterministic); the coverage
//! (fraction of samples on the object) goes to the EXR's alpha.

use crate::render_scene::{Baked, Up};
use glam::{DMat3, DVec3, Vec3};
use prt_core::envmap::LatLongConvention;
use prt_core::sh::{self, zonal, Evaluator64, ShError};
use prt_core::tracer::{Ray, Tracer};
use rayon::prelude::*;

/// A perspective camera.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub eye: DVec3,
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    /// `tan(fov/2)` vertically and horizontally.
    pub tan_v: f64,
    pub tan_h: f64,
    pub width: usize,
    pub height: usize,
}

impl Camera {
    /// Camera at azimuth `az`, elevation `el` (degrees) looking at the centre of `bounds`,
    /// auto-framed (module docs), the distance scaled by `dist`.
    #[allow(clippy::too_many_arguments)]
    pub fn framed(
        bounds: ([f64; 3], [f64; 3]),
        up: Up,
        az: f64,
        el: f64,
        dist: f64,
        fov_deg: f64,
        width: usize,
        height: usize,
    ) -> Camera {
        let (lo, hi) = (DVec3::from(bounds.0), DVec3::from(bounds.1));
        let c = 0.5 * (lo + hi);
        let (h1, h2, u) = match up {
            Up::Z => (DVec3::X, DVec3::Y, DVec3::Z),
            Up::Y => (DVec3::X, DVec3::NEG_Z, DVec3::Y),
        };
        let (az, el) = (az.to_radians(), el.to_radians());
        let dir = el.cos() * az.cos() * h1 + el.cos() * az.sin() * h2 + el.sin() * u;
        let forward = -dir;
        let right = forward.cross(u).try_normalize().unwrap_or(h2);
        let cam_up = right.cross(forward);
        let tan_v = (0.5 * fov_deg.to_radians()).tan();
        let tan_h = tan_v * width as f64 / height as f64;
        // Smallest distance with every corner inside: for a corner p (relative to c) at depth
        // z = p·dir towards the eye, |p·right| <= (d - z) tan_h and |p·up| <= (d - z) tan_v.
        let mut d: f64 = 0.0;
        let mut near: f64 = 0.0;
        for k in 0..8 {
            let p = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            ) - c;
            let z = p.dot(dir);
            // 5% margin: the extreme corner lands at 1/1.05 of the half-frame.
            d = d
                .max(z + 1.05 * p.dot(right).abs() / tan_h)
                .max(z + 1.05 * p.dot(cam_up).abs() / tan_v);
            near = near.max(z);
        }
        let extent = (hi - lo).length().max(1e-30);
        let d = d.max(near + 1e-3 * extent) * dist;
        Camera {
            eye: c + d * dir,
            forward,
            right,
            up: cam_up,
            tan_v,
            tan_h,
            width,
            height,
        }
    }

    /// The unit direction through image position `(px, py)` (pixels, `(0, 0)` the top-left
    /// corner, row 0 on top).
    pub fn dir(&self, px: f64, py: f64) -> DVec3 {
        let x = (2.0 * px / self.width as f64 - 1.0) * self.tan_h;
        let y = (1.0 - 2.0 * py / self.height as f64) * self.tan_v;
        (self.forward + x * self.right + y * self.up).normalize()
    }
}

/// What the pixels show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantity {
    /// Exit radiance: diffuse and/or glossy terms with these weights.
    Exit { diffuse: bool, glossy: Option<f64> },
    /// The per-element standard error.
    Error,
}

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

/// Per-element shading inputs for one lighting: exit radiance `T·L'` (RGB) and, for glossy,
/// `M L'` (`n²` RGB coefficients).
pub struct Lit {
    pub exit: Vec<[f64; 3]>,
    pub glossy: Option<Vec<[f64; 3]>>,
    /// Band factors `G_l` of the glossy lobe.
    pub lobe: Vec<f64>,
    pub bands: usize,
}

/// Lights every element of `b` with the rotated SH `light` (`bands²` RGB coefficients).
pub fn light(b: &Baked, light: &[[f64; 3]], glossy_exponent: f64) -> Result<Lit, ShError> {
    let nc = b.bands * b.bands;
    if light.len() < nc {
        return Err(ShError::BadLength {
            what: "lighting SH",
            expected: nc,
            got: light.len(),
        });
    }
    let exit = (0..b.elements)
        .into_par_iter()
        .map(|e| {
            let mut o = [0.0; 3];
            for (k, ok) in o.iter_mut().enumerate() {
                let c = k.min(b.channels - 1);
                let t = &b.transfer[(e * b.channels + c) * nc..][..nc];
                *ok = t.iter().zip(light).map(|(t, l)| *t as f64 * l[k]).sum();
            }
            o
        })
        .collect();
    let glossy = b.matrix.as_ref().map(|(gc, m)| {
        let n2 = nc * nc;
        (0..b.elements)
            .into_par_iter()
            .flat_map_iter(|e| {
                (0..nc).map(move |row| {
                    let mut o = [0.0; 3];
                    for (k, ok) in o.iter_mut().enumerate() {
                        let c = k.min(gc - 1);
                        let r = &m[(e * gc + c) * n2 + row * nc..][..nc];
                        *ok = r.iter().zip(light).map(|(a, l)| *a as f64 * l[k]).sum();
                    }
                    o
                })
            })
            .collect()
    });
    let lobe = zonal::zh_to_band_factors(&zonal::normalized_phong_zh(b.bands, glossy_exponent)?);
    Ok(Lit {
        exit,
        glossy,
        lobe,
        bands: b.bands,
    })
}

/// One rendered panel (`width x height` of the camera, row 0 on top): linear RGB and coverage.
pub struct Panel {
    pub rgb: Vec<[f32; 3]>,
    pub alpha: Vec<f32>,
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
    match q {
        Quantity::Error => {
            let e = b.error.as_ref().map_or(0.0, |err| {
                (0..3)
                    .map(|k| s.weights[k] * err[el[k] as usize] as f64)
                    .sum()
            });
            [e; 3]
        }
        Quantity::Exit { diffuse, glossy } => {
            let mut o = [0.0; 3];
            if diffuse {
                for (w, &e) in s.weights.iter().zip(&el) {
                    let e = lit.exit[e as usize];
                    (0..3).for_each(|c| o[c] += w * e[c]);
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

/// Renders one panel (`aa x aa` samples per pixel, rows in parallel).
#[allow(clippy::too_many_arguments)]
pub fn render(
    b: &Baked,
    tracer: &dyn Tracer,
    cam: &Camera,
    lit: &Lit,
    q: Quantity,
    bg: &Background,
    aa: usize,
) -> Result<Panel, ShError> {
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

/// The rotation `R = R_k ⋯ R_1` of `--rotate-light AXIS:DEG` arguments (applied in the order
/// given), as a quaternion. Axes: `x`, `y`, `z`, or `up` (the stage's up axis).
pub fn parse_rotations(args: &[String], up: Up) -> Result<glam::DQuat, String> {
    let mut q = glam::DQuat::IDENTITY;
    for a in args {
        let (axis, deg) = a
            .split_once(':')
            .ok_or_else(|| format!("--rotate-light '{a}': expected AXIS:DEGREES, e.g. z:90"))?;
        let deg: f64 = deg
            .trim()
            .parse()
            .map_err(|_| format!("--rotate-light '{a}': '{deg}' is not a number of degrees"))?;
        if !deg.is_finite() {
            return Err(format!("--rotate-light '{a}': the angle must be finite"));
        }
        let ax = match axis.trim().to_ascii_lowercase().as_str() {
            "x" => DVec3::X,
            "y" => DVec3::Y,
            "z" => DVec3::Z,
            "up" => match up {
                Up::Y => DVec3::Y,
                Up::Z => DVec3::Z,
            },
            other => {
                return Err(format!(
                    "--rotate-light '{a}': axis '{other}' is not x, y, z or up"
                ))
            }
        };
        q = glam::DQuat::from_axis_angle(ax, deg.to_radians()) * q;
    }
    Ok(q.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use prt_core::bake::{analytic_scenes, transfer};
    use prt_core::tracer::ObvhsTracer;
    use std::f64::consts::PI;

    /// A baked convex UV sphere with analytic unshadowed transfer and glossy matrices (the
    /// bake's own analytic path for points without occluders), grey albedo `rho`.
    fn sphere(bands: usize, rho: f64) -> Baked {
        let mesh = analytic_scenes::convex_sphere(48, 24, rho);
        let pos = mesh.positions().to_vec();
        let tris = mesh.indices().to_vec();
        let ev = Evaluator64::new(bands).unwrap();
        let nc = bands * bands;
        let normals: Vec<DVec3> = mesh
            .area_weighted_normals()
            .into_iter()
            .map(|n| n.unwrap())
            .collect();
        let mut t = vec![0.0; nc];
        let mut m = vec![0.0; nc * nc];
        let (mut tv, mut mv) = (Vec::new(), Vec::new());
        for n in &normals {
            transfer::unshadowed(&ev, *n, &mut t);
            tv.extend(t.iter().map(|x| (x * rho) as f32));
            transfer::unshadowed_glossy(&ev, *n, &mut m);
            mv.extend(m.iter().map(|&x| x as f32));
        }
        Baked {
            path: "sphere".into(),
            kind: "unshadowed".into(),
            bands,
            up: Up::Z,
            corner_normals: tris
                .iter()
                .map(|t| t.map(|i| normals[i as usize].as_vec3().to_array()))
                .collect(),
            corner_elem: tris.clone(),
            elements: pos.len(),
            positions: pos,
            triangles: tris,
            channels: 1,
            transfer: tv,
            matrix: Some((1, mv)),
            error: None,
            notes: vec![],
        }
    }

    fn constant_light(bands: usize, l: f64) -> Vec<[f64; 3]> {
        let mut v = vec![[0.0; 3]; bands * bands];
        v[0] = [l * (4.0 * PI).sqrt(); 3];
        v
    }

    #[test]
    fn glossy_on_a_convex_sphere_under_constant_light_is_the_lobe_closed_form() {
        // Constant radiance L: (M L)(ω) is the band-limited hemisphere indicator about the
        // vertex normal n_v, L Σ_l h_l √((2l+1)/4π) P_l(n_v·ω) (h = cap of half-angle π/2),
        // and the Phong lobe about r gives, per vertex, F(n_v·r) = L Σ_l G_l h_l √((2l+1)/4π)
        // P_l(n_v·r) (Funk-Hecke). Interpolation is linear, so a pixel is Σ_k w_k F(n_k·r): an
        // oracle from the cap ZH, the Phong band factors and Legendre polynomials only,
        // independent of the hemisphere quadrature and the SH evaluation at r. Tolerance 2e-5
        // relative: the matrices are stored in f32 (rel. 6e-8 per entry, summed over n² = 25
        // rows with cancellation), the rest is f64.
        let (bands, l, s) = (5, 1.5, 8.0);
        let b = sphere(bands, 0.5);
        let tracer = ObvhsTracer::build(prt_core::tracer::Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .unwrap();
        let cam = Camera::framed(b.bounds(), Up::Z, 30.0, 20.0, 1.0, 30.0, 40, 30);
        let lit = light(&b, &constant_light(bands, l), s).unwrap();
        let cap = zonal::cap_zh(bands, PI / 2.0).unwrap();
        let g = zonal::zh_to_band_factors(&zonal::normalized_phong_zh(bands, s).unwrap());
        let f = |t: f64| -> f64 {
            let p = prt_core::sh::legendre::legendre_all(bands, t);
            (0..bands)
                .map(|k| l * g[k] * cap[k] * ((2 * k + 1) as f64 / (4.0 * PI)).sqrt() * p[k])
                .sum()
        };
        let ev = Evaluator64::new(bands).unwrap();
        let (mut y, mut ml) = (vec![0.0; bands * bands], vec![[0.0; 3]; bands * bands]);
        let (mut hits, mut worst) = (0, 0.0f64);
        for py in 0..30 {
            for px in 0..40 {
                let Ok(smp) = primary(&b, &tracer, &cam, px as f64 + 0.5, py as f64 + 0.5) else {
                    continue;
                };
                hits += 1;
                let got = shade(
                    &b,
                    &lit,
                    Quantity::Exit {
                        diffuse: false,
                        glossy: Some(1.0),
                    },
                    &smp,
                    &ev,
                    &mut y,
                    &mut ml,
                )[0];
                let r = 2.0 * smp.normal.dot(smp.view) * smp.normal - smp.view;
                let want: f64 = (0..3)
                    .map(|k| {
                        smp.weights[k]
                            * f(Vec3::from(b.corner_normals[smp.tri as usize][k])
                                .as_dvec3()
                                .dot(r.normalize())
                                .clamp(-1.0, 1.0))
                    })
                    .sum();
                worst = worst.max((got - want).abs() / want.abs());
            }
        }
        assert!(hits > 200, "{hits}");
        assert!(worst < 2e-5, "worst relative error {worst:e}");
        // With the reflection along the normal (r = n), F(1) tends to L (the whole lobe is
        // inside the hemisphere) as bands grow; at 5 bands and s = 8 it is 0.945 L (truncation of
        // the hemisphere and the lobe): a sanity bound on the closed form itself.
        assert!((f(1.0) / l - 1.0).abs() < 0.06, "{}", f(1.0) / l);
    }

    #[test]
    fn diffuse_convex_sphere_is_rho_l_everywhere() {
        // Unshadowed transfer (ρ/π) A_l y_lm(n) dotted with constant L: ρ L exactly (A_0 = π,
        // y_00 = 1/√4π) at every element, so at every hit. f32 transfer: 1e-6 relative.
        let (bands, rho, l) = (3, 0.6, 2.0);
        let b = sphere(bands, rho);
        let tracer = ObvhsTracer::build(prt_core::tracer::Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .unwrap();
        let cam = Camera::framed(b.bounds(), Up::Z, 0.0, 0.0, 1.0, 30.0, 32, 32);
        let lit = light(&b, &constant_light(bands, l), 8.0).unwrap();
        let p = render(
            &b,
            &tracer,
            &cam,
            &lit,
            Quantity::Exit {
                diffuse: true,
                glossy: None,
            },
            &Background::Constant([l as f32; 3]),
            1,
        )
        .unwrap();
        let obj: Vec<_> = p
            .rgb
            .iter()
            .zip(&p.alpha)
            .filter(|(_, a)| **a == 1.0)
            .collect();
        assert!(obj.len() > 400, "{}", obj.len());
        for (c, _) in obj {
            assert!(
                c.iter()
                    .all(|&x| (x as f64 - rho * l).abs() < 1e-6 * rho * l),
                "{c:?}"
            );
        }
    }

    #[test]
    fn auto_framing_keeps_the_box_inside_and_touches_an_edge() {
        // Every corner projects inside [-1, 1]² and at least one lies on the 5% margin.
        let bounds = ([-1.0, -0.3, -0.2], [1.0, 0.3, 0.6]);
        for up in [Up::Y, Up::Z] {
            let cam = Camera::framed(bounds, up, 35.0, 25.0, 1.0, 30.0, 64, 48);
            let mut edge: f64 = 0.0;
            for k in 0..8 {
                let p = DVec3::new(
                    [bounds.0[0], bounds.1[0]][k & 1],
                    [bounds.0[1], bounds.1[1]][(k >> 1) & 1],
                    [bounds.0[2], bounds.1[2]][(k >> 2) & 1],
                );
                let q = p - cam.eye;
                let z = q.dot(cam.forward);
                let (x, y) = (
                    q.dot(cam.right) / z / cam.tan_h,
                    q.dot(cam.up) / z / cam.tan_v,
                );
                assert!(x.abs() <= 1.0 && y.abs() <= 1.0, "{x} {y}");
                edge = edge.max(x.abs()).max(y.abs());
            }
            assert!((edge - 1.0 / 1.05).abs() < 1e-9, "{edge}");
        }
    }

    #[test]
    fn rotations_compose_in_the_order_given() {
        // x:90 then z:90 takes +y -> +z -> +z, and +x -> +x -> +y.
        let q = parse_rotations(&["x:90".into(), "z:90".into()], Up::Z).unwrap();
        assert!((q * DVec3::Y - DVec3::Z).length() < 1e-15);
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-15);
        let q = parse_rotations(&["up:90".into()], Up::Y).unwrap();
        assert!((q * DVec3::Z - DVec3::X).length() < 1e-15);
        assert!(parse_rotations(&["w:3".into()], Up::Y).is_err());
        assert!(parse_rotations(&["z".into()], Up::Y).is_err());
    }
}
