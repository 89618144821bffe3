//! Runs exported LIGGGHTS decks to the end and imports their dumps. Each test is skipped, with a
//! `SKIPPED` line on stderr, when `liggghts` or `mpirun` is not on PATH, and fails instead under
//! `REPOSE_REQUIRE_EXTERNAL=1` (CI installs Debian's packages and sets it).
use repose_dem::case::Case;
use repose_dem::dump::read_dump;
use repose_dem::liggghts::{export_deck, run_deck, write_deck, ExportOptions, Packing};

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

/// Whether a LIGGGHTS test must be skipped (visibly; a failure under REPOSE_REQUIRE_EXTERNAL=1).
fn skip(test: &str) -> bool {
    !repose_testkit::require_program(
        test,
        &["liggghts", "mpirun"],
        "apt-get install -y liggghts openmpi-bin",
    )
}

/// A scratch folder, removed when dropped; kept (and its path printed) when `REPOSE_KEEP_DECKS`
/// is set, for debugging a deck by hand.
struct Scratch(
    #[allow(dead_code)] Option<tempfile::TempDir>,
    std::path::PathBuf,
);

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        if std::env::var_os("REPOSE_KEEP_DECKS").is_some() {
            let p = dir.keep();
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
    if skip("exported_deck_runs_to_the_end_and_its_heap_imports") {
        return;
    }
    let case = small(&[]);
    let dir = Scratch::new();
    let deck = export_deck(&case, &ExportOptions::default()).unwrap();
    write_deck(&deck, dir.path(), false).unwrap();
    let log = run_deck(dir.path(), 2).unwrap();
    assert_eq!(
        log.get("inserted", "atoms"),
        Some("300"),
        "LIGGGHTS inserted fewer grains"
    );
    let on_plate: usize = log.get("final", "on_plate").unwrap().parse().unwrap();
    let heap = read_dump(&dir.path().join("heap.dump")).unwrap();
    assert_eq!(heap.atoms.len(), on_plate);
    // some grains slid off the 50 mm plate, most stayed; all rest on or above the plate
    assert!(
        on_plate > 150 && on_plate <= 300,
        "{on_plate} grains on the plate"
    );
    for a in &heap.atoms {
        assert!(a.x[2] > 0.0 && (a.radius - 0.002).abs() < 1e-12);
        assert!(
            a.x[0].hypot(a.x[1]) < 0.025 + 0.002,
            "grain {} off the plate at {:?}",
            a.id,
            a.x
        );
    }
    // the settled bed stood inside the cylinder
    let settled = read_dump(&dir.path().join("settled.dump")).unwrap();
    assert_eq!(settled.atoms.len(), 300);
    assert!(settled
        .atoms
        .iter()
        .all(|a| a.x[0].hypot(a.x[1]) + a.radius < 0.02 + 1e-4));
    let rate = log.throughput();
    eprintln!(
        "LIGGGHTS small case: {} steps, {:.2} s loop time, {:.3} M particle-steps/s at np {}",
        log.steps,
        log.loop_seconds,
        rate / 1e6,
        log.procs
    );
    // the log parser sums the steps of every run: they make up the simulated time the deck printed
    // at the end of its run to rest (the final dump is a `run 0`), on the ranks it was given
    let t_end: f64 = log.get("rest", "t").unwrap().parse().unwrap();
    assert!(
        (log.steps as f64 * case.dt() - t_end).abs() < 0.5 * case.dt(),
        "{} steps of {} s against t = {t_end} s",
        log.steps,
        case.dt()
    );
    assert_eq!(log.procs, 2);
}

