//! SIGINT / SIGTERM during training (docs/design.md §S): the first signal asks the loop to stop
//! after the current collect and write everything (checkpoint, CSVs, resume state,
//! `summary.json` with `status: "interrupted"`); a second one exits at once with 128 + signal,
//! removing first the file a command has named with [`remove_on_forced_exit`] (`render`'s
//! temporary GIF: GNU `timeout` signals the command and then its process group, two signals).

use signal_hook::consts::signal::{SIGINT, SIGTERM};
use signal_hook::flag;
use std::ffi::{c_char, CString};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::sync::Once;

/// The signal that asked for a stop (0: none).
static REQUESTED: AtomicUsize = AtomicUsize::new(0);
/// Set by the first signal: the next one exits without waiting.
static ARMED: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();
/// The file a forced exit removes (a `CString` leaked into the pointer; null: none).
static REMOVE_ON_EXIT: AtomicPtr<c_char> = AtomicPtr::new(std::ptr::null_mut());

/// Install the handlers (once per process; later calls do nothing).
pub fn install() -> std::io::Result<()> {
    let mut result = Ok(());
    INSTALL.call_once(|| {
        result = (|| {
            for sig in [SIGINT, SIGTERM] {
                // Order matters: the forced exit's test runs before this signal arms it.
                // SAFETY: the action only loads two atomics and calls unlink(2) and _exit(2),
                // which are async-signal-safe; the path it unlinks is never freed while set.
                unsafe {
                    signal_hook::low_level::register(sig, move || {
                        if ARMED.load(Ordering::SeqCst) {
                            let path = REMOVE_ON_EXIT.load(Ordering::SeqCst);
                            if !path.is_null() {
                                libc::unlink(path);
                            }
                            signal_hook::low_level::exit(128 + sig);
                        }
                    })?;
                }
                flag::register_usize(sig, &REQUESTED, sig as usize)?;
                flag::register(sig, &ARMED)?;
            }
            Ok(())
        })();
    });
    result
}

/// Have a forced exit (a second signal) remove `path`, until [`keep_on_forced_exit`]. The path
/// is kept for the rest of the process once set (a few bytes), so a handler never reads freed
/// memory.
pub fn remove_on_forced_exit(path: &std::path::Path) {
    use std::os::unix::ffi::OsStrExt;
    if let Ok(c) = CString::new(path.as_os_str().as_bytes()) {
        REMOVE_ON_EXIT.store(c.into_raw(), Ordering::SeqCst);
    }
}

/// A forced exit removes nothing again (the file was renamed into place or removed).
pub fn keep_on_forced_exit() {
    REMOVE_ON_EXIT.store(std::ptr::null_mut(), Ordering::SeqCst);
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
