//! The engine layouts against prtbake's CPU reconstruction: each engine's published evaluation
//! formula (three.js `SphericalHarmonics3.getAt` and `shGetIrradianceAt`, Unity's `ShadeSH9`,
//! transcribed in `prt_runtime::engines`) on the converted coefficients equals the radiance
//! `Σ L_i y_i(n)` (prt-core's basis) or the irradiance `Σ A_l L_lm y_lm(n)` (README: A_0 = π,
//! A_1 = 2π/3, A_2 = π/4) of the raw coefficients, at random directions for random light.

use prt_core::sh::eval_basis_f64;
use prt_runtime::engines::{
    mirror_x, threejs_get_at, threejs_irradiance_at, to_threejs, to_unity, unity_shade_sh9,
};
use prt_test_support::rng::Rng;
use std::f64::consts::PI;

fn random_light(rng: &mut Rng, n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| [0, 1, 2].map(|_| 2.0 * rng.f64() - 1.0))
        .collect()
}

fn random_dir(rng: &mut Rng) -> [f64; 3] {
    let v = rng.unit();
    let v = [v.x as f64, v.y as f64, v.z as f64];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / n)
}

fn radiance(l: &[[f64; 3]], n: [f64; 3]) -> [f64; 3] {
    let y = eval_basis_f64(3, n);
    std::array::from_fn(|c| (0..9).map(|i| l[i][c] * y[i]).sum())
}

fn irradiance(l: &[[f64; 3]], n: [f64; 3]) -> [f64; 3] {
    let y = eval_basis_f64(3, n);
    let a = [PI, 2.0 * PI / 3.0, PI / 4.0];
    std::array::from_fn(|c| (0..9usize).map(|i| a[i.isqrt()] * l[i][c] * y[i]).sum())
}

/// three.js's constants have 6 significant digits: relative 2e-6 per term, 9 terms of |L| <= 1,
/// |y| <= 1.1: within 3e-5 absolute.
#[test]
fn threejs_radiance_and_irradiance() {
    let mut rng = Rng::new(5);
    for _ in 0..50 {
        let l = random_light(&mut rng, 9);
        let c = to_threejs(&l).unwrap();
        for _ in 0..20 {
            let n = random_dir(&mut rng);
            let (have, want) = (threejs_get_at(&c, n), radiance(&l, n));
            let (hi, wi) = (threejs_irradiance_at(&c, n), irradiance(&l, n));
            for k in 0..3 {
                assert!(
                    (have[k] - want[k]).abs() < 3e-5,
                    "radiance {have:?} vs {want:?}"
                );
                assert!(
                    (hi[k] - wi[k]).abs() < 3e-5 * PI,
                    "irradiance {hi:?} vs {wi:?}"
                );
            }
        }
    }
}

/// `ShadeSH9(n) = E(n) / π` to rounding (the converter's constants are exact).
#[test]
fn unity_shade_sh9_is_irradiance_over_pi() {
    let mut rng = Rng::new(9);
    for _ in 0..50 {
        let l = random_light(&mut rng, 9);
        let u = to_unity(&l).unwrap();
        assert_eq!(u.sh_c[3], 1.0);
        for _ in 0..20 {
            let n = random_dir(&mut rng);
            let (have, want) = (unity_shade_sh9(&u, n), irradiance(&l, n));
            for k in 0..3 {
                assert!(
                    (have[k] - want[k] / PI).abs() < 1e-12,
                    "{have:?} vs {want:?}/π"
                );
            }
        }
    }
}

/// A white Lambertian point's unshadowed transfer is `A_l y_lm(n) / π` (README: the transfer
/// includes albedo/π), so `Σ T_i L_i` equals Unity's `ShadeSH9(n)` for albedo 1.
#[test]
fn unity_matches_the_dot_product_of_an_unshadowed_white_point() {
    let mut rng = Rng::new(21);
    let l = random_light(&mut rng, 9);
    let u = to_unity(&l).unwrap();
    for _ in 0..20 {
        let n = random_dir(&mut rng);
        let y = eval_basis_f64(3, n);
        let a = [PI, 2.0 * PI / 3.0, PI / 4.0];
        let t: Vec<f64> = (0..9usize).map(|i| a[i.isqrt()] * y[i] / PI).collect();
        let dot: [f64; 3] = std::array::from_fn(|c| (0..9).map(|i| t[i] * l[i][c]).sum());
        let s = unity_shade_sh9(&u, n);
        for k in 0..3 {
            assert!((dot[k] - s[k]).abs() < 1e-12);
        }
    }
}

/// Mirroring through x = 0 gives `g(n) = f(-n_x, n_y, n_z)` (4 bands, to rounding).
#[test]
fn mirror_x_reflects_the_function() {
    let mut rng = Rng::new(2);
    let l = random_light(&mut rng, 16);
    let g = mirror_x(&l);
    for _ in 0..50 {
        let n = random_dir(&mut rng);
        let (yn, ym) = (eval_basis_f64(4, n), eval_basis_f64(4, [-n[0], n[1], n[2]]));
        for c in 0..3 {
            let f: f64 = (0..16).map(|i| l[i][c] * ym[i]).sum();
            let h: f64 = (0..16).map(|i| g[i][c] * yn[i]).sum();
            assert!((f - h).abs() < 1e-12);
        }
    }
}

#[test]
fn engines_refuse_other_band_counts() {
    let l = vec![[1.0; 3]; 16];
    let e = to_threejs(&l).unwrap_err();
    assert!(e.0.contains("3 bands") && e.0.contains("16"), "{e}");
    assert!(to_unity(&l[..4]).unwrap_err().0.contains("3 bands"));
}
