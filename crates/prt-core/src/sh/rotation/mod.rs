//! Rotation of real SH coefficient vectors, any band count.
//!
//! This file holds the public type ([`ShRotation`]: building, applying, inverting) and the
//! z-rotation fast path ([`rotate_z`]); `wigner.rs` computes the band blocks of a general
//! rotation, `matrix.rs` validates input matrices and converts between storage orders.
//!
//! # Convention
//!
//! A rotation `R` (a 3×3 proper orthogonal matrix, or a unit quaternion) maps **directions**:
//! `w ↦ R w`. Rotating a function `f` by `R` gives `g(w) = f(Rᵀ w)`, i.e. the function is carried
//! along with its directions: a ZH lobe with axis `d` becomes the lobe with axis `R d`, and
//! `g(R w) = f(w)` for every `w`. Band `l` of the coefficient vector transforms by a
//! `(2l+1)×(2l+1)` orthogonal block `B_l`, `g_l = B_l f_l`, with rows and columns ordered
//! `m = -l..=l` like the coefficient index `l(l+1)+m`. Equivalently, the block is defined by the
//! basis identity `y_l(R w) = B_l y_l(w)` (`y_l` the column of the `2l+1` basis values of band
//! `l`, real orthonormal SH with the Condon-Shortley phase, see [`crate::sh`]).
//!
//! # Algorithm
//!
//! Euler decomposition plus Wigner's small `d`, computed stably (Gumerov & Duraiswami,
//! "Recursive computation of spherical harmonic rotation coefficients of large degree", 2015,
//! arXiv:1403.7698, Sections 4-5; "GD" below):
//!
//! 1. `R = R_z(α) R_y(β) R_z(γ)` (ZYZ, active), so `B_l = Z_l(α) Y_l(β) Z_l(γ)`. The angles are
//!    taken from the quaternion's Cayley-Klein parameters, never from matrix entries with
//!    `acos`: `sin β`, `(1 ± cos β)/2` come out with full relative precision, and at the gimbal
//!    points `β ≈ 0, π`, where `α` and `γ` are individually undefined, the phases that remain
//!    meaningful (`α + γ`, resp. `α - γ`) are exactly what the parameters carry (see
//!    `wigner_blocks`).
//! 2. `Z_l` only mixes each `(m, -m)` pair by `cos mα, sin mα` (O(l) per row).
//! 3. `Y_l(β)` is the real form of `d^l(β)`, `d^l_{m'm} = ε_{m'} ε_{-m} H^{m',m}_l` (GD eq. 7):
//!    the `m' = 0` row `H^{0,m}_l` is a unit-normalised associated Legendre function (GD
//!    eq. 32), the `m' = 1` row comes from degree `l+1` (GD eq. 41), then a three-term
//!    recursion in `m'` (GD eq. 50) fills the wedge `m >= |m'|`, and symmetries the rest
//!    (GD eq. 34). Every coefficient is a square root of a ratio of small integers: no
//!    factorials, no overflow; O(l²) per band, O(L³) for `L` bands.
//!
//! Two details matter for accuracy at `l ~ 100`. The Legendre row is recurred from an exact
//! `Q_0^0 = 1` in terms of `t = 1 - |cos β|` (Reinsch's difference form near `|cos β| = 1`, see
//! `legendre_q_table`): a float `cos β` near ±1 is off by up to an ulp, an angle error of
//! `1e-16 / sin β` that the recurrence would apply coherently, inconsistently with the rest,
//! which raised the orthogonality error to 5e-13 at `β = 1e-6`. And the band-1 block is
//! written straight from the matrix entries, exact for signed permutations.
//!
//! Why not Ivanic & Ruedenberg (J. Phys. Chem. 100 (1996) 6342, with the corrections of
//! J. Phys. Chem. A 102 (1998) 9099)? It works on the matrix directly and was implemented
//! first (it is kept as an independent cross-check in the unit tests, `l <= 20`, where the two
//! agree within 1e-14), but in f64 its error grows geometrically with `l`, about ×8 per 10 bands
//! from `l ≈ 25`: the orthogonality error of a random rotation's block measured 2e-15 at
//! `l = 20`, 5e-13 at `l = 50` and 2e-8 at `l = 100`, failing the 1e-13 target. The GD route
//! grows about linearly: at most 3.3e-14 at `l = 100` over a sweep of `β` (`tests/sh_rotation.rs`).
//!
//! Cost: building is O(L³) for `L` bands, applying O(L³) (one `(2l+1)²` block per band).
//!
//! # Input validation
//!
//! Matrices and quaternions must be finite. A matrix must be orthonormal within
//! [`ROTATION_TOLERANCE`] (max entry of `RᵀR - I`) with determinant `+1` (a reflection is an
//! error, not silently a rotation); a quaternion must have unit norm within the same tolerance.
//! Accepted inputs are then replaced by the nearest rotation (polar factor, Newton-Schulz
//! iteration) so that a matrix that came through f32 does not feed its non-orthogonality into
//! the blocks, where it would be amplified with `l`.
//!
//! Pure rotations about z (matrices whose third row and column are exactly `(0, 0, 1)`, and
//! [`ShRotation::about_z`]) take a cheap exact path: band `l` only mixes `(m, -m)` pairs by
//! `cos mα, sin mα`. [`rotate_z`] applies such a rotation without building any table.

