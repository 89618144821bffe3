//! Photographs of a heap of spheres — by repose's own photo renderer and by POV-Ray — measured
//! by the unchanged pipeline and graded against the exact silhouettes of the same spheres
//! (`repose_testkit::silhouette`, SPEC §5: no pixels, nothing the pipeline shares). Images are
//! small (4-5 px/mm, two views) to keep the suite fast; the full matrix (8 views, 5 and 10 px/mm,
//! three simulated heaps) is `benches/photo_matrix.sh`.
use image::DynamicImage;
use repose_testkit::silhouette;
use repose_vision::photo::{self, preset::preset, PhotoOptions};
use repose_vision::pov::{povray_args, scene, PovQuality};
use repose_vision::render::{azimuth_deg, cone_of_spheres, render_views, RenderOptions, Sphere};
use repose_vision::result::ViewMeasurement;
use repose_vision::{measure_view, MeasureOptions};

const PLATE_M: f64 = 0.120;

/// A 35° cone of 4 mm grains on the 120 mm plate.
fn heap() -> Vec<Sphere> {
    cone_of_spheres(35.0, 1e3 * PLATE_M, (0.002, 0.002), 6000, 5)
}

/// The spheres turned so that the oracle's single view (azimuth 0, across-view coordinate y)
/// is repose's view k of n (across-view coordinate x cos a + y sin a).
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

/// The exact (regression, triangle) angles of view k of n, SPEC §5.
fn exact(spheres: &[Sphere], k: usize, n: usize) -> (f64, f64) {
    let t = turned(spheres, k, n);
    let reg = silhouette::regression_angle_deg(&t, PLATE_M, 1, (0.2, 0.8)).expect("flanks");
    (reg, silhouette::triangle_angle_deg(&t, PLATE_M, 1))
}

fn options(name: &str, px_per_mm: f64, views: usize) -> PhotoOptions {
    PhotoOptions {
        views,
        px_per_mm,
        ..preset(name).unwrap()
    }
}

/// `views` front-lit coke photos at 5 px/mm by a camera `elevation_deg` above the plate top.
fn tilted(elevation_deg: f64, views: usize) -> PhotoOptions {
    PhotoOptions {
        elevation_deg,
        ..options("coke-front", 5.0, views)
    }
}

/// Measures every photo of `o`; panics naming the view that fails.
fn measure_photos(
    spheres: &[Sphere],
    o: &PhotoOptions,
    m: &MeasureOptions,
) -> Vec<ViewMeasurement> {
    let (_, views) = photo::render_photos(spheres, o).unwrap();
    views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            measure_view(&v.photo.image, &v.name, azimuth_deg(k, o.views), m)
                .unwrap_or_else(|e| panic!("{}: {e}", v.name))
        })
        .collect()
}

/// Every view within `view_tol` of its exact angles, the means within `mean_tol`; the message
/// lists every view.
fn assert_close(
    what: &str,
    spheres: &[Sphere],
    got: &[ViewMeasurement],
    view_tol: f64,
    mean_tol: f64,
) {
    let n = got.len();
    let (mut dr, mut dt, mut worst, mut report) = (0.0, 0.0, 0.0f64, String::new());
    for (k, v) in got.iter().enumerate() {
        let (reg, tri) = exact(spheres, k, n);
        let (er, et) = (v.regression_deg.mean - reg, v.triangle_deg - tri);
        report += &format!(
            "\n  view {k}: regression {:.3} (exact {reg:.3}, {er:+.3}), triangle {:.3} (exact \
             {tri:.3}, {et:+.3})",
            v.regression_deg.mean, v.triangle_deg
        );
        worst = worst.max(er.abs()).max(et.abs());
        dr += er / n as f64;
        dt += et / n as f64;
    }
    eprintln!("{what}:{report}");
    assert!(
        worst <= view_tol && dr.abs() <= mean_tol && dt.abs() <= mean_tol,
        "{what}: worst view {worst:.3}° (limit {view_tol}°), mean errors {dr:+.3}° and \
         {dt:+.3}° (limit {mean_tol}°):{report}"
    );
}

