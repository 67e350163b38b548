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
    /// Long unattended work (each run or batch of `vec-train sweep`): a bar on a terminal,
    /// otherwise a log line at an evaluation, at most one a minute, so that a log of an
    /// hours-long batch says how far it is without a line every few seconds.
    Sweep,
    /// Nothing but the final line.
    Quiet,
}

impl Progress {
    /// Whether a run prints its opening line (backend, env, seeds): `sweep` prints its own.
    pub(crate) fn opening_line(self) -> bool {
        matches!(self, Progress::Auto | Progress::Log)
    }
}

/// When log lines are written.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LogCadence {
    /// Seconds at least between two lines.
    every_s: f64,
    /// Only at an evaluation (a forced update), never between them.
    at_evals_only: bool,
}

impl LogCadence {
    /// Whether a line is due `since_s` seconds after the last one; `at_eval` for an update
    /// right after an evaluation.
    fn due(self, since_s: f64, at_eval: bool) -> bool {
        if self.at_evals_only {
            at_eval && since_s >= self.every_s
        } else {
            at_eval || since_s >= self.every_s
        }
    }
}

/// The display of one run.
pub(crate) struct Reporter {
    /// The run's env steps in all.
    total: u64,
    /// When and at which env step this process first showed the run: the eta takes the rate
    /// since then (a resumed run's overall rate counts its earlier sessions, on another load).
    first: Option<(Instant, u64)>,
    bar: Option<indicatif::ProgressBar>,
    log: Option<LogCadence>,
    last_log: Instant,
    /// Clear the bar when the run ends (a sweep prints its own line per run instead).
    clear_at_end: bool,
}

impl Reporter {
    pub(crate) fn new(mode: Progress, total: u64) -> Self {
        let term = std::io::stdout().is_terminal();
        let bar = (matches!(mode, Progress::Auto | Progress::Sweep) && term).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps {per_sec} eta {eta} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        });
        let log = match mode {
            _ if bar.is_some() => None,
            Progress::Auto | Progress::Log => Some(LogCadence {
                every_s: 2.0,
                at_evals_only: false,
            }),
            Progress::Sweep => Some(LogCadence {
                every_s: 60.0,
                at_evals_only: true,
            }),
            Progress::Quiet => None,
        };
        Self {
            total,
            first: None,
            log,
            bar,
            last_log: Instant::now(),
            clear_at_end: mode == Progress::Sweep,
        }
    }

    /// Show the run at `steps`; `at_eval` right after an evaluation (a log line then, unless
    /// the cadence of [`Progress::Sweep`] says it is too soon).
    pub(crate) fn update(&mut self, steps: u64, sps: f64, wall: f64, status: &str, at_eval: bool) {
        let (t0, s0) = *self.first.get_or_insert((Instant::now(), steps));
        if let Some(b) = &self.bar {
            b.set_position(steps);
            b.set_message(status.to_string());
        } else if self
            .log
            .is_some_and(|c| c.due(self.last_log.elapsed().as_secs_f64(), at_eval))
        {
            self.last_log = Instant::now();
            let here = t0.elapsed().as_secs_f64();
            let rate = if here > 1.0 && steps > s0 {
                (steps - s0) as f64 / here
            } else {
                sps
            };
            let eta = eta(self.total.saturating_sub(steps), rate);
            crate::say!(
                "[{wall:7.1}s] steps {steps}/{} ({sps:.0}/s, eta {eta}) {status}",
                self.total
            );
        }
    }

    pub(crate) fn finish(&self) {
        match &self.bar {
            Some(b) if self.clear_at_end => b.finish_and_clear(),
            Some(b) => b.finish(),
            None => {}
        }
    }
}

/// The time `left` steps take at `sps` steps/s, as "1h05m", "7m30s" or "12s"; "?" before a
/// rate is known.
fn eta(left: u64, sps: f64) -> String {
    if !(sps > 0.0 && sps.is_finite()) {
        return "?".into();
    }
    let s = (left as f64 / sps).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_come_at_the_cadence_of_each_mode() {
        let log = LogCadence {
            every_s: 2.0,
            at_evals_only: false,
        };
        assert!(log.due(0.1, true), "--log: a line at every evaluation");
        assert!(log.due(2.5, false), "--log: a line every 2 s between them");
        assert!(!log.due(1.0, false));
        let sweep = LogCadence {
            every_s: 60.0,
            at_evals_only: true,
        };
        assert!(sweep.due(61.0, true));
        assert!(!sweep.due(30.0, true), "sweep: at most one line a minute");
        assert!(!sweep.due(600.0, false), "sweep: only at evaluations");
    }

    #[test]
    fn the_eta_is_the_steps_left_at_the_rate_so_far() {
        assert_eq!(eta(18_916_224, 3620.0), "1h27m");
        assert_eq!(eta(450, 1.0), "7m30s");
        assert_eq!(eta(12, 1.0), "12s");
        assert_eq!(eta(0, 5.0), "0s");
        assert_eq!(eta(100, 0.0), "?");
        assert_eq!(eta(100, f64::NAN), "?");
    }

    #[test]
    fn only_a_run_of_its_own_prints_the_opening_line() {
        assert!(Progress::Auto.opening_line() && Progress::Log.opening_line());
        assert!(!Progress::Sweep.opening_line() && !Progress::Quiet.opening_line());
    }
}
