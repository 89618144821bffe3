//! `repose sweep`: one simulated test per point of a parameter grid.
//!
//! Every point runs as a child process of this very binary (`repose simulate ... --out
//! DIR/points/<point>/`), so points are isolated from each other, a sweep resumes for free
//! (finished points are kept, interrupted ones continue from their checkpoint) and a cluster job
//! runs exactly the same thing. After each finished point `DIR/sweep.csv` is rewritten from all
//! finished point folders (whichever process or shard ran them); at the end the heat maps (2
//! axes) or the angle-versus-parameter plot (1 axis) are drawn.
//!
//! Each point's results are tied to its resolved case by the case key (`run_dir::case_key`): a
//! folder holding a run of another case is never taken for the point. The children stop when
//! the sweep is stopped or killed (`crate::children`), and a point another live process is
//! running is left alone (its run folder is locked).
//!
//! The per-point steps are public ([`Sweep::new`], [`Sweep::status`], [`Sweep::run_point`],
//! [`read_row`], [`Sweep::collect_rows`], [`Sweep::write_table`], [`Sweep::write_plots`]) so that
//! other commands (e.g. `repose demo`) can reuse them.
mod point;

use crate::engine::{Engine, EngineArgs};

pub use point::{read_row, PointStatus};

use crate::children::{self, Children};
use crate::grid::{self, Axis, Point, Row, Shard};
use crate::run_dir::{self, RunDir, RunState};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use repose_dem::case::Case;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::{mpsc, Mutex};
use std::time::Instant;

/// Options of `repose sweep`.
#[derive(clap::Args, Debug)]
#[command(after_long_help = SWEEP_HELP)]
pub struct Args {
    /// The case file every point starts from (TOML, as for `repose simulate`)
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// A grid axis: KEY=START:STOP:STEP or KEY=V1,V2,...; KEY1,KEY2=... sets several keys to the
    /// same value (e.g. mu_s,mu_r=0.3:0.8:0.1). Keys are dotted case keys; mu_s, mu_r, e, eta_r
    /// are short for friction.mu_s, friction.mu_r, contact.restitution, contact.eta_r.
    /// Repeat for more axes (the last one varies fastest)
    #[arg(long = "grid", value_name = "KEY=SPEC", required = true)]
    pub grid: Vec<String>,
    /// The sweep folder (created; a folder holding the same sweep is resumed, a different one refused)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Override a case value at every point, e.g. --set particles.count=5000 (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Points run at a time (default: the number of cores); each gets cores/jobs threads
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub jobs: Option<u32>,
    /// Run only shard I of N (0 <= I < N): the points whose index is I modulo N
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Target angle, degrees: draw its contour on the heat maps
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub target: Option<f64>,
    /// Standard deviation of the target, degrees: draw the band target ± sd as well
    #[arg(long, value_name = "DEG", requires = "target", default_value_t = 0.0)]
    pub sd: f64,
    /// Accept a time step above 0.5 T_R (passed to every `repose simulate`)
    #[arg(long)]
    pub force: bool,
    /// The engine of every point (each point's threads are its MPI ranks with liggghts)
    #[command(flatten)]
    pub engine: EngineArgs,
    /// A folder of photos of the real heap: add each point's silhouette RMSE and IoU against
    /// them to sweep.csv and draw an RMSE heat map
    #[arg(long, value_name = "DIR")]
    pub reference: Option<PathBuf>,
}

/// The sweep description in the sweep folder.
const SWEEP_TOML: &str = "sweep.toml";

/// Extra help: layout of the sweep folder and cluster use.
const SWEEP_HELP: &str = "\
Layout of the sweep folder:
  DIR/sweep.toml              the grid and the resolved base case (identifies the sweep)
  DIR/points/<point>/         one `repose simulate` run folder per point (run.json, measurement.json, ...)
  DIR/points/<point>.log      that run's messages
  DIR/sweep.csv               one row per finished point (rewritten after each)
  DIR/heatmap_regression.png, DIR/heatmap_triangle.png   (2 axes)  or  DIR/sweep.png (1 axis)