/// Glossy black grains with glints, relief and shadows; a light panel behind; light sand on
/// black: every view measured, within the targets of real lab photos.
#[test]
fn photo_presets_measure_within_the_targets_of_the_exact_silhouettes() {
    let spheres = heap();
    for name in ["coke-front", "backlit", "sand-dark"] {
        let got = measure_photos(&spheres, &options(name, 5.0, 2), &MeasureOptions::default());
        assert_close(name, &spheres, &got, 1.5, 0.5);
        for v in &got {
            assert!(
                v.camera.is_none(),
                "{name}: a level camera reported {:?}",
                v.camera
            );
        }
    }
}

/// The phone: a pinhole 600 mm away, looking down 6°, JPEG. Given the distance, both the
/// perspective and the elevation found from the plate's ellipse are corrected.
#[test]
fn a_phone_photo_is_corrected_for_its_close_tilted_camera() {
    let spheres = heap();
    let m = MeasureOptions {
        camera_distance_mm: Some(600.0),
        ..MeasureOptions::default()
    };
    let got = measure_photos(&spheres, &options("phone", 5.0, 2), &m);
    assert_close("phone", &spheres, &got, 1.5, 0.5);
    for v in &got {
        let cam = v.camera.as_ref().expect("camera reported");
        assert!(cam.corrected && cam.distance_mm == Some(600.0), "{cam:?}");
        // 600 mm away aiming 6° down at the heap's middle: the plate centre is 7.5° below
        assert!(
            (cam.elevation_deg - 7.5).abs() < 1.5,
            "elevation {}",
            cam.elevation_deg
        );
    }
}

/// A camera 8° above the plate top: the elevation is found from the plate's elliptical top
/// face, reported with its effect in the warnings (and with what no correction undoes: the far
/// side's grains over the flanks), and corrected; without correction the angles as seen are
/// lower by the reported effect.
#[test]
fn a_tilted_camera_is_detected_reported_and_corrected() {
    let spheres = heap();
    let o = tilted(8.0, 2);
    let got = measure_photos(&spheres, &o, &MeasureOptions::default());
    assert_close("tilted 8°", &spheres, &got, 1.5, 0.5);
    let seen = measure_photos(
        &spheres,
        &o,
        &MeasureOptions {
            camera_correction: false,
            ..MeasureOptions::default()
        },
    );
    for (c, s) in got.iter().zip(&seen) {
        let cam = c.camera.as_ref().expect("elevation found");
        assert!(
            (cam.elevation_deg - 8.0).abs() < 1.0,
            "elevation {}",
            cam.elevation_deg
        );
        assert!(cam.corrected);
        assert!(
            c.warnings
                .iter()
                .any(|w| w.contains("looks down on the plate top by")
                    && w.contains("corrected")
                    && w.contains("grains of the far side")),
            "{:?}",
            c.warnings
        );
        let sc = s
            .camera
            .as_ref()
            .expect("elevation found without correction");
        assert!(!sc.corrected);
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("the angles are as seen")),
            "{:?}",
            s.warnings
        );
        // looking down flattens the flanks: the reported effect is negative, and it is the
        // difference between the angles as seen and the corrected ones
        assert!(sc.regression_effect_deg < -0.2, "{sc:?}");
        assert!(
            (s.regression_deg.mean - c.regression_deg.mean - sc.regression_effect_deg).abs() < 1e-9
        );
        assert!((s.triangle_deg - c.triangle_deg - sc.triangle_effect_deg).abs() < 1e-9);
    }
}

/// `got`'s regression (mean of the flanks) and triangle angle within `reg` and `tri` of `want`'s.
fn assert_same_angles(
    what: &str,
    got: &ViewMeasurement,
    want: &ViewMeasurement,
    reg: f64,
    tri: f64,
) {
    assert!(
        (got.regression_deg.mean - want.regression_deg.mean).abs() < reg
            && (got.triangle_deg - want.triangle_deg).abs() < tri,
        "{what}: {:.3}° / {:.3}° against {:.3}° / {:.3}°",
        got.regression_deg.mean,
        got.triangle_deg,
        want.regression_deg.mean,
        want.triangle_deg
    );
}

