//! The results of a photo calibration: the surrogate over the box, the best run, the set
//! consistent with the photos, calibration.json, the pictures and the printed summary.
use super::{gp_data, Cal, Outcome, Target};
use crate::gp::Gp;
use anyhow::{Context, Result};
use repose_vision::ByMethod;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Points per axis of the evaluation grid (1 or 2 parameters).
const GRID_STEPS: [usize; 3] = [0, 201, 61];
/// Sampled evaluation points for 3 or more parameters.
const SAMPLES: usize = 4096;

/// One run in calibration.json.
#[derive(Serialize, Debug)]
struct RunOut {
    index: usize,
    /// "design" (the initial Latin hypercube) or "optimisation".
    phase: &'static str,
    batch: usize,
    dir: String,
    values: BTreeMap<String, f64>,
    /// Each method's angle (fields "regression_deg", "triangle_deg").
    #[serde(
        flatten,
        serialize_with = "repose_vision::method::serialize_by_json_key"
    )]
    angles: ByMethod<Option<f64>>,
    silhouette_rmse: Option<f64>,
    silhouette_iou: Option<f64>,
    /// Weighted terms of the methods (in `Method::ALL` order) and the map.
    terms: Option<Vec<f64>>,
    misfit: Option<f64>,
    /// Smallest misfit of the runs so far (this one included).
    best_so_far: Option<f64>,
    error: Option<String>,
}

/// The region consistent with the photos, on the evaluation set.
#[derive(Serialize, Debug)]
pub struct Consistent {
    /// The χ² threshold on the predicted misfit.
    pub threshold: f64,
    /// Runs whose own misfit is below it.
    pub runs: Vec<usize>,
    /// "grid" (1–2 parameters: `steps` per axis over the box) or "sample" (seeded points).
    pub kind: &'static str,
    pub steps: usize,
    /// The evaluated points (parameter values) predicted within the threshold.
    pub points: Vec<Vec<f64>>,
    /// Smallest and largest value of each parameter over those points (None if empty).
    pub ranges: Vec<Option<(f64, f64)>>,
    /// Fraction of the box within.
    pub fraction: f64,
}

/// The surrogate evaluated over the box.
pub struct Surface {
    /// Unit coordinates of the evaluation points.
    pub unit: Vec<Vec<f64>>,
    /// Predicted misfit at each.
    pub misfit: Vec<f64>,
    pub steps: usize,
}

/// Evaluates the process (of ln(1 + misfit)) over the grid or sample of the box.
fn surface(cal: &Cal, gp: &Gp) -> Surface {
    let d = cal.params.len();
    let (unit, steps) = if d <= 2 {
        let n = GRID_STEPS[d];
        let u = |k: usize| k as f64 / (n - 1) as f64;
        let pts: Vec<Vec<f64>> = if d == 1 {
            (0..n).map(|i| vec![u(i)]).collect()
        } else {
            (0..n * n).map(|k| vec![u(k / n), u(k % n)]).collect()
        };
        (pts, n)
    } else {
        (crate::design::uniform(SAMPLES, d, cal.seed, u64::MAX), 0)
    };
    let misfit = unit
        .iter()
        .map(|p| gp.predict(p).0.exp_m1().max(0.0))
        .collect();
    Surface {
        unit,
        misfit,
        steps,
    }
}

fn consistent(cal: &Cal, s: &Surface, outcomes: &[Outcome]) -> Consistent {
    let threshold = cal.target.threshold;
    let points: Vec<Vec<f64>> = s
        .unit
        .iter()
        .zip(&s.misfit)
        .filter(|(_, m)| **m <= threshold)
        .map(|(u, _)| cal.values(u))
        .collect();
    let ranges = (0..cal.params.len())
        .map(|k| {
            let v = points.iter().map(|p| p[k]);
            let lo = v.clone().fold(f64::INFINITY, f64::min);
            let hi = v.fold(f64::NEG_INFINITY, f64::max);
            (lo <= hi).then_some((lo, hi))
        })
        .collect();
    Consistent {
        threshold,
        runs: outcomes
            .iter()
            .filter(|o| o.result.as_ref().is_ok_and(|r| r.2 <= threshold))
            .map(|o| o.proposal.index)
            .collect(),
        kind: if s.steps > 0 { "grid" } else { "sample" },
        steps: s.steps,
        fraction: points.len() as f64 / s.unit.len() as f64,
        points,
        ranges,
    }
}

fn run_out(cal: &Cal, o: &Outcome, best: &mut f64) -> RunOut {
    let p = &o.proposal;
    let ok = o.result.as_ref().ok();
    if let Some((_, _, m)) = ok {
        *best = best.min(*m);
    }
    RunOut {
        index: p.index,
        phase: if p.batch == 0 {
            "design"
        } else {
            "optimisation"
        },
        batch: p.batch,
        dir: format!("points/{}", cal.point(p).dir_name(&cal.sweep.axes)),
        values: cal
            .params
            .iter()
            .zip(&p.values)
            .map(|(q, v)| (q.label(), *v))
            .collect(),
        angles: ByMethod::from_fn(|m| ok.map(|r| r.0.angles[m].0)),
        silhouette_rmse: ok.and_then(|r| r.0.silhouette.map(|s| s.0)),
        silhouette_iou: ok.and_then(|r| r.0.silhouette.map(|s| s.1)),
        terms: ok.map(|r| r.1.clone()),
        misfit: ok.map(|r| r.2),
        best_so_far: best.is_finite().then_some(*best),
        error: o.result.as_ref().err().cloned(),
    }
}

