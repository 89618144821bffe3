//! `repose sweep` and `repose calibrate` end to end: calibration on tables of known angle
//! functions (the hits must lie on the analytic iso-line), clear errors for bad tables, grids and
//! targets, and a real two-point sweep of a tiny case (table, plot, resume by skipping, shards).
use assert_cmd::cargo::cargo_bin;
use repose::grid::{parse_axis, points, write_csv, Row};
use repose_vision::{ByMethod, Method};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

fn case_file(dir: &Path) -> PathBuf {
    common::tiny_case(dir, 0.0, 0.2)
}

fn repose(args: &[&str]) -> Output {
    Command::new(cargo_bin("repose"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Writes DIR/sweep.csv for the grid `grid` with regression angle `f(values)` and triangle
/// angle `g(values)`, as `repose sweep` would.
fn write_table(dir: &Path, grid: &[&str], f: impl Fn(&[f64]) -> f64, g: impl Fn(&[f64]) -> f64) {
    let axes: Vec<_> = grid.iter().map(|a| parse_axis(a).unwrap()).collect();
    let rows: Vec<Row> = points(&axes)
        .into_iter()
        .map(|p| Row {
            index: p.index,
            angles: ByMethod::from_fn(|m| {
                if m == Method::Regression {
                    (f(&p.values), 0.5)
                } else {
                    (g(&p.values), 0.7)
                }
            }),
            values: p.values,
            height_mm: 30.0,
            particles_on_plate: 1000,
            wall_s: 10.0,
            silhouette: None,
        })
        .collect();
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("sweep.csv"), write_csv(&axes, &rows)).unwrap();
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn calibration_on_a_plane_follows_the_analytic_iso_line() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("sweep");
    // regression = 20 + 10 μs + 20 μr, triangle = 15 + 10 μs + 20 μr (both exact under bilinear
    // interpolation): the target 38 is hit at μr = (18 − 10 μs)/20 and μr = (23 − 10 μs)/20.
    write_table(
        &sweep,
        &["mu_s=0.2:1.0:0.2", "mu_r=0.1:0.9:0.2"],
        |v| 20.0 + 10.0 * v[0] + 20.0 * v[1],
        |v| 15.0 + 10.0 * v[0] + 20.0 * v[1],
    );
    let j = json(&repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "38",
        "--sd",
        "1",
        "--json",
    ]));
    assert_eq!(j["axes"], serde_json::json!(["mu_s", "mu_r"]));
    assert_eq!(j["points"], 25);
    let methods = j["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    for (m, offset) in methods.iter().zip([18.0, 23.0]) {
        let lines = m["calibration"]["lines"].as_array().unwrap();
        assert_eq!(
            lines.len(),
            17,
            "4 sub-steps in each of the 4 intervals, plus the end"
        );
        let mut with_hits = 0;
        for l in lines {
            let x = l["x"].as_f64().unwrap();
            let want = (offset - 10.0 * x) / 20.0;
            let hits: Vec<f64> = l["hits"]
                .as_array()
                .unwrap()
                .iter()
                .map(|h| h.as_f64().unwrap())
                .collect();
            if (0.1..=0.9).contains(&want) {
                with_hits += 1;
                assert_eq!(hits.len(), 1, "{} at μs = {x}: {hits:?}", m["method"]);
                assert!(
                    (hits[0] - want).abs() < 1e-9,
                    "{} at μs = {x}: {} vs {want}",
                    m["method"],
                    hits[0]
                );
                // ± 1° is ± 0.05 in μr, cut at the edge of the swept range.
                let band = &l["consistent"][0];
                assert!((band[0].as_f64().unwrap() - (want - 0.05).max(0.1)).abs() < 1e-9);
                assert!((band[1].as_f64().unwrap() - (want + 0.05).min(0.9)).abs() < 1e-9);
            } else {
                assert!(
                    hits.is_empty(),
                    "{} at μs = {x}: no hit expected, got {hits:?}",
                    m["method"]
                );
            }
        }
        assert!(with_hits >= 9, "{with_hits}");
        assert!(Path::new(m["picture"].as_str().unwrap()).exists());
    }
    assert!(
        sweep.join("calibration_regression.png").exists()
            && sweep.join("calibration_triangle.png").exists()
    );
    // The table form says the same.
    let o = repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "38",
        "--method",
        "regression",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("mu_r at target"), "{out}");
    assert!(
        out.lines()
            .any(|l| l.trim_start().starts_with("0.6000  0.6000")),
        "{out}"
    );
    assert!(!out.contains("triangle"), "{out}");
}

