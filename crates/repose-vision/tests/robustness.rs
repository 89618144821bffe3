//! Robustness: polarity, stray grains, base-line sensitivity, file formats, bad input, no panics.
mod common;
use image::{DynamicImage, GrayImage, ImageBuffer, Luma};
use repose_vision::binarize::detect_levels;
use repose_vision::image_io::{to_luma8, Luma as LumaView};
use repose_vision::synth::{generate, SynthParams};
use repose_vision::{
    load_image, measure_view, measure_views, summarize, MeasureError, MeasureOptions, Polarity,
};

/// A small, quick view at 4 px/mm.
fn small(seed: u64) -> SynthParams {
    let mut p = common::conditions(seed, 4.0);
    p.stray_grains = 0;
    p.specks = 0;
    p
}

fn measure(
    img: &DynamicImage,
    o: &MeasureOptions,
) -> Result<repose_vision::result::ViewMeasurement, MeasureError> {
    measure_view(img, "test", 0.0, o)
}

#[test]
fn polarity_is_detected_for_both_and_for_dark_and_light_slabs() {
    for (i, seed) in [61u64, 62, 63, 64, 65, 66].iter().enumerate() {
        for pol in [Polarity::DarkHeap, Polarity::LightHeap] {
            let mut p = small(*seed);
            p.polarity = pol;
            if i % 2 == 0 {
                p.slab_grey = 0.05;
            } else {
                p.slab_grey = 0.84;
                p.background_grey = 0.62;
            }
            let (img, truth) = generate(&p);
            let g = to_luma8(&img);
            let lv = detect_levels(&LumaView::new(&g), Polarity::Auto).unwrap();
            assert_eq!(
                lv.dark_heap,
                truth.polarity == Polarity::DarkHeap,
                "seed {seed} {pol:?}"
            );
            let m = measure(&img, &MeasureOptions::default()).unwrap();
            assert!((m.regression_deg.mean - truth.regression_mean_deg).abs() < 0.5);
        }
    }
}

#[test]
fn stray_grains_and_specks_are_ignored() {
    let mut p = common::conditions(71, 8.0);
    p.stray_grains = 40;
    p.specks = 300;
    let (img, t) = generate(&p);
    let m = measure(&img, &MeasureOptions::default()).unwrap();
    assert!(
        (m.regression_deg.left - t.left_deg).abs() < 0.3,
        "{} vs {}",
        m.regression_deg.left,
        t.left_deg
    );
    assert!((m.regression_deg.right - t.right_deg).abs() < 0.3);
    assert!(
        (m.triangle_deg - t.triangle_deg).abs() < 0.2,
        "{} vs {}",
        m.triangle_deg,
        t.triangle_deg
    );
    // and the boundary never jumps up to a grain: all points within the heap's outline
    let top = t.base_row - t.height_mm / t.mm_per_px;
    assert!(m.boundary.iter().all(|b| b[1] > top - 3.0));
}

#[test]
fn a_base_line_one_grain_off_shifts_the_triangle_by_degrees() {
    let p = common::conditions(72, 8.0);
    let (img, t) = generate(&p);
    let auto = measure(&img, &MeasureOptions::default()).unwrap();
    assert!(
        (auto.base_row - t.base_row).abs() < 0.2,
        "base row {} vs {}",
        auto.base_row,
        t.base_row
    );
    let given = MeasureOptions {
        base_row: Some(t.base_row),
        ..Default::default()
    };
    let exact = measure(&img, &given).unwrap();
    assert!((exact.triangle_deg - t.triangle_deg).abs() < 0.2);
    let grain_px = p.grain_mm * p.px_per_mm;
    let off = MeasureOptions {
        base_row: Some(t.base_row - grain_px),
        ..Default::default()
    };
    let high = measure(&img, &off).unwrap();
    let shift = exact.triangle_deg - high.triangle_deg;
    // A shrinks by about D·grain: tan changes by 4·grain/D
    let expect = t.triangle_deg
        - ((4.0 * t.area_mm2 / 14400.0) - 4.0 * p.grain_mm / 120.0)
            .atan()
            .to_degrees();
    assert!(
        shift > 1.0 && (shift - expect).abs() < 0.3 * expect,
        "shift {shift:.2}° expected {expect:.2}°"
    );
}

