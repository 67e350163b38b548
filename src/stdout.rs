//! Everything vec-train prints on stdout goes through [`say!`](crate::say) / [`say_raw!`](crate::say_raw).
//!
//! `println!` panics when stdout is a pipe whose reader has gone (`vec-train envs --json | head`),
//! and a panic in the middle of a sweep would lose the runs and the report it had still to write.
//! Here a reader that has gone ends the printing, not the process: every result is also a file.
//! Any other write error (a full disk behind `> out.json`) is said once on stderr and makes the
//! command exit 1, since the printed text is then incomplete; the command itself goes on.

use std::fmt;
use std::io::{ErrorKind, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a write failed: nothing more is printed.
static STOPPED: AtomicBool = AtomicBool::new(false);
/// Set when a write failed for another reason than a reader that left.
static FAILED: AtomicBool = AtomicBool::new(false);

/// Whether some printed text could not be written (not counting a closed pipe): the command
/// then exits 1 (`cli::main`).
pub fn write_failed() -> bool {
    FAILED.load(Ordering::Relaxed)
}

/// Write `args` (and `end`) to stdout, then flush. Used by the macros.
pub fn write(args: fmt::Arguments<'_>, end: &str) {
    if STOPPED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    let result = out
        .write_fmt(args)
        .and_then(|()| out.write_all(end.as_bytes()))
        .and_then(|()| out.flush());
    if let Err(e) = result {
        let first = !STOPPED.swap(true, Ordering::Relaxed);
        if first && e.kind() != ErrorKind::BrokenPipe {
            FAILED.store(true, Ordering::Relaxed);
            eprintln!(
                "vec-train: could not write to stdout ({e}); printing stops, the command goes on"
            );
        }
    }
}

/// `println!` for stdout that survives a closed pipe (module docs).
#[macro_export]
macro_rules! say {
    () => { $crate::stdout::write(format_args!(""), "\n") };
    ($($arg:tt)*) => { $crate::stdout::write(format_args!($($arg)*), "\n") };
}

/// `print!` for stdout that survives a closed pipe (module docs).
#[macro_export]
macro_rules! say_raw {
    ($($arg:tt)*) => { $crate::stdout::write(format_args!($($arg)*), "") };
}