Rerunning the same command resumes: finished points are skipped, interrupted ones continue from
their last checkpoint. Exit code 0: every point of this shard finished; 1: some failed (the
others still ran); 2: bad arguments or case (nothing ran).

On a cluster (SLURM job array), each task runs one shard into the same shared folder:
  #SBATCH --array=0-15
  #SBATCH --cpus-per-task=4
  repose sweep --config case.toml --grid mu_s=0.1:1.0:0.1 --grid mu_r=0.1:1.0:0.1 \\
               --out /shared/sweep --shard ${SLURM_ARRAY_TASK_ID}/16 --jobs 1
Every task rewrites sweep.csv from all finished points, so the last one to finish leaves it
complete (to be sure, or to redraw the heat maps, rerun the command without --shard once all
tasks are done: every point is skipped); `repose calibrate --sweep /shared/sweep --target 38.9
--sd 1.9` then reads it.";

/// What `sweep.toml` records: the grid and the case it starts from.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
struct SweepFile {
    /// The case file as given (for information).
    config: String,
    /// The `--set` overrides applied at every point.
    set: Vec<String>,
    /// The engine of the points (repose in sweep.toml files older than the option).
    #[serde(default)]
    engine: Engine,
    /// Its `--discretise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    discretise: Option<u32>,
    /// The grid axes.
    axis: Vec<AxisFile>,
    /// The resolved base case (config + overrides): what identifies the sweep with the grid.
    base: Case,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
struct AxisFile {
    keys: Vec<String>,
    values: Vec<f64>,
}

/// A validated sweep: case, grid and folder.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The case file.
    pub config: PathBuf,
    /// The grid axes (in `--grid` order).
    pub axes: Vec<Axis>,
    /// Overrides applied at every point (after the point's own).
    pub set: Vec<String>,
    /// Pass `--force` to the runs.
    pub force: bool,
    /// The sweep folder.
    pub out: PathBuf,
    /// The reference photo set every point's silhouette is scored against (`--reference`).
    pub reference: Option<std::sync::Arc<crate::reference::Reference>>,
    /// The engine every point runs with (`--engine`, `--discretise`).
    pub engine: EngineArgs,
    base: Case,
    /// The case file as a TOML table (each point's case is resolved from it).
    table: toml::Table,
}

impl Sweep {
    /// Parses the grid and checks every point's case (a bad key or value fails here, naming it,
    /// before anything runs). Writes nothing.
    pub fn new(
        config: &Path,
        grid_args: &[String],
        set: &[String],
        force: bool,
        out: &Path,
    ) -> Result<Sweep> {
        let axes = grid_args
            .iter()
            .map(|a| grid::parse_axis(a))
            .collect::<Result<Vec<_>, _>>()?;
        check_axes(grid_args, &axes, set)?;
        let base = Case::load(config, set, force)?;
        let origin = config.display().to_string();
        let text = std::fs::read_to_string(config)
            .with_context(|| format!("{}: cannot read the case file", config.display()))?;
        let sweep = Sweep {
            config: config.to_path_buf(),
            axes,
            set: set.to_vec(),
            force,
            out: out.to_path_buf(),
            reference: None,
            engine: EngineArgs::default(),
            base,
            table: Case::parse_table(&text, &origin)?,
        };
        sweep.check_points()?;
        Ok(sweep)
    }

    /// The resolved base case (config + overrides).
    pub fn base(&self) -> &Case {
        &self.base
    }

    /// The plate diameter of the base case, mm.
    pub fn plate_diameter_mm(&self) -> f64 {
        self.base.geometry.plate_diameter * 1e3
    }

    /// A finished point's row, scored against the reference photos when there are some.
    pub fn row(&self, dir: &Path, p: &Point) -> Result<Row> {
        let mut row = read_row(dir, p)?;
        if let Some(r) = &self.reference {
            // A heap that cannot be mapped keeps its angles; its silhouette cells stay empty.
            match r.score(dir) {
                Ok(score) => row.silhouette = Some(score),
                Err(e) => eprintln!("warning: no silhouette score: {e:#}"),
            }
        }
        Ok(row)
    }

