//! Cube maps: faces ([`CubeFace`]), texels ([`CubeTexel`]) and storage ([`CubeConvention`]).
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
//! Texel solid angle: with `A(u, v) = atan2(u v, √(u²+v²+1))` the solid angle of the face
//! rectangle `[0,u]x[0,v]` at distance 1, a texel's is the corner difference of `A`
//! ([`CubeConvention::texel_solid_angle`]).
//!
//! Not covered: OpenEXR's vertical-strip `envmap=cube` layout.

use super::check_dir;
use crate::sh::ShError;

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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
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
            let s = prt_test_support::compensated_sum(
                (0..n * n).map(|i| 6.0 * CubeConvention::texel_solid_angle(n, i % n, i / n)),
            );
            let err = (s - 4.0 * PI).abs();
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
        assert!(CubeConvention::OpenGl
            .texel_of_dir(0, [1.0, 0.0, 0.0])
            .is_err());
        assert!(CubeConvention::OpenGl
            .texel_of_dir(4, [0.0, f64::INFINITY, 0.0])
            .is_err());
    }
}
