//! More environment-map layouts: cube-map crosses, Debevec's angular map and the mirror ball.
//!
//! Same frame and image conventions as [`super::layout`]: directions in the asset frame (z the SH
//! polar axis), texel `(x, y)` is column `x` and row `y` with **row 0 on top**. Every layout has
//! a direction <-> texel mapping and a texel solid angle, and is projected by sampling each texel
//! at its centre direction with that weight ([`project_cross`], [`project_disk`]).
//!
//! # Crosses ([`CrossLayout`])
//!
//! One image of `N x N` cells, each face in a cell, the other cells unused (ignored):
//!
//! | layout | size | row 0 | row 1 | row 2 | row 3 |
//! |---|---|---|---|---|---|
//! | `Horizontal` | `4N x 3N` | `. +Y . .` | `-X +Z +X -Z` | `. -Y . .` | |
//! | `Vertical` | `3N x 4N` | `. +Y .` | `-X +Z +X` | `. -Y .` | `. -Z .` rotated 180° |
//!
//! Each face is stored in its OpenGL orientation (the face table of [`super::layout`]), which is
//! what makes neighbouring cells continuous across their shared edges (tested); in the vertical
//! cross -Z sits under -Y and is therefore upside down (rotated 180°: cell texel `(x, y)` is
//! face texel `(N-1-x, N-1-y)`), as in HDRShop / cmft / Debevec's `*_cross.hdr`. Centre cell: +Z.
//!
//! # Disk layouts ([`DiskLayout`])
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

use super::layout::{CubeConvention, CubeFace, CubeTexel};
use super::project::project_samples_rgb;
use super::quadrature::gauss_legendre;
use super::ShError;
use std::f64::consts::PI;

/// A cube map stored as a cross in one image (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CrossLayout {
    /// `4N x 3N`: `. +Y . .` / `-X +Z +X -Z` / `. -Y . .`.
    Horizontal,
    /// `3N x 4N`: `. +Y .` / `-X +Z +X` / `. -Y .` / `. -Z .` with -Z rotated 180°.
    Vertical,
}

impl CrossLayout {
    /// Both crosses.
    pub const ALL: [CrossLayout; 2] = [CrossLayout::Horizontal, CrossLayout::Vertical];

    /// `(width, height)` of the image for face size `n`.
    pub const fn image_size(self, n: usize) -> (usize, usize) {
        match self {
            CrossLayout::Horizontal => (4 * n, 3 * n),
            CrossLayout::Vertical => (3 * n, 4 * n),
        }
    }

    /// The face size of a `width x height` image in this layout, if the shape fits.
    pub fn face_size(self, width: usize, height: usize) -> Option<usize> {
        let (cw, ch) = self.image_size(1);
        let n = width / cw;
        (n > 0 && width == cw * n && height == ch * n).then_some(n)
    }

    /// Cell `(column, row)` of `face` and whether it is stored rotated by 180°.
    pub const fn cell(self, face: CubeFace) -> (usize, usize, bool) {
        match (self, face) {
            (_, CubeFace::PosY) => (1, 0, false),
            (_, CubeFace::NegX) => (0, 1, false),
            (_, CubeFace::PosZ) => (1, 1, false),
            (_, CubeFace::PosX) => (2, 1, false),
            (_, CubeFace::NegY) => (1, 2, false),
            (CrossLayout::Horizontal, CubeFace::NegZ) => (3, 1, false),
            (CrossLayout::Vertical, CubeFace::NegZ) => (1, 3, true),
        }
    }

    /// Image pixel `(x, y)` holding cube texel `t` (face size `n`, `t.x, t.y < n`).
    pub const fn pixel_of_texel(self, n: usize, t: CubeTexel) -> (usize, usize) {
        let (c, r, rot) = self.cell(t.face);
        let (x, y) = if rot {
            (n - 1 - t.x, n - 1 - t.y)
        } else {
            (t.x, t.y)
        };
        (c * n + x, r * n + y)
    }

    /// The cube texel stored at image pixel `(x, y)`, or `None` in an unused cell.
    pub fn texel_of_pixel(self, n: usize, x: usize, y: usize) -> Option<CubeTexel> {
        if n == 0 {
            return None;
        }
        let (c, r) = (x / n, y / n);
        let face = CubeFace::ALL.into_iter().find(|&f| {
            let (fc, fr, _) = self.cell(f);
            (fc, fr) == (c, r)
        })?;
        let (fx, fy) = (x % n, y % n);
        let rot = self.cell(face).2;
        let (tx, ty) = if rot {
            (n - 1 - fx, n - 1 - fy)
        } else {
            (fx, fy)
        };
        Some(CubeTexel { face, x: tx, y: ty })
    }

