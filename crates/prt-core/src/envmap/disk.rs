//! Square images holding a disk that maps to the whole sphere: [`DiskLayout`] (Debevec's
//! angular map and the mirror ball).
//!
//! A square `N x N` image holding a disk inscribed in it: image coordinates
//! `u = 2(x+½)/N - 1` (right) and `v = 1 - 2(y+½)/N` (up), `ρ = √(u²+v²) <= 1`; texels outside the
//! disk are ignored. Both maps have their **centre on +z**, image right on +x and up on +y, and
//! their rim `ρ = 1` on the single direction -z (badly sampled there: a few texels cover the
//! neighbourhood of -z). With `θ` the angle from +z and `α = atan2(v, u) = atan2(D_y, D_x)`:
//!
//! | layout | `ρ(θ)` | direction of `(u, v)` | solid angle per unit image area |
//! |---|---|---|---|
//! | `Angular` (Debevec) | `θ/π` | `(sin πρ · u/ρ, sin πρ · v/ρ, cos πρ)` | `π sin(πρ)/ρ` |
//! | `MirrorBall` | `sin(θ/2)` | `(2n u, 2n v, 1 - 2ρ²)`, `n = √(1-ρ²)` | `4` |
//!
//! `Angular` is Debevec's light-probe angular map ("Light Probe Image Gallery", formula
//! `r = (1/π) acos(D_z)/√(D_x²+D_y²)`, `(u, v) = (D_x r, D_y r)`), here with atan2 for precision.
//! (Debevec's page describes the camera as looking down -z with the image centre "forward"; the
//! lookup formula, used here, puts the centre on +z: a probe with another axis convention is
//! aligned by a rotation applied by the caller, as for every layout.)
//!
//! `MirrorBall` is a chrome ball photographed orthographically from +z (view direction -z): the
//! ball normal at image point `(u, v)` is `n̂ = (u, v, n)`, and the reflected direction
//! `R = V - 2(V·n̂)n̂` with `V = (0, 0, -1)` gives the table, `cos θ = 1 - 2ρ²`, i.e. `ρ = sin(θ/2)`.
//!
//! Solid angles come from the Jacobian `dω = sin θ dθ dα` with `ρ dρ dα` the image area:
//! `J = sin θ (dθ/dρ)/ρ`. For the mirror ball `J = 4` exactly, so a texel's solid angle is 4 times
//! the exact area of the texel square clipped to the disk (closed form). For the angular map `J`
//! is integrated numerically over the clipped texel: Gauss-Legendre (8 x 8 points, 32 x 32 for
//! `N < 16`) in `(asin u, v)`, with the outer interval split where the disk boundary crosses the texel's rows, so every piece is smooth
//! (`J` vanishes on the rim, which keeps the integrand continuous). Both sum to `4π` (tests).
//!
//! Projection: [`crate::envmap::project_disk`] samples each texel overlapping the disk at its
//! centre direction with this solid angle.

use super::check_dir;
use crate::sh::quadrature::gauss_legendre;
use crate::sh::ShError;
use std::f64::consts::PI;

/// A square image holding a disk that maps to the whole sphere (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DiskLayout {
    /// Debevec's angular map: `ρ = θ/π`.
    Angular,
    /// Orthographic chrome ball seen from +z: `ρ = sin(θ/2)`.
    MirrorBall,
}

impl DiskLayout {
    /// Both layouts.
    pub const ALL: [DiskLayout; 2] = [DiskLayout::Angular, DiskLayout::MirrorBall];

    /// Unit direction at image coordinates `(u, v)` (`u` right, `v` up, both in `[-1, 1]`), or
    /// `None` outside the disk `u² + v² <= 1`.
    pub fn dir_of_uv(self, u: f64, v: f64) -> Option<[f64; 3]> {
        let rho = u.hypot(v);
        // Also rejects NaN.
        if rho.is_nan() || rho > 1.0 {
            return None;
        }
        if rho == 0.0 {
            return Some([0.0, 0.0, 1.0]);
        }
        Some(match self {
            DiskLayout::Angular => {
                let (s, c) = (PI * rho).sin_cos();
                [s * u / rho, s * v / rho, c]
            }
            DiskLayout::MirrorBall => {
                // n = √(1-ρ²) written as √((1-ρ)(1+ρ)) to keep precision at the rim.
                let n = ((1.0 - rho) * (1.0 + rho)).sqrt();
                [2.0 * n * u, 2.0 * n * v, 1.0 - 2.0 * rho * rho]
            }
        })
    }

