//! repose's library: everything the command-line tool does, one module per subcommand and one
//! per shared idea; `src/main.rs` only parses the command line and calls a subcommand's `run`.
//!
//! Subcommands (each has `Args`, its clap options, and `run(Args)`): [`measure`] (and
//! [`batch`] for `--batch`), [`simulate`], [`render`] (and [`povray`]), [`compare`], [`demo`],
//! [`export_liggghts`], [`sweep`], [`calibrate`] (and [`calibrate_photos`] for `--photos`),
//! [`report`], [`schema`].
//!
//! Shared by them:
//! - [`run_dir`]: the run folder's layout, lock and crash-safe publishing; [`run_summary`]: its
//!   typed `run.json`;
//! - [`sim_measure`]: rendering a simulated heap into views and measuring them (the one
//!   render-and-measure path of `simulate`, `sweep`, `demo` and `calibrate`);
//! - [`grid`]: parameter sweeps — grid axes from `--grid` arguments, the grid points in a fixed
//!   order, shards for job arrays, the `sweep.csv` table; [`grid::calibrate`]: the parameter
//!   values of a sweep whose interpolated angle matches a target angle;
//! - [`engine`]: repose or LIGGGHTS as the engine of a run (`--engine`);
//! - [`design`], [`gp`]: space-filling designs and the Gaussian-process surrogate of
//!   `calibrate --photos`; [`response_surface`]: the quadratic surface of a sweep;
//! - [`angle_history`], [`heatmap`], [`sweep_maps`]: pictures; [`npy`]: NumPy files;
//!   [`reference`]: reference photos of a sweep; [`children`]: child processes of a sweep;
//!   [`stdout`]: output that ends quietly when stdout is closed.

pub mod angle_history;
pub mod batch;
pub mod calibrate;
pub mod calibrate_photos;
pub mod children;
pub mod compare;
pub mod demo;
pub mod design;
pub mod engine;
pub mod export_liggghts;
pub mod gp;
pub mod grid;
pub mod heatmap;
pub mod measure;
pub mod npy;
pub mod povray;
pub mod reference;
pub mod render;
pub mod report;
pub mod response_surface;
pub mod run_dir;
pub mod run_summary;
pub mod schema;
pub mod sim_measure;
pub mod simulate;
pub mod stdout;
pub mod sweep;
pub mod sweep_maps;
