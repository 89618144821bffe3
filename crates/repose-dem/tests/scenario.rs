//! The heap-test scenario on tiny cases: it ends with a heap on the plate, resumes bit for bit,
//! does not depend on the thread count, and with epsd the heap is static.
use repose_dem::case::Case;
use repose_dem::checkpoint;
use repose_dem::scenario::{Control, Outcome, Phase, Scenario};

/// A tiny test: 40 mm cylinder on a 50 mm plate, 5 mm grains.
fn tiny(extra: &str) -> Case {
    let text = format!(
        r#"
[geometry]
plate_diameter = 0.05
cylinder_diameter = 0.04
cylinder_height = 0.05
[particles]
count = 160
size = {{ kind = "constant", d = 0.005 }}
[settle]
ke = 1e-8
min_s = 0.2
max_s = 0.6
[rest]
ke = 1e-8
min_s = 0.3
max_s = 1.0
[numerics]
check_interval_s = 0.01
{extra}
"#
    );
    Case::from_toml_str(&text, "tiny", &[], false).unwrap()
}

/// Particle state sorted by id, as raw bits.
fn state_bits(s: &Scenario) -> Vec<(u64, [u64; 9])> {
    let p = &s.sim.particles;
    let mut v: Vec<(u64, [u64; 9])> = (0..p.len())
        .map(|k| {
            let (x, u, w) = (p.x[k], p.v[k], p.omega[k]);
            (
                p.id[k],
                [x.x, x.y, x.z, u.x, u.y, u.z, w.x, w.y, w.z].map(f64::to_bits),
            )
        })
        .collect();
    v.sort_by_key(|e| e.0);
    v
}

#[test]
fn tiny_case_ends_with_a_heap_on_the_plate() {
    let mut s = Scenario::new(tiny("")).unwrap();
    assert_eq!(s.particles_initial, 160);
    let mut phases_seen = vec![];
    let out = s
        .advance(|s| {
            if phases_seen.last() != Some(&s.phase) {
                phases_seen.push(s.phase);
            }
            Control::Continue
        })
        .unwrap();
    assert_eq!(out, Outcome::Done);
    assert_eq!(phases_seen, [Phase::Settle, Phase::RunToRest, Phase::Done]);
    let fill = s.fill.clone().unwrap();
    let r = s.report();
    assert!(r.particles_on_plate > 20, "{r:?}");
    assert_eq!(r.particles_on_plate + r.fell_off, r.particles_initial);
    assert!(
        r.heap_height_mm > 5.0 && r.heap_height_mm < fill.fill_top_m * 1e3,
        "{r:?} {fill:?}"
    );
    assert!(
        fill.fill_height_m > 0.02 && fill.fill_height_m < 0.05,
        "{fill:?}"
    );
    assert!(!s.sim.walls[repose_dem::scenario::CYLINDER].active);
    assert_eq!(s.heap_atoms().len(), r.particles_on_plate);
}

#[test]
fn a_checkpoint_resumes_to_the_same_heap_bit_for_bit() {
    let mut a = Scenario::new(tiny("")).unwrap();
    a.advance(|_| Control::Continue).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let mut b = Scenario::new(tiny("")).unwrap();
    let mut chunks = 0;
    // Stop in the settle phase and again after the lift.
    let stop_at = [17u32, 45];
    for target in stop_at {
        let out = b
            .advance(|_| {
                chunks += 1;
                if chunks == target {
                    Control::Stop
                } else {
                    Control::Continue
                }
            })
            .unwrap();
        assert_eq!(out, Outcome::Stopped);
        checkpoint::save(dir.path(), &b).unwrap();
        b = checkpoint::resume(dir.path()).unwrap();
    }
    assert_eq!(b.advance(|_| Control::Continue).unwrap(), Outcome::Done);
    assert_eq!(a.sim.step_count, b.sim.step_count);
    assert!(state_bits(&a) == state_bits(&b), "resumed run differs");
}

#[test]
fn the_heap_does_not_depend_on_the_thread_count() {
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = Scenario::new(tiny("")).unwrap();
            s.advance(|_| Control::Continue).unwrap();
            state_bits(&s)
        })
    };
    assert!(run(1) == run(2));
}