    /// Image coordinates `(u, v)` of direction `dir` (any non-zero finite length). The rim
    /// direction -z, where the angle is undefined, maps to `(0, -1)`.
    pub fn uv_of_dir(self, dir: [f64; 3]) -> Result<(f64, f64), ShError> {
        check_dir(dir)?;
        let [x, y, z] = dir;
        let s = x.hypot(y);
        let theta = s.atan2(z);
        if s == 0.0 {
            return Ok(if z > 0.0 { (0.0, 0.0) } else { (0.0, -1.0) });
        }
        let rho = match self {
            DiskLayout::Angular => theta / PI,
            DiskLayout::MirrorBall => (0.5 * theta).sin(),
        };
        Ok((rho * x / s, rho * y / s))
    }

    /// Unit direction through the centre of texel `(x, y)` of an `n x n` image. Rim texels whose
    /// centre lies just outside the disk use the nearest rim point (direction -z).
    pub fn dir_of_texel(self, n: usize, x: usize, y: usize) -> [f64; 3] {
        let (u, v) = texel_centre(n, x, y);
        let rho = u.hypot(v);
        let (u, v) = if rho > 1.0 {
            (u / rho, v / rho)
        } else {
            (u, v)
        };
        self.dir_of_uv(u, v).unwrap_or([0.0, 0.0, -1.0])
    }

    /// Texel `(x, y)` of an `n x n` image containing direction `dir`.
    pub fn texel_of_dir(self, n: usize, dir: [f64; 3]) -> Result<(usize, usize), ShError> {
        if n == 0 {
            return Err(ShError::Invalid(
                "disk image size must be at least 1".into(),
            ));
        }
        let (u, v) = self.uv_of_dir(dir)?;
        let nf = n as f64;
        let x = (((u + 1.0) * 0.5 * nf).floor().max(0.0) as usize).min(n - 1);
        let y = (((1.0 - v) * 0.5 * nf).floor().max(0.0) as usize).min(n - 1);
        Ok((x, y))
    }

    /// Solid angle of the part of texel `(x, y)` of an `n x n` image inside the disk (module
    /// docs: exact for the mirror ball, Gauss-Legendre for the angular map). 0 outside.
    pub fn texel_solid_angle(self, n: usize, x: usize, y: usize) -> f64 {
        let nf = n as f64;
        let (u0, u1) = (2.0 * x as f64 / nf - 1.0, 2.0 * (x + 1) as f64 / nf - 1.0);
        let (v0, v1) = (1.0 - 2.0 * (y + 1) as f64 / nf, 1.0 - 2.0 * y as f64 / nf);
        match self {
            DiskLayout::MirrorBall => mirror_ball_texel(u0, u1, v0, v1),
            DiskLayout::Angular => angular_texel(&angular_rule(n), u0, u1, v0, v1),
        }
    }

    /// [`DiskLayout::texel_solid_angle`] of every texel, row-major (`n²` entries).
    pub fn solid_angles(self, n: usize) -> Vec<f64> {
        let gl = angular_rule(n);
        let nf = n as f64;
        let c = |k: usize| 2.0 * k as f64 / nf - 1.0;
        let mut out = Vec::with_capacity(n * n);
        for y in 0..n {
            let (v0, v1) = (-c(y + 1), -c(y));
            for x in 0..n {
                let (u0, u1) = (c(x), c(x + 1));
                out.push(match self {
                    DiskLayout::MirrorBall => mirror_ball_texel(u0, u1, v0, v1),
                    DiskLayout::Angular => angular_texel(&gl, u0, u1, v0, v1),
                });
            }
        }
        out
    }
}

fn texel_centre(n: usize, x: usize, y: usize) -> (f64, f64) {
    let nf = n as f64;
    (
        2.0 * (x as f64 + 0.5) / nf - 1.0,
        1.0 - 2.0 * (y as f64 + 0.5) / nf,
    )
}

/// Mirror-ball solid angle of `[u0,u1] x [v0,v1]`: `J = 4` times its exact area inside the disk.
fn mirror_ball_texel(u0: f64, u1: f64, v0: f64, v1: f64) -> f64 {
    let a = disk_area(u1, v1) - disk_area(u0, v1) - disk_area(u1, v0) + disk_area(u0, v0);
    4.0 * a.max(0.0)
}

