//! The size-ratio problem of velocity Verlet with static friction (Vyas, Ottino, Lueptow,
//! Umbanhowar, "Improved velocity-Verlet algorithm for the discrete element method", Comput. Phys.
//! Commun. 310, 109524, 2025; LAMMPS `examples/granular/in.sync_verlet`).
//!
//! Their three-particle test: a fine grain sits in the crevice on top of two touching, frozen large
//! grains, 1° off the top of the saddle, with no rolling resistance. Its centre can only move on the
//! circle where it touches both, so it rolls off the saddle, rolling without slip at both contacts
//! (analytic below), then slides, then leaves both grains and falls. Plain velocity Verlet builds
//! the tangential kinematics from half-step velocities and the full-step normal; at large size
//! ratios this error holds the grain on the large grains far too long ("unphysical sticking"; here,
//! with Hertz–Mindlin as in LIGGGHTS 3.8, past the equator at a ratio of 20). The synchronized
//! scheme (`SimParams::synchronized_verlet`) removes the time-step error.

use glam::DVec3;
use repose_dem::material::{Material, MaterialTable, PairProps, RollingModel};
use repose_dem::particles::Particles;
use repose_dem::sim::{Sim, SimParams};
use repose_dem::timestep::rayleigh_time;

const RHO: f64 = 2120.0;
const E: f64 = 5e6;
const NU: f64 = 0.3;
const G: f64 = 9.81;
/// Radius of the fine grain, m (Vyas et al.: 0.25 mm on 5 mm).
const R_FINE: f64 = 0.00025;
/// Sliding friction (Vyas et al.: 0.5).
const MU: f64 = 0.5;
/// Release angle off the top, rad (Vyas et al.: 1°).
const PHI0: f64 = std::f64::consts::PI / 180.0;

fn table() -> MaterialTable {
    MaterialTable::single(
        Material {
            density: RHO,
            youngs_modulus: E,
            poisson_ratio: NU,
        },
        PairProps {
            restitution: 0.5,
            friction: MU,
            rolling_friction: 0.0,
            rolling_damping: 0.0,
        },
    )
}

fn e_star() -> f64 {
    E / (2.0 * (1.0 - NU * NU))
}

fn fine_mass() -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * R_FINE.powi(3)
}

/// Rigid-body motion of the fine grain whose centre moves on a circle of radius `rho` (about a
/// horizontal axis) while touching its support(s); `b` is the share of each contact normal in the
/// plane of that circle (1 for one grain below, ρ/(rb + r) on the saddle of two). Rolling without
/// slip spins it at ω = ρφ̇/(r b), so KE = ½ m ρ² φ̇² k with k = 1 + 2/5 /b², and
/// φ̈ = g sin φ/(ρ k); the total friction is F = m g sin φ (k − 1)/k, the total normal force times
/// b is m (g cos φ − ρ φ̇²). Once F exceeds μ of that over b it slides: ρ φ̈ = g sin φ − μ(g cos φ −
/// ρ φ̇²)/b. It leaves when g cos φ = ρ φ̇².
struct RigidRoll {
    rho: f64,
    b: f64,
}

/// (φ, t) at the events of a [`RigidRoll`].
#[derive(Debug)]
struct RigidEvents {
    /// Times at which φ first reaches each requested mark, s.
    t_at: Vec<f64>,
    /// φ and t where sliding starts.
    slip: (f64, f64),
    /// φ and t where the contact is lost.
    detach: (f64, f64),
}

impl RigidRoll {
    fn k(&self) -> f64 {
        1.0 + 0.4 / (self.b * self.b)
    }

    /// RK4 from rest at φ0 (step 1 µs) until the grain leaves; `marks` must be below the slip angle.
    fn events(&self, marks: &[f64]) -> RigidEvents {
        let (rho, b, k) = (self.rho, self.b, self.k());
        let accel = |p: f64, w: f64, rolling: bool| {
            if rolling {
                G * p.sin() / (rho * k)
            } else {
                (G * p.sin() - MU * (G * p.cos() - rho * w * w) / b) / rho
            }
        };
        let (mut p, mut w, mut t, mut rolling) = (PHI0, 0.0, 0.0, true);
        let mut t_at = vec![f64::NAN; marks.len()];
        let mut slip = (f64::NAN, f64::NAN);
        let h = 1e-6;
        loop {
            let support = G * p.cos() - rho * w * w;
            if support <= 0.0 {
                return RigidEvents {
                    t_at,
                    slip,
                    detach: (p, t),
                };
            }
            if rolling && G * p.sin() * (k - 1.0) / k > MU * support / b {
                rolling = false;
                slip = (p, t);
            }
            let (a1, b1) = (w, accel(p, w, rolling));
            let (a2, b2) = (
                w + 0.5 * h * b1,
                accel(p + 0.5 * h * a1, w + 0.5 * h * b1, rolling),
            );
            let (a3, b3) = (
                w + 0.5 * h * b2,
                accel(p + 0.5 * h * a2, w + 0.5 * h * b2, rolling),
            );
            let (a4, b4) = (w + h * b3, accel(p + h * a3, w + h * b3, rolling));
            p += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            w += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            t += h;
            for (m, ta) in marks.iter().zip(t_at.iter_mut()) {
                if ta.is_nan() && p >= *m {
                    *ta = t;
                }
            }
        }
    }
}

