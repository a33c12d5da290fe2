//! Deterministic low-discrepancy hemisphere samples.
//!
//! Points are the first two dimensions of the Sobol sequence (van der Corput and the
//! Pascal-matrix dimension), Owen-scrambled with the hash-based nested uniform scramble of Burley,
//! "Practical Hash-based Owen Scrambling", JCGT 9(4), 2020. Each bake point and each *replicate*
//! gets independent scramble seeds from a hash of `(seed, point id, replicate, stream)`, so
//! - the samples of a point depend only on those numbers: the bake is bit-identical whatever the
//!   thread count or scheduling;
//! - the replicates are independent randomised QMC estimates, and their spread gives an honest
//!   standard error (Owen 1997: a scrambled net's estimate is unbiased; the variance across
//!   independent scrambles estimates its variance, which the spread within one net would not);
//! - the first `2^k` points of each replicate form a (0, k, 2)-net, so doubling the count in the
//!   adaptive mode keeps the stratification.
//!
//! The unit square maps to the hemisphere around +z by the concentric disk map (Shirley & Chiu
//! 1997, which keeps the strata compact) followed by Malley's method (lift the disk point to
//! `z = sqrt(1 - r²)`): the directions have density `cos θ / π`. [`uniform_hemisphere`] gives
//! density `1 / 2π` for the glossy matrices.

pub(crate) mod replicates;
mod streams;

pub use streams::Stream;

use glam::DVec3;

/// 64-bit finaliser of SplitMix64 (Steele, Lea & Flood 2014): a well-mixed hash of one word.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Scramble seeds of one `(seed, point, replicate, stream)`: one 32-bit seed per dimension.
#[inline]
pub fn scramble_seeds(seed: u64, point: u32, replicate: u32, stream: Stream) -> [u32; 2] {
    let h = mix64(
        mix64(mix64(seed ^ 0x9e37_79b9_7f4a_7c15) ^ point as u64)
            ^ ((replicate as u64) << 32 | stream as u64),
    );
    [h as u32, (h >> 32) as u32]
}

/// Laine-Karras style permutation with Burley's improved constants (JCGT 2020, listing 2): a
/// bijection where bit `b` of the output depends only on bits `0..=b` of the input.
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of a 32-bit fixed-point coordinate (JCGT 2020, listing 3).
#[inline]
pub fn owen_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// Sobol dimension 1 is linear over GF(2) in the bits of the index: `y(i) = XOR_k [bit k] v_k`
/// with `v_0 = 2^31`, `v_k = v_{k-1} ^ (v_{k-1} >> 1)` (primitive polynomial `x + 1`). Tabulated
/// per index byte, so a point costs four lookups instead of a loop over its bits.
const SOBOL1_TABLES: [[u32; 256]; 4] = {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut k = 1;
    while k < 32 {
        v[k] = v[k - 1] ^ (v[k - 1] >> 1);
        k += 1;
    }
    let mut t = [[0u32; 256]; 4];
    let mut byte = 0;
    while byte < 4 {
        let mut x = 0;
        while x < 256 {
            let mut y = 0u32;
            let mut b = 0;
            while b < 8 {
                if x & (1 << b) != 0 {
                    y ^= v[8 * byte + b];
                }
                b += 1;
            }
            t[byte][x] = y;
            x += 1;
        }
        byte += 1;
    }
    t
};

/// Sobol point `i` in 32-bit fixed point, dimensions 0 (van der Corput: the bit-reversed index)
/// and 1 (tabulated, see `SOBOL1_TABLES`).
#[inline]
pub fn sobol2(i: u32) -> [u32; 2] {
    let t = &SOBOL1_TABLES;
    let y = t[0][(i & 255) as usize]
        ^ t[1][((i >> 8) & 255) as usize]
        ^ t[2][((i >> 16) & 255) as usize]
        ^ t[3][(i >> 24) as usize];
    [i.reverse_bits(), y]
}

/// Owen-scrambled Sobol point `i` in `[0, 1)²` with the given per-dimension seeds.
#[inline]
pub fn scrambled_point(i: u32, seeds: [u32; 2]) -> [f64; 2] {
    let [x, y] = sobol2(i);
    // 2^-32 keeps every value strictly below 1.
    let s = 1.0 / 4_294_967_296.0;
    [
        (owen_scramble(x, seeds[0]) as f64 + 0.5) * s,
        (owen_scramble(y, seeds[1]) as f64 + 0.5) * s,
    ]
}

/// How the unit-square points of a replicate are generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// Owen-scrambled Sobol (randomised QMC; the default).
    #[default]
    Sobol,
    /// Independent uniform points from a hash of the index (plain Monte Carlo), the baseline the
    /// convergence study compares against.
    Random,
}

impl Strategy {
    /// Point `i` of the replicate with `seeds`.
    #[inline]
    pub fn point(self, i: u32, seeds: [u32; 2]) -> [f64; 2] {
        match self {
            Strategy::Sobol => scrambled_point(i, seeds),
            Strategy::Random => {
                let h = mix64(((seeds[1] as u64) << 32 | seeds[0] as u64) ^ mix64(i as u64 + 1));
                let s = 1.0 / 4_294_967_296.0;
                [
                    ((h as u32) as f64 + 0.5) * s,
                    (((h >> 32) as u32) as f64 + 0.5) * s,
                ]
            }
        }
    }

    /// Name for plans and tables.
    pub fn describe(self) -> &'static str {
        match self {
            Strategy::Sobol => "Owen-scrambled Sobol (Burley 2020)",
            Strategy::Random => "independent uniform random (Monte Carlo)",
        }
    }
}

