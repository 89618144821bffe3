//! `--engine liggghts`: `repose simulate` runs the case as an exported LIGGGHTS deck and writes the
//! same measured run folder as a repose run; a run stopped before or after LIGGGHTS finished
//! resumes (rerunning the deck, or only measuring its heap); `calibrate --photos` runs its points
//! with LIGGGHTS and keeps its engine on resume. Run when `liggghts` is on PATH; a visible skip
//! otherwise, a failure in CI (REPOSE_REQUIRE_EXTERNAL=1).
use std::path::Path;

mod common;
mod support;
use support::{ok, read_json, refused, repose, s, stderr};

fn liggghts_missing(test: &str) -> bool {
    !repose_testkit::require_program(
        test,
        &["liggghts", "mpirun"],
        "apt-get install -y liggghts openmpi-bin",
    )
}

/// `repose simulate --engine liggghts --threads N` of `case` into `out`.
fn simulate_cmd(case: &Path, out: &Path, threads: u32) -> std::process::Command {
    let mut c = std::process::Command::new(assert_cmd::cargo::cargo_bin("repose"));
    c.args(["simulate", "--engine", "liggghts", "--threads"])
        .arg(threads.to_string())
        .arg("--config")
        .arg(case)
        .arg("--out")
        .arg(out);
    c
}

/// [`simulate_cmd`] on one rank with the environment variables `env`.
fn simulate(case: &Path, out: &Path, env: &[(&str, &str)]) -> std::process::Output {
    let mut c = simulate_cmd(case, out, 1);
    c.envs(env.iter().copied());
    c.output().unwrap()
}

/// A folder with the tiny case: (the folder, the case file, the run folder to write).
fn setup() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let case = common::tiny_case(dir.path(), 0.0, 0.0);
    let out = dir.path().join("run");
    (dir, case, out)
}

fn resume(out: &Path, env: &[(&str, &str)]) -> std::process::Output {
    let mut c = std::process::Command::new(assert_cmd::cargo::cargo_bin("repose"));
    c.args(["simulate", "--threads", "1", "--resume"]).arg(out);
    c.envs(env.iter().copied());
    c.output().unwrap()
}