/// How the fine grain is supported.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Support {
    /// Vyas' test: two touching large grains centred at (±rb, 0, 0).
    Saddle,
    /// One large grain centred at the origin.
    Apex,
}

/// One run.
#[derive(Clone, Copy, Debug)]
struct Run {
    support: Support,
    /// Large to fine radius ratio.
    ratio: f64,
    /// `SimParams::synchronized_verlet`.
    sync: bool,
    /// Time step as a fraction of the fine grain's Rayleigh time (SPEC default 0.15).
    dt_frac: f64,
}

impl Run {
    fn new(support: Support, ratio: f64, sync: bool, dt_frac: f64) -> Run {
        Run {
            support,
            ratio,
            sync,
            dt_frac,
        }
    }

    fn rb(&self) -> f64 {
        self.ratio * R_FINE
    }

    /// Centre distance of fine and large grain at rest: each contact carries
    /// N = m g/(support count · b), giving the Hertz overlap.
    fn contact_distance(&self) -> f64 {
        let (rb, r) = (self.rb(), R_FINE);
        let (count, b) = match self.support {
            Support::Apex => (1.0, 1.0),
            Support::Saddle => (2.0, ((rb + r).powi(2) - rb * rb).sqrt() / (rb + r)),
        };
        let n = fine_mass() * G / (count * b);
        let r_eff = rb * r / (rb + r);
        rb + r - (n / (4.0 / 3.0 * e_star() * r_eff.sqrt())).powf(2.0 / 3.0)
    }

    /// The rigid-body model of this geometry.
    fn rigid(&self) -> RigidRoll {
        let (rb, d) = (self.rb(), self.contact_distance());
        match self.support {
            Support::Apex => RigidRoll { rho: d, b: 1.0 },
            Support::Saddle => {
                let rho = (d * d - rb * rb).sqrt();
                RigidRoll { rho, b: rho / d }
            }
        }
    }

    /// Large grains (ids 1, 2) and the fine grain (id 3) at rest φ0 off the top.
    fn particles(&self) -> Particles {
        let rb = self.rb();
        let mut p = Particles::default();
        let z = DVec3::ZERO;
        let rho = match self.support {
            Support::Apex => {
                p.push(1, 0, rb, RHO, z, z, z);
                self.contact_distance()
            }
            Support::Saddle => {
                p.push(1, 0, rb, RHO, DVec3::new(-rb, 0.0, 0.0), z, z);
                p.push(2, 0, rb, RHO, DVec3::new(rb, 0.0, 0.0), z, z);
                self.rigid().rho
            }
        };
        let fine = DVec3::new(0.0, rho * PHI0.sin(), rho * PHI0.cos());
        p.push(3, 0, R_FINE, RHO, fine, z, z);
        p
    }
}

/// Hold the large grains exactly still, as LAMMPS' `fix freeze` without integration: their next
/// half kick and drift are cancelled by pre-setting v = −F·h/m and ω = −T·h/I (the kick then gives
/// exactly 0 and the drift moves them by exactly 0).
fn freeze(sim: &mut Sim, h: f64) {
    for id in [1, 2] {
        if let Some(k) = sim.index_of(id) {
            let p = &mut sim.particles;
            p.v[k] = -(p.force[k] * (h / p.mass[k]));
            p.omega[k] = -(p.torque[k] * (h / p.inertia[k]));
        }
    }
}

/// What a run gives.
#[derive(Debug)]
struct Outcome {
    /// Times at which φ first reached each mark (NaN: never).
    t_at: Vec<f64>,
    /// φ (°) and t (s) when the fine grain first touched no large grain (None: within 1 s, never).
    detach: Option<(f64, f64)>,
}

/// Release the fine grain and follow φ (its angle from the top about the x axis) until it has
/// left its support, or 1 s.
fn run(run: Run, marks: &[f64]) -> Outcome {
    let dt = run.dt_frac * rayleigh_time(R_FINE, RHO, E, NU);
    let mut params = SimParams::new(dt, 0.2 * R_FINE);
    params.contact.rolling = RollingModel::None;
    params.remove_below_z = None;
    params.synchronized_verlet = run.sync;
    let mut sim = Sim::new(run.particles(), vec![], table(), params).unwrap();
    let mut t_at = vec![f64::NAN; marks.len()];
    for step in 1..=(1.0 / dt) as u64 {
        freeze(&mut sim, 0.5 * dt);
        sim.step().unwrap();
        let t = step as f64 * dt;
        let x = sim.particles.x[sim.index_of(3).unwrap()];
        let phi = x.y.atan2(x.z);
        for (m, ta) in marks.iter().zip(t_at.iter_mut()) {
            if ta.is_nan() && phi >= *m {
                *ta = t;
            }
        }
        if sim.contact_count() == 0 {
            return Outcome {
                t_at,
                detach: Some((phi.to_degrees(), t)),
            };
        }
    }
    Outcome { t_at, detach: None }
}

fn detach_deg(o: &Outcome) -> f64 {
    o.detach.expect("the fine grain never left its support").0
}

