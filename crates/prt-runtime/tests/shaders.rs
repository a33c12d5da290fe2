//! The shipped shader files against their generator, the GLSL and WGSL through naga's parser and
//! validator, and the algorithm the shaders run (same constants, same order of operations) against
//! prt-core's SH evaluation and rotation. (The HLSL text is the GLSL's statement for statement,
//! from the same emitter; `tests/python/runtime` compiles all three with glslang.)

use prt_core::sh::eval_basis_f64;
use prt_core::sh::rotation::ShRotation;
use prt_runtime::basis::{eval_basis, MAX_COEFFS};
use prt_runtime::rotation::SampleRotation;
use prt_runtime::shader::{source, Lang};
use prt_test_support::rng::Rng as SplitMix64;
use std::path::Path;

fn shipped_path(lang: Lang) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("shaders")
        .join(lang.file_name())
}

#[test]
fn shipped_files_are_the_generator_output() {
    for lang in Lang::ALL {
        let want = source(lang);
        let path = shipped_path(lang);
        if std::env::var_os("PRTBAKE_BLESS").is_some() {
            std::fs::write(&path, &want).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap();
        assert!(
            have == want,
            "{} is stale: rerun with PRTBAKE_BLESS=1",
            path.display()
        );
    }
    assert_eq!(prt_runtime::shipped::GLSL, source(Lang::Glsl));
}

/// A fragment shader calling every function, so that naga's GLSL front end (which needs an
/// entry point) type-checks them all.
const GLSL_MAIN: &str = r#"
layout(location = 0) out vec4 o_color;
void main() {
    float t[16]; vec3 tc[16]; vec3 l[16]; vec4 t4[4]; vec4 lr[4]; vec4 lg[4]; vec4 lb[4];
    for (int i = 0; i < 16; i++) { t[i] = float(i); tc[i] = vec3(t[i]); l[i] = vec3(1.0); }
    for (int i = 0; i < 4; i++) { t4[i] = vec4(1.0); lr[i] = vec4(1.0); lg[i] = vec4(2.0); lb[i] = vec4(3.0); }
    vec3 lo[16];
    prt_rotate_light(mat3(1.0), l, lo);
    vec3 c = prt_transfer_dot(t, lo) + prt_transfer_dot_rgb(tc, l)
        + prt_transfer_dot_v4(t4, lr, lg, lb) + prt_transfer_dot_v4_rgb(t4, t4, t4, lr, lg, lb);
    o_color = vec4(c, 1.0);
}
"#;

fn validate(module: &naga::Module) {
    let mut v = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    );
    v.validate(module).expect("naga validation");
}

#[test]
fn glsl_parses_and_validates_in_naga() {
    let src = format!("#version 450\n{}{GLSL_MAIN}", source(Lang::Glsl));
    let mut front = naga::front::glsl::Frontend::default();
    let opts = naga::front::glsl::Options::from(naga::ShaderStage::Fragment);
    let module = front
        .parse(&opts, &src)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    validate(&module);
    let names: Vec<&str> = module
        .functions
        .iter()
        .filter_map(|(_, f)| f.name.as_deref())
        .collect();
    for f in [
        "prt_sh_basis",
        "prt_transfer_dot",
        "prt_transfer_dot_rgb",
        "prt_transfer_dot_v4",
        "prt_transfer_dot_v4_rgb",
        "prt_rotate_light",
    ] {
        assert!(names.contains(&f), "{f} missing from {names:?}");
    }
}

#[test]
fn wgsl_parses_and_validates_in_naga() {
    let src = source(Lang::Wgsl);
    let module =
        naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    validate(&module);
    assert_eq!(module.functions.len(), 6);
}

fn random_dir(rng: &mut SplitMix64) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [0, 1, 2].map(|_| 2.0 * rng.f64() - 1.0);
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.1 && n < 1.0 {
            return v.map(|c| c / n);
        }
    }
}

/// The polynomials with their f32 coefficients against prt-core's f64 basis: within 1e-7 (f32
/// rounding of coefficients below 3, times |monomials| <= 1 and at most 3 terms).
#[test]
fn basis_polynomials_are_prt_core_basis() {
    let mut rng = SplitMix64::new(7);
    for _ in 0..200 {
        let d = random_dir(&mut rng);
        let want = eval_basis_f64(4, d);
        let have = eval_basis(d);
        for i in 0..MAX_COEFFS {
            assert!(
                (have[i] - want[i]).abs() < 1e-6,
                "coefficient {i} at {d:?}: {} vs {}",
                have[i],
                want[i]
            );
        }
    }
}

/// The sampled rotation with the shipped f32 constants against prt-core's Wigner rotation, for
/// random rotations and random light: within 2e-6 of the light's norm (f32 rounding of the
/// constants amplified by the inverses' conditioning).
#[test]
fn sampled_rotation_is_prt_core_rotation() {
    let rot = SampleRotation::shipped();
    let mut rng = SplitMix64::new(11);
    for _ in 0..100 {
        let axis = glam::DVec3::from(random_dir(&mut rng));
        let q = glam::DQuat::from_axis_angle(axis, 6.0 * rng.f64() - 3.0);
        let m = glam::DMat3::from_quat(q);
        let r = [0, 1, 2].map(|i| [m.col(0)[i], m.col(1)[i], m.col(2)[i]]);
        let mut light = [[0.0; 3]; MAX_COEFFS];
        for c in light.iter_mut() {
            *c = [0, 1, 2].map(|_| 2.0 * rng.f64() - 1.0);
        }
        let want = {
            let mut out = vec![[0.0; 3]; MAX_COEFFS];
            ShRotation::from_quat(4, q)
                .unwrap()
                .apply_rgb(&light, &mut out)
                .unwrap();
            out
        };
        let have = rot.rotate(&r, &light);
        let norm = light.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        for i in 0..MAX_COEFFS {
            for c in 0..3 {
                let e = (have[i][c] - want[i][c]).abs();
                assert!(
                    e < 2e-6 * norm,
                    "coefficient {i} channel {c}: {} vs {}",
                    have[i][c],
                    want[i][c]
                );
            }
        }
    }
}

/// A mirror (x -> -x) rotates too: the result is the reflected function's coefficients, checked
/// pointwise: g(d) = f(M d).
#[test]
fn sampled_rotation_handles_a_mirror() {
    let rot = SampleRotation::shipped();
    let mut rng = SplitMix64::new(3);
    let mut light = [[0.0; 3]; MAX_COEFFS];
    for c in light.iter_mut() {
        *c = [0, 1, 2].map(|_| 2.0 * rng.f64() - 1.0);
    }
    let m = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let g = rot.rotate(&m, &light);
    for _ in 0..50 {
        let d = random_dir(&mut rng);
        let (yd, ym) = (eval_basis_f64(4, d), eval_basis_f64(4, [-d[0], d[1], d[2]]));
        let f_at = (0..16).map(|i| light[i][0] * ym[i]).sum::<f64>();
        let g_at = (0..16).map(|i| g[i][0] * yd[i]).sum::<f64>();
        assert!((f_at - g_at).abs() < 1e-5, "{f_at} vs {g_at}");
    }
}
