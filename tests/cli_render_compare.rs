//! `repose render` and `repose compare` end to end, including heaps imported from dumps.
use assert_cmd::Command;
use image::DynamicImage;
use repose_dem::dump::{write_atoms, DumpAtom};
use repose_vision::render::cone_of_spheres;
use repose_vision::synth::{generate_set, SynthParams};
use repose_vision::{load_image, measure_views, MeasureOptions};
use std::path::{Path, PathBuf};

fn repose() -> Command {
    Command::cargo_bin("repose").unwrap()
}

/// A dump of a cone of spheres of base angle `angle` (lengths multiplied by `scale`).
fn cone_dump(dir: &Path, name: &str, angle: f64, scale: f64) -> PathBuf {
    let atoms: Vec<DumpAtom> = cone_of_spheres(angle, 120.0, (0.001, 0.001), 20_000, 9)
        .iter()
        .enumerate()
        .map(|(i, s)| DumpAtom {
            id: i as u64 + 1,
            kind: 1,
            x: s.center.map(|c| c * scale),
            v: None,
            radius: s.radius * scale,
        })
        .collect();
    let p = dir.join(name);
    write_atoms(&p, 1000, &atoms).unwrap();
    p
}

fn measure_dir(dir: &Path) -> repose_vision::result::HeapMeasurement {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    let views: Vec<(String, DynamicImage)> = files
        .iter()
        .map(|p| (p.display().to_string(), load_image(p).unwrap()))
        .collect();
    measure_views(&views, &MeasureOptions::default())
}

