//! Environment-map layouts: direction <-> texel mappings for lat-long and cube maps.
//!
//! Directions are in the **asset frame** (the SH frame of [`crate::sh`]: x, y, z as stored in the
//! asset, z the SH polar axis). A layout never swizzles axes on its own account: a y-up lat-long
//! puts its image "up" on asset +y, a cube map's +Y face is asset +y. Aligning an environment with
//! a stage whose up axis differs is a rotation applied by the caller.
//!
//! Image coordinates: texel `(x, y)` is column `x` (left to right) and row `y` (**row 0 on top**).
//! `s = (x + ½)/W` and `t = (y + ½)/H` are the texel centre's normalised coordinates, `t` growing
//! downwards. Directions returned are unit length.
//!
//! # Lat-long conventions ([`LatLongConvention`])
//!
//! | variant | `s` (column) | `t` (row, from top) | landmarks |
//! |---|---|---|---|
//! | `OpenExrYUp` (OpenEXR `envmap=latlong`, OIIO) | `atan2(-x, z)/2π + ½` | `acos(y)/π` | +z centre column, +x at `s = ¼`, +y top row |
//! | `RenderManZUp` (RenderMan, OIIO z-up) | `atan2(y, x)/2π + ½` | `acos(z)/π` | +x centre column, +y at `s = ¾`, +z top row |
//! | `BlenderZUp` (Blender/Cycles world, its studio lights) | `½ - atan2(y, x)/2π` | `acos(z)/π` | +x centre column, +y at `s = ¼`, +z top row |
//!
//! (`acos(y)/π = ½ - asin(y)/π`; Cycles counts `v = 1 - t` from the bottom row.) Each convention
//! is a spherical-coordinate map in its own **map frame** `d' = M d` ([`LatLongConvention::map_frame`]):
//! `s = φ'/2π + ½`, `t = θ'/π`, with `θ'` the polar angle from `+z'` and `φ'` from `+x'` towards
//! `+y'`. Rows are circles of constant `z'`, which is what makes the projection separable.
//! `OpenExrYUp` and `BlenderZUp` are mirror images (`det M = -1`): seen from inside the sphere the
//! image is not reversed.
//!
//! # Cube maps ([`CubeConvention`])
//!
//! Faces in the order +X, -X, +Y, -Y, +Z, -Z (OIIO's px nx py ny pz nz). For texel `(x, y)` of a
//! face of size `N`, `cx = 2(x+½)/N - 1`, `cy = 1 - 2(y+½)/N`, the (unnormalised) direction is
//!
//! | face | direction | OIIO `(+s, +t)` |
//! |---|---|---|
//! | +X | `( 1, cy, -cx)` | `(-z, -y)` |
//! | -X | `(-1, cy,  cx)` | `(+z, -y)` |
//! | +Y | `(cx,  1, -cy)` | `(+x, +z)` |
//! | -Y | `(cx, -1,  cy)` | `(+x, -z)` |
//! | +Z | `(cx, cy,  1)` | `(+x, -y)` |
//! | -Z | `(-cx, cy, -1)` | `(-x, -y)` |
//!
//! This is the OpenGL cube-map table (GL 4.6 spec table 8.19: `sc`, `tc` per major axis, `t = 0` on
//! the first stored row), used unchanged by KTX and Filament, and OIIO's per-face `(+s, +t)` table
//! describes the same orientation. The conventions differ in how the faces are stored:
//! [`CubeConvention::OpenGl`] six separate `N x N` faces concatenated in face order;
//! [`CubeConvention::Oiio3x2`] one `3N x 2N` image (px nx py over ny pz nz);
//! [`CubeConvention::Oiio6x1`] one `6N x N` image (px nx py ny pz nz left to right).
//!
//! Not covered: OIIO's `oiio:sampleborder=1` lat-long variant (`s = x/(W-1)`) and OpenEXR's
//! vertical-strip `envmap=cube` layout.

use super::ShError;
use std::f64::consts::PI;

/// A lat-long (equirectangular) environment-map convention. See the module docs for formulas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LatLongConvention {
    /// OpenEXR / OpenImageIO: +y up (top row), +z at the centre column, +x at `s = ¼`.
    OpenExrYUp,
    /// RenderMan / OIIO z-up: +z up, +x at the centre column, +y at `s = ¾`.
    RenderManZUp,
    /// Blender / Cycles: +z up, +x at the centre column, +y at `s = ¼`.
    BlenderZUp,
}