    /// Unit direction through the centre of image pixel `(x, y)`, `None` in an unused cell.
    pub fn dir_of_pixel(self, n: usize, x: usize, y: usize) -> Option<[f64; 3]> {
        self.texel_of_pixel(n, x, y)
            .map(|t| CubeConvention::OpenGl.dir_of_texel(n, t))
    }

    /// Image pixel containing direction `dir` (ties as [`CubeConvention::texel_of_dir`]).
    pub fn pixel_of_dir(self, n: usize, dir: [f64; 3]) -> Result<(usize, usize), ShError> {
        let t = CubeConvention::OpenGl.texel_of_dir(n, dir)?;
        Ok(self.pixel_of_texel(n, t))
    }

    /// Rearranges a `width x height` cross image into the [`CubeConvention::OpenGl`] buffer
    /// (`6n²` texels, faces +X..-Z) and returns it with the face size `n`.
    pub fn to_faces<T: Copy>(
        self,
        image: &[T],
        width: usize,
        height: usize,
    ) -> Result<(Vec<T>, usize), ShError> {
        let n = self.face_size(width, height).ok_or_else(|| {
            let (cw, ch) = self.image_size(1);
            ShError::Invalid(format!(
                "a {width}x{height} image is not a {self:?} cross: expected {cw}N x {ch}N"
            ))
        })?;
        if image.len() != width * height {
            return Err(ShError::BadLength {
                what: "cross image",
                expected: width * height,
                got: image.len(),
            });
        }
        let mut out = Vec::with_capacity(6 * n * n);
        for face in CubeFace::ALL {
            for y in 0..n {
                for x in 0..n {
                    let (px, py) = self.pixel_of_texel(n, CubeTexel { face, x, y });
                    out.push(image[py * width + px]);
                }
            }
        }
        Ok((out, n))
    }
}

/// Projects a cross image (RGB, row 0 on top) onto `bands` bands, asset frame: the faces are
/// taken out ([`CrossLayout::to_faces`]) and projected as a cube map with exact texel solid
/// angles ([`super::project::project_cube`]). Unused cells are ignored.
pub fn project_cross(
    bands: usize,
    image: &[[f32; 3]],
    width: usize,
    height: usize,
    layout: CrossLayout,
) -> Result<Vec<[f64; 3]>, ShError> {
    let (faces, n) = layout.to_faces(image, width, height)?;
    super::project::project_cube(bands, &faces, n, CubeConvention::OpenGl)
}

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
            DiskLayout::MirrorBall => {
                let a =
                    disk_area(u1, v1) - disk_area(u0, v1) - disk_area(u1, v0) + disk_area(u0, v0);
                4.0 * a.max(0.0)
            }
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
                    DiskLayout::MirrorBall => {
                        let a = disk_area(u1, v1) - disk_area(u0, v1) - disk_area(u1, v0)
                            + disk_area(u0, v0);
                        4.0 * a.max(0.0)
                    }
                    DiskLayout::Angular => angular_texel(&gl, u0, u1, v0, v1),
                });
            }
        }
        out
    }
}

/// Projects a square disk-layout image (RGB, row 0 on top) onto `bands` bands, asset frame: each
/// texel overlapping the disk is sampled at its centre direction, weighted by its solid angle.
pub fn project_disk(
    bands: usize,
    image: &[[f32; 3]],
    width: usize,
    height: usize,
    layout: DiskLayout,
) -> Result<Vec<[f64; 3]>, ShError> {
    if width != height || width == 0 {
        return Err(ShError::Invalid(format!(
            "a {layout:?} probe must be a non-empty square image, got {width}x{height}"
        )));
    }
    let n = width;
    if image.len() != n * n {
        return Err(ShError::BadLength {
            what: "disk image",
            expected: n * n,
            got: image.len(),
        });
    }
    let om = layout.solid_angles(n);
    let (mut dirs, mut weights, mut values) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &w) in om.iter().enumerate() {
        if w > 0.0 {
            let (x, y) = (i % n, i / n);
            dirs.push(layout.dir_of_texel(n, x, y));
            weights.push(w);
            let px = image[i];
            if let Some(ch) = px.iter().position(|c| !c.is_finite()) {
                return Err(ShError::NonFinite {
                    at: format!("{layout:?} texel (x={x}, y={y}) channel {ch}"),
                    value: f64::from(px[ch]),
                });
            }
            values.push(px.map(f64::from));
        }
    }
    project_samples_rgb(bands, &dirs, &weights, &values)
}

