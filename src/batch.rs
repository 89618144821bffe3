//! `repose measure --batch ROOT`: every subfolder of ROOT is the view set of one heap. Each is
//! measured as `repose measure SUBFOLDER` would (same options), and two tables are written with
//! the csv crate: `ROOT/heaps.csv`, one row per heap, and `ROOT/views.csv`, one row per view;
//! their columns are the JSON's names (`summary.regression_deg.mean` → `regression_deg_mean`).
//! A progress bar runs on a terminal; otherwise one line per heap goes to stderr.
use crate::measure::{collect_inputs, measure_all, Args, Report};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use repose_vision::flank_uncertainty::HeapIntervals;
use repose_vision::result::HeapMeasurement;
use repose_vision::{Method, Stored};
use schemars::JsonSchema;
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The tables' file names in ROOT.
pub const HEAPS_CSV: &str = "heaps.csv";
pub const VIEWS_CSV: &str = "views.csv";

/// One row of heaps.csv: a heap (subfolder) and its summary over the views.
#[derive(Serialize, JsonSchema, Clone, Debug, PartialEq)]
#[schemars(deny_unknown_fields)]
pub struct HeapRow {
    /// The subfolder's name.
    pub heap: String,
    /// Views measured (the n of the means).
    pub views: usize,
    /// Views that could not be measured.
    pub failures: usize,
    /// Regression angle: mean and sample standard deviation over the views, °.
    pub regression_deg_mean: Option<f64>,
    pub regression_deg_std: Option<f64>,
    /// Triangle angle: mean and sample standard deviation over the views, °.
    pub triangle_deg_mean: Option<f64>,
    pub triangle_deg_std: Option<f64>,
    /// Heap height: mean and sample standard deviation over the views, mm.
    pub height_mm_mean: Option<f64>,
    pub height_mm_std: Option<f64>,
    /// 95 % intervals of the mean angles over the views (`summary.intervals`), °.
    pub regression_ci95_deg_low: Option<f64>,
    pub regression_ci95_deg_high: Option<f64>,
    pub triangle_ci95_deg_low: Option<f64>,
    pub triangle_ci95_deg_high: Option<f64>,
    /// Why the heap could not be measured at all (empty otherwise).
    pub error: Option<String>,
}

/// One row of views.csv: a view of a heap (measured, or the error that stopped it).
#[derive(Serialize, JsonSchema, Clone, Debug, PartialEq)]
#[schemars(deny_unknown_fields)]
pub struct ViewRow {
    /// The subfolder's name.
    pub heap: String,
    /// The image file.
    pub image: String,
    pub azimuth_deg: Option<f64>,
    /// Regression angles of the left and right flanks and their mean, °.
    pub regression_deg_left: Option<f64>,
    pub regression_deg_right: Option<f64>,
    pub regression_deg_mean: Option<f64>,
    pub triangle_deg: Option<f64>,
    pub height_mm: Option<f64>,
    pub base_mm: Option<f64>,
    pub mm_per_px: Option<f64>,
    pub base_row: Option<f64>,
    pub plate_left: Option<f64>,
    pub plate_right: Option<f64>,
    pub area_mm2: Option<f64>,
    /// 95 % interval of the view's regression angle (`uncertainty.regression_ci95_deg`), °.
    pub regression_ci95_deg_low: Option<f64>,
    pub regression_ci95_deg_high: Option<f64>,
    /// Standard errors of the flank angles (`uncertainty.left.angle_se_deg`, ...), °.
    pub left_angle_se_deg: Option<f64>,
    pub right_angle_se_deg: Option<f64>,
    /// R² of the flank fits.
    pub left_r_squared: Option<f64>,
    pub right_r_squared: Option<f64>,
    /// The view's warnings, joined by "; ".
    pub warnings: Option<String>,
    /// Why the view could not be measured.
    pub error: Option<String>,
}

impl HeapRow {
    /// The method's mean and std over the views, °; None for a method heaps.csv has no
    /// columns for.
    pub fn angle(&self, m: Method) -> (Option<f64>, Option<f64>) {
        match m.stored() {
            Some(Stored::Regression) => (self.regression_deg_mean, self.regression_deg_std),
            Some(Stored::Triangle) => (self.triangle_deg_mean, self.triangle_deg_std),
            None => (None, None),
        }
    }
}

/// The width of a method's mean column in the printed table.
fn method_width(m: Method) -> usize {
    m.name().len().max(8)
}

