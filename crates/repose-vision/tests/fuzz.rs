//! Fuzzing the image loader with proptest: random bytes, truncated and mutated PNG, JPEG, BMP
//! and TIFF files, and headers declaring huge images. The loader returns an image or an error
//! that says what is wrong (the caller adds the file name): never a panic, an abort or an
//! allocation of what a header merely claims. `REPOSE_FUZZ_CASES=N` runs N cases per property;
//! no failure files are written (they would land in the repository).
use image::{DynamicImage, GrayImage, ImageFormat, Luma, Rgb, RgbImage};
use proptest::prelude::*;
use proptest::test_runner::Config;
use repose_vision::image_io::{load_image, MAX_DECODED_BYTES};
use std::io::Cursor;
use std::path::Path;

fn config(cases: u32) -> Config {
    Config {
        cases: repose_testkit::fuzz_cases(cases),
        failure_persistence: None,
        ..Config::default()
    }
}

const FORMATS: [ImageFormat; 4] = [
    ImageFormat::Png,
    ImageFormat::Jpeg,
    ImageFormat::Bmp,
    ImageFormat::Tiff,
];

/// A small heap-like picture in `format` (grey, or colour for every other seed).
fn encoded(format: ImageFormat, seed: u32) -> Vec<u8> {
    let (w, h) = (24 + seed % 9, 16 + seed % 7);
    let img = if seed.is_multiple_of(2) {
        DynamicImage::ImageLuma8(GrayImage::from_fn(w, h, |x, y| {
            Luma([if y * 3 > h + (x % 7) { 30 } else { 220 }])
        }))
    } else {
        DynamicImage::ImageRgb8(RgbImage::from_fn(w, h, |x, y| {
            Rgb([(x * 9) as u8, (y * 13) as u8, (seed % 251) as u8])
        }))
    };
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), format).unwrap();
    bytes
}

/// Loads `bytes` from a file: either an image or an error with a message.
fn check(bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("view.img");
    std::fs::write(&p, bytes).unwrap();
    match load_image(&p) {
        Ok(img) => {
            assert!(img.width() > 0 && img.height() > 0);
            assert!(u64::from(img.width()) * u64::from(img.height()) <= MAX_DECODED_BYTES);
        }
        Err(e) => assert!(!e.to_string().trim().is_empty()),
    }
}

/// Edits: (position as a fraction, what to do).
fn edits() -> impl Strategy<Value = Vec<(f64, u8, u8)>> {
    proptest::collection::vec((0.0..1.0f64, 0..3u8, any::<u8>()), 1..6)
}

fn mutate(mut b: Vec<u8>, edits: &[(f64, u8, u8)]) -> Vec<u8> {
    for &(f, op, v) in edits {
        let k = ((f * b.len() as f64) as usize).min(b.len().saturating_sub(1));
        match op {
            0 if !b.is_empty() => b[k] ^= v | 1,
            1 => b.truncate(k),
            _ => b.insert(k.min(b.len()), v),
        }
    }
    b
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn mutated_images_load_or_fail_cleanly(
        format in 0usize..4, seed in 0u32..50, edits in edits(),
    ) {
        check(&mutate(encoded(FORMATS[format], seed), &edits));
    }

    #[test]
    fn truncated_images_load_or_fail_cleanly(format in 0usize..4, seed in 0u32..50, keep in 0.0..1.0f64) {
        let b = encoded(FORMATS[format], seed);
        let n = (keep * b.len() as f64) as usize;
        check(&b[..n]);
    }

    #[test]
    fn random_bytes_behind_an_image_signature_fail_cleanly(
        format in 0usize..4, tail in proptest::collection::vec(any::<u8>(), 0..200),
    ) {
        let signature: &[u8] = match FORMATS[format] {
            ImageFormat::Png => b"\x89PNG\r\n\x1a\n",
            ImageFormat::Jpeg => b"\xff\xd8\xff",
            ImageFormat::Bmp => b"BM",
            _ => b"II*\x00",
        };
        let mut b = signature.to_vec();
        b.extend(tail);
        check(&b);
    }

    #[test]
    fn huge_declared_sizes_are_refused_before_decoding(w in 1u32..=u32::MAX, h in 1u32..=u32::MAX) {
        // A BMP header: width and height are plain little-endian fields.
        let mut b = encoded(ImageFormat::Bmp, 0);
        b[18..22].copy_from_slice(&w.to_le_bytes());
        b[22..26].copy_from_slice(&h.to_le_bytes());
        check(&b);
    }
}

#[test]
fn a_header_declaring_a_huge_image_says_it_is_too_large() {
    let mut b = encoded(ImageFormat::Bmp, 0);
    b[18..22].copy_from_slice(&100_000u32.to_le_bytes());
    b[22..26].copy_from_slice(&100_000u32.to_le_bytes());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.bmp");
    std::fs::write(&p, &b).unwrap();
    let e = load_image(&p).unwrap_err().to_string();
    assert!(e.contains("too large"), "{e}");
    for format in FORMATS {
        let p = dir.path().join("ok.img");
        std::fs::write(&p, encoded(format, 3)).unwrap();
        assert!(load_image(&p).is_ok(), "{format:?}");
    }
    let e = load_image(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("device"), "{e}");
}
