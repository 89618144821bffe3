//! `repose simulate` end to end on a tiny case: outputs, run.json, refusal of an earlier run,
//! SIGKILL + `--resume` giving the same heap bit for bit, and clear errors for bad input.
use assert_cmd::cargo::cargo_bin;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

mod common;

fn case_file(dir: &Path) -> PathBuf {
    common::tiny_case(dir, 0.1, 0.1)
}

fn simulate(args: &[&str]) -> std::process::Output {
    Command::new(cargo_bin("repose"))
        .arg("simulate")
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn writes_the_results_and_a_complete_run_json() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("out"));
    let o = simulate(&["--config", s(&case), "--out", s(&out), "--threads", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "case.toml",
        "run.json",
        "heap.dump",
        "checkpoint.bin",
        "vtk/heap.pvd",
        "vtk/heap_000000.vtu",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(!out.join(".partial").exists());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let n = |k: &str| {
        j[k].as_f64()
            .unwrap_or_else(|| panic!("run.json lacks {k}"))
    };
    assert_eq!(n("particles_initial"), 160.0);
    assert_eq!(n("particles_on_plate") + n("fell_off"), 160.0);
    assert!(n("particles_on_plate") > 20.0);
    assert!((n("steps") * n("dt_s") - n("simulated_s")).abs() < 1e-9);
    // The wall time is the phases' plus filling and measuring; the rate counts every grain
    // step of the phases (between the grains left on the plate and the grains poured, per step).
    let phases = j["phases"].as_array().unwrap();
    let phase_wall: f64 = phases.iter().map(|p| p["wall_s"].as_f64().unwrap()).sum();
    let phase_steps: f64 = phases.iter().map(|p| p["steps"].as_f64().unwrap()).sum();
    assert_eq!(phase_steps, n("steps"));
    assert!(
        (n("wall_s") - (phase_wall + n("fill_wall_s") + n("measure_wall_s"))).abs()
            <= 1e-9 * n("wall_s")
    );
    let grain_steps = n("particle_steps_per_s") * phase_wall;
    assert!(
        grain_steps <= n("particles_initial") * n("steps") * (1.0 + 1e-9)
            && grain_steps >= n("particles_on_plate") * n("steps") * (1.0 - 1e-9),
        "{grain_steps} grain steps for {} steps",
        n("steps")
    );
    assert!(n("heap_height_mm") > 5.0 && n("heap_height_mm") < n("settled_fill_top_mm"));
    assert!(n("settled_fill_height_mm") > 10.0);
    assert_eq!(n("threads"), 2.0);
    assert_eq!(j["phases"][0]["phase"], "settle");
    assert!(j["phases"].as_array().unwrap().len() >= 2);
    // heap.dump holds exactly the grains on the plate; case.toml is the resolved case.
    let dump = std::fs::read_to_string(out.join("heap.dump")).unwrap();
    assert!(dump.contains("ITEM: ATOMS id type x y z vx vy vz radius"));
    assert_eq!(
        dump.lines().nth(3).unwrap().trim(),
        format!("{}", n("particles_on_plate"))
    );
    let resolved = std::fs::read_to_string(out.join("case.toml")).unwrap();
    assert!(resolved.contains("dt = ") && resolved.contains("name = \"tiny\""));
    // A pvd entry per snapshot.
    let pvd = std::fs::read_to_string(out.join("vtk/heap.pvd")).unwrap();
    let vtus = std::fs::read_dir(out.join("vtk"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().unwrap() == "vtu")
        .count();
    assert_eq!(pvd.matches("<DataSet").count(), vtus);
}

#[test]
fn an_earlier_run_is_refused_unless_overwrite_and_then_replaced_at_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("out"));
    assert!(simulate(&["--config", s(&case), "--out", s(&out)])
        .status
        .success());
    let first = std::fs::read(out.join("heap.dump")).unwrap();
    let o = simulate(&["--config", s(&case), "--out", s(&out)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("holds an earlier run") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("heap.dump")).unwrap(),
        first,
        "refusal must not touch the results"
    );
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&out),
        "--overwrite",
        "--set",
        "numerics.seed=2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(std::fs::read(out.join("heap.dump")).unwrap(), first);
    assert!(std::fs::read_to_string(out.join("case.toml"))
        .unwrap()
        .contains("seed = 2"));
}

