//! Errors of the DEM engine.

/// Everything that can go wrong when building or stepping a [`crate::sim::Sim`].
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum SimError {
    /// A particle's state became non-finite or faster than `SimParams::max_speed`.
    #[error("simulation blew up at step {step}: particle {id} {what}")]
    BlewUp {
        /// Step counter at which the problem was detected.
        step: u64,
        /// Id (not index) of the offending particle.
        id: u64,
        /// What was wrong, e.g. "has speed 123 m/s above the bound 50 m/s".
        what: String,
    },
    /// The particles, walls, materials or parameters given to `Sim::new` are not usable.
    #[error("invalid simulation input: {0}")]
    InvalidInput(String),
}
