//! End-to-end tests of `repose measure` on generated 8-view sets: JSON schema,
//! angles near the truth (loosely: the precision tests belong to the pipeline), the table,
//! overlays, bad inputs and exit codes.
use assert_cmd::Command;
use image::{DynamicImage, GrayImage, Luma};
use repose_vision::synth::{generate, generate_set, SynthParams, SynthTruth};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Loose tolerance on the angles, degrees.
const TOL: f64 = 0.5;

/// Conditions of the generated views: a realistic photo at 8 px/mm, small enough to be quick.
fn params() -> SynthParams {
    SynthParams {
        width: 1100,
        height: 760,
        px_per_mm: 8.0,
        plate_center_x: 550.3,
        base_row: 540.4,
        left_deg: 37.0,
        right_deg: 35.0,
        ..SynthParams::default()
    }
}

/// Writes an 8-view set as view_00.png … view_07.png into `dir`; returns the truths.
fn write_set(dir: &Path, seed: u64) -> Vec<SynthTruth> {
    std::fs::create_dir_all(dir).unwrap();
    generate_set(&params(), 8, seed)
        .into_iter()
        .enumerate()
        .map(|(k, (img, truth))| {
            img.save(dir.join(format!("view_{k:02}.png"))).unwrap();
            truth
        })
        .collect()
}

fn repose() -> Command {
    Command::cargo_bin("repose").unwrap()
}

struct Run {
    code: i32,
    stdout: String,
    stderr: String,
}

fn run(args: &[&str]) -> Run {
    let out = repose().arg("measure").args(args).output().unwrap();
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8(out.stdout).unwrap(),
        stderr: String::from_utf8(out.stderr).unwrap(),
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(r: &Run) -> Value {
    serde_json::from_str(&r.stdout)
        .unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}):\n{}", r.stdout))
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number in {v}"))
}

/// Truncates the file to half its length.
fn truncate(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    std::fs::write(path, &bytes[..bytes.len() / 2]).unwrap();
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let b = std::fs::read(&p).unwrap();
            (p, b)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn json_has_the_schema_and_angles_near_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let truth = write_set(dir.path(), 7301);
    let r = run(&["--json", s(dir.path())]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    let v = json(&r);
    let views = v["views"].as_array().unwrap();
    assert_eq!(views.len(), 8);
    assert_eq!(v["failures"].as_array().unwrap().len(), 0);
    for (k, (view, t)) in views.iter().zip(&truth).enumerate() {
        let image = view["image"].as_str().unwrap();
        assert!(image.ends_with(&format!("view_{k:02}.png")), "{image}");
        assert!((num(view, &["azimuth_deg"]) - k as f64 * 22.5).abs() < 1e-9);
        let left = num(view, &["regression_deg", "left"]);
        let right = num(view, &["regression_deg", "right"]);
        let mean = num(view, &["regression_deg", "mean"]);
        assert!(
            (left - t.left_deg).abs() < TOL,
            "view {k} left {left} vs {}",
            t.left_deg
        );
        assert!(
            (right - t.right_deg).abs() < TOL,
            "view {k} right {right} vs {}",
            t.right_deg
        );
        assert!((mean - t.regression_mean_deg).abs() < TOL, "view {k}");
        let tri = num(view, &["triangle_deg"]);
        assert!(
            (tri - t.triangle_deg).abs() < TOL,
            "view {k} triangle {tri} vs {}",
            t.triangle_deg
        );
        assert!((num(view, &["height_mm"]) - t.height_mm).abs() < 1.0);
        assert!((num(view, &["base_mm"]) - 120.0).abs() < 1e-9);
        assert!((num(view, &["mm_per_px"]) - t.mm_per_px).abs() / t.mm_per_px < 0.01);
        assert!(
            view.get("boundary").is_none(),
            "boundary only with --boundary"
        );
    }
    let sm = &v["summary"];
    assert_eq!(sm["views"].as_u64(), Some(8));
    let n = truth.len() as f64;
    let reg_truth = truth.iter().map(|t| t.regression_mean_deg).sum::<f64>() / n;
    let tri_truth = truth.iter().map(|t| t.triangle_deg).sum::<f64>() / n;
    assert!((num(sm, &["regression_deg", "mean"]) - reg_truth).abs() < TOL);
    assert!((num(sm, &["triangle_deg", "mean"]) - tri_truth).abs() < TOL);
    // The spread over the views is the generator's spread of the true angles.
    let sd = |v: Vec<f64>| {
        let m = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    let reg_sd = sd(truth.iter().map(|t| t.regression_mean_deg).collect());
    let tri_sd = sd(truth.iter().map(|t| t.triangle_deg).collect());
    assert!(
        reg_sd > 0.5,
        "the generator should vary the views: sd {reg_sd}"
    );
    assert!((num(sm, &["regression_deg", "std"]) - reg_sd).abs() < 0.25);
    assert!((num(sm, &["triangle_deg", "std"]) - tri_sd).abs() < 0.25);
}

#[test]
fn output_is_the_same_bit_for_bit_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7302);
    let one = repose()
        .env("RAYON_NUM_THREADS", "1")
        .args(["measure", "--json", "--boundary", s(dir.path())])
        .output()
        .unwrap();
    let two = repose()
        .env("RAYON_NUM_THREADS", "2")
        .args(["measure", "--json", "--boundary", s(dir.path())])
        .output()
        .unwrap();
    assert!(one.status.success());
    assert_eq!(one.stdout, two.stdout);
    let v: Value = serde_json::from_slice(&one.stdout).unwrap();
    assert!(v["views"][0]["boundary"].as_array().unwrap().len() > 100);
}

