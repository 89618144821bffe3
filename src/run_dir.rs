//! The run folder of `repose simulate` (also each point of a sweep and each demo): its layout,
//! its state, the lock held while a process writes it, and the crash-safe publishing of the
//! finished results. Every file name of a run folder is defined here.
//!
//! A run writes into `DIR/.partial/` (the work folder) while it goes on: `case.toml` at once,
//! then snapshots and checkpoints. At the end the final files are written there too, and
//! [`RunDir::publish`] moves them into `DIR`. Every step is crash-safe, and `--resume` can redo
//! any of them: as long as the work folder holds a checkpoint, the run is not finished and
//! resuming regenerates every result from it; `run.json` is moved last but the checkpoint, so a
//! `run.json` beside no work checkpoint is a finished run.
mod crash_point;
mod lock;

pub use crash_point::crash_point;
pub use lock::{Holder, RunLock};

use anyhow::{Context, Result};
use repose_dem::atomic;
use repose_dem::case::Case;
use repose_dem::checkpoint;
use std::path::{Path, PathBuf};

/// The resolved case.
pub const CASE_TOML: &str = "case.toml";
/// The run summary; its presence (with no work checkpoint) marks a finished run.
pub const RUN_JSON: &str = "run.json";
/// The final heap (LAMMPS `dump custom`).
pub const HEAP_DUMP: &str = "heap.dump";
/// ParaView snapshots.
pub const VTK: &str = "vtk";
/// The rendered views of the final heap.
pub const VIEWS: &str = crate::sim_measure::VIEWS_DIR;
/// The overlays of the views.
pub const OVERLAYS: &str = crate::sim_measure::OVERLAYS_DIR;
/// The measurement of the views.
pub const MEASUREMENT_JSON: &str = crate::sim_measure::MEASUREMENT_JSON;
/// The settled bed, before the lift (a packing for `--from-packing`).
pub const SETTLED_DUMP: &str = "settled.dump";
/// The bed a `--from-packing` run started from (a copy).
pub const PACKING_DUMP: &str = "packing.dump";
/// The angle-versus-time picture.
pub const ANGLE_HISTORY_PNG: &str = "angle_history.png";
/// The HTML report (`repose simulate --report`, written after the run is published).
pub const REPORT_HTML: &str = "report.html";
/// The last checkpoint (kept for a later `--resume` after a crash while publishing).
pub const CHECKPOINT: &str = checkpoint::FILE_NAME;
/// The work folder.
pub const PARTIAL: &str = ".partial";
/// The lock file.
pub const LOCK: &str = ".lock";

/// The results of a run, in publishing order (run.json, then the checkpoint, come last).
const RESULTS: &[&str] = &[
    CASE_TOML,
    PACKING_DUMP,
    SETTLED_DUMP,
    HEAP_DUMP,
    VTK,
    VIEWS,
    OVERLAYS,
    MEASUREMENT_JSON,
    ANGLE_HISTORY_PNG,
    crate::engine::LIGGGHTS_DIR,
    RUN_JSON,
    CHECKPOINT,
];

/// What a run folder holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunState {
    /// No run.
    Empty,
    /// A run stopped before its first checkpoint: the work folder holds its case, and
    /// `--resume` starts it again.
    Started,
    /// A run stopped after a checkpoint (possibly while publishing its results): `--resume`
    /// continues it.
    Interrupted,
    /// A finished run.
    Finished,
}

