//! Lat-long (equirectangular) maps: [`LatLongConvention`].
//!
//! | variant | `s` (column) | `t` (row, from top) | landmarks |
//! |---|---|---|---|
//! | `OpenExrYUp` (OpenEXR `envmap=latlong`, OIIO) | `atan2(-x, z)/2π + ½` | `acos(y)/π` | +z centre column, +x at `s = ¼`, +y top row |
//! | `RenderManZUp` (RenderMan, OIIO z-up) | `atan2(y, x)/2π + ½` | `acos(z)/π` | +x centre column, +y at `s = ¾`, +z top row |
//! | `BlenderZUp` (Blender/Cycles world, its studio lights) | `½ - atan2(y, x)/2π` | `acos(z)/π` | +x centre column, +y at `s = ¼`, +z top row |
//!
//! (`acos(y)/π = ½ - asin(y)/π`; Cycles counts `v = 1 - t` from the bottom row.) These are the
//! published per-convention formulas (OpenEXR's `envmap=latlong` attribute, OIIO's
//! `texture3d`/`environment` lookup, Cycles' `direction_to_equirectangular`). Each convention
//! is a spherical-coordinate map in its own **map frame** `d' = M d` ([`LatLongConvention::map_frame`]):
//! `s = φ'/2π + ½`, `t = θ'/π`, with `θ'` the polar angle from `+z'` and `φ'` from `+x'` towards
//! `+y'`. Rows are circles of constant `z'`, which is what makes the projection separable
//! ([`crate::envmap::project_latlong`]). `OpenExrYUp` and `BlenderZUp` are mirror images
//! (`det M = -1`): seen from inside the sphere the image is not reversed.
//!
//! [`LatLongConvention::st_of_dir`] is the one implementation of direction -> `(s, t)` in the
//! workspace (the CLI's background lookup and probe tools call it).
//!
//! Texel solid angle: `(2π/W)(cos θ_top - cos θ_bottom)` per texel of a row, summing to `4π`.
//!
//! Not covered: OIIO's `oiio:sampleborder=1` variant (`s = x/(W-1)`).

use super::{check_dir, check_size};
use crate::sh::ShError;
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

#[inline]
fn mul(m: &[[f64; 3]; 3], d: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * d[0] + m[r][1] * d[1] + m[r][2] * d[2])
}

#[inline]
fn mul_transpose(m: &[[f64; 3]; 3], d: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|c| m[0][c] * d[0] + m[1][c] * d[1] + m[2][c] * d[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn latlong_formulas_match_reference_table() {
        // The published per-convention formulas (module docs), written out independently of
        // the map-frame implementation.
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

    #[test]
    fn bad_inputs_are_errors() {
        for conv in LatLongConvention::ALL {
            assert!(conv.texel_of_dir(0, 4, [0.0, 0.0, 1.0]).is_err());
            assert!(conv.texel_of_dir(4, 4, [0.0, 0.0, 0.0]).is_err());
            assert!(conv.st_of_dir([f64::NAN, 0.0, 1.0]).is_err());
        }
    }
}
