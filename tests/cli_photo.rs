//! `repose render --style photo|pov|camera-silhouette` and `repose measure` on photographs: a
//! tilted camera found and reported in the table and the JSON, the camera's own silhouettes,
//! `--debug-masks`, and overlays of views that could not be measured.
use assert_cmd::Command;
use image::GenericImageView;
use repose_vision::render::cone_of_spheres;
use repose_vision::synth::{generate, SynthParams};
use serde_json::Value;
use std::fmt::Write;
use std::path::Path;

fn repose() -> Command {
    Command::cargo_bin("repose").unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A LAMMPS dump of a 35° cone of 4 mm grains on the 120 mm plate (metres).
fn write_cone_dump(path: &Path) -> usize {
    let spheres = cone_of_spheres(35.0, 120.0, (0.002, 0.002), 6000, 5);
    let mut t = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n\
         -0.1 0.1\n-0.01 0.2\nITEM: ATOMS id type x y z radius\n",
        spheres.len()
    );
    for (i, p) in spheres.iter().enumerate() {
        let [x, y, z] = p.center;
        let _ = writeln!(t, "{} 1 {x} {y} {z} {}", i + 1, p.radius);
    }
    std::fs::write(path, t).unwrap();
    spheres.len()
}

/// `repose measure VIEWS --json ARGS`, which must succeed: its JSON and its stderr.
fn measure_json(views: &Path, args: &[&str]) -> (Value, String) {
    let out = repose()
        .args(["measure", s(views), "--json"])
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

/// The `render` arguments of `n` coke-front views of `style` at 5 px/mm by a camera 8° above
/// the plate top.
fn tilted_args(style: &str, n: usize) -> Vec<String> {
    let n = n.to_string();
    [
        "--style",
        style,
        "--preset",
        "coke-front",
        "--elevation-deg",
        "8",
        "--px-per-mm",
        "5",
        "--views",
        &n,
    ]
    .map(String::from)
    .to_vec()
}

/// `n` coke-front photos of `dump` at 5 px/mm by a camera 8° above the plate top, into `out`.
fn render_tilted(dump: &Path, out: &Path, n: usize) {
    render(dump, out, &tilted_args("photo", n));
}

/// `repose render DUMP ARGS --out OUT`, which must succeed.
fn render<S: AsRef<std::ffi::OsStr>>(dump: &Path, out: &Path, args: &[S]) {
    let r = repose()
        .args(["render", s(dump)])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

/// Photos by a camera 8° above the plate top: the elevation is found in every view, given in
/// the JSON and as a warning; `--debug-masks` writes one binary mask per view, heap white.
#[test]
fn tilted_photos_report_the_camera_and_debug_masks_are_written() {
    let tmp = tempfile::tempdir().unwrap();
    let dump = tmp.path().join("heap.dump");
    write_cone_dump(&dump);
    let views = tmp.path().join("views");
    render_tilted(&dump, &views, 2);
    let masks = tmp.path().join("masks");
    let (j, stderr) = measure_json(&views, &["--debug-masks", s(&masks)]);
    let v = j["views"].as_array().unwrap();
    assert_eq!(v.len(), 2);
    for view in v {
        let cam = &view["camera"];
        let e = cam["elevation_deg"].as_f64().unwrap();
        assert!((e - 8.0).abs() < 1.0, "elevation {e}");
        assert_eq!(cam["corrected"], Value::Bool(true));
        assert!(cam["regression_effect_deg"].as_f64().unwrap() < 0.0);
    }
    assert_eq!(
        stderr.matches("looks down on the plate top by").count(),
        2,
        "{stderr}"
    );
    for k in 0..2 {
        let photo = image::open(views.join(format!("view_{k:02}.png"))).unwrap();
        let mask = image::open(masks.join(format!("view_{k:02}_mask.png")))
            .unwrap()
            .to_luma8();
        assert_eq!(mask.dimensions(), photo.dimensions());
        assert!(mask.pixels().all(|p| p[0] == 0 || p[0] == 255));
        // air along the top row, heap (or plate) at the middle column just above the slab
        let (w, h) = mask.dimensions();
        assert!((0..w).all(|x| mask.get_pixel(x, 0)[0] == 0));
        let white = mask.pixels().filter(|p| p[0] == 255).count() as f64;
        assert!(white > 0.05 * (w * h) as f64, "mask nearly empty");
    }
    // without correction the table says the angles are as seen
    let out = repose()
        .args(["measure", s(&views), "--no-camera-correction"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("the angles are as seen"), "{stderr}");
}

/// Regression (mean of the flanks) and triangle angle of each view of a `--json` result.
fn view_angles(j: &Value) -> Vec<(f64, f64)> {
    j["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                v["regression_deg"]["mean"].as_f64().unwrap(),
                v["triangle_deg"].as_f64().unwrap(),
            )
        })
        .collect()
}

/// Each view's (regression, triangle) of `got` within the tolerances of `want`'s.
fn assert_views_agree(what: &str, got: &[(f64, f64)], want: &[(f64, f64)], reg: f64, tri: f64) {
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g.0 - w.0).abs() < reg && (g.1 - w.1).abs() < tri,
            "{what}, view {k}: regression {:.3} vs {:.3}, triangle {:.3} vs {:.3}",
            g.0,
            w.0,
            g.1,
            w.1
        );
    }
}