/// A run folder.
#[derive(Clone, Debug)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The run folder at `root` (nothing is created).
    pub fn new(root: impl Into<PathBuf>) -> RunDir {
        RunDir { root: root.into() }
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A file or folder of the results, e.g. `run.path(RUN_JSON)`.
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// The work folder.
    pub fn work(&self) -> PathBuf {
        self.root.join(PARTIAL)
    }

    /// A file or folder in the work folder.
    pub fn work_path(&self, name: &str) -> PathBuf {
        self.work().join(name)
    }

    /// What the folder holds.
    pub fn state(&self) -> RunState {
        if checkpoint::exists_in(&self.work()) {
            RunState::Interrupted
        } else if self.work_path(CASE_TOML).is_file() {
            RunState::Started
        } else if self.path(RUN_JSON).is_file() {
            RunState::Finished
        } else {
            RunState::Empty
        }
    }

    /// The results (and work folder) of an earlier run present in the folder.
    pub fn earlier_results(&self) -> Vec<&'static str> {
        RESULTS
            .iter()
            .chain(&[REPORT_HTML])
            .copied()
            .chain([PARTIAL])
            .filter(|n| self.path(n).exists())
            .collect()
    }

    /// Creates the folder if needed and takes its lock (see [`lock`]).
    pub fn lock(&self) -> Result<RunLock> {
        if self.root.exists() && !self.root.is_dir() {
            anyhow::bail!(
                "{}: the output path exists and is not a folder",
                self.root.display()
            );
        }
        std::fs::create_dir_all(&self.root)
            .with_context(|| format!("{}: cannot create the run folder", self.root.display()))?;
        let lock = lock::acquire(&self.root)?;
        crash_point("locked");
        Ok(lock)
    }

    /// The live process writing this folder, when one on this host is known to be (no lock is
    /// taken, so this never disturbs a process about to take it).
    pub fn busy_with(&self) -> Option<Holder> {
        lock::recorded_holder(&self.root).filter(|h| h.is_alive_here() == Some(true))
    }

    /// Empties the work folder (for a fresh run; the caller holds the lock).
    pub fn clear_work(&self) -> Result<()> {
        let work = self.work();
        if work.exists() {
            std::fs::remove_dir_all(&work).with_context(|| {
                format!("{}: cannot remove the old work folder", work.display())
            })?;
        }
        std::fs::create_dir_all(&work)
            .with_context(|| format!("{}: cannot create the work folder", work.display()))
    }

    /// Writes a file of the work folder atomically.
    pub fn write_work_file(&self, name: &str, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.work_path(name), bytes)
    }

    /// The key of the case this folder's run was made with (see [`case_key`]): from the work
    /// folder's case.toml when there is one, else from the published one; `None` without either.
    pub fn recorded_case_key(&self) -> Result<Option<String>> {
        let path = [self.work_path(CASE_TOML), self.path(CASE_TOML)]
            .into_iter()
            .find(|p| p.is_file());
        let Some(path) = path else { return Ok(None) };
        let case = Case::load(&path, &[], false)
            .with_context(|| format!("{}: the run's case cannot be read", path.display()))?;
        Ok(Some(case_key(&case)))
    }

    /// Moves the finished results from the work folder into the run folder (the caller holds
    /// the lock). Each step is atomic and durable; killed at any point, the work folder still
    /// holds the checkpoint until the very last move, so `--resume` redoes the publishing.
    pub fn publish(&self) -> Result<()> {
        let work = self.work();
        let ctx = |p: &Path| format!("{}: cannot move the result into place", p.display());
        atomic::sync_tree(&work).with_context(|| ctx(&work))?;
        crash_point("publish");
        // From here the folder is visibly unfinished: the old run.json (if any) goes first.
        let done = self.path(RUN_JSON);
        if done.exists() {
            std::fs::remove_file(&done).with_context(|| ctx(&done))?;
            atomic::sync_dir(&self.root).with_context(|| ctx(&done))?;
            crash_point("publish");
        }
        // a report describes the results it was made from: an earlier run's goes with them
        let report = self.path(REPORT_HTML);
        if report.exists() {
            std::fs::remove_file(&report).with_context(|| ctx(&report))?;
        }
        for name in RESULTS
            .iter()
            .filter(|n| ![RUN_JSON, CHECKPOINT].contains(n))
        {
            self.publish_one(name)
                .with_context(|| ctx(&self.path(name)))?;
            crash_point("publish");
        }
        // The previous checkpoint goes before the last one moves, so that a work folder with a
        // checkpoint always holds the final one.
        let prev = checkpoint::prev_path_in(&work);
        if prev.exists() {
            std::fs::remove_file(&prev).with_context(|| ctx(&prev))?;
        }
        for name in [RUN_JSON, CHECKPOINT] {
            let dst = self.path(name);
            atomic::rename_durable(&self.work_path(name), &dst).with_context(|| ctx(&dst))?;
            crash_point("publish");
        }
        // What is left in the work folder (temporaries) is garbage now; take it out of the way
        // in one atomic step first, so that no half-removed work folder can remain.
        let trash = self.path(".partial.done");
        if trash.exists() {
            std::fs::remove_dir_all(&trash).with_context(|| ctx(&trash))?;
        }
        atomic::rename_durable(&work, &trash).with_context(|| ctx(&work))?;
        crash_point("publish");
        std::fs::remove_dir_all(&trash).with_context(|| ctx(&trash))?;
        atomic::sync_dir(&self.root).with_context(|| ctx(&self.root))
    }

    /// Moves one result into place: a file by a rename over its predecessor, a folder by a swap
    /// through `.old-NAME`; a result this run does not have is removed from the folder.
    fn publish_one(&self, name: &str) -> std::io::Result<()> {
        let (src, dst) = (self.work_path(name), self.path(name));
        let old = self.path(&format!(".old-{name}"));
        if old.exists() {
            // Left by a publishing killed in the middle of a swap: the old copy is garbage.
            std::fs::remove_dir_all(&old)?;
        }
        if src.is_dir() {
            if dst.exists() {
                atomic::rename_durable(&dst, &old)?;
                crash_point("swap");
            }
            atomic::rename_durable(&src, &dst)?;
            if old.exists() {
                crash_point("swap");
                std::fs::remove_dir_all(&old)?;
            }
        } else if src.exists() {
            atomic::rename_durable(&src, &dst)?;
        } else if dst.is_dir() {
            std::fs::remove_dir_all(&dst)?;
        } else if dst.exists() {
            std::fs::remove_file(&dst)?;
        }
        Ok(())
    }

    /// Removes what a run killed after its results were complete left behind (the work folder
    /// in the middle of its removal). Returns whether there was anything.
    pub fn remove_leftovers(&self) -> Result<bool> {
        let mut any = false;
        for p in [self.work(), self.path(".partial.done")] {
            if p.exists() {
                std::fs::remove_dir_all(&p)
                    .with_context(|| format!("{}: cannot remove", p.display()))?;
                any = true;
            }
        }
        Ok(any)
    }
}

