//! A probe's SH (prtbake's raw layout: RGB radiance coefficients `L_lm` at `l(l+1)+m`, real
//! orthonormal basis with the Condon-Shortley phase, asset space) in the layouts engines take,
//! and the engines' own published evaluation formulas (for the tests and docs/runtime.md):
//!
//! - **three.js** `SphericalHarmonics3.coefficients` (9 `Vector3`, what `LightProbe.sh` holds):
//!   the same radiance coefficients in the same order, but three.js's basis has no
//!   Condon-Shortley phase (`getBasisAt`: `0.488603 * y`, `+x`, `1.092548 * y z`, `x z`), so
//!   the odd-`m` coefficients 1, 3, 5, 7 change sign. Its shader (`shGetIrradianceAt`) applies
//!   the cosine convolution itself: pass radiance, not irradiance.
//! - **Unity** `unity_SHAr/Ag/Ab`, `unity_SHBr/Bg/Bb`, `unity_SHC` (what `ShadeSH9` reads): the
//!   irradiance convolution `A_l` (π, 2π/3, π/4), the division by π of the Lambert BRDF and the
//!   basis constants are folded into the polynomial coefficients, so `ShadeSH9(n) = E(n)/π`,
//!   the exit radiance of a white Lambertian surface; 3 bands only.
//! - **raw**: prtbake's coefficients as they are (the light inputs of the MaterialX library, the
//!   shader functions and `sum_i T_i L_i`).
//!
//! Frames: the coefficients are functions of the direction's asset-space `x, y, z`, whatever
//! the up axis; an engine that keeps the asset's coordinates (three.js's glTF/USD loaders) takes
//! them as they are. Unity's importers turn a right-handed asset left-handed by negating x:
//! apply [`mirror_x`] first.

/// Bands of three.js `SphericalHarmonics3` and of Unity's L2 SH.
pub const ENGINE_BANDS: usize = 3;

/// An error converting coefficients: the message names the problem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConvertError(pub String);

impl std::fmt::Display for ConvertError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConvertError {}

/// The 9 coefficients of a 3-band light, or an error for another count.
fn three_bands<'a>(light: &'a [[f64; 3]], target: &str) -> Result<&'a [[f64; 3]], ConvertError> {
    if light.len() != ENGINE_BANDS * ENGINE_BANDS {
        return Err(ConvertError(format!(
            "{target} takes 3 bands (9 coefficients), the light has {}: project with --bands 3",
            light.len()
        )));
    }
    Ok(light)
}

/// Sign of coefficient `i` between prtbake's basis and one without the Condon-Shortley phase.
fn condon_shortley_sign(i: usize) -> f64 {
    let l = i.isqrt() as i64;
    let m = i as i64 - l * (l + 1);
    if m % 2 == 0 {
        1.0
    } else {
        -1.0
    }
}

/// three.js `SphericalHarmonics3.coefficients` (module docs).
pub fn to_threejs(light: &[[f64; 3]]) -> Result<[[f64; 3]; 9], ConvertError> {
    let l = three_bands(light, "three.js SphericalHarmonics3")?;
    Ok(std::array::from_fn(|i| {
        l[i].map(|c| c * condon_shortley_sign(i))
    }))
}

/// Unity's `ShadeSH9` constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitySh {
    /// `unity_SHAr`, `unity_SHAg`, `unity_SHAb`: (x, y, z, constant) per colour channel.
    pub sh_a: [[f64; 4]; 3],
    /// `unity_SHBr`, `unity_SHBg`, `unity_SHBb`: the (xy, yz, zz, zx) coefficients.
    pub sh_b: [[f64; 4]; 3],
    /// `unity_SHC`: the `x² - y²` coefficient per channel, w = 1.
    pub sh_c: [f64; 4],
}