    /// Resolves every point's case, in parallel, with a progress line every few seconds for
    /// big grids; the first bad point (in grid order) is the error.
    fn check_points(&self) -> Result<()> {
        let points = self.points();
        let started = Instant::now();
        let mut last_note = started;
        for (k, chunk) in points.chunks(4096).enumerate() {
            let first_bad = chunk
                .par_iter()
                .map(|p| self.point_case(p).err().map(|e| (p, e)))
                .find_first(Option::is_some)
                .flatten();
            if let Some((p, e)) = first_bad {
                return Err(e.context(format!(
                    "grid point {} ({})",
                    p.dir_name(&self.axes),
                    self.grid_arg_of_error()
                )));
            }
            if last_note.elapsed().as_secs_f64() > 2.0 {
                last_note = Instant::now();
                let done = (k + 1) * 4096;
                eprintln!(
                    "repose sweep: checked the cases of {done} of {} grid points ({:.0} %)",
                    points.len(),
                    100.0 * done as f64 / points.len() as f64
                );
            }
        }
        Ok(())
    }

    /// The resolved case of a point.
    pub fn point_case(&self, p: &Point) -> Result<Case> {
        let origin = self.config.display().to_string();
        Ok(Case::from_table(
            &self.table,
            &origin,
            &self.overrides(p),
            self.force,
        )?)
    }

    /// The key of a point's resolved case (see [`run_dir::case_key`]).
    pub fn point_key(&self, p: &Point) -> Result<String> {
        Ok(run_dir::case_key(&self.point_case(p)?))
    }

    /// A short reminder of the grid for error messages.
    fn grid_arg_of_error(&self) -> String {
        let labels: Vec<String> = self.axes.iter().map(|a| a.keys.join(",")).collect();
        format!("--grid {}", labels.join(" --grid "))
    }

    /// All grid points in order.
    pub fn points(&self) -> Vec<Point> {
        grid::points(&self.axes)
    }

    /// The `--set` overrides of a point: its grid values, then the user's.
    pub fn overrides(&self, p: &Point) -> Vec<String> {
        let mut o = p.overrides(&self.axes);
        o.extend(self.set.iter().cloned());
        o
    }

    /// The run folder of a point.
    pub fn point_dir(&self, p: &Point) -> PathBuf {
        self.out.join("points").join(p.dir_name(&self.axes))
    }

    /// The log file of a point (beside its folder, so it never looks like an earlier run).
    pub fn log_path(&self, p: &Point) -> PathBuf {
        self.out
            .join("points")
            .join(format!("{}.log", p.dir_name(&self.axes)))
    }

    /// Creates the folder and writes `sweep.toml`, or checks that the folder holds this very sweep.
    pub fn prepare(&self) -> Result<()> {
        let file = SweepFile {
            config: self.config.display().to_string(),
            set: self.set.clone(),
            engine: self.engine.engine,
            discretise: self.engine.discretise,
            axis: self
                .axes
                .iter()
                .map(|a| AxisFile {
                    keys: a.keys.clone(),
                    values: a.values.clone(),
                })
                .collect(),
            base: self.base.clone(),
        };
        if self.out.exists() && !self.out.is_dir() {
            bail!("{}: exists and is not a folder", self.out.display());
        }
        let path = self.out.join(SWEEP_TOML);
        if path.exists() {
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            let old: SweepFile = toml::from_str(&text).with_context(|| {
                format!(
                    "{}: not a repose sweep description (remove it or use another --out)",
                    path.display()
                )
            })?;
            if (old.engine, old.discretise) != (file.engine, file.discretise) {
                bail!(
                    "{}: this folder holds a sweep run with --engine {}{}; use the same to resume it, or another --out",
                    self.out.display(),
                    old.engine,
                    old.discretise.map_or(String::new(), |k| format!(" --discretise {k}"))
                );
            }
            if old.axis != file.axis {
                bail!(
                    "{}: this folder holds a different sweep (grid {}); use another --out, or the same grid to resume it",
                    self.out.display(),
                    describe_axes(&old.axis)
                );
            }
            if old.base != file.base {
                bail!(
                    "{}: this folder holds a sweep of a different case (started from {} with {} override(s)); use another --out",
                    self.out.display(),
                    old.config,
                    old.set.len()
                );
            }
            return Ok(());
        }
        self.check_orphan_points()?;
        std::fs::create_dir_all(self.out.join("points"))
            .with_context(|| format!("{}: cannot create the sweep folder", self.out.display()))?;
        let text = format!(
            "# repose sweep: the grid of this folder and the case every point starts from.\n# Rerun the same sweep into this folder to resume it.\n{}",
            toml::to_string(&file).context("cannot describe the sweep as TOML")?
        );
        run_dir::write_atomic(&path, text.as_bytes())
    }

