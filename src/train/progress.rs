//! Progress of a run: an indicatif bar on a terminal, log lines otherwise (or nothing).

use std::io::IsTerminal;
use std::time::Instant;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A bar on a terminal, log lines otherwise.
    Auto,
    /// Periodic log lines on stdout.
    Log,
    /// Nothing but the final line.
    Quiet,
}

/// The display of one run.
pub(crate) struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    log: bool,
    last_log: Instant,
}

impl Reporter {
    pub(crate) fn new(mode: Progress, total: u64) -> Self {
        let term = std::io::stdout().is_terminal();
        let bar = (mode == Progress::Auto && term).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps {per_sec} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        });
        Self {
            log: bar.is_none() && mode != Progress::Quiet,
            bar,
            last_log: Instant::now(),
        }
    }

    /// Show the run at `steps`; a log line at most every 2 s unless `force`.
    pub(crate) fn update(&mut self, steps: u64, sps: f64, wall: f64, status: &str, force: bool) {
        if let Some(b) = &self.bar {
            b.set_position(steps);
            b.set_message(status.to_string());
        } else if self.log && (force || self.last_log.elapsed().as_secs_f64() >= 2.0) {
            self.last_log = Instant::now();
            println!("[{wall:7.1}s] steps {steps} ({sps:.0}/s) {status}");
        }
    }

    pub(crate) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// Rolling mean of the last 100 finished training episodes' returns.
#[derive(Default)]
pub(crate) struct RecentReturns {
    buf: Vec<f32>,
    next: usize,
}

crate::snapshot_struct!(RecentReturns { buf, next });

impl RecentReturns {
    pub(crate) fn push(&mut self, r: f32) {
        if self.buf.len() < 100 {
            self.buf.push(r);
        } else {
            self.buf[self.next] = r;
            self.next = (self.next + 1) % 100;
        }
    }

    pub(crate) fn mean(&self) -> f64 {
        if self.buf.is_empty() {
            f64::NAN
        } else {
            self.buf.iter().map(|&r| r as f64).sum::<f64>() / self.buf.len() as f64
        }
    }
}
