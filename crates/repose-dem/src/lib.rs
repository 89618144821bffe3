//! repose-dem: discrete element simulation of the cylinder-lift heap test (SPEC.md §1–4).
#![warn(missing_docs)]

pub mod atomic;
pub mod case;
pub mod checkpoint;
pub mod contact;
pub mod dump;
pub mod error;
pub mod fill;
pub mod history;
pub mod integrator;
pub mod kernel;
pub mod law;
pub mod liggghts;
pub mod material;
pub mod memory;
pub mod multigrid;
pub mod neighbor;
pub mod packing;
pub mod particles;
pub mod profile;
pub mod psd;
pub mod real;
pub mod rebuild_rule;
pub mod rest;
pub mod rolling;
pub mod scenario;
pub mod sim;
mod step;
mod team;
pub mod timestep;
pub mod verify;
pub mod vtk;
pub mod wall;
pub mod wall_cand;
