//! `repose demo [--out DIR]`: the built-in default case end to end, the README's first
//! command. Simulates the embedded examples/demo.toml (written into the run folder), which
//! renders and measures the heap through the photo pipeline (views/, overlays/,
//! measurement.json, angle_history.png), compares it with the realistic fixture photo set when
//! one is found, and prints a short report with the paths of the pictures. Earlier results are
//! never touched: without --out each demo goes into the next free ./repose-demo/run-NNN.
use crate::compare;
use crate::run_dir::{self, RunDir, RunState};
use crate::run_summary::RunSummary;
use crate::simulate;
use anyhow::{bail, Context, Result};
use repose_vision::result::HeapMeasurement;
use repose_vision::{MeasureOptions, Method};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The demo case (examples/demo.toml), embedded so that the binary works from anywhere.
pub const DEMO_TOML: &str = include_str!("../examples/demo.toml");
/// Where the demo runs go by default.
pub const DEFAULT_PARENT: &str = "repose-demo";

/// Options of `repose demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder (must be new or empty); default: the next free ./repose-demo/run-NNN
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Folder of photos (views) to compare the simulated heap with; default: the realistic
    /// generated set in fixtures/ (skipped when there is none)
    #[arg(long, value_name = "DIR")]
    pub photos: Option<PathBuf>,
    /// Worker threads (default: all cores); the result does not depend on it
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    /// Override a demo case value (for tests), as `repose simulate --set`
    #[arg(long = "set", value_name = "KEY=VALUE", hide = true)]
    pub set: Vec<String>,
}

/// The run-NNN number of a folder name, if it is one.
pub fn run_number(name: &str) -> Option<u32> {
    let digits = name.strip_prefix("run-")?;
    (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// The next free `parent/run-NNN` (one more than the highest existing number, from 001).
pub fn next_run_dir(parent: &Path) -> Result<PathBuf> {
    let mut highest = 0;
    if parent.exists() {
        let entries = std::fs::read_dir(parent)
            .with_context(|| format!("{}: cannot list the demo folder", parent.display()))?;
        for e in entries {
            let e =
                e.with_context(|| format!("{}: cannot list the demo folder", parent.display()))?;
            if let Some(n) = run_number(&e.file_name().to_string_lossy()) {
                highest = highest.max(n);
            }
        }
    }
    Ok(parent.join(format!("run-{:03}", highest + 1)))
}

/// Refuses an output folder that exists and is not empty (the demo never replaces anything).
fn check_out(out: &Path) -> Result<()> {
    if out.exists() {
        if !out.is_dir() {
            bail!("{}: exists and is not a folder", out.display());
        }
        let mut entries =
            std::fs::read_dir(out).with_context(|| format!("{}: cannot list", out.display()))?;
        if matches!(
            RunDir::new(out).state(),
            RunState::Started | RunState::Interrupted
        ) {
            bail!(
                "{}: holds an interrupted run; continue it with `repose simulate --resume {}`, or leave out --out to start a new demo",
                out.display(),
                out.display()
            );
        }
        if entries.next().is_some() {
            bail!(
                "{}: is not empty; the demo writes into a new folder (leave out --out to get the next free {DEFAULT_PARENT}/run-NNN)",
                out.display()
            );
        }
    }
    Ok(())
}

/// The millimetres per pixel of a fixture set, from its truth.json (the first `mm_per_px`
/// found in it), if any.
pub fn truth_mm_per_px(v: &serde_json::Value) -> Option<f64> {
    match v {
        serde_json::Value::Object(m) => m
            .get("mm_per_px")
            .and_then(|x| x.as_f64())
            .or_else(|| m.values().find_map(truth_mm_per_px)),
        serde_json::Value::Array(a) => a.iter().find_map(truth_mm_per_px),
        _ => None,
    }
}

/// Picks the fixture set to compare with from the sets (folders with truth.json) under
/// `root`: the one named "realistic…" (or "photo…"), else the one closest to 8 px/mm.
pub fn pick_fixture_set(root: &Path) -> Option<PathBuf> {
    let mut sets: Vec<(PathBuf, Option<f64>)> = std::fs::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("truth.json").is_file())
        .map(|p| {
            let scale = std::fs::read_to_string(p.join("truth.json"))
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .and_then(|v| truth_mm_per_px(&v));
            (p, scale)
        })
        .collect();
    sets.sort_by(|a, b| a.0.cmp(&b.0));
    let named = |p: &Path| {
        let n = p
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().to_lowercase());
        n.contains("realistic") || n.contains("photo")
    };
    if let Some((p, _)) = sets.iter().find(|(p, _)| named(p)) {
        return Some(p.clone());
    }
    let off = |s: &Option<f64>| s.map_or(f64::INFINITY, |mm| (1.0 / mm - 8.0).abs());
    sets.iter()
        .min_by(|a, b| off(&a.1).total_cmp(&off(&b.1)))
        .map(|(p, _)| p.clone())
}