impl LatLongConvention {
    /// Every convention, for tests and command-line parsing.
    pub const ALL: [LatLongConvention; 3] = [
        LatLongConvention::OpenExrYUp,
        LatLongConvention::RenderManZUp,
        LatLongConvention::BlenderZUp,
    ];

    /// The orthogonal matrix `M` (rows) taking asset directions to the map frame, `d' = M d`.
    /// Map frame: rows are constant `z'`, columns constant `φ' = atan2(y', x')`.
    pub const fn map_frame(self) -> [[f64; 3]; 3] {
        match self {
            // x' = z, y' = -x, z' = y: phi' = atan2(-x, z), theta' from +y.
            LatLongConvention::OpenExrYUp => [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            LatLongConvention::RenderManZUp => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            // y' = -y: phi' = -atan2(y, x).
            LatLongConvention::BlenderZUp => [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// Unit direction at normalised image position `(s, t)`, `s` left to right, `t` top to bottom.
    pub fn dir_of_st(self, s: f64, t: f64) -> [f64; 3] {
        let (sp, cp) = (2.0 * PI * s - PI).sin_cos();
        let (st, ct) = (PI * t).sin_cos();
        let m = self.map_frame();
        mul_transpose(&m, [st * cp, st * sp, ct])
    }

    /// Normalised position `(s, t)` of direction `dir` (any non-zero finite length): `s` in `[0, 1]`,
    /// `t` in `[0, 1]`.
    pub fn st_of_dir(self, dir: [f64; 3]) -> Result<(f64, f64), ShError> {
        check_dir(dir)?;
        let d = mul(&self.map_frame(), dir);
        let phi = d[1].atan2(d[0]);
        let theta = d[0].hypot(d[1]).atan2(d[2]);
        Ok((phi / (2.0 * PI) + 0.5, theta / PI))
    }

    /// Unit direction through the centre of texel `(x, y)` of a `width x height` image.
    pub fn dir_of_texel(self, width: usize, height: usize, x: usize, y: usize) -> [f64; 3] {
        let (s, t) = (
            (x as f64 + 0.5) / width as f64,
            (y as f64 + 0.5) / height as f64,
        );
        self.dir_of_st(s, t)
    }

    /// Texel `(x, y)` containing direction `dir`. The seam `s = 1` wraps to column 0; the poles
    /// fall in the first or last row.
    pub fn texel_of_dir(
        self,
        width: usize,
        height: usize,
        dir: [f64; 3],
    ) -> Result<(usize, usize), ShError> {
        check_size(width, height)?;
        let (s, t) = self.st_of_dir(dir)?;
        let x = ((s * width as f64).floor() as usize) % width;
        let y = ((t * height as f64).floor() as usize).min(height - 1);
        Ok((x, y))
    }

    /// Exact solid angle of any texel in row `y`: `(2π/W)(cos θ_top - cos θ_bottom)`, written as
    /// `(2π/W) 2 sin(θ_centre) sin(π/2H)` so that rows near the poles keep full relative precision.
    pub fn texel_solid_angle(width: usize, height: usize, y: usize) -> f64 {
        let (w, h) = (width as f64, height as f64);
        let centre = PI * (y as f64 + 0.5) / h;
        2.0 * PI / w * 2.0 * centre.sin() * (0.5 * PI / h).sin()
    }
}

/// A cube-map face, in storage order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CubeFace {
    /// +X (OIIO `px`).
    PosX,
    /// -X (`nx`).
    NegX,
    /// +Y (`py`).
    PosY,
    /// -Y (`ny`).
    NegY,
    /// +Z (`pz`).
    PosZ,
    /// -Z (`nz`).
    NegZ,
}

impl CubeFace {
    /// The faces in storage order +X, -X, +Y, -Y, +Z, -Z.
    pub const ALL: [CubeFace; 6] = [
        CubeFace::PosX,
        CubeFace::NegX,
        CubeFace::PosY,
        CubeFace::NegY,
        CubeFace::PosZ,
        CubeFace::NegZ,
    ];

    /// Position in storage order (0..6).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// OIIO's short name (`px`, `nx`, ...).
    pub const fn name(self) -> &'static str {
        ["px", "nx", "py", "ny", "pz", "nz"][self as usize]
    }

    /// Unnormalised direction at face coordinates `(cx, cy)` in `[-1, 1]²`, `cx` to the right,
    /// `cy` up (see the module table).
    pub fn dir_of_face_coords(self, cx: f64, cy: f64) -> [f64; 3] {
        match self {
            CubeFace::PosX => [1.0, cy, -cx],
            CubeFace::NegX => [-1.0, cy, cx],
            CubeFace::PosY => [cx, 1.0, -cy],
            CubeFace::NegY => [cx, -1.0, cy],
            CubeFace::PosZ => [cx, cy, 1.0],
            CubeFace::NegZ => [-cx, cy, -1.0],
        }
    }
}

/// One texel of a cube map: face, column `x`, row `y` (row 0 on top), each in `0..N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CubeTexel {
    /// The face.
    pub face: CubeFace,
    /// Column, left to right.
    pub x: usize,
    /// Row, top to bottom.
    pub y: usize,
}

/// How a cube map's six faces are stored (the per-face orientation is shared: module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CubeConvention {
    /// OpenGL / KTX / Filament: six `N x N` faces, concatenated face-major in the order +X, -X,
    /// +Y, -Y, +Z, -Z, each row-major with row 0 on top. Buffer length `6N²`.
    OpenGl,
    /// OIIO 3x2: one `3N x 2N` image, top row px nx py, bottom row ny pz nz.
    Oiio3x2,
    /// OIIO 6x1: one `6N x N` image, px nx py ny pz nz left to right.
    Oiio6x1,
}

