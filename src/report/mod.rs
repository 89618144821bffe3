//! `repose report PATH [--out FILE]`: one self-contained HTML file for a folder of photos (measured
//! now), a run folder (`repose simulate`), a comparison folder (`repose compare --out`), a sweep
//! folder (`repose sweep`) or a calibration folder (`repose calibrate --photos`). `repose measure ... --report FILE` and `repose simulate ... --report`
//! write the same page for what they have just done.
//!
//! This module decides what goes on the page (`sections`); `html` renders it.
mod calibration;
pub mod html;
mod sections;

use crate::batch::HeapResult;
use crate::measure::Args as MeasureArgs;
use anyhow::{bail, Context, Result};
use html::{Page, Section};
use repose_vision::result::HeapMeasurement;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `repose report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A folder of photos (measured now with the defaults of `repose measure`), a run folder
    /// (run.json), a comparison folder (compare.json, from `repose compare --out`), a sweep
    /// folder (sweep.toml / sweep.csv) or a calibration folder (calibration.toml, from `repose
    /// calibrate --photos`)
    #[arg(value_name = "PATH")]
    pub path: PathBuf,
    /// The HTML file to write (default: PATH/report.html)
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// What a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Run,
    Comparison,
    Sweep,
    Calibration,
    Photos,
}

/// Recognises the folder by the files repose writes into it.
pub fn kind_of(dir: &Path) -> Result<Kind> {
    if !dir.is_dir() {
        bail!("{}: not a folder", dir.display());
    }
    Ok(if dir.join(crate::run_summary::RUN_JSON).is_file() {
        Kind::Run
    } else if dir.join("compare.json").is_file() {
        Kind::Comparison
    } else if dir.join("sweep.toml").is_file() || dir.join("sweep.csv").is_file() {
        Kind::Sweep
    } else if dir.join(calibration::MARKER).is_file() {
        Kind::Calibration
    } else {
        Kind::Photos
    })
}

/// The page title's file part: the folder's name.
fn name_of(p: &Path) -> String {
    std::fs::canonicalize(p)
        .ok()
        .and_then(|c| c.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| p.display().to_string())
}

fn page(title: String, subtitle: String, sections: Vec<Section>) -> Page {
    Page {
        title,
        subtitle,
        sections,
    }
}

/// The page of a run folder.
pub fn run_page(dir: &Path) -> Result<Page> {
    Ok(page(
        format!("repose run: {}", name_of(dir)),
        format!("simulated cylinder-lift test in {}", dir.display()),
        sections::run(dir)?,
    ))
}

/// Writes the report of a run folder (after `repose simulate --report`).
pub fn write_run_report(dir: &Path, file: &Path) -> Result<()> {
    html::write(&run_page(dir)?, file)
}

/// The report of one measured heap, its overlays in `overlay_dir` (`repose measure --report`).
pub fn write_measure_report(
    file: &Path,
    inputs: &[PathBuf],
    heap: &HeapMeasurement,
    names: &[String],
    overlay_dir: &Path,
) -> Result<()> {
    let what: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
    let title = match inputs {
        [one] => format!("repose measurement: {}", name_of(one)),
        _ => format!("repose measurement: {} inputs", inputs.len()),
    };
    let p = page(
        title,
        format!("views measured from {}", what.join(", ")),
        sections::heap("Measurement", heap, names, Some(overlay_dir))?,
    );
    html::write(&p, file)
}

/// The report of a batch: the table of heaps, then each heap.
pub fn write_batch_report(file: &Path, root: &Path, heaps: &[HeapResult]) -> Result<()> {
    let mut all = vec![sections::batch_table(heaps)];
    for h in heaps {
        if let Ok(r) = &h.report {
            let mut s = sections::heap(&h.name, &r.heap, &r.names, h.overlay.as_deref())?;
            all.append(&mut s);
        }
    }
    let p = page(
        format!("repose batch: {}", name_of(root)),
        format!(
            "{} heaps, one per subfolder of {}",
            heaps.len(),
            root.display()
        ),
        all,
    );
    html::write(&p, file)
}

/// Gives `args` an overlay folder when a report is asked for and none is: a temporary one,
/// returned so that it lives as long as the caller needs it.
pub fn with_overlays(mut args: MeasureArgs) -> Result<(MeasureArgs, Option<tempfile::TempDir>)> {
    if args.report.is_none() || args.overlay.is_some() {
        return Ok((args, None));
    }
    let tmp = tempfile::Builder::new()
        .prefix("repose-report-")
        .tempdir()
        .context("cannot create a temporary folder for the report's overlays")?;
    args.overlay = Some(tmp.path().to_path_buf());
    Ok((args, Some(tmp)))
}

/// Measures a folder of photos with the defaults of `repose measure` and writes its report.
fn photos_report(dir: &Path, file: &Path) -> Result<ExitCode> {
    use clap::Parser;
    #[derive(Parser)]
    struct Measure {
        #[command(flatten)]
        args: MeasureArgs,
    }
    let mut args = Measure::try_parse_from(["measure".as_ref(), dir.as_os_str()])
        .context("measure options")?
        .args;
    args.report = Some(file.to_path_buf());
    crate::measure::run(args)
}

/// Runs `repose report`.
pub fn run(args: Args) -> Result<ExitCode> {
    let dir = &args.path;
    let file = args.out.clone().unwrap_or_else(|| dir.join("report.html"));
    let kind = kind_of(dir)?;
    let p = match kind {
        Kind::Photos => return photos_report(dir, &file),
        Kind::Run => run_page(dir)?,
        Kind::Comparison => page(
            format!("repose comparison: {}", name_of(dir)),
            format!("two heaps compared, from {}", dir.display()),
            sections::comparison(dir)?,
        ),
        Kind::Sweep => page(
            format!("repose sweep: {}", name_of(dir)),
            format!("parameter sweep in {}", dir.display()),
            sections::sweep(dir)?,
        ),
        Kind::Calibration => page(
            format!("repose calibration: {}", name_of(dir)),
            format!(
                "friction calibrated against photographs, in {}",
                dir.display()
            ),
            calibration::sections(dir)?,
        ),
    };
    html::write(&p, &file)?;
    eprintln!("report written to {}", file.display());
    println!("{}", file.display());
    Ok(ExitCode::SUCCESS)
}
