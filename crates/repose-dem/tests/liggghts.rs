//! Runs exported LIGGGHTS decks to the end and imports their dumps (issue 5). Each test is skipped,
//! with a note on stderr, when `liggghts` is not on PATH (CI installs Debian's package).
use repose_dem::case::Case;
use repose_dem::dump::read_dump;
use repose_dem::liggghts::{export_deck, liggghts_available, run_deck, write_deck, ExportOptions, Packing};

/// A small cylinder-lift case: a few hundred 4 mm grains in a 40 mm cylinder on a 50 mm plate,
/// short settle and rest phases (dt = 0.15 T_R, the default).
pub const SMALL_CASE: &str = r#"
name = "small liggghts check"
[geometry]
plate_diameter = 0.05
cylinder_diameter = 0.04
cylinder_height = 0.04
[particles]
count = 300
[settle]
min_s = 0.1
max_s = 0.6
hold_s = 0.02
[rest]
min_s = 0.2
max_s = 1.5
hold_s = 0.05
"#;

fn skip() -> bool {
    if liggghts_available() {
        return false;
    }
    eprintln!("note: `liggghts` is not on PATH; skipping (apt-get install -y liggghts openmpi-bin)");
    true
}

/// A scratch folder, removed when dropped; kept (and its path printed) when `REPOSE_KEEP_DECKS`
/// is set, for debugging a deck by hand.
struct Scratch(#[allow(dead_code)] Option<tempfile::TempDir>, std::path::PathBuf);

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        if std::env::var_os("REPOSE_KEEP_DECKS").is_some() {
            let p = dir.into_path();
            eprintln!("deck folder kept: {}", p.display());
            Scratch(None, p)
        } else {
            let p = dir.path().to_path_buf();
            Scratch(Some(dir), p)
        }
    }

    fn path(&self) -> &std::path::Path {
        &self.1
    }
}

fn small(sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Case::from_toml_str(SMALL_CASE, "small", &sets, false).unwrap()
}

#[test]
fn exported_deck_runs_to_the_end_and_its_heap_imports() {
    if skip() {
        return;
    }
    let case = small(&[]);
    let dir = Scratch::new();
    let deck = export_deck(&case, &ExportOptions::default()).unwrap();
    write_deck(&deck, dir.path(), false).unwrap();
    let log = run_deck(dir.path(), 2).unwrap();
    assert_eq!(log.get("inserted", "atoms"), Some("300"), "LIGGGHTS inserted fewer grains");
    let on_plate: usize = log.get("final", "on_plate").unwrap().parse().unwrap();
    let heap = read_dump(&dir.path().join("heap.dump")).unwrap();
    assert_eq!(heap.atoms.len(), on_plate);
    // some grains slid off the 50 mm plate, most stayed; all rest on or above the plate
    assert!(on_plate > 150 && on_plate <= 300, "{on_plate} grains on the plate");
    for a in &heap.atoms {
        assert!(a.x[2] > 0.0 && (a.radius - 0.002).abs() < 1e-12);
        assert!(a.x[0].hypot(a.x[1]) < 0.025 + 0.002, "grain {} off the plate at {:?}", a.id, a.x);
    }
    // the settled bed stood inside the cylinder
    let settled = read_dump(&dir.path().join("settled.dump")).unwrap();
    assert_eq!(settled.atoms.len(), 300);
    assert!(settled.atoms.iter().all(|a| a.x[0].hypot(a.x[1]) + a.radius < 0.02 + 1e-4));
    let rate = log.throughput();
    eprintln!(
        "LIGGGHTS small case: {} steps, {:.2} s loop time, {:.3} M particle-steps/s at np {}",
        log.steps,
        log.loop_seconds,
        rate / 1e6,
        log.procs
    );
    assert!(rate > 0.0);
}

#[test]
fn deck_restarts_from_a_given_packing_and_lifts_at_speed() {
    if skip() {
        return;
    }
    // settle once with LIGGGHTS, then start a lift-at-speed deck from that bed
    let case = small(&["particles.count=200", "rest.max_s=0.3", "rest.min_s=0.1"]);
    let first = Scratch::new();
    write_deck(&export_deck(&case, &ExportOptions::default()).unwrap(), first.path(), false).unwrap();
    run_deck(first.path(), 1).unwrap();
    let bed_path = first.path().join("settled.dump");
    let bed = read_dump(&bed_path).unwrap();
    let top = bed.atoms.iter().map(|a| a.x[2] + a.radius).fold(0.0, f64::max);

    let lift = small(&["lift.mode=speed", "lift.speed=0.2", "rest.max_s=0.3", "rest.min_s=0.1"]);
    let opts = ExportOptions { discretise: None, packing: Some(Packing { dump: bed.clone(), source: bed_path }) };
    let deck = export_deck(&lift, &opts).unwrap();
    let dir = Scratch::new();
    write_deck(&deck, dir.path(), false).unwrap();
    // an existing deck is not overwritten by accident
    assert!(write_deck(&deck, dir.path(), false).is_err());
    let log = run_deck(dir.path(), 1).unwrap();
    let edge: f64 = log.get("lift", "edge").unwrap().parse().unwrap();
    assert!(edge >= top - 0.004 && edge < top + 0.02, "lift stopped at {edge} m, bed top {top} m");
    let heap = read_dump(&dir.path().join("heap.dump")).unwrap();
    assert!(!heap.atoms.is_empty() && heap.atoms.len() <= bed.atoms.len());
    // the ids are the packing's ids
    let ids: std::collections::HashSet<u64> = bed.atoms.iter().map(|a| a.id).collect();
    assert!(heap.atoms.iter().all(|a| ids.contains(&a.id)));
}
