//! The list check's switch and tallies (`REPOSE_DEM_VERIFY_LISTS=1`), beside `profile`'s timers.
//!
//! When the variable is set, `Sim::run` goes one step at a time and checks after each, by brute
//! force, that every touching pair is in the neighbour list and every grain touching an active
//! wall is among its candidates (`Sim::check_lists`). The tallies are process-wide; [`report`]
//! returns them for the end of a run.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

static CHECKS: AtomicU64 = AtomicU64::new(0);
static TOUCHING: AtomicU64 = AtomicU64::new(0);
static MISSES: AtomicU64 = AtomicU64::new(0);

/// Misses printed one by one before the rest are only counted.
const PRINTED: u64 = 10;

/// Whether `REPOSE_DEM_VERIFY_LISTS` is set (read once).
pub fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("REPOSE_DEM_VERIFY_LISTS").is_some())
}

/// Whether a miss found now should be printed (the first few of the process).
pub(crate) fn print_next_miss() -> bool {
    MISSES.load(Ordering::Relaxed) < PRINTED
}

/// Adds one check, with the touching pairs it saw and the contacts it found missing.
pub(crate) fn record(touching: u64, misses: u64) {
    CHECKS.fetch_add(1, Ordering::Relaxed);
    TOUCHING.fetch_add(touching, Ordering::Relaxed);
    MISSES.fetch_add(misses, Ordering::Relaxed);
}

/// (checks, touching pairs seen, contacts missing) so far in this process.
pub fn report() -> (u64, u64, u64) {
    (
        CHECKS.load(Ordering::Relaxed),
        TOUCHING.load(Ordering::Relaxed),
        MISSES.load(Ordering::Relaxed),
    )
}
