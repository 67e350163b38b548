//! SIGINT / SIGTERM during training (docs/design.md §S): the first signal asks the loop to stop
//! after the current collect and write everything (checkpoint, CSVs, resume state,
//! `summary.json` with `status: "interrupted"`); a second one exits at once with 128 + signal.

use signal_hook::consts::signal::{SIGINT, SIGTERM};
use signal_hook::flag;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Once;

/// The signal that asked for a stop (0: none).
static REQUESTED: AtomicUsize = AtomicUsize::new(0);
/// Set by the first signal: the next one exits without waiting.
static ARMED: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// Install the handlers (once per process; later calls do nothing).
pub fn install() -> std::io::Result<()> {
    let mut result = Ok(());
    INSTALL.call_once(|| {
        result = (|| {
            for sig in [SIGINT, SIGTERM] {
                // Order matters: the shutdown test runs before this signal arms it.
                flag::register_conditional_shutdown(sig, 128 + sig, &ARMED)?;
                flag::register_usize(sig, &REQUESTED, sig as usize)?;
                flag::register(sig, &ARMED)?;
            }
            Ok(())
        })();
    });
    result
}

/// The signal number that asked the run to stop, if one did.
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}

/// A command that writes its output at the end (`render`) stopped by SIGINT / SIGTERM before
/// it did, having removed what it had begun (exit code 128 + signal, as a stopped run).
#[derive(Debug, thiserror::Error)]
#[error("interrupted by {}; {left}", signal_name(*signal))]
pub struct Abandoned {
    pub signal: i32,
    /// What the command leaves behind, e.g. "no GIF written".
    pub left: String,
}

/// `Err(Abandoned)` once a signal has asked the process to stop.
pub fn check(left: &str) -> Result<(), Abandoned> {
    match requested() {
        Some(signal) => Err(Abandoned {
            signal,
            left: left.to_string(),
        }),
        None => Ok(()),
    }
}

/// `SIGINT` / `SIGTERM` by name.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
