//! repose's library half: what the command-line tool (`src/main.rs` and its subcommand
//! modules) shares with its tests and knows nothing of DEM or images.
//!
//! - [`grid`]: parameter sweeps — grid axes from `--grid` arguments, the grid points in a fixed
//!   order, shards for job arrays, the `sweep.csv` table;
//! - [`grid::calibrate`]: the parameter values of a sweep whose interpolated angle matches a
//!   target angle.

pub mod grid;
