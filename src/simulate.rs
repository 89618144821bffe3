//! `repose simulate`: run the simulated cylinder-lift test of a case file.
//!
//! `repose simulate --config FILE [--set key=value ...] --out DIR [--force] [--overwrite] [--threads N]
//! [--engine repose|liggghts [--discretise K]]`
//! `repose simulate --resume DIR [--threads N]`
//!
//! With `--engine liggghts` the case is run by LIGGGHTS from an exported deck into the same run
//! folder (`simulate/liggghts.rs`); what follows is repose's own engine.
//!
//! The run folder (`crate::run_dir`) is locked while the run writes it. Everything is written
//! into its work folder while the run goes on (case.toml at once, then ParaView snapshots and
//! checkpoints at their intervals); when the test is done heap.dump, run.json and the last
//! snapshot are written there and the results are published into DIR, each step crash-safe. An
//! interrupted run (even by SIGKILL, at any moment) continues from its last checkpoint with
//! `--resume DIR`, to the same heap bit for bit; one killed before its first checkpoint starts
//! again from its case.
//!
//! The heap is measured with the photo pipeline (`crate::sim_measure`): at `measure.interval_s`
//! during the run to rest (angle versus time into run.json and angle_history.png; the angle stop
//! rule of `rest.stop_on`) and at the end (views/, overlays/, measurement.json). The history is
//! part of the checkpoint, so a resumed run gives the same measurements too.
use crate::engine::Engine;
use crate::run_dir::{self, crash_point, RunDir, RunState};
use crate::run_summary::{PhaseSummary, RunSummary};
use crate::sim_measure::{self, HistoryEntry};
use anyhow::{bail, Context, Result};
use progress::Progress;
use repose_dem::case::Case;
use repose_dem::checkpoint;
use repose_dem::liggghts::Packing;
use repose_dem::scenario::{Control, Outcome, Phase, Scenario};
use repose_dem::vtk::{Snapshot, VtkSeries};
use repose_vision::Method;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Options of `repose simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The case file (TOML; see examples/*.toml for every key, its unit and default)
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "resume",
        conflicts_with = "resume"
    )]
    pub config: Option<PathBuf>,
    /// Override a case value, e.g. --set friction.mu_s=0.5 (repeatable; dotted keys)
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    pub set: Vec<String>,
    /// Output folder (created; refused if it holds an earlier run, unless --overwrite)
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "resume",
        conflicts_with = "resume"
    )]
    pub out: Option<PathBuf>,
    /// Continue the interrupted run in this output folder from its last checkpoint
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Start from this settled bed instead of filling and settling: a dump file, or a folder
    /// holding `settled.dump` (an earlier run's) or `packing.dump`; the cylinder is lifted at
    /// once (or at `lift.speed`). The bed is copied into the run as packing.dump
    #[arg(long, value_name = "DUMP_OR_RUN_DIR", conflicts_with = "resume")]
    pub from_packing: Option<PathBuf>,
    /// Accept a time step above 0.5 T_R
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Replace the results of an earlier run in --out (only once the new run has finished)
    #[arg(long, conflicts_with = "resume")]
    pub overwrite: bool,
    /// Worker threads (default: all cores); the result does not depend on it. With --engine
    /// liggghts: the MPI ranks
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    /// The engine (a resumed run keeps the one that started it)
    #[command(flatten)]
    pub engine: crate::engine::EngineArgs,
    /// Also write DIR/report.html: one self-contained HTML report of the run
    #[arg(long)]
    pub report: bool,
}

mod liggghts;
mod progress;

/// The angle-versus-time picture.
pub const ANGLE_HISTORY_PNG: &str = run_dir::ANGLE_HISTORY_PNG;
/// Memory a simulated grain needs, bytes: the 1–13 mm case peaked at 522 MB for 262,560 grains
/// (particles, neighbour lists, contact histories, fill), about 2.0 kB each.
const BYTES_PER_GRAIN: f64 = 2000.0;

/// Output bookkeeping that must survive a resume (part of the checkpoint).
#[derive(Serialize, Deserialize, Clone, Debug)]
struct OutputState {
    vtk: VtkSeries,
    next_vtk_s: f64,
    next_checkpoint_s: f64,
    /// Σ particles × steps, for the particle-steps rate.
    particle_steps: f64,
    /// Wall time of the fill (placement and setup), s.
    fill_wall_s: f64,
    /// The heap measured during the run to rest, in time order.
    history: Vec<HistoryEntry>,
    /// Simulated time of the next history measurement (None until the run to rest begins).
    next_measure_s: Option<f64>,
    /// The angle stop rule ended the run to rest.
    stopped_by_angles: bool,
    /// Wall time spent rendering and measuring, s (summed over resumed runs).
    measure_wall_s: f64,
}

/// The checkpoint payload (borrowed for writing).
#[derive(Serialize)]
struct StateRef<'a> {
    scenario: &'a Scenario,
    output: &'a OutputState,
}

/// The checkpoint payload (owned for reading; same field order as [`StateRef`]).
#[derive(Deserialize)]
struct State {
    scenario: Scenario,
    output: OutputState,
}

/// Runs `repose simulate`.
pub fn run(args: Args) -> Result<ExitCode> {
    let threads = args
        .threads
        .map(|n| n as usize)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // The worker threads start inside, so that they too leave the stop signals to the watcher.
    let code = crate::children::with_forwarded_signals(&STOP, || {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot start the worker threads")?;
        if args.resume.is_some() && args.engine != crate::engine::EngineArgs::default() {
            bail!("--engine and --discretise cannot be given with --resume: a run is resumed with the engine that started it");
        }
        pool.install(|| match &args.resume {
            Some(dir) => resume(dir, threads),
            None => start(&args, threads),
        })
    })?;
    if STOP.stopped_by().is_some() {
        return Ok(code);
    }
    if args.report {
        let dir = args.resume.as_ref().or(args.out.as_ref()).expect("clap");
        let file = dir.join(REPORT_HTML);
        crate::report::write_run_report(dir, &file)?;
        eprintln!("report written to {}", file.display());
    }
    Ok(code)
}

/// Set when SIGINT, SIGTERM or SIGHUP asks the run to stop: it then takes a checkpoint at the
/// end of the current chunk and exits (128 + signal), to be continued with `--resume`.
static STOP: crate::children::Children = crate::children::Children::new();

/// The report `--report` writes into the run folder.
pub const REPORT_HTML: &str = run_dir::REPORT_HTML;

/// A fresh run.
fn start(args: &Args, threads: usize) -> Result<ExitCode> {
    let (config, out) = (
        args.config.as_ref().expect("clap requires --config"),
        args.out.as_ref().expect("clap requires --out"),
    );
    let case = Case::load(config, &args.set, args.force)?;
    args.engine.check()?;
    if args.from_packing.is_some() && args.engine.engine == Engine::Liggghts {
        bail!(
            "--from-packing runs repose's engine; for LIGGGHTS from a packing use `repose \
             export-liggghts --from-packing`"
        );
    }
    let packing = match &args.from_packing {
        Some(p) => Some(crate::export_liggghts::load_packing(p)?),
        None => None,
    };
    if args.engine.engine == Engine::Liggghts {
        // the deck is exported before anything is written, so a case LIGGGHTS cannot run is
        // refused naming the setting
        let deck = liggghts::deck(&case, &args.engine)?;
        let run = RunDir::new(out);
        let _lock = run.lock()?;
        prepare_out_dir(&run, args.overwrite)?;
        return liggghts::begin(&run, &case, &deck, threads);
    }
    check_memory(&case)?;
    let run = RunDir::new(out);
    let _lock = run.lock()?;
    prepare_out_dir(&run, args.overwrite)?;
    begin(&run, case, packing, threads)
}

/// Starts the run of `case` in `run` (locked, work folder empty): filled and settled, or from
/// `packing`.
fn begin(run: &RunDir, case: Case, packing: Option<Packing>, threads: usize) -> Result<ExitCode> {
    run.write_work_file(run_dir::CASE_TOML, case.to_toml().as_bytes())?;
    let t0 = Instant::now();
    let scenario = match &packing {
        None => Scenario::new(case)?,
        Some(p) => {
            let s = repose_dem::liggghts::scenario_from_packing(case, &p.dump)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.source.display()))?;
            let bytes = std::fs::read(&p.source)
                .with_context(|| format!("{}: cannot read the packing", p.source.display()))?;
            run.write_work_file(run_dir::PACKING_DUMP, &bytes)?;
            eprintln!(
                "repose simulate: the bed of {} ({} grains), no fill or settle",
                p.source.display(),
                s.particles_initial
            );
            s
        }
    };
    let output = OutputState {
        vtk: VtkSeries::new("heap"),
        next_vtk_s: 0.0,
        next_checkpoint_s: scenario.case.output.checkpoint_interval_s,
        particle_steps: 0.0,
        fill_wall_s: t0.elapsed().as_secs_f64(),
        history: Vec::new(),
        next_measure_s: None,
        stopped_by_angles: false,
        measure_wall_s: 0.0,
    };
    eprintln!(
        "repose simulate: {} grains filled in a {:.1} mm column, dt = {:.3e} s, {threads} thread(s), writing to {}",
        scenario.particles_initial,
        scenario.column_top_m * 1e3,
        scenario.sim.params.dt,
        run.root().display()
    );
    let mut state = State { scenario, output };
    let work = run.work();
    let interval = state.scenario.case.output.vtk_interval_s;
    if interval > 0.0 {
        write_snapshot(&work, &state.scenario, &mut state.output)?;
        state.output.next_vtk_s = interval;
    }
    checkpoint::save(
        &work,
        &StateRef {
            scenario: &state.scenario,
            output: &state.output,
        },
    )?;
    crash_point("checkpoint");
    drive(run, state, threads)
}

/// Refuses a case whose grains would not fit into this machine's memory, before any is made.
fn check_memory(case: &Case) -> Result<()> {
    let grains = case.estimated_grains();
    let need = grains * BYTES_PER_GRAIN;
    let what = match case.particles.fill_height {
        Some(h) => format!("particles.fill_height = {h} m (about {grains:.3e} grains)"),
        None => format!("particles.count = {grains}"),
    };
    if let Some(available) = available_memory_bytes() {
        if need > available {
            bail!(
                "{what}: the grains need about {:.1} GB of memory (≈ {:.1} kB per grain), \
                 but this machine has {:.1} GB available; use fewer grains (particles.count or \
                 particles.fill_height), or run the case on a cluster (`repose export-liggghts`)",
                need / 1e9,
                BYTES_PER_GRAIN / 1e3,
                available / 1e9
            );
        }
    }
    Ok(())
}

/// `MemAvailable` of /proc/meminfo, bytes (None where unknown).
fn available_memory_bytes() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Continues an interrupted run: from its checkpoint (the previous one if the newest is
/// damaged), or from its case when it was stopped before the first checkpoint; completes the
/// clean-up of a run killed after its results were published.
fn resume(dir: &Path, threads: usize) -> Result<ExitCode> {
    if !dir.is_dir() {
        bail!("{}: no such run folder", dir.display());
    }
    let run = RunDir::new(dir);
    let _lock = run.lock()?;
    let work = run.work();
    if crate::engine::folder_engine(&run) == Some(Engine::Liggghts) {
        return liggghts::resume(&run, threads);
    }
    match run.state() {
        RunState::Interrupted => {
            let restored = checkpoint::load(&work, |s: &State| s.scenario.check_restored())?;
            if let Some(why) = &restored.fallback {
                eprintln!("warning: {why}");
            }
            let state = restored.state;
            eprintln!(
                "repose simulate: resuming {} at t = {:.4} s (phase {}), {threads} thread(s)",
                dir.display(),
                state.scenario.sim.time,
                state.scenario.phase.name()
            );
            drive(&run, state, threads)
        }
        RunState::Started => {
            let path = run.work_path(run_dir::CASE_TOML);
            let case = Case::load(&path, &[], false)?;
            eprintln!(
                "repose simulate: {} was stopped before its first checkpoint; starting it again from {}",
                dir.display(),
                path.display()
            );
            // a run from a packing keeps its copy of the bed across the restart
            let copy = run.work_path(run_dir::PACKING_DUMP);
            let kept = run.path(".packing-restart.dump");
            if copy.is_file() {
                std::fs::rename(&copy, &kept)
                    .with_context(|| format!("{}: cannot keep the packing", copy.display()))?;
            }
            let packing = match kept.is_file() {
                true => Some(crate::export_liggghts::load_packing(&kept)?),
                false => None,
            };
            run.clear_work()?;
            let code = begin(&run, case, packing, threads)?;
            if kept.is_file() {
                std::fs::remove_file(&kept)
                    .with_context(|| format!("{}: cannot remove", kept.display()))?;
            }
            Ok(code)
        }
        RunState::Finished => {
            if run.remove_leftovers()? {
                eprintln!(
                    "repose simulate: {}: the run had finished; removed what its clean-up left behind",
                    dir.display()
                );
                return Ok(ExitCode::SUCCESS);
            }
            bail!(
                "{}: this run is complete (run.json exists); nothing to resume",
                dir.display()
            )
        }
        RunState::Empty => bail!(
            "{}: no interrupted run to resume (no {}/{})",
            dir.display(),
            run_dir::PARTIAL,
            checkpoint::FILE_NAME
        ),
    }
}

/// Runs the scenario to the end with progress, snapshots and checkpoints, then publishes.
fn drive(run: &RunDir, mut state: State, threads: usize) -> Result<ExitCode> {
    let work = run.work();
    let mut progress = Progress::new(&state.scenario);
    let mut failure: Option<anyhow::Error> = None;
    // the settle's end is reported (and its bed written) once; a run resumed after it, or from a
    // packing, has done so
    let mut settle_noted = state.scenario.fill.is_some();
    let State { scenario, output } = &mut state;
    let outcome = {
        let output = &mut *output;
        scenario.advance(|s| {
            output.particle_steps += (s.sim.particles.len() as u64 * s.chunk_steps()) as f64;
            if !settle_noted {
                if let Some(fill) = &s.fill {
                    settle_noted = true;
                    if let Err(e) = write_settled(&work, s) {
                        failure = Some(e);
                        return Control::Stop;
                    }
                    progress.println(&format!(
                        "settled: fill height {:.1} mm (top grain {:.1} mm), {}",
                        fill.fill_height_m * 1e3,
                        fill.fill_top_m * 1e3,
                        if s.phases[0].reached_rest {
                            "at rest"
                        } else {
                            "settle.max_s reached before rest"
                        }
                    ));
                    if let Some(w) = fill.warning() {
                        progress.println(&format!("warning: {w}"));
                    }
                }
            }
            progress.update(s);
            if STOP.stopped_by().is_some() {
                if let Err(e) = save_checkpoint(&work, s, output) {
                    failure = Some(e);
                }
                return Control::Stop;
            }
            match observe(&work, s, output, &mut progress) {
                Err(e) => {
                    failure = Some(e);
                    Control::Stop
                }
                Ok(control) => control,
            }
        })
    };
    progress.finish();
    if let Some(e) = failure {
        return Err(e);
    }
    let outcome = outcome?;
    if let (Outcome::Stopped, Some(signal)) = (&outcome, STOP.stopped_by()) {
        eprintln!(
            "repose simulate: stopped by {} at t = {:.4} s (phase {}); checkpoint saved, \
             continue with `repose simulate --resume {}`",
            crate::children::signal_name(signal),
            scenario.sim.time,
            scenario.phase.name(),
            run.root().display()
        );
        return Ok(ExitCode::from(128 + signal as u8));
    }
    match outcome {
        Outcome::Stopped if output.stopped_by_angles => {
            scenario.end_run_to_rest();
        }
        Outcome::Stopped => bail!("the run stopped before the end"),
        Outcome::Done => {}
    }
    finish(run, scenario, output, threads)?;
    Ok(ExitCode::SUCCESS)
}

/// The settled bed (every grain, before the lift) as `settled.dump` in the work folder: the
/// packing for later runs from the same bed (`--from-packing`, `repose export-liggghts
/// --from-packing`).
fn write_settled(work: &Path, s: &Scenario) -> Result<()> {
    let atoms = repose_dem::dump::atoms_of(&s.sim.particles, |_| true);
    repose_dem::dump::write_atoms(&work.join(run_dir::SETTLED_DUMP), s.sim.step_count, &atoms)?;
    Ok(())
}

