//! The one test RNG: SplitMix64 (Steele, Lea & Flood 2014). Tiny and deterministic: a seed gives
//! the same stream on every machine, so a test's inputs never change between runs.

use glam::{DQuat, DVec3, Vec3};

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, deterministic, good enough for test inputs.
#[derive(Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    pub fn f32(&mut self) -> f32 {
        self.f64() as f32
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.f64() * n as f64) as usize % n.max(1)
    }
    /// Uniform on the unit sphere.
    pub fn unit(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), r * phi.sin(), z).as_vec3()
    }
    /// Cosine-distributed about unit `n` (Malley: uniform disk lifted to the hemisphere).
    pub fn cosine(&mut self, n: Vec3) -> Vec3 {
        let (t, b) = n.as_dvec3().any_orthonormal_pair();
        let r = self.f64().sqrt();
        let phi = self.range(0.0, std::f64::consts::TAU);
        let (x, y) = (r * phi.cos(), r * phi.sin());
        let z = (1.0 - x * x - y * y).max(0.0).sqrt();
        (x * t + y * b + z * n.as_dvec3()).as_vec3()
    }
    /// Uniform barycentrics `(u, v)` on a triangle.
    pub fn barycentric(&mut self) -> (f32, f32) {
        let (a, b) = (self.f64(), self.f64());
        let s = a.sqrt();
        ((s * (1.0 - b)) as f32, (s * b) as f32)
    }
}

impl Rng {
    /// Uniform in [-1, 1).
    pub fn signed(&mut self) -> f64 {
        2.0 * self.f64() - 1.0
    }
    /// `n` values uniform in [-1, 1) (random coefficient vectors).
    pub fn signed_vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.signed()).collect()
    }
    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.f64();
        let v = self.f64();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    /// Uniform on the unit sphere, in f64.
    pub fn unit_f64(&mut self) -> DVec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

impl Rng {
    /// Uniform on the unit sphere as a normalised standard-normal vector (isotropic).
    pub fn normal_dir(&mut self) -> DVec3 {
        DVec3::new(self.normal(), self.normal(), self.normal()).normalize()
    }
    /// Haar-uniform rotation: a normalised standard-normal quaternion.
    pub fn rotation(&mut self) -> DQuat {
        DQuat::from_xyzw(self.normal(), self.normal(), self.normal(), self.normal()).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_stream() {
        // First outputs of SplitMix64 seeded with 0 (the reference implementation's values).
        let mut r = Rng::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn uniform_moments() {
        let mut r = Rng::new(7);
        let n = 100_000;
        let mean = (0..n).map(|_| r.f64()).sum::<f64>() / n as f64;
        // Standard error of the mean of U(0,1) is 1/sqrt(12 n) = 9.1e-4; 5 sigma.
        assert!((mean - 0.5).abs() < 4.6e-3, "{mean}");
        for _ in 0..1000 {
            assert!((r.unit_f64().length() - 1.0).abs() < 1e-12);
        }
    }
}

/// Knuth's MMIX 64-bit linear congruential generator (`x' = 6364136223846793005 x +
/// 1442695040888963407`). Weaker than [`Rng`]; kept for the inputs some tests' bounds were measured
/// on (prt-core `tests/sh_project.rs`), so that those inputs stay exactly what they were.
#[derive(Clone)]
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }
    /// Uniform in [0, 1): the top 53 bits.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
