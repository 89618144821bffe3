//! Loading images (PNG, JPEG, TIFF, BMP; 8/16-bit; grey or colour) and the 8-bit luma view
//! the pipeline works on.
use crate::error::MeasureError;
use image::{DynamicImage, GrayImage, ImageFormat};
use std::borrow::Cow;
use std::path::Path;

/// Load an image file; damaged or truncated files give `MeasureError::Decode`.
pub fn load_image(path: &Path) -> Result<DynamicImage, MeasureError> {
    let bytes = std::fs::read(path)?;
    decode_image(&bytes)
}

/// Decode image bytes (format guessed from the content).
pub fn decode_image(bytes: &[u8]) -> Result<DynamicImage, MeasureError> {
    if bytes.is_empty() {
        return Err(MeasureError::Decode("the file is empty".into()));
    }
    let format = image::guess_format(bytes)
        .map_err(|_| MeasureError::Decode("not a PNG, JPEG, TIFF or BMP image".into()))?;
    if format == ImageFormat::Jpeg && !jpeg_has_end_marker(bytes) {
        return Err(MeasureError::Decode(
            "the JPEG data are truncated (no end-of-image marker)".into(),
        ));
    }
    image::load_from_memory_with_format(bytes, format)
        .map_err(|e| MeasureError::Decode(e.to_string()))
}

/// JPEG decoders fill missing data silently; a complete file ends with FF D9
/// (possibly followed by a little padding).
fn jpeg_has_end_marker(bytes: &[u8]) -> bool {
    let tail = &bytes[bytes.len().saturating_sub(64)..];
    tail.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// A borrowed 8-bit grey image, row-major, y down.
#[derive(Clone, Copy, Debug)]
pub struct Luma<'a> {
    pub width: usize,
    pub height: usize,
    pub data: &'a [u8],
}

impl<'a> Luma<'a> {
    /// Wrap a grey image.
    pub fn new(img: &'a GrayImage) -> Self {
        Luma {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.as_raw(),
        }
    }
    /// Grey level at column x, row y (no bounds check beyond the slice's).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
    /// One image row.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }
}

/// The 8-bit luma of any image, borrowed when it already is 8-bit grey.
pub fn to_luma8(img: &DynamicImage) -> Cow<'_, GrayImage> {
    match img {
        DynamicImage::ImageLuma8(g) => Cow::Borrowed(g),
        other => Cow::Owned(other.to_luma8()),
    }
}
