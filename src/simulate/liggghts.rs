//! `repose simulate --engine liggghts`: the case run by LIGGGHTS, its heap measured by the same
//! pipeline, into the same run folder as a repose run (case.toml, heap.dump, views/, overlays/,
//! measurement.json, run.json) plus the deck folder `liggghts/`.
//!
//! The steps, each leaving the folder in a state `--resume` continues from:
//! 1. the work folder is marked as LIGGGHTS' (`crate::engine::ENGINE_MARK`), the deck is exported
//!    into `.partial/liggghts/` (refused before anything is written when the case has a setting
//!    LIGGGHTS cannot express), then the case into `.partial/case.toml`;
//! 2. `mpirun -np N liggghts -in in.heap` runs there (N = `--threads`), its screen output in
//!    `liggghts.out`; its `REPOSE` lines (phase ends) and a thermo line every
//!    [`PROGRESS_EVERY`] are relayed to stderr. A signal stops LIGGGHTS with the run; LIGGGHTS
//!    keeps no checkpoint, so `--resume` runs the deck again from its start;
//! 3. once LIGGGHTS has finished a checkpoint records it (so a resume never reruns a finished
//!    deck), then the heap is imported, rendered, measured and published as a repose run is.
//!
//! run.json says `"engine": "liggghts"`; its phase times and steps come from the log (the loop
//! times of the runs between the deck's `REPOSE` lines), `threads` is the MPI ranks and
//! `peak_rss_mb` is not known (LIGGGHTS' memory is not this process's).
use super::STOP;
use crate::engine::{EngineArgs, LIGGGHTS_DIR};
use crate::run_dir::{self, crash_point, RunDir, RunState};
use crate::run_summary::{PhaseSummary, RunSummary};
use crate::sim_measure;
use anyhow::{anyhow, bail, Context, Result};
use repose_dem::case::{Case, RestCriterion, StopOn};
use repose_dem::checkpoint;
use repose_dem::dump::{read_dump, write_atoms, DumpAtom};
use repose_dem::liggghts::{self, Deck, ExportOptions, LogSummary, SCREEN_FILE};
use repose_dem::scenario::FillReport;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Seek};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a thermo line of the running deck is relayed to stderr.
pub const PROGRESS_EVERY: Duration = Duration::from_secs(10);

/// The checkpoint of a LIGGGHTS run: the deck has run to its end.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct Ran {
    /// MPI ranks it ran on.
    ranks: usize,
    /// Wall time of the LIGGGHTS process, s.
    liggghts_wall_s: f64,
}

/// The deck of `case` (with `--discretise`); errors name the setting LIGGGHTS cannot express.
pub(super) fn deck(case: &Case, e: &EngineArgs) -> Result<Deck> {
    let opts = ExportOptions {
        discretise: e.discretise.map(|k| k as usize),
        packing: None,
    };
    liggghts::export_deck(case, &opts).map_err(|err| anyhow!("--engine liggghts: {err}"))
}

/// Starts the LIGGGHTS run of `case` in `run` (locked, work folder empty).
pub(super) fn begin(run: &RunDir, case: &Case, deck: &Deck, ranks: usize) -> Result<ExitCode> {
    let dir = run.work_path(LIGGGHTS_DIR);
    // the mark first: a work folder with a case and no mark is a repose run's
    crate::engine::mark_engine(run, crate::engine::Engine::Liggghts)?;
    liggghts::write_deck(deck, &dir, true)?;
    run.write_work_file(run_dir::CASE_TOML, case.to_toml().as_bytes())?;
    crash_point("deck");
    run_and_finish(run, case, ranks)
}

/// Runs the deck in the work folder to its end, records that, then measures and publishes.
fn run_and_finish(run: &RunDir, case: &Case, ranks: usize) -> Result<ExitCode> {
    let dir = run.work_path(LIGGGHTS_DIR);
    eprintln!(
        "repose simulate: LIGGGHTS on {ranks} rank(s), deck and output in {} (screen output: {SCREEN_FILE})",
        dir.display()
    );
    let t0 = Instant::now();
    let status = run_deck(&dir, ranks)?;
    let wall = t0.elapsed().as_secs_f64();
    if let Some(signal) = STOP.stopped_by() {
        eprintln!(
            "repose simulate: stopped by {} after {wall:.0} s of LIGGGHTS; LIGGGHTS keeps no checkpoint, \
             so `repose simulate --resume {}` runs the deck again from its start",
            crate::children::signal_name(signal),
            run.root().display()
        );
        return Ok(ExitCode::from(128 + signal as u8));
    }
    let text = read_screen(&dir)?;
    liggghts::check_run(&dir, &text, status)?;
    let ran = Ran {
        ranks,
        liggghts_wall_s: wall,
    };
    checkpoint::save(&run.work(), &ran)?;
    crash_point("checkpoint");
    finish(run, case, &ran)?;
    Ok(ExitCode::SUCCESS)
}