/// `--style camera-silhouette` draws what a photo set-up's camera sees by geometry alone. A
/// level orthographic camera's silhouettes (the photo renderer's ray tracer) measure as the
/// silhouette renderer's views of the same dump (`repose measure HEAP.dump`), view by view; the
/// photos of a camera 8° above the plate top measure as that camera's silhouettes, so what the
/// photos differ by from the level views is the camera's, not the image processing's.
#[test]
fn camera_silhouettes_separate_the_camera_from_the_image_processing() {
    let tmp = tempfile::tempdir().unwrap();
    let dump = tmp.path().join("heap.dump");
    write_cone_dump(&dump);
    let (truth, _) = measure_json(&dump, &[]);
    let level = tmp.path().join("level");
    render(
        &dump,
        &level,
        &[
            "--style",
            "camera-silhouette",
            "--orthographic",
            "--elevation-deg",
            "0",
            "--px-per-mm",
            "5",
        ],
    );
    let img = image::open(level.join("view_00.png")).unwrap();
    assert!(img.as_luma8().is_some(), "a grey image");
    let (lv, _) = measure_json(&level, &[]);
    let (t, l) = (view_angles(&truth), view_angles(&lv));
    assert_eq!(l.len(), 8);
    assert_views_agree("level camera silhouettes", &l, &t, 0.3, 0.15);
    // 8° above the plate top: photos and the same camera's silhouettes, 3 views
    let (photos, sil) = (tmp.path().join("photos"), tmp.path().join("sil"));
    render_tilted(&dump, &photos, 3);
    render(&dump, &sil, &tilted_args("camera-silhouette", 3));
    let (pj, _) = measure_json(&photos, &[]);
    let (sj, stderr) = measure_json(&sil, &[]);
    assert!(stderr.contains("grains of the far side"), "{stderr}");
    let (p, c) = (view_angles(&pj), view_angles(&sj));
    assert_eq!((p.len(), c.len()), (3, 3));
    assert_views_agree("photos 8° above", &p, &c, 0.5, 0.5);
}

