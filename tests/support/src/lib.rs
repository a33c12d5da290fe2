//! Test support shared by the workspace's tests, benches and examples (never a dependency of a
//! library): the one deterministic RNG, the test geometry and, with the `cli` feature, the
//! helpers of the command-line tests ([`cli`]).
//!
//! A dev-dependency only. Keep it free of assertions about the code under test: it builds inputs
//! (the `cli` helpers check only that a run succeeded, or failed the way the test asked).

#[cfg(feature = "cli")]
pub mod cli;
pub mod mesh;
pub mod rng;
pub mod sum;

pub use rng::{Lcg, Rng};
pub use sum::compensated_sum;