#[test]
fn render_writes_views_that_measure_the_cone_angle() {
    let t = tempfile::tempdir().unwrap();
    let dump = cone_dump(t.path(), "heap.dump", 34.0, 1.0);
    let out = t.path().join("views");
    repose()
        .args([
            "render",
            dump.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .success()
        .stdout(predicates::str::contains("20000 spheres"));
    let names: Vec<String> = (0..8).map(|k| format!("view_{k:02}.png")).collect();
    for n in &names {
        assert!(out.join(n).is_file(), "{n} missing");
    }
    let m = measure_dir(&out);
    let s = m.summary.unwrap();
    assert_eq!(s.views, 8);
    assert!(
        (s.regression_deg.mean - 34.0).abs() < 0.3,
        "{}",
        s.regression_deg.mean
    );
    // a run folder (with heap.dump) works the same, at another scale and view count
    let out2 = t.path().join("views2");
    repose()
        .args([
            "render",
            t.path().to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
            "--views",
            "4",
            "--px-per-mm",
            "5",
        ])
        .assert()
        .success();
    assert!(out2.join("view_03.png").is_file() && !out2.join("view_04.png").exists());
    let img = image::open(out2.join("view_00.png")).unwrap();
    assert_eq!(img.width(), 700); // (120 + 2 × 10) mm × 5 px/mm
}

#[test]
fn measure_reads_a_dump_directly() {
    let t = tempfile::tempdir().unwrap();
    let dump = cone_dump(t.path(), "heap.dump", 32.0, 1.0);
    let out = repose()
        .args(["measure", dump.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: repose_vision::result::HeapMeasurement = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        m.views.len(),
        8,
        "a dump is rendered into the 8 standard views"
    );
    assert!(
        m.views[0].image.contains("heap.dump:view_00"),
        "{}",
        m.views[0].image
    );
    let s = m.summary.unwrap();
    assert!(
        (s.regression_deg.mean - 32.0).abs() < 0.3,
        "{}",
        s.regression_deg.mean
    );
    // a dump without a radius column fails with the file named, and --json stays valid
    let bad = t.path().join("bad.dump");
    std::fs::write(&bad, "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n-1 1\n-1 1\n-1 1\nITEM: ATOMS id type x y z\n1 1 0 0 0\n").unwrap();
    let out = repose()
        .args(["measure", bad.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let err = j["failures"][0]["error"].as_str().unwrap();
    assert!(err.contains("radius"), "{err}");
}

#[test]
fn render_reads_millimetre_dumps_only_when_told() {
    let t = tempfile::tempdir().unwrap();
    let dump = cone_dump(t.path(), "mm.dump", 36.0, 1000.0);
    let out = t.path().join("v");
    repose()
        .args([
            "render",
            dump.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("mm.dump").and(predicates::str::contains("--unit mm")));
    repose()
        .args([
            "render",
            dump.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--unit",
            "mm",
        ])
        .assert()
        .success();
    let s = measure_dir(&out).summary.unwrap();
    assert!(
        (s.regression_deg.mean - 36.0).abs() < 0.3,
        "{}",
        s.regression_deg.mean
    );
}

use predicates::prelude::PredicateBooleanExt;

#[test]
fn render_refuses_a_dump_without_radius() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("norad.dump");
    std::fs::write(
        &p,
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n1 1 0 0 0.01\n",
    )
    .unwrap();
    repose()
        .args([
            "render",
            p.to_str().unwrap(),
            "--out",
            t.path().join("o").to_str().unwrap(),
        ])
        .assert()
        .code(2)
        .stderr(
            predicates::str::contains("norad.dump")
                .and(predicates::str::contains("line 9"))
                .and(predicates::str::contains("no radius"))
                .and(predicates::str::contains("custom")),
        );
    assert!(!t.path().join("o").exists());
    repose()
        .args([
            "render",
            t.path().join("nothing").to_str().unwrap(),
            "--out",
            "x",
        ])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("no such file"));
}

/// A folder of 8 generated photos of a heap at `angle`; returns the folder and the true mean.
fn photo_set(dir: &Path, name: &str, angle: f64, seed: u64) -> (PathBuf, f64) {
    let p = SynthParams {
        left_deg: angle,
        right_deg: angle,
        view_spread_deg: 0.4,
        width: 900,
        height: 600,
        px_per_mm: 6.0,
        plate_center_x: 450.2,
        base_row: 420.3,
        ..SynthParams::default()
    };
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let set = generate_set(&p, 8, seed);
    let truth = set.iter().map(|(_, t)| t.regression_mean_deg).sum::<f64>() / 8.0;
    for (k, (img, _)) in set.iter().enumerate() {
        img.save(d.join(format!("view_{k:02}.png"))).unwrap();
    }
    (d, truth)
}

fn compare_json(a: &Path, b: &Path, extra: &[&str]) -> serde_json::Value {
    let out = repose()
        .args([
            "compare",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--json",
        ])
        .args(extra)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    serde_json::from_slice(&out).expect("stdout is one JSON object")
}

fn method<'a>(j: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    j["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == name)
        .unwrap()
}

#[test]
fn compare_two_photo_sets_finds_their_known_difference() {
    let t = tempfile::tempdir().unwrap();
    let (a, ta) = photo_set(t.path(), "a", 36.0, 31);
    let (b, tb) = photo_set(t.path(), "b", 38.0, 32);
    let out = t.path().join("cmp");
    let j = compare_json(&a, &b, &["--out", out.to_str().unwrap()]);
    let reg = &method(&j, "regression_deg")["test"];
    let d = reg["difference"].as_f64().unwrap();
    let ci = [
        reg["ci"][0].as_f64().unwrap(),
        reg["ci"][1].as_f64().unwrap(),
    ];
    assert!(
        (d - (tb - ta)).abs() < 0.2,
        "difference {d} vs truth {}",
        tb - ta
    );
    assert!(ci[0] <= tb - ta && tb - ta <= ci[1], "{ci:?}");
    assert_eq!(reg["agree"], false);
    assert_eq!(method(&j, "regression_deg")["a"]["n"], 8);
    assert!(j["map"]["rmse"].as_f64().unwrap() > 0.05);
    assert!(j["map"]["iou"].as_f64().unwrap() < 0.97);
    assert!(out.join("compare_map.png").is_file() && out.join("compare.json").is_file());
    // the table form
    repose()
        .args(["compare", a.to_str().unwrap(), b.to_str().unwrap()])
        .assert()
        .success()
        .stdout(
            predicates::str::contains("regression_deg")
                .and(predicates::str::contains("NO"))
                .and(predicates::str::contains("IoU")),
        );
}

#[test]
fn compare_two_dumps_a_run_folder_and_a_measurement_json() {
    let t = tempfile::tempdir().unwrap();
    let dump = cone_dump(t.path(), "heap.dump", 35.0, 1.0);
    // Two other cones: the triangle difference is the exact silhouettes' (SPEC §5 from the
    // spheres), and the maps part the more the angles differ.
    let oracle = |p: &Path| {
        repose_testkit::silhouette::triangle_angle_deg(&repose_testkit::dump_spheres(p), 0.12, 8)
    };
    let mut maps = Vec::new();
    for angle in [33.0, 31.0] {
        let other = cone_dump(t.path(), &format!("cone{angle}.dump"), angle, 1.0);
        let j = compare_json(&dump, &other, &[]);
        let expected = oracle(&other) - oracle(&dump);
        let d = method(&j, "triangle_deg")["test"]["difference"]
            .as_f64()
            .unwrap();
        assert!(
            (d - expected).abs() < 0.3,
            "{angle}°: difference {d}, exact {expected}"
        );
        assert!(expected < -1.0, "{expected}");
        maps.push((
            j["map"]["rmse"].as_f64().unwrap(),
            j["map"]["iou"].as_f64().unwrap(),
        ));
    }
    let ((rmse_near, iou_near), (rmse_far, iou_far)) = (maps[0], maps[1]);
    assert!(0.0 < rmse_near && rmse_near < rmse_far, "{maps:?}");
    assert!(iou_far < iou_near && iou_near < 1.0, "{maps:?}");
    // a run folder: its views/ are measured (here rendered from the same dump)
    let run = t.path().join("run");
    repose()
        .args([
            "render",
            dump.to_str().unwrap(),
            "--out",
            run.join("views").to_str().unwrap(),
        ])
        .assert()
        .success();
    let j = compare_json(&run, &dump, &[]);
    assert_eq!(j["map"]["rmse"], 0.0);
    assert_eq!(method(&j, "triangle_deg")["test"]["difference"], 0.0);
    // a measurement JSON on one side: angles compared, no map
    let (photos, _) = photo_set(t.path(), "p", 35.0, 5);
    let views: Vec<(String, DynamicImage)> = (0..8)
        .map(|k| {
            let p = photos.join(format!("view_{k:02}.png"));
            (p.display().to_string(), load_image(&p).unwrap())
        })
        .collect();
    let m = measure_views(&views, &MeasureOptions::default());
    let json = t.path().join("measurement.json");
    std::fs::write(&json, serde_json::to_string(&m).unwrap()).unwrap();
    let j = compare_json(&json, &dump, &[]);
    assert!(j["map"].is_null());
    let d = method(&j, "regression_deg")["test"]["difference"]
        .as_f64()
        .unwrap();
    assert!(
        d.abs() < 0.6,
        "a 35° photo set vs a 35° cone dump differ by {d}"
    );
    // bad input
    repose()
        .args([
            "compare",
            json.to_str().unwrap(),
            t.path().join("missing").to_str().unwrap(),
        ])
        .assert()
        .code(2)
        .stderr(
            predicates::str::contains("missing").and(predicates::str::contains("no such file")),
        );
    let junk = t.path().join("junk.txt");
    std::fs::write(&junk, "hello").unwrap();
    repose()
        .args(["compare", junk.to_str().unwrap(), dump.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("junk.txt"));
}
