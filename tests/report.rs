//! `repose report` and the `--report` options end to end, checked in a real browser: headless
//! Chromium loads each page from disk, every picture decodes, there are no errors or console
//! messages, and a screenshot shows content. The outputs read on the way are validated against
//! the committed JSON Schemas, and the comparison's .npy maps are read back (and by NumPy where
//! python3 has it).
mod common;
mod support;

use ndarray::Array2;
use support::*;

#[test]
fn the_browser_check_catches_a_broken_picture_and_a_script_error() {
    // A real report, then one picture corrupted and a failing script added: the same check
    // that passes the reports below must fail here.
    let dir = tempfile::tempdir().unwrap();
    let photos = dir.path().join("heap");
    photo_set(&photos, 36.0, 1);
    ok(&[
        "report",
        s(&photos),
        "--out",
        s(&dir.path().join("good.html")),
    ]);
    let good = std::fs::read_to_string(dir.path().join("good.html")).unwrap();
    let marker = "<img class=\"pic\" src=\"data:image/png;base64,";
    let at = good.find(marker).unwrap() + marker.len();
    let mut bad = good.clone();
    bad.replace_range(at..at + 40, "bm90IGEgcGljdHVyZSBhdCBhbGwsIG5vdCBhdCBh");
    let bad = bad.replace("</body>", "<script>noSuchFunction();</script></body>");
    let path = dir.path().join("bad.html");
    std::fs::write(&path, bad).unwrap();
    let Some(page) = browse(
        "the_browser_check_catches_a_broken_picture_and_a_script_error",
        &path,
    ) else {
        return;
    };
    let n = pictures_in(&path);
    assert_eq!(page.images, (n - 1, n), "one picture must fail to decode");
    assert!(
        page.errors >= 2,
        "the broken picture and the script: {}",
        page.errors
    );
    assert!(
        page.console.iter().any(|l| l.contains("noSuchFunction")),
        "{:?}",
        page.console
    );
}

#[test]
fn a_run_report_shows_the_run_and_loads_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let run = tiny_run(dir.path(), &["--report"]);
    let html = run.join("report.html");
    let text = std::fs::read_to_string(&html).unwrap();
    let r = read_json(&run.join("run.json"));
    validate("run.schema.json", &r);
    // and the committed run.json of the full 1-13 mm case
    validate(
        "run.schema.json",
        &read_json(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("benches/results/coke-psd-full/run.json"),
        ),
    );
    validate(
        "measurement.schema.json",
        &read_json(&run.join("measurement.json")),
    );
    for want in [
        "Final heap: overlays",
        "Angle history",
        "Case (fully resolved)",
        "95 % interval of the mean",
        &format!("{} on the plate", r["particles_on_plate"]),
    ] {
        assert!(text.contains(want), "report lacks {want:?}");
    }
    assert!(!text.contains("src=\"http") && !text.contains("src=\"file"));
    // 8 overlays, the summary plot and the angle history
    assert_eq!(pictures_in(&html), 10);
    assert_clean_page("a_run_report_shows_the_run_and_loads_cleanly", &html);
    // the ParaView series has the walls next to the grains
    let pvd = std::fs::read_to_string(run.join("vtk/heap.pvd")).unwrap();
    assert!(
        pvd.contains("part=\"1\" file=\"heap_walls_000000.vtu\""),
        "{pvd}"
    );
    // `repose report RUN` writes the same page
    let again = dir.path().join("again.html");
    ok(&["report", s(&run), "--out", s(&again)]);
    assert_eq!(pictures_in(&again), 10);
}

/// Reads a .npy map.
fn npy(path: &std::path::Path) -> Array2<f32> {
    ndarray_npy::read_npy(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn photo_measure_and_comparison_reports_load_cleanly_with_npy_maps() {
    let t = "photo_measure_and_comparison_reports_load_cleanly_with_npy_maps";
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    photo_set(&a, 34.0, 3);
    photo_set(&b, 39.0, 4);
    // a folder of photos, measured now
    let page = dir.path().join("a.html");
    ok(&["report", s(&a), "--out", s(&page)]);
    assert_eq!(pictures_in(&page), 9, "8 overlays and the summary plot");
    assert_clean_page(t, &page);
    // measure --report: the same page from the measurement just made, with the JSON on stdout
    let page_m = dir.path().join("m.html");
    let o = ok(&["measure", s(&b), "--json", "--report", s(&page_m)]);
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    validate("measurement.schema.json", &m);
    assert_eq!(pictures_in(&page_m), 9);
    let mean = m["summary"]["regression_deg"]["mean"].as_f64().unwrap();
    assert!(std::fs::read_to_string(&page_m)
        .unwrap()
        .contains(&format!("{mean:.2}°")));
    // a comparison folder: compare.json, the maps as .npy, each side's measurement and overlays
    let cmp = dir.path().join("cmp");
    ok(&["compare", s(&a), s(&b), "--out", s(&cmp)]);
    let c = read_json(&cmp.join("compare.json"));
    validate("compare.schema.json", &c);
    let (ma, mb, diff) = (
        npy(&cmp.join("map_a.npy")),
        npy(&cmp.join("map_b.npy")),
        npy(&cmp.join("map_diff.npy")),
    );
    let shape = (
        c["map"]["rows"].as_u64().unwrap() as usize,
        c["map"]["cols"].as_u64().unwrap() as usize,
    );
    assert_eq!((ma.dim(), mb.dim(), diff.dim()), (shape, shape, shape));
    assert!(ma.iter().all(|&v| (0.0..=1.0).contains(&v)));
    assert_eq!(diff, &mb - &ma);
    // the RMSE of compare.json is the RMSE of the .npy difference
    let rmse = (diff.iter().map(|&d| (d as f64).powi(2)).sum::<f64>() / diff.len() as f64).sqrt();
    assert!((rmse - c["map"]["rmse"].as_f64().unwrap()).abs() < 1e-9);
    // the steeper heap B covers more cells; the map area is the measured area
    let cell = c["map"]["cell_mm"].as_f64().unwrap();
    let area_a: f64 = ma.iter().map(|&v| v as f64).sum::<f64>() * cell * cell;
    let ma_json = read_json(&cmp.join("measurement_a.json"));
    let measured = ma_json["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["area_mm2"].as_f64().unwrap())
        .sum::<f64>()
        / 8.0;
    assert!(
        (area_a / measured - 1.0).abs() < 0.02,
        "{area_a} vs {measured}"
    );
    assert!(mb.sum() > ma.sum());
    numpy_reads(
        &cmp.join("map_diff.npy"),
        &[shape.0, shape.1],
        "float32",
        diff.sum() as f64,
    );
    let page_c = dir.path().join("c.html");
    ok(&["report", s(&cmp), "--out", s(&page_c)]);
    assert_eq!(
        pictures_in(&page_c),
        1 + 2 * 9,
        "the map picture and each side's"
    );
    assert_clean_page(t, &page_c);
}