#[test]
fn a_liggghts_run_is_a_measured_run_folder_and_resumes_before_and_after_liggghts_finished() {
    if liggghts_missing("a_liggghts_run_is_a_measured_run_folder_and_resumes") {
        return;
    }
    let (_dir, case, out) = setup();
    // 1. killed once the deck is written, before LIGGGHTS ran
    let o = simulate(&case, &out, &[("REPOSE_CRASH_AT", "deck#1")]);
    assert!(!o.status.success(), "{}", stderr(&o));
    assert!(out.join(".partial/liggghts/in.heap").is_file());
    assert!(!out.join("run.json").exists());
    let case_toml = std::fs::read_to_string(out.join(".partial/case.toml")).unwrap();
    // 2. resumed: the deck runs again; killed once LIGGGHTS has finished
    let o = resume(&out, &[("REPOSE_CRASH_AT", "checkpoint#1")]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("running its deck again"), "{err}");
    assert!(
        err.contains("LIGGGHTS settle t="),
        "phase ends are relayed: {err}"
    );
    let screen = out.join(".partial/liggghts/liggghts.out");
    let ran_at = std::fs::metadata(&screen).unwrap().modified().unwrap();
    // 3. resumed: LIGGGHTS is not run again, its heap is measured and published
    let o = resume(&out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("LIGGGHTS had finished"), "{err}");
    assert!(
        !err.contains("deck and output in"),
        "LIGGGHTS ran again: {err}"
    );
    let screen = out.join("liggghts/liggghts.out");
    assert_eq!(
        std::fs::metadata(&screen).unwrap().modified().unwrap(),
        ran_at,
        "the finished deck's output was rewritten"
    );
    assert!(!out.join(".partial").exists());
    // the resumed run published the very case it started with (a sweep ties its points to it)
    assert_eq!(
        std::fs::read_to_string(out.join("case.toml")).unwrap(),
        case_toml
    );
    // the folder of a repose run, said to be LIGGGHTS'
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["engine"], "liggghts");
    assert_eq!(run["threads"], 1);
    let on_plate = run["particles_on_plate"].as_u64().unwrap();
    let dump = repose_dem::dump::read_dump(&out.join("heap.dump")).unwrap();
    assert_eq!(dump.atoms.len() as u64, on_plate);
    assert!(
        on_plate > 80 && on_plate <= 160,
        "{on_plate} of 160 grains on the plate"
    );
    assert_eq!(run["particles_initial"], 160);
    let phases: Vec<&str> = run["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["phase"].as_str().unwrap())
        .collect();
    assert_eq!(phases, ["settle", "run-to-rest"]);
    // the case's rest criteria: the run to rest lasted at least rest.min_s
    let p = &run["phases"][1];
    let span = p["end_s"].as_f64().unwrap() - p["start_s"].as_f64().unwrap();
    assert!(
        span >= 0.4 - 1e-6 && span <= 1.0 + 0.05,
        "run to rest {span} s"
    );
    assert!(run["steps"].as_u64().unwrap() > 1000);
    assert!(run["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(run["angle_history"].as_array().unwrap().is_empty());
    let m = read_json(&out.join("measurement.json"));
    assert_eq!(m["views"].as_array().unwrap().len(), 8);
    for key in ["regression_deg", "triangle_deg"] {
        let a = m["summary"][key]["mean"].as_f64().unwrap();
        assert!((10.0..60.0).contains(&a), "{key} {a}");
        assert_eq!(run[key]["mean"], m["summary"][key]["mean"]);
    }
    assert!(out.join("overlays/summary.png").is_file());
    assert_eq!(std::fs::read_dir(out.join("views")).unwrap().count(), 8);
    assert!(out.join("liggghts/in.heap").is_file() && out.join("liggghts/heap.dump").is_file());
    support::validate("run.schema.json", &run);
    // nothing to resume now
    let o = resume(&out, &[]);
    assert!(!o.status.success());
}

#[test]
fn engine_options_that_cannot_work_are_refused_before_anything_is_written() {
    let (_dir, case, out) = setup();
    refused(
        &[
            "simulate",
            "--config",
            s(&case),
            "--out",
            s(&out),
            "--discretise",
            "3",
        ],
        "--discretise is for --engine liggghts",
    );
    // a setting the deck cannot express: named, and no run folder is started
    refused(
        &[
            "simulate",
            "--engine",
            "liggghts",
            "--config",
            s(&case),
            "--set",
            "rest.stop_on=angles",
            "--out",
            s(&out),
        ],
        "rest.stop_on",
    );
    assert!(!out.exists(), "a refused case left {}", out.display());
    std::fs::create_dir_all(&out).unwrap();
    refused(
        &["simulate", "--resume", s(&out), "--engine", "liggghts"],
        "resumed with the engine that started it",
    );
}

#[test]
fn a_photo_calibration_runs_its_points_with_liggghts_and_keeps_the_engine() {
    if liggghts_missing("a_photo_calibration_runs_its_points_with_liggghts") {
        return;
    }
    let (dir, case, _) = setup();
    // the "photos": a repose heap of the tiny case
    let lab = dir.path().join("lab");
    ok(&[
        "simulate",
        "--config",
        s(&case),
        "--set",
        "friction.mu_s=0.6",
        "--out",
        s(&lab),
        "--threads",
        "1",
    ]);
    let cal = dir.path().join("cal");
    let args = |engine: &str| -> Vec<String> {
        [
            "calibrate",
            "--photos",
            s(&lab.join("views")),
            "--config",
            s(&case),
            "--vary",
            "mu_s=0.3:0.9",
            "--budget",
            "5",
            "--jobs",
            "2",
            "--out",
            s(&cal),
            "--engine",
            engine,
        ]
        .map(String::from)
        .to_vec()
    };
    let a = args("liggghts");
    let o = repose(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let j = read_json(&cal.join("calibration.json"));
    assert_eq!(j["engine"], "liggghts");
    assert_eq!(j["runs"].as_array().unwrap().len(), 5);
    let points: Vec<_> = std::fs::read_dir(cal.join("points"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(points.len(), 5);
    for p in &points {
        let run = read_json(&p.join("run.json"));
        assert_eq!(run["engine"], "liggghts", "{}", p.display());
        assert!(p.join("liggghts/log.liggghts").is_file());
    }
    let best = j["best"]["values"].as_object().unwrap();
    let best = best.values().next().unwrap().as_f64().unwrap();
    assert!((0.3..=0.9).contains(&best), "best mu_s {best}");
    // the same folder with the other engine: refused, naming the engine it was run with
    let b = args("repose");
    refused(
        &b.iter().map(String::as_str).collect::<Vec<_>>(),
        "--engine liggghts",
    );
    // the same command again: nothing runs, every point is reused
    let o = repose(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        stderr(&o).matches("reused (finished earlier)").count(),
        5,
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_signal_stops_liggghts_with_the_run_and_the_resumed_run_runs_the_deck_again() {
    if liggghts_missing("a_signal_stops_liggghts_with_the_run") {
        return;
    }
    let (_dir, case, out) = setup();
    let mut c = simulate_cmd(&case, &out, 2);
    c.args(["--set", "rest.max_s=5", "--set", "rest.min_s=4"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    let mut child = c.spawn().unwrap();
    // once LIGGGHTS has printed its first thermo header, it is running
    let screen = out.join(".partial/liggghts/liggghts.out");
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&screen).is_ok_and(|t| t.contains("Step")) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before LIGGGHTS started"
        );
        assert!(t0.elapsed().as_secs() < 120, "LIGGGHTS did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(128 + libc::SIGTERM), "{err}");
    assert!(err.contains("runs the deck again from its start"), "{err}");
    // LIGGGHTS went with it: no process is left working in the deck folder
    let deck = std::fs::canonicalize(out.join(".partial/liggghts")).unwrap();
    let left: Vec<String> = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| {
            let e = e.ok()?;
            let cwd = std::fs::read_link(e.path().join("cwd")).ok()?;
            (cwd == deck).then(|| e.file_name().to_string_lossy().into_owned())
        })
        .collect();
    assert!(
        left.is_empty(),
        "processes still in the deck folder: {left:?}"
    );
    let screen_text = std::fs::read_to_string(&screen).unwrap();
    assert!(
        !screen_text.contains("REPOSE final"),
        "LIGGGHTS had finished before the signal"
    );
    let o = resume(&out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("running its deck again"),
        "{}",
        stderr(&o)
    );
    let screen = out.join("liggghts/liggghts.out");
    let text = std::fs::read_to_string(&screen).unwrap();
    assert!(text.contains("REPOSE final"));
    assert_eq!(read_json(&out.join("run.json"))["engine"], "liggghts");
}