use super::{bands_of_len, check_coeffs, rgb, ShError};

mod matrix;
mod wigner;

use glam::{DMat3, DQuat};
use matrix::{band1_block, mat3_of_rows, nearest_rotation, rows_of_mat3};
use wigner::{multiples, wigner_blocks};

/// Largest accepted deviation from orthonormality of a rotation matrix (max entry of
/// `RᵀR - I`, and `|det R - 1|`), or from unit norm of a quaternion. Loose enough for matrices
/// that went through f32 (errors ~1e-7), tight enough to reject scaled or sheared matrices.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Precomputed SH rotation for a band count: one `(2l+1)²` block per band, row-major.
///
/// Build once with [`ShRotation::new`] (row-major matrix), [`ShRotation::from_mat3`],
/// [`ShRotation::from_quat`] or [`ShRotation::about_z`]; apply to any number of coefficient
/// vectors of *up to* `bands` bands with [`ShRotation::apply`] and friends.
#[derive(Debug, Clone, PartialEq)]
pub struct ShRotation {
    bands: usize,
    /// The (re-orthonormalised) rotation matrix, row-major.
    mat: [[f64; 3]; 3],
    /// Blocks for `l = 0..bands`, concatenated; block `l` starts at [`block_offset`]`(l)`.
    data: Vec<f64>,
}

/// Offset of band `l`'s block in the concatenated storage: `Σ_{k<l} (2k+1)² = l(2l-1)(2l+1)/3`.
#[inline]
const fn block_offset(l: usize) -> usize {
    if l == 0 {
        0
    } else {
        l * (2 * l - 1) * (2 * l + 1) / 3
    }
}

impl ShRotation {
    /// The identity rotation for `bands` bands (every block exactly the identity).
    pub fn identity(bands: usize) -> Result<Self, ShError> {
        Self::about_z(bands, 0.0)
    }

    /// Rotation by the row-major matrix `mat` (`mat[i][j]` is row `i`, column `j`; it maps a
    /// direction `w` to `mat · w`). See the module docs for the validation rules.
    pub fn new(bands: usize, mat: &[[f64; 3]; 3]) -> Result<Self, ShError> {
        if bands == 0 {
            return Err(ShError::BadBands(0));
        }
        let r = nearest_rotation(mat)?;
        let q = DQuat::from_mat3(&mat3_of_rows(&r));
        Ok(Self::build(bands, q, r))
    }

    /// Blocks for the unit quaternion `q` and its matrix `r` (rows).
    fn build(bands: usize, q: DQuat, r: [[f64; 3]; 3]) -> Self {
        if r[2][2] == 1.0 && r[0][2] == 0.0 && r[1][2] == 0.0 && r[2][0] == 0.0 && r[2][1] == 0.0 {
            // An exact z rotation: the cheap path, also exact for signed permutations.
            return Self::from_z_cos_sin(bands, r[0][0], r[1][0], r);
        }
        let mut data = wigner_blocks(bands, q);
        if bands > 1 {
            // Band 1 straight from the matrix entries: exact for signed permutations.
            data[1..10].copy_from_slice(&band1_block(&r).concat());
        }
        ShRotation {
            bands,
            mat: r,
            data,
        }
    }

    /// Rotation by a glam matrix (column-major storage; it maps `w` to `m * w`).
    pub fn from_mat3(bands: usize, m: &DMat3) -> Result<Self, ShError> {
        Self::new(bands, &rows_of_mat3(m))
    }