/// Writes calibration.json and the pictures and prints the summary.
pub fn finish(cal: &Cal, outcomes: &[Outcome], out: &Path, json: bool) -> Result<ExitCode> {
    let (x, y) = gp_data(cal, outcomes)?;
    let gp = Gp::fit(&x, &y)?;
    let surf = surface(cal, &gp);
    let region = consistent(cal, &surf, outcomes);
    let mut best_so_far = f64::INFINITY;
    let runs: Vec<RunOut> = outcomes
        .iter()
        .map(|o| run_out(cal, o, &mut best_so_far))
        .collect();
    let best = runs
        .iter()
        .filter(|r| r.misfit.is_some())
        .min_by(|a, b| {
            a.misfit
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.misfit.unwrap_or(f64::INFINITY))
        })
        .context("no run could be scored")?;
    let (k_min, _) = surf
        .misfit
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("a non-empty evaluation set");
    let predicted_best = serde_json::json!({
        "values": labelled(cal, &cal.values(&surf.unit[k_min])),
        "misfit": surf.misfit[k_min],
    });
    let best_run = outcomes
        .iter()
        .find(|o| o.proposal.index == best.index)
        .expect("the best run is a run");
    let mut pictures = Vec::<PathBuf>::new();
    let map_png = out.join("calibration_map.png");
    super::plots::misfit_map(cal, &surf, &region, outcomes, best.index, &map_png)?;
    pictures.push(map_png);
    let conv_png = out.join("calibration_convergence.png");
    super::plots::convergence(outcomes, cal.target.threshold, &conv_png)?;
    pictures.push(conv_png);
    let mut notes = Vec::new();
    match overlay(cal, out, best_run) {
        Ok(p) => pictures.push(p),
        Err(e) => notes.push(format!("no photo-vs-best overlay: {e:#}")),
    }
    let j = serde_json::json!({
        "photos": cal.sweep.reference.as_ref().map(|r| r.dir.clone()),
        "config": cal.sweep.config,
        "engine": cal.sweep.engine.engine,
        "parameters": cal.params,
        "seed": cal.seed,
        "target": cal.target,
        "runs": runs,
        "best": best,
        "predicted_best": predicted_best,
        "gp": gp.hyper,
        "consistent": region,
        "pictures": pictures,
        "notes": notes,
    });
    crate::run_dir::write_atomic(
        &out.join("calibration.json"),
        serde_json::to_string_pretty(&j)?.as_bytes(),
    )?;
    if json {
        crate::stdout::line(serde_json::to_string_pretty(&j)?)?;
    } else {
        crate::stdout::print(&summary(cal, &cal.target, &runs, best, &region, &pictures))?;
    }
    for n in &notes {
        eprintln!("note: {n}");
    }
    let failed = runs.iter().filter(|r| r.error.is_some()).count();
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn labelled(cal: &Cal, v: &[f64]) -> BTreeMap<String, f64> {
    cal.params
        .iter()
        .zip(v)
        .map(|(p, x)| (p.label(), *x))
        .collect()
}

/// The photos' mean map against the best run's, side by side with their difference.
fn overlay(cal: &Cal, out: &Path, best: &Outcome) -> Result<PathBuf> {
    let r = cal.sweep.reference.as_ref().context("no photos")?;
    let dir = cal.sweep.point_dir(&cal.point(&best.proposal));
    let map = r.map_of(&dir)?;
    let cmp = repose_vision::silhouette_map::compare_maps(&r.map, &map)?;
    let img =
        repose_vision::silhouette_map::comparison_image(&r.map, &map, "photos", "best run", &cmp);
    let path = out.join("calibration_best_overlay.png");
    let tmp = out.join(".calibration_best_overlay.png.partial");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

fn summary(
    cal: &Cal,
    t: &Target,
    runs: &[RunOut],
    best: &RunOut,
    region: &Consistent,
    pictures: &[PathBuf],
) -> String {
    let vals = |v: &BTreeMap<String, f64>| {
        cal.params
            .iter()
            .map(|p| format!("{} {}", p.label(), v[&p.label()]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let join = |v: Vec<String>, sep: &str| v.join(sep);
    let mut s = format!(
        "photos: {} over {} views (σ {}; map σ {:.3})\n",
        join(
            t.angles
                .iter()
                .map(|(m, a)| format!("{m} {:.2} ± {:.2}°", a.mean, a.sd))
                .collect(),
            ", "
        ),
        t.views,
        join(
            t.angles
                .iter()
                .map(|(_, a)| format!("{:.2}°", a.sigma))
                .collect(),
            ", "
        ),
        t.map_sigma
    );
    s += &format!(
        "best of {} runs: {} (run {}): {}, RMSE {}, misfit {:.2}\n",
        runs.len(),
        vals(&best.values),
        best.index,
        join(
            best.angles
                .iter()
                .map(|(m, a)| format!("{m} {:.2}°", a.unwrap_or(f64::NAN)))
                .collect(),
            ", "
        ),
        best.silhouette_rmse
            .map_or("—".into(), |r| format!("{r:.3}")),
        best.misfit.unwrap_or(f64::NAN)
    );
    s += &format!(
        "consistent with the photos (predicted misfit ≤ {:.2}): {:.0} % of the box, {} of the runs",
        region.threshold,
        100.0 * region.fraction,
        region.runs.len()
    );
    for (p, r) in cal.params.iter().zip(&region.ranges) {
        if let Some((lo, hi)) = r {
            s += &format!("; {} {lo}…{hi}", p.label());
        }
    }
    s += "\n";
    for p in pictures {
        s += &format!("{}\n", p.display());
    }
    s
}
