//! `compare` on pairs of generated heaps with known angles.
use image::DynamicImage;
use repose_vision::compare::compare_measurements;
use repose_vision::result::HeapMeasurement;
use repose_vision::silhouette_map::{compare_maps, heap_map, map_height_mm, DEFAULT_CELL_MM};
use repose_vision::synth::{generate_set, SynthParams};
use repose_vision::{measure_views, MeasureOptions};

struct Set {
    views: Vec<(String, DynamicImage)>,
    truth_mean: f64,
    m: HeapMeasurement,
}

fn set(angle: f64, seed: u64) -> Set {
    let p = SynthParams {
        left_deg: angle,
        right_deg: angle,
        view_spread_deg: 0.4,
        width: 900,
        height: 600,
        px_per_mm: 6.0,
        plate_center_x: 450.2,
        base_row: 420.3,
        ..SynthParams::default()
    };
    let gen = generate_set(&p, 8, seed);
    let truth_mean = gen.iter().map(|(_, t)| t.regression_mean_deg).sum::<f64>() / gen.len() as f64;
    let views: Vec<(String, DynamicImage)> = gen
        .into_iter()
        .enumerate()
        .map(|(k, (img, _))| (format!("view_{k:02}.png"), img))
        .collect();
    let m = measure_views(&views, &MeasureOptions::default());
    assert!(m.failures.is_empty(), "{:?}", m.failures);
    Set {
        views,
        truth_mean,
        m,
    }
}

#[test]
fn two_degrees_apart_is_detected_and_the_difference_is_right() {
    let (a, b) = (set(36.0, 101), set(38.0, 202));
    let truth = b.truth_mean - a.truth_mean;
    let c = compare_measurements(&a.m, &b.m, 0.95);
    let reg = &c[0];
    assert_eq!(reg.method, "regression_deg");
    let t = reg.test.as_ref().unwrap();
    let [lo, hi] = t.ci.unwrap();
    eprintln!(
        "truth {truth:.3}, measured {:.3}, CI [{lo:.3}, {hi:.3}], dof {:?}",
        t.difference, t.dof
    );
    assert!(
        (t.difference - truth).abs() < 0.2,
        "difference {} vs truth {truth}",
        t.difference
    );
    assert!(
        lo <= truth && truth <= hi,
        "CI [{lo}, {hi}] misses the truth {truth}"
    );
    assert_eq!(t.agree, Some(false));
    assert_eq!((reg.a.unwrap().n, reg.b.unwrap().n), (8, 8));
    // the maps differ as well
    let opts = MeasureOptions::default();
    let h = map_height_mm(&[&a.m, &b.m]);
    let ma = heap_map(&a.views, &a.m, &opts, DEFAULT_CELL_MM, h).unwrap();
    let mb = heap_map(&b.views, &b.m, &opts, DEFAULT_CELL_MM, h).unwrap();
    let mc = compare_maps(&ma, &mb).unwrap();
    eprintln!("map rmse {:.4} iou {:.4}", mc.rmse, mc.iou);
    assert!(mc.rmse > 0.05 && mc.iou < 0.97, "{mc:?}");
    assert_eq!(ma.views, 8);
}

#[test]
fn a_set_agrees_with_itself_and_its_map_holds_its_area() {
    let a = set(37.0, 7);
    let c = compare_measurements(&a.m, &a.m, 0.95);
    for m in &c {
        let t = m.test.as_ref().unwrap();
        assert_eq!(t.difference, 0.0);
        assert_eq!(t.agree, Some(true), "{}", m.method);
    }
    let opts = MeasureOptions::default();
    let h = map_height_mm(&[&a.m]);
    let ma = heap_map(&a.views, &a.m, &opts, DEFAULT_CELL_MM, h).unwrap();
    let same = compare_maps(&ma, &ma).unwrap();
    assert_eq!((same.rmse, same.iou), (0.0, 1.0));
    // the map of a heap is ~ the generated triangle: its area matches the measured area
    let cells: f32 = ma.values.iter().sum();
    let area = cells as f64 * DEFAULT_CELL_MM * DEFAULT_CELL_MM;
    let measured = a.m.views.iter().map(|v| v.area_mm2).sum::<f64>() / 8.0;
    assert!(
        (area / measured - 1.0).abs() < 0.01,
        "map area {area} vs measured {measured}"
    );
}
