//! Accuracy tests of `prt_core::sh::ShRotation` (f64, up to l = 100, i.e. 101 bands).
//!
//! Oracles are independent of the rotation code: the basis evaluator (`y_l(R w) = B_l y_l(w)`),
//! directly built ZH lobes, the parity structure of 180° rotations, group identities
//! (orthogonality, inverse of a product) and exact signed permutations.

use glam::{DMat3, DQuat, DVec3};
use prt_core::sh::rotation::ROTATION_TOLERANCE;
use prt_core::sh::{eval_basis_f64, rotate_z, Evaluator64, ShError, ShRotation};
use prt_test_support::Rng;
use std::f64::consts::PI;

const BANDS: usize = 101;

fn rows(m: &DMat3) -> [[f64; 3]; 3] {
    let c = m.to_cols_array_2d();
    [
        [c[0][0], c[1][0], c[2][0]],
        [c[0][1], c[1][1], c[2][1]],
        [c[0][2], c[1][2], c[2][2]],
    ]
}

fn mat_vec(r: &[[f64; 3]; 3], w: [f64; 3]) -> [f64; 3] {
    let f = |i: usize| r[i][0] * w[0] + r[i][1] * w[1] + r[i][2] * w[2];
    [f(0), f(1), f(2)]
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

const RX90: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
const RY90: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
const RZ90: [[f64; 3]; 3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];

/// Max over entries of |B Bᵀ - I| for each band (symmetric: the lower triangle suffices).
fn ortho_errors(rot: &ShRotation) -> Vec<f64> {
    (0..rot.bands())
        .map(|l| {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            let mut e: f64 = 0.0;
            for i in 0..w {
                for j in 0..=i {
                    let d: f64 = (0..w).map(|k| b[i * w + k] * b[j * w + k]).sum();
                    e = e.max((d - if i == j { 1.0 } else { 0.0 }).abs());
                }
            }
            e
        })
        .collect()
}

/// Max over bands of ‖B_l y_l(w) - y_l(R w)‖∞ / √((2l+1)/4π) (the band's scale, Unsöld).
fn basis_identity_error(rot: &ShRotation, r: &[[f64; 3]; 3], w: [f64; 3]) -> f64 {
    let n = rot.bands();
    let ev = Evaluator64::new(n).unwrap();
    let (mut yw, mut yrw) = (vec![0.0; n * n], vec![0.0; n * n]);
    ev.eval(w, &mut yw).unwrap();
    ev.eval(mat_vec(r, w), &mut yrw).unwrap();
    let mut by = vec![0.0; n * n];
    rot.apply(&yw, &mut by).unwrap();
    let mut worst: f64 = 0.0;
    for l in 0..n {
        let scale = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
        for i in l * l..(l + 1) * (l + 1) {
            worst = worst.max((by[i] - yrw[i]).abs() / scale);
        }
    }
    worst
}

fn max_of(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, f64::max)
}

fn random_rot(rng: &mut Rng) -> [[f64; 3]; 3] {
    rows(&DMat3::from_quat(rng.rotation()))
}

fn axis_angle(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    rows(&DMat3::from_axis_angle(
        DVec3::from_array(axis).normalize(),
        angle,
    ))
}

/// Coefficients of the ZH lobe with `z_l = 1` about axis `d`: `f_lm = √(4π/(2l+1)) y_lm(d)`
/// (rotation of a zonal lobe, `prt_core::sh::zonal`). Each band has unit norm (Unsöld), so
/// absolute errors are relative ones.
fn zh_lobe(bands: usize, d: [f64; 3]) -> Vec<f64> {
    let mut f = eval_basis_f64(bands, d);
    for l in 0..bands {
        let k = (4.0 * PI / (2 * l + 1) as f64).sqrt();
        for v in &mut f[l * l..(l + 1) * (l + 1)] {
            *v *= k;
        }
    }
    f
}