/// The observer's output duties after a chunk: ParaView snapshot, heap measurement (and the
/// angle stop rule) and checkpoint when due. Returns [`Control::Stop`] when the angles have
/// settled (then no checkpoint is taken: the caller ends the run, whose final checkpoint follows).
fn observe(
    work: &Path,
    s: &Scenario,
    output: &mut OutputState,
    progress: &mut Progress,
) -> Result<Control> {
    let o = &s.case.output;
    let eps = 0.5 * s.sim.params.dt;
    if o.vtk_interval_s > 0.0 && s.sim.time + eps >= output.next_vtk_s && s.phase != Phase::Done {
        write_snapshot(work, s, output)?;
        crash_point("snapshot");
        while output.next_vtk_s <= s.sim.time + eps {
            output.next_vtk_s += o.vtk_interval_s;
        }
    }
    if measure_history(s, output, progress) {
        return Ok(Control::Stop);
    }
    if o.checkpoint_interval_s > 0.0
        && s.sim.time + eps >= output.next_checkpoint_s
        && s.phase != Phase::Done
    {
        while output.next_checkpoint_s <= s.sim.time + eps {
            output.next_checkpoint_s += o.checkpoint_interval_s;
        }
        let path = save_checkpoint(work, s, output)?;
        progress.note_checkpoint(s, &path);
    }
    Ok(Control::Continue)
}

