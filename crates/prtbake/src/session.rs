//! A whole (unsharded) bake as a library call: plan and run a prepared bake, then write its
//! outputs. `prtbake bake` runs these in a row; the Python module (`crates/prtbake-py`) runs the
//! bake, hands the arrays to Python, and writes when asked, through the same functions (so that
//! `.write(path)` produces the bytes `prtbake bake -o path` does).

use crate::args::BakeArgs;
use crate::error::CliError;
use crate::job::{self, Prepared};
use crate::outputs::{self, OutputKind};
use prt_core::bake::{BakeOutput, Progress};

/// Plans and runs the bake `a` describes, read as `prep` ([`job::prepare`]): the plan, the
/// gather refinement and the memory check ([`job::plan`]), then every point's rays, calling
/// `progress` from the worker threads.
pub fn run(
    a: &BakeArgs,
    prep: &mut Prepared,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<BakeOutput, CliError> {
    let points = prep.take_surface_points();
    let (job, _) = job::plan(a, prep, points, None)?;
    job.run_with_progress(prep.tracer.as_ref(), progress)
        .map_err(|e| CliError::Internal(e.to_string()))
}

/// Checks the outputs `a` asks for (`-o` USD or JSON, `--report`) against its inputs, given
/// and read (`prep`): the checks `prtbake bake` makes before its bake.
pub fn check_outputs(a: &BakeArgs, prep: Option<&Prepared>) -> Result<(), CliError> {
    outputs::check_request(a, &[OutputKind::Usd, OutputKind::Json])?;
    outputs::check_overlap(a, &outputs::given_inputs(a))?;
    if let Some(prep) = prep {
        let read = prep.read_files();
        outputs::check_overlap(a, &outputs::read_inputs(prep, &read))?;
    }
    Ok(())
}

/// Checks and writes the outputs of a finished bake (`out`, of `prep`) to the paths `a` names.
pub fn write(a: &BakeArgs, prep: &Prepared, out: &BakeOutput) -> Result<(), CliError> {
    check_outputs(a, Some(prep))?;
    outputs::write_outputs(a, prep, out)
}