/// A flat black heap (no texture at all inside its outline, as a matte heap can look) seen by a
/// camera 8° above the plate top: its bottom grains stand on the plate's visible top face, so
/// the rows under the heap are rough with their outlines. Every view is found and measured as
/// the same camera's shaded silhouettes are.
#[test]
fn a_flat_black_heap_seen_from_above_is_measured() {
    let spheres = heap();
    let o = tilted(8.0, 3);
    let (_, views) = photo::outline::camera_silhouettes(&spheres, &o).unwrap();
    let m = MeasureOptions::default();
    for (k, shaded) in views.iter().enumerate() {
        let mut flat = shaded.clone();
        flat.pixels_mut()
            .filter(|p| p[0] <= photo::outline::GRAIN_GREY)
            .for_each(|p| p[0] = 0);
        let a = azimuth_deg(k, o.views);
        let name = format!("view_{k:02}.png");
        let want = measure_view(
            &image::DynamicImage::ImageLuma8(shaded.clone()),
            &name,
            a,
            &m,
        )
        .unwrap_or_else(|e| panic!("shaded {name}: {e}"));
        let got = measure_view(&image::DynamicImage::ImageLuma8(flat), &name, a, &m)
            .unwrap_or_else(|e| panic!("flat {name}: {e}"));
        assert_same_angles(
            &format!("{name}, flat against shaded"),
            &got,
            &want,
            0.3,
            0.2,
        );
    }
}

/// The left end of the plate's front face in view 0 as light as the backdrop (in a photo: a
/// shaded end of the face, or grains and their shadows over it), seen from 8° above the plate
/// top: view 0 alone finds a plate too narrow and is refused by the others; they lend it their
/// plate, which its right end and the face's bottom edge confirm, and every view is measured
/// within the targets, view 0 with a warning saying so.
#[test]
fn a_view_whose_plate_end_is_hidden_is_measured_with_the_other_views_plate() {
    use repose_vision::measure_views;
    let spheres = heap();
    let o = tilted(8.0, 8);
    let (_, views) = photo::render_photos(&spheres, &o).unwrap();
    let mut images: Vec<(String, DynamicImage)> = views
        .iter()
        .map(|v| (v.name.clone(), v.photo.image.clone()))
        .collect();
    let opts = MeasureOptions::default();
    let before = measure_view(&images[0].1, &images[0].0, 0.0, &opts).expect("view 0 as rendered");
    let face = before.face.clone().expect("the face found");
    // backdrop-coloured paint over the face's left end, 30 px into the plate
    let mut rgb = images[0].1.to_rgb8();
    let (x0, x1) = (before.plate_left - 6.0, before.plate_left + 30.0);
    let (y0, y1) = (
        before.base_row + 1.0,
        before.base_row + face.height_px + 4.0,
    );
    let backdrop = *rgb.get_pixel((x0 - 10.0) as u32, y0 as u32);
    for y in y0 as u32..y1 as u32 {
        for x in x0 as u32..x1 as u32 {
            rgb.put_pixel(x, y, backdrop);
        }
    }
    images[0].1 = DynamicImage::ImageRgb8(rgb);
    let alone = measure_view(&images[0].1, &images[0].0, 0.0, &opts);
    if let Ok(a) = &alone {
        assert!(
            a.plate_right - a.plate_left < before.plate_right - before.plate_left - 20.0,
            "view 0 still finds the whole plate: the test shows nothing"
        );
    }
    let m = measure_views(&images, &opts);
    assert!(m.failures.is_empty(), "{:?}", m.failures);
    let lent = |v: &ViewMeasurement| v.warnings.iter().any(|w| w.contains("hides the plate top"));
    assert!(lent(&m.views[0]), "{:?}", m.views[0].warnings);
    eprintln!(
        "views measured with the others' plate: {:?}",
        (0..m.views.len())
            .filter(|&k| lent(&m.views[k]))
            .collect::<Vec<_>>()
    );
    assert!((m.views[0].plate_left - before.plate_left).abs() < 2.0);
    let cam = m.views[0]
        .camera
        .as_ref()
        .expect("the lent ellipse's camera");
    assert!(
        (cam.elevation_deg - 8.0).abs() < 1.0 && cam.corrected,
        "{cam:?}"
    );
    // the lent plate gives view 0 the angles its own plate gave before the paint
    let (v0, b0) = (&m.views[0], &before);
    assert_same_angles(
        "view 0 with the lent plate, against its own before the paint",
        v0,
        b0,
        0.15,
        0.15,
    );
    // (the tilt correction leaves this smooth cone's regression about 0.5° low in every view,
    // lent plate or not: a_tilted_camera_is_detected_reported_and_corrected)
    assert_close("plate end hidden, tilted 8°", &spheres, &m.views, 1.5, 0.6);
}

