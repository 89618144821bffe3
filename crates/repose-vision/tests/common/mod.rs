//! Random but seeded test conditions for generated heaps (shared by the integration tests).
#![allow(dead_code)]
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use repose_vision::synth::{generate_set, SynthParams, SynthTruth};
use repose_vision::{measure_views, MeasureOptions, Polarity};

/// Every condition drawn at random from `seed`, at `px_per_mm`.
pub fn conditions(seed: u64, px_per_mm: f64) -> SynthParams {
    let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0FC0_DE00);
    let angle = r.gen_range(28.0..44.0);
    let plate_px = 120.0 * px_per_mm;
    let heap_px = (60.0 * f64::tan(46f64.to_radians()) + 3.0) * px_per_mm;
    let slab_mm: f64 = r.gen_range(5.0..10.0);
    let width = (plate_px * r.gen_range(1.12..1.3)) as u32 + 20;
    let top_margin = r.gen_range(0.05..0.15) * heap_px + 10.0;
    let base_row = top_margin + heap_px + r.gen::<f64>();
    let height =
        (base_row + slab_mm * px_per_mm + r.gen_range(20.0..60.0) * px_per_mm.min(8.0)) as u32;
    let dark_slab = r.gen_bool(0.5);
    let heap = r.gen_range(0.22..0.4);
    // the slab is darker or lighter than both heap and background, by at least 0.12, and
    // nothing saturates under the lighting gradient (at most ×1.15)
    let bg = if dark_slab {
        r.gen_range(0.7..0.85)
    } else {
        r.gen_range(0.55..0.68)
    };
    let (slab, ped) = if dark_slab {
        (r.gen_range(0.03..0.1), r.gen_range(0.08..0.15))
    } else {
        (r.gen_range(0.8..0.86), r.gen_range(0.45..0.55))
    };
    SynthParams {
        width,
        height,
        px_per_mm,
        plate_diameter_mm: 120.0,
        plate_center_x: width as f64 / 2.0 + r.gen_range(-10.0..10.0),
        base_row,
        left_deg: angle + r.gen_range(-1.5..1.5),
        right_deg: angle + r.gen_range(-1.5..1.5),
        apex_radius_mm: r.gen_range(2.0..10.0),
        rim_step_mm: r.gen_range(0.5..3.0),
        roughness_mm: r.gen_range(0.1..0.3),
        roughness_scale_mm: r.gen_range(2.0..4.0),
        slab_mm,
        pedestal_frac: r.gen_range(0.3..0.7),
        background_grey: bg,
        heap_grey: heap,
        slab_grey: slab,
        pedestal_grey: ped,
        polarity: if r.gen_bool(0.5) {
            Polarity::DarkHeap
        } else {
            Polarity::LightHeap
        },
        light_gradient_x: r.gen_range(-0.2..0.2),
        light_gradient_y: r.gen_range(-0.1..0.1),
        texture: r.gen_range(0.05..0.2),
        grain_mm: r.gen_range(1.0..3.0),
        blur_px: r.gen_range(0.7..2.0),
        noise: r.gen_range(1.0..5.0),
        jpeg_quality: if r.gen_bool(0.6) {
            Some(r.gen_range(75..96))
        } else {
            None
        },
        stray_grains: r.gen_range(0..6),
        specks: r.gen_range(0..30),
        colour: r.gen_bool(0.3),
        view_spread_deg: 1.5,
        seed,
    }
}

/// Errors of one measured set against its truth.
#[derive(Debug, Default)]
pub struct SetErrors {
    pub regression_mean: f64,
    pub triangle_mean: f64,
    pub worst_flank: f64,
    pub worst_base_row: f64,
    pub worst_plate_edge: f64,
    pub failures: Vec<String>,
}

/// Generate 8 views with the conditions of `seed` and measure them.
pub fn measure_set(seed: u64, px_per_mm: f64) -> (SetErrors, Vec<SynthTruth>) {
    let base = conditions(seed, px_per_mm);
    let set = generate_set(&base, 8, seed);
    let views: Vec<(String, image::DynamicImage)> = set
        .iter()
        .enumerate()
        .map(|(k, (img, _))| (format!("view{k}"), img.clone()))
        .collect();
    let truths: Vec<SynthTruth> = set.into_iter().map(|(_, t)| t).collect();
    let m = measure_views(&views, &MeasureOptions::default());
    let mut e = SetErrors {
        failures: m
            .failures
            .iter()
            .map(|f| format!("{}: {}", f.image, f.error))
            .collect(),
        ..Default::default()
    };
    if m.views.len() != truths.len() {
        return (e, truths);
    }
    let n = truths.len() as f64;
    let (mut reg, mut tri) = (0.0, 0.0);
    for (v, t) in m.views.iter().zip(&truths) {
        reg += v.regression_deg.mean - t.regression_mean_deg;
        tri += v.triangle_deg - t.triangle_deg;
        let fl = (v.regression_deg.left - t.left_deg)
            .abs()
            .max((v.regression_deg.right - t.right_deg).abs());
        e.worst_flank = e.worst_flank.max(fl);
        e.worst_base_row = e.worst_base_row.max((v.base_row - t.base_row).abs());
        e.worst_plate_edge = e
            .worst_plate_edge
            .max((v.plate_left - t.plate_left).abs())
            .max((v.plate_right - t.plate_right).abs());
    }
    e.regression_mean = reg / n;
    e.triangle_mean = tri / n;
    (e, truths)
}
