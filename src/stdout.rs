//! Standard output that a closed pipe does not break.
//!
//! `repose calibrate ... | head -1` closes the pipe after one line; `println!` would then panic
//! ("failed printing to stdout: Broken pipe", exit 101). Every command prints its results
//! through [`print`] instead: once the reader has gone, the rest of the output is dropped
//! quietly and the command ends normally (its files are written all the same). Other write
//! errors (a full disk behind a redirection) are reported.
use anyhow::{Context, Result};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a write found the pipe closed: later output is dropped.
static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `text` to stdout and flushes it; a closed pipe is not an error.
pub fn print(text: &str) -> Result<()> {
    if CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        r => r.context("cannot write to stdout"),
    }
}

/// [`print`] of one line (a newline is added).
pub fn line(text: impl std::fmt::Display) -> Result<()> {
    print(&format!("{text}\n"))
}