/// Early roll-off: before any slip both schemes follow rolling without slip at every ratio (the
/// time to 5°, 10°, 20° within 0.5 %), on one grain and on the saddle of two.
#[test]
fn fine_grain_rolls_off_as_a_rigid_ball_rolling_without_slip() {
    let marks: Vec<f64> = [5.0f64, 10.0, 20.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    for (support, ratio, sync) in [
        (Support::Saddle, 1.0, false),
        (Support::Saddle, 3.0, false),
        (Support::Saddle, 20.0, false),
        (Support::Saddle, 20.0, true),
        (Support::Apex, 20.0, false),
    ] {
        let r = Run::new(support, ratio, sync, 0.15);
        let expect = r.rigid().events(&marks);
        let o = run(r, &marks);
        eprintln!(
            "{support:?} ratio {ratio} sync {sync}: t(5°, 10°, 20°) {:.5?} s, rigid {:.5?} s",
            o.t_at, expect.t_at
        );
        for (t, te) in o.t_at.iter().zip(&expect.t_at) {
            assert!(
                (t - te).abs() < 5e-3 * te,
                "{support:?} ratio {ratio} sync {sync}: {t} s vs rigid rolling {te} s"
            );
        }
    }
}

/// One grain below: the rigid-body detachment angle (52.76° for μs = 0.5) does not depend on the
/// size ratio, and both schemes reproduce it within 1° (the elastic contact lets go slightly late)
/// up to a ratio of 50.
#[test]
fn on_one_grain_both_schemes_detach_at_the_rigid_body_angle_at_any_ratio() {
    for ratio in [1.0, 13.0, 50.0] {
        let rigid = Run::new(Support::Apex, ratio, false, 0.15)
            .rigid()
            .events(&[]);
        let expect = rigid.detach.0.to_degrees();
        for sync in [false, true] {
            let o = run(Run::new(Support::Apex, ratio, sync, 0.15), &[]);
            eprintln!(
                "apex ratio {ratio} sync {sync}: leaves at {:?} (°, s); rigid {expect:.3}° at {:.4} s",
                o.detach, rigid.detach.1
            );
            let at = detach_deg(&o);
            assert!(
                (0.0..1.0).contains(&(at - expect)),
                "apex ratio {ratio} sync {sync}: leaves at {at}° vs rigid {expect}°"
            );
        }
    }
}

/// Vyas' test proper. The angle at which the fine grain leaves the saddle must not depend on the
/// time step. Synchronized Verlet: the same to 0.1° at dt = 0.15 and 0.0375 T_R, at every ratio,
/// and below the equator (past it no contact force without cohesion could hold the grain).
/// Plain velocity Verlet: as good up to a ratio of 3, but at 13 and 20 it holds the grain 8° and
/// 23° too long at the default dt (past the equator at 20), an error that shrinks in proportion to
/// dt towards the synchronized result. At ratios 1–3 the converged angle agrees with the rigid-body
/// one within 1.5°; at large ratios the converged elastic model lets go later than a rigid ball
/// (74° vs 65° at 13, 90° vs 68° at 20 — the same in LIGGGHTS 3.8 at dt/8), which is a property of the contact model, not of the integration.
#[test]
fn synchronized_verlet_removes_the_time_step_error_of_the_saddle_test() {
    for ratio in [1.0, 3.0, 13.0, 20.0] {
        let saddle =
            |sync, dt_frac| detach_deg(&run(Run::new(Support::Saddle, ratio, sync, dt_frac), &[]));
        let sync = saddle(true, 0.15);
        let sync_fine = saddle(true, 0.0375);
        let plain = saddle(false, 0.15);
        let plain_fine = saddle(false, 0.0375);
        let rigid = Run::new(Support::Saddle, ratio, false, 0.15)
            .rigid()
            .events(&[]);
        eprintln!(
            "saddle ratio {ratio}: leaves at sync {sync:.3}° (dt/4: {sync_fine:.3}°), plain {plain:.3}° (dt/4: {plain_fine:.3}°); rigid ball: slips at {:.2}°, leaves at {:.2}°",
            rigid.slip.0.to_degrees(),
            rigid.detach.0.to_degrees()
        );
        assert!(
            (sync - sync_fine).abs() < 0.1,
            "ratio {ratio}: synchronized Verlet depends on dt: {sync}° vs {sync_fine}°"
        );
        assert!(
            sync < 90.0,
            "ratio {ratio}: held past the equator ({sync}°)"
        );
        let err = plain - sync;
        if ratio <= 3.0 {
            assert!(err.abs() < 0.5, "ratio {ratio}: plain Verlet off by {err}°");
            let rigid = rigid.detach.0.to_degrees();
            assert!(
                (sync - rigid).abs() < 1.5,
                "ratio {ratio}: {sync}° vs rigid ball {rigid}°"
            );
        } else {
            // the control: the test does see the size-ratio problem of plain Verlet
            assert!(err > 5.0, "ratio {ratio}: plain Verlet off by only {err}°");
            let err_fine = plain_fine - sync;
            assert!(
                err_fine > 0.0 && err_fine < 0.3 * err,
                "ratio {ratio}: plain Verlet error {err}° at dt, {err_fine}° at dt/4"
            );
        }
    }
}

/// A polydisperse (radius ratio 4) column of grains falling in a cylinder onto the plate, with
/// synchronized Verlet and epsd rolling resistance.
fn polydisperse_column() -> Sim {
    use repose_dem::wall::{Wall, WallShape};
    let mut p = Particles::default();
    let mut k = 0u64;
    for l in 0..20 {
        for i in -4i32..=4 {
            for j in -4i32..=4 {
                let r = [0.0005, 0.001, 0.002][(i + 2 * j + 3 * l).rem_euclid(3) as usize];
                let x = DVec3::new(
                    i as f64 * 0.0039,
                    j as f64 * 0.0039,
                    0.002 + l as f64 * 0.0039,
                );
                let v = DVec3::new(0.01 * (j as f64), -0.01 * (i as f64), -0.5);
                p.push(k, 0, r, RHO, x, v, DVec3::ZERO);
                k += 1;
            }
        }
    }
    let mut t = table();
    t.pairs[0].rolling_friction = 0.3;
    t.pairs[0].rolling_damping = 0.3;
    let wall = |shape| Wall {
        shape,
        material: 0,
        velocity: DVec3::ZERO,
        active: true,
    };
    let walls = vec![
        wall(WallShape::Disc {
            center: DVec3::ZERO,
            radius: 0.05,
        }),
        wall(WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: 0.025,
            z_min: 0.0,
            z_max: 0.2,
        }),
    ];
    let mut params = SimParams::new(0.15 * rayleigh_time(0.0005, RHO, E, NU), 0.0002);
    params.contact.rolling = RollingModel::Epsd;
    params.synchronized_verlet = true;
    Sim::new(p, walls, t, params).unwrap()
}

