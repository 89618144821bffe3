//! The lock of a run folder: one process at a time writes a run folder.
//!
//! The lock is an advisory `flock` on `DIR/.lock`, which the kernel releases whenever the
//! holder ends (even by SIGKILL), so a lock can never outlive its process. The file also
//! records who holds it (PID, host, start time, command line) for the messages: a second writer
//! is refused naming the holder, and a lock file left by a process that is gone is taken over
//! with a note. The holder removes the file when it is done.
use anyhow::{bail, Context, Result};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Who holds (or held) a lock, as recorded in the lock file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// Start of the holding, s since the Unix epoch.
    pub started_unix: u64,
    /// The holder's command line.
    pub command: String,
}

impl Holder {
    /// This process, now.
    fn this_process() -> Holder {
        let mut command = std::env::args().collect::<Vec<_>>().join(" ");
        if command.len() > 300 {
            let cut = (0..=300)
                .rev()
                .find(|&i| command.is_char_boundary(i))
                .unwrap_or(0);
            command.truncate(cut);
            command.push('…');
        }
        Holder {
            pid: std::process::id(),
            host: host_name(),
            started_unix: now_unix(),
            command,
        }
    }

    /// The lock file's text.
    fn to_text(&self) -> String {
        format!(
            "pid = {}\nhost = {}\nstarted_unix = {}\ncommand = {}\n",
            self.pid, self.host, self.started_unix, self.command
        )
    }

    /// Reads a lock file's text (`None` when it is empty or not one).
    pub fn parse(text: &str) -> Option<Holder> {
        let field = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key)?.trim_start().strip_prefix('='))
                .map(|v| v.trim().to_string())
        };
        Some(Holder {
            pid: field("pid")?.parse().ok()?,
            host: field("host")?,
            started_unix: field("started_unix")?.parse().ok()?,
            command: field("command").unwrap_or_default(),
        })
    }

    /// "PID 12 on host h, started 3 min ago (repose simulate ...)".
    pub fn describe(&self) -> String {
        let ago = now_unix().saturating_sub(self.started_unix);
        format!(
            "PID {} on host {}, started {} ago ({})",
            self.pid,
            self.host,
            duration(ago),
            self.command
        )
    }

    /// Whether the process is alive, when that can be told (same host): a probe that takes no
    /// lock, for callers that only want to know whether to leave a folder alone.
    pub fn is_alive_here(&self) -> Option<bool> {
        if self.host != host_name() {
            return None;
        }
        let pid = i32::try_from(self.pid).ok()?;
        // SAFETY: kill(pid, 0) only checks whether the process exists.
        let r = unsafe { libc::kill(pid, 0) };
        Some(r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
    }
}

/// A held lock; released (and its file removed) when dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
}

/// Takes the lock of the run folder `dir` (which must exist), or fails naming the holder.
pub fn acquire(dir: &Path) -> Result<RunLock> {
    let path = dir.join(super::LOCK);
    let ctx = || format!("{}: cannot take the lock of the run folder", path.display());
    loop {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(ctx)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder =
                    read_holder(&mut file).map_or("another process".to_string(), |h| h.describe());
                bail!(
                    "{}: the run folder is in use: {holder} is writing it; wait for it to end or stop it \
                     (a folder is written by one process at a time; lock file {})",
                    dir.display(),
                    path.display()
                );
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(e).with_context(ctx),
        }
        // The holder removes the file when it is done: if it did so between our open and our
        // lock, we locked a file that no longer has a name. Start again with the new one.
        let current = std::fs::metadata(&path).ok();
        let ours = file.metadata().with_context(ctx)?;
        if current.is_none_or(|m| m.ino() != ours.ino() || m.dev() != ours.dev()) {
            continue;
        }
        if let Some(old) = read_holder(&mut file) {
            eprintln!(
                "note: {}: taking over the lock left by {}, which is no longer running",
                dir.display(),
                old.describe()
            );
        }
        let text = Holder::this_process().to_text();
        file.set_len(0)
            .and_then(|_| file.rewind())
            .and_then(|_| file.write_all(text.as_bytes()))
            .and_then(|_| file.sync_all())
            .with_context(ctx)?;
        return Ok(RunLock { file, path });
    }
}

/// The holder recorded in the lock file of `dir`, if the file exists and names one.
pub fn recorded_holder(dir: &Path) -> Option<Holder> {
    let mut f = File::open(dir.join(super::LOCK)).ok()?;
    read_holder(&mut f)
}

fn read_holder(file: &mut File) -> Option<Holder> {
    let mut text = String::new();
    file.rewind().ok()?;
    file.read_to_string(&mut text).ok()?;
    Holder::parse(&text)
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Remove the file while still holding the lock (a waiting process then sees that its
        // file has no name and retries), but only if it is still ours.
        let ours = self.file.metadata().ok();
        let current = std::fs::metadata(&self.path).ok();
        if let (Some(a), Some(b)) = (ours, current) {
            if a.ino() == b.ino() && a.dev() == b.dev() {
                let _ = std::fs::remove_file(&self.path);
            }
        }
    }
}

fn now_unix() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// This machine's host name ("?" when unknown).
pub fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it or fails.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if r != 0 {
        return "?".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// "42 s", "3 min", "2.5 h".
fn duration(s: u64) -> String {
    match s {
        0..=119 => format!("{s} s"),
        120..=7199 => format!("{} min", s / 60),
        _ => format!("{:.1} h", s as f64 / 3600.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let lock = acquire(dir.path()).unwrap();
        let text = std::fs::read_to_string(dir.path().join(super::super::LOCK)).unwrap();
        let h = Holder::parse(&text).unwrap();
        assert_eq!(h.pid, std::process::id());
        assert_eq!(h.is_alive_here(), Some(true));
        let e = acquire(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("PID {}", std::process::id())),
            "{e}"
        );
        drop(lock);
        assert!(!dir.path().join(super::super::LOCK).exists());
        drop(acquire(dir.path()).unwrap());
    }

    #[test]
    fn a_lock_file_left_by_a_dead_process_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let dead = Holder {
            pid: i32::MAX as u32,
            host: host_name(),
            started_unix: 1,
            command: "repose simulate".into(),
        };
        assert_eq!(dead.is_alive_here(), Some(false));
        std::fs::write(dir.path().join(super::super::LOCK), dead.to_text()).unwrap();
        let lock = acquire(dir.path()).unwrap();
        assert_eq!(recorded_holder(dir.path()).unwrap().pid, std::process::id());
        drop(lock);
    }

    #[test]
    fn holders_parse_and_describe() {
        let h =
            Holder::parse("pid = 7\nhost = n1\nstarted_unix = 0\ncommand = repose x\n").unwrap();
        assert_eq!((h.pid, h.host.as_str()), (7, "n1"));
        assert!(h.describe().starts_with("PID 7 on host n1, started "));
        assert_eq!(Holder::parse(""), None);
        assert_eq!(duration(59), "59 s");
        assert_eq!(duration(600), "10 min");
    }
}