/// Writes the checkpoint of the run as it is now.
fn save_checkpoint(work: &Path, s: &Scenario, output: &OutputState) -> Result<std::path::PathBuf> {
    let path = checkpoint::save(
        work,
        &StateRef {
            scenario: s,
            output,
        },
    )?;
    crash_point("checkpoint");
    Ok(path)
}

/// Measures the heap when due during the run to rest (and once when it ends) into the history;
/// returns true when the angle stop rule says the run to rest is over.
fn measure_history(s: &Scenario, output: &mut OutputState, progress: &mut Progress) -> bool {
    let m = &s.case.measure;
    if m.interval_s <= 0.0 || !matches!(s.phase, Phase::RunToRest | Phase::Done) {
        return false;
    }
    let eps = 0.5 * s.sim.params.dt;
    let next = *output
        .next_measure_s
        .get_or_insert_with(|| s.phases.last().map_or(s.sim.time, |p| p.start_s));
    let last_t = output.history.last().map(|e| e.t_s);
    let due = s.sim.time + eps >= next || (s.phase == Phase::Done && last_t != Some(s.sim.time));
    if !due {
        return false;
    }
    let started = Instant::now();
    let entry = sim_measure::history_entry(s, m.history_px_per_mm);
    output.measure_wall_s += started.elapsed().as_secs_f64();
    progress.note_angles(&entry);
    output.history.push(entry);
    let mut next = next;
    while next <= s.sim.time + eps {
        next += m.interval_s;
    }
    output.next_measure_s = Some(next);
    let rest = s.case.rest();
    let settled = s.phase == Phase::RunToRest
        && s.case.rest.stop_on.on_angles()
        && s.time_in_run_to_rest().unwrap_or(0.0) >= rest.min_s - eps
        && sim_measure::angles_settled(
            &output.history,
            m.settle_tol_deg,
            m.settle_window_s,
            0.5 * s.case.numerics.check_interval_s,
        );
    if settled {
        output.stopped_by_angles = true;
        let last = output.history.last().expect("just pushed");
        let angles: Vec<String> = Method::ALL
            .iter()
            .filter(|k| k.stored().is_some())
            .map(|&k| format!("{k} {:.2}°", last.angle(k).0.unwrap_or(f64::NAN)))
            .collect();
        progress.println(&format!(
            "angles settled at t = {:.3} s ({:.3} s after the lift): {} (changed < {}° over {} s)",
            last.t_s,
            last.t_after_lift_s,
            angles.join(", "),
            m.settle_tol_deg,
            m.settle_window_s
        ));
    }
    settled
}

