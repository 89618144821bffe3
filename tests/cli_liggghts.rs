//! `repose export-liggghts`: the deck it writes, its refusals, and the cross-check against
//! LIGGGHTS (run when `liggghts` is on PATH; a visible skip otherwise, a failure in CI).
use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

/// A small heap: 1200 grains of 4 mm in a 50 mm cylinder on a 60 mm plate, short phases.
const SMALL: &str = r#"
name = "small cross-check"
[geometry]
plate_diameter = 0.06
cylinder_diameter = 0.05
cylinder_height = 0.06
[particles]
count = 1200
[settle]
min_s = 0.15
max_s = 1.0
hold_s = 0.02
[rest]
min_s = 0.3
max_s = 2.0
hold_s = 0.05
"#;

fn write_case(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("case.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn repose() -> Command {
    Command::cargo_bin("repose").unwrap()
}

/// Whether a LIGGGHTS test must be skipped (visibly; a failure under REPOSE_REQUIRE_EXTERNAL=1).
fn liggghts_missing(test: &str) -> bool {
    !repose_testkit::require_program(
        test,
        &["liggghts", "mpirun"],
        "apt-get install -y liggghts openmpi-bin",
    )
}

#[test]
fn export_writes_a_complete_deck_and_refuses_to_overwrite_it() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), SMALL);
    let out = tmp.path().join("deck");
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .args([
            "--set",
            "contact.rolling=epsd",
            "--set",
            "lift.mode=speed",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("in.heap"));
    let deck = std::fs::read_to_string(out.join("in.heap")).unwrap();
    assert!(deck.contains("rolling_friction epsd"));
    assert!(deck.contains("particles_in_region 1200"));
    assert!(deck.contains("move/mesh mesh cyl linear 0. 0. 5e-3"));
    assert!(out.join("plate.stl").is_file() && out.join("cylinder.stl").is_file());
    // a second export into the same folder is refused, the first deck is untouched
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicate::str::contains("--overwrite"));
    assert_eq!(std::fs::read_to_string(out.join("in.heap")).unwrap(), deck);
}

#[test]
fn rolling_only_cdt_is_refused_naming_the_setting() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), SMALL);
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .args(["--set", "contact.cdt_normalise=\"rolling-only\""])
        .arg("--out")
        .arg(tmp.path().join("a"))
        .assert()
        .failure()
        .code(2)
        .stderr(
            predicate::str::contains("contact.cdt_normalise")
                .and(predicate::str::contains("--set contact.cdt_normalise=full")),
        );
    assert!(!tmp.path().join("a").join("in.heap").exists());
}

#[test]
fn continuous_sizes_are_refused_naming_the_setting_unless_discretised() {
    let tmp = tempfile::tempdir().unwrap();
    let text =
        format!("{SMALL}\n[particles.size]\nkind = \"uniform\"\nd_min = 0.003\nd_max = 0.005\n");
    let case = write_case(tmp.path(), &text);
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .arg("--out")
        .arg(tmp.path().join("a"))
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("particles.size")
                .and(predicate::str::contains("--discretise")),
        );
    assert!(!tmp.path().join("a").join("in.heap").exists());
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .args(["--discretise", "3", "--out"])
        .arg(tmp.path().join("b"))
        .assert()
        .success();
    let deck = std::fs::read_to_string(tmp.path().join("b").join("in.heap")).unwrap();
    assert!(deck.contains("particledistribution/discrete/numberbased"));
    assert_eq!(deck.matches("particletemplate/sphere").count(), 3);
}

#[test]
fn bad_packing_is_refused_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), SMALL);
    let bad = tmp.path().join("bed.dump");
    std::fs::write(&bad, "not a dump\n").unwrap();
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .arg("--from-packing")
        .arg(&bad)
        .arg("--out")
        .arg(tmp.path().join("d"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("bed.dump"));
    // a folder without a packing
    repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .arg("--from-packing")
        .arg(tmp.path())
        .arg("--out")
        .arg(tmp.path().join("e"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("settled.dump"));
}

/// Runs `--cross-check` on the small case and returns the parsed crosscheck.json.
fn cross_check(rolling: &str) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), SMALL);
    let out = tmp.path().join("cc");
    let ok = repose()
        .args(["export-liggghts", "--config"])
        .arg(&case)
        .args([
            "--set",
            &format!("contact.rolling={rolling}"),
            "--cross-check",
            "1",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    eprintln!("{}", String::from_utf8_lossy(&ok.get_output().stdout));
    serde_json::from_str(&std::fs::read_to_string(out.join("crosscheck.json")).unwrap()).unwrap()
}

/// From the same settled bed, repose and LIGGGHTS collapse the heap; both heaps are measured by
/// the same pipeline: grains on the plate within 3 %, triangle angle within 1.5°. On this small
/// heap (~5 grains high) the regression angle of one heap scatters by several degrees between
/// seeds in either code, so it is reported, not asserted (the 4 mm comparisons in README are
/// one-off runs with their commands).
fn assert_heaps_agree(rolling: &str, test: &str) {
    if liggghts_missing(test) {
        return;
    }
    let cc = cross_check(rolling);
    let f = |k: &str| cc[k].as_f64().unwrap();
    assert!(
        cc["repose"]["views_measured"].as_u64() == Some(8)
            && cc["liggghts"]["views_measured"].as_u64() == Some(8)
    );
    assert!(f("diff_on_plate_rel").abs() < 0.03, "{cc}");
    assert!(f("diff_triangle_deg").abs() < 1.5, "{cc}");
}

#[test]
fn cross_check_epsd_heaps_agree() {
    assert_heaps_agree("epsd", "cross_check_epsd_heaps_agree");
}

/// The default model: cdt with LIGGGHTS' normalisation in both codes.
#[test]
fn cross_check_cdt_heaps_agree() {
    assert_heaps_agree("cdt", "cross_check_cdt_heaps_agree");
}