#[test]
fn a_run_killed_after_a_checkpoint_resumes_to_the_same_heap_bit_for_bit() {
    killed_after_checkpoint_resumes_bit_for_bit(2);
}

#[test]
fn a_run_killed_during_the_collapse_resumes_to_the_same_measurements() {
    // The fourth checkpoint (t = 0.4 s) lies in the run to rest, after several measurements.
    let (dir, a, b) = killed_after_checkpoint_resumes_bit_for_bit(4);
    let _keep = dir;
    for f in [
        "measurement.json",
        "views/view_00.png",
        "views/view_07.png",
        "overlays/summary.png",
    ] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs after the resume"
        );
    }
    let (ja, jb) = (run_json(&a), run_json(&b));
    assert!(ja["angle_history"].as_array().unwrap().len() >= 4);
    assert_eq!(ja["angle_history"], jb["angle_history"]);
    for k in ["regression_deg", "triangle_deg", "stopped_by", "steps"] {
        assert_eq!(ja[k], jb[k], "{k}");
    }
}

fn run_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap()
}

/// Runs the tiny case uninterrupted into a/, and into b/ killed (SIGKILL) after checkpoint
/// `kill_after`, then resumed; asserts the heaps are identical. Returns (tempdir, a, b).
fn killed_after_checkpoint_resumes_bit_for_bit(
    kill_after: usize,
) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let o = simulate(&["--config", s(&case), "--out", s(&a), "--threads", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let mut child = Command::new(cargo_bin("repose"))
        .args([
            "simulate",
            "--config",
            s(&case),
            "--out",
            s(&b),
            "--threads",
            "2",
        ])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // Kill (SIGKILL) as soon as checkpoint `kill_after` has been written (t = 0.1 s each, of
    // ~0.7 s).
    let mut seen = 0;
    for line in lines.by_ref() {
        if line.unwrap().starts_with("checkpoint:") {
            seen += 1;
            if seen == kill_after {
                child.kill().unwrap();
                break;
            }
        }
    }
    child.wait().unwrap();
    assert_eq!(seen, kill_after, "no checkpoint line before the end");
    assert!(
        !b.join("run.json").exists(),
        "the run finished before it was killed"
    );
    assert!(b.join(".partial/checkpoint.bin").exists());

    let o = simulate(&["--resume", s(&b), "--threads", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("resuming"));
    let (da, db) = (
        std::fs::read(a.join("heap.dump")).unwrap(),
        std::fs::read(b.join("heap.dump")).unwrap(),
    );
    assert!(da == db, "resumed heap differs from the uninterrupted one");
    // The ParaView series continues seamlessly too.
    let pvd = |d: &Path| std::fs::read_to_string(d.join("vtk/heap.pvd")).unwrap();
    assert_eq!(pvd(&a), pvd(&b));
    let n = pvd(&a).matches("part=\"0\"").count(); // part 0: the grains, part 1: the walls
    let last = format!("vtk/heap_{:06}.vtu", n - 1);
    assert!(std::fs::read(a.join(&last)).unwrap() == std::fs::read(b.join(&last)).unwrap());
    let o = simulate(&["--resume", s(&b)]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("complete"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    (dir, a, b)
}

/// The mean angles of a measurement.json (regression, triangle).
fn summary_angles(m: &repose_vision::result::HeapMeasurement) -> (f64, f64) {
    let s = m.summary.as_ref().expect("a summary");
    (s.regression_deg.mean, s.triangle_deg.mean)
}

#[test]
fn the_final_heap_is_rendered_and_measured_and_the_collapse_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("out"));
    // History at the final scale: its last point is the final heap through the same pipeline.
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&out),
        "--set",
        "measure.history_px_per_mm=10",
        "--set",
        "rest.stop_on=ke",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pngs = |d: &str| {
        let mut v: Vec<String> = std::fs::read_dir(out.join(d))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png"))
            .collect();
        v.sort();
        v
    };
    let views: Vec<String> = (0..8).map(|k| format!("view_{k:02}.png")).collect();
    assert_eq!(pngs("views"), views);
    let overlays = pngs("overlays");
    assert_eq!(overlays.len(), 9, "{overlays:?}");
    assert!(overlays.contains(&"summary.png".to_string()));
    let img = image::open(out.join("views/view_03.png")).unwrap();
    // 10 px/mm: the 50 mm plate and 2 × 10 mm margins are 700 px wide.
    assert_eq!(img.width(), 700);
    assert!(out.join("angle_history.png").exists());

    // measurement.json is a HeapMeasurement (the schema of `repose measure --json`).
    let text = std::fs::read_to_string(out.join("measurement.json")).unwrap();
    let m: repose_vision::result::HeapMeasurement = serde_json::from_str(&text).unwrap();
    assert_eq!(m.views.len(), 8, "failures: {:?}", m.failures);
    for (k, v) in m.views.iter().enumerate() {
        assert_eq!(v.image, views[k]);
        assert!((v.azimuth_deg - 22.5 * k as f64).abs() < 1e-9);
        assert!((v.mm_per_px - 0.1).abs() < 0.002, "scale {}", v.mm_per_px);
        assert!(v.boundary.is_empty());
    }
    let (reg, tri) = summary_angles(&m);
    // against the heap's exact silhouettes (from heap.dump, without the renderer or the pipeline)
    let spheres = repose_testkit::dump_spheres(&out.join("heap.dump"));
    let exact_tri = repose_testkit::silhouette::triangle_angle_deg(&spheres, 0.050, 8);
    assert!(
        (tri - exact_tri).abs() < 0.15,
        "triangle {tri} vs exact {exact_tri}"
    );
    if let Some(exact_reg) =
        repose_testkit::silhouette::regression_angle_deg(&spheres, 0.050, 8, (0.2, 0.8))
    {
        assert!(
            (reg - exact_reg).abs() < 1.0,
            "regression {reg} vs exact {exact_reg}"
        );
    }
    // The same JSON keys as `repose measure --json`.
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    let keys: Vec<&String> = raw.as_object().unwrap().keys().collect();
    assert_eq!(keys, ["failures", "summary", "views"]);

    let j = run_json(&out);
    assert_eq!(j["regression_deg"]["mean"].as_f64(), Some(reg));
    assert_eq!(j["triangle_deg"]["mean"].as_f64(), Some(tri));
    assert_eq!(j["stopped_by"], "ke");
    let h = j["angle_history"].as_array().unwrap();
    assert!(h.len() >= 5, "{} history points", h.len());
    let last = h.last().unwrap();
    assert_eq!(last["t_s"].as_f64(), j["simulated_s"].as_f64());
    assert_eq!(last["regression_deg"].as_f64(), Some(reg));
    assert_eq!(last["triangle_deg"].as_f64(), Some(tri));
    assert_eq!(last["particles_on_plate"], j["particles_on_plate"]);
    assert_eq!(
        last["height_mm"].as_f64(),
        Some(m.summary.unwrap().height_mm.mean)
    );
    // Time-ordered, one per interval (0.05 s) from the lift on.
    let t: Vec<f64> = h
        .iter()
        .map(|e| e["t_after_lift_s"].as_f64().unwrap())
        .collect();
    assert_eq!(t[0], 0.0);
    assert!(t
        .windows(2)
        .all(|w| w[1] > w[0] && w[1] - w[0] < 0.05 + 0.011));
}

#[test]
fn the_angle_stop_rule_ends_the_run_before_its_time_limit() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("out"));
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&out),
        "--set",
        "rest.stop_on=angles",
        "--set",
        "rest.max_s=3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("angles settled at t ="), "{err}");
    let j = run_json(&out);
    assert_eq!(j["stopped_by"], "angles");
    assert_eq!(j["stop_on"], "angles");
    let rest = j["phases"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(rest["phase"], "run-to-rest");
    assert_eq!(rest["reached_rest"], true);
    let duration = rest["end_s"].as_f64().unwrap() - rest["start_s"].as_f64().unwrap();
    assert!(
        duration >= 0.4 - 1e-9 && duration < 2.0,
        "run to rest took {duration} s"
    );
    // The rule held: over the last 0.1 s both angles moved by less than 0.1°.
    let h = j["angle_history"].as_array().unwrap();
    let t_end = h.last().unwrap()["t_s"].as_f64().unwrap();
    assert_eq!(Some(t_end), j["simulated_s"].as_f64());
    let window: Vec<&serde_json::Value> = h
        .iter()
        .filter(|e| e["t_s"].as_f64().unwrap() >= t_end - 0.1 - 0.006)
        .collect();
    assert!(window.len() >= 3);
    for key in ["regression_deg", "triangle_deg"] {
        let v: Vec<f64> = window.iter().map(|e| e[key].as_f64().unwrap()).collect();
        let spread =
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread < 0.1, "{key} moved {spread}° in the last window");
    }
    assert!(out.join("measurement.json").exists());

    // With the rule off the same case runs on to its kinetic-energy criterion or its limit.
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&dir.path().join("ke")),
        "--set",
        "rest.stop_on=ke",
        "--set",
        "rest.max_s=3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let k = run_json(&dir.path().join("ke"));
    assert_ne!(k["stopped_by"], "angles");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("angles settled"));
}