/// One ParaView snapshot of all grains into work/vtk.
fn write_snapshot(work: &Path, s: &Scenario, output: &mut OutputState) -> Result<()> {
    let p = &s.sim.particles;
    let snap = Snapshot {
        x: &p.x,
        v: &p.v,
        omega: &p.omega,
        radius: &p.radius,
        id: &p.id,
        walls: &s.sim.walls,
    };
    output.vtk.add(&work.join("vtk"), s.sim.time, &snap)?;
    Ok(())
}

/// Final files into the work folder, then publish them into the output folder.
fn finish(run: &RunDir, s: &Scenario, output: &mut OutputState, threads: usize) -> Result<()> {
    let work = run.work();
    // Resuming an interrupted publish: the series may already have been moved out; take it back.
    let (work_vtk, out_vtk) = (run.work_path(run_dir::VTK), run.path(run_dir::VTK));
    if !output.vtk.entries.is_empty() && !work_vtk.exists() && out_vtk.is_dir() {
        std::fs::rename(&out_vtk, &work_vtk)
            .with_context(|| format!("{}: cannot take the series back", out_vtk.display()))?;
    }
    // The same for the bed: written once (at the end of the settle, or copied at the start), it
    // is not made again from the state.
    let bed = match from_packing(s) {
        true => run_dir::PACKING_DUMP,
        false => run_dir::SETTLED_DUMP,
    };
    let (work_bed, out_bed) = (run.work_path(bed), run.path(bed));
    if !work_bed.exists() && out_bed.is_file() {
        std::fs::rename(&out_bed, &work_bed)
            .with_context(|| format!("{}: cannot take the bed back", out_bed.display()))?;
    }
    // The last snapshot, unless one was taken at this very time (angle stop, resumed finish).
    let last_vtk = output.vtk.entries.last().map(|e| e.0);
    if s.case.output.vtk_interval_s > 0.0 && last_vtk != Some(s.sim.time) {
        write_snapshot(&work, s, output)?;
    }
    // Every result is made again from the state, so that a publishing interrupted at any step
    // is redone in full (the case too: it may have been moved out already).
    run.write_work_file(run_dir::CASE_TOML, s.case.to_toml().as_bytes())?;
    let atoms = s.heap_atoms();
    repose_dem::dump::write_atoms(&run.work_path(run_dir::HEAP_DUMP), s.sim.step_count, &atoms)?;
    crash_point("finish");
    let started = Instant::now();
    let measurement = sim_measure::write_final(&work, s)?;
    crash_point("finish");
    let plot = work.join(ANGLE_HISTORY_PNG);
    if !output.history.is_empty() {
        if let Err(e) =
            crate::angle_history::write_history_plot(&output.history, stopped_by(s, output), &plot)
        {
            eprintln!("warning: no {ANGLE_HISTORY_PNG}: {e:#}");
        }
    }
    output.measure_wall_s += started.elapsed().as_secs_f64();
    if measurement.views.is_empty() {
        eprintln!(
            "warning: the final heap could not be measured in any view (see {}); first problem: {}",
            sim_measure::MEASUREMENT_JSON,
            measurement
                .failures
                .first()
                .map_or("no views", |f| f.error.as_str())
        );
    }
    checkpoint::save(
        &work,
        &StateRef {
            scenario: s,
            output,
        },
    )?;
    crash_point("finish");
    let json = run_json(s, output, threads, &measurement);
    run.write_work_file(
        run_dir::RUN_JSON,
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    crash_point("finish");
    run.publish()?;
    let r = s.report();
    print_measured(&measurement, stopped_by(s, output));
    eprintln!(
        "done: {} of {} grains on the plate ({} fell off), heap height {:.1} mm, {:.3} s simulated in {} steps, {:.1} s wall, {:.2e} particle-steps/s, peak memory {:.0} MB",
        r.particles_on_plate,
        r.particles_initial,
        r.fell_off,
        r.heap_height_mm,
        s.sim.time,
        s.sim.step_count,
        json.wall_s,
        json.particle_steps_per_s,
        json.peak_rss_mb.unwrap_or(0.0)
    );
    if repose_dem::profile::enabled() {
        print_profile(s, output);
    }
    let (checks, touching, misses) = repose_dem::verify::report();
    if checks > 0 {
        eprintln!(
            "verify: {checks} steps checked, {touching} touching pairs seen, {misses} contacts missing from the lists"
        );
    }
    crate::stdout::line(run.path(run_dir::RUN_JSON).display())
}

/// `REPOSE_DEM_PROFILE=1`: the wall time of each phase of the steps (this process's part of the
/// run), the neighbour rebuilds and the measuring, on stderr.
fn print_profile(s: &Scenario, output: &OutputState) {
    eprintln!(
        "profile: {} neighbour rebuilds in {} steps; measuring {:.2} s",
        s.sim.rebuild_count(),
        s.sim.step_count,
        output.measure_wall_s
    );
    for (name, secs) in repose_dem::profile::report() {
        eprintln!("profile: {name:<16} {secs:9.3} s");
    }
    let causes: Vec<String> = repose_dem::profile::causes()
        .iter()
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    eprintln!("profile: rebuilds by cause: {}", causes.join(", "));
}

/// The final angles on stderr: "measured: regression …° ± …°, … over N views (stopped by WHY)".
fn print_measured(m: &repose_vision::result::HeapMeasurement, why: &str) {
    if let (Some(sm), Some(angles)) = (&m.summary, m.all_stats()) {
        let angles: Vec<String> = angles
            .iter()
            .map(|(k, a)| format!("{k} {:.2}° ± {:.2}°", a.mean, a.std))
            .collect();
        eprintln!(
            "measured: {} over {} views (stopped by {why})",
            angles.join(", "),
            sm.views
        );
    }
}

/// What ended the run to rest: "angles" (the angle stop rule), "ke" (the kinetic-energy
/// criterion) or "max_s" (the time limit).
fn stopped_by(s: &Scenario, output: &OutputState) -> &'static str {
    if output.stopped_by_angles {
        "angles"
    } else if s.phases.last().is_some_and(|p| p.reached_rest) {
        "ke"
    } else {
        "max_s"
    }
}

