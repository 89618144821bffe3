//! A real sweep of the tiny case against a reference photo set (`--reference`), over three axes:
//! the silhouette columns of sweep.csv (the point run with the reference's own parameters
//! matches it exactly: same case and seed, same heap), one heat map per slice of the third axis,
//! the grids as .npy files (read back, and by NumPy), the table rows against the committed
//! schema, and the sweep's report in headless Chromium.
mod common;
mod support;

use ndarray::{ArrayD, Ix1};
use support::*;

#[test]
fn a_three_axis_sweep_against_reference_photos() {
    let dir = tempfile::tempdir().unwrap();
    // The reference "photos": the views of the tiny case itself (μs 0.6, μr 0.3, e 0.1).
    let reference = tiny_run(dir.path(), &[]).join("views");
    let case = common::tiny_case(dir.path(), 0.0, 0.0);
    let out = dir.path().join("sweep");
    ok(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.3,0.6",
        "--grid",
        "mu_r=0.3",
        "--grid",
        "e=0.1,0.5",
        "--out",
        s(&out),
        "--reference",
        s(&reference),
        "--target",
        "30",
    ]);
    let rows = csv_rows(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        validate("sweep-row.schema.json", r);
    }
    let rmse = |r: &serde_json::Value| r["silhouette_rmse"].as_f64().unwrap();
    let iou = |r: &serde_json::Value| r["silhouette_iou"].as_f64().unwrap();
    // point 2 is (0.6, 0.3, 0.1): the reference heap, bit for bit
    assert_eq!(
        (rows[2]["mu_s"].as_f64(), rows[2]["restitution"].as_f64()),
        (Some(0.6), Some(0.1))
    );
    assert_eq!((rmse(&rows[2]), iou(&rows[2])), (0.0, 1.0));
    for k in [0, 1, 3] {
        assert!(rmse(&rows[k]) > 0.01 && iou(&rows[k]) < 0.99, "{}", rows[k]);
    }
    // one heat map per method and per value of the third axis
    for m in ["regression", "triangle", "silhouette_rmse"] {
        for e in ["0.1", "0.5"] {
            let p = out.join(format!("heatmap_{m}_restitution={e}.png"));
            assert!(image::open(&p).is_ok(), "{}", p.display());
        }
    }
    // the grids: shape (2, 1, 2), element [i, j, k] is the point at those axis values
    let g: ArrayD<f64> = ndarray_npy::read_npy(out.join("sweep_silhouette_rmse.npy")).unwrap();
    assert_eq!(g.shape(), [2, 1, 2]);
    let tri: ArrayD<f64> = ndarray_npy::read_npy(out.join("sweep_triangle_deg.npy")).unwrap();
    let e: ndarray::Array<f64, Ix1> =
        ndarray_npy::read_npy(out.join("sweep_axis2_restitution.npy")).unwrap();
    assert_eq!(e.to_vec(), [0.1, 0.5]);
    for (idx, r) in [[0, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 1]]
        .iter()
        .zip(&rows)
    {
        // sweep.csv rounds to 5 decimals, the .npy keeps every digit
        assert!(
            (g[&idx[..]] - rmse(r)).abs() <= 5e-6,
            "{} vs {}",
            g[&idx[..]],
            rmse(r)
        );
        let t = r["triangle_deg"].as_f64().unwrap();
        assert!((tri[&idx[..]] - t).abs() < 1e-4, "{} vs {t}", tri[&idx[..]]);
    }
    let sum: f64 = rows.iter().map(rmse).sum();
    numpy_reads(
        &out.join("sweep_silhouette_rmse.npy"),
        &[2, 1, 2],
        "float64",
        sum,
    );
    // the report of the sweep folder
    ok(&["report", s(&out)]);
    let html = out.join("report.html");
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(
        text.contains("heatmap_silhouette_rmse_restitution=0.5.png")
            && text.contains("silhouette_rmse")
    );
    assert_eq!(pictures_in(&html), 6);
    assert_clean_page("a_three_axis_sweep_against_reference_photos", &html);
}