fn state_bits(sim: &Sim) -> Vec<u64> {
    let p = &sim.particles;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&k| p.id[k]);
    order
        .iter()
        .flat_map(|&k| [p.x[k], p.v[k], p.omega[k]])
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect()
}

/// Synchronized Verlet keeps the engine's guarantees: bit-identical for 1 and 2 threads, and a
/// bincode checkpoint taken mid-run resumes bit-identically.
#[test]
fn synchronized_verlet_is_deterministic_across_threads_and_resume() {
    let steps = 400;
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = polydisperse_column();
            sim.run(steps).unwrap();
            sim
        })
    };
    let one = on(1);
    let two = on(2);
    eprintln!(
        "{} grains, {} pairs listed, {} contacts",
        one.particles.len(),
        one.pair_count(),
        one.contact_count()
    );
    assert!(one.contact_count() > 300, "the column is in contact");
    assert_eq!(state_bits(&one), state_bits(&two), "1 vs 2 threads");

    let mut a = polydisperse_column();
    a.run(steps / 2).unwrap();
    let bytes = bincode::serialize(&a).unwrap();
    let mut b: Sim = bincode::deserialize(&bytes).unwrap();
    a.run(steps / 2).unwrap();
    b.run(steps / 2).unwrap();
    assert_eq!(state_bits(&a), state_bits(&one), "split run");
    assert_eq!(
        state_bits(&b),
        state_bits(&a),
        "resumed from the checkpoint"
    );
}

/// The cdt creep: a grain on a frozen grain of the same size, 0.6× its static limit
/// (tan θ = μr R*/r) off the apex, is not at rest but rolls slowly downhill, at a speed in
/// proportion to dt (LIGGGHTS 3.8 gives the same creep: 5.12° → 6.80° in 1.43 s at 0.15 T_R).
#[test]
fn cdt_creep_is_proportional_to_dt() {
    let creep = |dt_frac: f64| {
        let (rb, rs) = (0.0065, 0.0065);
        // static limit tan θ = μr R*/r = 0.15 at ratio 1
        let th = 0.6 * (0.3f64 * 0.5).atan();
        let d = rb + rs - 1e-7;
        let mut p = Particles::default();
        p.push(1, 0, rb, RHO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        let x0 = DVec3::new(d * th.sin(), 0.0, d * th.cos());
        p.push(3, 0, rs, RHO, x0, DVec3::ZERO, DVec3::ZERO);
        let dt = dt_frac * rayleigh_time(rs, RHO, E, NU);
        let mut params = SimParams::new(dt, 0.2 * rs);
        params.contact.rolling = RollingModel::Cdt;
        let mut t = table();
        t.pairs[0].restitution = 0.1;
        t.pairs[0].friction = 0.6;
        t.pairs[0].rolling_friction = 0.3;
        let mut sim = Sim::new(p, vec![], t, params).unwrap();
        let mut w_sum = 0.0;
        let n = (1.0 / dt) as u64;
        for _ in 0..n {
            freeze(&mut sim, 0.5 * dt);
            sim.step().unwrap();
            w_sum += sim.particles.omega[sim.index_of(3).unwrap()].y;
        }
        let x = sim.particles.x[sim.index_of(3).unwrap()];
        let moved = x.x.atan2(x.z).to_degrees() - th.to_degrees();
        eprintln!(
            "cdt, dt = {dt_frac} T_R: from {:.3}° it rolls {moved:.3}° in 1 s, mean ω_y {:.4} rad/s",
            th.to_degrees(),
            w_sum / n as f64
        );
        moved
    };
    let (coarse, fine) = (creep(0.15), creep(0.0375));
    assert!(coarse > 0.5, "creeps at dt = 0.15 T_R: {coarse}°/s");
    let r = fine / coarse;
    assert!(
        (0.15..0.4).contains(&r),
        "creep in proportion to dt: {fine}° at dt/4 vs {coarse}°"
    );
}

// ---- cdt at rest: a prototype through the public contact API --------------------

/// Rolling-resistance treatments compared by the prototype.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Resist {
    /// cdt as in the engine: M = −μr kn δ R* ω̂r.
    Cdt,
    /// cdt limited to the torque that stops ωr within one step: |M| = min(μr kn δ R*, Ir|ωr|/dt).
    CdtStop,
    /// Proposal: the epsd spring (kr = 2.25 kn μr² R*², dashpot ηr below the cap) capped at cdt's
    /// μr kn δ R* instead of μr R*|Fn|, so it rolls with exactly the cdt torque.
    CdtHold,
}

