//! Progress of long commands on stderr, one helper for all: a bar on a terminal, else,
//! once the job has run for 2 s, a line every tenth of the work (so logs of batch jobs
//! show where a long run stands, and short jobs stay quiet).

#![forbid(unsafe_code)]

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts finished items of one job.
pub(crate) struct Progress {
    label: &'static str,
    unit: &'static str,
    total: u64,
    done: AtomicU64,
    bar: Option<indicatif::ProgressBar>,
    start: std::time::Instant,
    quiet_s: f64,
}

/// How long a job runs before its lines start, off a terminal, unless the environment
/// variable `MIXRL_PROGRESS_AFTER_S` says otherwise.
const QUIET_S: f64 = 2.0;

impl Progress {
    /// `total` items of `unit` for the command `label`: a bar when stderr is a terminal.
    pub(crate) fn new(label: &'static str, total: u64, unit: &'static str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{{bar:40}} {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}} {{msg}}"
                ))
                .expect("valid template"),
            );
            b
        });
        Self {
            label,
            unit,
            total,
            done: AtomicU64::new(0),
            bar,
            start: std::time::Instant::now(),
            quiet_s: std::env::var("MIXRL_PROGRESS_AFTER_S")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .unwrap_or(QUIET_S),
        }
    }

    /// One more item done (from any thread).
    pub(crate) fn inc(&self) {
        let k = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let every = (self.total / 10).max(1);
                let mark = k.is_multiple_of(every) || k == self.total;
                if mark && self.long() {
                    eprintln!("{}: {k}/{} {}", self.label, self.total, self.unit);
                }
            }
        }
    }

    /// A note on what the job is doing now (the bar's message, or a line).
    pub(crate) fn note(&self, msg: &str) {
        match &self.bar {
            Some(b) => b.set_message(msg.to_string()),
            None if self.long() => eprintln!("{}: {msg}", self.label),
            None => {}
        }
    }

    fn long(&self) -> bool {
        self.start.elapsed().as_secs_f64() >= self.quiet_s
    }

    /// Remove the bar.
    pub(crate) fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}