#[test]
fn the_table_lists_every_view_and_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7303);
    let r = run(&[s(dir.path())]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    let header = r.stdout.lines().next().unwrap();
    for col in [
        "view",
        "image",
        "azimuth",
        "left",
        "right",
        "regression",
        "triangle",
        "height mm",
    ] {
        assert!(header.contains(col), "header lacks {col}: {header}");
    }
    for k in 0..8 {
        let line = r
            .stdout
            .lines()
            .find(|l| l.contains(&format!("view_{k:02}.png")))
            .unwrap_or_else(|| panic!("no row for view {k}:\n{}", r.stdout));
        assert!(line.contains(&format!("{:.1}°", k as f64 * 22.5)), "{line}");
        // aligned: every row as long as the header's columns
        assert!(line.chars().count() >= header.chars().count(), "{line}");
    }
    assert!(
        r.stdout.contains("summary over 8 of 8 views"),
        "{}",
        r.stdout
    );
    assert!(r.stdout.contains("regression") && r.stdout.contains(" ± "));
    assert!(serde_json::from_str::<Value>(&r.stdout).is_err());
}

#[test]
fn band_in_percent_equals_band_in_fractions_and_bad_bands_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7304);
    let pct = run(&["--json", "--band", "30,70", s(dir.path())]);
    let frac = run(&["--json", "--band", "0.3,0.7", s(dir.path())]);
    assert_eq!(pct.code, 0, "{}", pct.stderr);
    assert_eq!(pct.stdout, frac.stdout);
    let default = run(&["--json", s(dir.path())]);
    assert_ne!(default.stdout, frac.stdout, "--band has no effect");
    for bad in ["0.8,0.2", "-0.1,0.5", "0.2", "20,180", "a,b"] {
        let r = run(&["--band", bad, s(dir.path())]);
        assert_eq!(r.code, 2, "--band {bad} accepted");
        assert!(
            r.stderr.contains("band") || r.stderr.contains("LOW,HIGH"),
            "{}",
            r.stderr
        );
    }
}

#[test]
fn overlays_and_the_summary_picture_are_written_and_inputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let views = dir.path().join("views");
    write_set(&views, 7305);
    let before = files(&views);
    let out = dir.path().join("out/overlays");
    let r = run(&["--overlay", s(&out), s(&views)]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    for k in 0..8 {
        let p = out.join(format!("view_{k:02}_overlay.png"));
        let img = image::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!((img.width(), img.height()), (1100, 760));
        // the overlay is the photo with drawings: it differs from the photo in colour
        assert!(img
            .to_rgb8()
            .pixels()
            .any(|p| p.0[0] != p.0[1] || p.0[1] != p.0[2]));
    }
    let summary = image::open(out.join("summary.png")).unwrap();
    assert_eq!(
        (summary.width(), summary.height()),
        repose_vision::plot::SUMMARY_SIZE
    );
    assert_eq!(files(&views), before, "the input folder changed");
}

