//! Accuracy of the pipeline on generated 8-view sets with every condition (rounded apex, rim
//! step, roughness, slab + pedestal, uneven lighting, texture, blur, noise, JPEG, both
//! polarities, stray grains and specks), drawn at random from seeds that were never used while
//! tuning the pipeline (tuning used other seeds; these were picked afterwards and run once).
mod common;
use common::measure_set;

fn check(seeds: &[u64], ppm: f64, mean_tol: f64, flank_tol: f64, tri_tol: Option<f64>) {
    for &seed in seeds {
        let (e, _) = measure_set(seed, ppm);
        assert!(
            e.failures.is_empty(),
            "seed {seed} at {ppm} px/mm: {:?}",
            e.failures
        );
        eprintln!("seed {seed} @ {ppm} px/mm: {e:?}");
        assert!(
            e.regression_mean.abs() <= mean_tol,
            "seed {seed}: regression mean error {:.3}°",
            e.regression_mean
        );
        assert!(
            e.worst_flank <= flank_tol,
            "seed {seed}: worst flank error {:.3}°",
            e.worst_flank
        );
        if let Some(t) = tri_tol {
            assert!(
                e.triangle_mean.abs() <= t,
                "seed {seed}: triangle mean error {:.3}°",
                e.triangle_mean
            );
        }
    }
}

#[test]
fn eight_px_per_mm_meets_the_targets() {
    check(&[40_213_377, 77_310_529], 8.0, 0.1, 0.3, Some(0.2));
}

#[test]
fn twelve_px_per_mm_meets_the_targets() {
    check(&[61_004_883], 12.0, 0.1, 0.3, Some(0.2));
}

#[test]
fn three_px_per_mm_meets_the_targets() {
    check(&[23_894_101, 50_117_743, 88_231_607], 3.0, 0.3, 0.6, None);
}

#[test]
fn base_line_and_plate_edges_are_sub_pixel() {
    for seed in [31_770_219u64, 94_402_311] {
        let (e, _) = measure_set(seed, 8.0);
        assert!(e.failures.is_empty(), "{:?}", e.failures);
        assert!(
            e.worst_base_row < 0.25,
            "seed {seed}: base row off by {:.3} px",
            e.worst_base_row
        );
        assert!(
            e.worst_plate_edge < 0.25,
            "seed {seed}: plate edge off by {:.3} px",
            e.worst_plate_edge
        );
    }
}

/// A wider sweep for whoever changes the pipeline: `REPOSE_SWEEP=40 cargo test -p repose-vision
/// --test accuracy sweep -- --ignored --nocapture` (seeds 1000..1000+N at 3 and 8 px/mm).
#[test]
#[ignore]
fn sweep() {
    let n: u64 = std::env::var("REPOSE_SWEEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let mut bad = Vec::new();
    for seed in 1000..1000 + n {
        for (ppm, mt, ft, tt) in [(8.0, 0.1, 0.3, 0.2), (3.0, 0.3, 0.6, f64::INFINITY)] {
            let (e, _) = measure_set(seed, ppm);
            let ok = e.failures.is_empty()
                && e.regression_mean.abs() <= mt
                && e.worst_flank <= ft
                && e.triangle_mean.abs() <= tt;
            eprintln!(
                "{} seed {seed} @ {ppm}: mean {:+.3} flank {:.3} tri {:+.3} base {:.3} edge {:.3} {:?}",
                if ok { "ok " } else { "BAD" },
                e.regression_mean, e.worst_flank, e.triangle_mean, e.worst_base_row, e.worst_plate_edge,
                e.failures.first()
            );
            if !ok {
                bad.push((seed, ppm));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:?}");
}
