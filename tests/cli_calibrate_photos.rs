//! `repose calibrate --photos` end to end on the tiny case: "lab" photos rendered from a run
//! with friction hidden from the calibration (and another seed), a calibration of 12 runs, the
//! hidden pair inside the reported consistent region and the best pair's angles within the
//! seed-to-seed scatter of the hidden heap; resuming reuses every finished run and keeps every
//! proposal; its HTML report loads cleanly in a browser. Clear errors for bad options.
use std::path::{Path, PathBuf};

mod common;
mod support;
use support::{assert_clean_page, pictures_in, read_json, repose, s, stderr};

/// The hidden pair and the ranges searched.
const HIDDEN: (f64, f64) = (0.55, 0.25);
const MU_S: (f64, f64) = (0.2, 1.0);
const MU_R: (f64, f64) = (0.05, 0.8);

/// Runs the tiny case at the hidden pair with `seed` into DIR/hidden<seed>; returns the
/// regression and triangle angles (means over the views).
fn hidden_run(dir: &Path, case: &Path, seed: u64) -> (PathBuf, f64, f64) {
    let out = dir.join(format!("hidden{seed}"));
    let o = repose(&[
        "simulate",
        "--config",
        s(case),
        "--set",
        &format!("friction.mu_s={}", HIDDEN.0),
        "--set",
        &format!("friction.mu_r={}", HIDDEN.1),
        "--set",
        &format!("numerics.seed={seed}"),
        "--out",
        s(&out),
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "seed {seed}: {}", stderr(&o));
    let m = read_json(&out.join("measurement.json"));
    let sm = &m["summary"];
    (
        out,
        sm["regression_deg"]["mean"].as_f64().unwrap(),
        sm["triangle_deg"]["mean"].as_f64().unwrap(),
    )
}

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn calibrate_args<'a>(
    photos: &'a Path,
    case: &'a Path,
    out: &'a Path,
    budget: &'a str,
) -> Vec<&'a str> {
    vec![
        "calibrate",
        "--photos",
        s(photos),
        "--config",
        s(case),
        "--vary",
        "mu_s=0.2:1.0",
        "--vary",
        "mu_r=0.05:0.8",
        "--budget",
        budget,
        "--jobs",
        "2",
        "--seed",
        "3",
        "--out",
        s(out),
    ]
}