#[test]
fn overlays_into_the_input_folder_never_overwrite_and_are_skipped_next_time() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7306);
    let before = files(dir.path());
    let r = run(&["--overlay", s(dir.path()), s(dir.path())]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    let after = files(dir.path());
    for (p, bytes) in &before {
        let now = after.iter().find(|(q, _)| q == p).unwrap();
        assert_eq!(&now.1, bytes, "{} was overwritten", p.display());
    }
    assert_eq!(after.len(), before.len() + 9);
    // measuring the folder again ignores the overlays and the summary picture
    let again = run(&["--json", s(dir.path())]);
    assert_eq!(again.code, 0, "stderr: {}", again.stderr);
    assert_eq!(json(&again)["views"].as_array().unwrap().len(), 8);
    assert!(again.stderr.contains("skipping"), "{}", again.stderr);
}

#[test]
fn an_overlay_folder_that_cannot_be_made_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    write_set(&dir.path().join("views"), 7312);
    let file = dir.path().join("taken");
    std::fs::write(&file, "a file, not a folder").unwrap();
    let r = run(&["--overlay", s(&file), s(&dir.path().join("views"))]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("overlay folder") && r.stderr.contains("taken"),
        "{}",
        r.stderr
    );
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        "a file, not a folder"
    );
}

#[test]
fn an_empty_folder_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not an image").unwrap();
    let r = run(&[s(dir.path())]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no images in"), "{}", r.stderr);
    assert!(r.stderr.contains(s(dir.path())), "{}", r.stderr);
    assert!(r.stdout.is_empty());
    // with --json the error is also the one JSON object
    let r = run(&["--json", s(dir.path())]);
    assert_eq!(r.code, 2);
    let v = json(&r);
    assert!(v["summary"].is_null());
    assert!(v["failures"][0]["error"]
        .as_str()
        .unwrap()
        .contains("no images in"));
}

#[test]
fn a_missing_path_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing_here");
    let r = run(&[s(&missing)]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("nothing_here"), "{}", r.stderr);
    assert!(r.stderr.contains("no such file"), "{}", r.stderr);
    // no argument at all: a usage error
    let r = run(&[]);
    assert_eq!(r.code, 2);
}

#[test]
fn bad_files_among_good_ones_are_named_and_the_rest_measured() {
    let dir = tempfile::tempdir().unwrap();
    let truth = write_set(dir.path(), 7307);
    truncate(&dir.path().join("view_02.png"));
    std::fs::write(dir.path().join("view_05.png"), "this is text, not a PNG\n").unwrap();
    let blank = GrayImage::from_pixel(1100, 760, Luma([200]));
    std::fs::remove_file(dir.path().join("view_06.png")).unwrap();
    DynamicImage::ImageLuma8(blank)
        .save(dir.path().join("view_06.png"))
        .unwrap();

    let r = run(&[s(dir.path())]);
    assert_eq!(r.code, 1, "stderr: {}", r.stderr);
    for bad in ["view_02.png", "view_05.png", "view_06.png"] {
        let line = r
            .stderr
            .lines()
            .find(|l| l.contains(bad))
            .unwrap_or_else(|| panic!("{bad} not named in stderr:\n{}", r.stderr));
        assert!(line.starts_with("error:"), "{line}");
    }
    assert!(
        r.stderr.contains("3 of 8 views could not be measured"),
        "{}",
        r.stderr
    );
    assert!(
        r.stdout.contains("summary over 5 of 8 views"),
        "{}",
        r.stdout
    );
    assert!(r.stdout.contains("not measured"));

    let r = run(&["--json", s(dir.path())]);
    assert_eq!(r.code, 1);
    let v = json(&r);
    let views = v["views"].as_array().unwrap();
    assert_eq!(views.len(), 5);
    let failures = v["failures"].as_array().unwrap();
    let failed: Vec<&str> = failures
        .iter()
        .map(|f| f["image"].as_str().unwrap())
        .collect();
    assert_eq!(failed.len(), 3);
    for (f, bad) in failed
        .iter()
        .zip(["view_02.png", "view_05.png", "view_06.png"])
    {
        assert!(f.ends_with(bad), "{f}");
    }
    let blank_err = failures[2]["error"].as_str().unwrap();
    assert!(blank_err.to_lowercase().contains("heap"), "{blank_err}");
    // the views that worked keep their azimuth and their angles
    let v4 = views
        .iter()
        .find(|x| x["image"].as_str().unwrap().ends_with("view_04.png"))
        .unwrap();
    assert!((num(v4, &["azimuth_deg"]) - 90.0).abs() < 1e-9);
    assert!((num(v4, &["regression_deg", "mean"]) - truth[4].regression_mean_deg).abs() < TOL);
    assert_eq!(v["summary"]["views"].as_u64(), Some(5));
}

