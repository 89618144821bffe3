//! JSON Schemas of repose's outputs, derived from the Rust types that write them (schemars):
//! `repose schema --out schemas/` writes them; the files committed under `schemas/` are checked
//! against these types by a test, so they cannot drift.
//!
//! CSV tables are described row by row: a row is the object of its header names and values
//! (numbers as numbers, an empty cell as null).
use anyhow::{Context, Result};
use schemars::JsonSchema;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `repose schema`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder to write the schema files into (created if needed)
    #[arg(long, value_name = "DIR", default_value = "schemas")]
    pub out: PathBuf,
}

/// One row of `sweep.csv` (`repose sweep`): the grid point's index, one column per grid axis
/// (named by the axis label, e.g. `mu_s`), both angles with their standard deviation over the
/// views, the heap, and, with `--reference`, the silhouette comparison with the reference photos.
#[derive(Serialize, JsonSchema)]
pub struct SweepRecord {
    /// Position of the point in the full grid (last axis fastest).
    pub index: u64,
    /// The axis values, by axis label.
    #[serde(flatten)]
    pub axes: BTreeMap<String, f64>,
    /// Regression angle, mean over the views, °.
    pub regression_deg: f64,
    /// Its sample standard deviation over the views, °.
    pub regression_std_deg: f64,
    /// Triangle angle, mean over the views, °.
    pub triangle_deg: f64,
    /// Its sample standard deviation over the views, °.
    pub triangle_std_deg: f64,
    /// Heap height, mean over the views, mm.
    pub height_mm: f64,
    /// Grains on the plate.
    pub particles_on_plate: u64,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Pixel RMSE of the mean silhouette map against the reference photos' (0…1); only with
    /// `--reference`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silhouette_rmse: Option<f64>,
    /// Intersection over union of the two maps at 0.5; only with `--reference`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silhouette_iou: Option<f64>,
}

/// The schema files: (file name, schema as JSON).
pub fn all() -> Vec<(&'static str, serde_json::Value)> {
    fn of<T: JsonSchema>() -> serde_json::Value {
        serde_json::to_value(schemars::schema_for!(T)).expect("a schema is JSON")
    }
    vec![
        (
            "measurement.schema.json",
            of::<repose_vision::result::HeapMeasurement>(),
        ),
        ("run.schema.json", of::<crate::run_summary::RunSummary>()),
        (
            "compare.schema.json",
            of::<repose_vision::compare::HeapComparison>(),
        ),
        ("sweep-row.schema.json", of::<SweepRecord>()),
        ("heaps-row.schema.json", of::<crate::batch::HeapRow>()),
        ("views-row.schema.json", of::<crate::batch::ViewRow>()),
    ]
}

/// The text of a schema file (pretty JSON and a final newline).
pub fn text(schema: &serde_json::Value) -> String {
    format!(
        "{}\n",
        serde_json::to_string_pretty(schema).expect("a schema is JSON")
    )
}

/// Writes every schema into `dir`; returns the paths.
pub fn write_all(dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    all()
        .into_iter()
        .map(|(name, schema)| {
            let path = dir.join(name);
            std::fs::write(&path, text(&schema))
                .with_context(|| format!("{}: cannot write", path.display()))?;
            Ok(path)
        })
        .collect()
}

/// Runs `repose schema`.
pub fn run(args: Args) -> Result<ExitCode> {
    for p in write_all(&args.out)? {
        println!("{}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_schemas_are_the_ones_the_types_give() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas");
        for (name, schema) in all() {
            let path = dir.join(name);
            let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
                panic!(
                    "{}: {e}; write it with `cargo run -- schema --out schemas`",
                    path.display()
                )
            });
            assert!(
                committed == text(&schema),
                "{} differs from the types: regenerate with `cargo run -- schema --out schemas`",
                path.display()
            );
        }
        let listed: Vec<&str> = all().iter().map(|(n, _)| *n).collect();
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(listed.contains(&name.as_str()), "stray schema {name}");
        }
    }
}