    /// Rotation by a unit quaternion (it maps `w` to `q * w`). Its norm must be 1 within
    /// [`ROTATION_TOLERANCE`]; it is renormalised.
    pub fn from_quat(bands: usize, q: DQuat) -> Result<Self, ShError> {
        let v = q.to_array();
        if !v.iter().all(|x| x.is_finite()) {
            return Err(ShError::Invalid(format!(
                "rotation quaternion {v:?} is not finite"
            )));
        }
        let n = q.length();
        if (n - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(ShError::Invalid(format!(
                "rotation quaternion {v:?} has norm {n}, expected 1 within {ROTATION_TOLERANCE}"
            )));
        }
        if bands == 0 {
            return Err(ShError::BadBands(0));
        }
        let q = q / n;
        Ok(Self::build(bands, q, rows_of_mat3(&DMat3::from_quat(q))))
    }

    /// Rotation by `alpha` radians about +z (counter-clockwise seen from +z: +x turns towards
    /// +y). Costs only `cos mα, sin mα`.
    pub fn about_z(bands: usize, alpha: f64) -> Result<Self, ShError> {
        if bands == 0 {
            return Err(ShError::BadBands(0));
        }
        if !alpha.is_finite() {
            return Err(ShError::Invalid(format!(
                "rotation angle {alpha} is not finite"
            )));
        }
        let (s, c) = alpha.sin_cos();
        Ok(Self::from_z_cos_sin(
            bands,
            c,
            s,
            [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        ))
    }

    /// Blocks of a z rotation with `(cos α, sin α) = (c, s)`, `c² + s² = 1` (see [`multiples`]).
    fn from_z_cos_sin(bands: usize, c: f64, s: f64, mat: [[f64; 3]; 3]) -> Self {
        let mut data = vec![0.0; block_offset(bands)];
        for l in 0..bands {
            data[block_offset(l) + l * (2 * l + 1) + l] = 1.0;
        }
        for (m, &(cm, sm)) in multiples((c, s), bands).iter().enumerate().skip(1) {
            for l in m..bands {
                let w = 2 * l + 1;
                let blk = &mut data[block_offset(l)..][..w * w];
                let (p, n) = (l + m, l - m); // rows/columns of +m and -m
                blk[p * w + p] = cm;
                blk[p * w + n] = -sm;
                blk[n * w + p] = sm;
                blk[n * w + n] = cm;
            }
        }
        ShRotation { bands, mat, data }
    }

    /// The band count this rotation was built for.
    pub fn bands(&self) -> usize {
        self.bands
    }

    /// The rotation matrix (row-major) the blocks were built from, after re-orthonormalisation.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.mat
    }

    /// Band `l`'s `(2l+1)×(2l+1)` block, row-major, rows and columns `m = -l..=l`.
    ///
    /// # Panics
    /// If `l >= bands` (like slice indexing); [`ShRotation::try_band_matrix`] returns `None`.
    pub fn band_matrix(&self, l: usize) -> &[f64] {
        self.try_band_matrix(l)
            .unwrap_or_else(|| panic!("band {l} out of range for a {}-band rotation", self.bands))
    }

    /// Band `l`'s block, or `None` if `l >= bands`.
    pub fn try_band_matrix(&self, l: usize) -> Option<&[f64]> {
        (l < self.bands).then(|| &self.data[block_offset(l)..block_offset(l + 1)])
    }

    /// The inverse rotation (every block transposed; exact).
    pub fn inverse(&self) -> Self {
        let mut data = self.data.clone();
        for l in 0..self.bands {
            let w = 2 * l + 1;
            let blk = &mut data[block_offset(l)..][..w * w];
            for i in 0..w {
                for j in 0..i {
                    blk.swap(i * w + j, j * w + i);
                }
            }
        }
        let m = self.mat;
        let mat = [
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ];
        ShRotation {
            bands: self.bands,
            mat,
            data,
        }
    }

    /// Band count of a coefficient slice this rotation can act on (`1..=bands` bands).
    fn check_input(&self, what: &'static str, len: usize) -> Result<usize, ShError> {
        let n = bands_of_len(len).ok_or(ShError::BadLength {
            what,
            expected: self.bands * self.bands,
            got: len,
        })?;
        if n > self.bands {
            return Err(ShError::Invalid(format!(
                "{what}: {n} bands but the rotation was built for {}",
                self.bands
            )));
        }
        Ok(n)
    }