#[test]
fn deck_restarts_from_a_given_packing_and_lifts_at_speed() {
    if skip("deck_restarts_from_a_given_packing_and_lifts_at_speed") {
        return;
    }
    // settle once with LIGGGHTS, then start a lift-at-speed deck from that bed
    let case = small(&["particles.count=200", "rest.max_s=0.3", "rest.min_s=0.1"]);
    let first = Scratch::new();
    write_deck(
        &export_deck(&case, &ExportOptions::default()).unwrap(),
        first.path(),
        false,
    )
    .unwrap();
    run_deck(first.path(), 1).unwrap();
    let bed_path = first.path().join("settled.dump");
    let bed = read_dump(&bed_path).unwrap();
    let top = bed
        .atoms
        .iter()
        .map(|a| a.x[2] + a.radius)
        .fold(0.0, f64::max);

    let lift = small(&[
        "lift.mode=speed",
        "lift.speed=0.2",
        "rest.max_s=0.3",
        "rest.min_s=0.1",
    ]);
    let opts = ExportOptions {
        discretise: None,
        packing: Some(Packing {
            dump: bed.clone(),
            source: bed_path,
        }),
    };
    let deck = export_deck(&lift, &opts).unwrap();
    let dir = Scratch::new();
    write_deck(&deck, dir.path(), false).unwrap();
    // an existing deck is not overwritten by accident
    assert!(write_deck(&deck, dir.path(), false).is_err());
    let log = run_deck(dir.path(), 1).unwrap();
    let edge: f64 = log.get("lift", "edge").unwrap().parse().unwrap();
    assert!(
        edge >= top - 0.004 && edge < top + 0.02,
        "lift stopped at {edge} m, bed top {top} m"
    );
    let heap = read_dump(&dir.path().join("heap.dump")).unwrap();
    assert!(!heap.atoms.is_empty() && heap.atoms.len() <= bed.atoms.len());
    // the ids are the packing's ids
    let ids: std::collections::HashSet<u64> = bed.atoms.iter().map(|a| a.id).collect();
    assert!(heap.atoms.iter().all(|a| ids.contains(&a.id)));
}

/// The wide-plate case of the micro tests and the dump holding `atoms`.
fn micro_case(
    sets: &[&str],
    atoms: Vec<repose_dem::dump::DumpAtom>,
) -> (Case, repose_dem::dump::DumpData) {
    let mut all = vec![
        "geometry.plate_diameter=0.5",
        "geometry.cylinder_diameter=0.45",
        "rest.min_s=0.3",
        "rest.max_s=0.3",
    ];
    all.extend_from_slice(sets);
    let dump = repose_dem::dump::DumpData {
        timestep: 0,
        box_bounds: [[0.0; 2]; 3],
        columns: vec![],
        atoms,
    };
    (small(&all), dump)
}

/// repose alone on the micro case: the atoms at the end, sorted by id (the first grain spins about
/// z at `spin_z` rad/s).
fn repose_from(
    case: &Case,
    dump: &repose_dem::dump::DumpData,
    spin_z: f64,
) -> Vec<repose_dem::dump::DumpAtom> {
    use repose_dem::scenario::Control;
    let mut sc = repose_dem::liggghts::scenario_from_packing(case.clone(), dump).unwrap();
    let k0 = sc.sim.index_of(dump.atoms[0].id).unwrap();
    sc.sim.particles.omega[k0] = glam::DVec3::new(0.0, 0.0, spin_z);
    sc.advance(|_| Control::Continue).unwrap();
    let p = &sc.sim.particles;
    let mut v: Vec<_> = (0..p.len())
        .map(|k| repose_dem::dump::DumpAtom {
            id: p.id[k],
            kind: 1,
            x: p.x[k].to_array(),
            v: Some(p.v[k].to_array()),
            radius: p.radius[k],
        })
        .collect();
    v.sort_by_key(|a| a.id);
    v
}

/// [`repose_from`] on the micro case, for settings LIGGGHTS cannot run (SPEC's cdt).
fn repose_only(
    sets: &[&str],
    atoms: Vec<repose_dem::dump::DumpAtom>,
    spin_z: f64,
) -> Vec<repose_dem::dump::DumpAtom> {
    let (case, dump) = micro_case(sets, atoms);
    repose_from(&case, &dump, spin_z)
}