#[test]
fn without_interval_measurements_only_the_final_heap_is_measured() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("out"));
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&out),
        "--set",
        "measure.interval_s=0",
        "--set",
        "rest.stop_on=ke",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = run_json(&out);
    assert_eq!(j["angle_history"].as_array().unwrap().len(), 0);
    assert!(!out.join("angle_history.png").exists());
    assert!(j["regression_deg"]["mean"].as_f64().is_some());
    // The angle rule without measurements is refused, naming the key.
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&dir.path().join("x")),
        "--set",
        "measure.interval_s=0",
        "--set",
        "rest.stop_on=angles",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("rest.stop_on"));
}

#[test]
fn bad_case_files_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[friction]\nmu_s = 0.5\nmu_x = 1\n").unwrap();
    let o = simulate(&["--config", s(&bad), "--out", s(&dir.path().join("o"))]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml: line 3, column 1") && err.contains("mu_x"),
        "{err}"
    );
    assert!(
        !dir.path().join("o").exists(),
        "nothing is written for a bad case"
    );

    let case = case_file(dir.path());
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&dir.path().join("o")),
        "--set",
        "numerics.dt=3e-4",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("numerics.dt") && err.contains("--force"),
        "{err}"
    );
}

#[test]
fn a_blow_up_stops_with_the_step_and_particle_and_keeps_no_result() {
    let dir = tempfile::tempdir().unwrap();
    let (case, out) = (case_file(dir.path()), dir.path().join("o"));
    // dt = 10 T_R with --force: the packing explodes.
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&out),
        "--force",
        "--set",
        "numerics.dt=3e-3",
        "--set",
        "numerics.check_interval_s=0.003",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("blew up at step") && err.contains("particle"),
        "{err}"
    );
    assert!(!out.join("run.json").exists());
}

