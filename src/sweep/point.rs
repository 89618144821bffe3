//! One grid point of a sweep: what its run folder holds, running it as a child `repose
//! simulate`, and reading its row of sweep.csv.
use super::Sweep;
use crate::children::Children;
use crate::engine::Engine;
use crate::grid::{Point, Row};
use crate::run_dir::{self, RunDir, RunState};
use anyhow::{anyhow, bail, Context, Result};
use repose_vision::result::HeapMeasurement;
use std::path::Path;
use std::process::{Command, Stdio};

/// What a grid point's folder holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PointStatus {
    /// No usable run yet: start one.
    Fresh,
    /// An interrupted run (with a checkpoint, or stopped before its first): resume it.
    Interrupted,
    /// A finished, measured run of this very point's case.
    Finished,
    /// Another live process is running the point; the message names it.
    Busy(String),
    /// A run that cannot be used (finished without a measurement, or made with another case);
    /// the message says why.
    Unusable(String),
}

/// The state of the run folder `dir` of a grid point whose resolved case has the key `key`
/// (see [`run_dir::case_key`]) and which runs with `engine`: a run made with another case or by
/// another engine is never taken as this point's.
pub fn point_status(dir: &Path, key: &str, engine: Engine) -> PointStatus {
    let run = RunDir::new(dir);
    if let Some(h) = run.busy_with() {
        return PointStatus::Busy(format!(
            "{}: being run by {}; not started again",
            dir.display(),
            h.describe()
        ));
    }
    let state = run.state();
    if state == RunState::Empty {
        return PointStatus::Fresh;
    }
    match run.recorded_case_key() {
        Ok(Some(k)) if k == key => {}
        Ok(Some(k)) => {
            return PointStatus::Unusable(format!(
                "{}: holds a run of a different case (case key {k}; this point's case has key {key}), \
                 so its results do not belong to this sweep; use another --out, or remove the folder to run the point again",
                dir.display()
            ))
        }
        Ok(None) => {
            return PointStatus::Unusable(format!(
                "{}: holds a run without its {} (cannot tell which case it ran); remove the folder to run the point again",
                dir.display(),
                run_dir::CASE_TOML
            ))
        }
        Err(e) => return PointStatus::Unusable(format!("{e:#}")),
    }
    match crate::engine::folder_engine(&run) {
        Some(e) if e != engine => {
            return PointStatus::Unusable(format!(
                "{}: holds a run made by {e}, but this point runs with --engine {engine}; use another --out, or remove the folder to run the point again",
                dir.display()
            ))
        }
        _ => {}
    }
    match state {
        RunState::Interrupted | RunState::Started => PointStatus::Interrupted,
        _ if run.path(run_dir::MEASUREMENT_JSON).is_file() => PointStatus::Finished,
        _ => PointStatus::Unusable(format!(
            "{}: the run finished but wrote no {} (the heap could not be measured?); remove the folder to run the point again",
            dir.display(),
            run_dir::MEASUREMENT_JSON
        )),
    }
}

/// Reads a finished point's row of sweep.csv from its run folder (measurement.json, run.json).
pub fn read_row(dir: &Path, point: &Point) -> Result<Row> {
    let run = RunDir::new(dir);
    let m_path = run.path(run_dir::MEASUREMENT_JSON);
    let text = std::fs::read_to_string(&m_path)
        .with_context(|| format!("{}: cannot read", m_path.display()))?;
    let m: HeapMeasurement = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a repose measurement", m_path.display()))?;
    let angles = m.all_stats();
    let s = m.summary.ok_or_else(|| {
        anyhow!(
            "{}: no view of the heap could be measured",
            m_path.display()
        )
    })?;
    let run = crate::run_summary::RunSummary::read(dir)?;
    let angles = angles.ok_or_else(|| {
        anyhow!(
            "{}: the summary lacks a method's angle and no view is there to compute it",
            m_path.display()
        )
    })?;
    let row = Row {
        index: point.index,
        values: point.values.clone(),
        angles: angles.map(|_, a| (a.mean, a.std)),
        height_mm: s.height_mm.mean,
        particles_on_plate: run.particles_on_plate as u64,
        wall_s: run.wall_s,
        silhouette: None,
    };
    let mut finite: Vec<f64> = row.angles.iter().flat_map(|(_, &(m, s))| [m, s]).collect();
    finite.extend([row.height_mm, row.wall_s]);
    if finite.iter().any(|v| !v.is_finite()) {
        bail!(
            "{}: the summary holds a non-finite angle or height",
            m_path.display()
        );
    }
    Ok(row)
}

impl Sweep {
    /// The state of a point's folder (see [`point_status`]).
    pub fn status(&self, p: &Point) -> PointStatus {
        match self.point_key(p) {
            Ok(key) => point_status(&self.point_dir(p), &key, self.engine.engine),
            Err(e) => PointStatus::Unusable(format!("{e:#}")),
        }
    }

