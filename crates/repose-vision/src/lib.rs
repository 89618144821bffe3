//! repose-vision: the angle-of-repose measurement pipeline of SPEC.md §5.
//!
//! Plain functions over image types, one concern per module. This crate does not know
//! about DEM: simulated heaps come in as spheres (`render`) or as images.
#![warn(missing_docs)]

pub mod background;
pub mod binarize;
pub mod borrowed_plate;
pub mod boundary;
pub mod camera_effect;
pub mod compare;
pub mod consensus;
pub mod error;
pub mod fit;
pub mod flank_uncertainty;
pub mod image_io;
pub mod method;
pub mod overlay;
pub mod overlay_failure;
pub mod photo;
pub mod pipeline;
pub mod plate;
pub mod plot;
pub mod pov;
pub mod render;
pub mod result;
pub mod segment;
pub mod silhouette_map;
pub mod stats;
pub mod synth;
#[cfg(test)]
mod test_views;
pub mod tilt;

pub use error::MeasureError;
pub use method::{ByMethod, Method, MethodInfo, Stored};
pub use pipeline::{
    load_image, measure_view, measure_view_diagnosed, measure_views, summarize, FitMethod,
    MeasureOptions, Polarity, ViewDiagnostics,
};