/// The heap row of a measurement (or of a heap that could not be measured: `error`).
pub fn heap_row(heap: &str, m: Option<&HeapMeasurement>, error: Option<String>) -> HeapRow {
    let s = m.and_then(|m| m.summary.as_ref());
    let ci = |f: fn(&HeapIntervals) -> Option<[f64; 2]>, k: usize| {
        s.and_then(|s| s.intervals.as_ref())
            .and_then(f)
            .map(|c| c[k])
    };
    HeapRow {
        heap: heap.into(),
        views: m.map_or(0, |m| m.views.len()),
        failures: m.map_or(0, |m| m.failures.len()),
        regression_deg_mean: s.map(|s| s.regression_deg.mean),
        regression_deg_std: s.map(|s| s.regression_deg.std),
        triangle_deg_mean: s.map(|s| s.triangle_deg.mean),
        triangle_deg_std: s.map(|s| s.triangle_deg.std),
        height_mm_mean: s.map(|s| s.height_mm.mean),
        height_mm_std: s.map(|s| s.height_mm.std),
        regression_ci95_deg_low: ci(|i| i.regression_ci95_deg, 0),
        regression_ci95_deg_high: ci(|i| i.regression_ci95_deg, 1),
        triangle_ci95_deg_low: ci(|i| i.triangle_ci95_deg, 0),
        triangle_ci95_deg_high: ci(|i| i.triangle_ci95_deg, 1),
        error,
    }
}

/// The view rows of a heap, in view order (`names`: every view, measured or failed).
pub fn view_rows(heap: &str, m: &HeapMeasurement, names: &[String]) -> Vec<ViewRow> {
    let short = |n: &str| {
        Path::new(n)
            .file_name()
            .map_or(n.to_string(), |s| s.to_string_lossy().into_owned())
    };
    names
        .iter()
        .map(|name| {
            let mut row = ViewRow {
                heap: heap.into(),
                image: short(name),
                azimuth_deg: None,
                regression_deg_left: None,
                regression_deg_right: None,
                regression_deg_mean: None,
                triangle_deg: None,
                height_mm: None,
                base_mm: None,
                mm_per_px: None,
                base_row: None,
                plate_left: None,
                plate_right: None,
                area_mm2: None,
                regression_ci95_deg_low: None,
                regression_ci95_deg_high: None,
                left_angle_se_deg: None,
                right_angle_se_deg: None,
                left_r_squared: None,
                right_r_squared: None,
                warnings: None,
                error: None,
            };
            if let Some(v) = m.views.iter().find(|v| &v.image == name) {
                row.azimuth_deg = Some(v.azimuth_deg);
                row.regression_deg_left = Some(v.regression_deg.left);
                row.regression_deg_right = Some(v.regression_deg.right);
                row.regression_deg_mean = Some(v.regression_deg.mean);
                row.triangle_deg = Some(v.triangle_deg);
                row.height_mm = Some(v.height_mm);
                row.base_mm = Some(v.base_mm);
                row.mm_per_px = Some(v.mm_per_px);
                row.base_row = Some(v.base_row);
                row.plate_left = Some(v.plate_left);
                row.plate_right = Some(v.plate_right);
                row.area_mm2 = Some(v.area_mm2);
                if let Some(u) = &v.uncertainty {
                    row.regression_ci95_deg_low = u.regression_ci95_deg.map(|c| c[0]);
                    row.regression_ci95_deg_high = u.regression_ci95_deg.map(|c| c[1]);
                    row.left_angle_se_deg = u.left.angle_se_deg;
                    row.right_angle_se_deg = u.right.angle_se_deg;
                    row.left_r_squared = Some(u.left.r_squared);
                    row.right_r_squared = Some(u.right.r_squared);
                }
                row.warnings = (!v.warnings.is_empty()).then(|| v.warnings.join("; "));
            } else if let Some(f) = m.failures.iter().find(|f| &f.image == name) {
                row.error = Some(f.error.clone());
            }
            row
        })
        .collect()
}

/// Writes `rows` as CSV (header from the field names) through a temporary file and a rename.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    let write = || -> Result<()> {
        let mut w = csv::Writer::from_path(&tmp)?;
        for r in rows {
            w.serialize(r)?;
        }
        w.flush()?;
        Ok(())
    };
    write().with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}

/// The subfolders of `root`, in name order (hidden ones skipped).
pub fn heap_folders(root: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(root).with_context(|| {
        format!(
            "{}: cannot read the batch folder (one subfolder of views per heap)",
            root.display()
        )
    })?;
    let mut dirs = Vec::new();
    for e in entries {
        let p = e
            .with_context(|| format!("{}: cannot read", root.display()))?
            .path();
        let hidden = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if p.is_dir() && !hidden {
            dirs.push(p);
        }
    }
    dirs.sort();
    Ok(dirs)
}

