//! Helpers of the output tests (reports, tables, schemas, .npy): running repose, generated photo
//! sets, a real browser (headless Chromium) loading a report, JSON Schema validation.
#![allow(dead_code)] // each test file uses a part
use assert_cmd::cargo::cargo_bin;
use repose_vision::synth::{generate_set, SynthParams};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repose(args: &[&str]) -> Output {
    Command::new(cargo_bin("repose"))
        .args(args)
        .output()
        .unwrap()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `repose ARGS`, which must succeed.
pub fn ok(args: &[&str]) -> Output {
    let o = repose(args);
    assert!(
        o.status.success(),
        "repose {}: {}\n{}",
        args.join(" "),
        o.status,
        stderr(&o)
    );
    o
}

/// `repose ARGS`, which must fail with a message containing `why`.
pub fn refused(args: &[&str], why: &str) -> Output {
    let o = repose(args);
    assert!(!o.status.success(), "repose {} succeeded", args.join(" "));
    assert!(
        stderr(&o).contains(why),
        "expected {why:?} in:\n{}",
        stderr(&o)
    );
    o
}

/// Writes 8 generated photos (view_00.png …) of a heap of flank angle `angle` into `dir`;
/// returns the true mean regression angle.
pub fn photo_set(dir: &Path, angle: f64, seed: u64) -> f64 {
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
    std::fs::create_dir_all(dir).unwrap();
    let set = generate_set(&p, 8, seed);
    for (k, (img, _)) in set.iter().enumerate() {
        img.save(dir.join(format!("view_{k:02}.png"))).unwrap();
    }
    set.iter().map(|(_, t)| t.regression_mean_deg).sum::<f64>() / 8.0
}

/// The committed schema `schemas/<name>`.
pub fn schema(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("schemas")
        .join(name);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Fails with every violation if `value` does not follow `schemas/<name>`.
pub fn validate(name: &str, value: &Value) {
    let v = jsonschema::validator_for(&schema(name)).expect("a valid schema");
    let errors: Vec<String> = v
        .iter_errors(value)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{name}: {}", errors.join("\n"));
}

/// The rows of a CSV file as JSON objects: header → value, numbers as numbers, empty cells null.
pub fn csv_rows(path: &Path) -> Vec<Value> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let obj: serde_json::Map<String, Value> = head
                .iter()
                .zip(rec.iter())
                .map(|(h, v)| {
                    let val = if v.is_empty() {
                        Value::Null
                    } else if let Ok(n) = v.parse::<i64>() {
                        Value::from(n)
                    } else if let Ok(x) = v.parse::<f64>() {
                        Value::from(x)
                    } else {
                        Value::from(v)
                    };
                    (h.clone(), val)
                })
                .collect();
            Value::Object(obj)
        })
        .collect()
}

pub fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// What headless Chromium saw of a page.
pub struct PageCheck {
    /// The page's own count after load: pictures decoded / pictures (`data-images`).
    pub images: (usize, usize),
    /// Script and resource errors the page recorded (`data-errors`).
    pub errors: usize,
    /// Console messages Chromium logged (any level).
    pub console: Vec<String>,
    /// A screenshot of the top of the page.
    pub screenshot: image::RgbaImage,
}

