//! `prtbake`: the pipeline step. Subcommands: `project` (SH projection of a light probe), `bake`
//! (per-vertex transfer of a mesh), `render` (relit previews of a bake), `plot` (pictures of the SH kernel and basis), `demo` (the main
//! job on embedded defaults).

mod bake;
mod bench;
mod converge;
mod demo;
mod error;
mod images;
mod merge;
mod plot;
mod project;
mod render;
mod render_scene;
mod render_view;
mod scene;
mod shard;

use clap::{Parser, Subcommand};
use error::{exit, CliError};

#[derive(Parser)]
#[command(
    name = "prtbake",
    version,
    about = "Bake spherical-harmonic lighting and precomputed radiance transfer",
    long_about = "Bake spherical-harmonic lighting and precomputed radiance transfer.\n\n\
        SH convention: real orthonormal with Condon-Shortley phase, index l(l+1)+m, z polar axis.\n\
        Exit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data,\n\
        5 output not writable."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    Project(project::ProjectArgs),
    Bake(bake::BakeArgs),
    Merge(merge::MergeArgs),
    Plot(plot::PlotArgs),
    Converge(converge::ConvergeArgs),
    BenchBake(bench::BenchArgs),
    Demo(demo::DemoArgs),
    Render(render::RenderArgs),
}

fn main() {
    let cli = Cli::parse();
    let res = run(cli.cmd);
    match res {
        Ok(()) => std::process::exit(exit::OK),
        Err(e) => {
            eprintln!("prtbake: error: {e}");
            std::process::exit(e.exit_code());
        }
    }
}

/// Runs one subcommand (also used by `demo`, which drives `project` and `bake`).
fn run(cmd: Cmd) -> Result<(), CliError> {
    match cmd {
        Cmd::Project(a) => project::run(&a),
        Cmd::Bake(a) => bake::run(&a),
        Cmd::Merge(a) => merge::run(&a),
        Cmd::Plot(a) => plot::run(&a),
        Cmd::Converge(a) => converge::run(&a),
        Cmd::BenchBake(a) => bench::run(&a),
        Cmd::Demo(a) => demo::run(&a),
        Cmd::Render(a) => render::run(&a),
    }
}