/// The torque of `how` on the fine grain (spin ω, big grain fixed).
fn resist_torque(
    how: Resist,
    o: &repose_dem::contact::ContactOutput,
    geo: (DVec3, f64, f64, f64),
    w: DVec3,
    dt: f64,
    mk: &mut DVec3,
) -> DVec3 {
    use repose_dem::material::CdtNormalise;
    use repose_dem::rolling::{cdt_torque, epsd_torque, tangential_part, EpsdInput};
    let (n, delta, r_eff, i_r) = geo;
    let (mu_r, eta_r) = (0.3, 0.3);
    match how {
        Resist::Cdt => cdt_torque(n, w, o.kn, delta, r_eff, mu_r, CdtNormalise::RollingOnly),
        Resist::CdtStop => {
            let m = cdt_torque(n, w, o.kn, delta, r_eff, mu_r, CdtNormalise::RollingOnly);
            let stop = i_r * tangential_part(w, n).length() / dt;
            let mag = m.length();
            if mag > stop {
                m * (stop / mag)
            } else {
                m
            }
        }
        Resist::CdtHold => {
            let e = EpsdInput {
                n,
                omega_rel: w,
                kn: o.kn,
                fn_mag: o.kn * delta,
                r_eff,
                mu_r,
                eta_r,
                i_r,
            };
            epsd_torque(&e, dt, mk)
        }
    }
}