#[test]
fn nothing_measurable_exits_2_with_valid_json() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.png"), b"\x89PNG\r\n\x1a\n garbage").unwrap();
    DynamicImage::ImageLuma8(GrayImage::from_pixel(400, 300, Luma([30])))
        .save(dir.path().join("b.png"))
        .unwrap();
    let r = run(&["--json", s(dir.path())]);
    assert_eq!(r.code, 2);
    let v = json(&r);
    assert_eq!(v["views"].as_array().unwrap().len(), 0);
    assert_eq!(v["failures"].as_array().unwrap().len(), 2);
    assert!(v["summary"].is_null());
    assert!(
        r.stderr.contains("none of the 2 views could be measured"),
        "{}",
        r.stderr
    );
}

#[test]
fn explicit_files_are_views_in_the_given_order_and_odd_sizes_are_warned() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7308);
    let wide = SynthParams {
        width: 1200,
        plate_center_x: 600.3,
        seed: 99,
        ..params()
    };
    let (img, truth) = generate(&wide);
    let odd = dir.path().join("odd.PNG");
    img.save_with_format(&odd, image::ImageFormat::Png).unwrap();
    let a = dir.path().join("view_03.png");
    let b = dir.path().join("view_01.png");
    let r = run(&["--json", s(&a), s(&b), s(&odd)]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    let v = json(&r);
    let views = v["views"].as_array().unwrap();
    assert_eq!(views.len(), 3);
    assert!(views[0]["image"].as_str().unwrap().ends_with("view_03.png"));
    assert!(views[1]["image"].as_str().unwrap().ends_with("view_01.png"));
    assert!((num(&views[1], &["azimuth_deg"]) - 60.0).abs() < 1e-9);
    assert!((num(&views[2], &["regression_deg", "mean"]) - truth.regression_mean_deg).abs() < TOL);
    let warn = r
        .stderr
        .lines()
        .find(|l| l.contains("odd.PNG"))
        .unwrap_or_else(|| panic!("no size warning:\n{}", r.stderr));
    assert!(
        warn.starts_with("warning:") && warn.contains("1200"),
        "{warn}"
    );
    assert!(views[2]["warnings"][0].as_str().unwrap().contains("1200"));
}

#[test]
fn mm_per_px_overrides_the_scale() {
    let dir = tempfile::tempdir().unwrap();
    write_set(dir.path(), 7309);
    let r = run(&["--json", "--mm-per-px", "0.25", s(dir.path())]);
    assert_eq!(r.code, 0, "stderr: {}", r.stderr);
    let v = json(&r);
    for view in v["views"].as_array().unwrap() {
        assert_eq!(num(view, &["mm_per_px"]), 0.25);
    }
    for bad in ["0", "-1", "nan"] {
        let r = run(&["--mm-per-px", bad, s(dir.path())]);
        assert_eq!(r.code, 2, "--mm-per-px {bad} accepted");
    }
}

