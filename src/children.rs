//! Child processes that never outlive their parent (the runs of a sweep, LIGGGHTS' mpirun).
//!
//! - SIGINT, SIGTERM and SIGHUP sent to the parent are forwarded to every running child as
//!   SIGTERM, and no new child is started: [`with_forwarded_signals`].
//! - Each child runs in its own process group (so a Ctrl-C at the terminal reaches the parent
//!   only, which stops the children in order), and asks the kernel to send it SIGTERM when the
//!   parent dies, even by SIGKILL (`PR_SET_PDEATHSIG`, Linux).
//! - A child starts with no signal blocked, though the stop signals are blocked in the threads
//!   that start it (a child that does not take them with sigwait would never see SIGTERM).
//!
//! A stopped child of a sweep is a stopped `repose simulate`: it writes a checkpoint and exits,
//! and the next sweep resumes it. `repose simulate` uses the same watcher as its own stop flag
//! ([`Children::stopped_by`]), and for its own child with `--engine liggghts`: `mpirun`, which
//! stops LIGGGHTS' ranks when it gets SIGTERM.
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Mutex;

/// The running children of this process and whether a signal asked them to stop.
#[derive(Default)]
pub struct Children {
    pids: Mutex<Vec<u32>>,
    /// The signal that stopped the work (0: none).
    signal: AtomicI32,
}

impl Children {
    /// No children, no signal yet (usable in a `static`).
    pub const fn new() -> Self {
        Children {
            pids: Mutex::new(Vec::new()),
            signal: AtomicI32::new(0),
        }
    }

    /// The signal that asked the work to stop, if one did.
    pub fn stopped_by(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }

    /// Starts `cmd` as a child that stops with this process (see the module notes).
    pub fn spawn(&self, cmd: &mut Command) -> std::io::Result<Child> {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
        #[cfg(target_os = "linux")]
        {
            let parent = std::process::id() as libc::pid_t;
            // SAFETY: between fork and exec the closure only makes async-signal-safe system
            // calls (sigprocmask, prctl, getppid, raise) on a set made before the fork.
            let unblocked = empty_set();
            unsafe {
                cmd.pre_exec(move || {
                    // The stop signals are blocked in the threads of [`with_forwarded_signals`],
                    // and a child inherits the mask: a child that does not take them with
                    // sigwait, as `repose simulate` does, would never see SIGTERM (mpirun
                    // ignored it and ran LIGGGHTS to its end).
                    libc::sigprocmask(libc::SIG_SETMASK, &unblocked, std::ptr::null_mut());
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    // The parent may have died before the request was made.
                    if libc::getppid() != parent {
                        libc::raise(libc::SIGTERM);
                    }
                    Ok(())
                });
            }
        }
        let mut pids = self.pids.lock().unwrap_or_else(|e| e.into_inner());
        let child = cmd.spawn()?;
        pids.push(child.id());
        if self.stopped_by().is_some() {
            terminate(child.id());
        }
        Ok(child)
    }

    /// Waits for a child started by [`Children::spawn`].
    pub fn wait(&self, mut child: Child) -> std::io::Result<ExitStatus> {
        let status = child.wait();
        self.pids
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|&p| p != child.id());
        status
    }

    /// Records `signal` and sends SIGTERM to every running child.
    fn stop(&self, signal: i32) {
        self.signal.store(signal, Ordering::SeqCst);
        for &pid in self.pids.lock().unwrap_or_else(|e| e.into_inner()).iter() {
            terminate(pid);
        }
    }
}

/// SIGTERM to the process group of a child (its own, see [`Children::spawn`]).
fn terminate(pid: u32) {
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: kill(2) has no memory-safety preconditions.
        unsafe {
            libc::kill(-pid, libc::SIGTERM);
        }
    }
}

