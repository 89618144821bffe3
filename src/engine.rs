//! Which program simulates a case: repose itself, or LIGGGHTS through an exported deck
//! (`--engine liggghts`, for users with a cluster or who want the peer code's heap).
//!
//! `simulate`, `sweep` and `calibrate --photos` take the same [`EngineArgs`]. A run folder made by
//! LIGGGHTS holds its deck folder [`LIGGGHTS_DIR`] among its results, and says so in run.json
//! (`"engine"`) and, while it runs, in its work folder's [`ENGINE_MARK`]; so a folder tells which
//! engine made it ([`folder_engine`]) and a sweep never takes one engine's run as another's.
use crate::run_dir::RunDir;
use serde::{Deserialize, Serialize};

/// The deck folder of a LIGGGHTS run inside its run folder (in.heap, its meshes, log.liggghts,
/// liggghts.out, settled.dump and LIGGGHTS' own heap.dump).
pub const LIGGGHTS_DIR: &str = "liggghts";

/// The simulation engine.
#[derive(
    clap::ValueEnum,
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    Hash,
    schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// repose's own DEM (checkpoints, angle history, angle stop rule)
    #[default]
    Repose,
    /// LIGGGHTS 3.8 on MPI ranks (`mpirun -np N liggghts`): the case exported as a deck, its heap
    /// measured by the same pipeline
    Liggghts,
}

impl Engine {
    /// Its name as the command line and run.json spell it.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Repose => "repose",
            Engine::Liggghts => "liggghts",
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The engine options shared by `simulate`, `sweep` and `calibrate --photos`.
#[derive(clap::Args, Clone, Debug, Default, PartialEq, Eq)]
pub struct EngineArgs {
    /// The simulation engine: repose, or LIGGGHTS from an exported deck (one deck per run,
    /// `mpirun -np THREADS liggghts`; needs `liggghts` and `mpirun` on PATH)
    #[arg(long, value_enum, default_value_t = Engine::Repose)]
    pub engine: Engine,
    /// With --engine liggghts: represent each size class of a uniform or sieve distribution by
    /// K discrete sizes (LIGGGHTS templates have one radius each)
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub discretise: Option<u32>,
}

impl EngineArgs {
    /// The options as arguments of a child `repose simulate` (none for the default engine).
    pub fn child_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if self.engine != Engine::Repose {
            a.extend(["--engine".to_string(), self.engine.name().to_string()]);
        }
        if let Some(k) = self.discretise {
            a.extend(["--discretise".to_string(), k.to_string()]);
        }
        a
    }

    /// Refuses `--discretise` without the engine it is for.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.discretise.is_some() && self.engine != Engine::Liggghts {
            anyhow::bail!("--discretise is for --engine liggghts (repose simulates continuous size distributions as they are)");
        }
        Ok(())
    }
}

/// The work-folder file that says a run in progress is LIGGGHTS' (its content: the engine's
/// name). A work folder without it is a repose run's.
pub const ENGINE_MARK: &str = "engine";

/// Marks the run in `run`'s work folder as made by `engine` (before anything else of it is
/// written; the caller holds the lock).
pub fn mark_engine(run: &RunDir, engine: Engine) -> anyhow::Result<()> {
    run.write_work_file(ENGINE_MARK, engine.name().as_bytes())
}

/// The engine that made (or is making) the run in `run`: for a run in progress its work
/// folder's [`ENGINE_MARK`], for a finished one its run.json's `engine`; `None` for a folder
/// without a run.
pub fn folder_engine(run: &RunDir) -> Option<Engine> {
    let in_work = run.work_path(crate::run_dir::CASE_TOML).is_file()
        || repose_dem::checkpoint::exists_in(&run.work());
    if in_work {
        let mark = std::fs::read_to_string(run.work_path(ENGINE_MARK)).unwrap_or_default();
        return Some(if mark.trim() == Engine::Liggghts.name() {
            Engine::Liggghts
        } else {
            Engine::Repose
        });
    }
    run.path(crate::run_dir::RUN_JSON).is_file().then(|| {
        crate::run_summary::RunSummary::read(run.root()).map_or(Engine::Repose, |s| s.engine)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn child_args_name_only_what_differs_from_the_default() {
        assert!(EngineArgs::default().child_args().is_empty());
        let a = EngineArgs {
            engine: Engine::Liggghts,
            discretise: Some(3),
        };
        assert_eq!(
            a.child_args(),
            ["--engine", "liggghts", "--discretise", "3"]
        );
        assert!(a.check().is_ok());
        let bad = EngineArgs {
            engine: Engine::Repose,
            discretise: Some(3),
        };
        assert!(bad
            .check()
            .unwrap_err()
            .to_string()
            .contains("--engine liggghts"));
    }

    #[test]
    fn a_folder_tells_its_engine() {
        let d = tempfile::tempdir().unwrap();
        let run = RunDir::new(d.path().join("r"));
        assert_eq!(folder_engine(&run), None);
        std::fs::create_dir_all(run.work()).unwrap();
        mark_engine(&run, Engine::Liggghts).unwrap();
        assert_eq!(folder_engine(&run), None, "a mark alone is no run");
        std::fs::write(run.work_path(crate::run_dir::CASE_TOML), "").unwrap();
        assert_eq!(folder_engine(&run), Some(Engine::Liggghts));
        std::fs::remove_file(run.work_path(ENGINE_MARK)).unwrap();
        assert_eq!(folder_engine(&run), Some(Engine::Repose));
        // finished: run.json says which; an older run.json without the field is repose's
        std::fs::remove_dir_all(run.work()).unwrap();
        std::fs::write(run.path(crate::run_dir::RUN_JSON), "{}").unwrap();
        assert_eq!(folder_engine(&run), Some(Engine::Repose));
    }
}