/// Orthogonality of every block, `max |B Bᵀ - I| <= 1e-13` for l <= 100. Covers generic
/// rotations, the 90° ones, and the gimbal neighbourhoods β ≈ 0 and β ≈ π, β = π exactly.
/// The tolerance is the target; rounding alone in a 201-term dot product is ~2e-15.
#[test]
fn every_block_is_orthogonal() {
    let mut rng = Rng::new(11);
    let cases = [
        ("random 1", random_rot(&mut rng)),
        ("random 2", random_rot(&mut rng)),
        ("90 x", RX90),
        ("90 y", RY90),
        ("beta 1e-9", axis_angle([1.0, 2.0, 3.0], 1e-9)),
        ("beta pi-1e-9", axis_angle([3.0, -1.0, 0.5], PI - 1e-9)),
        (
            "pi about x",
            [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        ),
    ];
    for (name, r) in cases {
        let rot = ShRotation::new(BANDS, &r).unwrap();
        let e = max_of(ortho_errors(&rot));
        eprintln!("orthogonality {name}: {e:.2e}");
        assert!(e <= 1e-13, "{name}: orthogonality error {e:e}");
    }
}

/// Zonal oracle: the lobe with axis `d` rotated by `R` equals the lobe built directly at
/// `R d`, within 1e-13 absolute per coefficient (bands have unit norm), l <= 100. The three
/// constructors (row matrix, glam matrix, quaternion) are all exercised.
#[test]
fn zonal_lobe_rotates_to_rotated_axis() {
    let mut rng = Rng::new(22);
    let mut worst: f64 = 0.0;
    for k in 0..4 {
        let q = rng.rotation();
        let d = rng.normal_dir().to_array();
        let rot = match k % 3 {
            0 => ShRotation::new(BANDS, &rows(&DMat3::from_quat(q))).unwrap(),
            1 => ShRotation::from_mat3(BANDS, &DMat3::from_quat(q)).unwrap(),
            _ => ShRotation::from_quat(BANDS, q).unwrap(),
        };
        let rd = (q * DVec3::from_array(d)).to_array();
        let f = zh_lobe(BANDS, d);
        let expect = zh_lobe(BANDS, rd);
        let mut g = vec![0.0; f.len()];
        rot.apply(&f, &mut g).unwrap();
        let e = max_of(g.iter().zip(&expect).map(|(a, b)| (a - b).abs()));
        worst = worst.max(e);
        assert!(e <= 1e-13, "case {k}: zonal oracle error {e:e}");
    }
    eprintln!("zonal oracle: max abs error {worst:.2e}");
}

/// Relative 2-norm error after `count` random rotations applied one after another, then the
/// inverse of their (3×3, f64) product, at `bands` bands.
fn chained_error(bands: usize, count: usize, seed: u64) -> f64 {
    let mut rng = Rng::new(seed);
    let n = bands * bands;
    let v0: Vec<f64> = (0..n).map(|_| 2.0 * rng.f64() - 1.0).collect();
    let mut v = v0.clone();
    let mut tmp = vec![0.0; n];
    let mut prod = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..count {
        let r = random_rot(&mut rng);
        ShRotation::new(bands, &r)
            .unwrap()
            .apply(&v, &mut tmp)
            .unwrap();
        std::mem::swap(&mut v, &mut tmp);
        prod = mat_mul(&r, &prod);
    }
    ShRotation::new(bands, &transpose(&prod))
        .unwrap()
        .apply(&v, &mut tmp)
        .unwrap();
    let num: f64 = tmp.iter().zip(&v0).map(|(a, b)| (a - b) * (a - b)).sum();
    let den: f64 = v0.iter().map(|a| a * a).sum();
    (num / den).sqrt()
}

/// 10^4 chained random rotations, then the inverse of their product: back to the start within
/// 1e-11 relative (the target). 10^4 at 17 bands; at 101 bands (l <= 100) 10^2, since
/// each 101-band rotation costs a build (see the report for timings).
#[test]
fn chained_rotations_then_inverse_of_product() {
    let e17 = chained_error(17, 10_000, 33);
    let e101 = chained_error(BANDS, 100, 34);
    eprintln!("chained: 1e4 at 17 bands {e17:.2e}, 1e2 at 101 bands {e101:.2e}");
    assert!(e17 <= 1e-11, "17 bands: {e17:e}");
    assert!(e101 <= 1e-11, "101 bands: {e101:e}");
}

/// `B_l(R1 R2) = B_l(R1) B_l(R2)` (the blocks form a representation), l <= 100, within
/// 1e-13 per entry.
#[test]
fn blocks_compose_like_rotations() {
    let mut rng = Rng::new(44);
    let (r1, r2) = (random_rot(&mut rng), random_rot(&mut rng));
    let (a, b) = (
        ShRotation::new(BANDS, &r1).unwrap(),
        ShRotation::new(BANDS, &r2).unwrap(),
    );
    let ab = ShRotation::new(BANDS, &mat_mul(&r1, &r2)).unwrap();
    let mut worst: f64 = 0.0;
    for l in 0..BANDS {
        let w = 2 * l + 1;
        let (x, y, z) = (a.band_matrix(l), b.band_matrix(l), ab.band_matrix(l));
        for i in 0..w {
            for j in 0..w {
                let p: f64 = (0..w).map(|k| x[i * w + k] * y[k * w + j]).sum();
                worst = worst.max((p - z[i * w + j]).abs());
            }
        }
    }
    eprintln!("composition: max entry error {worst:.2e}");
    assert!(worst <= 1e-13, "composition error {worst:e}");
}

/// Parity of a 180° rotation about x (`(x,y,z) → (x,-y,-z)`) or y (`(-x,y,-z)`): `P̄_lm(-z) =
/// (-1)^{l+m} P̄_lm(z)` and `φ → -φ` resp. `π - φ` make every block diagonal with entries ±1.
fn half_turn_sign(axis: char, l: usize, m: i64) -> f64 {
    let pm = |k: i64| if k.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    let (l, am) = (l as i64, m.abs());
    match (axis, m >= 0) {
        ('x', true) => pm(l + am),
        ('x', false) => -pm(l + am),
        ('y', true) => pm(l),
        ('y', false) => -pm(l),
        _ => unreachable!(),
    }
}

/// 90° rotations about x, y, z, "exact up to sign". What is asserted:
/// - l = 1 block of each: a signed permutation, every entry exactly -1, 0 or 1, and
///   `B_1 y_1(w) = y_1(R w)` within 1e-15 (both sides are sign flips of the same values, up
///   to the evaluator normalising `w` and `R w` with different roundings).
/// - z: every entry of every block (l <= 100) is exactly -1, 0 or 1, namely
///   `cos(mπ/2), ±sin(mπ/2)` on the `(m, -m)` pairs.
/// - x and y: `B_l²` is the block of the 180° turn, exactly diagonal ±1 by parity
///   ([`half_turn_sign`]), within 1e-13 per entry; and `B_l(x) = Z B_l(y) Zᵀ` with
///   `Z = B_l(R_z(-90°))` a signed permutation, i.e. every entry of the x block equals ± an entry
///   of the y block, within 1e-14 (the two are computed independently).
/// - all three: `B_l y_l(w) = y_l(R w)` at random w within 1e-13 of the band scale (R w is
///   exact here, so this compares against the evaluator at exactly rotated directions).
#[test]
fn ninety_degree_rotations() {
    let mut rng = Rng::new(55);
    let rots: Vec<(char, [[f64; 3]; 3], ShRotation)> = [('x', RX90), ('y', RY90), ('z', RZ90)]
        .into_iter()
        .map(|(c, r)| (c, r, ShRotation::new(BANDS, &r).unwrap()))
        .collect();
    for (name, r, rot) in &rots {
        let b1 = rot.band_matrix(1);
        assert!(
            b1.iter().all(|&v| v == 0.0 || v == 1.0 || v == -1.0),
            "{name}: {b1:?}"
        );
        for i in 0..3 {
            assert_eq!((0..3).filter(|&j| b1[i * 3 + j] != 0.0).count(), 1);
            assert_eq!((0..3).filter(|&j| b1[j * 3 + i] != 0.0).count(), 1);
        }
        for _ in 0..4 {
            let w = rng.normal_dir().to_array();
            let (y, yr) = (eval_basis_f64(2, w), eval_basis_f64(2, mat_vec(r, w)));
            for i in 0..3 {
                let by: f64 = (0..3).map(|j| b1[i * 3 + j] * y[1 + j]).sum();
                // Equal up to the evaluator's normalisation of w vs R w (1 ulp).
                assert!((by - yr[1 + i]).abs() <= 1e-15, "{name}: l = 1 row {i}");
            }
            let e = basis_identity_error(rot, r, w);
            assert!(e <= 1e-13, "{name}: basis identity {e:e}");
        }
    }
    // z: exact signed permutation at every band.
    let z = &rots[2].2;
    for l in 0..BANDS {
        let w = 2 * l + 1;
        let b = z.band_matrix(l);
        for m in -(l as i64)..=(l as i64) {
            let am = m.unsigned_abs() as usize;
            let (c, s) = ([1.0, 0.0, -1.0, 0.0][am % 4], [0.0, 1.0, 0.0, -1.0][am % 4]);
            let row = (l as i64 + m) as usize;
            for col in 0..w {
                let expect = if m == 0 {
                    (col == l) as u8 as f64
                } else if col == l + am {
                    if m > 0 {
                        c
                    } else {
                        s
                    }
                } else if col == l - am {
                    if m > 0 {
                        -s
                    } else {
                        c
                    }
                } else {
                    0.0
                };
                assert_eq!(b[row * w + col], expect, "z block l={l} m={m} col={col}");
            }
        }
    }
    // x, y: squares are the exact half turns.
    let mut worst_sq: f64 = 0.0;
    for (name, _, rot) in &rots[..2] {
        for l in 0..BANDS {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            for i in 0..w {
                for j in 0..w {
                    let p: f64 = (0..w).map(|k| b[i * w + k] * b[k * w + j]).sum();
                    let m = i as i64 - l as i64;
                    let expect = if i == j {
                        half_turn_sign(*name, l, m)
                    } else {
                        0.0
                    };
                    worst_sq = worst_sq.max((p - expect).abs());
                }
            }
        }
    }
    eprintln!("90 deg: max |B^2 - half turn| {worst_sq:.2e}");
    assert!(worst_sq <= 1e-13, "B^2 vs half turn {worst_sq:e}");
    // x = Z(-90) y Z(-90)^T: R_x(90) = R_z(-90) R_y(90) R_z(90).
    let zm = ShRotation::new(BANDS, &transpose(&RZ90)).unwrap();
    let mut worst_conj: f64 = 0.0;
    for l in 0..BANDS {
        let w = 2 * l + 1;
        let (bx, by, zb) = (
            rots[0].2.band_matrix(l),
            rots[1].2.band_matrix(l),
            zm.band_matrix(l),
        );
        // Z is a signed permutation (checked): row i has its one non-zero, ±1, at column k_i.
        let perm: Vec<(usize, f64)> = (0..w)
            .map(|i| {
                let nz: Vec<usize> = (0..w).filter(|&k| zb[i * w + k] != 0.0).collect();
                assert_eq!(nz.len(), 1);
                assert_eq!(zb[i * w + nz[0]].abs(), 1.0);
                (nz[0], zb[i * w + nz[0]])
            })
            .collect();
        for i in 0..w {
            for j in 0..w {
                let ((ki, si), (kj, sj)) = (perm[i], perm[j]);
                let p = si * sj * by[ki * w + kj];
                worst_conj = worst_conj.max((p - bx[i * w + j]).abs());
            }
        }
    }
    eprintln!("90 deg: max |B_x - Z B_y Z^T| {worst_conj:.2e}");
    assert!(worst_conj <= 1e-14, "x vs y conjugation {worst_conj:e}");
}

/// Rotations by exactly π about x and y (β = π, a gimbal point): the blocks are the exact
/// parity diagonals within 1e-14 per entry.
#[test]
fn half_turns_are_parity_diagonals() {
    for (axis, r) in [
        ('x', [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
        ('y', [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]),
    ] {
        let rot = ShRotation::new(BANDS, &r).unwrap();
        let mut worst: f64 = 0.0;
        for l in 0..BANDS {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            for i in 0..w {
                for j in 0..w {
                    let m = i as i64 - l as i64;
                    let expect = if i == j {
                        half_turn_sign(axis, l, m)
                    } else {
                        0.0
                    };
                    worst = worst.max((b[i * w + j] - expect).abs());
                }
            }
        }
        eprintln!("half turn {axis}: max entry error {worst:.2e}");
        assert!(worst <= 1e-14, "half turn {axis}: {worst:e}");
    }
}

/// Rotation invariance: `g = rotate(f)` satisfies `g(R w) = f(w)`. At 101 bands with random
/// coefficients in [-1, 1], 16 random (R, w): `|g(R w) - f(w)| <= 1e-13 S` with
/// `S = Σ_l ‖f_l‖ √((2l+1)/4π)`, the Cauchy-Schwarz bound on `|f|`. Also per band,
/// `B_l y_l(w) = y_l(R w)` within 1e-13 of the band scale, including near-gimbal rotations.
#[test]
fn rotated_function_agrees_at_rotated_directions() {
    let mut rng = Rng::new(66);
    let n = BANDS * BANDS;
    let f: Vec<f64> = (0..n).map(|_| 2.0 * rng.f64() - 1.0).collect();
    let bound: f64 = (0..BANDS)
        .map(|l| {
            let norm: f64 = f[l * l..(l + 1) * (l + 1)]
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt();
            norm * ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
        })
        .sum();
    let ev = Evaluator64::new(BANDS).unwrap();
    let eval = |c: &[f64], w: [f64; 3]| {
        let mut y = vec![0.0; n];
        ev.eval(w, &mut y).unwrap();
        c.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>()
    };
    let (mut worst_f, mut worst_b): (f64, f64) = (0.0, 0.0);
    let mut g = vec![0.0; n];
    let gimbal = [
        axis_angle([0.3, -0.2, 1.0], 1e-12),
        axis_angle([1.0, 1.0, 0.2], PI - 1e-12),
    ];
    for k in 0..6 {
        let r = if k < 4 {
            random_rot(&mut rng)
        } else {
            gimbal[k - 4]
        };
        let rot = ShRotation::new(BANDS, &r).unwrap();
        rot.apply(&f, &mut g).unwrap();
        for _ in 0..4 {
            let w = rng.normal_dir().to_array();
            let e = (eval(&g, mat_vec(&r, w)) - eval(&f, w)).abs() / bound;
            worst_f = worst_f.max(e);
            worst_b = worst_b.max(basis_identity_error(&rot, &r, w));
        }
    }
    eprintln!(
        "invariance: function {worst_f:.2e} of S, basis identity {worst_b:.2e} of band scale"
    );
    assert!(worst_f <= 1e-13, "function invariance {worst_f:e}");
    assert!(worst_b <= 1e-13, "basis identity {worst_b:e}");
}

/// The identity, however it is given, yields exact identity blocks and leaves coefficients
/// bit-identical.
#[test]
fn identity_is_exact() {
    let i3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let rots = [
        ShRotation::identity(BANDS).unwrap(),
        ShRotation::new(BANDS, &i3).unwrap(),
        ShRotation::from_mat3(BANDS, &DMat3::IDENTITY).unwrap(),
        ShRotation::from_quat(BANDS, DQuat::IDENTITY).unwrap(),
        ShRotation::about_z(BANDS, 0.0).unwrap(),
    ];
    let mut rng = Rng::new(77);
    let f: Vec<f64> = (0..BANDS * BANDS).map(|_| rng.normal()).collect();
    for rot in &rots {
        for l in 0..BANDS {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            for i in 0..w {
                for j in 0..w {
                    assert_eq!(b[i * w + j], (i == j) as u8 as f64);
                }
            }
        }
        let mut g = vec![0.0; f.len()];
        rot.apply(&f, &mut g).unwrap();
        assert_eq!(g, f);
    }
}

/// The table-free z rotation, the z-rotation table and the evaluator oracle agree: `rotate_z`
/// vs `about_z` within 1e-14 (they compute `cos mα` differently), `about_z` satisfies the
/// basis identity within 1e-13 of the band scale.
#[test]
fn z_rotation_paths_agree() {
    let mut rng = Rng::new(88);
    let f: Vec<f64> = (0..BANDS * BANDS).map(|_| 2.0 * rng.f64() - 1.0).collect();
    for alpha in [0.3, -2.0, 3.0] {
        let rot = ShRotation::about_z(BANDS, alpha).unwrap();
        let (mut a, mut b) = (vec![0.0; f.len()], vec![0.0; f.len()]);
        rot.apply(&f, &mut a).unwrap();
        rotate_z(&f, alpha, &mut b).unwrap();
        let e = max_of(a.iter().zip(&b).map(|(x, y)| (x - y).abs()));
        assert!(e <= 1e-14, "alpha {alpha}: {e:e}");
        let r = rot.matrix();
        let e = basis_identity_error(&rot, &r, rng.normal_dir().to_array());
        assert!(e <= 1e-13, "alpha {alpha}: basis identity {e:e}");
    }
}

/// RGB and in-place variants give bit-identical results to `apply`; lower band counts work
/// with a higher-band rotation; the inverse undoes the rotation.
#[test]
fn variants_agree() {
    let mut rng = Rng::new(99);
    let rot = ShRotation::new(9, &random_rot(&mut rng)).unwrap();
    for bands in [1, 4, 9] {
        let n = bands * bands;
        let rgb: Vec<[f64; 3]> = (0..n)
            .map(|_| [rng.normal(), rng.normal(), rng.normal()])
            .collect();
        let mut out = vec![[0.0; 3]; n];
        rot.apply_rgb(&rgb, &mut out).unwrap();
        let mut inplace = rgb.clone();
        rot.apply_rgb_in_place(&mut inplace).unwrap();
        assert_eq!(inplace, out);
        for c in 0..3 {
            let ch: Vec<f64> = rgb.iter().map(|v| v[c]).collect();
            let mut o = vec![0.0; n];
            rot.apply(&ch, &mut o).unwrap();
            let mut ip = ch.clone();
            rot.apply_in_place(&mut ip).unwrap();
            assert_eq!(ip, o);
            for i in 0..n {
                assert_eq!(o[i], out[i][c]);
            }
            let mut back = vec![0.0; n];
            rot.inverse().apply(&o, &mut back).unwrap();
            assert!(back.iter().zip(&ch).all(|(a, b)| (a - b).abs() <= 1e-14));
        }
    }
}

/// Bad input is an error, never a panic or NaN.
#[test]
fn bad_input_is_an_error() {
    let i3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let bad = |r: [[f64; 3]; 3]| ShRotation::new(5, &r).is_err();
    assert!(
        bad([[1.001, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        "scaled"
    );
    assert!(
        bad([[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        "sheared"
    );
    assert!(
        bad([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]),
        "reflection"
    );
    assert!(bad([[0.0; 3]; 3]), "zero");
    assert!(
        bad([[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        "NaN"
    );
    assert!(
        bad([[f64::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        "inf"
    );
    assert!(matches!(ShRotation::new(0, &i3), Err(ShError::BadBands(0))));
    assert!(ShRotation::from_quat(5, DQuat::from_xyzw(0.0, 0.0, 0.0, 1.1)).is_err());
    assert!(ShRotation::from_quat(5, DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)).is_err());
    assert!(ShRotation::from_quat(5, DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0)).is_err());
    assert!(ShRotation::about_z(5, f64::NAN).is_err());
    assert!(ShRotation::about_z(0, 1.0).is_err());
    let rot = ShRotation::identity(3).unwrap();
    let mut out = [0.0; 9];
    assert!(
        rot.apply(&[0.0; 5], &mut out[..5]).is_err(),
        "not a square length"
    );
    assert!(
        rot.apply(&[0.0; 16], &mut [0.0; 16]).is_err(),
        "more bands than the rotation"
    );
    assert!(
        rot.apply(&[0.0; 9], &mut out[..4]).is_err(),
        "output length"
    );
    assert!(rot.apply_in_place(&mut []).is_err(), "empty");
    assert!(rot.try_band_matrix(3).is_none());
    assert!(rotate_z(&[0.0; 4], f64::INFINITY, &mut [0.0; 4]).is_err());
    assert!(rotate_z(&[0.0; 4], 1.0, &mut [0.0; 9]).is_err());
    // A rotation rounded through f32 (orthonormal to ~1e-7) is accepted and re-orthonormalised.
    let mut rng = Rng::new(5);
    let r32 = random_rot(&mut rng).map(|row| row.map(|v| v as f32 as f64));
    let rot = ShRotation::new(BANDS, &r32).unwrap();
    let m = rot.matrix();
    let ortho = max_of((0..3).flat_map(|i| {
        (0..3).map(move |j| {
            let d: f64 = (0..3).map(|k| m[k][i] * m[k][j]).sum();
            (d - (i == j) as u8 as f64).abs()
        })
    }));
    assert!(ortho <= 4e-16, "re-orthonormalised matrix: {ortho:e}");
    assert!(
        max_of(
            m.iter()
                .flatten()
                .zip(r32.iter().flatten())
                .map(|(a, b)| (a - b).abs())
        ) < 1e-6
    );
    assert!(max_of(ortho_errors(&rot)) <= 1e-13);
    // Loose enough for the f32-rounded matrix above (~1e-7), far below a 1e-3 scaling.
    const { assert!(ROTATION_TOLERANCE >= 1e-7 && ROTATION_TOLERANCE < 1e-3) };
}

/// Orthogonality across the whole range of the Euler angle β, which is where the Wigner-d
/// recursion's accuracy depends on the rotation: 40 rotations about y, including
/// β -> 0 and β -> π (whose |cos β| ≈ 1 needs the cancellation-free Legendre start, see
/// `legendre_q_table`), checked at the highest bands l = 99, 100 where errors are largest,
/// against the 1e-13 target.
#[test]
fn orthogonality_across_beta() {
    let mut betas: Vec<f64> = (1..32).map(|k| PI * k as f64 / 32.0).collect();
    betas.extend([
        1e-12,
        1e-6,
        1e-4,
        1e-2,
        PI - 1e-2,
        PI - 1e-4,
        PI - 1e-6,
        PI - 1e-12,
        PI,
    ]);
    let mut worst: f64 = 0.0;
    for beta in betas {
        let rot = ShRotation::new(BANDS, &axis_angle([0.0, 1.0, 0.0], beta)).unwrap();
        for l in [99, 100] {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            for i in 0..w {
                for j in 0..=i {
                    let d: f64 = (0..w).map(|k| b[i * w + k] * b[j * w + k]).sum();
                    let e = (d - (i == j) as u8 as f64).abs();
                    assert!(e <= 1e-13, "beta {beta}: l {l} ({i}, {j}) error {e:e}");
                    worst = worst.max(e);
                }
            }
        }
    }
    eprintln!("orthogonality across beta: worst {worst:.2e}");
}
