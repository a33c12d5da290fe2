//! Scenes and transfer integrals with closed forms: the oracles of the bake's tests.

pub mod scenes;
pub mod transfer;