    /// Without sweep.toml nothing says which case the folder's points ran: refuses the folder
    /// when any point there was run with a case other than this sweep's (so that a sweep.toml
    /// describing the wrong case is never written).
    fn check_orphan_points(&self) -> Result<()> {
        let foreign: Vec<String> = self
            .points()
            .iter()
            .filter(|p| RunDir::new(self.point_dir(p)).state() != RunState::Empty)
            .filter_map(|p| match self.status(p) {
                PointStatus::Unusable(why) if why.contains("different case") => {
                    Some(p.dir_name(&self.axes))
                }
                _ => None,
            })
            .collect();
        if let Some(first) = foreign.first() {
            bail!(
                "{}: has no {SWEEP_TOML}, and {} of its points were run with a case other than this sweep's \
                 (e.g. points/{first}); use another --out (or restore the folder's {SWEEP_TOML})",
                self.out.display(),
                foreign.len()
            );
        }
        Ok(())
    }

    /// The rows of every finished point found in the folder (whichever shard ran it), reusing
    /// `cache` for points already read; points whose results cannot be read are left out.
    pub fn collect_rows(&self, cache: &mut BTreeMap<usize, Row>) -> Vec<Row> {
        for p in self.points() {
            if cache.contains_key(&p.index) {
                continue;
            }
            let dir = self.point_dir(&p);
            if self.status(&p) == PointStatus::Finished {
                if let Ok(row) = self.row(&dir, &p) {
                    cache.insert(p.index, row);
                }
            }
        }
        cache.values().cloned().collect()
    }

    /// Rewrites `sweep.csv` atomically (a temporary file private to this process, then a rename).
    pub fn write_table(&self, rows: &[Row]) -> Result<PathBuf> {
        let path = self.out.join("sweep.csv");
        run_dir::write_atomic(&path, grid::write_csv(&self.axes, rows).as_bytes())?;
        Ok(path)
    }

    /// Draws the sweep (`crate::sweep_maps::pictures`: the angles against the parameter for 1
    /// axis, heat maps per method for 2 axes and per slice of the further axes, with the target's
    /// contour when given, and the silhouette RMSE with `--reference`) and writes its grids as
    /// .npy files. Returns the files written and notes on what could not be drawn.
    pub fn write_plots(
        &self,
        rows: &[Row],
        target: Option<(f64, f64)>,
    ) -> Result<(Vec<PathBuf>, Vec<String>)> {
        let (mut written, notes) =
            crate::sweep_maps::pictures(&self.out, &self.axes, rows, target)?;
        written.extend(crate::sweep_maps::write_npy(&self.out, &self.axes, rows)?);
        Ok((written, notes))
    }
}

/// Rejects grids that would be ambiguous: a key on two axes or also in --set, repeated values.
fn check_axes(args: &[String], axes: &[Axis], set: &[String]) -> Result<()> {
    let set_keys: Vec<String> = set
        .iter()
        .filter_map(|s| s.split_once('='))
        .map(|(k, _)| grid::resolve_alias(k.trim()))
        .collect();
    let mut seen: Vec<&str> = Vec::new();
    for (arg, axis) in args.iter().zip(axes) {
        for k in &axis.keys {
            if seen.contains(&k.as_str()) {
                bail!("--grid {arg}: `{k}` is already set by another axis");
            }
            if set_keys.contains(k) {
                bail!("--grid {arg}: `{k}` is also given with --set; drop one of them");
            }
            seen.push(k);
        }
        for (i, v) in axis.values.iter().enumerate() {
            if axis.values[..i].contains(v) {
                bail!("--grid {arg}: the value {v} appears twice");
            }
        }
    }
    Ok(())
}

