//! `repose simulate` end to end on a tiny case: outputs, run.json, refusal of an earlier run,
//! SIGKILL + `--resume` giving the same heap bit for bit, and clear errors for bad input.
use assert_cmd::cargo::cargo_bin;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const TINY: &str = r#"
name = "tiny"
[geometry]
plate_diameter = 0.05
cylinder_diameter = 0.04
cylinder_height = 0.05
[particles]
count = 160
size = { kind = "constant", d = 0.005 }
[settle]
ke = 1e-8
min_s = 0.2
max_s = 0.6
[rest]
ke = 1e-8
min_s = 0.4
max_s = 1.0
[output]
vtk_interval_s = 0.1
checkpoint_interval_s = 0.1
"#;

fn case_file(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(&p, TINY).unwrap();
    p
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
    assert!(n("wall_s") > 0.0 && n("particle_steps_per_s") > 0.0);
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
    // Kill (SIGKILL) as soon as the second checkpoint has been written (t = 0.2 s, of ~0.8 s).
    let mut seen = 0;
    for line in lines.by_ref() {
        if line.unwrap().starts_with("checkpoint:") {
            seen += 1;
            if seen == 2 {
                child.kill().unwrap();
                break;
            }
        }
    }
    child.wait().unwrap();
    assert_eq!(seen, 2, "no checkpoint line before the end");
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
    let n = pvd(&a).matches("<DataSet").count();
    let last = format!("vtk/heap_{:06}.vtu", n - 1);
    assert!(std::fs::read(a.join(&last)).unwrap() == std::fs::read(b.join(&last)).unwrap());
    let o = simulate(&["--resume", s(&b)]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("complete"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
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
