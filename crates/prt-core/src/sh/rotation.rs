//! Rotation of real SH coefficient vectors, any band count.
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
//! Cost (one core, 101 bands): building takes ~6 ms, applying ~1 ms; at 9 bands ~5 µs and
//! 0.3 µs.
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

use super::{bands_of_len, check_coeffs, ShError};
use glam::{DMat3, DQuat};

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
        let n = self.check_input("SH rotation RGB input", input.len())?;
        check_same_len("SH rotation RGB output", input.len(), out.len())?;
        for l in 0..n {
            let w = 2 * l + 1;
            let blk = self.band_matrix(l);
            let x = &input[l * l..][..w];
            for (o, row) in out[l * l..][..w].iter_mut().zip(blk.chunks_exact(w)) {
                let mut acc = [0.0; 3];
                for (a, c) in row.iter().zip(x) {
                    acc[0] += a * c[0];
                    acc[1] += a * c[1];
                    acc[2] += a * c[2];
                }
                *o = acc;
            }
        }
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

/// Validates `m` as a rotation (finite, orthonormal within [`ROTATION_TOLERANCE`], det +1) and
/// returns the nearest rotation (its polar factor).
fn nearest_rotation(m: &[[f64; 3]; 3]) -> Result<[[f64; 3]; 3], ShError> {
    if !m.iter().flatten().all(|x| x.is_finite()) {
        return Err(ShError::Invalid(format!(
            "rotation matrix {m:?} is not finite"
        )));
    }
    let err = ortho_error(m);
    if err > ROTATION_TOLERANCE {
        return Err(ShError::Invalid(format!(
            "rotation matrix {m:?} is not orthonormal: \
             max |RᵀR - I| = {err:e} > {ROTATION_TOLERANCE}"
        )));
    }
    let det = det3(m);
    if (det - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(ShError::Invalid(format!(
            "rotation matrix {m:?} has determinant {det}, \
             expected +1 (a reflection is not a rotation)"
        )));
    }
    // Newton-Schulz for the polar factor, X ← X (3I - XᵀX)/2: converges quadratically for
    // ‖XᵀX - I‖ < 1 (Higham, "Functions of Matrices", SIAM 2008, ch. 8). Signed permutations
    // and other exactly orthonormal inputs have XᵀX = I exactly and are returned unchanged.
    let mut x = *m;
    for _ in 0..8 {
        let e = ortho_error(&x);
        if e == 0.0 {
            break;
        }
        let xtx = mul3(&transpose3(&x), &x);
        let mut k = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                k[i][j] = 0.5 * (if i == j { 3.0 } else { 0.0 } - xtx[i][j]);
            }
        }
        let next = mul3(&x, &k);
        if ortho_error(&next) >= e {
            break;
        }
        x = next;
    }
    Ok(x)
}

fn ortho_error(m: &[[f64; 3]; 3]) -> f64 {
    let mut e: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| m[k][i] * m[k][j]).sum();
            e = e.max((d - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    e
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

fn transpose3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = m[j][i];
        }
    }
    t
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// Band-1 block of this basis. `y_1(w) = k S P w` with `P` the permutation `(x, y, z) → (y, z, x)`
/// (m = -1, 0, 1) and `S = diag(-1, 1, -1)` the Condon-Shortley signs, so
/// `B_1 = S P R Pᵀ S`: entry `(i, j)` is `R[p(i)][p(j)]`, `p = (1, 2, 0)`, negated when exactly
/// one of `i, j` is the middle (m = 0) row/column.
fn band1_block(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    const P: [usize; 3] = [1, 2, 0];
    let mut b = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let s = if (i == 1) != (j == 1) { -1.0 } else { 1.0 };
            b[i][j] = s * r[P[i]][P[j]];
        }
    }
    b
}

fn rows_of_mat3(m: &DMat3) -> [[f64; 3]; 3] {
    let c = m.to_cols_array_2d();
    [
        [c[0][0], c[1][0], c[2][0]],
        [c[0][1], c[1][1], c[2][1]],
        [c[0][2], c[1][2], c[2][2]],
    ]
}

fn mat3_of_rows(r: &[[f64; 3]; 3]) -> DMat3 {
    DMat3::from_cols_array_2d(&transpose3(r))
}

