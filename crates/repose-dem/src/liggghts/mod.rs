//! Export a repose [`Case`](crate::case::Case) as a LIGGGHTS 3.8 input deck, and read what LIGGGHTS leaves behind.
//!
//! [`export_deck`] turns a resolved case into the files of a deck folder: `in.heap` (fill, settle,
//! cylinder removal or lift, run to rest, final `dump custom` of the grains on the plate to
//! `heap.dump`), `plate.stl` (the disc plate, top face at z = 0), `cylinder.stl` (only for a lift at
//! speed: the cylinder as a moving mesh) and, when the run starts from a given packing, `packing.data`
//! (a LIGGGHTS `read_data` file, atom_style granular). Run it with
//! `cd DIR && mpirun -np N liggghts -in in.heap`.
//!
//! Every setting of the case is mapped; settings LIGGGHTS cannot express are refused with an error
//! naming the setting ([`ExportError::Unsupported`]), never silently changed:
//! - materials: one grain material (atom type 1), the walls (plate, cylinder) as atom type 2 with the
//!   same bulk properties and the `[walls]` pair values — `youngsModulus`, `poissonsRatio`,
//!   `coefficientRestitution`, `coefficientFriction`, `coefficientRollingFriction`,
//!   `coefficientRollingViscousDamping` (epsd only). A modulus below 5 MPa needs LIGGGHTS'
//!   `soft_particles yes`, which the deck then sets.
//! - contact: `pair_style gran model hertz tangential history [rolling_friction cdt|epsd]
//!   [limitForce on]`, the same model on the walls (`fix wall/gran`).
//! - sizes: LIGGGHTS 3.8 templates have a constant radius only, so a constant size maps exactly;
//!   uniform and sieve distributions (continuous within each class) are refused unless the user asks
//!   for a discretisation ([`ExportOptions::discretise`]): each class becomes K sizes of equal number
//!   fraction, each the volume-mean size of its number quantile, so mass and number are kept.
//! - rest criteria (`[settle]`, `[rest]`), the same definition as repose's: the mean translational
//!   kinetic energy per grain — of all grains while settling, of the grains on the plate in the run
//!   to rest ([`KE_ALL`], [`KE_PLATE`]) — is checked every `numerics.check_interval_s`; the phase
//!   ends once it stayed below `ke` for `hold_s` after at least `min_s`, or at `max_s`. Only
//!   `rest.stop_on = "ke"` can be exported (the deck cannot measure angles).
//! - lift `instant`: the cylinder is a primitive `zcylinder` wall that is unfixed after settling.
//!   Lift `speed`: a mesh tube as tall as the loose fill column moves up at `lift.speed` until its
//!   lower edge is `lift.clearance` above the highest grain top; then it stops there, out of reach
//!   (LIGGGHTS allows one mesh wall fix, so plate and tube share it). `[rest]` starts then.
//! - `numerics.remove_below_z` is the floor of the simulation box: grains leaving it are deleted
//!   (`thermo_modify lost ignore`). The neighbour skin is `numerics.skin` × the smallest diameter.
//!
//! The random fill of LIGGGHTS (`fix insert/pack`) cannot reproduce repose's; to collapse the same
//! initial state in both codes, start from a packing ([`ExportOptions::packing`]).
//!
//! One file per part: `deck.rs` (the `in.heap` text, section by section, and the deck folder),
//! `plan.rs` (box, fill column, grain count, packing checks), `model.rs` (contact model and
//! materials), `sizes.rs` (particle templates), `stl.rs` (wall meshes), `data_file.rs` (a packing
//! as `read_data` input), `run.rs` (running LIGGGHTS), `log.rs` (reading its log) and `import.rs`
//! (its dumps back into repose).
use crate::dump::DumpData;
use std::path::PathBuf;

mod data_file;
mod deck;
mod import;
mod log;
mod model;
mod plan;
mod run;
mod sizes;
mod stl;

pub use data_file::{data_file, SimBox};
pub use deck::{export_deck, liggghts_seed, write_deck, KE_ALL, KE_PLATE};
pub use import::{particles_from_dump, scenario_from_packing};
pub use log::{parse_log, LogSummary, Mark};
pub use model::{check_model, material_commands, model_words};
pub use plan::particle_count;
pub use run::{check_run, deck_command, liggghts_available, run_deck, SCREEN_FILE};
pub use sizes::{size_templates, SizeTemplate};
pub use stl::{plate_stl, tube_stl};

/// LIGGGHTS atom type of the grains.
pub const GRAIN_TYPE: u32 = 1;
/// LIGGGHTS atom type of the walls (plate and cylinder).
pub const WALL_TYPE: u32 = 2;
/// Smallest Young's modulus LIGGGHTS accepts in SI units without `soft_particles yes`, Pa.
pub const LIGGGHTS_MIN_MODULUS: f64 = 5.0e6;
/// Solid fraction assumed for the loose random fill column of `fix insert/pack`.
pub const FILL_SOLID_FRACTION: f64 = 0.22;

/// Options of the export beyond the case itself.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    /// Represent each size class of a uniform or sieve distribution by this many discrete sizes
    /// (`None`: refuse such distributions, since LIGGGHTS cannot express them exactly).
    pub discretise: Option<usize>,
    /// Start from this packing (e.g. repose's settled bed) instead of LIGGGHTS' own fill and settle.
    pub packing: Option<Packing>,
}

/// A packing to start from: the grains of a dump and where they came from (for error messages).
#[derive(Clone, Debug)]
pub struct Packing {
    /// The dump snapshot.
    pub dump: DumpData,
    /// The file it was read from.
    pub source: PathBuf,
}

/// One file of a deck.
#[derive(Clone, Debug, PartialEq)]
pub struct DeckFile {
    /// File name inside the deck folder.
    pub name: String,
    /// Contents.
    pub contents: String,
}

/// A complete deck: `in.heap` first, then the files it reads.
#[derive(Clone, Debug, PartialEq)]
pub struct Deck {
    /// The files, `in.heap` first.
    pub files: Vec<DeckFile>,
    /// Top of the loose column LIGGGHTS fills (or of the given packing's highest grain), m.
    pub column_top_m: f64,
}

impl Deck {
    /// The contents of the file called `name`.
    pub fn file(&self, name: &str) -> Option<&str> {
        self.files
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.contents.as_str())
    }
}

/// What can go wrong exporting a deck or running LIGGGHTS.
#[derive(thiserror::Error, Debug)]
pub enum ExportError {
    /// A case setting LIGGGHTS cannot express.
    #[error("`{setting}` cannot be exported to LIGGGHTS: {message}")]
    Unsupported {
        /// Dotted case key.
        setting: String,
        /// Why, and what to do.
        message: String,
    },
    /// The packing to start from is unusable.
    #[error("{}: {message}", file.display())]
    Packing {
        /// The packing file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// LIGGGHTS failed or is missing.
    #[error("LIGGGHTS run in {}: {message}", dir.display())]
    Run {
        /// The deck folder.
        dir: PathBuf,
        /// What happened (with the tail of its output).
        message: String,
    },
}

/// A number as LIGGGHTS reads it back exactly (shortest round-trip, exponent form).
pub(crate) fn num(x: f64) -> String {
    format!("{x:e}")
}

#[cfg(test)]
pub(crate) mod tests {
    use crate::case::Case;

    /// A case from TOML text, with the default (LIGGGHTS') cdt normalisation.
    pub fn case(extra: &str) -> Case {
        Case::from_toml_str(extra, "test", &[], false).unwrap()
    }
}