#[test]
fn calibration_on_one_axis_interpolates_linearly() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("sweep");
    // μs = μr ∈ {0.3, 0.4, 0.5} giving 30, 35, 40°: 38° at 0.46, ±1° → 0.44…0.48.
    write_table(
        &sweep,
        &["mu_s,mu_r=0.3:0.5:0.1"],
        |v| 30.0 + 50.0 * (v[0] - 0.3),
        |v| 28.0 + 50.0 * (v[0] - 0.3),
    );
    let j = json(&repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "38",
        "--sd",
        "1",
        "--json",
        "--method",
        "regression",
    ]));
    assert_eq!(j["axes"], serde_json::json!(["mu_s=mu_r"]));
    let c = &j["methods"][0]["calibration"];
    assert_eq!(c["kind"], "line");
    assert!((c["hits"][0].as_f64().unwrap() - 0.46).abs() < 1e-9, "{c}");
    assert!(
        (c["consistent"][0][0].as_f64().unwrap() - 0.44).abs() < 1e-9,
        "{c}"
    );
    assert!(
        (c["consistent"][0][1].as_f64().unwrap() - 0.48).abs() < 1e-9,
        "{c}"
    );
    assert!(sweep.join("calibration_regression.png").exists());
    assert!(!sweep.join("calibration_triangle.png").exists());
}