/// Fine grain (ratio `ratio`) on a fixed large grain, released `frac` × its static limit off the
/// apex; velocity Verlet as the engine's, contact by `repose_dem::contact::hertz_mindlin`. Returns
/// (distance moved during the last 0.5 of 1.5 s, end angle (°), share of the steps rolling faster
/// than 1 rad/s on which |M| = μr kn δ R* to 1e-9).
fn prototype_rest(ratio: f64, frac: f64, how: Resist) -> (f64, f64, f64) {
    use repose_dem::contact::{friction_torque, hertz_mindlin, ContactHistory, ContactInput};
    use repose_dem::material::PairCoeff;
    use repose_dem::rolling::rolling_inertia;
    let (rb, r) = (0.0065, 0.0065 / ratio);
    let mat = Material {
        density: RHO,
        youngs_modulus: E,
        poisson_ratio: NU,
    };
    let c = PairCoeff::new(
        &mat,
        &mat,
        &PairProps {
            restitution: 0.1,
            friction: 0.6,
            rolling_friction: 0.3,
            rolling_damping: 0.3,
        },
    );
    let vol = |a: f64| 4.0 / 3.0 * std::f64::consts::PI * a * a * a;
    let (m, mb) = (RHO * vol(r), RHO * vol(rb));
    let (inertia, ib) = (0.4 * m * r * r, 0.4 * mb * rb * rb);
    let r_eff = rb * r / (rb + r);
    let i_r = rolling_inertia(inertia, m, r, Some((ib, mb, rb)));
    let th = frac * (0.3 * ratio / (1.0 + ratio)).atan();
    let d0 = rb + r - 1e-7;
    let (mut x, mut v, mut w) = (
        DVec3::new(d0 * th.sin(), 0.0, d0 * th.cos()),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let (mut hist, mut mk) = (ContactHistory::default(), DVec3::ZERO);
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.15 * rayleigh_time(r, RHO, E, NU);
    let (mut rolling, mut at_cap) = (0u64, 0u64);
    let mut forces =
        |x: DVec3, v: DVec3, w: DVec3, dt_h: f64, hist: &mut ContactHistory, mk: &mut DVec3| {
            let dist = x.length();
            let delta = rb + r - dist;
            if delta <= 0.0 {
                hist.reset();
                *mk = DVec3::ZERO;
                return (g * m, DVec3::ZERO);
            }
            let n = x / dist;
            let ci = r - 0.5 * delta;
            let inp = ContactInput {
                n,
                delta,
                v_rel: v - (ci * w).cross(n),
                r_eff,
                m_eff: m * mb / (m + mb),
                e_star: c.e_star,
                g_star: c.g_star,
                damping: c.damping,
                mu_s: c.mu_s,
                limit_force: false,
            };
            let o = hertz_mindlin(&inp, hist, dt_h);
            let mr = resist_torque(how, &o, (n, delta, r_eff, i_r), w, dt_h, mk);
            let wr = w - w.dot(n) * n;
            if wr.length() > 1.0 && how != Resist::Cdt {
                let cap = 0.3 * o.kn * delta * r_eff;
                rolling += 1;
                at_cap += ((mr.length() - cap).abs() < 1e-9 * cap) as u64;
            }
            (g * m + o.f_n + o.f_t, friction_torque(ci, n, o.f_t) + mr)
        };
    let (mut f, mut t) = forces(x, v, w, 0.0, &mut hist, &mut mk);
    let n = (1.5 / dt) as u64;
    let mut x_mark = x;
    for step in 0..n {
        if step == (1.0 / dt) as u64 {
            x_mark = x;
        }
        v += f * (0.5 * dt / m);
        w += t * (0.5 * dt / inertia);
        x += v * dt;
        (f, t) = forces(x, v, w, dt, &mut hist, &mut mk);
        v += f * (0.5 * dt / m);
        w += t * (0.5 * dt / inertia);
        if x.z < -0.05 {
            break;
        }
    }
    let share = at_cap as f64 / rolling.max(1) as f64;
    ((x - x_mark).length(), x.x.atan2(x.z).to_degrees(), share)
}

/// cdt cannot hold a resting grain below its static limit (it creeps — the same in LIGGGHTS 3.8,
/// and in proportion to dt, see `cdt_creep_is_proportional_to_dt`); nor can a cdt torque limited
/// to what stops ωr in one step (a torque that is a function of ωr alone needs ωr ≠ 0 to carry a
/// load). The spring with cdt's cap holds it at 0.6× the limit, lets it roll off at 1.5×, and
/// while rolling applies exactly μr kn δ R*.
#[test]
fn prototype_cdt_hold_rests_below_the_static_limit_and_rolls_with_the_cdt_torque() {
    for ratio in [1.0, 3.0, 13.0] {
        for how in [Resist::Cdt, Resist::CdtStop, Resist::CdtHold] {
            let (moved, at, _) = prototype_rest(ratio, 0.6, how);
            let (_, at_above, share) = prototype_rest(ratio, 1.5, how);
            let crit = (0.3f64 * ratio / (1.0 + ratio)).atan().to_degrees();
            eprintln!(
                "prototype {how:?} ratio {ratio}: at 0.6× ({:.2}°) moved {moved:.3e} m in the last 0.5 s, ends at {at:.3}°; at 1.5× ends at {at_above:.2}°, |M| = μr kn δ R* on {:.1} % of the rolling steps",
                0.6 * crit,
                100.0 * share
            );
            match how {
                Resist::CdtHold => {
                    assert!(moved < 1e-7, "ratio {ratio}: held: moved {moved}");
                    assert!(
                        at_above > 1.5 * crit + 5.0,
                        "ratio {ratio}: rolls off above the limit ({at_above}°)"
                    );
                    assert!(
                        share > 0.9,
                        "ratio {ratio}: rolls with cdt's torque on {share} of the steps"
                    );
                }
                _ => assert!(
                    moved > 1e-6,
                    "ratio {ratio}: {how:?} creeps (moved {moved})"
                ),
            }
        }
    }
}

/// The synchronized contact kernel: with the half-step normal equal to the full-step one it is the
/// plain kernel (to round-off); otherwise ξt and Ft end in the full-step tangent plane and the
/// normal force acts along the full-step normal. The half-step normal of uniformly moving centres
/// is their normal at t + dt/2.
#[test]
fn synchronized_contact_kernel_reduces_to_the_plain_one_and_ends_in_the_full_step_plane() {
    use repose_dem::contact::{
        half_step_normal, hertz_mindlin, hertz_mindlin_sync, tangential_damping_ratio,
        ContactHistory, ContactInput,
    };
    let n = DVec3::new(0.3, -0.2, 0.9).normalize();
    let inp = ContactInput {
        n,
        delta: 2e-6,
        v_rel: DVec3::new(0.01, 0.02, -0.003),
        r_eff: 0.001,
        m_eff: 1e-5,
        e_star: 2.7e6,
        g_star: 1.1e6,
        damping: 0.6,
        mu_s: 0.5,
        limit_force: false,
    };
    let gt = tangential_damping_ratio(inp.e_star, inp.g_star);
    let h0 = ContactHistory {
        xi: DVec3::new(1e-7, 2e-7, -0.5e-7),
        mk: DVec3::ZERO,
        touching: true,
    };
    let (mut ha, mut hb) = (h0, h0);
    let a = hertz_mindlin(&inp, &mut ha, 1e-6);
    let b = hertz_mindlin_sync(&inp, n, &mut hb, 1e-6, gt);
    assert!((a.f_n - b.f_n).length() <= 1e-15 * a.f_n.length());
    assert!((a.f_t - b.f_t).length() <= 1e-12 * a.f_t.length());
    assert!((ha.xi - hb.xi).length() <= 1e-12 * ha.xi.length());

    // a normal tilted by the half step: ξt in the full-step plane, forces along/across n
    let nh = DVec3::new(0.32, -0.2, 0.89).normalize();
    let mut hc = h0;
    let c = hertz_mindlin_sync(&inp, nh, &mut hc, 1e-6, gt);
    assert!(hc.xi.dot(n).abs() < 1e-12 * hc.xi.length(), "ξt ⟂ n");
    assert!(c.f_n.cross(n).length() < 1e-15 * c.f_n.length(), "Fn ∥ n");
    assert!(c.f_t.dot(n).abs() < 1e-12 * c.f_t.length(), "Ft ⟂ n");

    // half-step normal of two centres in uniform motion: the normal at t + dt/2
    let (x_i, x_j) = (DVec3::new(0.001, 0.0, 0.0), DVec3::new(-0.001, 0.0005, 0.0));
    let (v_i, v_j) = (DVec3::new(0.0, 3.0, 0.0), DVec3::new(1.0, 0.0, -2.0));
    let dt = 1e-4;
    let d_end = (x_i + v_i * dt) - (x_j + v_j * dt);
    let d_mid = (x_i + v_i * 0.5 * dt) - (x_j + v_j * 0.5 * dt);
    let got = half_step_normal(d_end, v_i - v_j, dt);
    assert!(
        (got - d_mid.normalize()).length() < 1e-14,
        "{got} vs {}",
        d_mid.normalize()
    );
}

/// Synchronized Verlet keeps the conservation laws: in an oblique collision with friction and
/// rolling resistance of grains of radius ratio 4, linear and angular momentum to round-off.
#[test]
fn synchronized_verlet_conserves_momentum_in_an_oblique_collision() {
    for model in [RollingModel::None, RollingModel::Cdt, RollingModel::Epsd] {
        let mut p = Particles::default();
        let r = 0.001;
        p.push(
            1,
            0,
            r,
            RHO,
            DVec3::new(-0.0012, 0.0009, 0.0003),
            DVec3::new(0.8, 0.0, 0.05),
            DVec3::new(30.0, -50.0, 10.0),
        );
        p.push(
            2,
            0,
            4.0 * r,
            RHO,
            DVec3::new(0.0042, -0.001, 0.0),
            DVec3::new(-0.1, 0.02, 0.0),
            DVec3::new(0.0, 20.0, -40.0),
        );
        let mut t = table();
        t.pairs[0].rolling_friction = 0.2;
        t.pairs[0].rolling_damping = 0.3;
        let mut params = SimParams::new(1e-6, 0.0002);
        params.gravity = DVec3::ZERO;
        params.contact.rolling = model;
        params.synchronized_verlet = true;
        let mut sim = Sim::new(p, vec![], t, params).unwrap();
        let momenta = |s: &Sim| {
            let p = &s.particles;
            let (mut lin, mut ang, mut spin) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            for k in 0..p.len() {
                lin += p.mass[k] * p.v[k];
                ang += p.x[k].cross(p.mass[k] * p.v[k]) + p.inertia[k] * p.omega[k];
                spin += p.inertia[k] * p.omega[k];
            }
            (lin, ang, spin)
        };
        let (l0, a0, s0) = momenta(&sim);
        let mut touched = 0;
        for _ in 0..5000 {
            sim.step().unwrap();
            touched += sim.contact_count();
        }
        let (l1, a1, s1) = momenta(&sim);
        eprintln!(
            "sync {model:?}: contact steps {touched}, |ΔP|/|P| = {:.1e}, |ΔL|/|L| = {:.1e}, spin exchanged {:.1e}",
            (l1 - l0).length() / l0.length(),
            (a1 - a0).length() / a0.length(),
            (s1 - s0).length()
        );
        assert!(touched > 50, "they collide");
        assert!((s1 - s0).length() > 1e-3 * s0.length(), "friction acted");
        assert!(
            (l1 - l0).length() < 1e-14 * l0.length(),
            "{model:?}: {l0} -> {l1}"
        );
        assert!(
            (a1 - a0).length() < 1e-12 * a0.length(),
            "{model:?}: {a0} -> {a1}"
        );
    }
}

/// The resting small-on-large contact on the engine: a fine grain on a frozen large grain `frac` × its
/// static limit (tan θ = μr R*/r) off the apex with epsd rolling resistance. Returns the distance
/// it moved in the last 0.5 s of 1.5 s and its final angle (°); stops once it is below the large
/// grain's centre.
fn engine_rest(ratio: f64, frac: f64, sync: bool) -> (f64, f64) {
    let (rb, rs) = (0.0065, 0.0065 / ratio);
    let th = frac * (0.3 * ratio / (1.0 + ratio)).atan();
    let d = rb + rs - 1e-7;
    let mut p = Particles::default();
    p.push(1, 0, rb, RHO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let x0 = DVec3::new(d * th.sin(), 0.0, d * th.cos());
    p.push(3, 0, rs, RHO, x0, DVec3::ZERO, DVec3::ZERO);
    let dt = 0.15 * rayleigh_time(rs, RHO, E, NU);
    let mut params = SimParams::new(dt, 0.2 * rs);
    params.contact.rolling = RollingModel::Epsd;
    params.remove_below_z = None;
    params.synchronized_verlet = sync;
    let mut t = table();
    t.pairs[0].restitution = 0.1;
    t.pairs[0].friction = 0.6;
    t.pairs[0].rolling_friction = 0.3;
    t.pairs[0].rolling_damping = 0.3;
    let mut sim = Sim::new(p, vec![], t, params).unwrap();
    let fine = |s: &Sim| s.particles.x[s.index_of(3).unwrap()];
    let mut mark = x0;
    for step in 0..(1.5 / dt) as u64 {
        if step == (1.0 / dt) as u64 {
            mark = fine(&sim);
        }
        freeze(&mut sim, 0.5 * dt);
        sim.step().unwrap();
        if fine(&sim).z < 0.0 {
            break; // rolled off, below the large grain's centre
        }
    }
    let x = fine(&sim);
    ((x - mark).length(), x.x.atan2(x.z).to_degrees())
}

/// The resting small-on-large contact with epsd, on the engine, at ratios 1, 3, 13 and
/// with both schemes: at rest at 0.6× the static limit (moved < 0.1 µm in the last 0.5 s and
/// within 0.5° of where it was put), rolled off at 1.5×.
#[test]
fn small_grain_rests_on_a_large_one_with_epsd_with_both_schemes() {
    for ratio in [1.0, 3.0, 13.0] {
        let crit = (0.3f64 * ratio / (1.0 + ratio)).atan().to_degrees();
        for sync in [false, true] {
            let (moved, at) = engine_rest(ratio, 0.6, sync);
            let (_, above) = engine_rest(ratio, 1.5, sync);
            eprintln!(
                "epsd ratio {ratio} sync {sync}: 0.6× ({:.2}°): moved {moved:.2e} m, at {at:.3}°; 1.5× ends at {above:.1}°",
                0.6 * crit
            );
            assert!(moved < 1e-7, "ratio {ratio} sync {sync}: moved {moved}");
            assert!(
                (at - 0.6 * crit).abs() < 0.5,
                "ratio {ratio} sync {sync}: at {at}°"
            );
            assert!(
                above > 1.5 * crit + 5.0,
                "ratio {ratio} sync {sync}: {above}°"
            );
        }
    }
}

/// The saddle test in LIGGGHTS 3.8 (plain velocity Verlet, `fix nve/sphere`): the same three
/// grains, the fine one integrated and the two large ones still (`fix nve/sphere` on the fine
/// grain only), Hertz with history friction and no rolling resistance. LIGGGHTS holds the fine
/// grain on the saddle as long as plain repose does — the size-ratio error belongs to the scheme,
/// not to repose — at both time steps (README: 82.7° at 0.15 T_R, 76.0° at 0.0375 T_R).
#[test]
fn liggghts_leaves_the_saddle_at_the_angle_plain_repose_does() {
    if !repose_testkit::require_program(
        "liggghts_leaves_the_saddle_at_the_angle_plain_repose_does",
        &["liggghts"],
        "apt-get install -y liggghts",
    ) {
        return;
    }
    for dt_frac in [0.15, 0.0375] {
        let r = Run::new(Support::Saddle, 13.0, false, dt_frac);
        let ours = detach_deg(&run(r, &[]));
        let theirs = liggghts_saddle_detach_deg(r);
        eprintln!("saddle ratio 13, dt {dt_frac} T_R: repose {ours:.3}°, LIGGGHTS {theirs:.3}°");
        // measured: equal to 0.001° (82.678° and 76.044°)
        assert!(
            (ours - theirs).abs() < 0.05,
            "dt {dt_frac} T_R: repose {ours}° vs LIGGGHTS {theirs}°"
        );
    }
}

/// Runs the saddle test of `r` in LIGGGHTS; the angle (°) of the fine grain at the first step
/// with no contact.
fn liggghts_saddle_detach_deg(r: Run) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let dt = r.dt_frac * rayleigh_time(R_FINE, RHO, E, NU);
    let (rb, rho) = (r.rb(), r.rigid().rho);
    let l = 3.0 * rb;
    let deck = format!(
        "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\n\
         communicate single vel yes\nunits si\n\
         region domain block {a} {l} {a} {l} {a} {l} units box\ncreate_box 1 domain\n\
         neighbor {skin:e} bin\nneigh_modify delay 0\n\
         fix m1 all property/global youngsModulus peratomtype {E:e}\n\
         fix m2 all property/global poissonsRatio peratomtype {NU}\n\
         fix m3 all property/global coefficientRestitution peratomtypepair 1 0.5\n\
         fix m4 all property/global coefficientFriction peratomtypepair 1 {MU}\n\
         pair_style gran model hertz tangential history\npair_coeff * *\n\
         timestep {dt:e}\nfix grav all gravity {G} vector 0.0 0.0 -1.0\n\
         create_atoms 1 single {mrb:e} 0 0 units box\n\
         create_atoms 1 single {rb:e} 0 0 units box\n\
         create_atoms 1 single 0 {y:e} {z:e} units box\n\
         set atom 1 diameter {db:e} density {RHO}\nset atom 2 diameter {db:e} density {RHO}\n\
         set atom 3 diameter {df:e} density {RHO}\n\
         group fine id 3\nfix integr fine nve/sphere\n\
         compute cn all contact/atom\ncompute nc fine reduce max c_cn\n\
         variable t equal step*dt\nvariable yf equal y[3]\nvariable zf equal z[3]\n\
         variable ncv equal c_nc\nthermo 1000000\n\
         fix pr all print 1 \"${{t}} ${{yf}} ${{zf}} ${{ncv}}\" file saddle.txt screen no\n\
         run {steps}\n",
        a = -l,
        skin = 0.2 * R_FINE,
        mrb = -rb,
        y = rho * PHI0.sin(),
        z = rho * PHI0.cos(),
        db = 2.0 * rb,
        df = 2.0 * R_FINE,
        steps = (0.5 / dt) as u64,
    );
    std::fs::write(dir.path().join("in.saddle"), deck).unwrap();
    let out = std::process::Command::new("liggghts")
        .args(["-log", "none", "-in", "in.saddle"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "LIGGGHTS failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let text = std::fs::read_to_string(dir.path().join("saddle.txt")).unwrap();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let w: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        if w[0] > 0.0 && w[3] == 0.0 {
            return w[1].atan2(w[2]).to_degrees();
        }
    }
    panic!("the fine grain never left the saddle in LIGGGHTS");
}
