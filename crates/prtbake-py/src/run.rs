//! Long work with the GIL released, interruptible by Ctrl-C, with its logs and progress in
//! Python.
//!
//! The work runs on a thread of its own; the calling thread (where Python's signal handlers run)
//! waits for it with the GIL released, and every [`POLL`] takes the GIL back to forward the log
//! lines to Python, call the progress callback and check for signals. An exception there
//! (`KeyboardInterrupt` from Ctrl-C, or one the callback raised) cancels the work: the next
//! progress tick of a bake worker unwinds with [`Cancelled`], the work ends without writing
//! anything (a bake writes only in `BakeResult.write`), and the exception is raised.

use prtbake::error::CliError;
use prtbake::log::Record;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex, Once};
use std::time::Duration;

/// How often the waiting thread looks at Python.
const POLL: Duration = Duration::from_millis(50);

/// The unwinding payload of a cancelled bake (silenced in the panic hook).
pub struct Cancelled;

/// Log lines waiting to be forwarded to Python (`prtbake._log.emit`).
static QUEUE: Mutex<Vec<Record>> = Mutex::new(Vec::new());

/// Sends prtbake's logs to [`QUEUE`] and keeps [`Cancelled`] unwinds silent; once.
pub fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        prtbake::log::set_sink(|r| QUEUE.lock().unwrap_or_else(|e| e.into_inner()).push(r));
        prt_io::install_quiet_panic_hook();
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if info.payload().downcast_ref::<Cancelled>().is_none() {
                previous(info);
            }
        }));
    });
}

/// Forwards the queued log lines to Python's `logging` (and the `log` callback, if any).
pub fn drain(py: Python<'_>, log: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let lines = std::mem::take(&mut *QUEUE.lock().unwrap_or_else(|e| e.into_inner()));
    if lines.is_empty() {
        return Ok(());
    }
    let emit = py.import("prtbake._log")?.getattr("emit")?;
    for r in lines {
        emit.call1((r.level, r.event, r.message, r.fields.to_string(), log))?;
    }
    Ok(())
}

/// What the work reports and the flag that cancels it, shared with its threads.
#[derive(Default)]
pub struct Control {
    cancel: AtomicBool,
    done: AtomicUsize,
    total: AtomicUsize,
    phase: Mutex<&'static str>,
}

impl Control {
    /// A progress tick of a bake worker: records it, or unwinds if the work was cancelled.
    pub fn tick(&self, phase: &'static str, done: usize, total: usize) {
        if self.cancel.load(Ordering::Relaxed) {
            std::panic::panic_any(Cancelled);
        }
        self.done.fetch_max(done, Ordering::Relaxed);
        self.total.store(total, Ordering::Relaxed);
        let mut p = self.phase.lock().unwrap_or_else(|e| e.into_inner());
        if *p != phase {
            *p = phase;
            self.done.store(done, Ordering::Relaxed);
        }
    }

    /// Between steps of the work: `Err(Cancelled)` once cancelled.
    pub fn checkpoint(&self) -> Result<(), Cancelled> {
        if self.cancel.load(Ordering::Relaxed) {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }
}

/// How work ends: its result, its error, or cancelled.
pub enum Outcome<T> {
    Done(T),
    Failed(CliError),
    Cancelled,
}

/// The callbacks of a run: `progress(phase, done, total)` and `log(record)`, each optional.
pub struct Callbacks<'a, 'py> {
    pub progress: Option<&'a Bound<'py, PyAny>>,
    pub log: Option<&'a Bound<'py, PyAny>>,
    /// rayon threads of the work (None: rayon's default, `RAYON_NUM_THREADS` or every core).
    pub threads: Option<usize>,
}

/// One poll of the waiting thread: logs, progress, signals.
fn poll(
    py: Python<'_>,
    cb: &Callbacks<'_, '_>,
    ctl: &Control,
    last: &mut (usize, usize),
) -> PyResult<()> {
    drain(py, cb.log)?;
    if let Some(p) = cb.progress {
        let now = (
            ctl.done.load(Ordering::Relaxed),
            ctl.total.load(Ordering::Relaxed),
        );
        if now != *last && now.1 > 0 {
            *last = now;
            let phase = *ctl.phase.lock().unwrap_or_else(|e| e.into_inner());
            p.call1((phase, now.0, now.1))?;
        }
    }
    py.check_signals()
}

/// Runs `work` on its own thread (module docs), returning its result or raising its error (as
/// `to_err` maps it) or the exception that cancelled it.
pub fn run<T: Send>(
    py: Python<'_>,
    cb: &Callbacks<'_, '_>,
    to_err: impl Fn(Python<'_>, CliError) -> PyErr,
    work: impl FnOnce(&Control) -> Outcome<T> + Send,
) -> PyResult<T> {
    install();
    let pool = match cb.threads {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("threads: {e}")))?,
        ),
        None => None,
    };
    let ctl = Control::default();
    let (tx, rx) = mpsc::channel::<()>();
    // Shared with the GIL-free wait (a bare `&Receiver` is not `Send`).
    let rx = Mutex::new(rx);
    let mut raised: Option<PyErr> = None;
    let outcome = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let job = || std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&ctl)));
            let r = match &pool {
                Some(p) => p.install(job),
                None => job(),
            };
            let _ = tx.send(());
            r
        });
        let mut last = (0, 0);
        loop {
            let finished = py.detach(|| match rx.lock() {
                Ok(r) => !matches!(r.recv_timeout(POLL), Err(mpsc::RecvTimeoutError::Timeout)),
                Err(_) => true,
            });
            if raised.is_none() {
                if let Err(e) = poll(py, cb, &ctl, &mut last) {
                    ctl.cancel.store(true, Ordering::Relaxed);
                    raised = Some(e);
                }
            }
            if finished {
                break;
            }
        }
        py.detach(|| worker.join())
    });
    drain(py, cb.log)?;
    if let Some(e) = raised {
        return Err(e);
    }
    // Cancelled work raised above: what is left is the work's own result or failure.
    match outcome {
        Ok(Ok(Outcome::Done(v))) => Ok(v),
        Ok(Ok(Outcome::Failed(e))) => Err(to_err(py, e)),
        Ok(Ok(Outcome::Cancelled)) => Err(PyKeyboardInterrupt::new_err("cancelled")),
        Ok(Err(p)) | Err(p) => Err(to_err(py, CliError::Internal(panic_text(&p)))),
    }
}

/// A panic's message.
fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    let why = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_default();
    format!("unexpected failure ({why}); please report")
}
