//! Previews of baked transfer: the run-time half of PRT. A camera, primary visibility by a
//! [`Tracer`](crate::tracer::Tracer), and shading from the baked transfer under (rotated) SH
//! lighting, one panel of linear radiance and coverage at a time (`prtbake render` composes,
//! tone-maps and writes them).
//!
//! # Shading (Sloan, Kautz & Snyder 2002, sections 4 and 6)
//!
//! With `L` the probe's SH (RGB, the bake's band count `n`, asset frame), rotated by the light
//! rotation `R` (`L' = B(R) L`, [`crate::sh::ShRotation`]: the lighting turns with `R`, a
//! lobe about `d` moves to `R d`):
//!
//! - **diffuse** exit radiance at a hit with barycentric weights `w_k` on the corners' elements
//!   `e_k`: `L_o = Σ_k w_k Σ_i T_i(e_k) L'_i` per colour channel (grey transfer uses its one
//!   vector for all three). Interpolating `T` and then taking the dot product is the same as
//!   interpolating the per-element dot products (linearity), which is what is computed: one
//!   dot product per element, not per pixel.
//! - **glossy** (when the bake wrote `primvars:prt:transferMatrix`): the transferred incident
//!   radiance `L_in = M L'` (row = output coefficient), interpolated the same way, convolved with
//!   the normalised Phong lobe `g(t) = (s+1)/(2π) max(t, 0)^s` (ZH band factors `G_l`,
//!   [`crate::sh::zonal::normalized_phong_zh`], `s` the glossy exponent) and evaluated at the
//!   reflection direction `r = 2 (n·v) n - v` (`v` towards the eye, `n` the interpolated shading
//!   normal): `L_g = Σ_lm G_l (M L')_lm y_lm(r)`. Under constant light this is the lobe's
//!   integral over the visible hemisphere. The picture is `L_o + k_s L_g` (`--specular k_s`),
//!   or either term alone (`--shading diffuse|glossy`).
//! - **error**: `Σ_k w_k σ(e_k)`, the bake's per-element standard error (`transferError`).
//! - **per-texel transfer** (texture bakes, [`Baked::textures`]): a triangle that names a
//!   texture takes the UV `uv = Σ_k w_k uv_k` of its corners, and its diffuse exit radiance is
//!   the bilinear lookup at `uv` ([`crate::texture::bilinear()`]: texel `(i, j)`'s centre at
//!   `((i + ½)/W, 1 - (j + ½)/H)`, row 0 at the top, clamp to the edge texels) of the per-texel
//!   `T·L'`: by linearity the same as `T(uv)·L'` with `T` looked up bilinearly, one dot product
//!   per texel and lighting. The bake's gutters (texels outside the charts filled from their
//!   neighbours) are what keep a lookup at a chart's border from blending in unbaked, black
//!   texels: a UV seam then shows no line. `error` looks the per-texel error up the same way.
//!   The glossy term stays per element (the textures hold diffuse transfer only).
//!
//! # Camera
//!
//! Perspective pinhole, vertical field of view `fov`. Position from azimuth `az` about the up
//! axis (Y or Z, from the stage) and elevation `el` above the horizontal plane:
//! `eye = c + d (cos el cos az h₁ + cos el sin az h₂ + sin el u)` with `(h₁, h₂, u) = (x, y, z)`
//! for Z-up and `(x, -z, y)` for Y-up (a right-handed turn of the Z-up frame), looking at the
//! bounding-box centre `c`. Auto framing: the smallest `d` at which all eight bounding-box
//! corners are inside the frame (5% margin); a distance factor scales it.
//!
//! Pixels are sampled on an `aa x aa` grid of sub-pixel centres (deterministic); the coverage
//! (fraction of samples on the object) is the panel's alpha.

//! # Layout ([`Baked`])
//!
//! *Elements* are what the transfer is stored per (USD vertex or faceVarying elements, bake
//! points); every triangle corner names its element. Transfer and matrices are
//! [`crate::transfer::Transfer`]s with one point per element (matrix rows = exit coefficient,
//! columns = incident). Textures ([`TexelTransfer`]) hold one point per texel with the bake's
//! channel count, texel `(i, j)` at `j * W + i`, and a per-texel error; [`Baked::triangle_texture`] is empty or names, per
//! triangle, the texture and the corners' UVs (`None`: the triangle shades from its elements).

