//! The subcommands, one file each: its clap arguments and its `run`. A subcommand builds on the
//! libraries and on the binary's shared modules (`args`, `job`, `outputs`, `probe`, `draw`,
//! `log`, `error`), never on another subcommand.

pub mod bake;
pub mod bench;
pub mod converge;
pub mod demo;
pub mod merge;
pub mod plot;
pub mod project;
pub mod render;
pub mod view;
