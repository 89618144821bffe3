//! `run.json`: the summary of one `repose simulate` run, as a typed struct (written by
//! `simulate`, read back by `sweep`, `demo` and `report`; its JSON Schema is in
//! `schemas/run.schema.json`).
use crate::sim_measure::HistoryEntry;
use anyhow::{Context, Result};
use repose_dem::case::StopOn;
use repose_vision::result::MeanStd;
use repose_vision::{Method, Stored};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file name in a run folder.
pub const RUN_JSON: &str = "run.json";

/// One phase of the run (fill/settle, lift, run to rest).
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq)]
pub struct PhaseSummary {
    /// Phase name ("settle", "lift", "run_to_rest", ...).
    pub phase: String,
    /// Simulated time at its start and end, s.
    pub start_s: f64,
    pub end_s: f64,
    /// Time steps in the phase.
    pub steps: u64,
    /// Wall time of the phase, s.
    pub wall_s: f64,
    /// Whether its kinetic-energy criterion was met (rather than its time limit).
    pub reached_rest: bool,
}

/// The criterion that may end the run to rest (`rest.stop_on` of the case), for the schema.
#[derive(JsonSchema)]
#[schemars(rename_all = "lowercase")]
#[allow(dead_code)] // only describes the JSON of `StopOn`
enum StopOnSchema {
    Ke,
    Angles,
    Either,
}

/// Everything `run.json` holds.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Version of repose that ran it.
    pub repose_version: String,
    /// The engine that simulated it ("repose" or "liggghts"; "repose" in run.json files older
    /// than the option).
    #[serde(default)]
    pub engine: crate::engine::Engine,
    /// The case's name.
    pub case: String,
    /// The case's random seed.
    pub seed: u64,
    /// Grains filled in the cylinder.
    pub particles_initial: usize,
    /// Grains on the plate at the end (the heap).
    pub particles_on_plate: usize,
    /// Grains that fell off the plate and are still in the simulation.
    pub fell_off: usize,
    /// Grains removed below the plate (`numerics.remove_below_z`).
    pub removed_below_plate: u64,
    /// Time steps.
    pub steps: u64,
    /// Time step, s.
    pub dt_s: f64,
    /// Rayleigh time of the smallest grain, s.
    pub rayleigh_time_s: f64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time of the whole run (fill, phases, measurements), s.
    pub wall_s: f64,
    /// Wall time of the fill (placement and setup), s.
    pub fill_wall_s: f64,
    /// Σ particles × steps over the phases' wall time.
    pub particle_steps_per_s: f64,
    /// Height of the heap's top grain above the plate, mm.
    pub heap_height_mm: f64,
    /// Mean grain speed at the end, m/s.
    pub mean_speed_m_s: f64,
    /// Kinetic energy per grain at the end, J.
    pub ke_per_particle_j: f64,
    /// Worker threads (the result does not depend on it).
    pub threads: usize,
    /// Peak resident memory, MB (None where /proc is not available).
    pub peak_rss_mb: Option<f64>,
    /// Height of the settled fill in the cylinder, mm.
    pub settled_fill_height_mm: f64,
    /// Top of the highest settled grain, mm.
    pub settled_fill_top_mm: f64,
    /// Top of the poured column before settling, mm.
    pub poured_column_top_mm: f64,
    /// Settled grains above the cylinder's rim.
    pub grains_above_rim: usize,
    /// A problem with the fill, if any.
    pub fill_warning: Option<String>,
    /// The settled bed the run started from (`--from-packing`, no fill or settle), in its folder.
    pub from_packing: Option<String>,
    /// The settle phase reached rest (rather than `settle.max_s`).
    pub settled: bool,
    /// The run to rest reached rest (rather than its time limit).
    pub at_rest: bool,
    /// The phases in order.
    pub phases: Vec<PhaseSummary>,
    /// The case's `rest.stop_on`.
    #[schemars(with = "StopOnSchema")]
    pub stop_on: StopOn,
    /// What ended the run to rest: "angles", "ke" or "max_s".
    pub stopped_by: String,
    /// Wall time spent rendering and measuring, s.
    pub measure_wall_s: f64,
    /// Views of the final heap measured, and those that could not be.
    pub views_measured: usize,
    pub views_failed: usize,
    /// Regression angle over the views (None when no view was measured), °.
    pub regression_deg: Option<MeanStd>,
    /// Triangle angle over the views, °.
    pub triangle_deg: Option<MeanStd>,
    /// Heap height measured in the views, mm.
    pub measured_height_mm: Option<MeanStd>,
    /// The heap measured during the run to rest, in time order.
    pub angle_history: Vec<HistoryEntry>,
}

impl RunSummary {
    /// The method's angle over the views (None when no view was measured), °.
    /// None as well for a method run.json has no field for.
    pub fn angle(&self, m: Method) -> Option<&MeanStd> {
        match m.stored()? {
            Stored::Regression => self.regression_deg.as_ref(),
            Stored::Triangle => self.triangle_deg.as_ref(),
        }
    }

    /// Reads `dir/run.json`; errors name the file.
    pub fn read(dir: &Path) -> Result<RunSummary> {
        let path = dir.join(RUN_JSON);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a repose run summary", path.display()))
    }
}
