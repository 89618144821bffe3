//! `repose calibrate --sweep DIR --target DEG [--sd DEG]`: the friction parameters whose
//! simulated angle matches a measured one, from the table of a sweep. (`--photos DIR` calibrates
//! from photos with simulations chosen adaptively instead: `crate::calibrate_photos`.)
//!
//! One axis: the parameter values where the (piecewise-linear) angle equals the target and the
//! intervals where it lies within target ± sd. Two axes: for every first-axis value (the grid
//! values refined `--refine` times) the second-axis values hitting the target and the intervals
//! within target ± sd, on the bilinear interpolation of the grid. Printed as a table (or JSON)
//! and drawn on the heat map (`DIR/calibration_<method>.png`).
use crate::grid::calibrate::{calibrate_1d, calibrate_2d, CalibrationLine, Grid2};
use crate::grid::{read_csv, Row};
use anyhow::{anyhow, bail, Context, Result};
use repose_vision::Method;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Which angle to calibrate on (`--method`): one method by its name, or `both`: every method,
/// one after the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodChoice {
    /// One method.
    One(Method),
    /// Every method, one after the other.
    Both,
}

impl MethodChoice {
    /// Every choice, in the order of `--help`: the methods, then `both`.
    const ALL: [MethodChoice; Method::COUNT + 1] = {
        let mut a = [MethodChoice::Both; Method::COUNT + 1];
        let mut i = 0;
        while i < Method::COUNT {
            a[i] = MethodChoice::One(Method::ALL[i]);
            i += 1;
        }
        a
    };

    /// The methods this selects.
    fn methods(self) -> Vec<Method> {
        match self {
            MethodChoice::One(m) => vec![m],
            MethodChoice::Both => Method::ALL.to_vec(),
        }
    }
}

impl clap::ValueEnum for MethodChoice {
    fn value_variants<'a>() -> &'a [Self] {
        &MethodChoice::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(match self {
            MethodChoice::One(m) => {
                clap::builder::PossibleValue::new(m.name()).help(m.description())
            }
            MethodChoice::Both => {
                clap::builder::PossibleValue::new("both").help("Both, one after the other")
            }
        })
    }
}

/// Options of `repose calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_long_help = "Exit code 0: every method calibrated; 1: one of the two methods \
could not be (e.g. the target is outside its swept range; the other is printed); 2: none could, \
or the table is missing or garbled."
)]
pub struct Args {
    /// The sweep folder (reads DIR/sweep.csv, written by `repose sweep`)
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "photos",
        conflicts_with = "photos"
    )]
    pub sweep: Option<PathBuf>,
    /// The measured angle to match, degrees (with --sweep)
    #[arg(
        long,
        value_name = "DEG",
        allow_hyphen_values = true,
        required_unless_present = "photos",
        conflicts_with = "photos"
    )]
    pub target: Option<f64>,
    /// Calibrate from a folder of photos of the heap instead: simulations chosen adaptively
    /// (needs --config, --vary, --out; see `crate::calibrate_photos`)
    #[arg(long, value_name = "DIR", requires_all = ["config", "out"])]
    pub photos: Option<PathBuf>,
    #[command(flatten)]
    pub photo: crate::calibrate_photos::PhotoArgs,
    /// Its standard deviation, degrees: report the parameters within target ± sd
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub sd: f64,
    /// Which angle
    #[arg(long, value_enum, default_value_t = MethodChoice::Both)]
    pub method: MethodChoice,
    /// Sub-steps between first-axis grid values (2 axes)
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub refine: u32,
    /// Print one JSON object instead of the table
    #[arg(long)]
    pub json: bool,
}

/// The options of the sweep mode, resolved.
struct SweepArgs {
    sweep: PathBuf,
    target: f64,
    sd: f64,
    method: MethodChoice,
    refine: u32,
    json: bool,
}

/// The calibration of one method.
#[derive(Serialize, Debug, Clone, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Calibration {
    /// One axis: values hitting the target, intervals within target ± sd.
    Line {
        /// Parameter values where the angle equals the target.
        hits: Vec<f64>,
        /// Intervals where the angle lies within target ± sd.
        consistent: Vec<(f64, f64)>,
    },
    /// Two axes: one entry per (refined) first-axis value.
    Grid {
        /// Per first-axis value, the second-axis hits and intervals.
        lines: Vec<LineOut>,
    },
}