/// Area of `[0, x] x [0, y]` (signed: `sgn x sgn y` times that of `|x|, |y|`) inside the unit
/// disk. For `x, y >= 0` beyond the circle's crossing `a = √(1-y²)` of the top edge the area is
/// `a y + G(x) - G(a)` with `G(t) = ∫ √(1-t²) dt = (t √(1-t²) + asin t)/2`.
fn disk_area(x: f64, y: f64) -> f64 {
    let sign = x.signum() * y.signum();
    let (x, y) = (x.abs().min(1.0), y.abs().min(1.0));
    if x == 0.0 || y == 0.0 {
        return 0.0;
    }
    let g = |t: f64| 0.5 * (t * ((1.0 - t) * (1.0 + t)).sqrt() + t.asin());
    let a = if x * x + y * y <= 1.0 {
        x * y
    } else {
        let xa = ((1.0 - y) * (1.0 + y)).sqrt();
        xa * y + g(x) - g(xa)
    };
    sign * a
}

/// Gauss-Legendre nodes and weights on [-1, 1] for the texels of an `n x n` angular map: 8 points
/// per direction once a texel spans at most 1/8 of the disk's radius, 32 below that (a single
/// texel covering the whole disk needs 16 points for 3e-10, 32 for rounding).
fn angular_rule(n: usize) -> Vec<(f64, f64)> {
    let g = gauss_legendre(if n >= 16 { 8 } else { 32 }).expect("order > 0");
    g.x.into_iter().zip(g.w).collect()
}

/// Angular-map density `π sin(πρ)/ρ` (`π²` at the centre), 0 outside the disk.
#[inline]
fn angular_density(u: f64, v: f64) -> f64 {
    let rho = u.hypot(v);
    if rho >= 1.0 {
        0.0
    } else if rho < 1e-8 {
        // sin(πρ)/ρ = π(1 - (πρ)²/6 + ...): the series to rounding.
        PI * PI * (1.0 - (PI * rho).powi(2) / 6.0)
    } else {
        PI * (PI * rho).sin() / rho
    }
}