/// Clean silhouettes (dark on light, as backlit; and light on dark) stay within 0.1° of the
/// exact angles in every view.
#[test]
fn clean_and_inverted_renders_stay_within_a_tenth_of_a_degree() {
    let spheres = heap();
    let clean = RenderOptions::default(); // 10 px/mm, 8 views
    let inverted = RenderOptions {
        foreground_grey: 225,
        background_grey: 30,
        ..RenderOptions::default()
    };
    for (what, r) in [("clean", clean), ("light on dark", inverted)] {
        let got: Vec<ViewMeasurement> = render_views(&spheres, &r)
            .into_iter()
            .enumerate()
            .map(|(k, (name, img))| {
                measure_view(
                    &DynamicImage::ImageLuma8(img),
                    &name,
                    azimuth_deg(k, r.views),
                    &MeasureOptions::default(),
                )
                .unwrap()
            })
            .collect();
        assert_close(what, &spheres, &got, 0.1, 0.1);
    }
}

/// POV-Ray's image of the front-lit coke heap (an independent ray tracer: its own shading,
/// area-light sampling and anti-aliasing) measured within the targets.
#[test]
fn povray_photos_measure_within_the_targets() {
    if povray_missing("povray_photos_measure_within_the_targets") {
        return;
    }
    let spheres = heap();
    let got = povray_views(&spheres, &options("coke-front", 4.0, 2), &[0, 1]);
    assert_close("POV-Ray coke-front", &spheres, &got, 1.5, 0.5);
}

/// Whether a POV-Ray test must be skipped (visibly; a failure under REPOSE_REQUIRE_EXTERNAL=1).
fn povray_missing(test: &str) -> bool {
    !repose_testkit::require_program(test, &["povray"], "apt-get install -y povray")
}

/// Renders views `ks` of `o` with POV-Ray and measures them; panics naming a view that fails.
fn povray_views(spheres: &[Sphere], o: &PhotoOptions, ks: &[usize]) -> Vec<ViewMeasurement> {
    let lay = photo::layout(spheres, o);
    let q = PovQuality {
        antialias: 0.3,
        aa_depth: 2,
        light_grid: 3,
    };
    let dir = tempfile::tempdir().unwrap();
    ks.iter()
        .map(|&k| {
            let pov = dir.path().join(format!("view_{k:02}.pov"));
            let png = dir.path().join(format!("view_{k:02}.png"));
            std::fs::write(&pov, scene(spheres, o, k, &lay, &q)).unwrap();
            let out = std::process::Command::new("povray")
                .args(povray_args(&lay, &pov, &png, &q))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "povray failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let raw = image::open(&png).unwrap().to_rgb8();
            assert_eq!((raw.width(), raw.height()), (lay.width, lay.height));
            let dev = photo::post::develop_rendered(&raw, &o.sensor, k as u64);
            measure_view(
                &dev.image,
                &format!("pov {k}"),
                azimuth_deg(k, o.views),
                &MeasureOptions::default(),
            )
            .unwrap_or_else(|e| panic!("POV-Ray view {k}: {e}"))
        })
        .collect()
}

/// POV-Ray's backlit coke at 10 px/mm: under the light panel the lower halves of the bottom
/// grains are dark and smooth like the plate's face, a band ~1.5 mm above it that was taken
/// for the face top (the triangle read 2° low, silently). One view, to keep the suite fast.
#[test]
fn povray_backlit_at_10_px_per_mm_finds_the_plate_top_under_the_bottom_grains() {
    if povray_missing("povray_backlit_at_10_px_per_mm_finds_the_plate_top_under_the_bottom_grains")
    {
        return;
    }
    let spheres = heap();
    let got = povray_views(&spheres, &options("backlit", 10.0, 8), &[1]);
    let (reg, tri) = exact(&spheres, 1, 8);
    let v = &got[0];
    eprintln!(
        "backlit 10 px/mm view 1: regression {:.3} (exact {reg:.3}), triangle {:.3} (exact {tri:.3})",
        v.regression_deg.mean, v.triangle_deg
    );
    assert!((v.regression_deg.mean - reg).abs() <= 1.5 && (v.triangle_deg - tri).abs() <= 0.5);
}
