//! Rotation matrices: validation and re-orthonormalisation of inputs ([`nearest_rotation`]),
//! row-major <-> glam storage, and the band-1 block straight from the matrix entries.

use super::ROTATION_TOLERANCE;
use crate::sh::ShError;
use glam::DMat3;

/// Validates `m` as a rotation (finite, orthonormal within [`ROTATION_TOLERANCE`], det +1) and
/// returns the nearest rotation (its polar factor).
pub(super) fn nearest_rotation(m: &[[f64; 3]; 3]) -> Result<[[f64; 3]; 3], ShError> {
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
pub(super) fn band1_block(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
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

pub(super) fn rows_of_mat3(m: &DMat3) -> [[f64; 3]; 3] {
    let c = m.to_cols_array_2d();
    [
        [c[0][0], c[1][0], c[2][0]],
        [c[0][1], c[1][1], c[2][1]],
        [c[0][2], c[1][2], c[2][2]],
    ]
}

pub(super) fn mat3_of_rows(r: &[[f64; 3]; 3]) -> DMat3 {
    DMat3::from_cols_array_2d(&transpose3(r))
}

#[cfg(test)]
mod tests {
    use super::*;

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
