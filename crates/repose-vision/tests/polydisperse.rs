//! A heap the project did not make: LIGGGHTS 3.8's 1–13 mm heap of the polydisperse cross-check
//! (`benches/results/crosscheck-psd/seed-1/liggghts_heap.dump.gz`, 14,315 grains on the plate), its
//! clean silhouettes drawn at 32 views and 10 px/mm, measured by the pipeline and graded view by
//! view against the exact silhouettes of its spheres (`repose_testkit::silhouette`). Big grains
//! on a heap's top make bumps and dips as deep as the plate is thick: the plate must never be
//! taken for a band inside the heap (it once was, in 3 of these 32 views, reading a 13.9 mm heap
//! of 11° instead of 38.6 mm and 40.5°, with no warning).
use std::path::Path;

use repose_testkit::{dump_spheres, silhouette};
use repose_vision::render::{azimuth_deg, render_views, RenderOptions, Sphere};
use repose_vision::{measure_view, MeasureOptions};

const PLATE_M: f64 = 0.120;

fn liggghts_heap() -> Vec<Sphere> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../benches/results/crosscheck-psd/seed-1/liggghts_heap.dump.gz");
    dump_spheres(&path)
        .into_iter()
        // the grains on the plate (SPEC §4: the heap is what stays on it)
        .filter(|(c, _)| c[0].hypot(c[1]) <= 0.5 * PLATE_M && c[2] > -0.001)
        .map(|(center, radius)| Sphere { center, radius })
        .collect()
}

/// The spheres turned so that the oracle's single view (azimuth 0) is repose's view k of n.
fn turned(spheres: &[Sphere], k: usize, n: usize) -> Vec<([f64; 3], f64)> {
    let (s, c) = azimuth_deg(k, n).to_radians().sin_cos();
    spheres
        .iter()
        .map(|p| {
            let [x, y, z] = p.center;
            ([x * s - y * c, x * c + y * s, z], p.radius)
        })
        .collect()
}

#[test]
fn every_view_of_a_polydisperse_peer_heap_finds_the_plate_and_reads_its_exact_angles() {
    let spheres = liggghts_heap();
    assert!(spheres.len() > 10_000, "{} grains", spheres.len());
    let n = 32;
    let views = render_views(
        &spheres,
        &RenderOptions {
            views: n,
            ..RenderOptions::default()
        },
    );
    let opts = MeasureOptions::default();
    let (mut worst, mut dr, mut dt, mut report) = (0.0f64, 0.0, 0.0, String::new());
    for (k, (name, img)) in views.iter().enumerate() {
        let img = image::DynamicImage::ImageLuma8(img.clone());
        let m = measure_view(&img, name, azimuth_deg(k, n), &opts)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let t = turned(&spheres, k, n);
        let reg = silhouette::regression_angle_deg(&t, PLATE_M, 1, (0.2, 0.8)).expect("flanks");
        let tri = silhouette::triangle_angle_deg(&t, PLATE_M, 1);
        let (er, et) = (m.regression_deg.mean - reg, m.triangle_deg - tri);
        report += &format!(
            "\n  {name}: height {:.2} mm, regression {:.3} (exact {reg:.3}, {er:+.3}), triangle \
             {:.3} (exact {tri:.3}, {et:+.3})",
            m.height_mm, m.regression_deg.mean, m.triangle_deg
        );
        worst = worst.max(er.abs()).max(et.abs());
        dr += er / n as f64;
        dt += et / n as f64;
    }
    eprintln!("LIGGGHTS' 1-13 mm heap, 32 clean views:{report}");
    assert!(
        worst <= 1.5 && dr.abs() <= 0.5 && dt.abs() <= 0.1,
        "worst view {worst:.3}° (limit 1.5°), mean errors {dr:+.3}° regression (limit 0.5°), \
         {dt:+.3}° triangle (limit 0.1°):{report}"
    );
}