impl CubeConvention {
    /// Every convention.
    pub const ALL: [CubeConvention; 3] = [
        CubeConvention::OpenGl,
        CubeConvention::Oiio3x2,
        CubeConvention::Oiio6x1,
    ];

    /// `(width, height)` of the stored image for face size `n` (`OpenGl`: one face, `n x n`).
    pub const fn image_size(self, n: usize) -> (usize, usize) {
        match self {
            CubeConvention::OpenGl => (n, n),
            CubeConvention::Oiio3x2 => (3 * n, 2 * n),
            CubeConvention::Oiio6x1 => (6 * n, n),
        }
    }

    /// Index of `texel` in the stored buffer (length `6n²`) for face size `n`.
    pub const fn index_of_texel(self, n: usize, texel: CubeTexel) -> usize {
        let f = texel.face as usize;
        match self {
            CubeConvention::OpenGl => (f * n + texel.y) * n + texel.x,
            CubeConvention::Oiio3x2 => ((f / 3) * n + texel.y) * 3 * n + (f % 3) * n + texel.x,
            CubeConvention::Oiio6x1 => texel.y * 6 * n + f * n + texel.x,
        }
    }

    /// The texel stored at buffer `index` (`< 6n²`), inverse of [`CubeConvention::index_of_texel`].
    pub const fn texel_of_index(self, n: usize, index: usize) -> CubeTexel {
        let (f, x, y) = match self {
            CubeConvention::OpenGl => (index / (n * n), index % n, (index / n) % n),
            CubeConvention::Oiio3x2 => {
                let (ix, iy) = (index % (3 * n), index / (3 * n));
                ((iy / n) * 3 + ix / n, ix % n, iy % n)
            }
            CubeConvention::Oiio6x1 => {
                let (ix, iy) = (index % (6 * n), index / (6 * n));
                (ix / n, ix % n, iy)
            }
        };
        CubeTexel {
            face: CubeFace::ALL[f],
            x,
            y,
        }
    }

    /// Unit direction through the centre of `texel` (face size `n`).
    pub fn dir_of_texel(self, n: usize, texel: CubeTexel) -> [f64; 3] {
        let nf = n as f64;
        let cx = 2.0 * (texel.x as f64 + 0.5) / nf - 1.0;
        let cy = 1.0 - 2.0 * (texel.y as f64 + 0.5) / nf;
        let [x, y, z] = texel.face.dir_of_face_coords(cx, cy);
        let inv = (x * x + y * y + z * z).sqrt().recip();
        [x * inv, y * inv, z * inv]
    }