#[test]
fn sixteen_bit_png_and_tiff_give_the_same_angles() {
    let (img, _) = generate(&small(73));
    let m8 = measure(&img, &MeasureOptions::default()).unwrap();
    let g = img.to_luma8();
    let g16: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_fn(g.width(), g.height(), |x, y| {
            Luma([g.get_pixel(x, y)[0] as u16 * 257])
        });
    let dir = tempfile::tempdir().unwrap();
    for name in ["v16.png", "v16.tiff", "v8.bmp"] {
        let path = dir.path().join(name);
        if name.ends_with("bmp") {
            DynamicImage::ImageLuma8(g.clone())
                .to_rgb8()
                .save(&path)
                .unwrap();
        } else {
            g16.save(&path).unwrap();
        }
        let back = load_image(&path).unwrap();
        let m = measure(&back, &MeasureOptions::default()).unwrap();
        assert!(
            (m.regression_deg.mean - m8.regression_deg.mean).abs() < 1e-9,
            "{name}"
        );
        assert!((m.triangle_deg - m8.triangle_deg).abs() < 1e-9, "{name}");
    }
}

#[test]
fn truncated_and_garbage_files_are_decode_errors() {
    let (img, _) = generate(&small(74));
    let dir = tempfile::tempdir().unwrap();
    for (name, fmt) in [
        ("a.png", image::ImageFormat::Png),
        ("a.jpg", image::ImageFormat::Jpeg),
        ("a.tiff", image::ImageFormat::Tiff),
    ] {
        let path = dir.path().join(name);
        img.to_luma8().save_with_format(&path, fmt).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_image(&path).unwrap_err();
        assert!(matches!(e, MeasureError::Decode(_)), "{name}: {e}");
        // The reason says the data end early (the caller adds the file's name).
        let why = e.to_string();
        assert!(
            ["end of file", "truncated", "fill whole buffer"]
                .iter()
                .any(|w| why.contains(w)),
            "{name}: {why}"
        );
    }
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"this is not an image").unwrap();
    assert!(matches!(
        load_image(&junk).unwrap_err(),
        MeasureError::Decode(_)
    ));
    let empty = dir.path().join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    assert!(load_image(&empty)
        .unwrap_err()
        .to_string()
        .contains("empty"));
    let missing = load_image(&dir.path().join("missing.png")).unwrap_err();
    assert!(matches!(missing, MeasureError::Io(_)), "{missing}");
}

#[test]
fn uniform_image_has_no_heap() {
    let img = DynamicImage::ImageLuma8(GrayImage::from_pixel(400, 300, Luma([128])));
    let e = measure(&img, &MeasureOptions::default()).unwrap_err();
    assert!(matches!(e, MeasureError::NoHeap(_)), "{e}");
    let tiny = DynamicImage::ImageLuma8(GrayImage::new(10, 10));
    assert!(matches!(
        measure(&tiny, &MeasureOptions::default()).unwrap_err(),
        MeasureError::TooSmall { .. }
    ));
}

#[test]
fn heap_off_the_top_is_an_error() {
    let mut p = small(75);
    p.base_row = 0.6 * (60.0 * p.left_deg.to_radians().tan()) * p.px_per_mm; // apex above row 0
    let (img, _) = generate(&p);
    let e = measure(&img, &MeasureOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            MeasureError::OffImage(_) | MeasureError::NoPlate(_) | MeasureError::NoHeap(_)
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("top") || e.to_string().contains("plate"),
        "{e}"
    );
}

#[test]
fn plate_off_the_side_is_an_error() {
    let mut p = small(76);
    p.plate_center_x = 0.25 * p.width as f64; // the left part of the plate is outside the image
    let (img, _) = generate(&p);
    let e = measure(&img, &MeasureOptions::default()).unwrap_err();
    assert!(
        matches!(e, MeasureError::NoPlate(_) | MeasureError::OffImage(_)),
        "{e}"
    );
}

#[test]
fn heap_without_a_visible_plate_is_an_error() {
    let mut p = small(77);
    p.slab_grey = p.background_grey;
    p.pedestal_frac = 0.0;
    p.light_gradient_x = 0.0;
    p.light_gradient_y = 0.0;
    let (img, _) = generate(&p);
    let e = measure(&img, &MeasureOptions::default()).unwrap_err();
    assert!(matches!(e, MeasureError::NoPlate(_)), "{e}");
    // with the base row given, the heap's toe stands in for the plate, with a warning
    let (_, t) = generate(&p);
    let given = MeasureOptions {
        base_row: Some(t.base_row),
        ..Default::default()
    };
    let m = measure(&img, &given).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("toe")),
        "{:?}",
        m.warnings
    );
    assert!(
        (m.plate_left - t.plate_left).abs() < 1.5 && (m.plate_right - t.plate_right).abs() < 1.5
    );
    assert!((m.regression_deg.mean - t.regression_mean_deg).abs() < 0.5);
}