#[test]
fn a_target_outside_the_swept_range_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("sweep");
    write_table(
        &sweep,
        &["mu_s=0.2:1.0:0.2", "mu_r=0.1:0.9:0.2"],
        |v| 20.0 + 10.0 * v[0] + 20.0 * v[1],
        |v| 20.0 + v[0],
    );
    let o = repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "60",
        "--sd",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("target 60.00° is outside the swept range 24.00°…48.00°"),
        "{e}"
    );
    assert!(e.contains("regression"), "{e}");
    assert!(o.stdout.is_empty(), "nothing printed before the error");
    // In range for one method only: that one is printed, the other is an error, exit 1.
    let o = repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "30",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["methods"].as_array().unwrap().len(), 1);
    assert_eq!(j["methods"][0]["method"], "regression");
    assert!(
        j["errors"][0]
            .as_str()
            .unwrap()
            .starts_with("triangle: target 30.00° is outside"),
        "{j}"
    );
    assert!(
        stderr(&o).contains("triangle: target 30.00° is outside the swept range 20.20°…21.00°"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_garbled_or_missing_table_names_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("sweep");
    write_table(
        &sweep,
        &["mu_s=0.1:0.5:0.1"],
        |v| 20.0 + 10.0 * v[0],
        |v| 20.0 + v[0],
    );
    let csv = sweep.join("sweep.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[2] = lines[2].replacen(",22.", ",2x2.", 1);
    std::fs::write(&csv, lines.join("\n")).unwrap();
    let o = repose(&["calibrate", "--sweep", s(&sweep), "--target", "22"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("sweep.csv: line 3:") && e.contains("2x2."),
        "{e}"
    );

    lines[2] = "2,0.3,1".into();
    std::fs::write(&csv, lines.join("\n")).unwrap();
    let e = stderr(&repose(&[
        "calibrate",
        "--sweep",
        s(&sweep),
        "--target",
        "22",
    ]));
    assert!(e.contains("sweep.csv: line 3: 3 fields, expected 9"), "{e}");

    let empty = dir.path().join("nothing");
    std::fs::create_dir_all(&empty).unwrap();
    let o = repose(&["calibrate", "--sweep", s(&empty), "--target", "22"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("nothing/sweep.csv: cannot read the sweep table"),
        "{e}"
    );
}

#[test]
fn grid_typos_fail_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let out = dir.path().join("sweep");
    for (grid, says) in [
        (
            "mu_s=0.1:1.0",
            "--grid mu_s=0.1:1.0: `0.1:1.0`: a range is START:STOP:STEP",
        ),
        ("friction.mu_x=0.1,0.2", "unknown field `mu_x`"),
        ("mu_s=0.1,abc", "`abc` is not a number"),
        (
            "friction.mu_s=-0.1,0.2",
            "`friction.mu_s` = -0.1 is out of range",
        ),
    ] {
        let o = repose(&[
            "sweep",
            "--config",
            s(&case),
            "--grid",
            grid,
            "--out",
            s(&out),
        ]);
        assert_eq!(o.status.code(), Some(2), "{grid}");
        let e = stderr(&o);
        assert!(e.contains(says), "{grid}: {e}");
        assert!(
            !out.exists(),
            "{grid}: nothing may be written before the grid is valid"
        );
    }
    // The failing point is named.
    let e = stderr(&repose(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "friction.mu_x=0.1,0.2",
        "--out",
        s(&out),
    ]));
    assert!(e.contains("grid point p0000_mu_x=0.1"), "{e}");
    // A key on the grid and in --set is ambiguous.
    let o = repose(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.1,0.2",
        "--set",
        "friction.mu_s=0.3",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("also given with --set"));
    assert!(!out.exists());
}

fn mtime(p: &Path) -> std::time::SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

fn table_rows(out: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    repose::grid::read_csv(&text).unwrap().1
}

#[test]
fn a_real_two_point_sweep_writes_its_table_and_plot_and_resumes_by_skipping() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let out = dir.path().join("sweep");
    let args = [
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s,mu_r=0.3,0.8",
        "--out",
        s(&out),
        "--jobs",
        "2",
        "--target",
        "25",
        "--sd",
        "2",
    ];
    let o = repose(&args);
    let e = stderr(&o);
    let runs: Vec<PathBuf> = ["p0000_mu_s=mu_r=0.3", "p0001_mu_s=mu_r=0.8"]
        .iter()
        .map(|n| out.join("points").join(n))
        .collect();
    for r in &runs {
        assert!(
            r.join("run.json").exists(),
            "{}: no run.json\n{e}",
            r.display()
        );
        assert!(
            r.join("measurement.json").exists(),
            "{}: `repose simulate` wrote no measurement.json\n{e}",
            r.display()
        );
        assert_eq!(
            std::fs::read_to_string(r.join("case.toml"))
                .unwrap()
                .contains("mu_s = 0.8\nmu_r = 0.8"),
            r.ends_with("p0001_mu_s=mu_r=0.8")
        );
    }
    assert!(o.status.success(), "{e}");
    let rows = table_rows(&out);
    assert_eq!(rows.len(), 2, "{e}");
    assert_eq!(rows[1].values, vec![0.8]);
    for r in &rows {
        assert!(
            r.particles_on_plate > 20 && r.particles_on_plate <= 160 && r.height_mm > 0.0,
            "{r:?}"
        );
    }
    // More friction, a steeper and higher heap. On this ~5-grain-high heap, over seeds 1–5 the
    // rise from μs = μr = 0.3 to 0.8 was 2.2–6.3° (triangle), 2.2–10.4° (regression) and
    // 2.4–5.4 mm (height), against a view-to-view std of the triangle angle of 0.4–0.9°.
    let (lo, hi) = (&rows[0], &rows[1]);
    let (tri, reg) = (Method::Triangle, Method::Regression);
    assert!(hi.angles[tri].0 > lo.angles[tri].0 + 1.5, "{lo:?} {hi:?}");
    assert!(hi.angles[reg].0 > lo.angles[reg].0, "{lo:?} {hi:?}");
    assert!(hi.height_mm > lo.height_mm + 1.0, "{lo:?} {hi:?}");
    assert!(out.join("sweep.png").exists() && out.join("sweep.toml").exists());
    assert_eq!(
        e.matches("[1/2]").count() + e.matches("[2/2]").count(),
        2,
        "one line per point: {e}"
    );

    // Rerun: both points are kept and skipped.
    let before: Vec<_> = runs.iter().map(|r| mtime(&r.join("run.json"))).collect();
    let o = repose(&args);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("skipped (finished earlier)").count(), 2, "{e}");
    let after: Vec<_> = runs.iter().map(|r| mtime(&r.join("run.json"))).collect();
    assert_eq!(before, after, "no point may run again");
    assert_eq!(table_rows(&out), rows);

    // A different grid in the same folder is refused without touching it.
    let o = repose(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.3,0.9",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("holds a different sweep"),
        "{}",
        stderr(&o)
    );
    assert_eq!(table_rows(&out), rows);
}