/// Writes a file atomically and durably (the one way the commands replace a file; see
/// [`repose_dem::atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic::write_atomic(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

/// A key of a resolved case: 16 hex digits of the 64-bit FNV-1a hash of its TOML text. Results
/// that depend on the case (a sweep's points) are accepted only under the same key, so a
/// changed case never reuses them. Stable across runs and machines (unlike `std`'s hasher).
pub fn case_key(case: &Case) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in case.to_toml().bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny_case() -> Case {
        Case::from_toml_str("[particles]\ncount = 10\n", "t", &[], false).unwrap()
    }

    #[test]
    fn the_case_key_follows_the_resolved_case() {
        let a = tiny_case();
        let b = Case::from_toml_str("[particles]\ncount = 10\n", "t", &[], false).unwrap();
        assert_eq!(case_key(&a), case_key(&b));
        let c = Case::from_toml_str("[particles]\ncount = 11\n", "t", &[], false).unwrap();
        assert_ne!(case_key(&a), case_key(&c));
        // The published case.toml reloads to the same key.
        let d = Case::from_toml_str(&a.to_toml(), "t", &[], false).unwrap();
        assert_eq!(case_key(&a), case_key(&d));
        assert_eq!(case_key(&a).len(), 16);
    }

    #[test]
    fn states_follow_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path().join("r"));
        assert_eq!(run.state(), RunState::Empty);
        let _lock = run.lock().unwrap();
        run.clear_work().unwrap();
        run.write_work_file(CASE_TOML, tiny_case().to_toml().as_bytes())
            .unwrap();
        assert_eq!(run.state(), RunState::Started);
        assert_eq!(
            run.recorded_case_key().unwrap(),
            Some(case_key(&tiny_case()))
        );
        checkpoint::save(&run.work(), &1u8).unwrap();
        assert_eq!(run.state(), RunState::Interrupted);
        run.write_work_file(RUN_JSON, b"{}").unwrap();
        run.write_work_file(HEAP_DUMP, b"heap").unwrap();
        std::fs::create_dir_all(run.work_path(VIEWS)).unwrap();
        std::fs::write(run.work_path(VIEWS).join("view_00.png"), b"v").unwrap();
        // An earlier run's results: replaced, and those the new run lacks removed.
        std::fs::create_dir_all(run.path(VIEWS)).unwrap();
        std::fs::write(run.path(VIEWS).join("old.png"), b"o").unwrap();
        std::fs::write(run.path(ANGLE_HISTORY_PNG), b"old").unwrap();
        run.publish().unwrap();
        assert_eq!(run.state(), RunState::Finished);
        assert!(run.path(VIEWS).join("view_00.png").exists());
        assert!(!run.path(VIEWS).join("old.png").exists());
        assert!(!run.path(ANGLE_HISTORY_PNG).exists());
        assert_eq!(std::fs::read(run.path(HEAP_DUMP)).unwrap(), b"heap");
        let mut names: Vec<String> = std::fs::read_dir(run.root())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            [LOCK, CASE_TOML, CHECKPOINT, HEAP_DUMP, RUN_JSON, VIEWS]
        );
        assert!(!run.remove_leftovers().unwrap());
    }
}