/// Continues a LIGGGHTS run: measures and publishes a finished deck, or runs it again.
pub(super) fn resume(run: &RunDir, ranks: usize) -> Result<ExitCode> {
    let case_path = run.work_path(run_dir::CASE_TOML);
    match run.state() {
        RunState::Interrupted => {
            let restored = checkpoint::load(&run.work(), |r: &Ran| {
                (r.ranks > 0 && r.liggghts_wall_s.is_finite())
                    .then_some(())
                    .ok_or_else(|| "not a LIGGGHTS run's record".to_string())
            })?;
            // the case may already have been published by an interrupted publishing
            let case_path = [case_path, run.path(run_dir::CASE_TOML)]
                .into_iter()
                .find(|p| p.is_file())
                .context("the run's case.toml is gone")?;
            let case = Case::load(&case_path, &[], false)?;
            eprintln!(
                "repose simulate: {}: LIGGGHTS had finished; measuring its heap",
                run.root().display()
            );
            finish(run, &case, &restored.state)?;
            Ok(ExitCode::SUCCESS)
        }
        RunState::Started => {
            let case = Case::load(&case_path, &[], false)?;
            eprintln!(
                "repose simulate: {}: LIGGGHTS was stopped before it finished; running its deck again",
                run.root().display()
            );
            run_and_finish(run, &case, ranks)
        }
        _ => bail!(
            "{}: no interrupted LIGGGHTS run to resume",
            run.root().display()
        ),
    }
}

/// Runs the deck as a child that stops with this process, relaying its progress.
fn run_deck(dir: &Path, ranks: usize) -> Result<std::process::ExitStatus> {
    let screen = dir.join(SCREEN_FILE);
    let file = std::fs::File::create(&screen)
        .with_context(|| format!("{}: cannot create", screen.display()))?;
    let mut cmd = liggghts::deck_command(dir, ranks);
    cmd.stdout(file.try_clone().context("cannot share the output file")?)
        .stderr(file);
    let child = STOP.spawn(&mut cmd).map_err(|e| {
        anyhow!(
            "{}: cannot start LIGGGHTS ({e}); install it with `apt-get install -y liggghts openmpi-bin`",
            dir.display()
        )
    })?;
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| relay_progress(&screen, &done));
        let status = STOP.wait(child);
        done.store(true, Ordering::SeqCst);
        status.with_context(|| format!("{}: lost LIGGGHTS", dir.display()))
    })
}

