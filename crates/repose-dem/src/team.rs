//! A persistent team of threads that runs one job at a time, every member with its index, with a
//! barrier inside the job: one parallel region per stretch of steps instead of several rayon joins
//! per step (each join hands work to the other thread through the scheduler: futex wake-ups,
//! `sched_yield`).
//!
//! The calling thread is member 0; members 1.. are threads owned by the team, parked between jobs
//! (they spin briefly after a job, then park, so they do not compete with the rayon work of a
//! neighbour rebuild between two regions). A panic in any member poisons the barrier, so the
//! others stop waiting, and is re-raised on the calling thread once every member has left the
//! job.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// A job: called once per member with the member's index.
type Job = dyn Fn(usize) + Sync;

/// Spins before a waiting member starts yielding its time slice.
const SPINS: u32 = 1 << 12;
/// Yields before an idle member parks (between jobs only).
const YIELDS: u32 = 64;

struct Inner {
    size: usize,
    /// The current job; written by member 0 before `epoch` is bumped, read by the others after.
    job: UnsafeCell<Option<*const Job>>,
    epoch: AtomicU64,
    done: AtomicUsize,
    quit: AtomicBool,
    poisoned: AtomicBool,
    arrived: AtomicUsize,
    generation: AtomicUsize,
}

// SAFETY: `job` is written only by member 0 while no other member reads it (before the epoch
// bump, after every member has reported done); the pointee is `Sync`.
unsafe impl Sync for Inner {}
// SAFETY: as above; the raw pointer is only dereferenced while member 0 keeps the job alive.
unsafe impl Send for Inner {}

/// A team of `size` members (the caller and `size − 1` threads).
pub struct Team {
    inner: Arc<Inner>,
    handles: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({})", self.inner.size)
    }
}

/// Spin, then yield: one step of waiting for another member.
#[inline]
fn backoff(spins: &mut u32) {
    if *spins < SPINS {
        std::hint::spin_loop();
        *spins += 1;
    } else {
        std::thread::yield_now();
    }
}

impl Team {
    /// A team of `size` ≥ 1 members.
    pub fn new(size: usize) -> Team {
        let size = size.max(1);
        let inner = Arc::new(Inner {
            size,
            job: UnsafeCell::new(None),
            epoch: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            quit: AtomicBool::new(false),
            poisoned: AtomicBool::new(false),
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        });
        let handles = (1..size)
            .map(|id| {
                let inner = inner.clone();
                std::thread::Builder::new()
                    .name(format!("repose-dem-{id}"))
                    .spawn(move || member(&inner, id))
                    .expect("cannot start a simulation thread")
            })
            .collect();
        Team { inner, handles }
    }

    /// Number of members.
    pub fn size(&self) -> usize {
        self.inner.size
    }

    /// Run `job(id)` on every member `id` in 0..size (0 on the calling thread) and return when all
    /// have finished; a panic in any member is re-raised here.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        let inner = &*self.inner;
        inner.poisoned.store(false, Ordering::Relaxed);
        inner.arrived.store(0, Ordering::Relaxed);
        inner.done.store(0, Ordering::Relaxed);
        // SAFETY: no member reads `job` now (all reported done on the previous job); the pointer
        // is erased to 'static but only used until every member reports done below.
        unsafe {
            *inner.job.get() = Some(std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const Job,
            >(job));
        }
        inner.epoch.fetch_add(1, Ordering::Release);
        for h in &self.handles {
            h.thread().unpark();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        if mine.is_err() {
            inner.poisoned.store(true, Ordering::Release);
        }
        let mut spins = 0;
        while inner.done.load(Ordering::Acquire) + 1 < inner.size {
            backoff(&mut spins);
        }
        // SAFETY: every member has finished with the job.
        unsafe {
            *inner.job.get() = None;
        }
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if inner.poisoned.load(Ordering::Acquire) {
            panic!("a simulation thread panicked");
        }
    }

    /// Wait until every member of the running job has arrived; the last to arrive runs `serial`
    /// first (alone: the others are still waiting), so it may write what they all read next.
    /// Panics (ending the job) if another member panicked.
    pub fn barrier(&self, serial: impl FnOnce()) {
        let inner = &*self.inner;
        let g = inner.generation.load(Ordering::Acquire);
        if inner.arrived.fetch_add(1, Ordering::AcqRel) + 1 == inner.size {
            inner.arrived.store(0, Ordering::Relaxed);
            serial();
            inner.generation.store(g.wrapping_add(1), Ordering::Release);
        } else {
            let _t = crate::profile::time(crate::profile::Phase::Sync);
            let mut spins = 0;
            while inner.generation.load(Ordering::Acquire) == g {
                if inner.poisoned.load(Ordering::Relaxed) {
                    panic!("another simulation thread panicked");
                }
                backoff(&mut spins);
            }
        }
    }

    /// Wait until `ready()` holds (a flag set by another member), or panic if a member panicked.
    pub fn wait_for(&self, ready: impl Fn() -> bool) {
        let _t = crate::profile::time(crate::profile::Phase::Sync);
        let mut spins = 0;
        while !ready() {
            if self.inner.poisoned.load(Ordering::Relaxed) {
                panic!("another simulation thread panicked");
            }
            backoff(&mut spins);
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.inner.quit.store(true, Ordering::Release);
        self.inner.epoch.fetch_add(1, Ordering::Release);
        for h in self.handles.drain(..) {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// The loop of member `id`: wait for a job (spin, yield, then park), run it, report done.
fn member(inner: &Inner, id: usize) {
    let mut seen = 0u64;
    loop {
        let mut idle = 0u32;
        loop {
            let e = inner.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                break;
            }
            if idle < SPINS {
                std::hint::spin_loop();
            } else if idle < SPINS + YIELDS {
                std::thread::yield_now();
            } else {
                std::thread::park();
            }
            idle = idle.saturating_add(1);
        }
        if inner.quit.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: member 0 set the job before bumping the epoch and keeps it alive until every
        // member has reported done.
        let job = unsafe { (*inner.job.get()).expect("a job") };
        let r = catch_unwind(AssertUnwindSafe(|| unsafe { (*job)(id) }));
        if r.is_err() {
            inner.poisoned.store(true, Ordering::Release);
        }
        inner.done.fetch_add(1, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn every_member_runs_and_the_barrier_orders_phases() {
        for size in [1, 2, 3] {
            let team = Team::new(size);
            let hits = AtomicU64::new(0);
            let phase2_saw = AtomicU64::new(u64::MAX);
            for _ in 0..50 {
                hits.store(0, Ordering::Relaxed);
                team.run(&|id| {
                    hits.fetch_add(1 << (8 * id), Ordering::Relaxed);
                    team.barrier(|| {});
                    // after the barrier every member's first phase is visible
                    phase2_saw.store(hits.load(Ordering::Relaxed), Ordering::Relaxed);
                });
                let all: u64 = (0..size).map(|id| 1u64 << (8 * id)).sum();
                assert_eq!(hits.load(Ordering::Relaxed), all);
                assert_eq!(phase2_saw.load(Ordering::Relaxed), all);
            }
        }
    }

    #[test]
    fn a_panicking_member_is_reported_and_the_team_stays_usable() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|id| {
                if id == 1 {
                    panic!("member 1 fails");
                }
                team.barrier(|| {});
            })
        }));
        assert!(r.is_err());
        let n = AtomicUsize::new(0);
        team.run(&|_| {
            n.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(n.load(Ordering::Relaxed), 2);
    }
}
