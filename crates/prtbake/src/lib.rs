//! The pipeline step as a library: what `prtbake bake` and the other subcommands share, so that
//! the command line (`main.rs`, `cmd/`) and the Python module (`crates/prtbake-py`) run one
//! implementation. The flags ([`args`], parsed with clap by both), bake preparation ([`job`]),
//! the bake itself ([`session`]), its outputs ([`outputs`]), probe reading ([`probe`]), logs
//! ([`log`]) and the error kinds with their exit codes ([`error`]).
#![forbid(unsafe_code)]

pub mod args;
pub mod baked;
pub mod error;
pub mod fault;
pub mod job;
pub mod log;
pub mod outputs;
pub mod probe;
pub mod session;
pub mod shard;
pub mod texture_memory;