/// Where to look for the fixture photos: ./fixtures, then the source tree this binary was
/// built from.
fn fixture_roots() -> Vec<PathBuf> {
    vec![
        PathBuf::from("fixtures"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures"),
    ]
}

/// The comparison with the photos, as printed text; None (with the reason) when skipped.
fn compare_with_photos(run: &Path, photos: &Path) -> Result<String> {
    let args = compare::Args {
        a: photos.to_path_buf(),
        b: run.to_path_buf(),
        json: false,
        out: Some(run.join("compare")),
        plate_diameter_mm: 120.0,
        cell_mm: repose_vision::silhouette_map::DEFAULT_CELL_MM,
        px_per_mm: 10.0,
        views: 8,
        unit: crate::render::Unit::M,
    };
    let mopts = MeasureOptions {
        plate_diameter_mm: args.plate_diameter_mm,
        ..MeasureOptions::default()
    };
    let a = compare::load_side(&args.a, &args, &mopts)?;
    let b = compare::load_side(&args.b, &args, &mopts)?;
    let c = compare::compare_sides(&a, &b, &mopts, args.cell_mm, args.out.as_deref())?;
    let path = run.join("compare").join("compare.json");
    run_dir::write_atomic(&path, serde_json::to_string_pretty(&c)?.as_bytes())?;
    Ok(repose_vision::compare::format_table(&c))
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", path.display()))
}

/// The closing report (stdout).
fn report(
    out: &Path,
    run: &RunSummary,
    m: &HeapMeasurement,
    wall_s: f64,
    comparison: &str,
) -> String {
    use std::fmt::Write;
    let mut r = String::new();
    let _ = writeln!(r, "\nrepose demo: done in {wall_s:.1} s (wall)");
    let _ = writeln!(
        r,
        "  grains        {} filled, settled fill height {:.1} mm; {} on the plate, {} fell off",
        run.particles_initial, run.settled_fill_height_mm, run.particles_on_plate, run.fell_off
    );
    let _ = writeln!(
        r,
        "  heap          {:.1} mm high; {:.2} s simulated in {} steps; run to rest ended by {}",
        run.heap_height_mm, run.simulated_s, run.steps, run.stopped_by
    );
    match &m.summary {
        Some(s) => {
            for (k, method) in Method::ALL.into_iter().enumerate() {
                let a = m.stats(method).expect("a summary means measured views");
                let over = if k == 0 {
                    format!("   (mean ± std over {} views)", s.views)
                } else {
                    String::new()
                };
                let _ = writeln!(
                    r,
                    "  {:<13} {:.2}° ± {:.2}°{over}",
                    method.name(),
                    a.mean,
                    a.std
                );
            }
        }
        None => {
            let _ = writeln!(
                r,
                "  angles        not measured: no view of the heap could be measured"
            );
        }
    }
    let _ = writeln!(r, "{comparison}");
    let _ = writeln!(r, "pictures and data:");
    let run = RunDir::new(out);
    let views = format!("{}/", run.path(run_dir::VIEWS).display());
    for (what, path) in [
        ("views", run.path(run_dir::VIEWS)),
        ("overlays", run.path(run_dir::OVERLAYS).join("summary.png")),
        ("angle history", run.path(run_dir::ANGLE_HISTORY_PNG)),
        ("measurement", run.path(run_dir::MEASUREMENT_JSON)),
        ("run summary", run.path(run_dir::RUN_JSON)),
        ("ParaView", run.path(run_dir::VTK).join("heap.pvd")),
    ] {
        if path.exists() {
            let shown = if path.is_dir() {
                views.clone()
            } else {
                path.display().to_string()
            };
            let _ = writeln!(r, "  {what:<14}{shown}");
        }
    }
    let map = out.join("compare").join("compare_map.png");
    if map.exists() {
        let _ = writeln!(r, "  {:<14}{}", "comparison", map.display());
    }
    r
}

/// Runs `repose demo`.
pub fn run(args: Args) -> Result<ExitCode> {
    let started = Instant::now();
    let out = match &args.out {
        Some(o) => o.clone(),
        None => next_run_dir(Path::new(DEFAULT_PARENT))?,
    };
    check_out(&out)?;
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    let config = out.join("demo.toml");
    std::fs::write(&config, DEMO_TOML)
        .with_context(|| format!("{}: cannot write", config.display()))?;
    eprintln!(
        "repose demo: simulating the demo case ({}) into {}",
        config.display(),
        out.display()
    );
    let code = simulate::run(simulate::Args {
        config: Some(config),
        set: args.set.clone(),
        out: Some(out.clone()),
        resume: None,
        from_packing: None,
        force: false,
        overwrite: false,
        threads: args.threads,
        report: false,
        engine: Default::default(),
    })?;
    if code != ExitCode::SUCCESS {
        return Ok(code);
    }
    let run = RunDir::new(&out);
    let run_json = RunSummary::read(&out)?;
    let m_path = run.path(run_dir::MEASUREMENT_JSON);
    let m: HeapMeasurement = serde_json::from_value(read_json(&m_path)?)
        .with_context(|| format!("{}: not a measurement", m_path.display()))?;
    let photos = args
        .photos
        .clone()
        .or_else(|| fixture_roots().iter().find_map(|r| pick_fixture_set(r)));
    let comparison = match photos {
        None => "comparison:   skipped: no fixture photo set found (fixtures/<set>/ with truth.json); give one with --photos DIR".to_string(),
        Some(dir) => match compare_with_photos(&out, &dir) {
            Ok(table) => format!("comparison with the photos in {} (A) — the simulated heap is B:\n{table}", dir.display()),
            Err(e) => format!("comparison with {}: not possible: {e:#}", dir.display()),
        },
    };
    crate::stdout::print(&report(
        &out,
        &run_json,
        &m,
        started.elapsed().as_secs_f64(),
        &comparison,
    ))?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_folders_are_numbered_after_the_highest() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            next_run_dir(&dir.path().join("none")).unwrap(),
            dir.path().join("none/run-001")
        );
        for n in ["run-001", "run-007", "run-x", "other", "run-"] {
            std::fs::create_dir(dir.path().join(n)).unwrap();
        }
        assert_eq!(
            next_run_dir(dir.path()).unwrap(),
            dir.path().join("run-008")
        );
        assert_eq!(run_number("run-042"), Some(42));
        assert_eq!(run_number("run-4a"), None);
    }

    #[test]
    fn the_realistic_set_is_picked_else_the_one_nearest_8_px_per_mm() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(pick_fixture_set(dir.path()), None);
        let set = |name: &str, mm: f64| {
            let p = dir.path().join(name);
            std::fs::create_dir(&p).unwrap();
            std::fs::write(
                p.join("truth.json"),
                format!("[{{\"view\": 0, \"truth\": {{\"mm_per_px\": {mm}}}}}]"),
            )
            .unwrap();
            p
        };
        set("a-coarse", 1.0 / 3.0);
        let eight = set("b-eight", 0.125);
        assert_eq!(pick_fixture_set(dir.path()), Some(eight));
        let real = set("z-realistic", 0.1);
        assert_eq!(pick_fixture_set(dir.path()), Some(real));
    }

    #[test]
    fn a_folder_with_files_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        check_out(dir.path()).unwrap();
        std::fs::write(dir.path().join("x"), "1").unwrap();
        assert!(check_out(dir.path())
            .unwrap_err()
            .to_string()
            .contains("not empty"));
    }

    #[test]
    fn the_embedded_case_is_valid() {
        repose_dem::case::Case::from_toml_str(DEMO_TOML, "demo.toml", &[], false).unwrap();
    }
}
