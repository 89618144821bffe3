//! Optional wall-clock timers per phase of a step, for profiling (`REPOSE_DEM_PROFILE=1`).
//!
//! Off by default: then a timer is one relaxed load of a cached flag. When on, every timed
//! section adds its elapsed nanoseconds to a process-wide counter; [`report`] returns the totals.
//! Timers measure the calling thread's view of a section, so a parallel section's time includes
//! waiting for the slowest thread.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Instant;

/// The timed phases of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The steps between two rebuilds (team job): pairs, walls, integration, barriers.
    Steps,
    /// Removal of fallen grains at a rebuild.
    Removal,
    /// Binning, spatial sort and permutation of the particle arrays.
    Sort,
    /// The half neighbour list.
    NeighbourList,
    /// Re-keying and carrying the contact histories to the new list.
    HistoryMerge,
    /// Derived per-rebuild buffers (the team's partition, wall candidates).
    Scratch,
    /// Waiting at barriers and for boundary slots, summed over the members (inside `Steps`).
    Sync,
    /// The relative rebuild rule's checks of the movers, at the barriers (inside `Steps`).
    MoverCheck,
}

const PHASES: [Phase; 8] = [
    Phase::Steps,
    Phase::Removal,
    Phase::Sort,
    Phase::NeighbourList,
    Phase::HistoryMerge,
    Phase::Scratch,
    Phase::Sync,
    Phase::MoverCheck,
];

impl Phase {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Steps => "steps (team)",
            Phase::Removal => "removal",
            Phase::Sort => "sort+permute",
            Phase::NeighbourList => "neighbour list",
            Phase::HistoryMerge => "history merge",
            Phase::Scratch => "rebuild scratch",
            Phase::Sync => "waits (members)",
            Phase::MoverCheck => "mover checks",
        }
    }
}

static NANOS: [AtomicU64; 8] = [const { AtomicU64::new(0) }; 8];

/// Whether `REPOSE_DEM_PROFILE` is set (to anything but "0"); read once.
pub fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var("REPOSE_DEM_PROFILE").is_ok_and(|v| v != "0"))
}

/// A running timer; adds its time to `phase` when dropped.
pub struct Timer(Option<(Phase, Instant)>);

/// Start timing `phase` (a no-op unless [`enabled`]).
#[inline]
pub fn time(phase: Phase) -> Timer {
    Timer(enabled().then(|| (phase, Instant::now())))
}

impl Drop for Timer {
    fn drop(&mut self) {
        if let Some((p, t)) = self.0 {
            add(p, t.elapsed().as_nanos() as u64);
        }
    }
}

/// Add `nanos` to `phase` (when [`enabled`]).
#[inline]
pub fn add(phase: Phase, nanos: u64) {
    if enabled() {
        NANOS[phase as usize].fetch_add(nanos, Ordering::Relaxed);
    }
}

/// (phase name, seconds) of every phase so far.
pub fn report() -> Vec<(&'static str, f64)> {
    PHASES
        .iter()
        .map(|&p| {
            (
                p.name(),
                NANOS[p as usize].load(Ordering::Relaxed) as f64 * 1e-9,
            )
        })
        .collect()
}

/// Why a neighbour list was rebuilt (see [`crate::rebuild_rule`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// A grain moved more than skin/2 (the classic rule) or (skin + budget)/2 (the relative one).
    Moved,
    /// A mover's displacement differs from a neighbour's by the skin (relative rule).
    Relative,
    /// Too many movers to check (relative rule).
    ManyMovers,
}

const CAUSES: [Cause; 3] = [Cause::Moved, Cause::Relative, Cause::ManyMovers];

impl Cause {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Cause::Moved => "a grain moved the limit",
            Cause::Relative => "relative motion",
            Cause::ManyMovers => "too many movers",
        }
    }
}

static COUNTS: [AtomicU64; 3] = [const { AtomicU64::new(0) }; 3];

/// Count a rebuild of `cause` (when [`enabled`]).
#[inline]
pub fn count(cause: Cause) {
    if enabled() {
        COUNTS[cause as usize].fetch_add(1, Ordering::Relaxed);
    }
}

/// (cause name, rebuilds) of every cause so far.
pub fn causes() -> Vec<(&'static str, u64)> {
    CAUSES
        .iter()
        .map(|&c| (c.name(), COUNTS[c as usize].load(Ordering::Relaxed)))
        .collect()
}

/// Zero all counters.
pub fn reset() {
    for n in NANOS.iter().chain(&COUNTS) {
        n.store(0, Ordering::Relaxed);
    }
}