/// One first-axis value of a 2-D calibration (serialisable form of [`CalibrationLine`]).
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct LineOut {
    /// First-axis value.
    pub x: f64,
    /// Second-axis values hitting the target.
    pub hits: Vec<f64>,
    /// Second-axis intervals within target ± sd.
    pub consistent: Vec<(f64, f64)>,
}

/// The result of one method, with the range the sweep covers and the picture drawn.
#[derive(Serialize, Debug, Clone)]
pub struct MethodResult {
    /// "regression" or "triangle".
    pub method: String,
    /// Smallest and largest angle of the sweep, degrees.
    pub range_deg: (f64, f64),
    /// The answer.
    pub calibration: Calibration,
    /// The quadratic response surface fitted to the table and its target iso-line with the 95 %
    /// band (None when the sweep has too few points; `surface_note` says why).
    pub surface: Option<SurfaceResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface_note: Option<String>,
    /// The picture written.
    pub picture: PathBuf,
}

/// The response surface of one method.
#[derive(Serialize, Debug, Clone)]
pub struct SurfaceResult {
    #[serde(flatten)]
    pub fit: crate::response_surface::Surface,
    /// Per first-parameter value (2 axes; one entry with x null for 1 axis), the second
    /// parameter's values on the target iso-line and the intervals of its 95 % band.
    pub iso_line: Vec<crate::response_surface::IsoPoint>,
}

/// Fits the response surface of one method and its iso-line at `refine` steps per grid interval.
fn surface_of(
    rows: &[Row],
    method: Method,
    labels: &[String],
    goal: Goal,
) -> Result<SurfaceResult> {
    let points: Vec<Vec<f64>> = rows.iter().map(|r| r.values.clone()).collect();
    let angles: Vec<f64> = rows.iter().map(|r| r.angles[method].0).collect();
    let fit = crate::response_surface::fit(labels, &points, &angles)?;
    let ranges: Vec<(f64, f64)> = (0..labels.len())
        .map(|k| {
            let v = points.iter().map(|p| p[k]);
            (
                v.clone().fold(f64::INFINITY, f64::min),
                v.fold(f64::NEG_INFINITY, f64::max),
            )
        })
        .collect();
    let mut first: Vec<f64> = points.iter().map(|p| p[0]).collect();
    first.sort_by(f64::total_cmp);
    first.dedup();
    let steps = (first.len().saturating_sub(1) * goal.refine).max(1);
    let iso_line = crate::response_surface::iso_line(&fit, &ranges, goal.target, steps);
    Ok(SurfaceResult { fit, iso_line })
}

/// Reads `DIR/sweep.csv`: axis labels and rows; errors name the file and the line.
pub fn load_table(dir: &Path) -> Result<(Vec<String>, Vec<Row>)> {
    let path = dir.join("sweep.csv");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read the sweep table (run `repose sweep --out {}` first)",
            path.display(),
            dir.display()
        )
    })?;
    let (labels, rows) = read_csv(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    if rows.is_empty() {
        bail!("{}: no finished point in the table", path.display());
    }
    Ok((labels, rows))
}

/// What to calibrate for: the target angle, its standard deviation (degrees) and the number of
/// sub-steps between first-axis grid values (2 axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Target angle, degrees.
    pub target: f64,
    /// Its standard deviation, degrees.
    pub sd: f64,
    /// Sub-steps between first-axis grid values.
    pub refine: usize,
}

