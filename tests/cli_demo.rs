//! `repose demo` end to end: the real demo case once (~30 s in the test profile), and a case
//! shrunk with the hidden `--set` for the folder rules (the same code path: the embedded case is
//! written into the run folder, simulated, rendered, measured, compared).
use assert_cmd::cargo::cargo_bin;
use std::path::Path;
use std::process::Command;

/// Overrides that make the demo case tiny (a 50 mm plate, 200 grains of 5 mm).
const TINY: &[&str] = &[
    "geometry.plate_diameter=0.05",
    "geometry.cylinder_diameter=0.04",
    "geometry.cylinder_height=0.05",
    "particles.count=200",
    "particles.size.d=0.005",
    "settle.min_s=0.2",
    "settle.max_s=0.6",
    "settle.ke=1e-8",
    "rest.min_s=0.3",
    "rest.max_s=1.0",
    "rest.ke=1e-8",
    "output.vtk_interval_s=0.2",
    "output.checkpoint_interval_s=0.5",
];

fn demo(cwd: &Path, extra: &[&str]) -> std::process::Output {
    let mut cmd = Command::new(cargo_bin("repose"));
    cmd.current_dir(cwd).arg("demo").args(["--threads", "2"]);
    for s in TINY {
        cmd.args(["--set", s]);
    }
    cmd.args(extra).output().unwrap()
}

#[test]
fn the_real_demo_case_runs_end_to_end_and_reports_the_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(cargo_bin("repose"))
        .current_dir(dir.path())
        .args(["demo", "--threads", "2"])
        .output()
        .unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{err}");
    let run = dir.path().join("repose-demo/run-001");
    for f in [
        "demo.toml",
        "case.toml",
        "run.json",
        "heap.dump",
        "measurement.json",
        "angle_history.png",
        "overlays/summary.png",
        "views/view_07.png",
        "vtk/heap.pvd",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    // The embedded case is the example file, word for word, and it is what ran.
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/demo.toml");
    assert_eq!(
        std::fs::read_to_string(run.join("demo.toml")).unwrap(),
        std::fs::read_to_string(&example).unwrap()
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(j["case"], "demo");
    assert_eq!(j["particles_initial"], 2000);
    for needle in [
        "grains",
        "on the plate",
        "regression",
        "triangle",
        "views/",
        "summary.png",
        "angle_history.png",
        "measurement.json",
        "heap.pvd",
    ] {
        assert!(out.contains(needle), "the report lacks {needle}:\n{out}");
    }
    // The report's angles are those of measurement.json, and plausible for μs 0.6, μr 0.3.
    let m: repose_vision::result::HeapMeasurement =
        serde_json::from_str(&std::fs::read_to_string(run.join("measurement.json")).unwrap())
            .unwrap();
    assert_eq!(m.views.len(), 8, "{:?}", m.failures);
    let s = m.summary.expect("the demo heap is measured");
    assert!(
        out.contains(&format!(
            "{:.2}° ± {:.2}°",
            s.regression_deg.mean, s.regression_deg.std
        )),
        "{out}"
    );
    // Both angles against the heap's exact silhouettes, computed from heap.dump without the
    // renderer or the pipeline (SPEC §5 on the spheres' projected discs). Measured: triangle
    // within 0.02°, regression within 0.7° (flanks of 7 mm grains, rough by ±2 mm; the exact
    // silhouette keeps grains the pipeline drops as separate from the heap).
    let spheres = repose_testkit::dump_spheres(&run.join("heap.dump"));
    let tri = repose_testkit::silhouette::triangle_angle_deg(&spheres, 0.120, 8);
    let reg = repose_testkit::silhouette::regression_angle_deg(&spheres, 0.120, 8, (0.2, 0.8))
        .expect("both flanks of the demo heap");
    assert!(
        (s.triangle_deg.mean - tri).abs() < 0.1,
        "{} vs exact {tri}",
        s.triangle_deg.mean
    );
    assert!(
        (s.regression_deg.mean - reg).abs() < 1.0,
        "{} vs exact {reg}",
        s.regression_deg.mean
    );
    // Compared with the realistic fixture photos when the source tree has them.
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photo_like");
    if fixtures.join("truth.json").exists() {
        assert!(out.contains("comparison with the photos in"), "{out}");
        assert!(
            out.contains("photo_like") && out.contains("regression_deg"),
            "{out}"
        );
        assert!(run.join("compare/compare.json").exists());
    } else {
        assert!(out.contains("skipped"), "{out}");
    }
}

#[test]
fn demos_go_into_new_numbered_folders_and_never_touch_earlier_ones() {
    let dir = tempfile::tempdir().unwrap();
    let o = demo(dir.path(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = dir.path().join("repose-demo/run-001");
    let before = std::fs::read(run.join("measurement.json")).unwrap();
    // The second one, compared with the first one's views, goes into run-002.
    let o = demo(
        dir.path(),
        &["--photos", run.join("views").to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(run.join("measurement.json")).unwrap(), before);
    let run2 = dir.path().join("repose-demo/run-002");
    // Same case, same seed: the same heap, bit for bit; compared with itself it agrees exactly.
    assert_eq!(
        std::fs::read(run2.join("measurement.json")).unwrap(),
        before
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("comparison with the photos"), "{out}");
    assert!(out.contains("+0.00"), "{out}");
    assert!(run2.join("compare/compare.json").exists());
}

#[test]
fn an_out_folder_that_is_not_empty_is_refused_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let keep = dir.path().join("precious.txt");
    std::fs::write(&keep, "earlier results").unwrap();
    let o = demo(dir.path(), &["--out", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(std::fs::read_to_string(&keep).unwrap(), "earlier results");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