#[test]
fn polarity_base_row_and_threshold_reach_the_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let truth = write_set(dir.path(), 7311);
    let auto = run(&["--json", s(dir.path())]);
    let dark = run(&["--json", "--polarity", "dark", s(dir.path())]);
    assert_eq!(dark.code, 0, "{}", dark.stderr);
    assert_eq!(auto.stdout, dark.stdout, "auto should detect a dark heap");
    let light = run(&["--json", "--polarity", "light", s(dir.path())]);
    assert_ne!(light.stdout, dark.stdout, "--polarity has no effect");
    let bogus = run(&["--polarity", "grey", s(dir.path())]);
    assert_eq!(bogus.code, 2);
    assert!(bogus.stderr.contains("grey"), "{}", bogus.stderr);

    let row = format!("{}", truth[0].base_row);
    let given = run(&[
        "--json",
        "--base-row",
        &row,
        s(&dir.path().join("view_00.png")),
    ]);
    assert_eq!(given.code, 0, "{}", given.stderr);
    let v = json(&given);
    assert!((num(&v["views"][0], &["base_row"]) - truth[0].base_row).abs() < 1e-9);
    let outside = run(&[
        "--json",
        "--base-row",
        "5000",
        s(&dir.path().join("view_00.png")),
    ]);
    assert_eq!(outside.code, 2);
    assert!(json(&outside)["failures"][0]["error"]
        .as_str()
        .unwrap()
        .contains("5000"));

    let fixed = run(&["--json", "--threshold", "150", s(dir.path())]);
    assert_eq!(fixed.code, 0, "{}", fixed.stderr);
    assert_ne!(fixed.stdout, auto.stdout, "--threshold has no effect");
    let fv = json(&fixed);
    for (view, t) in fv["views"].as_array().unwrap().iter().zip(&truth) {
        let mean = num(view, &["regression_deg", "mean"]);
        assert!(
            (mean - t.regression_mean_deg).abs() < 1.0,
            "threshold 150: {mean} vs {}",
            t.regression_mean_deg
        );
    }
    assert_eq!(run(&["--threshold", "300", s(dir.path())]).code, 2);
}

#[test]
#[ignore = "writes an 8-view set to /tmp/repose_measure_sample/views to look at"]
fn write_sample_set() {
    write_set(Path::new("/tmp/repose_measure_sample/views"), 7310);
    let light = SynthParams {
        width: 420,
        height: 300,
        px_per_mm: 3.0,
        plate_center_x: 210.2,
        base_row: 215.3,
        polarity: repose_vision::pipeline::Polarity::LightHeap,
        jpeg_quality: Some(85),
        ..params()
    };
    let dir = Path::new("/tmp/repose_measure_sample/light3");
    std::fs::create_dir_all(dir).unwrap();
    for (k, (img, _)) in generate_set(&light, 8, 7313).into_iter().enumerate() {
        img.save(dir.join(format!("view_{k:02}.jpg"))).unwrap();
    }
}

/// A 200 mm plate: with `--plate-diameter-mm 200` the scale, base and heights come from it
/// (the angles are ratios and the same either way); the default 120 mm would make every length
/// 0.6 times too small.
#[test]
fn a_200_mm_plate_is_measured_at_its_own_scale() {
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        width: 1300,
        height: 800,
        px_per_mm: 5.0,
        plate_diameter_mm: 200.0,
        plate_center_x: 650.3,
        base_row: 600.4,
        left_deg: 35.0,
        right_deg: 33.0,
        ..SynthParams::default()
    };
    let truth: Vec<SynthTruth> = generate_set(&p, 8, 4040)
        .into_iter()
        .enumerate()
        .map(|(k, (img, truth))| {
            img.save(dir.path().join(format!("view_{k:02}.png")))
                .unwrap();
            truth
        })
        .collect();
    let n = truth.len() as f64;
    let mean = |f: &dyn Fn(&SynthTruth) -> f64| truth.iter().map(f).sum::<f64>() / n;
    let r = run(&["--json", "--plate-diameter-mm", "200", s(dir.path())]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v = json(&r);
    for view in v["views"].as_array().unwrap() {
        assert!((num(view, &["base_mm"]) - 200.0).abs() < 1e-9);
        assert!((num(view, &["mm_per_px"]) - 0.2).abs() < 0.002, "{view}");
    }
    let sm = &v["summary"];
    assert!((num(sm, &["height_mm", "mean"]) - mean(&|t| t.height_mm)).abs() < 1.0);
    assert!((num(sm, &["regression_deg", "mean"]) - mean(&|t| t.regression_mean_deg)).abs() < TOL);
    assert!((num(sm, &["triangle_deg", "mean"]) - mean(&|t| t.triangle_deg)).abs() < TOL);
    // Told nothing, repose takes the plate for 120 mm: the lengths shrink by 120/200.
    let d = json(&run(&["--json", s(dir.path())]));
    let ratio = num(&d["summary"], &["height_mm", "mean"]) / num(sm, &["height_mm", "mean"]);
    assert!((ratio - 0.6).abs() < 0.01, "{ratio}");
}