/// `sgn` of Gumerov & Duraiswami (2015), eq. 44: `+1` for `m >= 0` (including 0), else `-1`.
#[inline]
fn sgn(m: i64) -> f64 {
    if m >= 0 {
        1.0
    } else {
        -1.0
    }
}

/// All blocks of the rotation `q` (unit quaternion), concatenated as in [`ShRotation`].
///
/// `R = R_z(α) R_y(β) R_z(γ)` (ZYZ, active), so `B_l = Z_l(α) Y_l(β) Z_l(γ)`: the z factors are
/// the cheap `(m, -m)` pair rotations and `Y_l(β)` is the real form of Wigner's `d^l(β)`,
/// computed by the recursion of Gumerov & Duraiswami (2015) for `H^{m',m}_l(β)`.
///
/// The angles come from the Cayley-Klein parameters of `q = (w, x, y, z)` (Boyle's convention):
/// `R_a = w + i z = cos(β/2) e^{i(α+γ)/2}`, `R_b = y - i x = sin(β/2) e^{i(α-γ)/2}` (expand
/// `q_z(α) q_y(β) q_z(γ)`). So `cos β = |R_a|² - |R_b|²`, `sin β = 2|R_a||R_b|`,
/// `(1 ∓ cos β)/2 = |R_b|², |R_a|²` without cancellation, and `α = arg R_a + arg R_b`,
/// `γ = arg R_a - arg R_b`. Near `β = 0` (or `π`) only `α + γ` (or `α - γ`) is meaningful, and it
/// is exactly what `arg R_a` (or `arg R_b`) carries: the other phase multiplies `|R_b|` (or
/// `|R_a|`) and is set to 0 when that vanishes. No gimbal problem, no `acos`.
fn wigner_blocks(bands: usize, q: DQuat) -> Vec<f64> {
    let (a_re, a_im, b_re, b_im) = (q.w, q.z, q.y, -q.x);
    let (ra, rb) = (a_re.hypot(a_im), b_re.hypot(b_im));
    let norm = ra.hypot(rb);
    let (ra, rb) = (ra / norm, rb / norm);
    // Every trigonometric quantity comes from (cos β/2, sin β/2) with full *relative*
    // precision: (1 ± cos β)/2, sin β, and |cos β| only as 1 - t with t = 1 - |cos β| kept
    // separately (see `legendre_q_table`). A float cos β near ±1 carries an absolute error
    // ~1e-16, i.e. an angle error ~1e-16/sin β that a Legendre recurrence in cos β applies
    // coherently while the other quantities use the exact angle: measured, that inconsistency
    // raised the orthogonality error at small β to 5e-13.
    let s2 = ra * ra + rb * rb;
    let (cos2, sin2) = (ra * ra / s2, rb * rb / s2); // (1 + cos β)/2, (1 - cos β)/2
    let sin_b = 2.0 * ra * rb / s2;
    let (x_sign, x_t) = if cos2 >= sin2 {
        (1.0, 2.0 * sin2)
    } else {
        (-1.0, 2.0 * cos2)
    };
    // Unit phases e^{i arg R_a}, e^{i arg R_b} (1 where the modulus vanishes), then
    // e^{iα} = e^{i arg R_a} e^{i arg R_b}, e^{iγ} = e^{i arg R_a} e^{-i arg R_b}.
    let unit = |re: f64, im: f64| {
        let r = re.hypot(im);
        if r > 0.0 {
            (re / r, im / r)
        } else {
            (1.0, 0.0)
        }
    };
    let (ua, ub) = (unit(a_re, a_im), unit(b_re, b_im));
    let e_alpha = unit(ua.0 * ub.0 - ua.1 * ub.1, ua.1 * ub.0 + ua.0 * ub.1);
    let e_gamma = unit(ua.0 * ub.0 + ua.1 * ub.1, ua.1 * ub.0 - ua.0 * ub.1);
    let (cs_alpha, cs_gamma) = (multiples(e_alpha, bands), multiples(e_gamma, bands));

    // H^{0,m}_l(β) = (-1)^m √((l-|m|)!/(l+|m|)!) P_l^{|m|}(cos β) (GD eq. 32, P with the
    // Condon-Shortley phase) is the unit-normalised Legendre function Q_l^m(cos β) without that
    // phase. It is recurred from an exact Q_0^0 = 1 rather than taken from the basis evaluator,
    // whose 1/√(4π) normalisation would have to be divided out again: such fixed roundings,
    // like inconsistent trigonometric inputs, bias every block's norm the same way, and a chain
    // of rotations accumulates the bias (measured over 10^4 chained 17-band rotations: 6.8e-12
    // with the evaluator and a float cos β, 1.1e-12 now).
    // One extra degree: the H^{1,m}_l row reads H^{0,m}_{l+1}. Sectoral values ~sin^m β are not
    // rescaled; they underflow only where they are negligible, for l below ~1900.
    let nq = bands + 1;
    let mut q0 = vec![0.0; nq * (nq + 1) / 2]; // Q_l^m at l(l+1)/2 + m
    let tri = |l: usize, m: usize| l * (l + 1) / 2 + m;
    legendre_q_table(nq, sin_b, x_t, &mut q0);
    if x_sign < 0.0 {
        // Q_l^m(-x) = (-1)^{l+m} Q_l^m(x).
        for l in 0..nq {
            for m in 0..=l {
                if (l + m) % 2 == 1 {
                    q0[tri(l, m)] = -q0[tri(l, m)];
                }
            }
        }
    }
    let h0 = |l: i64, m: i64| q0[tri(l as usize, m as usize)];

    let mut data = vec![0.0; block_offset(bands)];
    data[0] = 1.0;
    let mut h = Vec::new();
    let mut dv = Vec::new();
    let sqrt2 = std::f64::consts::SQRT_2;
    for l in 1..bands {
        let n = l as i64;
        let w = 2 * l + 1;
        // h[(m' + l) w + (m + l)] = H^{m',m}_l, filled on the wedge m >= |m'| only.
        let at = |mp: i64, m: i64| ((mp + n) as usize) * w + (m + n) as usize;
        h.clear();
        h.resize(w * w, 0.0);
        // GD eqs. 38-46 coefficients; d_l^m for m = -l..=l at dv[m + l] (d_l^l = 0).
        let a = |n: i64, m: i64| {
            (((n + m + 1) * (n - m + 1)) as f64 / ((2 * n + 1) * (2 * n + 3)) as f64).sqrt()
        };
        let b = |n: i64, m: i64| {
            sgn(m) * (((n - m - 1) * (n - m)) as f64 / ((2 * n - 1) * (2 * n + 1)) as f64).sqrt()
        };
        dv.clear();
        dv.extend((-n..=n).map(|m| 0.5 * sgn(m) * (((n - m) * (n + m + 1)) as f64).sqrt()));
        let d = |m: i64| dv[(m + n) as usize];
        // Step 1: the m' = 0 row.
        for m in 0..=n {
            h[at(0, m)] = h0(n, m);
        }
        // Step 2, GD eq. 41: the m' = 1 row from degree l+1.
        let b0 = b(n + 1, 0);
        for m in 1..=n {
            h[at(1, m)] = (b(n + 1, -m - 1) * sin2 * h0(n + 1, m + 1)
                - b(n + 1, m - 1) * cos2 * h0(n + 1, m - 1)
                - a(n, m) * sin_b * h0(n + 1, m))
                / b0;
        }
        // Step 3, GD eq. 50 upwards in m' (the wedge m >= m' >= 0); H^{m', l+1} = 0 (d(l) = 0).
        for mp in 1..n {
            let (dm1, div) = (d(mp - 1), d(mp));
            for m in (mp + 1)..=n {
                let up = if m < n { d(m) * h[at(mp, m + 1)] } else { 0.0 };
                h[at(mp + 1, m)] =
                    (dm1 * h[at(mp - 1, m)] - d(m - 1) * h[at(mp, m - 1)] + up) / div;
            }
        }
        // Step 4, GD eq. 50 downwards in m' (the wedge m >= -m' > 0).
        for mp in (-(n - 1)..=0).rev() {
            let (d0, div) = (d(mp), d(mp - 1));
            for m in (1 - mp)..=n {
                let up = if m < n { d(m) * h[at(mp, m + 1)] } else { 0.0 };
                h[at(mp - 1, m)] = (d0 * h[at(mp + 1, m)] + d(m - 1) * h[at(mp, m - 1)] - up) / div;
            }
        }

        // Real form of the y rotation. With y_lm = √2 Re Y_l^m, y_l,-m = √2 Im Y_l^m (m > 0) and
        // Y_l^{-m} = (-1)^m conj(Y_l^m), a y rotation keeps cos-type (m >= 0) and sin-type
        // (m < 0) functions apart; for m, m' > 0:
        //   Y[m][m'] = d_{mm'} + (-1)^{m'} d_{m,-m'},  Y[-m][-m'] = d_{mm'} - (-1)^{m'} d_{m,-m'},
        //   Y[m][0] = √2 d_{m0},  Y[0][m'] = √2 d_{0m'},  Y[0][0] = d_00.
        // With d_{m'm} = ε_{m'} ε_{-m} H^{m',m} (GD eq. 7; ε_k = (-1)^k for k > 0, else 1) this is
        //   Y[±m][±m'] = (-1)^m (H^{m,m'} ± H^{m,-m'}),  Y[m][0] = (-1)^m √2 H^{m,0},
        //   Y[0][m'] = √2 H^{0,m'},
        // and the symmetries H^{m',m} = H^{m,m'} = H^{-m',-m} (GD eq. 34) map every H needed
        // into the wedge.
        let wedge = |mp: i64, m: i64| h[at(mp, m)];
        let out = &mut data[block_offset(l)..][..w * w];
        out[at(0, 0)] = wedge(0, 0);
        for m in 1..=n {
            let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
            out[at(m, 0)] = sign * sqrt2 * wedge(0, m);
            out[at(0, m)] = sqrt2 * wedge(0, m);
            for mp in 1..=n {
                // H^{m,m'} and H^{m,-m'} = H^{-m,m'} = H^{-m',m}.
                let (pp, pm) = if mp >= m {
                    (wedge(m, mp), wedge(-m, mp))
                } else {
                    (wedge(mp, m), wedge(-mp, m))
                };
                out[at(m, mp)] = sign * (pp + pm);
                out[at(-m, -mp)] = sign * (pp - pm);
            }
        }
        // B = Z(α) Y Z(γ): Z mixes each (m, -m) pair by (cos mα, sin mα), see `from_z_cos_sin`.
        for m in 1..=l {
            let (c, s) = cs_alpha[m];
            let (lo, hi) = out.split_at_mut((l + m) * w);
            let (rp, rn) = (&mut hi[..w], &mut lo[(l - m) * w..][..w]);
            for (p, q) in rp.iter_mut().zip(rn.iter_mut()) {
                (*p, *q) = (c * *p - s * *q, s * *p + c * *q);
            }
        }
        for row in out.chunks_exact_mut(w) {
            for m in 1..=l {
                let (c, s) = cs_gamma[m];
                let (p, q) = (row[l + m], row[l - m]);
                row[l + m] = c * p + s * q;
                row[l - m] = c * q - s * p;
            }
        }
    }
    data
}