/// Headless Chromium with a fresh profile, no network services, as root.
fn chromium(profile: &Path) -> Command {
    let mut c = Command::new("chromium");
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// Loads `html` from disk in headless Chromium (None where Chromium is missing, see the
/// testkit): the DOM after load (with the page's self-check), the console messages, and a
/// screenshot.
pub fn browse(test: &str, html: &Path) -> Option<PageCheck> {
    if !repose_testkit::require_program(test, &["chromium"], "apt-get install -y chromium") {
        return None;
    }
    let tmp = tempfile::tempdir().unwrap();
    let url = format!("file://{}", std::fs::canonicalize(html).unwrap().display());
    let out = chromium(&tmp.path().join("profile-dom"))
        .args([
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
        ])
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(out.status.success(), "chromium: {}", stderr(&out));
    let dom = String::from_utf8_lossy(&out.stdout).into_owned();
    let attr = |name: &str| -> String {
        let key = format!("{name}=\"");
        let at = dom.find(&key).unwrap_or_else(|| {
            panic!(
                "{name} not set on the page: its load handler did not run\n{}",
                &dom[..dom.len().min(400)]
            )
        });
        let rest = &dom[at + key.len()..];
        rest[..rest.find('"').unwrap()].to_string()
    };
    let (ok, total) = attr("data-images")
        .split_once('/')
        .map(|(a, b)| (a.parse().unwrap(), b.parse().unwrap()))
        .unwrap();
    let errors = attr("data-errors").parse().unwrap();
    let console = stderr(&out)
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .map(String::from)
        .collect();
    let shot = tmp.path().join("shot.png");
    let out = chromium(&tmp.path().join("profile-shot"))
        .arg("--window-size=1280,1600")
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(out.status.success(), "chromium: {}", stderr(&out));
    let screenshot = image::open(&shot).expect("a screenshot").to_rgba8();
    Some(PageCheck {
        images: (ok, total),
        errors,
        console,
        screenshot,
    })
}

/// Whether a screenshot shows a page with content: not one flat colour, some dark text and
/// some colour (the pictures).
pub fn shows_content(img: &image::RgbaImage) -> bool {
    let n = (img.width() * img.height()) as f64;
    let dark = img
        .pixels()
        .filter(|p| p[0] < 100 && p[1] < 100 && p[2] < 100)
        .count() as f64;
    let coloured = img
        .pixels()
        .filter(|p| {
            let (mx, mn) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
            mx - mn > 40
        })
        .count() as f64;
    dark / n > 0.005 && coloured / n > 0.002
}

/// The number of pictures a report file embeds (thumbnails and figures).
pub fn pictures_in(html: &Path) -> usize {
    std::fs::read_to_string(html)
        .unwrap()
        .matches("<img class=\"pic\" src=\"data:image/")
        .count()
}

/// Asserts that Chromium loaded the report cleanly: every picture decoded, no errors, no
/// console messages, a screenshot with content; returns the number of pictures.
pub fn assert_clean_page(test: &str, html: &Path) -> Option<usize> {
    let page = browse(test, html)?;
    let n = pictures_in(html);
    assert!(n > 0, "{}: no pictures", html.display());
    assert_eq!(
        page.images,
        (n, n),
        "{}: pictures decoded / on the page",
        html.display()
    );
    assert_eq!(page.errors, 0, "{}: errors on the page", html.display());
    assert!(page.console.is_empty(), "console: {:?}", page.console);
    assert!(
        shows_content(&page.screenshot),
        "{}: blank screenshot",
        html.display()
    );
    Some(n)
}

/// A run folder of tests/common's tiny case (one ParaView snapshot every 0.5 s), simulated now
/// with `extra` options.
pub fn tiny_run(dir: &Path, extra: &[&str]) -> PathBuf {
    let case = crate::common::tiny_case(dir, 0.5, 0.0);
    let out = dir.join("run");
    let mut args = vec!["simulate", "--config", s(&case), "--out", s(&out)];
    args.extend_from_slice(extra);
    ok(&args);
    out
}

/// NumPy loads the file with the shape and sum written (skipped, visibly, without numpy).
pub fn numpy_reads(path: &Path, shape: &[usize], dtype: &str, sum: f64) {
    // The first python3 with numpy: on PATH, else the system's (Debian's python3-numpy).
    let python = ["python3", "/usr/bin/python3"].into_iter().find(|p| {
        std::process::Command::new(p)
            .args(["-c", "import numpy"])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    if !repose_testkit::require(
        python.is_some(),
        "numpy_reads",
        "python3 with numpy",
        "apt-get install -y python3-numpy (or pip install numpy)",
    ) {
        return;
    }
    let script = format!(
        "import numpy as np; a = np.load({:?}); print(a.dtype, ','.join(map(str, a.shape)), repr(float(np.nansum(a.astype('float64')))))",
        path.display().to_string()
    );
    let o = std::process::Command::new(python.unwrap())
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let f: Vec<&str> = out.split_whitespace().collect();
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    assert_eq!(f[..2], [dtype, &dims.join(",")], "{}", path.display());
    let got: f64 = f[2].parse().unwrap();
    assert!(
        (got - sum).abs() < 1e-3 * sum.abs().max(1.0),
        "{got} vs {sum}"
    );
}