#[test]
fn the_profile_names_the_rebuilds_and_the_time_of_each_phase_when_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let run = |out: &Path, profile: bool| {
        let mut c = Command::new(cargo_bin("repose"));
        c.args(["simulate", "--config", s(&case), "--out", s(out)]);
        c.args(["--set", "measure.interval_s=0", "--set", "rest.stop_on=ke"]);
        if profile {
            c.env("REPOSE_DEM_PROFILE", "1");
        } else {
            c.env_remove("REPOSE_DEM_PROFILE");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert!(!run(&a, false).contains("profile:"));
    let err = run(&b, true);
    let j = run_json(&b);
    let head = err
        .lines()
        .find(|l| l.contains("neighbour rebuilds in"))
        .unwrap_or_else(|| panic!("no rebuild count in:\n{err}"));
    let words: Vec<&str> = head.split_whitespace().collect();
    let rebuilds: u64 = words[1].parse().unwrap();
    let steps: u64 = words[5].parse().unwrap();
    assert_eq!(steps, j["steps"].as_u64().unwrap(), "{head}");
    assert!(rebuilds >= 1 && rebuilds <= steps, "{head}");
    let phase = |name: &str| -> f64 {
        let l = err
            .lines()
            .find(|l| l.starts_with("profile: ") && l.contains(name))
            .unwrap_or_else(|| panic!("no {name} line in:\n{err}"));
        l.split_whitespace().rev().nth(1).unwrap().parse().unwrap()
    };
    // the causes: the classic rule only ever rebuilds because a grain moved half a skin (the
    // rest are the builds at the start and after the lift)
    let causes = err
        .lines()
        .find_map(|l| l.strip_prefix("profile: rebuilds by cause: "))
        .unwrap_or_else(|| panic!("no causes in:\n{err}"));
    let count = |name: &str| -> u64 {
        let at = causes
            .find(name)
            .unwrap_or_else(|| panic!("no {name} in {causes}"));
        let rest = &causes[at + name.len()..];
        rest.split([',', ' '])
            .find(|w| !w.is_empty())
            .unwrap()
            .parse()
            .unwrap()
    };
    let moved = count("a grain moved the limit");
    assert!(moved >= 1 && moved < rebuilds, "{causes}");
    assert_eq!(
        (count("relative motion"), count("too many movers")),
        (0, 0),
        "{causes}"
    );
    let (team, list) = (phase("steps (team)"), phase("neighbour list"));
    let wall = j["wall_s"].as_f64().unwrap();
    assert!(team > 0.0 && list > 0.0 && team + list <= wall, "{err}");
    // the heap does not depend on timing the phases
    assert_eq!(
        std::fs::read(a.join("heap.dump")).unwrap(),
        std::fs::read(b.join("heap.dump")).unwrap()
    );
}

#[test]
fn a_run_writes_its_settled_bed_and_another_run_starts_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let quick = ["--set", "measure.interval_s=0", "--set", "rest.stop_on=ke"];
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    let mut args = vec!["--config", s(&case), "--out", s(&a)];
    args.extend(quick);
    let o = simulate(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ja = run_json(&a);
    assert!(ja["from_packing"].is_null());
    let bed = std::fs::read_to_string(a.join("settled.dump")).unwrap();
    let grains: u64 = bed.lines().nth(3).unwrap().trim().parse().unwrap();
    assert_eq!(grains, ja["particles_initial"].as_u64().unwrap());
    // from the first run's folder, on 1 and on 2 threads
    for (out, threads) in [(&b, "1"), (&c, "2")] {
        let mut args = vec!["--config", s(&case), "--out", s(out), "--threads", threads];
        args.extend(["--from-packing", s(&a)]);
        args.extend(quick);
        let o = simulate(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains("no fill or settle"));
    }
    let jb = run_json(&b);
    assert_eq!(jb["from_packing"], "packing.dump");
    assert_eq!(
        std::fs::read_to_string(b.join("packing.dump")).unwrap(),
        bed
    );
    assert!(!b.join("settled.dump").exists());
    assert_eq!(jb["particles_initial"].as_u64().unwrap(), grains);
    let phases: Vec<&str> = jb["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["phase"].as_str().unwrap())
        .collect();
    assert!(!phases.contains(&"settle"), "{phases:?}");
    assert!(jb["steps"].as_u64().unwrap() < ja["steps"].as_u64().unwrap());
    assert!(jb["regression_deg"]["mean"].as_f64().unwrap().is_finite());
    assert_eq!(
        std::fs::read(b.join("heap.dump")).unwrap(),
        std::fs::read(c.join("heap.dump")).unwrap(),
        "the same bed gives the same heap on any thread count"
    );
    // bad packings are named; LIGGGHTS is pointed to export-liggghts
    let missing = dir.path().join("no-such.dump");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    for (from, says) in [
        (s(&missing), "no-such.dump".to_string()),
        (s(&empty), "settled.dump".to_string()),
    ] {
        let x = dir.path().join("x");
        let o = simulate(&["--config", s(&case), "--out", s(&x), "--from-packing", from]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(&says), "{err}");
        assert!(!x.join("run.json").exists());
    }
    let o = simulate(&[
        "--config",
        s(&case),
        "--out",
        s(&dir.path().join("y")),
        "--from-packing",
        s(&a),
        "--engine",
        "liggghts",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("export-liggghts"),
        "{err}"
    );
}