    /// Runs one point to the end as a child `repose simulate` (fresh or resumed, per its folder;
    /// with the sweep's engine) with `threads` threads (MPI ranks for LIGGGHTS), its messages going to [`Sweep::log_path`], and reads its row.
    /// The child stops with this process (see [`crate::children`]).
    pub fn run_point(
        &self,
        exe: &Path,
        p: &Point,
        threads: usize,
        children: &Children,
    ) -> Result<Row> {
        let dir = self.point_dir(p);
        let mut cmd = Command::new(exe);
        cmd.arg("simulate");
        match self.status(p) {
            PointStatus::Finished => return self.row(&dir, p),
            PointStatus::Unusable(why) | PointStatus::Busy(why) => bail!("{why}"),
            PointStatus::Interrupted => {
                cmd.arg("--resume").arg(&dir);
            }
            PointStatus::Fresh => {
                cmd.arg("--config").arg(&self.config);
                for o in self.overrides(p) {
                    cmd.arg("--set").arg(o);
                }
                // Nothing finished is in the folder (else it would not be Fresh): replacing is safe.
                cmd.arg("--out").arg(&dir).arg("--overwrite");
                if self.force {
                    cmd.arg("--force");
                }
                cmd.args(self.engine.child_args());
            }
        }
        cmd.arg("--threads").arg(threads.to_string());
        let log_path = self.log_path(p);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("{}: cannot open the log", log_path.display()))?;
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(log);
        let child = children
            .spawn(&mut cmd)
            .with_context(|| format!("cannot start {}", exe.display()))?;
        let exit = children
            .wait(child)
            .with_context(|| format!("{}: lost the run", dir.display()))?;
        if !exit.success() {
            bail!(
                "`repose simulate` failed ({exit}); last messages ({}):\n{}",
                log_path.display(),
                tail(&log_path, 6)
            );
        }
        match self.status(p) {
            PointStatus::Finished => self.row(&dir, p),
            PointStatus::Unusable(why) => {
                bail!("{why} (did the case file change during the sweep?)")
            }
            _ => bail!(
                "{}: `repose simulate` ended without writing {}",
                dir.display(),
                run_dir::RUN_JSON
            ),
        }
    }
}

/// The last `n` lines of a text file (empty if unreadable).
fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use repose_dem::case::Case;
    use repose_dem::checkpoint;

    #[test]
    fn point_status_follows_the_folder_and_the_case() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p");
        let case = Case::from_toml_str("[particles]\ncount = 10\n", "t", &[], false).unwrap();
        let other = Case::from_toml_str("[particles]\ncount = 11\n", "t", &[], false).unwrap();
        let key = run_dir::case_key(&case);
        assert_eq!(point_status(&p, &key, Engine::Repose), PointStatus::Fresh);
        let run = RunDir::new(&p);
        std::fs::create_dir_all(run.work()).unwrap();
        assert_eq!(point_status(&p, &key, Engine::Repose), PointStatus::Fresh);
        std::fs::write(run.work_path(run_dir::CASE_TOML), case.to_toml()).unwrap();
        assert_eq!(
            point_status(&p, &key, Engine::Repose),
            PointStatus::Interrupted
        );
        checkpoint::save(&run.work(), &1u8).unwrap();
        assert_eq!(
            point_status(&p, &key, Engine::Repose),
            PointStatus::Interrupted
        );
        // A LIGGGHTS run in progress is not a repose point's, and the other way round.
        crate::engine::mark_engine(&run, Engine::Liggghts).unwrap();
        assert!(
            matches!(point_status(&p, &key, Engine::Repose), PointStatus::Unusable(m) if m.contains("made by liggghts"))
        );
        assert_eq!(
            point_status(&p, &key, Engine::Liggghts),
            PointStatus::Interrupted
        );
        std::fs::remove_file(run.work_path(crate::engine::ENGINE_MARK)).unwrap();
        // Another case in the folder: never this point's, whatever its state.
        let other_key = run_dir::case_key(&other);
        assert!(
            matches!(point_status(&p, &other_key, Engine::Repose), PointStatus::Unusable(m) if m.contains("different case"))
        );
        std::fs::write(run.path(run_dir::RUN_JSON), b"{}").unwrap();
        std::fs::write(run.path(run_dir::MEASUREMENT_JSON), b"{}").unwrap();
        // Results moved but not the checkpoint: the publishing was interrupted.
        assert_eq!(
            point_status(&p, &key, Engine::Repose),
            PointStatus::Interrupted
        );
        std::fs::rename(
            run.work_path(run_dir::CASE_TOML),
            run.path(run_dir::CASE_TOML),
        )
        .unwrap();
        std::fs::remove_dir_all(run.work()).unwrap();
        assert_eq!(
            point_status(&p, &key, Engine::Repose),
            PointStatus::Finished
        );
        // ... but not a LIGGGHTS point's
        assert!(
            matches!(point_status(&p, &key, Engine::Liggghts), PointStatus::Unusable(m) if m.contains("made by repose"))
        );
        assert!(matches!(
            point_status(&p, &other_key, Engine::Repose),
            PointStatus::Unusable(_)
        ));
        std::fs::remove_file(run.path(run_dir::MEASUREMENT_JSON)).unwrap();
        assert!(matches!(
            point_status(&p, &key, Engine::Repose),
            PointStatus::Unusable(_)
        ));
    }

    #[test]
    fn a_point_being_run_by_a_live_process_is_busy() {
        let d = tempfile::tempdir().unwrap();
        let run = RunDir::new(d.path().join("p"));
        let _lock = run.lock().unwrap();
        let key = "0".repeat(16);
        assert!(
            matches!(point_status(run.root(), &key, Engine::Repose), PointStatus::Busy(m) if m.contains("being run by PID"))
        );
    }
}