/// One grain (or a few) started on the plate of a wide plate case, run for a fixed time in both
/// codes from the same state; returns (repose atoms, LIGGGHTS atoms) at the end, sorted by id.
fn both_from(
    sets: &[&str],
    atoms: Vec<repose_dem::dump::DumpAtom>,
    spin_z: f64,
) -> (
    Vec<repose_dem::dump::DumpAtom>,
    Vec<repose_dem::dump::DumpAtom>,
) {
    let (case, dump) = micro_case(sets, atoms);
    let rp = repose_from(&case, &dump, spin_z);
    let dir = Scratch::new();
    let opts = ExportOptions {
        discretise: None,
        packing: Some(Packing {
            dump,
            source: "micro".into(),
        }),
    };
    write_deck(&export_deck(&case, &opts).unwrap(), dir.path(), false).unwrap();
    if spin_z != 0.0 {
        let data = dir.path().join("packing.data");
        let text = std::fs::read_to_string(&data).unwrap();
        let (head, vel) = text.split_once("Velocities\n\n").unwrap();
        let mut lines: Vec<String> = vel.lines().map(str::to_string).collect();
        let w: Vec<&str> = lines[0].split_whitespace().collect();
        lines[0] = format!("{} {} {} {} 0 0 {spin_z:e}", w[0], w[1], w[2], w[3]);
        std::fs::write(&data, format!("{head}Velocities\n\n{}\n", lines.join("\n"))).unwrap();
    }
    run_deck(dir.path(), 1).unwrap();
    let lg = read_dump(&dir.path().join("heap.dump")).unwrap().atoms;
    (rp, lg)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A grain thrown along the plate (v0 = 0.3 m/s) slides, rolls and stops: the same in both
/// codes for every rolling model (the plate contact: Hertz, history friction, rolling torque).
#[test]
fn micro_a_grain_rolling_on_the_plate_stops_at_the_same_place() {
    if skip("micro_a_grain_rolling_on_the_plate_stops_at_the_same_place") {
        return;
    }
    use repose_dem::dump::DumpAtom;
    let g = DumpAtom {
        id: 1,
        kind: 1,
        x: [0.0, 0.0, 0.002],
        v: Some([0.3, 0.0, 0.0]),
        radius: 0.002,
    };
    for rolling in ["none", "cdt", "epsd"] {
        let set = format!("contact.rolling={rolling}");
        let (rp, lg) = both_from(&[&set], vec![g.clone()], 0.0);
        let d = dist(rp[0].x, lg[0].x);
        eprintln!(
            "{rolling}: repose x = {:.6} m, LIGGGHTS x = {:.6} m, |Δ| = {d:.2e} m",
            rp[0].x[0], lg[0].x[0]
        );
        // travel 12–65 mm; agreement measured 2e-5 m (LIGGGHTS' torque arm is R − δ/2, SPEC's R)
        assert!(
            d < 1e-4,
            "{rolling}: repose {:?} vs LIGGGHTS {:?}",
            rp[0].x,
            lg[0].x
        );
        if rolling == "none" {
            // sliding turns into rolling at 5/7 of the speed (solid sphere)
            let v = rp[0].v.unwrap()[0];
            assert!((v / 0.3 - 5.0 / 7.0).abs() < 1e-3, "{v}");
        }
    }
}

/// The same grain also spinning about the vertical (ωz = 300 rad/s): the rolling-only cdt
/// (`cdt_normalise = "rolling-only"`) ignores the torsion (torque ∝ ωr/|ωr|, ωr in the tangent
/// plane); LIGGGHTS 3.8's cdt divides by the whole |ω| (rolling_model_cdt.h), so its rolling torque
/// shrinks by |ωr|/|ω| and the grain rolls much farther. repose's default cdt (no setting: "full")
/// is LIGGGHTS' cdt: it rolls as far as in LIGGGHTS. epsd is the same in both codes.
#[test]
fn micro_spinning_grain_shows_the_cdt_torsion_difference() {
    if skip("micro_spinning_grain_shows_the_cdt_torsion_difference") {
        return;
    }
    use repose_dem::dump::DumpAtom;
    let g = DumpAtom {
        id: 1,
        kind: 1,
        x: [0.0, 0.0, 0.002],
        v: Some([0.3, 0.0, 0.0]),
        radius: 0.002,
    };
    let spec = "contact.cdt_normalise=rolling-only";
    let rp_still = repose_only(&["contact.rolling=cdt", spec], vec![g.clone()], 0.0);
    let rp_spec = repose_only(&["contact.rolling=cdt", spec], vec![g.clone()], 300.0);
    let (rp, lg) = both_from(&["contact.rolling=cdt"], vec![g.clone()], 300.0);
    eprintln!(
        "cdt spinning: repose (rolling-only cdt) stops at {:.4} m, repose (default cdt) at {:.4} m, \
         LIGGGHTS at {:.4} m",
        rp_spec[0].x[0], rp[0].x[0], lg[0].x[0]
    );
    assert!(
        (rp_spec[0].x[0] - rp_still[0].x[0]).abs() < 1e-9,
        "the rolling-only cdt ignores torsion"
    );
    assert!(
        lg[0].x[0] > 2.0 * rp_spec[0].x[0],
        "LIGGGHTS' cdt is weakened by torsion"
    );
    assert!(
        dist(rp[0].x, lg[0].x) < 1e-4,
        "the default cdt is LIGGGHTS' cdt: {:?} vs {:?}",
        rp[0].x,
        lg[0].x
    );
    let (rp, lg) = both_from(&["contact.rolling=epsd"], vec![g], 300.0);
    eprintln!(
        "epsd spinning: repose stops at {:.4} m, LIGGGHTS at {:.4} m",
        rp[0].x[0], lg[0].x[0]
    );
    assert!(dist(rp[0].x, lg[0].x) < 1e-4);
}

/// A grain put off-centre on two grains slides and rolls off them: grain–grain contacts agree.
#[test]
fn micro_grain_on_two_grains_rolls_off_the_same_way_with_epsd() {
    if skip("micro_grain_on_two_grains_rolls_off_the_same_way_with_epsd") {
        return;
    }
    use repose_dem::dump::DumpAtom;
    let base = |id, x: f64| DumpAtom {
        id,
        kind: 1,
        x: [x, 0.0, 0.002],
        v: Some([0.0; 3]),
        radius: 0.002,
    };
    let top = DumpAtom {
        id: 3,
        kind: 1,
        x: [0.0008, 0.0005, 0.002 + 0.004 * 0.75f64.sqrt()],
        v: Some([0.0; 3]),
        radius: 0.002,
    };
    let (rp, lg) = both_from(
        &["contact.rolling=epsd"],
        vec![base(1, -0.002), base(2, 0.002), top],
        0.0,
    );
    for k in 0..3 {
        let d = dist(rp[k].x, lg[k].x);
        eprintln!(
            "grain {}: repose {:?}, LIGGGHTS {:?}, |Δ| = {d:.2e} m",
            k + 1,
            rp[k].x,
            lg[k].x
        );
        // the top grain travels ~7 mm; measured |Δ| 6e-5 m
        assert!(d < 5e-4);
    }
    assert!(
        dist(rp[2].x, [0.0008, 0.0005, 0.0]) > 0.003,
        "the top grain came down"
    );
}

/// The rest criterion is one definition in both codes: the mean translational kinetic energy per
/// grain of the grains on the plate. A grain rolls on the plate (its spin adds 2/5 of its
/// translational energy if rotation were counted) while another falls beside the plate (far more
/// energy, which counts if all grains were taken); at the end of the run to rest the deck's value
/// and repose's must agree to a few per cent, which neither wrong definition comes near.
#[test]
fn rest_criterion_is_the_same_quantity_in_the_deck_and_in_repose() {
    if skip("rest_criterion_is_the_same_quantity_in_the_deck_and_in_repose") {
        return;
    }
    use repose_dem::dump::DumpAtom;
    use repose_dem::scenario::Control;
    let rolling = DumpAtom {
        id: 1,
        kind: 1,
        x: [0.0, 0.0, 0.002],
        v: Some([0.3, 0.0, 0.0]),
        radius: 0.002,
    };
    let falling = DumpAtom {
        id: 2,
        kind: 1,
        // beside the 0.5 m plate (outside its radius + own radius), inside the deck's box
        x: [0.256, 0.0, 0.3],
        v: Some([0.0, 0.0, 0.0]),
        radius: 0.002,
    };
    let (case, dump) = micro_case(
        &["contact.rolling=none", "rest.min_s=0.15", "rest.max_s=0.15"],
        vec![rolling, falling],
    );
    let mut sc = repose_dem::liggghts::scenario_from_packing(case.clone(), &dump).unwrap();
    sc.advance(|_| Control::Continue).unwrap();
    let ours = sc.ke_per_particle();
    // what the wrong definitions would give, from the same state
    let p = &sc.sim.particles;
    let k_roll = sc.sim.index_of(1).unwrap();
    let rot = 0.5 * p.inertia[k_roll] * p.omega[k_roll].length_squared();
    assert!(
        rot > 0.3 * ours,
        "the grain rolls: {rot} J against {ours} J"
    );

    let dir = Scratch::new();
    let opts = ExportOptions {
        discretise: None,
        packing: Some(Packing {
            dump,
            source: "rest criterion".into(),
        }),
    };
    write_deck(&export_deck(&case, &opts).unwrap(), dir.path(), false).unwrap();
    let log = run_deck(dir.path(), 1).unwrap();
    let theirs: f64 = log.get("rest", "KE_per_grain").unwrap().parse().unwrap();
    let on_plate: usize = log.get("rest", "on_plate").unwrap().parse().unwrap();
    eprintln!("rest criterion: repose {ours:.6e} J, LIGGGHTS {theirs:.6e} J, rotation {rot:.3e} J");
    assert_eq!(on_plate, 1, "only the rolling grain is on the plate");
    assert!(
        (theirs / ours - 1.0).abs() < 0.03,
        "deck {theirs} J per grain against repose {ours} J"
    );
}