    /// The texel containing `dir` (any non-zero finite length). The face is the major axis; on
    /// ties (cube edges and corners) x wins over y over z.
    pub fn texel_of_dir(self, n: usize, dir: [f64; 3]) -> Result<CubeTexel, ShError> {
        check_dir(dir)?;
        if n == 0 {
            return Err(ShError::Invalid(
                "cube map face size must be at least 1".into(),
            ));
        }
        let [x, y, z] = dir;
        let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
        // Invert the face table: (cx, cy) from the two minor components over the major one.
        let (face, cx, cy) = if ax >= ay && ax >= az {
            if x > 0.0 {
                (CubeFace::PosX, -z / ax, y / ax)
            } else {
                (CubeFace::NegX, z / ax, y / ax)
            }
        } else if ay >= az {
            if y > 0.0 {
                (CubeFace::PosY, x / ay, -z / ay)
            } else {
                (CubeFace::NegY, x / ay, z / ay)
            }
        } else if z > 0.0 {
            (CubeFace::PosZ, x / az, y / az)
        } else {
            (CubeFace::NegZ, -x / az, y / az)
        };
        let nf = n as f64;
        let tx = (((cx + 1.0) * 0.5 * nf).floor().max(0.0) as usize).min(n - 1);
        let ty = (((1.0 - cy) * 0.5 * nf).floor().max(0.0) as usize).min(n - 1);
        Ok(CubeTexel { face, x: tx, y: ty })
    }

    /// Exact solid angle of texel `(x, y)` of any face of size `n`: with
    /// `A(u, v) = atan2(u v, √(u²+v²+1))` (the solid angle of the face rectangle `[0,u]x[0,v]`),
    /// `Ω = A(u1,v1) - A(u0,v1) - A(u1,v0) + A(u0,v0)` over the texel's corners. The texels of
    /// a face sum to `2π/3` (telescoping), the cube to `4π`. Relative rounding grows like `ε N²`
    /// (the difference of O(1) values): ~3e-11 at `N = 512`.
    pub fn texel_solid_angle(n: usize, x: usize, y: usize) -> f64 {
        let nf = n as f64;
        let c = |k: usize| 2.0 * k as f64 / nf - 1.0;
        let (u0, u1, v0, v1) = (c(x), c(x + 1), c(y), c(y + 1));
        area(u1, v1) - area(u0, v1) - area(u1, v0) + area(u0, v0)
    }
}

/// Solid angle subtended by the rectangle `[0, u] x [0, v]` on the face plane at distance 1.
#[inline]
pub(crate) fn area(u: f64, v: f64) -> f64 {
    (u * v).atan2((u * u + v * v + 1.0).sqrt())
}

#[inline]
fn mul(m: &[[f64; 3]; 3], d: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * d[0] + m[r][1] * d[1] + m[r][2] * d[2])
}

#[inline]
fn mul_transpose(m: &[[f64; 3]; 3], d: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|c| m[0][c] * d[0] + m[1][c] * d[1] + m[2][c] * d[2])
}

fn check_dir(d: [f64; 3]) -> Result<(), ShError> {
    if d.iter().all(|c| c.is_finite()) && d.iter().any(|&c| c != 0.0) {
        Ok(())
    } else {
        Err(ShError::BadDirection(d))
    }
}

