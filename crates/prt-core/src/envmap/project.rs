//! Projection of environment maps onto SH (`c_lm = ∫ f y_lm dω`), and the separable
//! reconstruction of lat-long images.
//!
//! # Quadrature scheme
//!
//! Every texel is **point-sampled at its centre direction and weighted by its exact solid
//! angle** (module docs of [`crate::envmap`]): lat-long `Ω = Δφ (cos θ_top - cos θ_bottom)`, cube
//! `Ω` by the `atan2` corner formula ([`CubeConvention::texel_solid_angle`]), disks by their
//! Jacobian. So the constant image 1 projects to `c_00 = √(4π)` to rounding, whatever the
//! resolution. For a smooth image the error is that of the midpoint rule, `O(h²)` in the texel
//! size `h = π/H`: for the clamped cosine, max coefficient error 1.1e-4 at 256x128 and 2.6e-5 at
//! 512x256, about `0.18 h²` (tests). (The alternative, integrating the basis exactly over each
//! texel, would treat the image as piecewise constant; it changes results only at `O(h²)` too
//! and costs more per row.)
//!
//! # Lat-long: separable, then to the asset frame
//!
//! A lat-long row is a circle of constant `z'` in the convention's map frame
//! ([`LatLongConvention::map_frame`]) with equispaced columns, so the image is projected by the
//! separable iso-latitude scheme (`sh/separable.rs`), `O(W H n + H n²)`. The coefficients
//! come out in the map frame and are taken to the asset frame exactly: `RenderManZUp` is the
//! identity, `BlenderZUp` a reflection `y -> -y` (sign of `m < 0`), and `OpenExrYUp` (pole on
//! asset +y) is re-projected on a Gauss-Legendre product grid, exact for band-limited functions,
//! cost `O(n⁴)`.
//!
//! # Cube maps, crosses, disks
//!
//! Brute force over texels ([`crate::sh::project`]'s chunked accumulation, f64, blocks of 256
//! points, chunk sums added in a fixed order: bit-identical for any rayon pool). Crosses are
//! rearranged into cube faces first; disk texels outside the disk are skipped.
//!
//! # Errors
//!
//! `bands == 0`, zero sizes, buffer lengths that do not match, and non-finite inputs
//! ([`ShError::NonFinite`] names the first offending pixel in storage-independent scan order:
//! rows top to bottom, cube faces +X..-Z) are errors; nothing here panics on bad input.

use super::cube::area;
use super::{
    check_size, CrossLayout, CubeConvention, CubeFace, CubeTexel, DiskLayout, LatLongConvention,
};
use crate::sh::project::{check_bands, check_len, project_chunked, project_samples_rgb};
use crate::sh::separable::{
    compose_with_orthogonal, flip_y, project_rows, reconstruct_rows, transpose, Rows,
};
use crate::sh::{bands_of_len, ShError};
use std::f64::consts::PI;

/// The rows of a `width x height` lat-long image in its map frame: row `j` at polar angle
/// `π(j+½)/H`, each texel weighted by its exact solid angle.
fn latlong_rows(width: usize, height: usize) -> Rows {
    let (z, rho): (Vec<f64>, Vec<f64>) = (0..height)
        .map(|j| {
            let (s, c) = (PI * (j as f64 + 0.5) / height as f64).sin_cos();
            (c, s)
        })
        .unzip();
    let weight = (0..height)
        .map(|j| LatLongConvention::texel_solid_angle(width, height, j))
        .collect();
    Rows {
        width,
        z,
        rho,
        weight,
    }
}

/// Map-frame coefficients of a lat-long projection to the asset frame.
fn map_to_asset(
    conv: LatLongConvention,
    c: Vec<[f64; 3]>,
    bands: usize,
) -> Result<Vec<[f64; 3]>, ShError> {
    // f_asset(d) = f_map(M d).
    change_frame(conv, c, bands, conv.map_frame())
}

/// Asset-frame coefficients to the map frame of `conv` (inverse of [`map_to_asset`]).
fn asset_to_map(
    conv: LatLongConvention,
    c: Vec<[f64; 3]>,
    bands: usize,
) -> Result<Vec<[f64; 3]>, ShError> {
    // f_map(d') = f_asset(Mᵀ d').
    change_frame(conv, c, bands, transpose(&conv.map_frame()))
}