/// Whether the run started from a packing (`--from-packing`): it has no settle phase.
fn from_packing(s: &Scenario) -> bool {
    s.phases.first().is_some_and(|p| p.phase != Phase::Settle)
}

/// The run summary written to run.json.
fn run_json(
    s: &Scenario,
    output: &OutputState,
    threads: usize,
    measurement: &repose_vision::result::HeapMeasurement,
) -> RunSummary {
    let r = s.report();
    let phase_wall: f64 = s.phases.iter().map(|p| p.wall_s).sum();
    let wall_s = phase_wall + output.fill_wall_s + output.measure_wall_s;
    let summary = measurement.summary.as_ref();
    let fill = s.fill.clone().unwrap_or_else(|| s.fill_report());
    let phases = s
        .phases
        .iter()
        .map(|p| PhaseSummary {
            phase: p.phase.name().into(),
            start_s: p.start_s,
            end_s: p.end_s,
            steps: p.steps,
            wall_s: p.wall_s,
            reached_rest: p.reached_rest,
        })
        .collect();
    RunSummary {
        repose_version: env!("CARGO_PKG_VERSION").into(),
        engine: crate::engine::Engine::Repose,
        case: s.case.name.clone(),
        seed: s.case.numerics.seed,
        particles_initial: r.particles_initial,
        particles_on_plate: r.particles_on_plate,
        fell_off: r.fell_off,
        removed_below_plate: r.removed,
        steps: s.sim.step_count,
        dt_s: s.sim.params.dt,
        rayleigh_time_s: s.case.rayleigh_time(),
        simulated_s: s.sim.time,
        wall_s,
        fill_wall_s: output.fill_wall_s,
        particle_steps_per_s: if phase_wall > 0.0 {
            output.particle_steps / phase_wall
        } else {
            0.0
        },
        heap_height_mm: r.heap_height_mm,
        mean_speed_m_s: r.mean_speed_m_s,
        ke_per_particle_j: r.ke_per_particle_j,
        threads,
        peak_rss_mb: repose_dem::memory::process_mb("VmHWM:"),
        settled_fill_height_mm: fill.fill_height_m * 1e3,
        settled_fill_top_mm: fill.fill_top_m * 1e3,
        poured_column_top_mm: fill.column_top_m * 1e3,
        grains_above_rim: fill.above_rim,
        fill_warning: fill.warning(),
        from_packing: from_packing(s).then(|| run_dir::PACKING_DUMP.to_string()),
        settled: !from_packing(s) && s.phases.first().is_some_and(|p| p.reached_rest),
        at_rest: s.phases.last().is_some_and(|p| p.reached_rest),
        phases,
        stop_on: s.case.rest.stop_on,
        stopped_by: stopped_by(s, output).into(),
        measure_wall_s: output.measure_wall_s,
        views_measured: measurement.views.len(),
        views_failed: measurement.failures.len(),
        regression_deg: summary.map(|m| m.regression_deg.clone()),
        triangle_deg: summary.map(|m| m.triangle_deg.clone()),
        measured_height_mm: summary.map(|m| m.height_mm.clone()),
        angle_history: output.history.clone(),
    }
}

