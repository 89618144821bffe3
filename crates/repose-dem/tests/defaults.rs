//! The defaults every layer takes when a case says nothing: the cdt rolling torque is normalised
//! as LIGGGHTS 3.8 does it (SPEC §2: by the whole relative spin, twist included), in the case file,
//! in the engine's own parameters and in the scenario that joins them — checked on a contact that
//! twists, the one contact where the two normalisations differ.
use glam::DVec3;
use repose_dem::case::Case;
use repose_dem::dump::{DumpAtom, DumpData};
use repose_dem::material::CdtNormalise;
use repose_dem::scenario::Control;

/// A wide plate and one grain thrown along it while spinning about the vertical.
fn spinning_grain_travel(sets: &[&str]) -> f64 {
    let mut all = vec![
        "geometry.plate_diameter=0.5",
        "geometry.cylinder_diameter=0.45",
        "rest.min_s=0.3",
        "rest.max_s=0.3",
        "contact.rolling=cdt",
    ];
    all.extend_from_slice(sets);
    let sets: Vec<String> = all.iter().map(|s| s.to_string()).collect();
    let case = Case::from_toml_str("", "spinning grain", &sets, false).unwrap();
    let dump = DumpData {
        timestep: 0,
        box_bounds: [[0.0; 2]; 3],
        columns: vec![],
        atoms: vec![DumpAtom {
            id: 1,
            kind: 1,
            x: [0.0, 0.0, 0.002],
            v: Some([0.3, 0.0, 0.0]),
            radius: 0.002,
        }],
    };
    let mut sc = repose_dem::liggghts::scenario_from_packing(case, &dump).unwrap();
    sc.sim.particles.omega[0] = DVec3::new(0.0, 0.0, 300.0);
    sc.advance(|_| Control::Continue).unwrap();
    sc.sim.particles.x[0].x
}

#[test]
fn the_cdt_default_is_liggghts_normalisation_at_every_layer() {
    let case = Case::from_toml_str("", "empty", &[], false).unwrap();
    assert_eq!(case.contact.cdt_normalise, CdtNormalise::Full);
    let engine = repose_dem::sim::SimParams::new(1e-5, 1e-4);
    assert_eq!(engine.contact.cdt_normalise, CdtNormalise::Full);
    let scenario = repose_dem::scenario::sim_params(&case);
    assert_eq!(scenario.contact.cdt_normalise, CdtNormalise::Full);

    // behaviour: the default run is the "full" run bit for bit, and not the rolling-only one
    let default = spinning_grain_travel(&[]);
    let full = spinning_grain_travel(&["contact.cdt_normalise=full"]);
    let rolling_only = spinning_grain_travel(&["contact.cdt_normalise=rolling-only"]);
    assert_eq!(default.to_bits(), full.to_bits());
    // the twist weakens LIGGGHTS' torque: the grain rolls several times farther (42 against 12 mm,
    // the figures LIGGGHTS itself gives in tests/liggghts.rs)
    assert!(
        default > 2.0 * rolling_only,
        "default {default} m, rolling-only {rolling_only} m"
    );
}