    /// Rotates `input` (any band count up to [`ShRotation::bands`]) into `out` (same length).
    pub fn apply(&self, input: &[f64], out: &mut [f64]) -> Result<(), ShError> {
        let n = self.check_input("SH rotation input", input.len())?;
        check_same_len("SH rotation output", input.len(), out.len())?;
        for l in 0..n {
            let w = 2 * l + 1;
            let blk = self.band_matrix(l);
            let x = &input[l * l..][..w];
            for (o, row) in out[l * l..][..w].iter_mut().zip(blk.chunks_exact(w)) {
                *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
            }
        }
        Ok(())
    }

    /// Rotates `coeffs` in place (any band count up to [`ShRotation::bands`]).
    pub fn apply_in_place(&self, coeffs: &mut [f64]) -> Result<(), ShError> {
        let n = self.check_input("SH rotation input", coeffs.len())?;
        let mut tmp = vec![0.0; 2 * n - 1];
        for l in 0..n {
            let w = 2 * l + 1;
            let blk = self.band_matrix(l);
            let x = &mut coeffs[l * l..][..w];
            for (t, row) in tmp.iter_mut().zip(blk.chunks_exact(w)) {
                *t = row.iter().zip(x.iter()).map(|(a, b)| a * b).sum();
            }
            x.copy_from_slice(&tmp[..w]);
        }
        Ok(())
    }

    /// Rotates an RGB expansion (`[r, g, b]` per coefficient) into `out` (same length).
    pub fn apply_rgb(&self, input: &[[f64; 3]], out: &mut [[f64; 3]]) -> Result<(), ShError> {
        self.check_input("SH rotation RGB input", input.len())?;
        check_same_len("SH rotation RGB output", input.len(), out.len())?;
        let rotated = rgb::map(input, |c| {
            let mut o = vec![0.0; c.len()];
            self.apply(c, &mut o).map(|()| o)
        })?;
        out.copy_from_slice(&rotated);
        Ok(())
    }

    /// Rotates an RGB expansion in place.
    pub fn apply_rgb_in_place(&self, coeffs: &mut [[f64; 3]]) -> Result<(), ShError> {
        let input = coeffs.to_vec();
        self.apply_rgb(&input, coeffs)
    }
}

/// Rotates `input` by `alpha` radians about +z into `out` without building a table: band `l`
/// mixes only the `(m, -m)` pairs, `out_m = cos mα f_m - sin mα f_-m`,
/// `out_-m = sin mα f_m + cos mα f_-m` (from `g(θ, φ) = f(θ, φ - α)`). O(n²) for `n` bands.
pub fn rotate_z(input: &[f64], alpha: f64, out: &mut [f64]) -> Result<(), ShError> {
    check_coeffs("SH z-rotation input", input)?;
    if out.len() != input.len() {
        return Err(ShError::BadLength {
            what: "SH z-rotation output",
            expected: input.len(),
            got: out.len(),
        });
    }
    out.copy_from_slice(input);
    rotate_z_in_place(out, alpha)
}

/// In-place twin of [`rotate_z`].
pub fn rotate_z_in_place(coeffs: &mut [f64], alpha: f64) -> Result<(), ShError> {
    let n = check_coeffs("SH z-rotation input", coeffs)?;
    if !alpha.is_finite() {
        return Err(ShError::Invalid(format!(
            "rotation angle {alpha} is not finite"
        )));
    }
    for m in 1..n {
        // Direct sin_cos of mα: its error is that of rounding mα, no recurrence drift.
        let (s, c) = (m as f64 * alpha).sin_cos();
        for l in m..n {
            let base = l * (l + 1);
            let (fp, fn_) = (coeffs[base + m], coeffs[base - m]);
            coeffs[base + m] = c * fp - s * fn_;
            coeffs[base - m] = s * fp + c * fn_;
        }
    }
    Ok(())
}

/// An output buffer must have its input's length.
fn check_same_len(what: &'static str, expected: usize, got: usize) -> Result<(), ShError> {
    if got != expected {
        return Err(ShError::BadLength {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_offsets_are_cumulative() {
        let mut off = 0;
        for l in 0..50 {
            assert_eq!(block_offset(l), off);
            off += (2 * l + 1) * (2 * l + 1);
        }
    }
}
