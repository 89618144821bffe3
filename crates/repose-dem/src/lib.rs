//! repose-dem: discrete element simulation of the cylinder-lift heap test (SPEC.md §1–4).

pub mod contact;
pub mod error;
pub mod integrator;
pub mod material;
pub mod neighbor;
pub mod particles;
pub mod rolling;
pub mod sim;
pub mod timestep;
pub mod wall;
pub mod case;
pub mod psd;
pub mod fill;
pub mod vtk;
pub mod checkpoint;
pub mod scenario;
pub mod dump;
pub mod liggghts;
pub mod sweep;
pub mod calibrate;
