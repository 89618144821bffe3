//! What the report shows, section by section, for each kind of folder.
use super::html::{figure_of_file, Block, Figure, Row, Section};
use crate::batch::HeapResult;
use crate::measure::{overlay_names, SUMMARY_NAME};
use crate::run_summary::RunSummary;
use anyhow::{Context, Result};
use repose_vision::compare::HeapComparison;
use repose_vision::result::HeapMeasurement;
use repose_vision::stats::{student_t_quantile, Sample};
use repose_vision::Method;
use std::path::Path;

fn section(heading: impl Into<String>, blocks: Vec<Block>) -> Section {
    Section {
        heading: heading.into(),
        blocks,
    }
}

fn deg(v: f64) -> String {
    format!("{v:.2}°")
}

/// The file name of a view (views are named by their path).
fn short(name: &str) -> String {
    Path::new(name)
        .file_name()
        .map_or(name.to_string(), |s| s.to_string_lossy().into_owned())
}

/// "lo – hi" of the 95 % interval of the mean: `given` (the measurement's own) or the Student t
/// interval over the views.
fn mean_ci(s: &Sample, unit: &str, given: Option<[f64; 2]>) -> String {
    if let Some([lo, hi]) = given {
        return format!("{lo:.2}{unit} – {hi:.2}{unit}");
    }
    if s.n < 2 {
        return "one view: no interval".into();
    }
    let half = student_t_quantile(0.975, (s.n - 1) as f64) * s.std / (s.n as f64).sqrt();
    format!("{:.2}{unit} – {:.2}{unit}", s.mean - half, s.mean + half)
}

/// A row of the summary table: what, its sample over the views, unit, the given interval.
type SummaryRow<'a> = (String, Option<Sample>, &'a str, Option<[f64; 2]>);

