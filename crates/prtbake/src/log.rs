//! Log lines on stderr: plain text for people, or with the global `--json` one JSON object per
//! line for pipeline wrappers, `{"level", "event", "message", ...fields}`:
//!
//! | event | when | fields |
//! |---|---|---|
//! | `plan` | a bake starts | `plan` (the bake plan) |
//! | `progress` | during long work, at most once a second | `phase`, `done`, `total` |
//! | `report` | a bake ends | `report` (rays, timings, error figures) |
//! | `replaced` | a rebake: the asset carries an earlier bake's prtbake opinions, which the output replaces or blocks | `replaced`: `version`, `count`, `prims` (per prim: `prim`, `count`, `names`; `(prim)` a material-scope prim taken out) |
//! | `wrote` | an output is in place | `file` |
//! | `removed` | a previous bake's file the new layer no longer names was removed | `file` |
//! | `info`, `warning` | anything else worth telling | `file` where one is concerned |
//! | `error` | the run fails (last line) | `exit_code`, `file` where one is concerned |
//! | `interrupted` | SIGINT/SIGTERM (last line) | `exit_code` (130), `removed` (temporary files), `commits` (output sets already whole) |
//!
//! `--quiet` keeps the `error` and `interrupted` lines only. Results a subcommand prints on
//! stdout (the coefficient table or JSON of `project`, the JSON of `bench-bake`) are not logs and
//! are printed either way. Progress bars are drawn only when stderr is a terminal and neither
//! `--json` nor `--quiet` is given.

use serde_json::{json, Value};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, Default)]
struct Mode {
    json: bool,
    quiet: bool,
}

static MODE: OnceLock<Mode> = OnceLock::new();

fn mode() -> Mode {
    MODE.get().copied().unwrap_or_default()
}

/// Sets the mode once, from the global flags (later calls, e.g. `demo`'s inner parses, are ignored).
pub fn init(json: bool, quiet: bool) {
    let _ = MODE.set(Mode { json, quiet });
}

/// A log line handed to the [`set_sink`] receiver instead of stderr: `level`, `event`,
/// `message` and the fields of the JSON line.
#[derive(Debug, Clone)]
pub struct Record {
    pub level: &'static str,
    pub event: String,
    pub message: String,
    pub fields: Value,
}

type Sink = Box<dyn Fn(Record) + Send + Sync>;

static SINK: OnceLock<Sink> = OnceLock::new();

/// Sends every later log line to `sink` instead of stderr (an embedder's logging: the Python
/// module forwards them to Python's `logging`); set once, later calls are ignored. Progress
/// bars are not drawn then.
pub fn set_sink(sink: impl Fn(Record) + Send + Sync + 'static) {
    let _ = SINK.set(Box::new(sink));
}

/// Hands the line to the sink if one is set; true if it did.
fn to_sink(level: &'static str, event: &str, message: &str, fields: &Value) -> bool {
    match SINK.get() {
        Some(s) => {
            s(Record {
                level,
                event: event.to_string(),
                message: message.to_string(),
                fields: fields.clone(),
            });
            true
        }
        None => false,
    }
}

/// `--json` was given.
pub fn json() -> bool {
    mode().json
}

/// The JSON object of one line: `level`, `event`, `message` first, then the fields.
pub fn line(level: &str, event: &str, message: &str, fields: Value) -> String {
    let q = |s: &str| Value::from(s).to_string();
    let mut out = format!(
        "{{\"level\":{},\"event\":{},\"message\":{}",
        q(level),
        q(event),
        q(message)
    );
    if let Value::Object(f) = fields {
        for (k, v) in f {
            if !matches!(k.as_str(), "level" | "event" | "message") {
                out += &format!(",{}:{}", q(&k), v);
            }
        }
    }
    out + "}"
}

/// An info line with extra fields (JSON only; the text line is `message`).
pub fn event(event: &str, message: &str, fields: Value) {
    let m = mode();
    if m.quiet || to_sink("info", event, message, &fields) {
        return;
    }
    if m.json {
        eprintln!("{}", line("info", event, message, fields));
    } else {
        eprintln!("{message}");
    }
}

/// A plain info line.
pub fn info(message: &str) {
    event("info", message, Value::Null);
}

/// A warning about a file.
pub fn warning(file: &Path, message: &str) {
    let m = mode();
    let fields = json!({ "file": file.display().to_string() });
    if m.quiet
        || to_sink(
            "warning",
            "warning",
            &format!("{}: {message}", file.display()),
            &fields,
        )
    {
        return;
    }
    if m.json {
        eprintln!("{}", line("warning", "warning", message, fields));
    } else {
        eprintln!("{}: warning: {message}", file.display());
    }
}

/// An output is in place. Text mode prints `wrote FILE` on stdout when `stdout` (the historical
/// place of some subcommands), else on stderr.
pub fn wrote(file: &Path, stdout: bool) {
    let m = mode();
    if m.quiet {
        return;
    }
    let msg = format!("wrote {}", file.display());
    if to_sink(
        "info",
        "wrote",
        &msg,
        &json!({ "file": file.display().to_string() }),
    ) {
        return;
    }
    if m.json {
        eprintln!(
            "{}",
            line(
                "info",
                "wrote",
                &msg,
                json!({ "file": file.display().to_string() })
            )
        );
    } else if stdout {
        println!("{msg}");
    } else {
        eprintln!("{msg}");
    }
}

/// The last line of a failed run (printed under `--quiet` too).
pub fn error(message: &str, exit_code: i32, file: Option<&Path>) {
    if mode().json {
        let mut f = json!({ "exit_code": exit_code });
        if let Some(p) = file {
            f["file"] = p.display().to_string().into();
        }
        eprintln!("{}", line("error", "error", message, f));
    } else {
        eprintln!("prtbake: error: {message}");
    }
}

/// Progress of long work: a bar on a terminal, JSON `progress` lines at most once a second with
/// `--json`, nothing otherwise.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last: Mutex<Option<Instant>>,
    json: bool,
}

impl Progress {
    /// `unit` names what is counted ("points").
    pub fn new(unit: &str) -> Self {
        let m = mode();
        let drawn = !m.json && !m.quiet && SINK.get().is_none() && std::io::stderr().is_terminal();
        let bar = drawn.then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{{msg:>8}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{eta}} left"
                ))
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            bar,
            last: Mutex::new(None),
            json: m.json && !m.quiet,
        }
    }

    /// `done` of `total` in `phase`.
    pub fn set(&self, phase: &str, done: usize, total: usize) {
        if let Some(b) = &self.bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
            b.set_message(phase.to_string());
        }
        if self.json {
            let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
            let now = Instant::now();
            if last.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                *last = Some(now);
                let msg = format!("{phase}: {done}/{total}");
                eprintln!(
                    "{}",
                    line(
                        "info",
                        "progress",
                        &msg,
                        json!({ "phase": phase, "done": done, "total": total })
                    )
                );
            }
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
