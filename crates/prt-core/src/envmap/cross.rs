//! Cube maps stored as a cross in one image: [`CrossLayout`].
//!
//! One image of `N x N` cells, each face in a cell, the other cells unused (ignored):
//!
//! | layout | size | row 0 | row 1 | row 2 | row 3 |
//! |---|---|---|---|---|---|
//! | `Horizontal` | `4N x 3N` | `. +Y . .` | `-X +Z +X -Z` | `. -Y . .` | |
//! | `Vertical` | `3N x 4N` | `. +Y .` | `-X +Z +X` | `. -Y .` | `. -Z .` rotated 180° |
//!
//! Each face is stored in its OpenGL orientation (the face table of [`super::cube`]), which is
//! what makes neighbouring cells continuous across their shared edges (tested); in the vertical
//! cross -Z sits under -Y and is therefore upside down (rotated 180°: cell texel `(x, y)` is
//! face texel `(N-1-x, N-1-y)`), as in HDRShop / cmft / Debevec's `*_cross.hdr`. Centre cell: +Z.
//!
//! Projection: [`crate::envmap::project_cross`] takes the faces out and projects them as a cube map.

use super::cube::{CubeConvention, CubeFace, CubeTexel};
use crate::sh::ShError;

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

#[cfg(test)]
mod tests {
    use super::super::test_util::angle;
    use super::*;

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
}
