//! Loading images (PNG, JPEG, TIFF, BMP; 8/16-bit; grey or colour) and the 8-bit luma view
//! the pipeline works on.
use crate::error::MeasureError;
use image::{DynamicImage, GrayImage, ImageDecoder, ImageError, ImageFormat, ImageReader, Limits};
use std::borrow::Cow;
use std::io::Cursor;
use std::path::Path;

/// The largest decoded image read, bytes (a 16-bit RGBA photo of 60 megapixels). A heap photo
/// needs far less; a header declaring more is refused before anything is allocated.
pub const MAX_DECODED_BYTES: u64 = 1 << 30;

/// Load an image file; damaged or truncated files give `MeasureError::Decode`, folders and
/// devices (which are not image files, and `/dev/zero` would never end) are refused unread.
pub fn load_image(path: &Path) -> Result<DynamicImage, MeasureError> {
    let meta = std::fs::metadata(path)?;
    let t = meta.file_type();
    if t.is_dir() {
        return Err(MeasureError::Decode(
            "this is a folder, not an image file".into(),
        ));
    }
    if !t.is_file() && !is_fifo(&t) {
        return Err(MeasureError::Decode(
            "not an image file (a device or socket)".into(),
        ));
    }
    if meta.len() > MAX_DECODED_BYTES {
        return Err(MeasureError::Decode(format!(
            "the file is too large ({:.1} GB) to be a photo of a heap",
            meta.len() as f64 / 1e9
        )));
    }
    let bytes = std::fs::read(path)?;
    decode_image(&bytes)
}

#[cfg(unix)]
fn is_fifo(t: &std::fs::FileType) -> bool {
    std::os::unix::fs::FileTypeExt::is_fifo(t)
}

#[cfg(not(unix))]
fn is_fifo(_: &std::fs::FileType) -> bool {
    false
}

/// Decode image bytes (format guessed from the content). The size the header declares is
/// checked against [`MAX_DECODED_BYTES`] before the pixels are decoded.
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
    let mut limits = Limits::default();
    limits.max_alloc = Some(MAX_DECODED_BYTES);
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    reader.limits(limits.clone());
    let mut decoder = reader.into_decoder().map_err(decode_error)?;
    let (w, h) = decoder.dimensions();
    if decoder.total_bytes() > MAX_DECODED_BYTES {
        return Err(too_large(Some((w, h)), decoder.total_bytes()));
    }
    decoder.set_limits(limits).map_err(decode_error)?;
    DynamicImage::from_decoder(decoder).map_err(decode_error)
}

/// The message of a decoding error; a limit hit says the image is too large.
fn decode_error(e: ImageError) -> MeasureError {
    match e {
        ImageError::Limits(_) => too_large(None, 0),
        e => MeasureError::Decode(e.to_string()),
    }
}

fn too_large(size: Option<(u32, u32)>, bytes: u64) -> MeasureError {
    let declared = match size {
        Some((w, h)) => format!(
            ": its header declares {w} × {h} px ({:.1} GB decoded)",
            bytes as f64 / 1e9
        ),
        None => String::new(),
    };
    MeasureError::Decode(format!(
        "the image is too large{declared}; at most {} MB decoded is read (a damaged header, or \
         scale the photo down: a heap needs a few megapixels)",
        MAX_DECODED_BYTES >> 20
    ))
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
    /// width, px
    pub width: usize,
    /// height, px
    pub height: usize,
    /// `width × height` grey levels, row after row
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