#[test]
fn shards_together_complete_the_sweep_and_a_broken_point_does_not_stop_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let out = dir.path().join("sweep");
    let grid = [
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_r=0.1,0.5",
        "--out",
        s(&out),
        "--jobs",
        "1",
    ];
    let run = |shard: &str| {
        let mut a: Vec<&str> = grid.to_vec();
        a.extend(["--shard", shard]);
        repose(&a)
    };
    let o = run("1/2");
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table_rows(&out);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].index, 1);
    assert!(
        !out.join("points/p0000_mu_r=0.1").exists(),
        "shard 1/2 must not run point 0"
    );
    let o = run("0/2");
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table_rows(&out);
    assert_eq!(
        rows.iter().map(|r| r.index).collect::<Vec<_>>(),
        vec![0, 1],
        "the union is complete"
    );
    assert!(out.join("sweep.png").exists());

    // A point whose run finished without a measurement is reported; the sweep goes on, exit 1.
    let bad = out.join("points/p0001_mu_r=0.5");
    std::fs::remove_file(bad.join("measurement.json")).unwrap();
    let o = repose(&grid);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("p0001_mu_r=0.5: FAILED") && e.contains("no measurement.json"),
        "{e}"
    );
    assert!(
        e.contains("skipped (finished earlier) p0000_mu_r=0.1"),
        "{e}"
    );
    assert_eq!(
        table_rows(&out).len(),
        1,
        "the table holds the finished points only"
    );
}

#[test]
fn an_interrupted_point_is_resumed_from_its_checkpoint() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let out = dir.path().join("sweep");
    let point = out.join("points/p0000_mu_s=0.5");
    // Interrupt the point's run exactly as a killed sweep would leave it: a SIGKILL after its
    // first checkpoint.
    let mut child = Command::new(cargo_bin("repose"))
        .args([
            "simulate",
            "--config",
            s(&case),
            "--set",
            "friction.mu_s=0.5",
            "--out",
            s(&point),
            "--threads",
            "1",
        ])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut killed = false;
    for line in lines {
        if line.unwrap().starts_with("checkpoint:") {
            child.kill().unwrap();
            killed = true;
            break;
        }
    }
    child.wait().unwrap();
    assert!(
        killed
            && !point.join("run.json").exists()
            && point.join(".partial/checkpoint.bin").exists()
    );

    let o = repose(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.5",
        "--out",
        s(&out),
        "--jobs",
        "1",
    ]);
    let log = std::fs::read_to_string(out.join("points/p0000_mu_s=0.5.log")).unwrap();
    assert!(log.contains("repose simulate: resuming"), "{log}");
    assert!(point.join("run.json").exists(), "{log}");
    assert!(o.status.success(), "{}\n{log}", stderr(&o));
    assert_eq!(table_rows(&out).len(), 1);
}