/// Coefficients of `d ↦ f(m d)` for `m` = `conv`'s map frame or its transpose: the identity
/// for `RenderManZUp`, the exact sign flip of `m < 0` for `BlenderZUp` (`y -> -y`, its own
/// inverse), the exact re-projection for `OpenExrYUp`.
fn change_frame(
    conv: LatLongConvention,
    c: Vec<[f64; 3]>,
    bands: usize,
    m: [[f64; 3]; 3],
) -> Result<Vec<[f64; 3]>, ShError> {
    match conv {
        LatLongConvention::RenderManZUp => Ok(c),
        LatLongConvention::BlenderZUp => Ok(flip_y(c, bands)),
        LatLongConvention::OpenExrYUp => compose_with_orthogonal(&c, bands, &m),
    }
}

/// Projects a `width x height` lat-long RGB image (row-major, row 0 on top) in convention `conv`
/// onto `bands` bands: `bands²` RGB coefficients in the asset frame, index `l(l+1)+m`.
///
/// Separable (module docs): `O(W H n + H n²)`, plus `O(n⁴)` for [`LatLongConvention::OpenExrYUp`].
/// Each pixel is sampled at its centre with its exact solid angle.
pub fn project_latlong(
    bands: usize,
    image: &[[f32; 3]],
    width: usize,
    height: usize,
    conv: LatLongConvention,
) -> Result<Vec<[f64; 3]>, ShError> {
    check_bands(bands)?;
    check_size(width, height)?;
    check_len("lat-long image", width * height, image.len())?;
    let rows = latlong_rows(width, height);
    let c =
        project_rows(bands, &rows, |j, i| image[j * width + i].map(f64::from)).map_err(|e| {
            ShError::NonFinite {
                at: format!(
                    "lat-long pixel (x={}, y={}) channel {}",
                    e.col, e.row, e.channel
                ),
                value: e.value,
            }
        })?;
    map_to_asset(conv, c, bands)
}

/// Evaluates the RGB expansion `coeffs` (`bands²` entries, asset frame) at the centre of every
/// pixel of a `width x height` lat-long image in convention `conv`, row-major, row 0 on top.
///
/// Separable: per row the Legendre sums `Σ_l c_lm P̄_lm`, then the inverse Fourier sum over the
/// columns, `O(H n² + W H n)` (plus `O(n⁴)` for `OpenExrYUp`). Arithmetic in f64, rounded to f32
/// once. Non-finite coefficients are an error.
pub fn reconstruct_latlong(
    coeffs: &[[f64; 3]],
    width: usize,
    height: usize,
    conv: LatLongConvention,
) -> Result<Vec<[f32; 3]>, ShError> {
    let bands = bands_of_len(coeffs.len()).ok_or(ShError::BadLength {
        what: "RGB coefficients (bands² entries)",
        expected: {
            let b = ((coeffs.len() as f64).sqrt().ceil() as usize).max(1);
            b * b
        },
        got: coeffs.len(),
    })?;
    check_size(width, height)?;
    if let Some(k) = coeffs.iter().position(|c| !c.iter().all(|x| x.is_finite())) {
        let ch = coeffs[k].iter().position(|x| !x.is_finite()).unwrap_or(0);
        return Err(ShError::NonFinite {
            at: format!("coefficient {k} channel {ch}"),
            value: coeffs[k][ch],
        });
    }
    let c = asset_to_map(conv, coeffs.to_vec(), bands)?;
    let rows = latlong_rows(width, height);
    Ok(reconstruct_rows(&c, bands, &rows)
        .into_iter()
        .map(|v| v.map(|x| x as f32))
        .collect())
}