/// `(cos mα, sin mα)` for `m = 0..n` from the unit complex number `e = (cos α, sin α)`.
///
/// For quarter turns (`e` exactly ±1 or ±i) by complex multiplication, which is then exact;
/// otherwise as `sin_cos(mα)`: a repeated product would let `|e^{imα}|` drift by ~m ulps in a
/// consistent direction, and a long chain of rotations accumulates that as a norm change
/// (measured after 10^4 chained 17-band rotations: 2.6e-12 with the product, 1.1e-12 without).
fn multiples(e: (f64, f64), n: usize) -> Vec<(f64, f64)> {
    let quarter = (e.0 == 0.0 || e.1 == 0.0) && e.0.abs() + e.1.abs() == 1.0;
    let angle = e.1.atan2(e.0);
    let (mut c, mut s) = (1.0, 0.0);
    (0..n)
        .map(|m| {
            if quarter {
                let cs = (c, s);
                (c, s) = (e.0 * c - e.1 * s, e.1 * c + e.0 * s);
                cs
            } else {
                let (sm, cm) = (m as f64 * angle).sin_cos();
                (cm, sm)
            }
        })
        .collect()
}

/// Unit-normalised associated Legendre functions `Q_l^m(x)`, `0 <= m <= l < n`, at
/// `x = 1 - t` (`0 <= t <= 1`, so `x >= 0`), `s = √(1-x²)`, into `q[l(l+1)/2 + m]`.
///
/// `Q_m^m = √((2m-1)/(2m)) s Q_{m-1}^{m-1}`, `Q_{m+1}^m = √(2m+1) x Q_m^m`,
/// `c_l Q_l^m = a_l x Q_{l-1}^m - b_l Q_{l-2}^m` with `a_l = 2l-1`, `b_l = √((l-1)²-m²)`,
/// `c_l = √(l²-m²)`. Near `x = 1` the three-term form subtracts terms ~2l times larger than the
/// result and loses `t` below the rounding of `x`; there (`t < 1/2`) the recurrence carries the
/// differences `Δ_l = Q_l - Q_{l-1}` instead (Reinsch's modification, known from Chebyshev sums
/// near ±1; Oliver, "An error analysis of the modified Clenshaw method for evaluating Chebyshev
/// and Fourier series", J. Inst. Maths Applics 20 (1977) 379):
/// `Δ_l = (b_l/c_l) Δ_{l-1} + g_l Q_{l-1}`,
/// `g_l = (m²/(l + c_l) + m²/(l - 1 + b_l) - a_l t) / c_l`, which uses `a_l - b_l - c_l` in the
/// cancellation-free form `(l - c_l) + (l - 1 - b_l)`.
fn legendre_q_table(n: usize, s: f64, t: f64, q: &mut [f64]) {
    let tri = |l: usize, m: usize| l * (l + 1) / 2 + m;
    let x = 1.0 - t;
    let reinsch = t < 0.5;
    let mut qmm = 1.0;
    for m in 0..n {
        if m > 0 {
            qmm *= ((2 * m - 1) as f64 / (2 * m) as f64).sqrt() * s;
        }
        q[tri(m, m)] = qmm;
        if m + 1 >= n {
            continue;
        }
        let q1 = ((2 * m + 1) as f64).sqrt() * (qmm - t * qmm);
        q[tri(m + 1, m)] = q1;
        let mf = (m * m) as f64;
        let (mut p2, mut p1) = (qmm, q1);
        let mut delta = q1 - qmm;
        for l in (m + 2)..n {
            let a = (2 * l - 1) as f64;
            let b = (((l - 1) * (l - 1) - m * m) as f64).sqrt();
            let c = ((l * l - m * m) as f64).sqrt();
            let p = if reinsch {
                let g = (mf / (l as f64 + c) + mf / ((l - 1) as f64 + b) - a * t) / c;
                delta = (b / c) * delta + g * p1;
                p1 + delta
            } else {
                (a * x * p1 - b * p2) / c
            };
            q[tri(l, m)] = p;
            p2 = p1;
            p1 = p;
        }
    }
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

    /// Ivanic & Ruedenberg's recursion, kept as an independent reference for low bands (see the
    /// module docs for why it is not the production algorithm).
    fn ivanic_ruedenberg(bands: usize, r: &[[f64; 3]; 3]) -> Vec<f64> {
        let mut data = vec![0.0; block_offset(bands)];
        data[0] = 1.0;
        let b1 = band1_block(r);
        data[1..10].copy_from_slice(&b1.concat());
        for l in 2..bands {
            let (head, tail) = data.split_at_mut(block_offset(l));
            let prev = &head[block_offset(l - 1)..];
            ivanic_ruedenberg_band(l, &b1, prev, &mut tail[..(2 * l + 1) * (2 * l + 1)]);
        }
        data
    }

    /// Band `l >= 2` from band 1 (`r`, 3×3, indices m+1) and band `l-1` (`prev`, row-major
    /// `(2l-1)²`) into `out` (`(2l+1)²`), by Ivanic & Ruedenberg (1996) eq. 8.1 with Tables 1-2 and
    /// the 1998 corrections (see the module docs for the `V`, `m < 0` case).
    fn ivanic_ruedenberg_band(l: usize, r: &[[f64; 3]; 3], prev: &[f64], out: &mut [f64]) {
        let li = l as i64;
        let pw = 2 * l - 1;
        let w = 2 * l + 1;
        let rr = |i: i64, j: i64| r[(i + 1) as usize][(j + 1) as usize];
        let pv = |a: i64, b: i64| prev[(a + li - 1) as usize * pw + (b + li - 1) as usize];
        // Table 2, function P: column n of band l from band-1 column j = ±1 (edge columns) or 0.
        let p = |i: i64, a: i64, n: i64| -> f64 {
            if n == li {
                rr(i, 1) * pv(a, li - 1) - rr(i, -1) * pv(a, 1 - li)
            } else if n == -li {
                rr(i, 1) * pv(a, 1 - li) + rr(i, -1) * pv(a, li - 1)
            } else {
                rr(i, 0) * pv(a, n)
            }
        };
        let sqrt2 = std::f64::consts::SQRT_2;
        for m in -li..=li {
            let am = m.abs();
            let d0 = m == 0;
            for n in -li..=li {
                // Table 1 coefficients; each is a square root of a ratio of exact small integers.
                let denom = if n.abs() == li {
                    2 * li * (2 * li - 1)
                } else {
                    (li + n) * (li - n)
                } as f64;
                let mut val = 0.0;
                if am < li {
                    let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
                    val += u * p(0, m, n);
                }
                // v: (1/2) √((1+δ_m0)(l+|m|-1)(l+|m|)/denom) (1 - 2δ_m0).
                let v = 0.5 * (((1 + d0 as i64) * (li + am - 1) * (li + am)) as f64 / denom).sqrt();
                let vv = if m == 0 {
                    -(p(1, 1, n) + p(-1, -1, n))
                } else if m == 1 {
                    sqrt2 * p(1, 0, n)
                } else if m == -1 {
                    sqrt2 * p(-1, 0, n)
                } else if m > 0 {
                    p(1, m - 1, n) - p(-1, 1 - m, n)
                } else {
                    p(1, m + 1, n) + p(-1, -m - 1, n)
                };
                val += v * vv;
                if !d0 && am + 1 < li {
                    // w: -(1/2) √((l-|m|-1)(l-|m|)/denom), zero for m = 0 and |m| >= l-1.
                    let wc = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt();
                    let ww = if m > 0 {
                        p(1, m + 1, n) + p(-1, -m - 1, n)
                    } else {
                        p(1, m - 1, n) - p(-1, 1 - m, n)
                    };
                    val += wc * ww;
                }
                out[(m + li) as usize * w + (n + li) as usize] = val;
            }
        }
    }

    /// Two independent algorithms agree for l <= 20, where Ivanic-Ruedenberg is still accurate
    /// (its error is ~2e-15 there): within 1e-14 per entry, for random-ish rotations and one
    /// near each gimbal point.
    #[test]
    fn matches_ivanic_ruedenberg_at_low_bands() {
        let axes = [
            [0.3, -0.8, 0.5],
            [1.0, 2.0, -0.5],
            [0.0, 1.0, 0.01],
            [1.0, 1.0, 1.0],
        ];
        let angles = [0.7, 2.9, 1e-7, std::f64::consts::PI - 1e-7];
        for (axis, angle) in axes.iter().zip(angles) {
            let m = DMat3::from_axis_angle(glam::DVec3::from_array(*axis).normalize(), angle);
            let rot = ShRotation::from_mat3(21, &m).unwrap();
            let reference = ivanic_ruedenberg(21, &rot.matrix());
            let e = rot
                .data
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(e <= 1e-14, "axis {axis:?} angle {angle}: {e:e}");
        }
    }

    /// `legendre_q_table` against two independent references, |Q| <= 1 so absolute errors:
    /// - the crate's basis evaluator (another recurrence): `Q_l^0 = √(4π/(2l+1)) y_l0`,
    ///   `Q_l^m = (-1)^m √(4π/(2l+1)) y_lm / √2` at azimuth 0, within 1e-14, l < 120, for
    ///   β in [0.2, π/2] (closer to the pole the evaluator's own input conditioning, ~l² ulps
    ///   of cos β, exceeds that);
    /// - near the pole (β = 1e-8, 1e-3), the hypergeometric series
    ///   `Q_l^m = √((l+m)!/(l-m)!) / (2^m m!) sin^m β ₂F₁(m-l, l+m+1; m+1; sin²(β/2))`, whose
    ///   terms shrink by ~l² sin²(β/2) <= 4e-3: no cancellation. Within 2e-15 (~10 ulps; the
    ///   evaluator is off by 5e-15 already at l = 16 there), m <= 3.
    #[test]
    fn legendre_table_matches_references() {
        let n = 120;
        let ev = crate::sh::Evaluator64::new(n).unwrap();
        let mut y = vec![0.0; n * n];
        let mut q = vec![0.0; n * (n + 1) / 2];
        let table = |beta: f64, q: &mut [f64]| {
            let t = 2.0 * (beta / 2.0).sin().powi(2);
            legendre_q_table(n, beta.sin(), t, q);
        };
        for beta in [0.2, 0.9, 1.2, std::f64::consts::FRAC_PI_2] {
            table(beta, &mut q);
            ev.eval([beta.sin(), 0.0, beta.cos()], &mut y).unwrap();
            for l in 0..n {
                let k = (4.0 * std::f64::consts::PI / (2 * l + 1) as f64).sqrt();
                for m in 0..=l {
                    let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                    let expect = if m == 0 {
                        k * y[l * (l + 1)]
                    } else {
                        sign * k * y[l * (l + 1) + m] * std::f64::consts::FRAC_1_SQRT_2
                    };
                    let got = q[l * (l + 1) / 2 + m];
                    assert!(
                        (got - expect).abs() <= 1e-14,
                        "beta {beta} l {l} m {m}: {got} vs {expect}"
                    );
                }
            }
        }
        let mut worst: f64 = 0.0;
        for beta in [1e-8, 1e-3] {
            table(beta, &mut q);
            let z = (beta / 2.0).sin().powi(2);
            for l in 0..n {
                for m in 0..=l.min(3) {
                    let (lf, mf) = (l as f64, m as f64);
                    let mut pref = beta.sin().powi(m as i32);
                    for j in 0..m {
                        pref *= ((lf + mf - j as f64) * (lf - mf + 1.0 + j as f64)).sqrt()
                            / (2.0 * (j + 1) as f64);
                    }
                    let (mut term, mut sum) = (1.0, 1.0);
                    for k in 0..(l - m) {
                        let kf = k as f64;
                        term *= (mf - lf + kf) * (lf + mf + 1.0 + kf)
                            / ((mf + 1.0 + kf) * (kf + 1.0))
                            * z;
                        sum += term;
                    }
                    let (got, expect) = (q[l * (l + 1) / 2 + m], pref * sum);
                    worst = worst.max((got - expect).abs());
                    assert!(
                        (got - expect).abs() <= 2e-15,
                        "beta {beta} l {l} m {m}: {got} vs {expect}"
                    );
                }
            }
        }
        eprintln!("Legendre table near the pole: max error {worst:.2e}");
    }

    #[test]
    fn block_offsets_are_cumulative() {
        let mut off = 0;
        for l in 0..50 {
            assert_eq!(block_offset(l), off);
            off += (2 * l + 1) * (2 * l + 1);
        }
    }

    /// The polar projection leaves exactly orthonormal input untouched and moves a slightly
    /// perturbed one (within tolerance) to orthonormal within a few ulps.
    #[test]
    fn nearest_rotation_projects() {
        let p = [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]];
        assert_eq!(nearest_rotation(&p).unwrap(), p);
        let mut r = rows_of_mat3(&DMat3::from_axis_angle(
            glam::DVec3::new(1.0, 2.0, 2.0) / 3.0,
            1.1,
        ));
        r[0][1] += 3e-7;
        r[2][2] -= 2e-7;
        let x = nearest_rotation(&r).unwrap();
        assert!(
            ortho_error(&x) <= 4.0 * f64::EPSILON,
            "{:e}",
            ortho_error(&x)
        );
        assert!((det3(&x) - 1.0).abs() <= 4.0 * f64::EPSILON);
    }
}