mod baked;
mod camera;
mod light;
mod panel;
mod shade;

pub use baked::{Baked, TexelTransfer};
pub use camera::{Camera, Lens, Orbit, Up};
pub use light::{glossy_at, light, Lit};
pub use panel::{bilinear_latlong, render, Background, Look, Panel};
pub use shade::{primary, shade, Quantity, Sample};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::analytic::{scenes, transfer};
    use crate::sh::{zonal, Evaluator64};
    use crate::tracer::ObvhsTracer;
    use crate::transfer::{Layout, Transfer};
    use glam::{DVec3, Vec3};
    use std::f64::consts::PI;

    /// A baked convex UV sphere with analytic unshadowed transfer and glossy matrices (the
    /// bake's own analytic path for points without occluders), grey albedo `rho`.
    fn sphere(bands: usize, rho: f64) -> Baked {
        let mesh = scenes::convex_sphere(48, 24, rho);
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
        let (vectors, matrices) = (Layout::vectors(bands, 1), Layout::matrices(bands, 1));
        Baked {
            corner_normals: tris
                .iter()
                .map(|t| t.map(|i| normals[i as usize].as_vec3().to_array()))
                .collect(),
            corner_elem: tris.clone(),
            positions: pos,
            triangles: tris,
            transfer: Transfer::new(vectors, tv).unwrap(),
            matrix: Some(Transfer::new(matrices, mv).unwrap()),
            error: None,
            textures: Vec::new(),
            triangle_texture: Vec::new(),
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
        let tracer = ObvhsTracer::build(crate::tracer::Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .unwrap();
        let cam = Camera::framed(
            b.bounds(),
            Orbit {
                up: Up::Z,
                azimuth: 30.0,
                elevation: 20.0,
                distance: 1.0,
            },
            Lens {
                fov_deg: 30.0,
                width: 40,
                height: 30,
            },
        );
        let lit = light(&b, &constant_light(bands, l), s).unwrap();
        let cap = zonal::cap_zh(bands, PI / 2.0).unwrap();
        let g = zonal::zh_to_band_factors(&zonal::normalized_phong_zh(bands, s).unwrap());
        let f = |t: f64| -> f64 {
            let p = crate::sh::legendre::legendre_all(bands, t);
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
    fn per_texel_transfer_is_the_bilinear_lookup_at_the_interpolated_uv() {
        // The unit square z = 0 with UV = (x, y); triangle 0 (below the diagonal) reads an 8x4
        // grey texture whose texel centres hold T_0 = f(u, v), linear, and an error g(u, v);
        // triangle 1 shades from its elements (T_0 = 0.7). Bilinear lookups reproduce linear
        // functions exactly between the texel centres, so under constant light L (L_0 = L√4π)
        // a pixel is f(u, v) L_0 at the point (u, v) = (x, y) where the pixel's ray meets the
        // plane, computed here from the camera alone (an oracle for the barycentric UV
        // interpolation and the texel convention: f depends on v, so a flipped row order
        // fails). Tolerance 1e-5: the hit's barycentrics are f32 (~1e-7 in UV), the texels f32.
        let (w, h) = (8u32, 4u32);
        let f = |u: f64, v: f64| 0.2 + 0.5 * u - 0.3 * v;
        let g = |u: f64, v: f64| 0.01 + 0.02 * u + 0.03 * v;
        let (mut tt, mut te) = (Vec::new(), Vec::new());
        for j in 0..h {
            for i in 0..w {
                let [u, v] = crate::texture::texel_centre_uv(w, h, i, j);
                tt.push(f(u, v) as f32);
                te.push(g(u, v) as f32);
            }
        }
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let triangles = vec![[0, 1, 2], [0, 2, 3]];
        let b = Baked {
            corner_normals: vec![[[0.0, 0.0, 1.0]; 3]; 2],
            corner_elem: triangles.clone(),
            transfer: Transfer::new(Layout::vectors(1, 1), vec![0.7; 4]).unwrap(),
            matrix: None,
            error: Some(vec![0.5; 4]),
            textures: vec![TexelTransfer {
                width: w,
                height: h,
                transfer: Transfer::new(Layout::vectors(1, 1), tt).unwrap(),
                error: Some(te),
            }],
            triangle_texture: vec![Some((0, [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])), None],
            positions,
            triangles,
        };
        let tracer = ObvhsTracer::build(crate::tracer::Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .unwrap();
        let cam = Camera::framed(
            b.bounds(),
            Orbit {
                up: Up::Z,
                azimuth: 20.0,
                elevation: 60.0,
                distance: 1.0,
            },
            Lens {
                fov_deg: 30.0,
                width: 48,
                height: 40,
            },
        );
        let l0 = (4.0 * PI).sqrt();
        let lit = light(&b, &constant_light(1, 1.0), 8.0).unwrap();
        let ev = Evaluator64::new(1).unwrap();
        let (mut y, mut ml) = (vec![0.0; 1], vec![[0.0; 3]; 1]);
        let exit = Quantity::Exit {
            diffuse: true,
            glossy: None,
        };
        let (mut textured, mut plain) = (0, 0);
        for py in 0..40 {
            for px in 0..48 {
                let (fx, fy) = (px as f64 + 0.5, py as f64 + 0.5);
                let Ok(smp) = primary(&b, &tracer, &cam, fx, fy) else {
                    continue;
                };
                let d = cam.dir(fx, fy);
                let p = cam.eye + (-cam.eye.z / d.z) * d;
                let got = shade(&b, &lit, exit, &smp, &ev, &mut y, &mut ml);
                let err = shade(&b, &lit, Quantity::Error, &smp, &ev, &mut y, &mut ml)[0];
                let inside = (0.5 / 8.0..=1.0 - 0.5 / 8.0).contains(&p.x)
                    && (0.5 / 4.0..=1.0 - 0.5 / 4.0).contains(&p.y);
                if smp.tri == 0 && inside && p.y < p.x - 1e-3 {
                    textured += 1;
                    let want = f(p.x, p.y) * l0;
                    assert!(
                        got.iter().all(|c| (c - want).abs() < 1e-5),
                        "{p}: {got:?} vs {want}"
                    );
                    assert!((err - g(p.x, p.y)).abs() < 1e-6, "{p}: error {err}");
                } else if smp.tri == 1 {
                    plain += 1;
                    assert!((got[0] - 0.7 * l0).abs() < 1e-5, "{got:?}");
                    assert!((err - 0.5).abs() < 1e-7, "{err}");
                }
            }
        }
        assert!(textured > 100 && plain > 100, "{textured} {plain}");
    }

    #[test]
    fn diffuse_convex_sphere_is_rho_l_everywhere() {
        // Unshadowed transfer (ρ/π) A_l y_lm(n) dotted with constant L: ρ L exactly (A_0 = π,
        // y_00 = 1/√4π) at every element, so at every hit. f32 transfer: 1e-6 relative.
        let (bands, rho, l) = (3, 0.6, 2.0);
        let b = sphere(bands, rho);
        let tracer = ObvhsTracer::build(crate::tracer::Triangles {
            positions: &b.positions,
            indices: &b.triangles,
        })
        .unwrap();
        let cam = Camera::framed(
            b.bounds(),
            Orbit {
                up: Up::Z,
                azimuth: 0.0,
                elevation: 0.0,
                distance: 1.0,
            },
            Lens {
                fov_deg: 30.0,
                width: 32,
                height: 32,
            },
        );
        let lit = light(&b, &constant_light(bands, l), 8.0).unwrap();
        let look = Look {
            lit: &lit,
            quantity: Quantity::Exit {
                diffuse: true,
                glossy: None,
            },
            background: &Background::Constant([l as f32; 3]),
        };
        let p = render(&b, &tracer, &cam, &look, 1).unwrap();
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
}