/// Photos by a camera 8° above the plate top, the left end of view 0's plate face painted over
/// in the backdrop's colour (as a shaded end or grains over it hide it in a photo): view 0 alone
/// would be refused for its narrow plate; `repose measure` measures it again from its file with
/// the other views' plate, which its right end and face bottom confirm, says so on stderr and in
/// the JSON, writes its overlay, and fails no view.
#[test]
fn a_view_with_a_hidden_plate_end_is_measured_with_the_other_views_plate() {
    let tmp = tempfile::tempdir().unwrap();
    let dump = tmp.path().join("heap.dump");
    write_cone_dump(&dump);
    let views = tmp.path().join("views");
    render_tilted(&dump, &views, 8);
    let path = views.join("view_00.png");
    let img = repose_vision::load_image(&path).unwrap();
    let m = repose_vision::measure_view(&img, "view_00.png", 0.0, &Default::default()).unwrap();
    let face = m.face.expect("the face found");
    let mut rgb = img.to_rgb8();
    let (x0, x1) = (m.plate_left - 6.0, m.plate_left + 30.0);
    let (y0, y1) = (m.base_row + 1.0, m.base_row + face.height_px + 4.0);
    let backdrop = *rgb.get_pixel((x0 - 10.0) as u32, y0 as u32);
    for y in y0 as u32..y1 as u32 {
        for x in x0 as u32..x1 as u32 {
            rgb.put_pixel(x, y, backdrop);
        }
    }
    rgb.save(&path).unwrap();
    let overlays = tmp.path().join("overlays");
    let (j, stderr) = measure_json(&views, &["--overlay", s(&overlays)]);
    assert_eq!(j["failures"].as_array().unwrap().len(), 0, "{stderr}");
    assert_eq!(j["views"].as_array().unwrap().len(), 8);
    let lent = |w: &Value| w.as_str().unwrap().contains("hides the plate top");
    let w0 = j["views"][0]["warnings"].as_array().unwrap();
    assert!(w0.iter().any(lent), "{w0:?}");
    let left = j["views"][0]["plate_left"].as_f64().unwrap();
    assert!(
        (left - m.plate_left).abs() < 2.0,
        "plate left {left} against {}",
        m.plate_left
    );
    assert!(
        stderr.contains("view_00.png: the heap's toe hides the plate top"),
        "{stderr}"
    );
    assert!(!stderr.contains("error:"), "{stderr}");
    assert!(overlays.join("view_00_overlay.png").exists());
}

/// A folder with one good view and one without a plate: the bad one is named with its reason,
/// its overlay is written anyway (the photo with what was found drawn on it), and so is its mask.
#[test]
fn a_view_that_fails_still_gets_its_overlay_and_mask() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("views");
    std::fs::create_dir_all(&dir).unwrap();
    let p = SynthParams {
        width: 900,
        height: 620,
        px_per_mm: 6.0,
        plate_center_x: 450.0,
        base_row: 430.0,
        ..SynthParams::default()
    };
    let (good, _) = generate(&p);
    good.save(dir.join("view_00.png")).unwrap();
    // the same heap with the plate and pedestal painted over in the background grey
    let mut bad = good.to_rgb8();
    let bg = *bad.get_pixel(5, 5);
    for y in (p.base_row as u32 + 1)..bad.height() {
        for x in 0..bad.width() {
            bad.put_pixel(x, y, bg);
        }
    }
    bad.save(dir.join("view_01.png")).unwrap();
    let (overlays, masks) = (tmp.path().join("ov"), tmp.path().join("masks"));
    let out = repose()
        .args([
            "measure",
            s(&dir),
            "--overlay",
            s(&overlays),
            "--debug-masks",
            s(&masks),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("view_01.png: no plate found: "), "{stderr}");
    for k in 0..2 {
        let ov = image::open(overlays.join(format!("view_{k:02}_overlay.png"))).unwrap();
        assert_eq!(ov.dimensions(), good.dimensions());
    }
    // the failure overlay shows something on top of the photo (mask outline, reason)
    let ov = image::open(overlays.join("view_01_overlay.png"))
        .unwrap()
        .to_rgb8();
    let changed = ov
        .pixels()
        .zip(bad.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 500,
        "only {changed} pixels drawn on the failed view"
    );
    assert!(masks.join("view_01_mask.png").exists());
}

/// `--style pov` writes one POV-Ray scene per view with every grain in it.
#[test]
fn pov_style_writes_a_scene_per_view_with_every_grain() {
    let tmp = tempfile::tempdir().unwrap();
    let dump = tmp.path().join("heap.dump");
    let n = write_cone_dump(&dump);
    let out_dir = tmp.path().join("pov");
    let out = repose()
        .args(["render", s(&dump), "--style", "pov", "--preset", "backlit"])
        .args(["--px-per-mm", "4", "--views", "3", "--out", s(&out_dir)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 0..3 {
        let scene = std::fs::read_to_string(out_dir.join(format!("view_{k:02}.pov"))).unwrap();
        assert_eq!(scene.matches("\nsphere {").count(), n, "view {k}");
        assert!(scene.contains("camera"));
    }
    assert!(!out_dir.join("view_03.pov").exists());
}