/// Calibrates one method on the table and draws it into `picture`.
pub fn calibrate_method(
    labels: &[String],
    rows: &[Row],
    method: Method,
    goal: Goal,
    picture: &Path,
) -> Result<MethodResult> {
    let Goal { target, sd, refine } = goal;
    let pick = |r: &Row| r.angles[method];
    let (surface, surface_note) = match surface_of(rows, method, labels, goal) {
        Ok(s) => (Some(s), None),
        Err(e) => (None, Some(format!("{e:#}"))),
    };
    let angles: Vec<f64> = rows.iter().map(|r| pick(r).0).collect();
    let range = (
        angles.iter().copied().fold(f64::INFINITY, f64::min),
        angles.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let calibration = match labels.len() {
        1 => {
            let mut sorted: Vec<&Row> = rows.iter().collect();
            sorted.sort_by(|a, b| a.values[0].total_cmp(&b.values[0]));
            let xs: Vec<f64> = sorted.iter().map(|r| r.values[0]).collect();
            let ys: Vec<f64> = sorted.iter().map(|r| pick(r).0).collect();
            let (hits, consistent) =
                calibrate_1d(&xs, &ys, target, sd).map_err(|e| anyhow!("{method}: {e}"))?;
            let series = [(
                method.name(),
                sorted.iter().map(|r| pick(r)).collect::<Vec<_>>(),
            )];
            crate::heatmap::line_plot(
                &xs,
                &series,
                &labels[0],
                Some((target, sd)),
                Some((&hits, &consistent)),
                picture,
            )?;
            Calibration::Line { hits, consistent }
        }
        2 => {
            let pts: Vec<(f64, f64, f64)> = rows
                .iter()
                .map(|r| (r.values[0], r.values[1], pick(r).0))
                .collect();
            let grid = Grid2::from_points(&pts).context("sweep.csv")?;
            let lines =
                calibrate_2d(&grid, target, sd, refine).map_err(|e| anyhow!("{method}: {e}"))?;
            let title = format!("{method}: target {target:.1} ± {sd:.1}°");
            let surface_lines: Vec<CalibrationLine> = surface
                .iter()
                .flat_map(|s| &s.iso_line)
                .map(|p| CalibrationLine {
                    x: p.x,
                    hits: p.hits.clone(),
                    consistent: p.band.clone(),
                })
                .collect();
            crate::heatmap::heat_map(
                &grid,
                (&labels[0], &labels[1]),
                &title,
                Some(crate::heatmap::Contours {
                    interpolated: &lines,
                    surface: &surface_lines,
                    target,
                }),
                picture,
            )?;
            Calibration::Grid {
                lines: lines.into_iter().map(line_out).collect(),
            }
        }
        n => bail!("the sweep has {n} axes; calibrate works on 1 or 2"),
    };
    Ok(MethodResult {
        method: method.name().into(),
        range_deg: range,
        calibration,
        surface,
        surface_note,
        picture: picture.to_path_buf(),
    })
}

fn line_out(l: CalibrationLine) -> LineOut {
    LineOut {
        x: l.x,
        hits: l.hits,
        consistent: l.consistent,
    }
}

/// Numbers joined for the table ("—" for none).
fn list(v: &[f64]) -> String {
    if v.is_empty() {
        "—".into()
    } else {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Intervals joined for the table ("—" for none).
fn intervals(v: &[(f64, f64)]) -> String {
    if v.is_empty() {
        "—".into()
    } else {
        v.iter()
            .map(|(a, b)| format!("{a:.4}–{b:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The human-readable report of one method.
pub fn format_result(labels: &[String], r: &MethodResult, target: f64, sd: f64) -> String {
    let mut s = format!(
        "{} (swept angles {:.2}…{:.2}°), target {target:.2} ± {sd:.2}°:\n",
        r.method, r.range_deg.0, r.range_deg.1
    );
    match &r.calibration {
        Calibration::Line { hits, consistent } => {
            s += &format!("  {} at target: {}\n", labels[0], list(hits));
            s += &format!(
                "  {} within target ± sd: {}\n",
                labels[0],
                intervals(consistent)
            );
        }
        Calibration::Grid { lines } => {
            let (a, b) = (&labels[0], &labels[1]);
            s += &format!(
                "  {a:>8}  {:<24}  {b} within target ± sd\n",
                format!("{b} at target")
            );
            for l in lines {
                s += &format!(
                    "  {:>8.4}  {:<24}  {}\n",
                    l.x,
                    list(&l.hits),
                    intervals(&l.consistent)
                );
            }
        }
    }
    match (&r.surface, &r.surface_note) {
        (Some(sf), _) => s += &format_surface(labels, sf),
        (None, Some(note)) => s += &format!("  response surface: not fitted: {note}\n"),
        (None, None) => {}
    }
    s += &format!("  picture: {}\n", r.picture.display());
    s
}

/// The response surface's lines of the table.
fn format_surface(labels: &[String], sf: &SurfaceResult) -> String {
    let f = &sf.fit;
    let terms: Vec<String> = f
        .terms
        .iter()
        .zip(&f.coefficients)
        .zip(&f.std_errors)
        .map(|((t, c), e)| format!("{c:+.3} ({e:.3}) {t}"))
        .collect();
    let mut s = format!(
        "  response surface (least squares, standard errors in brackets): angle = {}\n  R² {:.4}, residual sd {:.2}°, {} dof\n",
        terms.join(" "),
        f.r_squared,
        f.residual_sd_deg,
        f.dof
    );
    match labels {
        [a] => {
            let p = &sf.iso_line[0];
            s += &format!(
                "  {a} at target (surface): {}; 95 % band: {}\n",
                list(&p.hits),
                intervals(&p.band)
            );
        }
        [a, b] => {
            s += &format!(
                "  {a:>8}  {:<24}  {b} in the 95 % band (surface)\n",
                format!("{b} at target (surface)")
            );
            for p in &sf.iso_line {
                s += &format!(
                    "  {:>8.4}  {:<24}  {}\n",
                    p.x,
                    list(&p.hits),
                    intervals(&p.band)
                );
            }
        }
        _ => {}
    }
    s
}

/// Runs `repose calibrate`.
pub fn run(args: Args) -> Result<ExitCode> {
    if let Some(photos) = &args.photos {
        return crate::calibrate_photos::run(photos, &args.photo, args.json);
    }
    let (Some(sweep), Some(target)) = (args.sweep.clone(), args.target) else {
        bail!("give --sweep DIR --target DEG, or --photos DIR");
    };
    run_sweep(args, sweep, target)
}

/// `repose calibrate --sweep DIR --target DEG`.
fn run_sweep(args: Args, sweep: PathBuf, target: f64) -> Result<ExitCode> {
    let args = SweepArgs {
        sweep,
        target,
        sd: args.sd,
        method: args.method,
        refine: args.refine,
        json: args.json,
    };
    if !args.target.is_finite() || !args.sd.is_finite() || args.sd < 0.0 {
        bail!(
            "--target must be a finite angle and --sd a finite number ≥ 0 (got {} and {})",
            args.target,
            args.sd
        );
    }
    let (labels, rows) = load_table(&args.sweep)?;
    let goal = Goal {
        target: args.target,
        sd: args.sd,
        refine: args.refine as usize,
    };
    let (mut results, mut errors) = (Vec::new(), Vec::new());
    for method in args.method.methods() {
        let picture = args.sweep.join(format!("calibration_{method}.png"));
        match calibrate_method(&labels, &rows, method, goal, &picture) {
            Ok(r) => results.push(r),
            Err(e) => errors.push(format!("{e:#}")),
        }
    }
    if results.is_empty() {
        bail!("{}", errors.join("\n"));
    }
    let j = serde_json::json!({
        "sweep": args.sweep.join("sweep.csv"),
        "target_deg": args.target,
        "sd_deg": args.sd,
        "axes": labels,
        "points": rows.len(),
        "methods": results,
        "errors": errors,
    });
    let json_path = args.sweep.join("calibration.json");
    crate::run_dir::write_atomic(&json_path, serde_json::to_string_pretty(&j)?.as_bytes())?;
    if args.json {
        crate::stdout::line(serde_json::to_string_pretty(&j)?)?;
    } else {
        crate::stdout::line(format_args!(
            "calibration from {} ({} points over {})",
            args.sweep.join("sweep.csv").display(),
            rows.len(),
            labels.join(" × ")
        ))?;
        for r in &results {
            crate::stdout::print(&format_result(&labels, r, args.target, args.sd))?;
        }
    }
    for e in &errors {
        eprintln!("error: {e}");
    }
    Ok(if errors.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_read_friendly() {
        assert_eq!(list(&[]), "—");
        assert_eq!(list(&[0.25, 0.5]), "0.2500, 0.5000");
        assert_eq!(intervals(&[(0.1, 0.2)]), "0.1000–0.2000");
    }
}
