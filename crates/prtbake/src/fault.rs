//! Fault injection into the output commit, for the tests of the commit protocol (never set in
//! production): `PRTBAKE_FAULT_INJECT=<k>:error` fails the k-th file operation of the run's
//! outputs (0-based, as [`prt_io::output::Step`] counts them: every staged write, every rename,
//! every removal of an earlier file) as an I/O error would; `<k>:signal` sends the process a
//! SIGINT at that step instead, as Ctrl-C at that moment would.
//!
//! A signal during staging is handled at once (this thread waits for the handler to end the
//! process); one during the commit waits, as any signal does, until the commit is complete.

use prt_io::output::{Hook, Step};

/// The variable that asks for a fault.
pub const VAR: &str = "PRTBAKE_FAULT_INJECT";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    Error,
    Signal,
}

/// The hook `PRTBAKE_FAULT_INJECT` asks for, if it is set and well-formed.
pub fn hook() -> Option<Hook> {
    let v = std::env::var(VAR).ok()?;
    let (k, what) = v.split_once(':')?;
    let at: usize = k.parse().ok()?;
    let fault = match what {
        "error" => Fault::Error,
        "signal" => Fault::Signal,
        _ => return None,
    };
    let mut step = 0usize;
    let mut signalled = false;
    Some(Box::new(move |s: Step<'_>| {
        if matches!(s, Step::Done) {
            if signalled {
                wait_for_handler();
            }
            return Ok(());
        }
        let this = step;
        step += 1;
        if this != at {
            return Ok(());
        }
        match fault {
            Fault::Error => Err(std::io::Error::other(format!(
                "fault injected at step {this} ({VAR})"
            ))),
            Fault::Signal => {
                interrupt_self();
                signalled = true;
                if matches!(s, Step::Write(_)) {
                    // Not in a commit: the handler runs now and ends the process.
                    wait_for_handler();
                }
                Ok(())
            }
        }
    }))
}

/// Sends SIGINT to this process (through kill(1): this crate has no unsafe code).
fn interrupt_self() {
    let _ = std::process::Command::new("kill")
        .args(["-INT", &std::process::id().to_string()])
        .status();
}

/// Parks this thread until the interrupt handler exits the process.
fn wait_for_handler() -> ! {
    loop {
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}
