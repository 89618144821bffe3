//! Spheres rendered into views and measured by the unchanged photo pipeline.
use image::DynamicImage;
use repose_vision::render::{cone_of_spheres, layout, render_views, RenderOptions};
use repose_vision::{measure_views, MeasureOptions};

fn measure_cone(
    angle: f64,
    radius_m: (f64, f64),
    n: usize,
    seed: u64,
    opts: &RenderOptions,
) -> repose_vision::result::HeapMeasurement {
    let spheres = cone_of_spheres(angle, opts.plate_diameter_mm, radius_m, n, seed);
    assert_eq!(spheres.len(), n);
    let views: Vec<(String, DynamicImage)> = render_views(&spheres, opts)
        .into_iter()
        .map(|(name, img)| (name, DynamicImage::ImageLuma8(img)))
        .collect();
    measure_views(&views, &MeasureOptions::default())
}

/// A packing cut to a cone of base angle θ: its silhouette is the cone's triangle (up to the gaps
/// between the outermost grains, uniform along the flank), so the regression angle is θ.
#[test]
fn cone_of_spheres_measures_its_angle() {
    let opts = RenderOptions::default();
    for (angle, seed) in [(30.0, 11u64), (38.0, 12)] {
        let m = measure_cone(angle, (0.001, 0.001), 40_000, seed, &opts);
        assert!(m.failures.is_empty(), "{:?}", m.failures);
        let s = m.summary.as_ref().unwrap();
        assert_eq!(s.views, 8);
        eprintln!(
            "cone {angle}°: regression {:.3} ± {:.3}, triangle {:.3} ± {:.3}, height {:.2} mm",
            s.regression_deg.mean,
            s.regression_deg.std,
            s.triangle_deg.mean,
            s.triangle_deg.std,
            s.height_mm.mean
        );
        assert!(
            (s.regression_deg.mean - angle).abs() < 0.3,
            "regression {} vs {angle}",
            s.regression_deg.mean
        );
        for v in &m.views {
            eprintln!(
                "  {} left {:.3} right {:.3} triangle {:.3} base {:.2}",
                v.image, v.regression_deg.left, v.regression_deg.right, v.triangle_deg, v.base_row
            );
            assert!(
                (v.regression_deg.mean - angle).abs() < 1.0,
                "{}: {}",
                v.image,
                v.regression_deg.mean
            );
            // the plate is found where it was drawn
            let lay_scale = opts.px_per_mm;
            assert!(
                (v.mm_per_px * lay_scale - 1.0).abs() < 2e-3,
                "scale {}",
                v.mm_per_px
            );
        }
        // The triangle angle sees the gaps between the outermost grains as missing area, so it
        // is below θ: by exactly what the spheres' exact projected area (SPEC §5) gives.
        let spheres: Vec<([f64; 3], f64)> =
            cone_of_spheres(angle, opts.plate_diameter_mm, (0.001, 0.001), 40_000, seed)
                .iter()
                .map(|s| (s.center, s.radius))
                .collect();
        let exact = repose_testkit::silhouette::triangle_angle_deg(
            &spheres,
            opts.plate_diameter_mm * 1e-3,
            8,
        );
        eprintln!("  exact triangle {exact:.3}");
        assert!(
            (s.triangle_deg.mean - exact).abs() < 0.1,
            "triangle {} vs exact {exact}",
            s.triangle_deg.mean
        );
    }
}

#[test]
fn pipeline_finds_the_drawn_base_line_and_plate() {
    let opts = RenderOptions::default();
    let spheres = cone_of_spheres(35.0, 120.0, (0.0008, 0.0015), 30_000, 3);
    let lay = layout(&spheres, &opts);
    let views: Vec<(String, DynamicImage)> = render_views(&spheres, &opts)
        .into_iter()
        .map(|(n, i)| (n, DynamicImage::ImageLuma8(i)))
        .collect();
    let m = measure_views(&views, &MeasureOptions::default());
    assert!(m.failures.is_empty(), "{:?}", m.failures);
    for v in &m.views {
        assert!(
            (v.base_row - lay.base_row).abs() < 0.5,
            "base row {} vs {}",
            v.base_row,
            lay.base_row
        );
        assert!(
            (v.plate_left - lay.plate_left).abs() < 0.5,
            "left {} vs {}",
            v.plate_left,
            lay.plate_left
        );
        assert!(
            (v.plate_right - lay.plate_right).abs() < 0.5,
            "right {} vs {}",
            v.plate_right,
            lay.plate_right
        );
    }
}

#[test]
fn light_heap_on_dark_background_measures_the_same() {
    let dark = RenderOptions::default();
    let light = RenderOptions {
        foreground_grey: 230,
        background_grey: 20,
        ..RenderOptions::default()
    };
    let a = measure_cone(36.0, (0.001, 0.001), 20_000, 5, &dark);
    let b = measure_cone(36.0, (0.001, 0.001), 20_000, 5, &light);
    let (sa, sb) = (a.summary.unwrap(), b.summary.unwrap());
    assert!((sa.regression_deg.mean - sb.regression_deg.mean).abs() < 0.05);
    assert!((sa.triangle_deg.mean - sb.triangle_deg.mean).abs() < 0.05);
}

mod never_panics {
    use proptest::prelude::*;
    use repose_vision::render::{coverage_view, layout, validate, RenderOptions, Sphere};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]
        /// Any valid spheres, anywhere (off the image, below the plate, tiny or huge), render
        /// without panicking, with coverages in [0, 1], whatever the culling.
        #[test]
        fn any_spheres_render(
            raw in prop::collection::vec((-0.3f64..0.3, -0.3f64..0.3, -0.1f64..0.4, 1e-6f64..0.05), 0..200),
            az in 0.0f64..180.0,
            ppm in 0.5f64..4.0,
        ) {
            let spheres: Vec<Sphere> = raw.iter().map(|&(x, y, z, r)| Sphere { center: [x, y, z], radius: r }).collect();
            let o = RenderOptions { px_per_mm: ppm, ..RenderOptions::default() };
            prop_assert!(validate(&spheres, &o).is_ok());
            let lay = layout(&spheres, &o);
            let a = coverage_view(&spheres, az, &lay, &o);
            let b = coverage_view(&spheres, az, &lay, &RenderOptions { cull: false, ..o.clone() });
            prop_assert_eq!(a.len(), (lay.width * lay.height) as usize);
            for (p, q) in a.iter().zip(&b) {
                prop_assert!((0.0..=1.0).contains(p));
                prop_assert!((p - q).abs() < 1e-4);
            }
        }
    }
}