/// `∫∫ J du dv` over `[u0,u1] x [v0,v1]` clipped to the disk: outer rule over `asin u`, split where the
/// circle crosses `v = v0` or `v = v1` so that the clipped inner interval varies smoothly on each
/// piece; inner rule over the clipped v interval.
fn angular_texel(gl: &[(f64, f64)], u0: f64, u1: f64, v0: f64, v1: f64) -> f64 {
    let (a, b) = (u0.max(-1.0), u1.min(1.0));
    if a >= b {
        return 0.0;
    }
    // Entirely outside the disk: the nearest point of the rectangle is beyond the rim.
    let nu = 0.0f64.clamp(u0, u1);
    let nv = 0.0f64.clamp(v0, v1);
    if nu.hypot(nv) >= 1.0 {
        return 0.0;
    }
    let mut cuts = vec![a, b];
    for v in [v0, v1] {
        if v.abs() < 1.0 {
            let h = ((1.0 - v) * (1.0 + v)).sqrt();
            for c in [-h, h] {
                if c > a && c < b {
                    cuts.push(c);
                }
            }
        }
    }
    cuts.sort_by(f64::total_cmp);
    // The outer variable is t = asin u (du = cos t dt): the disk's half-height √(1-u²) = cos t is
    // then analytic up to u = ±1, where in u it has an infinite slope that would cost the rule
    // its spectral convergence (measured 4e-4 on the sum for N = 1 without it).
    let mut total = 0.0;
    for w in cuts.windows(2) {
        let (p, q) = (w[0].asin(), w[1].asin());
        let (tm, tr) = (0.5 * (p + q), 0.5 * (q - p));
        for &(xt, wt) in gl {
            let (u, h) = (tm + tr * xt).sin_cos();
            let (c, d) = (v0.max(-h), v1.min(h));
            if c >= d {
                continue;
            }
            let (vm, vr) = (0.5 * (c + d), 0.5 * (d - c));
            let inner: f64 = gl
                .iter()
                .map(|&(xv, wv)| wv * angular_density(u, vm + vr * xv))
                .sum();
            total += wt * tr * h * vr * inner;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{angle, unit, DIRS};
    use super::*;

    #[test]
    fn disk_formulas_match_published_ones() {
        for d in DIRS {
            let [x, y, z] = unit(d);
            let s = (x * x + y * y).sqrt();
            // Debevec: r = (1/π) acos(D_z)/√(D_x²+D_y²), (u, v) = (D_x r, D_y r).
            let r = z.acos() / PI / s;
            let (u, v) = DiskLayout::Angular.uv_of_dir(d).unwrap();
            assert!((u - x * r).abs() < 1e-14 && (v - y * r).abs() < 1e-14);
            // Mirror ball: the ball normal is the half vector of +z (towards the camera) and d.
            let nrm = unit([x, y, z + 1.0]);
            let (u, v) = DiskLayout::MirrorBall.uv_of_dir(d).unwrap();
            assert!((u - nrm[0]).abs() < 1e-14 && (v - nrm[1]).abs() < 1e-14);
            // Reflection law: R = V - 2 (V·n) n with V = -z gives d back.
            let vn = -nrm[2];
            let refl = [
                -2.0 * vn * nrm[0],
                -2.0 * vn * nrm[1],
                -1.0 - 2.0 * vn * nrm[2],
            ];
            assert!(angle(refl, [x, y, z]) < 1e-14);
            for layout in DiskLayout::ALL {
                let (u, v) = layout.uv_of_dir(d).unwrap();
                assert!(
                    angle(layout.dir_of_uv(u, v).unwrap(), [x, y, z]) < 1e-14,
                    "{layout:?}"
                );
            }
        }
        for layout in DiskLayout::ALL {
            assert_eq!(layout.dir_of_uv(0.0, 0.0), Some([0.0, 0.0, 1.0]));
            assert!(layout.dir_of_uv(0.8, 0.7).is_none());
            let rim = layout.dir_of_uv(0.6, 0.8).unwrap();
            assert!(angle(rim, [0.0, 0.0, -1.0]) < 1e-7, "{layout:?} {rim:?}");
            assert!(layout.uv_of_dir([0.0, 0.0, 0.0]).is_err());
            assert!(layout.texel_of_dir(0, [0.0, 0.0, 1.0]).is_err());
        }
    }

    #[test]
    fn disk_texel_round_trip() {
        for layout in DiskLayout::ALL {
            let n = 64;
            for y in 0..n {
                for x in 0..n {
                    let (u, v) = texel_centre(n, x, y);
                    if u.hypot(v) < 0.97 {
                        let d = layout.dir_of_texel(n, x, y);
                        assert_eq!(layout.texel_of_dir(n, d).unwrap(), (x, y), "{layout:?}");
                    }
                }
            }
        }
    }

    use prt_test_support::compensated_sum as neumaier;

    #[test]
    fn disk_solid_angles_sum_to_4pi() {
        // Mirror ball: exact areas; each is a difference of O(1) corner values, so rounding grows
        // like ε N² (measured 1.8e-12 at N = 256): tolerance 1e-11.
        // Angular: Gauss-Legendre on smooth pieces; measured |Σ - 4π| <= 1.1e-14 for N <= 17,
        // 3.6e-15 at N = 256; tolerance 1e-11.
        for n in [1usize, 2, 3, 17, 256] {
            let mb = neumaier(DiskLayout::MirrorBall.solid_angles(n));
            assert!(
                (mb - 4.0 * PI).abs() < 1e-11,
                "mirror ball N={n}: {:e}",
                mb - 4.0 * PI
            );
            let an = neumaier(DiskLayout::Angular.solid_angles(n));
            assert!(
                (an - 4.0 * PI).abs() < 1e-11,
                "angular N={n}: {:e}",
                an - 4.0 * PI
            );
        }
        // Per texel against the density at the centre times the texel area, well inside the disk:
        // agreement to O(1/N²).
        let n = 512;
        for layout in DiskLayout::ALL {
            let (x, y) = (300, 100);
            let (u, v) = texel_centre(n, x, y);
            let dens = match layout {
                DiskLayout::MirrorBall => 4.0,
                DiskLayout::Angular => angular_density(u, v),
            };
            let area = (2.0 / n as f64).powi(2);
            let om = layout.texel_solid_angle(n, x, y);
            assert!((om / (dens * area) - 1.0).abs() < 1e-4, "{layout:?}");
            assert_eq!(om, layout.solid_angles(n)[y * n + x]);
        }
        // A corner texel lies outside the disk.
        assert_eq!(DiskLayout::Angular.texel_solid_angle(64, 0, 0), 0.0);
        assert_eq!(DiskLayout::MirrorBall.texel_solid_angle(64, 63, 0), 0.0);
    }
}
