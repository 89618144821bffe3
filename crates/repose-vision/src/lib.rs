//! repose-vision: the angle-of-repose measurement pipeline of SPEC.md §5.
//!
//! Plain functions over image types, one concern per module. This crate does not know
//! about DEM: simulated heaps come in as spheres (`render`) or as images.
pub mod result;