#[test]
fn bad_options_are_refused() {
    let (img, _) = generate(&small(78));
    for o in [
        MeasureOptions {
            band: (0.8, 0.2),
            ..Default::default()
        },
        MeasureOptions {
            plate_diameter_mm: -1.0,
            ..Default::default()
        },
        MeasureOptions {
            mm_per_px: Some(f64::NAN),
            ..Default::default()
        },
        MeasureOptions {
            base_row: Some(1e9),
            ..Default::default()
        },
    ] {
        assert!(matches!(
            measure(&img, &o).unwrap_err(),
            MeasureError::BadOption(_)
        ));
    }
}

#[test]
fn views_are_measured_in_order_failures_listed_and_sizes_checked() {
    let (a, _) = generate(&small(79));
    let (b, _) = generate(&small(80));
    let blank = DynamicImage::ImageLuma8(GrayImage::from_pixel(300, 200, Luma([200])));
    let views = vec![
        ("a".to_string(), a.clone()),
        ("blank".to_string(), blank),
        ("b".to_string(), b),
    ];
    let m = measure_views(&views, &MeasureOptions::default());
    assert_eq!(m.views.len(), 2);
    assert_eq!(m.failures.len(), 1);
    assert_eq!(m.failures[0].image, "blank");
    assert!(
        m.failures[0].error.contains("no heap"),
        "{}",
        m.failures[0].error
    );
    assert_eq!(m.views[0].image, "a");
    assert_eq!(m.views[1].azimuth_deg, 120.0);
    let s = m.summary.as_ref().unwrap();
    assert_eq!(s.views, 2);
    // the summary is the mean and sample std of the views
    let (x, y) = (
        m.views[0].regression_deg.mean,
        m.views[1].regression_deg.mean,
    );
    assert!((s.regression_deg.mean - 0.5 * (x + y)).abs() < 1e-12);
    assert!((s.regression_deg.std - (x - y).abs() / 2f64.sqrt()).abs() < 1e-12);
    let same = measure_views(&views, &MeasureOptions::default());
    assert_eq!(
        serde_json::to_string(&m).unwrap(),
        serde_json::to_string(&same).unwrap()
    );
    assert!(summarize(&[]).is_none());
}

#[test]
fn differing_sizes_get_a_warning() {
    let (a, _) = generate(&small(81));
    let b = DynamicImage::ImageLuma8(
        image::imageops::crop_imm(&a.to_luma8(), 0, 0, a.width() - 2, a.height()).to_image(),
    );
    let m = measure_views(
        &[("a".into(), a), ("b".into(), b)],
        &MeasureOptions::default(),
    );
    assert!(m.views[0].warnings.is_empty());
    assert!(
        m.views[1].warnings.iter().any(|w| w.contains("first view")),
        "{:?}",
        m.views[1].warnings
    );
}

#[test]
fn same_result_whatever_the_thread_count() {
    let views: Vec<(String, DynamicImage)> = (0..4)
        .map(|k| (format!("v{k}"), generate(&small(90 + k)).0))
        .collect();
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        pool.install(|| {
            serde_json::to_string(&measure_views(&views, &MeasureOptions::default())).unwrap()
        })
    };
    assert_eq!(run(1), run(3));
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Random small images (noise, blocks, gradients) never make the pipeline panic or
        /// return non-finite numbers.
        #[test]
        fn measure_view_never_panics(w in 1u32..90, h in 1u32..90, seed in any::<u64>(), kind in 0u8..4,
                                     base in proptest::option::of(0.0f64..100.0), thr in proptest::option::of(any::<u8>())) {
            let mut s = seed;
            let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u8 };
            let (bx, by, bw, bh) = (next() as u32 % w.max(1), next() as u32 % h.max(1), next() as u32 % w.max(1) + 1, next() as u32 % h.max(1) + 1);
            let img = GrayImage::from_fn(w, h, |x, y| Luma([match kind {
                0 => next(),
                1 => if x >= bx && x < bx + bw && y >= by && y < by + bh { 30 } else { 220 },
                2 => ((x * 255) / w.max(1)) as u8,
                _ => if y > h / 2 && (x as i64 - w as i64 / 2).abs() < (y as i64 - h as i64 / 3) { 20 } else if y > 2 * h / 3 { 5 } else { 230 },
            }]));
            let o = MeasureOptions { base_row: base, threshold: thr, ..Default::default() };
            if let Ok(m) = measure_view(&DynamicImage::ImageLuma8(img), "p", 0.0, &o) {
                prop_assert!(m.regression_deg.mean.is_finite() && m.triangle_deg.is_finite());
            }
        }
    }
}