fn texel_centre(n: usize, x: usize, y: usize) -> (f64, f64) {
    let nf = n as f64;
    (
        2.0 * (x as f64 + 0.5) / nf - 1.0,
        1.0 - 2.0 * (y as f64 + 0.5) / nf,
    )
}

fn check_dir(d: [f64; 3]) -> Result<(), ShError> {
    if d.iter().all(|c| c.is_finite()) && d.iter().any(|&c| c != 0.0) {
        Ok(())
    } else {
        Err(ShError::BadDirection(d))
    }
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
    use super::*;
    use crate::sh::layout::CubeConvention;

    fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
        let dot: f64 = (0..3).map(|k| a[k] * b[k]).sum();
        let cr = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        cr.iter().map(|c| c * c).sum::<f64>().sqrt().atan2(dot)
    }

    fn unit(d: [f64; 3]) -> [f64; 3] {
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|c| c / n)
    }

    /// Band 1 of a projection as a direction: `c_1,-1 = -k y`, `c_10 = k z`, `c_11 = -k x`.
    fn band1_dir(c: &[[f64; 3]]) -> [f64; 3] {
        unit([-c[3][0], -c[1][0], c[2][0]])
    }

    // A set of directions away from -z (the disk maps' rim) and from cube edges.
    const DIRS: [[f64; 3]; 5] = [
        [0.3, -0.5, 0.8],
        [-0.9, 0.1, -0.2],
        [0.05, 0.99, 0.1],
        [-0.2, -0.3, -0.6],
        [0.7, 0.2, 0.1],
    ];

    #[test]
    fn crosses_are_continuous_across_cell_edges() {
        // Oracle independent of the cell table: neighbouring pixels of the image that both hold
        // a face must look in nearby directions (within 2 texel pitches, 2 * 2/N rad at most).
        let n = 8;
        for layout in CrossLayout::ALL {
            let (w, h) = layout.image_size(n);
            let mut pairs = 0;
            for y in 0..h {
                for x in 0..w {
                    let Some(d) = layout.dir_of_pixel(n, x, y) else {
                        continue;
                    };
                    for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                        if nx >= w || ny >= h {
                            continue;
                        }
                        if let Some(e) = layout.dir_of_pixel(n, nx, ny) {
                            assert!(
                                angle(d, e) < 4.0 / n as f64,
                                "{layout:?} ({x},{y})-({nx},{ny})"
                            );
                            pairs += 1;
                        }
                    }
                }
            }
            // 6 faces of 2n(n-1) inner pairs plus the 5 shared cell edges of n pairs each.
            assert_eq!(pairs, 6 * 2 * n * (n - 1) + 5 * n, "{layout:?}");
        }
        // The vertical cross's -Z is upside down: its cell's top row looks towards -y.
        let d = CrossLayout::Vertical
            .dir_of_pixel(n, n + n / 2, 3 * n)
            .unwrap();
        assert!(d[1] < -0.6 && d[2] < -0.7, "{d:?}");
        // Centre cell +Z, right of it +X.
        assert_eq!(
            CrossLayout::Horizontal
                .pixel_of_dir(n, [0.0, 0.0, 1.0])
                .unwrap(),
            (n + n / 2, n + n / 2)
        );
        assert_eq!(
            CrossLayout::Horizontal
                .pixel_of_dir(n, [1.0, 0.0, 0.0])
                .unwrap(),
            (2 * n + n / 2, n + n / 2)
        );
    }

    #[test]
    fn cross_round_trips_and_shapes() {
        let n = 5;
        for layout in CrossLayout::ALL {
            let (w, h) = layout.image_size(n);
            assert_eq!(layout.face_size(w, h), Some(n));
            assert_eq!(layout.face_size(w + 1, h), None);
            let img: Vec<usize> = (0..w * h).collect();
            let (faces, m) = layout.to_faces(&img, w, h).unwrap();
            assert_eq!(m, n);
            for (i, &p) in faces.iter().enumerate() {
                let t = CubeConvention::OpenGl.texel_of_index(n, i);
                assert_eq!(layout.texel_of_pixel(n, p % w, p / w), Some(t));
            }
            assert!(layout.to_faces(&img[1..], w, h).is_err());
        }
    }

    #[test]
    fn single_bright_texel_crosses() {
        // Band 1 of a single texel of value 1 is Ω y_1m(d): it points exactly at the texel centre
        // (1e-12: rounding), and the centre is within half a texel diagonal of the direction asked
        // for (√2 * 2/N * ½, a bit over, 2/N rad).
        let n = 16;
        for layout in CrossLayout::ALL {
            let (w, h) = layout.image_size(n);
            for d in DIRS {
                let d = unit(d);
                let (x, y) = layout.pixel_of_dir(n, d).unwrap();
                let mut img = vec![[0.0f32; 3]; w * h];
                img[y * w + x] = [1.0; 3];
                let c = project_cross(2, &img, w, h, layout).unwrap();
                let got = band1_dir(&c);
                let centre = layout.dir_of_pixel(n, x, y).unwrap();
                assert!(angle(got, centre) < 1e-12, "{layout:?} {d:?}");
                assert!(angle(got, d) < 2.0 / n as f64, "{layout:?} {d:?}");
            }
        }
    }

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

    fn neumaier(v: impl Iterator<Item = f64>) -> f64 {
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for x in v {
            let t = s + x;
            c += if s.abs() >= x.abs() {
                (s - t) + x
            } else {
                (x - t) + s
            };
            s = t;
        }
        s + c
    }

    #[test]
    fn disk_solid_angles_sum_to_4pi() {
        // Mirror ball: exact areas; each is a difference of O(1) corner values, so rounding grows
        // like ε N² (measured 1.8e-12 at N = 256): tolerance 1e-11.
        // Angular: Gauss-Legendre on smooth pieces; measured |Σ - 4π| <= 1.1e-14 for N <= 17,
        // 3.6e-15 at N = 256; tolerance 1e-11.
        for n in [1usize, 2, 3, 17, 256] {
            let mb = neumaier(DiskLayout::MirrorBall.solid_angles(n).into_iter());
            assert!(
                (mb - 4.0 * PI).abs() < 1e-11,
                "mirror ball N={n}: {:e}",
                mb - 4.0 * PI
            );
            let an = neumaier(DiskLayout::Angular.solid_angles(n).into_iter());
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

    #[test]
    fn single_bright_texel_disks() {
        // As for crosses: band 1 points at the texel centre (1e-12), which is within a texel's
        // angular size of the direction asked for: |dθ/dρ| * (2/N) * √2/2, with dθ/dρ = π
        // (angular) and 2/√(1-ρ²) (mirror ball, ρ <= 0.93 for these directions, so < 5.5).
        let n = 128;
        for layout in DiskLayout::ALL {
            for d in DIRS {
                let d = unit(d);
                let (x, y) = layout.texel_of_dir(n, d).unwrap();
                let mut img = vec![[0.0f32; 3]; n * n];
                img[y * n + x] = [1.0; 3];
                let c = project_disk(2, &img, n, n, layout).unwrap();
                let got = band1_dir(&c);
                assert!(
                    angle(got, layout.dir_of_texel(n, x, y)) < 1e-12,
                    "{layout:?}"
                );
                assert!(angle(got, d) < 5.5 * 1.5 / n as f64, "{layout:?} {d:?}");
            }
        }
    }

    #[test]
    fn disk_constant_projects_to_c00() {
        // The constant 1 projects to c_00 = Ω_total y_00 = √(4π) to the solid-angle sum error.
        let n = 64;
        for layout in DiskLayout::ALL {
            let c = project_disk(1, &vec![[1.0f32; 3]; n * n], n, n, layout).unwrap();
            assert!((c[0][0] - (4.0 * PI).sqrt()).abs() < 1e-10, "{layout:?}");
        }
        assert!(project_disk(1, &[[1.0f32; 3]; 6], 3, 2, DiskLayout::Angular).is_err());
        let mut img = vec![[0.0f32; 3]; 16];
        img[5] = [f32::NAN, 0.0, 0.0];
        assert!(matches!(
            project_disk(1, &img, 4, 4, DiskLayout::MirrorBall),
            Err(ShError::NonFinite { .. })
        ));
    }
}
