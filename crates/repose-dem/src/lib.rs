//! repose-dem: discrete element simulation of the cylinder-lift heap test (SPEC.md §1–4).

pub mod atomic;
pub mod calibrate;
pub mod case;
pub mod checkpoint;
pub mod contact;
pub mod dump;
pub mod error;
pub mod fill;
pub mod integrator;
pub mod kernel;
pub mod liggghts;
pub mod material;
pub mod memory;
pub mod multigrid;
pub mod neighbor;
pub mod packing;
pub mod particles;
pub mod psd;
pub mod rolling;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod timestep;
pub mod vtk;
pub mod wall;
pub mod wall_cand;