/// Concentric map of `[0,1)²` onto the unit disk (Shirley & Chiu 1997).
#[inline]
pub fn concentric_disk(u: [f64; 2]) -> [f64; 2] {
    let a = 2.0 * u[0] - 1.0;
    let b = 2.0 * u[1] - 1.0;
    if a == 0.0 && b == 0.0 {
        return [0.0, 0.0];
    }
    let q = std::f64::consts::FRAC_PI_4;
    // φ = q b/a, or π/2 - q a/b: both reduce to sin/cos of an angle in [-π/4, π/4].
    if a.abs() > b.abs() {
        let (s, c) = sincos_quarter(q * (b / a));
        [a * c, a * s]
    } else {
        let (s, c) = sincos_quarter(q * (a / b));
        [b * s, b * c]
    }
}

/// `(sin x, cos x)` for `|x| <= π/4` by Taylor polynomials to degree 17 / 18: the truncation
/// error is below `(π/4)^19 / 19! ≈ 1e-18`, so the result is within an ulp or two of libm's at a
/// fraction of the cost (this is on the bake's per-sample path).
#[inline(always)]
fn sincos_quarter(x: f64) -> (f64, f64) {
    let x2 = x * x;
    // Coefficients (-1)^k / (2k+1)! and (-1)^k / (2k)!.
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5040.0
                        + x2 * (1.0 / 362880.0
                            + x2 * (-1.0 / 39916800.0
                                + x2 * (1.0 / 6227020800.0
                                    + x2 * (-1.0 / 1307674368000.0
                                        + x2 * (1.0 / 355687428096000.0)))))))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40320.0
                        + x2 * (-1.0 / 3628800.0
                            + x2 * (1.0 / 479001600.0
                                + x2 * (-1.0 / 87178291200.0
                                    + x2 * (1.0 / 20922789888000.0
                                        + x2 * (-1.0 / 6402373705728000.0)))))))));
    (s, c)
}

/// Cosine-weighted direction around +z (density `cos θ / π`), by Malley's method.
#[inline]
pub fn cosine_hemisphere(u: [f64; 2]) -> DVec3 {
    let [x, y] = concentric_disk(u);
    let z = (1.0 - x * x - y * y).max(0.0).sqrt();
    DVec3::new(x, y, z)
}

/// Uniform direction on the hemisphere around +z (density `1 / 2π`).
#[inline]
pub fn uniform_hemisphere(u: [f64; 2]) -> DVec3 {
    let z = u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * std::f64::consts::PI * u[1];
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_first_points_are_a_net() {
        // The first 2^k points of (scrambled) Sobol 2D put exactly one point in each
        // elementary interval of shape 2^-a x 2^-(k-a).
        for seeds in [[0u32, 0u32], scramble_seeds(7, 3, 1, Stream::Diffuse)] {
            let k = 6;
            let n = 1u32 << k;
            for a in 0..=k {
                let mut seen = vec![0u32; n as usize];
                for i in 0..n {
                    let p = scrambled_point(i, seeds);
                    let cx = (p[0] * (1u32 << a) as f64) as u32;
                    let cy = (p[1] * (1u32 << (k - a)) as f64) as u32;
                    seen[(cx * (1 << (k - a)) + cy) as usize] += 1;
                }
                assert!(seen.iter().all(|&c| c == 1), "a = {a}, seeds {seeds:?}");
            }
        }
    }

    #[test]
    fn cosine_directions_have_the_right_moments() {
        // E[z] = 2/3 and E[z^2] = 1/2 under cos/pi; a 4096-point scrambled net integrates these
        // smooth functions to well below 1e-4.
        let seeds = scramble_seeds(1, 2, 3, Stream::Diffuse);
        let n = 4096;
        let (mut m1, mut m2, mut mx) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let d = cosine_hemisphere(scrambled_point(i, seeds));
            assert!((d.length() - 1.0).abs() < 1e-14 && d.z >= 0.0);
            m1 += d.z;
            m2 += d.z * d.z;
            mx += d.x;
        }
        let n = n as f64;
        assert!((m1 / n - 2.0 / 3.0).abs() < 1e-4, "{}", m1 / n);
        assert!((m2 / n - 0.5).abs() < 1e-4, "{}", m2 / n);
        assert!((mx / n).abs() < 1e-4);
    }

    #[test]
    fn fast_sincos_and_sobol_table() {
        for k in -1000..=1000 {
            let x = std::f64::consts::FRAC_PI_4 * k as f64 / 1000.0;
            let (s, c) = sincos_quarter(x);
            assert!(
                (s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16,
                "x = {x}"
            );
        }
        // The table agrees with the bit loop.
        for i in (0..1u32 << 20).step_by(977).chain([u32::MAX, 1 << 31]) {
            let (mut j, mut y, mut v) = (i, 0u32, 1u32 << 31);
            while j != 0 {
                if j & 1 != 0 {
                    y ^= v;
                }
                j >>= 1;
                v ^= v >> 1;
            }
            assert_eq!(sobol2(i)[1], y, "i = {i}");
        }
    }

    /// The bake's tangent frame is glam's `any_orthonormal_pair` (Duff et al., "Building an
    /// Orthonormal Basis, Revisited", JCGT 6(1), 2017): the samples' directions depend on it
    /// being orthonormal and right-handed, `t × b = n`.
    #[test]
    fn frame_is_orthonormal() {
        for n in [
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(0.3, -0.4, 0.2).normalize(),
            DVec3::new(1e-9, 0.0, -1.0).normalize(),
        ] {
            let (t, b) = n.any_orthonormal_pair();
            for (x, y) in [(t, b), (t, n), (b, n)] {
                assert!(x.dot(y).abs() < 1e-14);
            }
            assert!((t.length() - 1.0).abs() < 1e-14 && (b.length() - 1.0).abs() < 1e-14);
            assert!((t.cross(b) - n).length() < 1e-14, "right-handed");
        }
    }
}