/// Refuses a run folder that holds an earlier run unless `overwrite`; empties the work folder
/// (the caller holds the lock).
fn prepare_out_dir(run: &RunDir, overwrite: bool) -> Result<()> {
    let earlier = run.earlier_results();
    if !earlier.is_empty() && !overwrite {
        bail!(
            "{}: holds an earlier run ({}); use --overwrite to replace it (it is replaced only when the new run finishes), or --resume {} to continue an interrupted one",
            run.root().display(),
            earlier.join(", "),
            run.root().display()
        );
    }
    run.remove_leftovers()?;
    run.clear_work()
}

#[cfg(test)]
mod tests {
    use super::*;
    use repose_vision::result::HeapMeasurement;

    fn tiny_case(extra: &str) -> Case {
        let text = format!("[particles]\ncount = 10\n{extra}");
        Case::from_toml_str(&text, "t", &[], false).unwrap()
    }

    fn output(fill_wall_s: f64, measure_wall_s: f64) -> OutputState {
        OutputState {
            vtk: VtkSeries::new("heap"),
            next_vtk_s: 0.0,
            next_checkpoint_s: 0.1,
            particle_steps: 0.0,
            fill_wall_s,
            history: Vec::new(),
            next_measure_s: None,
            stopped_by_angles: false,
            measure_wall_s,
        }
    }