/// Relays the deck's `REPOSE` lines and, every [`PROGRESS_EVERY`], its last thermo line
/// (step, simulated time, kinetic energy per grain, grains on the plate) to stderr.
fn relay_progress(screen: &Path, done: &AtomicBool) {
    let Ok(file) = std::fs::File::open(screen) else {
        return;
    };
    let mut reader = std::io::BufReader::new(file);
    let (started, mut last_print) = (Instant::now(), Instant::now());
    let mut last_thermo: Option<String> = None;
    let mut line = String::new();
    loop {
        let finished = done.load(Ordering::SeqCst);
        loop {
            line.clear();
            let pos = reader.stream_position().unwrap_or(0);
            match reader.read_line(&mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) if !line.ends_with('\n') => {
                    // a line still being written: read it again when complete
                    let _ = reader.seek(std::io::SeekFrom::Start(pos));
                    break;
                }
                Ok(_) => {}
            }
            let l = line.trim_end();
            if let Some(rest) = l.strip_prefix("REPOSE ") {
                eprintln!(
                    "LIGGGHTS {rest} (wall {:.0} s)",
                    started.elapsed().as_secs_f64()
                );
            } else if let Some(t) = thermo(l) {
                last_thermo = Some(t);
            }
        }
        if finished {
            return;
        }
        if last_print.elapsed() >= PROGRESS_EVERY {
            if let Some(t) = last_thermo.take() {
                eprintln!(
                    "LIGGGHTS {t} (wall {:.0} s)",
                    started.elapsed().as_secs_f64()
                );
            }
            last_print = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// A thermo line of the deck (`step simt atoms ket ker keall nplate keplate ztop cpu`) as a
/// progress message; `None` for any other line.
fn thermo(line: &str) -> Option<String> {
    let w: Vec<f64> = line
        .split_whitespace()
        .map(|w| w.parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    (w.len() == 10).then(|| {
        format!(
            "step {:.0}, t = {:.4} s, KE/grain {:.2e} J, {:.0} grains, {:.0} on the plate",
            w[0], w[1], w[5], w[2], w[6]
        )
    })
}

/// The screen output of the deck run in `dir`.
fn read_screen(dir: &Path) -> Result<String> {
    let path = dir.join(SCREEN_FILE);
    std::fs::read(&path)
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .with_context(|| format!("{}: cannot read LIGGGHTS' output", path.display()))
}

/// Imports LIGGGHTS' heap, measures it into the work folder, writes run.json and publishes.
fn finish(run: &RunDir, case: &Case, ran: &Ran) -> Result<()> {
    let work = run.work();
    let dir = run.work_path(LIGGGHTS_DIR);
    let log = liggghts::parse_log(&read_screen(&dir)?);
    let heap_path = dir.join("heap.dump");
    let heap = read_dump(&heap_path)?;
    run.write_work_file(run_dir::CASE_TOML, case.to_toml().as_bytes())?;
    write_atoms(
        &run.work_path(run_dir::HEAP_DUMP),
        heap.timestep,
        &heap.atoms,
    )?;
    crash_point("finish");
    let started = Instant::now();
    let spheres = sim_measure::atom_spheres(&heap.atoms, 1.0);
    let measurement = sim_measure::write_final_spheres(&work, &spheres, case)?;
    let measure_wall_s = started.elapsed().as_secs_f64();
    if measurement.views.is_empty() {
        eprintln!(
            "warning: LIGGGHTS' heap could not be measured in any view (see {}); first problem: {}",
            sim_measure::MEASUREMENT_JSON,
            measurement
                .failures
                .first()
                .map_or("no views", |f| f.error.as_str())
        );
    }
    let settled = read_dump(&dir.join("settled.dump")).ok();
    let summary = summary(
        case,
        &log,
        ran,
        &heap.atoms,
        settled.as_ref().map(|d| d.atoms.as_slice()),
        &measurement,
        measure_wall_s,
    )?;
    run.write_work_file(
        run_dir::RUN_JSON,
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    crash_point("finish");
    run.publish()?;
    super::print_measured(
        &measurement,
        &format!("{}, LIGGGHTS' heap", summary.stopped_by),
    );
    eprintln!(
        "done: {} of {} grains on the plate, heap height {:.1} mm, {:.3} s simulated in {} steps by LIGGGHTS on {} rank(s), {:.1} s wall, {:.2e} particle-steps/s",
        summary.particles_on_plate,
        summary.particles_initial,
        summary.heap_height_mm,
        summary.simulated_s,
        summary.steps,
        ran.ranks,
        summary.wall_s,
        summary.particle_steps_per_s
    );
    crate::stdout::line(run.path(run_dir::RUN_JSON).display())
}

/// A number the deck printed on its `REPOSE tag` line; an error naming the log when missing.
fn logged(log: &LogSummary, tag: &str, key: &str) -> Result<f64> {
    log.get(tag, key)
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|v| v.is_finite())
        .ok_or_else(|| {
            anyhow!("{LIGGGHTS_DIR}/{SCREEN_FILE}: the deck's `REPOSE {tag} {key}=` line is missing or not a number")
        })
}

/// Steps of a duration at time step `dt` (as the deck counts them).
fn steps_of(t: f64, dt: f64) -> u64 {
    (t / dt).round().max(0.0) as u64
}

/// run.json of a LIGGGHTS run, from its log, its dumps and the measurement.
fn summary(
    case: &Case,
    log: &LogSummary,
    ran: &Ran,
    heap: &[DumpAtom],
    settled: Option<&[DumpAtom]>,
    measurement: &repose_vision::result::HeapMeasurement,
    measure_wall_s: f64,
) -> Result<RunSummary> {
    let dt = case.dt();
    let inserted = logged(log, "inserted", "atoms")? as usize;
    let atoms_left = logged(log, "final", "atoms")? as usize;
    let t_settle = logged(log, "settle", "t")?;
    let t_rest = logged(log, "rest", "t")?;
    let t_lift = log.get("lift", "t").and_then(|v| v.parse::<f64>().ok());
    // the phases: the spans between the marks, with the runs' loop times and steps
    let mut phases = Vec::new();
    let mut prev = log.mark("inserted").cloned().unwrap_or_default();
    let mut start = 0.0;
    let spans: [(&str, &str, Option<f64>, Option<RestCriterion>); 3] = [
        ("settle", "settle", Some(t_settle), Some(case.settle())),
        ("lift", "lift", t_lift, None),
        ("run-to-rest", "rest", Some(t_rest), Some(case.rest())),
    ];
    for (name, tag, end, criterion) in spans {
        let (Some(end), Some(mark)) = (end, log.mark(tag)) else {
            continue;
        };
        let steps = mark.steps.saturating_sub(prev.steps);
        phases.push(PhaseSummary {
            phase: name.into(),
            start_s: start,
            end_s: end,
            steps,
            wall_s: mark.loop_seconds - prev.loop_seconds,
            reached_rest: criterion.is_some_and(|c| steps < steps_of(c.max_s, dt)),
        });
        prev = mark.clone();
        start = end;
    }
    let on_plate = heap.len();
    let height = heap.iter().map(|a| a.x[2] + a.radius).fold(0.0, f64::max);
    let speed = |a: &DumpAtom| {
        a.v.map_or(0.0, |v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
    };
    let mean_speed = if heap.is_empty() {
        0.0
    } else {
        heap.iter().map(speed).sum::<f64>() / on_plate as f64
    };
    let rim = case.geometry.cylinder_height;
    let column_top = logged(log, "inserted", "column_top")?;
    let fill = settled.map(|atoms| {
        let tops: Vec<f64> = atoms.iter().map(|a| a.x[2] + a.radius).collect();
        FillReport::from_tops(atoms.len(), column_top, &tops, rim)
    });
    let fill = fill.ok_or_else(|| anyhow!("{LIGGGHTS_DIR}/settled.dump: missing or unreadable"))?;
    let s = measurement.summary.as_ref();
    let at_rest = phases.last().is_some_and(|p| p.reached_rest);
    let wall_s = ran.liggghts_wall_s + measure_wall_s;
    Ok(RunSummary {
        repose_version: env!("CARGO_PKG_VERSION").into(),
        engine: crate::engine::Engine::Liggghts,
        case: case.name.clone(),
        seed: case.numerics.seed,
        particles_initial: inserted,
        particles_on_plate: on_plate,
        fell_off: atoms_left.saturating_sub(on_plate),
        removed_below_plate: inserted.saturating_sub(atoms_left) as u64,
        steps: log.steps,
        dt_s: dt,
        rayleigh_time_s: case.rayleigh_time(),
        simulated_s: t_rest,
        wall_s,
        fill_wall_s: log.mark("inserted").map_or(0.0, |m| m.loop_seconds),
        particle_steps_per_s: log.throughput(),
        heap_height_mm: height * 1e3,
        mean_speed_m_s: mean_speed,
        ke_per_particle_j: logged(log, "rest", "KE_per_grain")?,
        threads: ran.ranks,
        peak_rss_mb: None,
        settled_fill_height_mm: fill.fill_height_m * 1e3,
        settled_fill_top_mm: fill.fill_top_m * 1e3,
        poured_column_top_mm: fill.column_top_m * 1e3,
        grains_above_rim: fill.above_rim,
        fill_warning: fill.warning(),
        from_packing: None,
        settled: phases.first().is_some_and(|p| p.reached_rest),
        at_rest,
        phases,
        stop_on: StopOn::Ke,
        stopped_by: if at_rest { "ke" } else { "max_s" }.into(),
        measure_wall_s,
        views_measured: measurement.views.len(),
        views_failed: measurement.failures.len(),
        regression_deg: s.map(|m| m.regression_deg.clone()),
        triangle_deg: s.map(|m| m.triangle_deg.clone()),
        measured_height_mm: s.map(|m| m.height_mm.clone()),
        angle_history: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thermo_lines_become_progress_and_nothing_else_does() {
        let t = thermo("2000 0.02 1200 1e-6 2e-7 8.3e-7 0 0 0.05 1.5").unwrap();
        assert!(t.contains("step 2000") && t.contains("t = 0.0200 s"), "{t}");
        assert!(
            t.contains("1200 grains") && t.contains("0 on the plate"),
            "{t}"
        );
        assert!(thermo("Step Time Atoms").is_none());
        assert!(thermo("1 2 3").is_none());
        assert!(thermo("").is_none());
    }

    fn atom(z: f64, v: f64) -> DumpAtom {
        DumpAtom {
            id: 1,
            kind: 1,
            x: [0.0, 0.0, z],
            v: Some([v, 0.0, 0.0]),
            radius: 0.002,
        }
    }

    #[test]
    fn the_summary_takes_phases_and_counts_from_the_log() {
        let case = Case::from_toml_str(
            "[particles]\ncount = 3\n[settle]\nmax_s = 1.0\n[rest]\nmax_s = 2.0\n",
            "t",
            &[],
            true,
        )
        .unwrap();
        let dt = case.dt();
        let n_settle = steps_of(0.3, dt);
        let n_rest = steps_of(2.0, dt);
        let text = format!(
            "Loop time of 0.1 on 2 procs for 1 steps with 3 atoms\n\
             REPOSE inserted atoms=3 of 3 column_top=0.05\n\
             Loop time of 2.0 on 2 procs for {n_settle} steps with 3 atoms\n\
             REPOSE settle t=0.3 KE_per_grain=1e-9 atoms=3 on_plate=0\n\
             Loop time of 5.0 on 2 procs for {n_rest} steps with 2 atoms\n\
             REPOSE rest t=2.3 KE_per_grain=4e-8 atoms=2 on_plate=2\n\
             REPOSE final on_plate=2 atoms=2\n"
        );
        let log = liggghts::parse_log(&text);
        let ran = Ran {
            ranks: 2,
            liggghts_wall_s: 7.5,
        };
        let heap = [atom(0.002, 0.01), atom(0.006, 0.03)];
        let settled = [atom(0.002, 0.0), atom(0.006, 0.0), atom(0.010, 0.0)];
        let m = repose_vision::result::HeapMeasurement {
            views: Vec::new(),
            failures: Vec::new(),
            summary: None,
        };
        let s = summary(&case, &log, &ran, &heap, Some(&settled), &m, 0.5).unwrap();
        assert_eq!(s.engine, crate::engine::Engine::Liggghts);
        assert_eq!((s.particles_initial, s.particles_on_plate), (3, 2));
        assert_eq!((s.fell_off, s.removed_below_plate), (0, 1));
        assert_eq!(s.steps, 1 + n_settle + n_rest);
        assert_eq!(s.threads, 2);
        assert!((s.heap_height_mm - 8.0).abs() < 1e-9);
        assert!((s.mean_speed_m_s - 0.02).abs() < 1e-12);
        assert!((s.settled_fill_top_mm - 12.0).abs() < 1e-9);
        assert!((s.poured_column_top_mm - 50.0).abs() < 1e-9);
        assert!((s.wall_s - 8.0).abs() < 1e-12);
        let names: Vec<&str> = s.phases.iter().map(|p| p.phase.as_str()).collect();
        assert_eq!(names, ["settle", "run-to-rest"]);
        // settle ended before its max_s: at rest; the run to rest used all of it: not
        assert!(s.settled && !s.at_rest);
        assert_eq!(s.stopped_by, "max_s");
        assert_eq!((s.phases[1].start_s, s.phases[1].end_s), (0.3, 2.3));
        assert_eq!((s.phases[0].wall_s, s.phases[1].wall_s), (2.0, 5.0));
        assert_eq!(s.ke_per_particle_j, 4e-8);
        // a log without the deck's lines is refused, naming what is missing
        let bad = liggghts::parse_log("Loop time of 0.1 on 2 procs for 1 steps with 3 atoms\n");
        let e = summary(&case, &bad, &ran, &heap, Some(&settled), &m, 0.5).unwrap_err();
        assert!(e.to_string().contains("REPOSE inserted atoms="), "{e}");
    }
}
