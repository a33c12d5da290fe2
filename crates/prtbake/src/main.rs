//! `prtbake`: the pipeline step. Subcommands: `project` (SH projection of a light probe), `bake`
//! (per-vertex transfer of a mesh), `render` (relit previews of a bake), `view` (the
//! bake relit in a browser page), `plot` (pictures of the SH kernel and basis), `demo` (the main
//! job on embedded defaults).
//!
//! This file is the command line only: the top-level flags, the subcommand table, the dispatch,
//! exit codes and the interrupt handler. Each subcommand lives in [`cmd`] and builds on the
//! libraries, the shared flags ([`args`]), bake preparation ([`job`]), the bake outputs
//! ([`outputs`]), probe reading ([`probe`]) and pictures ([`draw`]); no subcommand calls another.
#![forbid(unsafe_code)]

mod cmd;
mod draw;
mod view_args;

// The shared modules live in the library (`lib.rs`); imported here so that `crate::args` & co.
// name them for the subcommands.
use prtbake::{args, baked, error, job, log, outputs, probe, shard};

use clap::{Parser, Subcommand};
use error::{exit, CliError};
use std::ffi::OsString;

#[derive(Parser)]
#[command(
    name = "prtbake",
    version,
    about = "Bake spherical-harmonic lighting and precomputed radiance transfer",
    long_about = "Bake spherical-harmonic lighting and precomputed radiance transfer.\n\n\
        SH convention: real orthonormal with Condon-Shortley phase, index l(l+1)+m, z polar axis.\n\
        Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data,\n\
        5 output not writable, 130 interrupted (SIGINT/SIGTERM; no partial output is left).\n\
        Logs go to stderr: text, or one JSON object per line with --json; --quiet keeps errors only.",
    after_help = EXIT_CODES
)]
struct Cli {
    /// Log one JSON object per line on stderr ({"level","event","message",...}); for `project`,
    /// also print the coefficients as JSON on stdout.
    #[arg(long, global = true)]
    json: bool,
    /// Print nothing on stderr but errors (results on stdout are still printed).
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    cmd: Cmd,
}

/// The exit-code table every `--help` ends with.
pub const EXIT_CODES: &str =
    "Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, \
    4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left).";

#[derive(Subcommand)]
enum Cmd {
    Project(cmd::project::ProjectArgs),
    Bake(args::BakeArgs),
    Merge(cmd::merge::MergeArgs),
    Plot(cmd::plot::PlotArgs),
    Converge(cmd::converge::ConvergeArgs),
    BenchBake(cmd::bench::BenchArgs),
    Demo(cmd::demo::DemoArgs),
    Render(cmd::render::RenderArgs),
    View(cmd::view::ViewArgs),
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are "errors" that exit 0; usage errors are logged as JSON
            // under --json too (the flag is looked for by hand: parsing failed).
            let json = std::env::args_os()
                .skip(1)
                .take_while(|a| a != "--")
                .any(|a| a == "--json");
            if json && e.use_stderr() {
                let text = e.to_string();
                let msg = text
                    .lines()
                    .next()
                    .unwrap_or("bad command line")
                    .trim_start_matches("error: ");
                log::init(true, false);
                log::error(msg, exit::USAGE, None);
                std::process::exit(exit::USAGE);
            }
            e.exit()
        }
    };
    log::init(cli.json, cli.quiet);
    install_interrupt_handler();
    // Decoder panics that prt_io::guarded reports as input errors print nothing.
    prt_io::install_quiet_panic_hook();
    // A panic is a bug: exit 1 with a message rather than Rust's 101.
    let res = std::panic::catch_unwind(|| run(cli.cmd)).unwrap_or_else(|p| {
        let why = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned());
        Err(CliError::Internal(format!(
            "unexpected failure ({}); please report",
            why.unwrap_or_default()
        )))
    });
    match res {
        Ok(()) => std::process::exit(exit::OK),
        Err(e) => {
            log::error(&e.to_string(), e.exit_code(), e.file());
            std::process::exit(e.exit_code());
        }
    }
}

/// SIGINT (Ctrl-C), SIGTERM (Slurm's scancel and time limit) and SIGHUP: remove the temporary
/// files of writes in progress, block any further rename, and exit 130, so that an interrupted
/// run leaves neither a partial output nor a temporary file, and existing outputs unchanged.
fn install_interrupt_handler() {
    let r = ctrlc::set_handler(|| {
        // Hold stderr until the process is gone: no log line of the bake's threads (the plan's
        // memory line, a progress line) can follow the `interrupted` line, which stays the last.
        std::mem::forget(std::io::stderr().lock());
        let (aborted, lock) = prt_io::output::abort_in_flight();
        // The registry stays locked until the process is gone: no output can appear after this.
        std::mem::forget(lock);
        // A commit waits for the lock, so outputs are either all in place or none of this run's.
        let msg = if aborted.commits > 0 {
            "interrupted: the outputs written before the signal are whole and stay, nothing partial left"
        } else {
            "interrupted: no output written, earlier files unchanged"
        };
        if log::json() {
            eprintln!(
                "{}",
                log::line(
                    "error",
                    "interrupted",
                    msg,
                    serde_json::json!({
                        "exit_code": exit::INTERRUPTED,
                        "removed": aborted.removed,
                        "commits": aborted.commits,
                    })
                )
            );
        } else {
            eprintln!("prtbake: {msg}");
        }
        std::process::exit(exit::INTERRUPTED);
    });
    if let Err(e) = r {
        log::warning(
            std::path::Path::new("prtbake"),
            &format!("cannot install the interrupt handler: {e}"),
        );
    }
}

/// Runs one subcommand.
fn run(cmd: Cmd) -> Result<(), CliError> {
    match cmd {
        Cmd::Project(a) => cmd::project::run(&a),
        Cmd::Bake(a) => cmd::bake::run(&a),
        Cmd::Merge(a) => cmd::merge::run(&a),
        Cmd::Plot(a) => cmd::plot::run(&a),
        Cmd::Converge(a) => cmd::converge::run(&a),
        Cmd::BenchBake(a) => cmd::bench::run(&a),
        Cmd::Demo(a) => demo(&a),
        Cmd::Render(a) => cmd::render::run(&a),
        Cmd::View(a) => cmd::view::run(&a),
    }
}

/// `prtbake demo`: runs the command lines [`cmd::demo::steps`] returns, each parsed and run as
/// if typed (so a step is exactly what a user would rerun by hand).
fn demo(a: &cmd::demo::DemoArgs) -> Result<(), CliError> {
    for step in cmd::demo::steps(a)? {
        let shown: Vec<String> = step
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        log::info(&format!("\n$ prtbake {}", shown.join(" ")));
        let cli = Cli::try_parse_from(std::iter::once(OsString::from("prtbake")).chain(step))
            .map_err(|e| CliError::Internal(format!("demo step does not parse: {e}")))?;
        run(cli.cmd)?;
    }
    cmd::demo::summary(a);
    Ok(())
}