/// The summary table of one heap: each method's mean, std, n and 95 % interval of the mean.
fn summary_table(m: &HeapMeasurement) -> Block {
    let iv = m.summary.as_ref().and_then(|s| s.intervals.as_ref());
    let mut rows: Vec<SummaryRow> = Method::ALL
        .map(|k| {
            (
                format!("{k} angle"),
                Sample::of(&m.per_view(k)),
                "°",
                iv.and_then(|i| k.ci95(i)),
            )
        })
        .into();
    let heights: Vec<f64> = m.views.iter().map(|v| v.height_mm).collect();
    rows.push(("heap height".into(), Sample::of(&heights), " mm", None));
    let rows = rows
        .into_iter()
        .filter_map(|(what, s, unit, given)| {
            let s = s?;
            Some(Row {
                cells: vec![
                    what,
                    format!("{:.2}{unit}", s.mean),
                    format!("{:.2}{unit}", s.std),
                    s.n.to_string(),
                    mean_ci(&s, unit, given),
                ],
                warn: false,
            })
        })
        .collect();
    Block::Table {
        head: [
            "quantity",
            "mean over the views",
            "sample std",
            "n views",
            "95 % interval of the mean (Student t)",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

/// A view's 95 % interval of the regression angle, with the flanks' R².
fn view_interval(v: &repose_vision::result::ViewMeasurement) -> String {
    match &v.uncertainty {
        Some(u) => match u.regression_ci95_deg {
            Some([lo, hi]) => format!(
                "{lo:.2}° – {hi:.2}° (R² {:.3}, {:.3})",
                u.left.r_squared, u.right.r_squared
            ),
            None => "too few independent boundary points".into(),
        },
        None => "–".into(),
    }
}

/// The per-view table: every view in order, measured or not, with its warnings.
fn views_table(m: &HeapMeasurement, names: &[String]) -> Block {
    let mut head: Vec<String> = ["view", "image", "azimuth", "left flank", "right flank"]
        .map(String::from)
        .to_vec();
    for method in Method::ALL {
        head.push(method.name().into());
        if method == Method::Regression {
            head.push("95 % interval (flank fits)".into());
        }
    }
    head.extend(["height mm", "warnings"].map(String::from));
    let mut rows = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if let Some(v) = m.views.iter().find(|v| &v.image == name) {
            let mut cells = vec![
                (k + 1).to_string(),
                short(name),
                format!("{:.1}°", v.azimuth_deg),
                deg(v.regression_deg.left),
                deg(v.regression_deg.right),
            ];
            for method in Method::ALL {
                cells.push(deg(method.of_view(v)));
                if method == Method::Regression {
                    cells.push(view_interval(v));
                }
            }
            cells.extend([format!("{:.2}", v.height_mm), v.warnings.join("; ")]);
            rows.push(Row {
                cells,
                warn: !v.warnings.is_empty(),
            });
        } else {
            let why = m
                .failures
                .iter()
                .find(|f| &f.image == name)
                .map_or("not measured".to_string(), |f| {
                    format!("not measured: {}", f.error)
                });
            let mut cells = vec![(k + 1).to_string(), short(name)];
            cells.extend(std::iter::repeat_n("–".to_string(), head.len() - 3));
            cells.push(why);
            rows.push(Row { cells, warn: true });
        }
    }
    Block::Table { head, rows }
}

/// The overlays of the measured views (click to enlarge) and the summary plot, from `dir`.
fn overlay_blocks(m: &HeapMeasurement, names: &[String], dir: &Path) -> Result<Vec<Block>> {
    let files = overlay_names(names);
    let mut gallery: Vec<Figure> = Vec::new();
    for (k, (name, file)) in names.iter().zip(&files).enumerate() {
        let Some(v) = m.views.iter().find(|v| &v.image == name) else {
            continue;
        };
        let path = dir.join(file);
        if path.is_file() {
            gallery.push(figure_of_file(
                &format!(
                    "view {}: {} — {}",
                    k + 1,
                    short(name),
                    Method::ALL
                        .map(|m| format!("{m} {}", deg(m.of_view(v))))
                        .join(", ")
                ),
                &path,
            )?);
        }
    }
    let mut blocks = Vec::new();
    if gallery.is_empty() {
        blocks.push(Block::Note(format!(
            "no overlays found in {}",
            dir.display()
        )));
    } else {
        blocks.push(Block::Text(
            "Boundary points (yellow), base line and plate edges (blue), height band (grey), flank fits (red, pink), equal-area triangle (green). Click a picture to enlarge it.".into(),
        ));
        blocks.push(Block::Gallery(gallery));
    }
    let summary = dir.join(SUMMARY_NAME);
    if summary.is_file() {
        blocks.push(Block::Figure(figure_of_file(
            "both angles per view, with their means and ±1 std bands",
            &summary,
        )?));
    }
    Ok(blocks)
}

/// The sections of one heap: summary numbers, the views table, the overlays.
pub fn heap(
    heading: &str,
    m: &HeapMeasurement,
    names: &[String],
    overlays: Option<&Path>,
) -> Result<Vec<Section>> {
    let mut first = vec![summary_table(m)];
    if m.views.is_empty() {
        first.push(Block::Note("no view could be measured".into()));
    } else if !m.failures.is_empty() {
        first.push(Block::Note(format!(
            "{} of {} views could not be measured; the numbers are over the {} that were",
            m.failures.len(),
            names.len(),
            m.views.len()
        )));
    }
    let mut out = vec![
        section(heading, first),
        section(format!("{heading}: views"), vec![views_table(m, names)]),
    ];
    if let Some(dir) = overlays {
        out.push(section(
            format!("{heading}: overlays"),
            overlay_blocks(m, names, dir)?,
        ));
    }
    Ok(out)
}

/// Every view's name in a stored measurement (measured ones, then the failed ones).
fn stored_names(m: &HeapMeasurement) -> Vec<String> {
    let mut names: Vec<String> = m.views.iter().map(|v| v.image.clone()).collect();
    names.extend(m.failures.iter().map(|f| f.image.clone()));
    names
}

fn read_measurement(path: &Path) -> Result<HeapMeasurement> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a measurement", path.display()))
}

/// The sections of a run folder.
pub fn run(dir: &Path) -> Result<Vec<Section>> {
    let r = RunSummary::read(dir)?;
    let opt = |v: Option<f64>, unit: &str| v.map_or("–".into(), |v| format!("{v:.0}{unit}"));
    let mut facts = vec![
        ("case".to_string(), format!("{} (seed {})", r.case, r.seed)),
        (
            "grains".into(),
            format!(
                "{} filled; {} on the plate, {} fell off, {} removed below the plate",
                r.particles_initial, r.particles_on_plate, r.fell_off, r.removed_below_plate
            ),
        ),
        (
            "heap height (top grain)".into(),
            format!("{:.1} mm", r.heap_height_mm),
        ),
        (
            "settled fill".into(),
            format!(
                "{:.1} mm high (top grain {:.1} mm)",
                r.settled_fill_height_mm, r.settled_fill_top_mm
            ),
        ),
        (
            "time".into(),
            format!(
                "{:.3} s simulated in {} steps of {:.3e} s ({:.2} T_R)",
                r.simulated_s,
                r.steps,
                r.dt_s,
                r.dt_s / r.rayleigh_time_s
            ),
        ),
        (
            "run to rest ended by".into(),
            format!("{} (stop_on {:?})", r.stopped_by, r.stop_on).to_lowercase(),
        ),
        (
            "wall time".into(),
            format!(
                "{:.1} s on {} thread(s), {:.2e} particle-steps/s, peak memory {}",
                r.wall_s,
                r.threads,
                r.particle_steps_per_s,
                opt(r.peak_rss_mb, " MB")
            ),
        ),
    ];
    let angles: Option<Vec<String>> = Method::ALL
        .iter()
        .filter(|m| m.stored().is_some())
        .map(|&m| {
            r.angle(m)
                .map(|a| format!("{m} {:.2}° ± {:.2}°", a.mean, a.std))
        })
        .collect();
    if let Some(angles) = angles {
        facts.push((
            "angles".into(),
            format!("{} over {} views", angles.join(", "), r.views_measured),
        ));
    }
    let mut blocks = vec![Block::Facts(facts)];
    if let Some(w) = &r.fill_warning {
        blocks.push(Block::Note(w.clone()));
    }
    blocks.push(Block::Table {
        head: [
            "phase",
            "start s",
            "end s",
            "steps",
            "wall s",
            "reached rest",
        ]
        .map(String::from)
        .to_vec(),
        rows: r
            .phases
            .iter()
            .map(|p| Row {
                cells: vec![
                    p.phase.clone(),
                    format!("{:.3}", p.start_s),
                    format!("{:.3}", p.end_s),
                    p.steps.to_string(),
                    format!("{:.1}", p.wall_s),
                    if p.reached_rest { "yes" } else { "no" }.into(),
                ],
                warn: false,
            })
            .collect(),
    });
    let mut out = vec![section("Run", blocks)];
    let m_path = dir.join(crate::sim_measure::MEASUREMENT_JSON);
    if m_path.is_file() {
        let m = read_measurement(&m_path)?;
        let overlays = dir.join(crate::sim_measure::OVERLAYS_DIR);
        out.extend(heap("Final heap", &m, &stored_names(&m), Some(&overlays))?);
    }
    out.push(section("Angle history", history_blocks(dir, &r)?));
    if let Ok(case) = std::fs::read_to_string(dir.join("case.toml")) {
        out.push(section("Case (fully resolved)", vec![Block::Code(case)]));
    }
    Ok(out)
}

/// The angle-versus-time picture and table of a run.
fn history_blocks(dir: &Path, r: &RunSummary) -> Result<Vec<Block>> {
    let mut blocks = Vec::new();
    let png = dir.join(crate::simulate::ANGLE_HISTORY_PNG);
    if png.is_file() {
        blocks.push(Block::Figure(figure_of_file(
            "both angles during the run to rest",
            &png,
        )?));
    }
    if r.angle_history.is_empty() {
        blocks.push(Block::Note(
            "the heap was not measured during the run (measure.interval_s = 0)".into(),
        ));
        return Ok(blocks);
    }
    let f = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
    // At most 40 rows, evenly spread, always with the last.
    let n = r.angle_history.len();
    let step = n.div_ceil(40);
    let rows = r
        .angle_history
        .iter()
        .enumerate()
        .filter(|(k, _)| k % step == 0 || *k == n - 1)
        .map(|(_, e)| {
            let mut cells = vec![format!("{:.3}", e.t_after_lift_s)];
            cells.extend(Method::ALL.map(|m| f(e.angle(m).0)));
            cells.extend([
                f(e.height_mm),
                e.particles_on_plate.to_string(),
                format!("{}/{}", e.views_measured, e.views_total),
            ]);
            Row {
                cells,
                warn: e.error.is_some(),
            }
        })
        .collect();
    let mut head = vec!["s after the lift".to_string()];
    head.extend(Method::ALL.map(|m| format!("{m} °")));
    head.extend(["height mm", "grains on plate", "views"].map(String::from));
    blocks.push(Block::Table { head, rows });
    Ok(blocks)
}

/// The sections of a comparison folder (`repose compare --out`).
pub fn comparison(dir: &Path) -> Result<Vec<Section>> {
    let path = dir.join("compare.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let c: HeapComparison = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a repose comparison", path.display()))?;
    let sample = |s: &Option<Sample>| {
        s.map_or("no views".into(), |s| {
            format!("{:.2} ± {:.2} (n {})", s.mean, s.std, s.n)
        })
    };
    let rows = c
        .methods
        .iter()
        .map(|m| {
            let (diff, ci, agree) = match &m.test {
                Some(t) => (
                    format!("{:+.2}", t.difference),
                    t.ci.map_or("cannot test".into(), |[l, h]| format!("{l:+.2} – {h:+.2}")),
                    match t.agree {
                        Some(true) => "yes",
                        Some(false) => "NO",
                        None => "–",
                    }
                    .to_string(),
                ),
                None => ("–".into(), "–".into(), "–".into()),
            };
            Row {
                warn: agree == "NO",
                cells: vec![
                    m.method.clone(),
                    sample(&m.a),
                    sample(&m.b),
                    diff,
                    ci,
                    agree,
                ],
            }
        })
        .collect();
    let mut blocks = vec![
        Block::Facts(vec![("A".into(), c.a.clone()), ("B".into(), c.b.clone())]),
        Block::Table {
            head: [
                "quantity",
                "A mean ± std (n)",
                "B mean ± std (n)",
                "B − A",
                "95 % interval (Welch)",
                "agree",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        },
    ];
    for n in &c.notes {
        blocks.push(Block::Note(n.clone()));
    }
    let mut out = vec![section("Comparison", blocks)];
    let mut maps = Vec::new();
    match &c.map {
        Some(m) => maps.push(Block::Facts(vec![
            ("pixel RMSE".into(), format!("{:.4}", m.rmse)),
            ("IoU at 0.5".into(), format!("{:.4}", m.iou)),
            (
                "grid".into(),
                format!(
                    "{} × {} cells of {} mm (plate width; heights from the plate top)",
                    m.cols, m.rows, m.cell_mm
                ),
            ),
        ])),
        None => maps.push(Block::Note(
            "silhouette maps not compared (a side has no images)".into(),
        )),
    }
    let pic = dir.join("compare_map.png");
    if pic.is_file() {
        maps.push(Block::Figure(figure_of_file(
            "mean binary maps of A and B, and B − A (red: only in B, blue: only in A)",
            &pic,
        )?));
    }
    out.push(section("Silhouette maps", maps));
    for (side, label) in [("a", &c.a), ("b", &c.b)] {
        let m_path = dir.join(format!("measurement_{side}.json"));
        if m_path.is_file() {
            let m = read_measurement(&m_path)?;
            let overlays = dir.join(format!("overlays_{side}"));
            let heading = format!("{}: {}", side.to_uppercase(), short(label));
            out.extend(heap(
                &heading,
                &m,
                &stored_names(&m),
                overlays.is_dir().then_some(overlays.as_path()),
            )?);
        }
    }
    Ok(out)
}

/// The pictures in `dir` whose names start with one of `prefixes`, in name order.
fn pictures(dir: &Path, prefixes: &[&str]) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|it| {
            it.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    let n = p
                        .file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().into());
                    n.ends_with(".png") && prefixes.iter().any(|pre| n.starts_with(pre))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The sections of a sweep folder.
pub fn sweep(dir: &Path) -> Result<Vec<Section>> {
    let csv_path = dir.join("sweep.csv");
    let mut blocks = Vec::new();
    if csv_path.is_file() {
        let mut r = csv::Reader::from_path(&csv_path)
            .with_context(|| format!("{}: cannot read", csv_path.display()))?;
        let head: Vec<String> = r
            .headers()
            .with_context(|| format!("{}: no header", csv_path.display()))?
            .iter()
            .map(String::from)
            .collect();
        let mut rows = Vec::new();
        for rec in r.records() {
            let rec = rec.with_context(|| format!("{}: garbled", csv_path.display()))?;
            rows.push(Row {
                cells: rec.iter().map(String::from).collect(),
                warn: false,
            });
        }
        blocks.push(Block::Text(format!(
            "{} finished grid points (sweep.csv); angles are means over the views with their sample std.",
            rows.len()
        )));
        blocks.push(Block::Table { head, rows });
    } else {
        blocks.push(Block::Note(
            "no sweep.csv yet: no point has finished".into(),
        ));
    }
    let mut out = vec![section("Sweep", blocks)];
    let maps: Vec<Block> = pictures(dir, &["heatmap_", "sweep"])
        .iter()
        .map(|p| {
            let name = p.file_name().unwrap_or_default().to_string_lossy();
            figure_of_file(&name, p).map(Block::Figure)
        })
        .collect::<Result<_>>()?;
    if !maps.is_empty() {
        out.push(section("Heat maps", maps));
    }
    let mut calib: Vec<Block> = Vec::new();
    let json = dir.join("calibration.json");
    if json.is_file() {
        let text = std::fs::read_to_string(&json)
            .with_context(|| format!("{}: cannot read", json.display()))?;
        let j: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", json.display()))?;
        calib.extend(calibration_blocks(&j));
    }
    for p in pictures(dir, &["calibration_"]) {
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        calib.push(Block::Figure(figure_of_file(&name, &p)?));
    }
    if !calib.is_empty() {
        out.push(section("Calibration", calib));
    }
    let toml = dir.join("sweep.toml");
    if let Ok(text) = std::fs::read_to_string(&toml) {
        out.push(section(
            "Sweep definition (sweep.toml)",
            vec![Block::Code(text)],
        ));
    }
    Ok(out)
}

/// The table of a batch: one row per heap.
pub fn batch_table(heaps: &[HeapResult]) -> Section {
    let rows = heaps
        .iter()
        .map(|h| match &h.report {
            Ok(r) => {
                let s = r.heap.summary.as_ref();
                let ms = |v: Option<(f64, f64)>| {
                    v.map_or("–".into(), |(m, d)| format!("{m:.2} ± {d:.2}"))
                };
                let mut cells = vec![
                    h.name.clone(),
                    format!("{}/{}", r.heap.views.len(), r.total),
                ];
                cells.extend(
                    Method::ALL
                        .map(|m| ms(s.and_then(|_| r.heap.stats(m)).map(|a| (a.mean, a.std)))),
                );
                cells.extend([
                    ms(s.map(|s| (s.height_mm.mean, s.height_mm.std))),
                    String::new(),
                ]);
                Row {
                    warn: r.heap.views.len() < r.total,
                    cells,
                }
            }
            Err(e) => {
                let mut cells = vec![h.name.clone(), "0".into()];
                cells.extend(std::iter::repeat_n("–".to_string(), Method::COUNT + 1));
                cells.push(e.clone());
                Row { warn: true, cells }
            }
        })
        .collect();
    let mut head = vec!["heap".to_string(), "views measured".to_string()];
    head.extend(Method::ALL.map(|m| format!("{m} ° (mean ± std)")));
    head.extend(["height mm", "error"].map(String::from));
    section("Heaps", vec![Block::Table { head, rows }])
}

/// The calibration.json of `repose calibrate`: per method, the target, the response surface's
/// coefficients and its iso-line with the 95 % band.
fn calibration_blocks(j: &serde_json::Value) -> Vec<Block> {
    let num = |v: &serde_json::Value| v.as_f64().map_or("–".into(), |x| format!("{x:.4}"));
    let list = |v: &serde_json::Value| {
        let items: Vec<String> = v.as_array().into_iter().flatten().map(num).collect();
        if items.is_empty() {
            "–".into()
        } else {
            items.join(", ")
        }
    };
    let intervals = |v: &serde_json::Value| {
        let items: Vec<String> = v
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| format!("{} – {}", num(&p[0]), num(&p[1])))
            .collect();
        if items.is_empty() {
            "–".into()
        } else {
            items.join(", ")
        }
    };
    let axes: Vec<String> = j["axes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|a| a.as_str().map(String::from))
        .collect();
    let mut out = vec![Block::Text(format!(
        "target {}° ± {}° over {} points",
        num(&j["target_deg"]),
        num(&j["sd_deg"]),
        j["points"]
    ))];
    for m in j["methods"].as_array().into_iter().flatten() {
        let name = m["method"].as_str().unwrap_or("?");
        let sf = &m["surface"];
        if sf.is_null() {
            out.push(Block::Note(format!(
                "{name}: response surface not fitted: {}",
                m["surface_note"].as_str().unwrap_or("")
            )));
            continue;
        }
        out.push(Block::Facts(vec![
            ("method".into(), name.into()),
            ("R²".into(), num(&sf["r_squared"])),
            (
                "residual sd".into(),
                format!("{}°", num(&sf["residual_sd_deg"])),
            ),
            ("degrees of freedom".into(), sf["dof"].to_string()),
        ]));
        let rows = sf["terms"]
            .as_array()
            .into_iter()
            .flatten()
            .zip(sf["coefficients"].as_array().into_iter().flatten())
            .zip(sf["std_errors"].as_array().into_iter().flatten())
            .map(|((t, c), e)| Row {
                cells: vec![t.as_str().unwrap_or("").into(), num(c), num(e)],
                warn: false,
            })
            .collect();
        out.push(Block::Table {
            head: ["term", "coefficient", "standard error"]
                .map(String::from)
                .to_vec(),
            rows,
        });
        let second = axes.last().cloned().unwrap_or_default();
        let rows = sf["iso_line"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| Row {
                cells: vec![num(&p["x"]), list(&p["hits"]), intervals(&p["band"])],
                warn: p["hits"].as_array().is_none_or(|h| h.is_empty()),
            })
            .collect();
        out.push(Block::Table {
            head: vec![
                axes.first().cloned().unwrap_or_default(),
                format!("{second} at the target (surface)"),
                format!("{second} in the 95 % band"),
            ],
            rows,
        });
    }
    out
}