/// Projects a cube map with faces of `n x n` texels stored in convention `conv`
/// ([`CubeConvention::index_of_texel`]; buffer length `6n²`) onto `bands` bands, asset frame.
///
/// Each texel is sampled at its centre direction with its exact solid angle. Texels are visited
/// in face, row, column order whatever the storage, so the result does not depend on `conv` for
/// the same cube content. Cost `O(6 n² bands²)`.
pub fn project_cube(
    bands: usize,
    data: &[[f32; 3]],
    n: usize,
    conv: CubeConvention,
) -> Result<Vec<[f64; 3]>, ShError> {
    check_bands(bands)?;
    if n == 0 {
        return Err(ShError::Invalid(
            "cube map face size must be at least 1".into(),
        ));
    }
    check_len("cube map (6 n² texels)", 6 * n * n, data.len())?;
    // Per texel of one face (the same on every face): the unit vector's components
    // (cx, cy, 1)/|.| and the exact solid angle from the (n+1)² corner values.
    let nf = n as f64;
    let coord = |k: usize| 2.0 * k as f64 / nf - 1.0;
    let corner: Vec<f64> = (0..=n)
        .flat_map(|a| (0..=n).map(move |b| area(coord(b), coord(a))))
        .collect();
    let at = |a: usize, b: usize| corner[a * (n + 1) + b];
    let face_table: Vec<[f64; 4]> = (0..n * n)
        .map(|k| {
            let (x, y) = (k % n, k / n);
            let cx = 2.0 * (x as f64 + 0.5) / nf - 1.0;
            let cy = 1.0 - 2.0 * (y as f64 + 0.5) / nf;
            let inv = (cx * cx + cy * cy + 1.0).sqrt().recip();
            let om = at(y + 1, x + 1) - at(y + 1, x) - at(y, x + 1) + at(y, x);
            [cx * inv, cy * inv, inv, om]
        })
        .collect();
    // Work units are face rows (face-major, then row); every face row is contiguous in storage.
    project_chunked::<3>(bands, 6 * n, 1, |rows, acc| {
        for r in rows {
            let (face, y) = (CubeFace::ALL[r / n], r % n);
            let base = conv.index_of_texel(n, CubeTexel { face, x: 0, y });
            for x in 0..n {
                let v = data[base + x].map(f64::from);
                if let Some(ch) = v.iter().position(|c| !c.is_finite()) {
                    return Err(ShError::NonFinite {
                        at: format!("cube texel {} (x={x}, y={y}) channel {ch}", face.name()),
                        value: v[ch],
                    });
                }
                let [a, b, c, om] = face_table[y * n + x];
                // The face table with the unit component `c` in place of ±1 (module docs of `cube`).
                let d = match face {
                    CubeFace::PosX => [c, b, -a],
                    CubeFace::NegX => [-c, b, a],
                    CubeFace::PosY => [a, c, -b],
                    CubeFace::NegY => [a, -c, b],
                    CubeFace::PosZ => [a, b, c],
                    CubeFace::NegZ => [-a, b, -c],
                };
                acc.add(d, om, v);
            }
        }
        Ok(())
    })
}

/// Projects a cross image (RGB, row 0 on top) onto `bands` bands, asset frame: the faces are
/// taken out ([`CrossLayout::to_faces`]) and projected as a cube map with exact texel solid
/// angles ([`project_cube`]). Unused cells are ignored.
pub fn project_cross(
    bands: usize,
    image: &[[f32; 3]],
    width: usize,
    height: usize,
    layout: CrossLayout,
) -> Result<Vec<[f64; 3]>, ShError> {
    let (faces, n) = layout.to_faces(image, width, height)?;
    project_cube(bands, &faces, n, CubeConvention::OpenGl)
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

#[cfg(test)]
mod tests {
    use super::super::test_util::{angle, unit, DIRS};
    use super::*;

    #[test]
    fn frame_change_is_exact() {
        // The Blender reflection through the quadrature path equals the exact sign flip, and a
        // round trip through the y-up frame returns the input. 1e-14 on O(1) coefficients.
        let bands = 7;
        let c: Vec<[f64; 3]> = (0..bands * bands)
            .map(|k| [0, 1, 2].map(|ch| ((k * 7 + ch * 3) % 11) as f64 / 11.0 - 0.5))
            .collect();
        let m = LatLongConvention::BlenderZUp.map_frame();
        let q = compose_with_orthogonal(&c, bands, &m).unwrap();
        let f = flip_y(c.clone(), bands);
        let y = asset_to_map(LatLongConvention::OpenExrYUp, c.clone(), bands).unwrap();
        let back = map_to_asset(LatLongConvention::OpenExrYUp, y, bands).unwrap();
        for k in 0..bands * bands {
            for ch in 0..3 {
                assert!((q[k][ch] - f[k][ch]).abs() < 1e-14);
                assert!((back[k][ch] - c[k][ch]).abs() < 1e-14);
            }
        }
    }

    /// Band 1 of a projection as a direction: `c_1,-1 = -k y`, `c_10 = k z`, `c_11 = -k x`.
    fn band1_dir(c: &[[f64; 3]]) -> [f64; 3] {
        unit([-c[3][0], -c[1][0], c[2][0]])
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