pub(crate) fn check_size(width: usize, height: usize) -> Result<(), ShError> {
    if width == 0 || height == 0 {
        return Err(ShError::Invalid(format!(
            "image size {width}x{height}: both must be >= 1"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn latlong_formulas_match_reference_table() {
        // The published per-convention formulas (REFERENCE.md section 6), written out
        // independently of the map-frame implementation.
        let dirs: [[f64; 3]; 4] = [
            [0.3, -0.5, 0.8],
            [-0.9, 0.1, -0.2],
            [0.05, 0.99, 0.1],
            [-0.2, -0.3, -0.93],
        ];
        for d in dirs {
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let [x, y, z] = d.map(|c| c / n);
            let expect = [
                ((-x).atan2(z) / (2.0 * PI) + 0.5, 0.5 - y.asin() / PI),
                (y.atan2(x) / (2.0 * PI) + 0.5, 0.5 - z.asin() / PI),
                (0.5 - y.atan2(x) / (2.0 * PI), z.acos() / PI),
            ];
            for (conv, (es, et)) in LatLongConvention::ALL.iter().zip(expect) {
                let (s, t) = conv.st_of_dir(d).unwrap();
                assert!(
                    (s - es).abs() < 1e-15 && (t - et).abs() < 1e-15,
                    "{conv:?} {d:?}"
                );
                // And back: the direction at (s, t) is d.
                assert!(
                    close(conv.dir_of_st(s, t), [x, y, z], 1e-15),
                    "{conv:?} {d:?}"
                );
            }
        }
    }

    #[test]
    fn latlong_landmarks() {
        let (w, h) = (64, 32);
        use LatLongConvention::*;
        let cases: [(LatLongConvention, [f64; 3], (usize, usize)); 9] = [
            (OpenExrYUp, [0.0, 0.0, 1.0], (32, 16)),
            (OpenExrYUp, [1.0, 0.0, 0.0], (16, 16)),
            (OpenExrYUp, [0.0, 1.0, 0.0], (32, 0)),
            (RenderManZUp, [1.0, 0.0, 0.0], (32, 16)),
            (RenderManZUp, [0.0, 1.0, 0.0], (48, 16)),
            (RenderManZUp, [0.0, 0.0, -1.0], (32, 31)),
            (BlenderZUp, [1.0, 0.0, 0.0], (32, 16)),
            (BlenderZUp, [0.0, 1.0, 0.0], (16, 16)),
            (BlenderZUp, [0.0, 0.0, 1.0], (32, 0)),
        ];
        for (conv, d, t) in cases {
            assert_eq!(conv.texel_of_dir(w, h, d).unwrap(), t, "{conv:?} {d:?}");
        }
    }

    #[test]
    fn latlong_texel_round_trip() {
        for conv in LatLongConvention::ALL {
            for (w, h) in [(1, 1), (2, 1), (7, 3), (64, 32), (1024, 512)] {
                let step = if w > 100 { 37 } else { 1 };
                for y in (0..h).step_by(step) {
                    for x in (0..w).step_by(step) {
                        let d = conv.dir_of_texel(w, h, x, y);
                        assert!((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0).abs() < 1e-15);
                        assert_eq!(
                            conv.texel_of_dir(w, h, d).unwrap(),
                            (x, y),
                            "{conv:?} {w}x{h}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn latlong_solid_angles_sum_to_4pi() {
        // Closed form per row; Σ over rows telescopes to 4π. 1e-13: rounding of H terms.
        for (w, h) in [(1, 1), (8, 4), (1024, 512), (3, 2001)] {
            let s: f64 = (0..h)
                .map(|y| LatLongConvention::texel_solid_angle(w, h, y) * w as f64)
                .sum();
            assert!((s - 4.0 * PI).abs() < 1e-13, "{w}x{h}: {:e}", s - 4.0 * PI);
        }
        // Against the literal dφ (cos θ_top - cos θ_bottom) away from the poles.
        let (w, h) = (16, 8);
        for y in 0..h {
            let (t0, t1) = (PI * y as f64 / h as f64, PI * (y + 1) as f64 / h as f64);
            let lit = 2.0 * PI / w as f64 * (t0.cos() - t1.cos());
            assert!((LatLongConvention::texel_solid_angle(w, h, y) - lit).abs() < 1e-15);
        }
    }

    /// OpenGL spec table (major axis `ma`, `sc`, `tc`), written independently of the face table.
    fn gl_spec(d: [f64; 3]) -> (usize, f64, f64) {
        let [x, y, z] = d;
        let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
        let (f, sc, tc, ma) = if ax >= ay && ax >= az {
            if x > 0.0 {
                (0, -z, -y, ax)
            } else {
                (1, z, -y, ax)
            }
        } else if ay >= az {
            if y > 0.0 {
                (2, x, z, ay)
            } else {
                (3, x, -z, ay)
            }
        } else if z > 0.0 {
            (4, x, -y, az)
        } else {
            (5, -x, -y, az)
        };
        (f, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
    }

    #[test]
    fn cube_faces_match_gl_spec_and_oiio_table() {
        let n = 16;
        // OIIO (+s, +t) axes per face, plus the face normal.
        let oiio: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
            ([1., 0., 0.], [0., 0., -1.], [0., -1., 0.]),
            ([-1., 0., 0.], [0., 0., 1.], [0., -1., 0.]),
            ([0., 1., 0.], [1., 0., 0.], [0., 0., 1.]),
            ([0., -1., 0.], [1., 0., 0.], [0., 0., -1.]),
            ([0., 0., 1.], [1., 0., 0.], [0., -1., 0.]),
            ([0., 0., -1.], [-1., 0., 0.], [0., -1., 0.]),
        ];
        for conv in CubeConvention::ALL {
            for idx in 0..6 * n * n {
                let t = conv.texel_of_index(n, idx);
                assert_eq!(conv.index_of_texel(n, t), idx);
                let d = conv.dir_of_texel(n, t);
                // GL spec: the centre's (s, t) is ((x+½)/N, (y+½)/N) on face `f`.
                let (f, s, tt) = gl_spec(d);
                assert_eq!(f, t.face.index());
                assert!((s - (t.x as f64 + 0.5) / n as f64).abs() < 1e-15);
                assert!((tt - (t.y as f64 + 0.5) / n as f64).abs() < 1e-15);
                // OIIO: normal + cs * (+s) + ct * (+t), ct growing downwards.
                let (nrm, sa, ta) = oiio[f];
                let cs = 2.0 * (t.x as f64 + 0.5) / n as f64 - 1.0;
                let ct = 2.0 * (t.y as f64 + 0.5) / n as f64 - 1.0;
                let e = [0, 1, 2].map(|k| nrm[k] + cs * sa[k] + ct * ta[k]);
                let en = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
                assert!(close(d, e.map(|c| c / en), 1e-15));
                assert_eq!(conv.texel_of_dir(n, d).unwrap(), t);
            }
        }
        // Storage layouts: the first texel of face nz.
        let t = CubeTexel {
            face: CubeFace::NegZ,
            x: 0,
            y: 0,
        };
        assert_eq!(CubeConvention::OpenGl.index_of_texel(n, t), 5 * n * n);
        assert_eq!(
            CubeConvention::Oiio3x2.index_of_texel(n, t),
            n * 3 * n + 2 * n
        );
        assert_eq!(CubeConvention::Oiio6x1.index_of_texel(n, t), 5 * n);
    }

    #[test]
    fn cube_solid_angles_sum_to_4pi() {
        // Σ over all 6N² texels, compensated (Neumaier) so the test measures the formula, not the
        // summation. Tolerance 1e-12 (measured 1.1e-14 at N = 512; a naive sum gives 5.4e-13).
        for n in [1usize, 2, 3, 16, 512] {
            let (mut s, mut c) = (0.0f64, 0.0f64);
            for y in 0..n {
                for x in 0..n {
                    let v = 6.0 * CubeConvention::texel_solid_angle(n, x, y);
                    let t = s + v;
                    c += if s.abs() >= v.abs() {
                        (s - t) + v
                    } else {
                        (v - t) + s
                    };
                    s = t;
                }
            }
            let err = (s + c - 4.0 * PI).abs();
            assert!(err < 1e-12, "N={n}: {err:e}");
        }
        // Small texels against the centre density 4/(1+u²+v²)^1.5 (texel area (2/N)²/4 in the
        // density's units): agreement to O(1/N²).
        let n = 1024;
        let (u, v) = (2.0 * (700.5) / n as f64 - 1.0, 2.0 * 100.5 / n as f64 - 1.0);
        let dens = (2.0 / n as f64).powi(2) / (1.0 + u * u + v * v).powf(1.5);
        let om = CubeConvention::texel_solid_angle(n, 700, 100);
        assert!(((om - dens) / om).abs() < 1e-5);
    }

    #[test]
    fn bad_inputs_are_errors() {
        for conv in LatLongConvention::ALL {
            assert!(conv.texel_of_dir(0, 4, [0.0, 0.0, 1.0]).is_err());
            assert!(conv.texel_of_dir(4, 4, [0.0, 0.0, 0.0]).is_err());
            assert!(conv.st_of_dir([f64::NAN, 0.0, 1.0]).is_err());
        }
        assert!(CubeConvention::OpenGl
            .texel_of_dir(0, [1.0, 0.0, 0.0])
            .is_err());
        assert!(CubeConvention::OpenGl
            .texel_of_dir(4, [0.0, f64::INFINITY, 0.0])
            .is_err());
    }
}
