//! Test support shared by the workspace's tests, benches and examples (never a dependency of a
//! library): the one deterministic RNG and the test geometry.
//!
//! A dev-dependency only. Keep it free of assertions about the code under test: it builds inputs.

pub mod mesh;
pub mod rng;

pub use rng::Rng;
