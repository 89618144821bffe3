//! The page of a `repose calibrate --photos` folder: what was calibrated against what, the best
//! run and the process's predicted best, the set of parameters consistent with the photos, every
//! run in a table, and the calibration's pictures (misfit map with the region and every run,
//! convergence, photos against the best run). Everything comes from `calibration.json`,
//! `calibration.toml` and the pictures next to them.
use super::html::{figure_of_file, Block, Row, Section};
use anyhow::{Context, Result};
use repose_vision::Method;
use serde_json::Value;
use std::path::Path;

/// The file that marks a calibration folder (written before the first run).
pub(crate) use crate::calibrate_photos::CAL_TOML as MARKER;

fn num(v: &Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "–".to_string(), |x| format!("{x:.digits$}"))
}

/// "μs = 0.441, μr = 0.2405" from a `values` object.
fn values(v: &Value) -> String {
    v.as_object()
        .map(|o| {
            o.iter()
                .map(|(k, x)| format!("{k} = {}", num(x, 4)))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_else(|| "–".into())
}

/// The parameter names, in the order of the runs' `values`.
fn keys(j: &Value) -> Vec<String> {
    j["runs"][0]["values"]
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default()
}

fn target_facts(j: &Value) -> Vec<(String, String)> {
    let t = &j["target"];
    let angle = |m: &Value| {
        format!(
            "{}° ± {}° (σ {}°)",
            num(&m["mean"], 2),
            num(&m["sd"], 2),
            num(&m["sigma"], 2)
        )
    };
    let ranges: Vec<String> = j["parameters"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|p| {
            let k: Vec<&str> = p["keys"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .collect();
            format!(
                "{} in {} … {}",
                k.join(" = "),
                num(&p["lo"], 3),
                num(&p["hi"], 3)
            )
        })
        .collect();
    let mut facts = vec![
        ("photos".into(), j["photos"].as_str().unwrap_or("–").into()),
        ("case".into(), j["config"].as_str().unwrap_or("–").into()),
        ("parameters".into(), ranges.join("; ")),
        ("views of the photos".into(), t["views"].to_string()),
    ];
    facts.extend(Method::ALL.map(|m| (format!("{m} angle of the photos"), angle(&t[m.name()]))));
    facts.extend([
        (
            "silhouette map RMSE (photo vs mean map)".into(),
            format!(
                "{} (σ {})",
                num(&t["map_view_rmse"], 4),
                num(&t["map_sigma"], 4)
            ),
        ),
        (
            "misfit terms".into(),
            t["terms"].as_str().unwrap_or("–").into(),
        ),
        ("seed of the design".into(), j["seed"].to_string()),
        (
            "runs".into(),
            j["runs"].as_array().map_or(0, Vec::len).to_string(),
        ),
    ]);
    facts
}

fn result_facts(j: &Value) -> Vec<(String, String)> {
    let b = &j["best"];
    let p = &j["predicted_best"];
    let c = &j["consistent"];
    vec![
        (
            "best run".into(),
            format!(
                "#{}: {} (misfit {})",
                b["index"],
                values(&b["values"]),
                num(&b["misfit"], 3)
            ),
        ),
        (
            "its angles".into(),
            format!(
                "{}, map RMSE {}, IoU {}",
                Method::ALL
                    .map(|m| format!("{m} {}°", num(&b[m.json_key()], 2)))
                    .join(", "),
                num(&b["silhouette_rmse"], 4),
                num(&b["silhouette_iou"], 3)
            ),
        ),
        (
            "predicted best (surrogate)".into(),
            format!("{} (misfit {})", values(&p["values"]), num(&p["misfit"], 3)),
        ),
        (
            "consistent with the photos".into(),
            format!(
                "{} % of the searched box (misfit below the χ² threshold {}); runs inside: {}",
                num(&(c["fraction"].as_f64().map(|f| 100.0 * f).into()), 1),
                num(&c["threshold"], 3),
                c["runs"].as_array().map_or(0, Vec::len)
            ),
        ),
    ]
}

fn runs_table(j: &Value) -> Block {
    let keys = keys(j);
    let best = j["best"]["index"].as_u64();
    let mut head: Vec<String> = vec!["run".into(), "phase".into(), "batch".into()];
    head.extend(keys.iter().cloned());
    head.extend(Method::ALL.map(|m| format!("{m} °")));
    head.extend(["map RMSE", "misfit", "best so far", "error"].map(String::from));
    let rows = j["runs"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| {
            let mut cells = vec![
                format!(
                    "{}{}",
                    r["index"],
                    if r["index"].as_u64() == best {
                        " (best)"
                    } else {
                        ""
                    }
                ),
                r["phase"].as_str().unwrap_or("–").into(),
                r["batch"].to_string(),
            ];
            cells.extend(keys.iter().map(|k| num(&r["values"][k], 4)));
            cells.extend(Method::ALL.map(|m| num(&r[m.json_key()], 2)));
            cells.extend([
                num(&r["silhouette_rmse"], 4),
                num(&r["misfit"], 3),
                num(&r["best_so_far"], 3),
                r["error"].as_str().unwrap_or("").into(),
            ]);
            Row {
                cells,
                warn: !r["error"].is_null(),
            }
        })
        .collect();
    Block::Table { head, rows }
}

/// The sections of the page of a calibration folder.
pub fn sections(dir: &Path) -> Result<Vec<Section>> {
    let path = dir.join("calibration.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read (has the calibration finished a first pass? rerun `repose \
             calibrate --photos` with the same options to finish it)",
            path.display()
        )
    })?;
    let j: Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let mut result = vec![Block::Facts(result_facts(&j))];
    result.extend(
        j["notes"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_str)
            .map(|n| Block::Note(n.to_string())),
    );
    let mut out = vec![
        Section {
            heading: "Calibration result".into(),
            blocks: result,
        },
        Section {
            heading: "Target: the photos".into(),
            blocks: vec![Block::Facts(target_facts(&j))],
        },
    ];
    let mut pictures = Vec::new();
    for (file, caption) in [
        (
            "calibration_map.png",
            "misfit map: the region consistent with the photos and every run",
        ),
        (
            "calibration_convergence.png",
            "convergence: misfit of each run and the best so far",
        ),
        (
            "calibration_best_overlay.png",
            "the photos' mean silhouette map, the best run's, and their difference",
        ),
    ] {
        let p = dir.join(file);
        if p.is_file() {
            pictures.push(Block::Figure(figure_of_file(caption, &p)?));
        } else {
            pictures.push(Block::Note(format!("{file} is missing")));
        }
    }
    out.push(Section {
        heading: "Pictures".into(),
        blocks: pictures,
    });
    out.push(Section {
        heading: "Every run".into(),
        blocks: vec![
            Block::Text(
                "In the order they were proposed: the space-filling design first, then the \
                 surrogate's proposals. Each run's folder is under points/."
                    .into(),
            ),
            runs_table(&j),
        ],
    });
    if let Ok(toml) = std::fs::read_to_string(dir.join(MARKER)) {
        out.push(Section {
            heading: format!("Calibration definition ({MARKER})"),
            blocks: vec![Block::Code(toml)],
        });
    }
    Ok(out)
}
