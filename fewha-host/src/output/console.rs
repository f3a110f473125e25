//! What the `fewha` tools print, and what happens when the other end stops listening.
//!
//! `println!` panics when standard output cannot be written (`fewha preset maory >
//! /dev/full`), and a closed pipe (`fewha simulate | head -1`) is an error on every later
//! write, since Rust ignores `SIGPIPE`. Everything the tools print goes through here instead:
//!
//! - [`out`] writes standard output. A closed reader (`EPIPE`) is remembered and every later
//!   write is skipped, quietly, as Unix tools end in a pipeline; the command still finishes
//!   its work (a run directory is still moved into place). Any other write error (a full
//!   disk) is returned, for the command to fail with exit code 1 and a message.
//! - [`note`] writes one line on standard error; a failure there has nowhere to be said, so
//!   it is dropped.

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once standard output's reader has gone away.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Standard output could not be written (other than a closed pipe).
#[derive(Debug, thiserror::Error)]
#[error("cannot write to standard output: {0}")]
pub struct StdoutError(#[from] pub io::Error);

/// Writes `text` to standard output and flushes it.
///
/// # Errors
///
/// A write error other than a closed pipe (after which writes are skipped).
pub fn out(text: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut stdout = io::stdout().lock();
    match stdout.write_fmt(text).and_then(|()| stdout.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
            STDOUT_CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        other => other.map_err(StdoutError),
    }
}

/// Whether standard output's reader went away (a closed pipe) during this process.
pub fn stdout_closed() -> bool {
    STDOUT_CLOSED.load(Ordering::Relaxed)
}

/// Writes `text` and a newline to standard error, ignoring a failure.
pub fn note(text: fmt::Arguments<'_>) {
    let mut stderr = io::stderr().lock();
    let _ = stderr.write_fmt(text).and_then(|()| stderr.write_all(b"\n"));
}

/// `print!` through [`out`]: evaluates to its `Result<(), StdoutError>`.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { $crate::output::console::out(format_args!($($arg)*)) };
}

/// `println!` through [`out`]: evaluates to its `Result<(), StdoutError>`.
#[macro_export]
macro_rules! outln {
    () => { $crate::output::console::out(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::output::console::out(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `eprintln!` through [`note`] (a failure to write standard error is ignored).
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => { $crate::output::console::note(format_args!($($arg)*)) };
}