/// Unity's `SHAr..SHC` from a 3-band light (module docs): `p_i = L_i A_l c_i / π` with `c_i`
/// the basis function's constant and sign, then Unity's packing (the `3z² - 1` term split into
/// `zz` and the constant).
pub fn to_unity(light: &[[f64; 3]]) -> Result<UnitySh, ConvertError> {
    use std::f64::consts::PI;
    let l = three_bands(light, "Unity SHAr..SHC")?;
    let sqrt_pi = PI.sqrt();
    let c0 = 0.5 / sqrt_pi;
    let c1 = (3.0f64).sqrt() / (2.0 * sqrt_pi);
    let c2 = (15.0f64).sqrt() / (2.0 * sqrt_pi);
    let c20 = (5.0f64).sqrt() / (4.0 * sqrt_pi);
    let c22 = (15.0f64).sqrt() / (4.0 * sqrt_pi);
    // Polynomial coefficient per basis function (sign of the CS phase included), times A_l / π.
    let (a0, a1, a2) = (1.0, 2.0 / 3.0, 0.25);
    let k = [
        c0 * a0,
        -c1 * a1,
        c1 * a1,
        -c1 * a1,
        c2 * a2,
        -c2 * a2,
        c20 * a2,
        -c2 * a2,
        c22 * a2,
    ];
    let p = |c: usize, i: usize| l[i][c] * k[i];
    let sh_a = std::array::from_fn(|c| [p(c, 3), p(c, 1), p(c, 2), p(c, 0) - p(c, 6)]);
    let sh_b = std::array::from_fn(|c| [p(c, 4), p(c, 5), 3.0 * p(c, 6), p(c, 7)]);
    let sh_c = [p(0, 8), p(1, 8), p(2, 8), 1.0];
    Ok(UnitySh { sh_a, sh_b, sh_c })
}

/// The light mirrored through the plane x = 0, `g(w) = f(M w)` with `M = diag(-1, 1, 1)`: the
/// coefficient of `(l, m)` changes sign when its function is odd in x (`m > 0` odd, `m < 0`
/// even).
pub fn mirror_x(light: &[[f64; 3]]) -> Vec<[f64; 3]> {
    light
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let l = i.isqrt() as i64;
            let m = i as i64 - l * (l + 1);
            let odd_in_x = (m > 0 && m % 2 == 1) || (m < 0 && m % 2 == 0);
            if odd_in_x {
                c.map(|x| -x)
            } else {
                *c
            }
        })
        .collect()
}

/// Unity's `ShadeSH9(float4(n, 1))` (UnityCG.cginc: `SHEvalLinearL0L1` + `SHEvalLinearL2`).
pub fn unity_shade_sh9(sh: &UnitySh, n: [f64; 3]) -> [f64; 3] {
    let n4 = [n[0], n[1], n[2], 1.0];
    let vb = [n[0] * n[1], n[1] * n[2], n[2] * n[2], n[2] * n[0]];
    let vc = n[0] * n[0] - n[1] * n[1];
    let dot = |a: &[f64; 4], b: &[f64; 4]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    std::array::from_fn(|c| dot(&sh.sh_a[c], &n4) + dot(&sh.sh_b[c], &vb) + sh.sh_c[c] * vc)
}

/// three.js `SphericalHarmonics3.getAt(normal)`: the radiance in direction `n`.
pub fn threejs_get_at(c: &[[f64; 3]; 9], n: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = n;
    let w = [
        0.282095,
        0.488603 * y,
        0.488603 * z,
        0.488603 * x,
        1.092548 * (x * y),
        1.092548 * (y * z),
        0.315392 * (3.0 * z * z - 1.0),
        1.092548 * (x * z),
        0.546274 * (x * x - y * y),
    ];
    std::array::from_fn(|ch| (0..9).map(|i| c[i][ch] * w[i]).sum())
}

/// three.js `shGetIrradianceAt(normal, coefficients)` (lights_pars_begin.glsl.js): the
/// irradiance at normal `n`, which three.js then multiplies by `BRDF_Lambert` (albedo / π).
pub fn threejs_irradiance_at(c: &[[f64; 3]; 9], n: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = n;
    let w = [
        0.886227,
        2.0 * 0.511664 * y,
        2.0 * 0.511664 * z,
        2.0 * 0.511664 * x,
        2.0 * 0.429043 * x * y,
        2.0 * 0.429043 * y * z,
        0.743125 * z * z - 0.247708,
        2.0 * 0.429043 * x * z,
        0.429043 * (x * x - y * y),
    ];
    std::array::from_fn(|ch| (0..9).map(|i| c[i][ch] * w[i]).sum())
}