/// The signals that stop a sweep.
const STOP_SIGNALS: [i32; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// The empty signal set.
fn empty_set() -> libc::sigset_t {
    // SAFETY: sigemptyset initialises a local set.
    unsafe {
        let mut set = std::mem::zeroed::<libc::sigset_t>();
        libc::sigemptyset(&mut set);
        set
    }
}

fn stop_set() -> libc::sigset_t {
    // SAFETY: sigemptyset/sigaddset initialise and fill a local set.
    unsafe {
        let mut set = std::mem::zeroed::<libc::sigset_t>();
        libc::sigemptyset(&mut set);
        for s in STOP_SIGNALS {
            libc::sigaddset(&mut set, s);
        }
        set
    }
}

/// Runs `work` with SIGINT, SIGTERM and SIGHUP turned into [`Children::stop`]: the signals are
/// blocked in this thread (and so in the threads it starts) and taken by a watcher thread.
/// Call it before starting any thread that should not receive them.
pub fn with_forwarded_signals<R>(children: &Children, work: impl FnOnce() -> R) -> R {
    let set = stop_set();
    let mut old = stop_set();
    // SAFETY: pthread_sigmask with valid sets.
    unsafe {
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
    }
    // the old mask comes back however `work` ends, a panic included
    let _restore = OnDrop(move || {
        // SAFETY: restores the mask saved above.
        unsafe {
            libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        }
    });
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let timeout = libc::timespec {
                tv_sec: 0,
                tv_nsec: 100_000_000,
            };
            while !done.load(Ordering::SeqCst) {
                // SAFETY: sigtimedwait with a valid set and timeout; no siginfo wanted.
                let s = unsafe { libc::sigtimedwait(&set, std::ptr::null_mut(), &timeout) };
                if s > 0 {
                    children.stop(s);
                }
            }
        });
        // the watcher ends however `work` ends: a panic in `work` must not leave the scope
        // waiting for it forever (with the stop signals blocked, the process could then be
        // stopped only by SIGKILL)
        let _stop_watcher = OnDrop(|| done.store(true, Ordering::SeqCst));
        work()
    })
}

/// Runs a closure when dropped, also while unwinding from a panic.
struct OnDrop<F: FnMut()>(F);

impl<F: FnMut()> Drop for OnDrop<F> {
    fn drop(&mut self) {
        (self.0)()
    }
}

/// A signal's name for messages.
pub fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stopping_terminates_the_running_children_and_those_started_after() {
        use std::os::unix::process::ExitStatusExt;
        let children = Children::default();
        let first = children.spawn(Command::new("sleep").arg("30")).unwrap();
        children.stop(libc::SIGTERM);
        assert_eq!(children.wait(first).unwrap().signal(), Some(libc::SIGTERM));
        let late = children.spawn(Command::new("sleep").arg("30")).unwrap();
        assert_eq!(children.wait(late).unwrap().signal(), Some(libc::SIGTERM));
        assert_eq!(children.stopped_by(), Some(libc::SIGTERM));
        assert!(children.pids.lock().unwrap().is_empty());
        assert_eq!(signal_name(libc::SIGTERM), "SIGTERM");
    }

    #[test]
    fn a_child_starts_with_no_signal_blocked_though_the_work_blocks_the_stop_signals() {
        // the mask of the child, as the kernel reports it (hex); not through a shell, which
        // may clear its mask itself (dash does)
        let blocked = with_forwarded_signals(&Children::default(), || {
            let children = Children::default();
            let mut cmd = Command::new("grep");
            cmd.args(["SigBlk", "/proc/self/status"])
                .stdout(std::process::Stdio::piped());
            let child = children.spawn(&mut cmd).unwrap();
            let out = child.wait_with_output().unwrap();
            String::from_utf8(out.stdout).unwrap()
        });
        let mask = u64::from_str_radix(blocked.trim().trim_start_matches("SigBlk:").trim(), 16)
            .unwrap_or_else(|e| panic!("{blocked:?}: {e}"));
        assert_eq!(mask, 0, "the child inherited blocked signals: {blocked}");
    }

    #[test]
    fn a_panic_in_the_work_is_passed_on_instead_of_hanging_the_watcher() {
        // on the build before the fix the watcher thread never ended and this thread waited
        // for it forever: the receiver below then gets nothing
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let children = Children::default();
            let r = std::panic::catch_unwind(|| {
                with_forwarded_signals(&children, || -> u32 { panic!("a worker's bug") })
            });
            let _ = tx.send(r.is_err());
        });
        let panicked = rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("with_forwarded_signals did not return after its work panicked");
        assert!(panicked, "the panic was not passed on");
        // and a work that ends normally still gives its value
        assert_eq!(with_forwarded_signals(&Children::default(), || 7), 7);
    }
}
