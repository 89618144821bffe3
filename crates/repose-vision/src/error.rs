//! The errors of the measurement pipeline. Messages say what is wrong with the image;
//! the caller adds the file name.
use thiserror::Error;

/// Why an image could not be loaded or measured.
#[derive(Error, Debug)]
pub enum MeasureError {
    /// The file could not be read from disk.
    #[error("cannot read the file: {0}")]
    Io(#[from] std::io::Error),
    /// The bytes are not a supported image or the image data are damaged or truncated.
    #[error("cannot decode the image: {0}")]
    Decode(String),
    /// The image is too small to hold a heap and a plate.
    #[error("image is too small ({width}×{height} px; at least {min}×{min} px needed)")]
    TooSmall {
        /// the image's width, px
        width: u32,
        /// the image's height, px
        height: u32,
        /// the smallest width and height accepted, px
        min: u32,
    },
    /// Nothing that looks like a heap was found.
    #[error("no heap found: {0}")]
    NoHeap(String),
    /// The heap (or the plate) touches or leaves the image border.
    #[error("the heap runs off the image: {0}")]
    OffImage(String),
    /// The plate top or its edges could not be found.
    #[error("no plate found: {0}")]
    NoPlate(String),
    /// Too few boundary points for a fit, or a degenerate fit.
    #[error("cannot fit the flanks: {0}")]
    Fit(String),
    /// The options are inconsistent (e.g. band outside 0..1, base row outside the image).
    #[error("invalid option: {0}")]
    BadOption(String),
}