#[test]
fn photos_of_a_hidden_pair_are_calibrated_back_and_the_calibration_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let case = common::tiny_case(dir.path(), 0.0, 0.2);
    // The "lab": three heaps of the hidden material (seeds 2–4, none the calibration's seed 1);
    // the photos are re-rendered from the first at another scale than the runs' own views.
    let runs: Vec<(PathBuf, f64, f64)> =
        (2..=4).map(|k| hidden_run(dir.path(), &case, k)).collect();
    let photos = dir.path().join("photos");
    let o = repose(&[
        "render",
        s(&runs[0].0),
        "--out",
        s(&photos),
        "--views",
        "8",
        "--px-per-mm",
        "12",
        "--plate-diameter-mm",
        "50",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let reg: Vec<f64> = runs.iter().map(|r| r.1).collect();
    let tri: Vec<f64> = runs.iter().map(|r| r.2).collect();

    // First 10 runs, then resumed to 12: the first ten proposals must stay as they were.
    let out = dir.path().join("cal");
    let o = repose(&calibrate_args(&photos, &case, &out, "10"));
    assert!(o.status.success(), "{}", stderr(&o));
    let first: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("proposals.json")).unwrap())
            .unwrap();
    assert_eq!(first.len(), 10);
    let o = repose(&calibrate_args(&photos, &case, &out, "12"));
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("reused (finished earlier)").count(), 10, "{e}");
    let j = read_json(&out.join("calibration.json"));
    let proposals: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("proposals.json")).unwrap())
            .unwrap();
    assert_eq!(proposals.len(), 12);
    assert_eq!(
        proposals[..10],
        first[..],
        "resuming changed earlier proposals"
    );

    // The initial design is a Latin hypercube of 2·2 + 2 = 6 runs: one per sixth of each range.
    let runs_out = j["runs"].as_array().unwrap();
    assert_eq!(runs_out.len(), 12);
    for (key, (lo, hi)) in [("mu_s", MU_S), ("mu_r", MU_R)] {
        let mut strata: Vec<usize> = runs_out[..6]
            .iter()
            .map(|r| ((r["values"][key].as_f64().unwrap() - lo) / (hi - lo) * 6.0) as usize)
            .collect();
        strata.sort();
        assert_eq!(strata, vec![0, 1, 2, 3, 4, 5], "{key}");
    }
    assert!(runs_out[6..].iter().all(|r| r["phase"] == "optimisation"));
    for r in runs_out {
        assert!(
            r["misfit"].as_f64().is_some(),
            "run {} has no misfit: {r}",
            r["index"]
        );
        assert!(out
            .join(r["dir"].as_str().unwrap())
            .join("run.json")
            .exists());
    }

    // The hidden pair is inside the consistent region: a grid cell within half a step of it is
    // predicted consistent. The region must not be the whole box (else this proves nothing).
    let region = &j["consistent"];
    assert_eq!(region["kind"], "grid");
    let steps = region["steps"].as_f64().unwrap();
    let half = |(lo, hi): (f64, f64)| 0.5 * (hi - lo) / (steps - 1.0) + 1e-9;
    let inside = region["points"].as_array().unwrap().iter().any(|p| {
        (p[0].as_f64().unwrap() - HIDDEN.0).abs() <= half(MU_S)
            && (p[1].as_f64().unwrap() - HIDDEN.1).abs() <= half(MU_R)
    });
    let fraction = region["fraction"].as_f64().unwrap();
    assert!(
        inside,
        "the hidden pair is outside the consistent region: {region:#}"
    );
    assert!(fraction < 0.95, "the whole box is consistent ({fraction})");

    // The best run's angles lie within the seed-to-seed scatter of the hidden heap (two sd of
    // the three seeds' means, floored at 1°: three seeds estimate the sd roughly).
    let best = &j["best"];
    let photo_reg = j["target"]["regression"]["mean"].as_f64().unwrap();
    let photo_tri = j["target"]["triangle"]["mean"].as_f64().unwrap();
    for (name, got, photo, seeds) in [
        (
            "regression",
            best["regression_deg"].as_f64().unwrap(),
            photo_reg,
            &reg,
        ),
        (
            "triangle",
            best["triangle_deg"].as_f64().unwrap(),
            photo_tri,
            &tri,
        ),
    ] {
        let tol = 2.0 * sd(seeds).max(1.0);
        assert!(
            (got - photo).abs() <= tol,
            "{name}: best {got:.2}° vs photos {photo:.2}° (seeds {seeds:?}, tolerance {tol:.2}°)"
        );
    }
    for f in [
        "calibration_map.png",
        "calibration_convergence.png",
        "calibration_best_overlay.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // The calibration's HTML report: result, target, pictures, every run; clean in a browser.
    let html = dir.path().join("calibration.html");
    let o = repose(&["report", s(&out), "--out", s(&html)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&html).unwrap();
    for want in [
        "repose calibration",
        "Calibration result",
        "consistent with the photos",
        "Every run",
        "(best)",
        &format!("#{}:", best["index"]),
    ] {
        assert!(text.contains(want), "the calibration report lacks {want:?}");
    }
    assert_eq!(
        text.matches("<tr").count(),
        1 + 12,
        "a header and one row per run"
    );
    assert_eq!(pictures_in(&html), 3);
    assert_clean_page(
        "photos_of_a_hidden_pair_are_calibrated_back_and_the_calibration_resumes",
        &html,
    );

    // A rerun at the same budget runs nothing and reports the same.
    let o = repose(&calibrate_args(&photos, &case, &out, "12"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o).matches("reused (finished earlier)").count(), 12);
    assert_eq!(read_json(&out.join("calibration.json"))["best"], j["best"]);

    // Another seed is another calibration: refused, the folder untouched.
    let mut other = calibrate_args(&photos, &case, &out, "12");
    let seed_at = other.len() - 3;
    other[seed_at] = "4";
    let o = repose(&other);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("holds a different calibration"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read_json(&out.join("calibration.json"))["best"], j["best"]);
}

#[test]
fn bad_options_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let case = common::tiny_case(dir.path(), 0.0, 0.2);
    let photos = dir.path().join("photos");
    std::fs::create_dir_all(&photos).unwrap();
    let out = dir.path().join("cal");
    let run = |extra: &[&str]| {
        let mut a = vec![
            "calibrate",
            "--photos",
            s(&photos),
            "--config",
            s(&case),
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        repose(&a)
    };
    for (extra, want) in [
        (vec![], "at least one --vary"),
        (vec!["--vary", "mu_s=1.0:0.2"], "must be above LO"),
        (vec!["--vary", "mu_s"], "expected KEY=LO:HI"),
        (vec!["--vary", "nosuch.key=0:1"], "nosuch"),
        (vec!["--vary", "mu_s=0.2:1.0"], "no images"),
    ] {
        let o = run(&extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{extra:?}: {}", stderr(&o));
        assert!(
            !out.join("calibration.toml").exists(),
            "{extra:?} wrote into the folder"
        );
    }
    // The sweep mode's options and the photo mode's do not mix.
    let o = repose(&[
        "calibrate",
        "--sweep",
        s(dir.path()),
        "--target",
        "30",
        "--photos",
        s(&photos),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = repose(&["calibrate", "--target", "30"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--sweep"), "{}", stderr(&o));
}

#[test]
fn two_shards_share_one_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let case = common::tiny_case(dir.path(), 0.0, 0.2);
    let (hidden, _, _) = hidden_run(dir.path(), &case, 2);
    let photos = hidden.join("views");
    let out = dir.path().join("cal");
    // Both shards at once, each running its half of every batch of 2 and waiting for the other's.
    let spawn = |shard: &str| {
        let mut a = calibrate_args(&photos, &case, &out, "8");
        a.extend(["--shard", shard]);
        std::process::Command::new(assert_cmd::cargo::cargo_bin("repose"))
            .args(&a)
            .output()
    };
    let (a, b) = std::thread::scope(|sc| {
        let a = sc.spawn(|| spawn("0/2").unwrap());
        let b = sc.spawn(|| spawn("1/2").unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    assert!(a.status.success(), "shard 0: {}", stderr(&a));
    assert!(b.status.success(), "shard 1: {}", stderr(&b));
    let proposals: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("proposals.json")).unwrap())
            .unwrap();
    assert_eq!(proposals.len(), 8);
    // Each shard ran only its own runs (one line per run it finished itself).
    for (o, mine) in [(&a, 0), (&b, 1)] {
        for k in 0..8 {
            let line = format!("[{}/8] p{k:04}_", k + 1);
            assert_eq!(
                stderr(o).contains(&line),
                k % 2 == mine,
                "run {k}: {}",
                stderr(o)
            );
        }
    }
    // Without --shard, every run is found finished, and the result is the shards'.
    let o = repose(&calibrate_args(&photos, &case, &out, "8"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        stderr(&o).matches("reused (finished earlier)").count(),
        8,
        "{}",
        stderr(&o)
    );
}
