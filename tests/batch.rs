//! `repose measure --batch ROOT`: one heap per subfolder, heaps.csv and views.csv with the same
//! numbers and names as the JSON of `repose measure SUBFOLDER --json`, rows valid against the
//! committed schemas, heaps that cannot be measured kept as rows with their reason, exit codes,
//! and the batch's report in headless Chromium.
mod common;
mod support;

use support::*;

#[test]
fn a_batch_gives_one_row_per_heap_and_per_view_with_the_json_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("lab");
    photo_set(&root.join("heap01"), 33.0, 5);
    photo_set(&root.join("heap02"), 38.0, 6);
    // a heap whose only view is broken, and an empty folder
    std::fs::create_dir_all(root.join("heap03")).unwrap();
    std::fs::write(root.join("heap03/view_00.png"), b"not a png").unwrap();
    std::fs::create_dir_all(root.join("heap04")).unwrap();
    let page = dir.path().join("batch.html");
    let o = repose(&["measure", "--batch", s(&root), "--report", s(&page)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("[4/4] heap04: not measured"),
        "{}",
        stderr(&o)
    );
    let heaps = csv_rows(&root.join("heaps.csv"));
    let views = csv_rows(&root.join("views.csv"));
    for h in &heaps {
        validate("heaps-row.schema.json", h);
    }
    for v in &views {
        validate("views-row.schema.json", v);
    }
    let names: Vec<&str> = heaps.iter().map(|h| h["heap"].as_str().unwrap()).collect();
    assert_eq!(names, ["heap01", "heap02", "heap03", "heap04"]);
    assert_eq!(views.len(), 8 + 8 + 1);
    // the numbers are those of `repose measure heap02 --json`, to the last digit
    let j: serde_json::Value =
        serde_json::from_slice(&ok(&["measure", s(&root.join("heap02")), "--json"]).stdout)
            .unwrap();
    let sm = &j["summary"];
    let h = &heaps[1];
    assert_eq!(h["views"], sm["views"]);
    assert_eq!(h["failures"], 0);
    for (col, path) in [
        ("regression_deg_mean", ["regression_deg", "mean"]),
        ("regression_deg_std", ["regression_deg", "std"]),
        ("triangle_deg_mean", ["triangle_deg", "mean"]),
        ("triangle_deg_std", ["triangle_deg", "std"]),
        ("height_mm_mean", ["height_mm", "mean"]),
    ] {
        assert_eq!(h[col].as_f64(), sm[path[0]][path[1]].as_f64(), "{col}");
    }
    let v3 = &views[8 + 3];
    let jv = &j["views"][3];
    assert_eq!(v3["heap"], "heap02");
    assert_eq!(v3["image"], "view_03.png");
    for col in [
        "triangle_deg",
        "height_mm",
        "area_mm2",
        "base_row",
        "azimuth_deg",
    ] {
        assert_eq!(v3[col].as_f64(), jv[col].as_f64(), "{col}");
    }
    assert_eq!(
        v3["regression_deg_left"].as_f64(),
        jv["regression_deg"]["left"].as_f64()
    );
    // honest 95 % intervals: the heap's over its views, each view's from its flank fits
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    assert_eq!(
        [
            f(h, "regression_ci95_deg_low"),
            f(h, "regression_ci95_deg_high")
        ],
        [
            sm["intervals"]["regression_ci95_deg"][0].as_f64().unwrap(),
            sm["intervals"]["regression_ci95_deg"][1].as_f64().unwrap()
        ]
    );
    assert!(f(h, "regression_ci95_deg_low") < f(h, "regression_deg_mean"));
    assert!(f(h, "triangle_ci95_deg_high") > f(h, "triangle_deg_mean"));
    for v in &views[..16] {
        let m = f(v, "regression_deg_mean");
        assert!(
            f(v, "regression_ci95_deg_low") < m && m < f(v, "regression_ci95_deg_high"),
            "{v}"
        );
        assert!(
            f(v, "left_angle_se_deg") > 0.0 && f(v, "right_r_squared") > 0.9,
            "{v}"
        );
    }
    // the steeper heap measures steeper
    assert!(heaps[1]["regression_deg_mean"].as_f64() > heaps[0]["regression_deg_mean"].as_f64());
    // the broken view and the empty folder are rows that say why
    assert_eq!(
        (heaps[2]["views"].as_u64(), heaps[2]["failures"].as_u64()),
        (Some(0), Some(1))
    );
    assert!(
        views[16]["error"].as_str().unwrap().contains("view_00.png")
            || !views[16]["error"].is_null()
    );
    assert!(
        heaps[3]["error"].as_str().unwrap().contains("no images"),
        "{}",
        heaps[3]
    );
    assert!(heaps[3]["regression_deg_mean"].is_null());
    // the report: the heaps table and both measured heaps' overlays and summary plots
    assert_eq!(pictures_in(&page), 2 * 9);
    assert_clean_page(
        "a_batch_gives_one_row_per_heap_and_per_view_with_the_json_numbers",
        &page,
    );
}

#[test]
fn a_batch_without_subfolders_or_measurable_heaps_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = repose(&["measure", "--batch", s(dir.path())]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no subfolders"), "{}", stderr(&o));
    std::fs::create_dir_all(dir.path().join("a")).unwrap();
    let o = repose(&["measure", "--batch", s(dir.path())]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(csv_rows(&dir.path().join("heaps.csv")).len(), 1);
    let o = repose(&["measure", "--batch", s(dir.path()), s(dir.path())]);
    assert_eq!(o.status.code(), Some(2), "inputs and --batch conflict");
}
