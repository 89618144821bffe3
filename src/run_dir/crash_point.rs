//! Named points at which a test can kill this process with SIGKILL, to prove that a run killed
//! at any of them resumes to the same results (`tests/faults.rs`).
//!
//! `REPOSE_CRASH_AT=<name>#<n>` kills the process at the n-th passage of the point `<name>`;
//! `REPOSE_CRASH_LOG=<file>` appends every passage (`<name>#<n>`) to the file, so that a test
//! can list the points of a whole run first. Without these variables (always, outside the
//! tests) a point costs one check of a value read once.
use std::collections::HashMap;
use std::io::Write;
use std::sync::{Mutex, OnceLock};

struct Config {
    at: Option<String>,
    log: Option<std::path::PathBuf>,
    passages: Mutex<HashMap<&'static str, u32>>,
}

fn config() -> Option<&'static Config> {
    static CONFIG: OnceLock<Option<Config>> = OnceLock::new();
    CONFIG
        .get_or_init(|| {
            let at = std::env::var("REPOSE_CRASH_AT").ok();
            let log = std::env::var_os("REPOSE_CRASH_LOG").map(Into::into);
            (at.is_some() || log.is_some()).then(|| Config {
                at,
                log,
                passages: Mutex::new(HashMap::new()),
            })
        })
        .as_ref()
}

/// Passes the point `name`: see the module notes.
pub fn crash_point(name: &'static str) {
    let Some(c) = config() else { return };
    let n = {
        let mut p = c.passages.lock().unwrap_or_else(|e| e.into_inner());
        let n = p.entry(name).or_insert(0);
        *n += 1;
        *n
    };
    let label = format!("{name}#{n}");
    if let Some(log) = &c.log {
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
        {
            let _ = writeln!(f, "{label}");
        }
    }
    if c.at.as_deref() == Some(label.as_str()) {
        // SAFETY: kill(2) on our own pid has no memory-safety preconditions.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGKILL);
        }
    }
}