    fn no_views() -> HeapMeasurement {
        HeapMeasurement {
            views: Vec::new(),
            failures: Vec::new(),
            summary: None,
        }
    }

    #[test]
    fn run_json_of_a_fresh_run_says_what_happened_and_nothing_more() {
        let s = Scenario::new(tiny_case("")).unwrap();
        let j = run_json(&s, &output(0.25, 0.5), 3, &no_views());
        // no phase ran: the wall time is the fill and the measuring, the rate is 0 (not NaN)
        assert_eq!(j.wall_s, 0.75);
        assert_eq!(j.particle_steps_per_s, 0.0);
        assert_eq!((j.steps, j.threads, j.particles_initial), (0, 3, 10));
        assert!(!j.settled && !j.at_rest);
        // nothing measured: no angles, rather than zeros
        assert!(j.regression_deg.is_none() && j.triangle_deg.is_none());
        assert_eq!((j.views_measured, j.views_failed), (0, 0));
        assert_eq!(j.stopped_by, "max_s");
        // what is written reads back as the same summary (the type is the file)
        let text = serde_json::to_string(&j).unwrap();
        let back: RunSummary = serde_json::from_str(&text).unwrap();
        assert_eq!(back, j);
    }

    #[test]
    fn the_angle_stop_rule_is_named_as_what_stopped_the_run() {
        let s = Scenario::new(tiny_case("")).unwrap();
        let mut o = output(0.0, 0.0);
        assert_eq!(stopped_by(&s, &o), "max_s");
        o.stopped_by_angles = true;
        assert_eq!(stopped_by(&s, &o), "angles");
    }