/// One heap measured: its name, the measurement (or why there is none) and its overlay folder.
pub struct HeapResult {
    pub name: String,
    pub report: Result<Report, String>,
    pub overlay: Option<PathBuf>,
}

/// Measures one heap folder with the batch's options (overlays into `overlay_root/<name>/`).
fn measure_heap(args: &Args, dir: &Path, overlay_root: Option<&Path>) -> HeapResult {
    let name = dir
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let overlay = overlay_root.map(|r| r.join(&name));
    let run = || -> Result<Report> {
        let inputs = collect_inputs(&[dir.to_path_buf()])?.inputs;
        let mut a = args.clone();
        a.overlay = overlay.clone();
        if let Some(o) = &overlay {
            std::fs::create_dir_all(o)
                .with_context(|| format!("cannot create the overlay folder {}", o.display()))?;
        }
        measure_all(&inputs, &a)
    };
    HeapResult {
        name,
        report: run().map_err(|e| format!("{e:#}")),
        overlay,
    }
}

/// A progress bar over the heaps on a terminal; hidden otherwise.
fn progress(n: usize) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:30}] {pos}/{len} heaps {msg} (ETA {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// One line of the summary table.
fn line(r: &HeapRow) -> String {
    let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
    match &r.error {
        Some(e) => format!("{:<20}  not measured: {e}", r.heap),
        None => {
            let angles: String = Method::ALL
                .iter()
                .map(|&m| {
                    let (mean, std) = r.angle(m);
                    let w = method_width(m);
                    format!("  {:>w$} ± {:<5}", f(mean), f(std))
                })
                .collect();
            format!(
                "{:<20}  {:>5}  {:>8}{angles}  {:>9}",
                r.heap,
                r.views,
                r.failures,
                f(r.height_mm_mean)
            )
        }
    }
}

/// Runs `repose measure --batch ROOT`.
pub fn run(args: &Args, root: &Path) -> Result<ExitCode> {
    let dirs = heap_folders(root)?;
    if dirs.is_empty() {
        bail!(
            "{}: no subfolders; --batch measures every subfolder as one heap",
            root.display()
        );
    }
    let (args, _tmp) = crate::report::with_overlays(args.clone())?;
    let bar = progress(dirs.len());
    let mut results = Vec::new();
    for (k, dir) in dirs.iter().enumerate() {
        let r = measure_heap(&args, dir, args.overlay.as_deref());
        bar.set_message(r.name.clone());
        bar.inc(1);
        let status = match &r.report {
            Ok(rep) => format!("{} of {} views measured", rep.heap.views.len(), rep.total),
            Err(e) => format!("not measured: {e}"),
        };
        if bar.is_hidden() {
            eprintln!("[{}/{}] {}: {status}", k + 1, dirs.len(), r.name);
        }
        results.push(r);
    }
    bar.finish_and_clear();
    let mut heaps = Vec::new();
    let mut views = Vec::new();
    for r in &results {
        match &r.report {
            Ok(rep) => {
                heaps.push(heap_row(&r.name, Some(&rep.heap), None));
                views.extend(view_rows(&r.name, &rep.heap, &rep.names));
            }
            Err(e) => heaps.push(heap_row(&r.name, None, Some(e.clone()))),
        }
    }
    write_csv(&root.join(HEAPS_CSV), &heaps)?;
    write_csv(&root.join(VIEWS_CSV), &views)?;
    if args.json {
        let list: Vec<serde_json::Value> = results
            .iter()
            .map(|r| match &r.report {
                Ok(rep) => serde_json::json!({"heap": r.name, "measurement": rep.heap}),
                Err(e) => serde_json::json!({"heap": r.name, "error": e}),
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "heaps": list }))?
        );
    } else {
        let angles: String = Method::ALL
            .iter()
            .map(|&m| format!("  {:>w$}", format!("{m} °"), w = method_width(m) + 8))
            .collect();
        println!(
            "{:<20}  {:>5}  {:>8}{angles}  {:>9}",
            "heap", "views", "failures", "height mm"
        );
        for h in &heaps {
            println!("{}", line(h));
        }
    }
    eprintln!(
        "tables written to {} and {}",
        root.join(HEAPS_CSV).display(),
        root.join(VIEWS_CSV).display()
    );
    if let Some(file) = &args.report {
        crate::report::write_batch_report(file, root, &results)?;
        eprintln!("report written to {}", file.display());
    }
    let measured = heaps.iter().filter(|h| h.views > 0).count();
    let complete = heaps
        .iter()
        .filter(|h| h.error.is_none() && h.failures == 0 && h.views > 0)
        .count();
    Ok(ExitCode::from(if measured == 0 {
        2
    } else if complete < heaps.len() {
        1
    } else {
        0
    }))
}