#[test]
fn with_epsd_the_settled_heap_is_static() {
    let case = tiny("[contact]\nrolling = \"epsd\"\n[friction]\nmu_s = 0.5\nmu_r = 0.3");
    let mut s = Scenario::new(case).unwrap();
    s.advance(|_| Control::Continue).unwrap();
    assert!(
        s.phases.last().unwrap().reached_rest,
        "did not come to rest: {:?}",
        s.phases
    );
    // Keep running the finished heap: it must stay still (mean speed < 1 mm/s on the plate).
    let steps = (0.2 / s.sim.params.dt) as u64;
    s.sim.run(steps).unwrap();
    let r = s.report();
    assert!(r.particles_on_plate > 20);
    assert!(
        r.mean_speed_m_s < 1e-3,
        "mean speed {} m/s",
        r.mean_speed_m_s
    );
}

#[test]
fn a_lift_at_speed_raises_the_cylinder_until_it_clears_the_bed() {
    let case = tiny("[lift]\nmode = \"speed\"\nspeed = 0.1\nclearance = 0.002");
    let mut s = Scenario::new(case).unwrap();
    let mut max_lift_z = 0.0f64;
    s.advance(|s| {
        if s.phase == Phase::Lift {
            if let repose_dem::wall::WallShape::Cylinder { z_min, .. } = s.sim.walls[1].shape {
                max_lift_z = max_lift_z.max(z_min);
            }
        }
        Control::Continue
    })
    .unwrap();
    let lift = s
        .phases
        .iter()
        .find(|p| p.phase == Phase::Lift)
        .expect("a lift phase");
    let fill = s.fill.clone().unwrap();
    // The cylinder rose at 0.1 m/s until its lower edge cleared the bed top (+ 2 mm).
    let rose = 0.1 * (lift.end_s - lift.start_s);
    assert!(
        rose >= fill.fill_top_m.min(s.column_top_m) - 0.01 && rose < s.column_top_m + 0.02,
        "rose {rose} {fill:?}"
    );
    assert!(max_lift_z > 0.01);
    assert!(!s.sim.walls[1].active);
    assert!(s.report().particles_on_plate > 20);
}

/// The rest criterion, end to end: a threshold no heap reaches ends each phase at its `max_s`,
/// recorded as not at rest; a generous one ends the run to rest at `min_s`, at rest.
#[test]
fn phases_end_at_max_s_when_never_at_rest_and_at_min_s_when_always_calm() {
    let mut c = tiny("");
    c.settle.ke = 1e-30;
    c.settle.max_s = 0.25;
    c.rest.ke = 1e-30;
    c.rest.max_s = 0.3;
    let mut s = Scenario::new(c).unwrap();
    assert_eq!(s.advance(|_| Control::Continue).unwrap(), Outcome::Done);
    let (settle, rest) = (&s.phases[0], &s.phases[1]);
    assert_eq!(
        (settle.phase, rest.phase),
        (Phase::Settle, Phase::RunToRest)
    );
    assert!(!settle.reached_rest && !rest.reached_rest, "{:?}", s.phases);
    // phases advance in whole check intervals (0.01 s, rounded to whole steps)
    let within_a_check = |t: f64, want: f64| t >= want - 1e-9 && t < want + 0.0105;
    assert!(within_a_check(settle.end_s, 0.25), "{settle:?}");
    assert!(within_a_check(rest.end_s - rest.start_s, 0.3), "{rest:?}");

    // calm from the start (any energy is below 1 J per grain): ends exactly at min_s, at rest
    let mut c = tiny("");
    c.settle.ke = 1.0;
    c.rest.ke = 1.0;
    c.rest.min_s = 0.05;
    let mut s = Scenario::new(c).unwrap();
    s.advance(|_| Control::Continue).unwrap();
    let (settle, rest) = (&s.phases[0], &s.phases[1]);
    assert!(settle.reached_rest && rest.reached_rest, "{:?}", s.phases);
    assert!(
        within_a_check(settle.end_s, 0.2),
        "settle.min_s: {settle:?}"
    );
    // rest.min_s is 0.05 s, but rest.hold_s (0.1 s) of calm checks is needed too
    assert!(within_a_check(rest.end_s - rest.start_s, 0.1), "{rest:?}");
}
