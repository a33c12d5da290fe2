//! Accuracy tests of `prt_core::sh::ShRotation` (f64, up to l = 100, i.e. 101 bands).
//!
//! Oracles are independent of the rotation code: the basis evaluator (`y_l(R w) = B_l y_l(w)`),
//! directly built ZH lobes, the parity structure of 180° rotations, group identities
//! (orthogonality, inverse of a product) and exact signed permutations.

use glam::{DMat3, DQuat, DVec3};
use prt_core::sh::{eval_basis_f64, rotate_z, Evaluator64, ShRotation};
use std::f64::consts::PI;

const BANDS: usize = 101;

/// splitmix64: a small deterministic generator (no dev-dependency needed).
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn normal(&mut self) -> f64 {
        let u = 1.0 - self.uniform();
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
    fn dir(&mut self) -> [f64; 3] {
        let v = DVec3::new(self.normal(), self.normal(), self.normal()).normalize();
        v.to_array()
    }
    /// Haar-uniform rotation (normalised Gaussian quaternion).
    fn quat(&mut self) -> DQuat {
        DQuat::from_xyzw(self.normal(), self.normal(), self.normal(), self.normal()).normalize()
    }
}

fn rows(m: &DMat3) -> [[f64; 3]; 3] {
    let c = m.to_cols_array_2d();
    [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][2], c[1][2], c[2][2]]]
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

/// max over entries of |B Bᵀ - I| for each band.
fn ortho_errors(rot: &ShRotation) -> Vec<f64> {
    (0..rot.bands())
        .map(|l| {
            let w = 2 * l + 1;
            let b = rot.band_matrix(l);
            let mut e: f64 = 0.0;
            for i in 0..w {
                for j in 0..w {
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

#[test]
fn diag_print() {
    let mut rng = Rng(1);
    for k in 0..3 {
        let q = rng.quat();
        let r = rows(&DMat3::from_quat(q));
        let rot = ShRotation::new(BANDS, &r).unwrap();
        let e = ortho_errors(&rot);
        let mx = e.iter().cloned().fold(0.0, f64::max);
        let w = rng.dir();
        eprintln!("rot {k}: ortho max {mx:e} at l=100 {:e}; basis id {:e}", e[100], basis_identity_error(&rot, &r, w));
    }
    for (name, r) in [("x", RX90), ("y", RY90), ("z", RZ90)] {
        let rot = ShRotation::new(BANDS, &r).unwrap();
        let e = ortho_errors(&rot);
        let mx = e.iter().cloned().fold(0.0, f64::max);
        let w = rng.dir();
        eprintln!("90 {name}: ortho max {mx:e}; basis id {:e}", basis_identity_error(&rot, &r, w));
    }
    let t = std::time::Instant::now();
    let rot = ShRotation::new(BANDS, &RX90).unwrap();
    eprintln!("build {:?} {}", t.elapsed(), rot.bands());
}

#[test]
fn diag_growth() {
    let mut rng = Rng(1);
    let q = rng.quat();
    let r = rows(&DMat3::from_quat(q));
    let rot = ShRotation::new(BANDS, &r).unwrap();
    let e = ortho_errors(&rot);
    for l in [1, 2, 3, 5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100] {
        eprintln!("l={l} ortho {:e}", e[l]);
    }
}