/// Writes a finished point folder as `repose simulate` leaves it (only the files the sweep reads:
/// the resolved case, which ties the results to the point, and the results).
fn fake_point(
    dir: &Path,
    case: &Path,
    set: &[String],
    regression: f64,
    triangle: f64,
    on_plate: u64,
) {
    std::fs::create_dir_all(dir).unwrap();
    let resolved = repose_dem::case::Case::load(case, set, false).unwrap();
    std::fs::write(dir.join("case.toml"), resolved.to_toml()).unwrap();
    let m = serde_json::json!({
        "views": [], "failures": [],
        "summary": {
            "views": 8,
            "regression_deg": {"mean": regression, "std": 0.25},
            "triangle_deg": {"mean": triangle, "std": 0.5},
            "height_mm": {"mean": 31.5, "std": 0.1},
        }
    });
    std::fs::write(dir.join("measurement.json"), m.to_string()).unwrap();
    // a complete run.json (the committed one of the full case), with this point's numbers
    let mut r: serde_json::Value =
        serde_json::from_str(include_str!("../benches/results/coke-psd-full/run.json")).unwrap();
    r["particles_on_plate"] = on_plate.into();
    r["wall_s"] = 12.5.into();
    std::fs::write(dir.join("run.json"), r.to_string()).unwrap();
}

#[test]
fn finished_points_make_the_table_and_heat_maps_without_running_again() {
    let dir = tempfile::tempdir().unwrap();
    let case = case_file(dir.path());
    let out = dir.path().join("sweep");
    // regression = 20 + 10 μs + 20 μr on a 2 × 3 grid, all points already finished.
    for (k, (ms, mr)) in [
        (0.2, 0.1),
        (0.2, 0.3),
        (0.2, 0.5),
        (0.6, 0.1),
        (0.6, 0.3),
        (0.6, 0.5),
    ]
    .into_iter()
    .enumerate()
    {
        let name = format!("p{k:04}_mu_s={ms}_mu_r={mr}");
        fake_point(
            &out.join("points").join(name),
            &case,
            &[format!("friction.mu_s={ms}"), format!("friction.mu_r={mr}")],
            20.0 + 10.0 * ms + 20.0 * mr,
            18.0 + 10.0 * ms + 20.0 * mr,
            900 + k as u64,
        );
    }
    let grid = [
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.2,0.6",
        "--grid",
        "mu_r=0.1:0.5:0.2",
        "--out",
        s(&out),
    ];
    let mut args = grid.to_vec();
    args.extend(["--target", "30", "--sd", "1"]);
    let o = repose(&args);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("skipped (finished earlier)").count(), 6, "{e}");
    assert!(!e.contains("to run"), "nothing may run: {e}");
    let rows = table_rows(&out);
    assert_eq!(rows.len(), 6);
    let r = &rows[4];
    assert_eq!((r.index, r.values.clone()), (4, vec![0.6, 0.3]));
    assert_eq!(
        (
            r.angles[Method::Regression],
            r.angles[Method::Triangle],
            r.height_mm,
            r.particles_on_plate,
            r.wall_s
        ),
        ((32.0, 0.25), (30.0, 0.5), 31.5, 904, 12.5)
    );
    let header = std::fs::read_to_string(out.join("sweep.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert_eq!(header, "index,mu_s,mu_r,regression_deg,regression_std_deg,triangle_deg,triangle_std_deg,height_mm,particles_on_plate,wall_s");
    for f in ["heatmap_regression.png", "heatmap_triangle.png"] {
        let img = image::open(out.join(f)).unwrap();
        assert!(img.width() > 500 && img.height() > 500, "{f}");
    }
    // A target outside the swept range still draws the maps, and says why there is no contour.
    let mut args = grid.to_vec();
    args.extend(["--target", "80"]);
    let o = repose(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("regression: target 80.00° is outside the swept range"),
        "{}",
        stderr(&o)
    );
    // calibrate reads the same table: 30° at μs = 0.2 is hit at μr = 0.4.
    let j = json(&repose(&[
        "calibrate",
        "--sweep",
        s(&out),
        "--target",
        "30",
        "--json",
        "--method",
        "regression",
    ]));
    let first = &j["methods"][0]["calibration"]["lines"][0];
    assert_eq!(first["x"], 0.2);
    assert!(
        (first["hits"][0].as_f64().unwrap() - 0.4).abs() < 1e-9,
        "{first}"
    );
}
