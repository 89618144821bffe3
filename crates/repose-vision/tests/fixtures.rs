//! The fixture sets written by `cargo run --example gen_fixtures` (fixtures/ at the workspace
//! root) measure to their truth.json.
use repose_vision::{load_image, measure_views, MeasureOptions};
use std::path::Path;

fn check_set(name: &str, mean_tol: f64, flank_tol: f64, tri_tol: f64) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name);
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let entries = truth["views"].as_array().unwrap();
    assert_eq!(entries.len(), 8);
    let views: Vec<(String, image::DynamicImage)> = entries
        .iter()
        .map(|e| {
            let file = e[0].as_str().unwrap().to_string();
            let img = load_image(&dir.join(&file)).unwrap();
            (file, img)
        })
        .collect();
    let m = measure_views(&views, &MeasureOptions::default());
    assert!(m.failures.is_empty(), "{name}: {:?}", m.failures);
    for (v, e) in m.views.iter().zip(entries) {
        let t = &e[1];
        let dl = v.regression_deg.left - t["left_deg"].as_f64().unwrap();
        let dr = v.regression_deg.right - t["right_deg"].as_f64().unwrap();
        assert!(
            dl.abs() < flank_tol && dr.abs() < flank_tol,
            "{name}/{}: flanks off by {dl:.3}°, {dr:.3}°",
            v.image
        );
    }
    let s = m.summary.unwrap();
    let dm = s.regression_deg.mean - truth["regression_mean_deg"].as_f64().unwrap();
    let dt = s.triangle_deg.mean - truth["triangle_mean_deg"].as_f64().unwrap();
    eprintln!("{name}: regression mean off by {dm:+.3}°, triangle mean by {dt:+.3}°");
    assert!(
        dm.abs() < mean_tol,
        "{name}: regression mean off by {dm:.3}°"
    );
    assert!(dt.abs() < tri_tol, "{name}: triangle mean off by {dt:.3}°");
}

#[test]
fn photo_like_set() {
    check_set("photo_like", 0.2, 0.5, 0.3);
}

#[test]
fn inverted_set() {
    check_set("inverted", 0.2, 0.5, 0.3);
}

#[test]
fn coarse_3px_set() {
    check_set("coarse_3px", 0.3, 0.6, 0.4);
}