/// The grid of a sweep.toml, as `--grid` arguments.
fn describe_axes(axes: &[AxisFile]) -> String {
    axes.iter()
        .map(|a| {
            let v: Vec<String> = a.values.iter().map(|x| x.to_string()).collect();
            format!("{}={}", a.keys.join(","), v.join(","))
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Seconds as h:mm:ss (or m:ss).
pub fn clock(s: f64) -> String {
    let t = s.max(0.0).round() as u64;
    if t >= 3600 {
        format!("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
    } else {
        format!("{}:{:02}", t / 60, t % 60)
    }
}

/// One progress line for a finished point.
fn row_line(name: &str, r: &Row) -> String {
    let angles: Vec<String> = r
        .angles
        .iter()
        .map(|(m, (mean, std))| format!("{m} {mean:.2} ± {std:.2}°"))
        .collect();
    format!(
        "{name}: {}, {} grains, wall {:.1} s",
        angles.join(", "),
        r.particles_on_plate,
        r.wall_s
    )
}

/// Runs `repose sweep`. SIGINT, SIGTERM and SIGHUP stop the running points (they keep their
/// checkpoints) and end the sweep with 128 + the signal number.
pub fn run(args: Args) -> Result<ExitCode> {
    let children = Children::default();
    children::with_forwarded_signals(&children, || run_sweep(&args, &children))
}

fn run_sweep(args: &Args, children: &Children) -> Result<ExitCode> {
    for v in [args.target, Some(args.sd)].into_iter().flatten() {
        if !v.is_finite() {
            bail!("--target/--sd must be finite numbers");
        }
    }
    if args.sd < 0.0 {
        bail!("--sd {} must be ≥ 0", args.sd);
    }
    args.engine.check()?;
    let mut sweep = Sweep::new(&args.config, &args.grid, &args.set, args.force, &args.out)?;
    sweep.engine = args.engine.clone();
    if let Some(dir) = &args.reference {
        let r = crate::reference::Reference::load(dir, sweep.plate_diameter_mm())?;
        sweep.reference = Some(std::sync::Arc::new(r));
    }
    sweep.prepare()?;
    let exe =
        std::env::current_exe().context("cannot find the repose executable to run the points")?;
    let shard = args.shard.unwrap_or(Shard { i: 0, n: 1 });
    let mine: Vec<Point> = sweep
        .points()
        .into_iter()
        .filter(|p| shard.owns(p))
        .collect();
    let total = mine.len();
    let mut cache = BTreeMap::new();
    let mut done = 0usize;
    let mut todo = Vec::new();
    for p in &mine {
        let dir = sweep.point_dir(p);
        let name = p.dir_name(&sweep.axes);
        match sweep.status(p) {
            PointStatus::Finished => match sweep.row(&dir, p) {
                Ok(row) => {
                    done += 1;
                    eprintln!(
                        "[{done}/{total}] skipped (finished earlier) {}",
                        row_line(&name, &row)
                    );
                    cache.insert(p.index, row);
                }
                Err(e) => {
                    eprintln!("[-/{total}] {name}: FAILED: {e:#}");
                }
            },
            PointStatus::Unusable(why) => eprintln!("[-/{total}] {name}: FAILED: {why}"),
            PointStatus::Busy(why) => eprintln!("[-/{total}] {name}: BUSY: {why}"),
            PointStatus::Interrupted | PointStatus::Fresh => todo.push(p.clone()),
        }
    }
    let mut failed = total - done - todo.len();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = (args.jobs.map_or(cores, |j| j as usize))
        .min(todo.len())
        .max(1);
    let threads = (cores / jobs).max(1);
    if !todo.is_empty() {
        eprintln!(
            "repose sweep: {} point(s) to run{} of {total}, {jobs} at a time with {threads} thread(s) each, into {}",
            todo.len(),
            if shard.n > 1 { format!(" (shard {}/{})", shard.i, shard.n) } else { String::new() },
            sweep.out.display()
        );
    }
    let started = Instant::now();
    let ran = todo.len();
    let queue = Mutex::new(todo.into_iter());
    let (tx, rx) = mpsc::channel::<(Point, Result<Row>)>();
    let mut table_error: Option<anyhow::Error> = None;
    let mut stopped = 0usize;
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (queue, sweep, exe) = (&queue, &sweep, &exe);
            scope.spawn(move || loop {
                if children.stopped_by().is_some() {
                    break;
                }
                let next = queue.lock().map(|mut q| q.next()).unwrap_or(None);
                let Some(p) = next else { break };
                let result = sweep.run_point(exe, &p, threads, children);
                if tx.send((p, result)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut finished_here = 0usize;
        for (p, result) in rx {
            let name = p.dir_name(&sweep.axes);
            finished_here += 1;
            let left = ran - finished_here;
            let eta = started.elapsed().as_secs_f64() / finished_here as f64 * left as f64;
            match result {
                Ok(row) => {
                    done += 1;
                    eprintln!(
                        "[{done}/{total}] {}, ETA {}",
                        row_line(&name, &row),
                        clock(eta)
                    );
                    cache.insert(p.index, row);
                    let rows = sweep.collect_rows(&mut cache);
                    if let Err(e) = sweep.write_table(&rows) {
                        table_error.get_or_insert(e);
                    }
                }
                Err(_) if children.stopped_by().is_some() => {
                    stopped += 1;
                    eprintln!("[-/{total}] {name}: stopped (its last checkpoint is kept)");
                }
                Err(e) => {
                    failed += 1;
                    eprintln!("[-/{total}] {name}: FAILED: {e:#}");
                }
            }
        }
    });
    if let Some(e) = table_error {
        return Err(e);
    }
    let rows = sweep.collect_rows(&mut cache);
    let table = sweep.write_table(&rows)?;
    if let Some(signal) = children.stopped_by() {
        eprintln!(
            "repose sweep: stopped by {}: {stopped} running point(s) stopped, {done} of {total} finished; \
             rerun the same command to continue",
            children::signal_name(signal)
        );
        return Ok(ExitCode::from(128 + signal as u8));
    }
    let (pictures, notes) = sweep.write_plots(&rows, args.target.map(|t| (t, args.sd)))?;
    for n in notes {
        eprintln!("note: {n}");
    }
    eprintln!(
        "repose sweep: {done} of {total} point(s) finished{}, {failed} failed; {} of {} grid points in {}",
        if shard.n > 1 { format!(" in shard {}/{}", shard.i, shard.n) } else { String::new() },
        rows.len(),
        sweep.points().len(),
        table.display()
    );
    crate::stdout::line(table.display())?;
    for p in pictures {
        crate::stdout::line(p.display())?;
    }
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_formats() {
        assert_eq!(clock(0.4), "0:00");
        assert_eq!(clock(75.0), "1:15");
        assert_eq!(clock(3725.0), "1:02:05");
    }

    #[test]
    fn ambiguous_grids_are_refused() {
        let a = |s: &str| grid::parse_axis(s).unwrap();
        let args = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let e = check_axes(
            &args(&["mu_s=0.1,0.2", "friction.mu_s=0.3"]),
            &[a("mu_s=0.1,0.2"), a("friction.mu_s=0.3")],
            &[],
        );
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("already set by another axis"));
        let e = check_axes(
            &args(&["mu_s=0.1,0.2"]),
            &[a("mu_s=0.1,0.2")],
            &["mu_s=0.4".into()],
        );
        assert!(e.unwrap_err().to_string().contains("also given with --set"));
        let e = check_axes(&args(&["mu_s=0.1,0.1"]), &[a("mu_s=0.1,0.1")], &[]);
        assert!(e.unwrap_err().to_string().contains("appears twice"));
        assert!(check_axes(
            &args(&["mu_s=0.1,0.2"]),
            &[a("mu_s=0.1,0.2")],
            &["mu_r=0.4".into()]
        )
        .is_ok());
    }
}