    #[test]
    fn a_checkpoint_resumes_the_same_run_and_output_state() {
        let dir = tempfile::tempdir().unwrap();
        let s = Scenario::new(tiny_case("")).unwrap();
        let mut o = output(0.125, 0.0);
        o.particle_steps = 1234.0;
        o.next_measure_s = Some(0.75);
        save_checkpoint(dir.path(), &s, &o).unwrap();
        let back = checkpoint::load(dir.path(), |st: &State| st.scenario.check_restored()).unwrap();
        let st = back.state;
        assert!(back.fallback.is_none());
        assert_eq!(st.scenario.particles_initial, s.particles_initial);
        assert_eq!(st.scenario.sim.time, s.sim.time);
        assert_eq!(st.scenario.sim.particles.x, s.sim.particles.x);
        assert_eq!(st.output.particle_steps, 1234.0);
        assert_eq!(st.output.fill_wall_s, 0.125);
        assert_eq!(st.output.next_measure_s, Some(0.75));
    }

    #[test]
    fn an_earlier_run_is_kept_unless_overwrite_is_given() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path());
        std::fs::write(dir.path().join(run_dir::RUN_JSON), "{}").unwrap();
        std::fs::write(dir.path().join(run_dir::HEAP_DUMP), "old heap").unwrap();
        let e = prepare_out_dir(&run, false).unwrap_err().to_string();
        assert!(
            e.contains("holds an earlier run") && e.contains("--overwrite"),
            "{e}"
        );
        assert!(e.contains(run_dir::RUN_JSON), "{e}");
        // refused: nothing touched
        let heap = std::fs::read_to_string(dir.path().join(run_dir::HEAP_DUMP)).unwrap();
        assert_eq!(heap, "old heap");
        // with --overwrite the earlier results stay until the new run publishes its own
        prepare_out_dir(&run, true).unwrap();
        assert!(dir.path().join(run_dir::HEAP_DUMP).is_file());
        assert!(run.work().is_dir() || !run.work().exists());
    }

    #[test]
    fn a_case_too_big_for_the_memory_is_refused_before_any_grain_is_made() {
        let Some(available) = available_memory_bytes() else {
            repose_testkit::note("SKIPPED: /proc/meminfo has no MemAvailable here");
            return;
        };
        let grains = (available / BYTES_PER_GRAIN * 4.0).ceil();
        let case = Case::from_toml_str(
            &format!("[particles]\ncount = {grains}\n"),
            "big",
            &[],
            false,
        );
        let Ok(case) = case else {
            // the case's own range check refused it first: also before any grain
            return;
        };
        let e = check_memory(&case).unwrap_err().to_string();
        assert!(
            e.contains("GB of memory") && e.contains("particles.count"),
            "{e}"
        );
        assert!(check_memory(&tiny_case("")).is_ok());
    }
}
