//! Physics of the DEM engine against analytic results (SPEC §2–3).

use glam::DVec3;
use repose_dem::contact::{hertz_force, hertz_mindlin, ContactHistory, ContactInput};
use repose_dem::error::SimError;
use repose_dem::material::{
    beta, effective_shear, effective_youngs, Material, MaterialTable, PairProps, RollingModel,
};
use repose_dem::particles::Particles;
use repose_dem::sim::{Sim, SimParams};
use repose_dem::timestep::rayleigh_time;
use repose_dem::wall::{Wall, WallShape};

const R: f64 = 0.002;
const RHO: f64 = 2120.0;
const G: f64 = 9.81;

fn coke() -> Material {
    Material {
        density: RHO,
        youngs_modulus: 5e6,
        poisson_ratio: 0.3,
    }
}

fn table(e: f64, mu_s: f64, mu_r: f64) -> MaterialTable {
    MaterialTable::single(
        coke(),
        PairProps {
            restitution: e,
            friction: mu_s,
            rolling_friction: mu_r,
            rolling_damping: 0.3,
        },
    )
}

fn t_r() -> f64 {
    rayleigh_time(R, RHO, 5e6, 0.3)
}

fn params(dt: f64, rolling: RollingModel, gravity: DVec3) -> SimParams {
    let mut p = SimParams::new(dt, 0.2 * R);
    p.contact.rolling = rolling;
    p.gravity = gravity;
    p
}

fn plate(radius: f64) -> Wall {
    Wall {
        shape: WallShape::Disc {
            center: DVec3::ZERO,
            radius,
        },
        material: 0,
        velocity: DVec3::ZERO,
        active: true,
    }
}

fn e_star() -> f64 {
    effective_youngs(&coke(), &coke())
}

fn mass(r: f64) -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Overlap of a sphere resting on a wall under gravity g: m g = 4/3 E* √R δ^{3/2}.
fn rest_overlap(r: f64, g: f64) -> f64 {
    (mass(r) * g / (4.0 / 3.0 * e_star() * r.sqrt())).powf(2.0 / 3.0)
}

fn single(x: DVec3, v: DVec3, w: DVec3) -> Particles {
    let mut p = Particles::default();
    p.push(1, 0, R, RHO, x, v, w);
    p
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn hertz_force_for_a_given_overlap() {
    let delta = 4e-5;
    // sphere on the plate, no gravity: the initial force is the Hertz force.
    let p = single(DVec3::new(0.0, 0.0, R - delta), DVec3::ZERO, DVec3::ZERO);
    let sim = Sim::new(
        p,
        vec![plate(0.06)],
        table(0.5, 0.5, 0.0),
        params(1e-6, RollingModel::None, DVec3::ZERO),
    )
    .unwrap();
    let expect = 4.0 / 3.0 * e_star() * R.sqrt() * delta.powf(1.5);
    assert!(
        rel(sim.particles.force[0].z, expect) < 1e-12,
        "{} vs {expect}",
        sim.particles.force[0].z
    );
    // two spheres of radii R and 2R: R* = 2R/3, equal and opposite forces along the line of centres.
    let mut p = Particles::default();
    p.push(1, 0, R, RHO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let d = (3.0 * R - delta) / 3f64.sqrt();
    p.push(
        2,
        0,
        2.0 * R,
        RHO,
        DVec3::splat(d),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let sim = Sim::new(
        p,
        vec![],
        table(0.5, 0.5, 0.0),
        params(1e-6, RollingModel::None, DVec3::ZERO),
    )
    .unwrap();
    let expect = 4.0 / 3.0 * e_star() * (2.0 * R / 3.0).sqrt() * delta.powf(1.5);
    let a = sim.index_of(1).unwrap();
    let b = sim.index_of(2).unwrap();
    let f = sim.particles.force[a];
    assert!(rel(f.length(), expect) < 1e-9, "{} vs {expect}", f.length());
    assert!(
        (f.normalize() + DVec3::ONE.normalize()).length() < 1e-9,
        "pushes 1 away from 2"
    );
    assert_eq!(sim.particles.force[b], -f);
}

/// Run a head-on collision of two equal spheres (no gravity) and return v_out / v_in.
fn binary_restitution(e: f64, speed: f64) -> f64 {
    let mut p = Particles::default();
    let gap = 1e-5;
    p.push(
        1,
        0,
        R,
        RHO,
        DVec3::new(-R - gap, 0.0, 0.0),
        DVec3::new(speed, 0.0, 0.0),
        DVec3::ZERO,
    );
    p.push(
        2,
        0,
        R,
        RHO,
        DVec3::new(R + gap, 0.0, 0.0),
        DVec3::new(-speed, 0.0, 0.0),
        DVec3::ZERO,
    );
    let mut sim = Sim::new(
        p,
        vec![],
        table(e, 0.5, 0.0),
        params(2e-7, RollingModel::None, DVec3::ZERO),
    )
    .unwrap();
    let mut touched = false;
    for _ in 0..200_000 {
        sim.step().unwrap();
        let c = sim.contact_count();
        if c > 0 {
            touched = true;
        } else if touched {
            let a = sim.index_of(1).unwrap();
            let b = sim.index_of(2).unwrap();
            let v_rel = sim.particles.v[b].x - sim.particles.v[a].x;
            return v_rel / (2.0 * speed);
        }
    }
    panic!("collision did not finish");
}

#[test]
fn restitution_of_binary_collision() {
    for e in [0.1, 0.5, 0.9] {
        for speed in [0.1, 1.0] {
            let got = binary_restitution(e, speed);
            eprintln!("binary e = {e}, v = {speed}: measured {got}");
            assert!(rel(got, e) < 0.03, "e = {e}, v = {speed}: measured {got}");
        }
    }
}

#[test]
fn restitution_of_sphere_dropped_on_plate() {
    for e in [0.1, 0.5, 0.9] {
        let v_in = 2.0;
        let p = single(
            DVec3::new(0.0, 0.0, R + 1e-5),
            DVec3::new(0.0, 0.0, -v_in),
            DVec3::ZERO,
        );
        let g = DVec3::new(0.0, 0.0, -G);
        let mut sim = Sim::new(
            p,
            vec![plate(0.06)],
            table(e, 0.5, 0.0),
            params(2e-7, RollingModel::None, g),
        )
        .unwrap();
        let mut before = None;
        let mut after = None;
        for _ in 0..200_000 {
            let v = sim.particles.v[0].z;
            sim.step().unwrap();
            if sim.contact_count() > 0 {
                before.get_or_insert(v);
            } else if before.is_some() {
                after = Some(sim.particles.v[0].z);
                break;
            }
        }
        let got = after.expect("bounced") / -before.unwrap();
        eprintln!("plate e = {e}: measured {got}");
        assert!(rel(got, e) < 0.03, "e = {e}: measured {got}");
    }
}

#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths() {
    let v0 = 0.5;
    let z = R - rest_overlap(R, G);
    let p = single(
        DVec3::new(0.0, 0.0, z),
        DVec3::new(v0, 0.0, 0.0),
        DVec3::ZERO,
    );
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.05 * t_r();
    let mut sim = Sim::new(
        p,
        vec![plate(1.0)],
        table(0.5, 0.3, 0.0),
        params(dt, RollingModel::None, g),
    )
    .unwrap();
    // slip ends after t = (2/7) v0 / (μ g) ≈ 0.049 s
    sim.run((0.15 / dt) as u64).unwrap();
    let v = sim.particles.v[0];
    let w = sim.particles.omega[0];
    eprintln!("rolling: v/v0 = {} (5/7 = {})", v.x / v0, 5.0 / 7.0);
    assert!(rel(v.x, 5.0 / 7.0 * v0) < 0.01, "v = {v:?}");
    assert!(rel(w.y * R, v.x) < 0.01, "rolls without slip: ω = {w:?}");
}

/// Sphere on a plane tilted by `deg` (gravity tilted instead), μs = 0.4, strong epsd rolling
/// resistance (μr = 1 > μs, so it cannot roll). Returns (displacement in the last 0.1 s, its
/// mean acceleration over that time).
fn incline(deg: f64) -> (f64, f64) {
    let th = deg.to_radians();
    let g = G * DVec3::new(th.sin(), 0.0, -th.cos());
    let z = R - rest_overlap(R, G * th.cos());
    let p = single(DVec3::new(0.0, 0.0, z), DVec3::ZERO, DVec3::ZERO);
    let dt = 0.1 * t_r();
    let mut sim = Sim::new(
        p,
        vec![plate(10.0)],
        table(0.5, 0.4, 1.0),
        params(dt, RollingModel::Epsd, g),
    )
    .unwrap();
    let n = (0.1 / dt) as u64;
    sim.run(n).unwrap();
    let (x1, v1) = (sim.particles.x[0].x, sim.particles.v[0].x);
    sim.run(n).unwrap();
    let (x2, v2) = (sim.particles.x[0].x, sim.particles.v[0].x);
    (x2 - x1, (v2 - v1) / (n as f64 * dt))
}

#[test]
fn incline_sticks_below_atan_mu_and_slides_above() {
    let crit = 0.4f64.atan().to_degrees(); // 21.8°
    let (dx0, _) = incline(crit - 2.0);
    assert!(dx0.abs() < 1e-7, "sticks: moved {dx0} m");
    let deg = crit + 4.0;
    let (dx, a) = incline(deg);
    let th = deg.to_radians();
    let expect = G * (th.sin() - 0.4 * th.cos());
    assert!(dx > 1e-3, "slides: moved {dx} m");
    eprintln!("incline: stick dx = {dx0}, slide a = {a} vs {expect}");
    assert!(rel(a, expect) < 0.03, "acceleration {a} vs {expect}");
}

/// A sphere rolling without slip at v0 on the plate, rolling resistance μr: returns distance to rest.
fn rolling_stop_distance(model: RollingModel, mu_r: f64, v0: f64) -> f64 {
    let z = R - rest_overlap(R, G);
    // rolling in +x: ω = (v0/R) ŷ (contact point velocity v + ω × (−R ẑ) = 0)
    let p = single(
        DVec3::new(0.0, 0.0, z),
        DVec3::new(v0, 0.0, 0.0),
        DVec3::new(0.0, v0 / R, 0.0),
    );
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.1 * t_r();
    let mut sim = Sim::new(
        p,
        vec![plate(1.0)],
        table(0.5, 0.8, mu_r),
        params(dt, model, g),
    )
    .unwrap();
    let t_stop = v0 / (5.0 / 7.0 * mu_r * G);
    sim.run((2.0 * t_stop / dt) as u64).unwrap();
    assert!(
        sim.particles.v[0].length() < 1e-3 * v0,
        "came to rest: {:?}",
        sim.particles.v[0]
    );
    sim.particles.x[0].x
}

// Derivation of the stopping distance. Sphere of mass m, radius R, I = 2/5 m R², rolling in +x
// with speed v and spin Ω about +y (v = RΩ). At rest-like contact kn δn equals the elastic normal
// force m g, so the cdt torque is M = −μr m g R ŷ (R* = R for a wall); epsd at its cap gives the
// same μr R |Fn| (|Fn| = m g, the dashpot is off at the cap). The contact friction F x̂ gives the
// torque (−R ẑ) × F x̂ = −R F ŷ. Hence m v̇ = F and I Ω̇ = −R F − μr m g R. Rolling without slip,
// v̇ = R Ω̇, so I Ω̇ = −m R² Ω̇ − μr m g R, i.e. a = v̇ = −μr m g R² / (I + m R²) = −(5/7) μr g.
// Distance to rest: s = v0² / (2|a|) = 7 v0² / (10 μr g).
#[test]
fn rolling_resistance_stops_sphere_within_predicted_distance() {
    let (mu_r, v0) = (0.1, 0.2);
    let expect = 7.0 * v0 * v0 / (10.0 * mu_r * G);
    for model in [RollingModel::Cdt, RollingModel::Epsd] {
        let s = rolling_stop_distance(model, mu_r, v0);
        eprintln!("{model:?}: stopped after {s} m, predicted {expect} m");
        assert!(
            rel(s, expect) < 0.03,
            "{model:?}: stopped after {s} m, predicted {expect} m"
        );
    }
}

/// Total energy: kinetic + gravitational + Hertz elastic.
fn total_energy(sim: &Sim) -> f64 {
    let (t, r) = sim.kinetic_energy();
    let pot: f64 = (0..sim.particles.len())
        .map(|k| -sim.particles.mass[k] * sim.params.gravity.dot(sim.particles.x[k]))
        .sum();
    t + r + pot + sim.elastic_energy()
}

#[test]
fn energy_is_conserved_without_damping_and_friction() {
    // 27 grains in a cylinder on the plate, bouncing off each other and the walls (e = 1, μ = 0).
    let mut p = Particles::default();
    let mut k = 0;
    for i in 0..3 {
        for j in 0..3 {
            for l in 0..3 {
                let x = DVec3::new(i as f64 - 1.0, j as f64 - 1.0, l as f64 + 0.6) * 2.6 * R;
                let v = DVec3::new(
                    ((k * 7) % 5) as f64 - 2.0,
                    ((k * 3) % 5) as f64 - 2.0,
                    ((k * 11) % 5) as f64 - 2.0,
                ) * 0.05;
                p.push(k, 0, R, RHO, x, v, DVec3::ZERO);
                k += 1;
            }
        }
    }
    let cyl = Wall {
        shape: WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: 5.0 * R,
            z_min: 0.0,
            z_max: 0.1,
        },
        material: 0,
        velocity: DVec3::ZERO,
        active: true,
    };
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.05 * t_r();
    let mut sim = Sim::new(
        p,
        vec![plate(0.06), cyl],
        table(1.0, 0.0, 0.0),
        params(dt, RollingModel::None, g),
    )
    .unwrap();
    let e0 = total_energy(&sim);
    let mut worst: f64 = 0.0;
    let mut contacts = 0;
    for _ in 0..10_000 {
        sim.step().unwrap();
        contacts += sim.contact_count();
        worst = worst.max((total_energy(&sim) - e0).abs() / e0);
    }
    assert!(
        contacts > 10_000,
        "the test exercises contacts ({contacts})"
    );
    eprintln!("energy: worst relative drift {worst}, contacts {contacts}");
    assert!(worst < 1e-4, "relative energy drift {worst}");
}

fn momenta(sim: &Sim) -> (DVec3, DVec3, DVec3) {
    let p = &sim.particles;
    let mut lin = DVec3::ZERO;
    let mut ang = DVec3::ZERO;
    let mut spin = DVec3::ZERO;
    for k in 0..p.len() {
        lin += p.mass[k] * p.v[k];
        ang += p.x[k].cross(p.mass[k] * p.v[k]) + p.inertia[k] * p.omega[k];
        spin += p.inertia[k] * p.omega[k];
    }
    (lin, ang, spin)
}

fn oblique(mu_s: f64, model: RollingModel) -> Sim {
    let mut p = Particles::default();
    p.push(
        1,
        0,
        R,
        RHO,
        DVec3::new(-0.0025, 0.0011, 0.0003),
        DVec3::new(0.8, 0.0, 0.05),
        DVec3::new(30.0, -50.0, 10.0),
    );
    p.push(
        2,
        0,
        1.5 * R,
        RHO,
        DVec3::new(0.0025, -0.001, 0.0),
        DVec3::new(-0.4, 0.1, 0.0),
        DVec3::new(0.0, 20.0, -40.0),
    );
    Sim::new(
        p,
        vec![],
        table(0.5, mu_s, 0.2),
        params(1e-6, model, DVec3::ZERO),
    )
    .unwrap()
}

#[test]
fn momentum_conserved_in_oblique_collision() {
    // Frictionless: linear and angular momentum to round-off.
    let mut sim = oblique(0.0, RollingModel::None);
    let (l0, a0, _) = momenta(&sim);
    let mut touched = 0;
    for _ in 0..5000 {
        sim.step().unwrap();
        touched += sim.contact_count();
    }
    assert!(touched > 50, "they collide");
    let (l1, a1, _) = momenta(&sim);
    assert!(
        (l1 - l0).length() < 1e-14 * l0.length().max(1e-6),
        "{l0} -> {l1}"
    );
    assert!((a1 - a0).length() < 1e-12 * a0.length(), "{a0} -> {a1}");

    // With friction and rolling resistance: linear and angular momentum to round-off. The
    // friction torques use the contact-point lever arms Rᵢ − δ/2 and Rⱼ − δ/2, which add up to the
    // centre distance, so the friction couple balances the moment of the pair force exactly
    // (SPEC's full radii Rᵢ would lose −∫ δ n × Ft dt).
    for model in [RollingModel::None, RollingModel::Cdt, RollingModel::Epsd] {
        let mut sim = oblique(0.5, model);
        let (l0, a0, s0) = momenta(&sim);
        for _ in 0..5000 {
            sim.step().unwrap();
        }
        let (l1, a1, s1) = momenta(&sim);
        assert!(
            (l1 - l0).length() < 1e-14 * l0.length(),
            "{model:?}: {l0} -> {l1}"
        );
        let exchanged = (s1 - s0).length();
        assert!(exchanged > 1e-3 * s0.length(), "friction acted");
        eprintln!(
            "{model:?}: |ΔP| = {}, |ΔL| = {}, |L| = {}, spin exchanged {exchanged}",
            (l1 - l0).length(),
            (a1 - a0).length(),
            a0.length()
        );
        assert!(
            (a1 - a0).length() < 1e-12 * a0.length(),
            "{model:?}: ΔL = {} is not round-off (|L| = {})",
            (a1 - a0).length(),
            a0.length()
        );
    }
}

#[test]
fn coulomb_limit_stick_and_slip() {
    let inp = |vt: f64| ContactInput {
        n: DVec3::Z,
        delta: 1e-5,
        v_rel: DVec3::new(vt, 0.0, 0.0),
        r_eff: R,
        m_eff: mass(R),
        e_star: e_star(),
        g_star: effective_shear(&coke(), &coke()),
        damping: -2.0 * (5.0f64 / 6.0).sqrt() * beta(0.5),
        mu_s: 0.5,
        limit_force: false,
    };
    let fn_ = hertz_force(e_star(), R, 1e-5);
    let kt = 8.0 * effective_shear(&coke(), &coke()) * (R * 1e-5).sqrt();
    let mut h = ContactHistory::default();
    // Stick: a tangential displacement below the limit gives the spring force.
    let xi_stick = 0.9 * 0.5 * fn_ / kt;
    h.xi = DVec3::new(xi_stick, 0.0, 0.0);
    let o = hertz_mindlin(&inp(0.0), &mut h, 1e-6);
    assert!(!o.sliding);
    assert!(rel(o.f_t.x, -kt * xi_stick) < 1e-12);
    // Slip: beyond the limit the force is capped at μ|Fn| and ξ is reset to −Ft/kt.
    h.xi = DVec3::new(3.0 * xi_stick, 0.0, 0.0);
    let o = hertz_mindlin(&inp(0.0), &mut h, 1e-6);
    assert!(o.sliding);
    assert!(rel(o.f_t.length(), 0.5 * fn_) < 1e-12);
    assert!((h.xi + o.f_t / kt).length() < 1e-18);
    // While sliding there is no damping: a large vt does not change |Ft|.
    let o = hertz_mindlin(&inp(0.5), &mut h, 1e-6);
    assert!(o.sliding && rel(o.f_t.length(), 0.5 * fn_) < 1e-12);
    // In stick the dashpot acts: Ft = −kt ξ − γt vt.
    let mut h = ContactHistory::default();
    let o = hertz_mindlin(&inp(1e-4), &mut h, 1e-6);
    let gamma_t = -2.0 * (5.0f64 / 6.0).sqrt() * beta(0.5) * (kt * mass(R)).sqrt();
    assert!(!o.sliding);
    assert!(rel(o.f_t.x, -kt * 1e-10 - gamma_t * 1e-4) < 1e-12);
}

#[test]
fn grain_beyond_the_disc_rim_falls_past_and_is_removed() {
    let mut p = Particles::default();
    p.push(
        1,
        0,
        R,
        RHO,
        DVec3::new(0.065, 0.0, R),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    p.push(
        2,
        0,
        R,
        RHO,
        DVec3::new(0.03, 0.0, R - rest_overlap(R, G)),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.15 * t_r();
    let mut sim = Sim::new(
        p,
        vec![plate(0.06)],
        table(0.5, 0.5, 0.0),
        params(dt, RollingModel::Cdt, g),
    )
    .unwrap();
    sim.run((0.2 / dt) as u64).unwrap(); // free fall to −0.05 m takes 0.1 s
    assert_eq!(sim.removed, 1);
    assert_eq!(sim.particles.id, vec![2]);
    assert!(
        (sim.particles.x[0].z - (R - rest_overlap(R, G))).abs() < 1e-6,
        "the other rests on the plate"
    );
}

fn cylinder(z_min: f64, vz: f64) -> Wall {
    Wall {
        shape: WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: 0.01,
            z_min,
            z_max: z_min + 0.1,
        },
        material: 0,
        velocity: DVec3::new(0.0, 0.0, vz),
        active: true,
    }
}

fn cup_of_grains() -> Particles {
    let mut p = Particles::default();
    for k in 0..12 {
        let a = k as f64 * 2.4;
        let x = DVec3::new(0.005 * a.cos(), 0.005 * a.sin(), R + 0.0045 * k as f64);
        p.push(
            k,
            0,
            R,
            RHO,
            x,
            DVec3::new(0.3 * a.sin(), -0.3 * a.cos(), 0.0),
            DVec3::ZERO,
        );
    }
    p
}

fn max_rho(sim: &Sim) -> f64 {
    let p = &sim.particles;
    (0..p.len())
        .map(|k| (p.x[k].x * p.x[k].x + p.x[k].y * p.x[k].y).sqrt() + p.radius[k])
        .fold(0.0, f64::max)
}

#[test]
fn cylinder_contains_grains_and_lifting_or_removing_it_releases_them() {
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.15 * t_r();
    let walls = vec![plate(0.06), cylinder(0.0, 0.0)];
    let mut sim = Sim::new(
        cup_of_grains(),
        walls.clone(),
        table(0.3, 0.5, 0.1),
        params(dt, RollingModel::Epsd, g),
    )
    .unwrap();
    sim.run((0.3 / dt) as u64).unwrap();
    assert_eq!(sim.particles.len(), 12);
    assert!(max_rho(&sim) < 0.01 + 2e-4, "contained: {}", max_rho(&sim));

    // Removed at once: grains spread beyond the former wall.
    let mut off = sim.clone();
    off.set_wall_active(1, false);
    off.run((0.3 / dt) as u64).unwrap();
    assert!(
        max_rho(&off) > 0.012,
        "spread after removal: {}",
        max_rho(&off)
    );

    // Lifted at 0.2 m/s: the wall moves by v·t exactly and the grains flow out under it.
    let mut lift = sim.clone();
    lift.set_wall_velocity(1, DVec3::new(0.0, 0.0, 0.2));
    let n = (0.3 / dt) as u64;
    lift.run(n).unwrap();
    let WallShape::Cylinder { z_min, .. } = lift.walls[1].shape else {
        unreachable!()
    };
    assert!(
        (z_min - 0.2 * dt * n as f64).abs() < 1e-12,
        "z_min = {z_min}"
    );
    assert!(max_rho(&lift) > 0.012, "flowed out: {}", max_rho(&lift));
}

#[test]
fn blow_up_is_reported_with_step_and_particle() {
    // Two grains overlapping by half a radius with a huge time step.
    let mut p = Particles::default();
    p.push(10, 0, R, RHO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    p.push(
        11,
        0,
        R,
        RHO,
        DVec3::new(1.5 * R, 0.0, 0.0),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let mut pr = params(5.0 * t_r(), RollingModel::None, DVec3::ZERO);
    pr.max_speed = 5.0;
    let mut sim = Sim::new(p, vec![], table(0.9, 0.5, 0.0), pr).unwrap();
    let err = sim.run(1000).unwrap_err();
    match &err {
        SimError::BlewUp { step, id, .. } => {
            assert!(*step >= 1);
            assert!(*id == 10 || *id == 11);
        }
        e => panic!("unexpected {e}"),
    }
    assert!(err.to_string().contains("blew up at step"));
}

#[test]
fn invalid_input_names_the_problem() {
    let mut p = single(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    p.radius[0] = -0.001;
    let err = Sim::new(
        p,
        vec![],
        table(0.5, 0.5, 0.0),
        params(1e-6, RollingModel::None, DVec3::ZERO),
    )
    .unwrap_err();
    assert!(err.to_string().contains("particle 1: radius"), "{err}");

    let mut p = single(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    p.push(1, 0, R, RHO, DVec3::X, DVec3::ZERO, DVec3::ZERO);
    let err = Sim::new(
        p,
        vec![],
        table(0.5, 0.5, 0.0),
        params(1e-6, RollingModel::None, DVec3::ZERO),
    )
    .unwrap_err();
    assert!(err.to_string().contains("id 1 is used twice"), "{err}");

    let p = single(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let mut w = plate(0.06);
    w.material = 3;
    let err = Sim::new(
        p,
        vec![w],
        table(0.5, 0.5, 0.0),
        params(1e-6, RollingModel::None, DVec3::ZERO),
    )
    .unwrap_err();
    assert!(err.to_string().contains("wall 0: material 3"), "{err}");

    let p = single(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let err = Sim::new(
        p,
        vec![],
        table(0.5, 0.5, 0.0),
        params(f64::NAN, RollingModel::None, DVec3::ZERO),
    )
    .unwrap_err();
    assert!(err.to_string().contains("dt"), "{err}");
}

#[test]
fn particles_added_through_the_fields_are_picked_up() {
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.15 * t_r();
    let z = R - rest_overlap(R, G);
    let mut sim = Sim::new(
        single(DVec3::new(0.0, 0.0, z), DVec3::ZERO, DVec3::ZERO),
        vec![plate(0.06)],
        table(0.5, 0.5, 0.0),
        params(dt, RollingModel::None, g),
    )
    .unwrap();
    sim.run(10).unwrap();
    // drop a second grain onto the first
    sim.particles.push(
        2,
        0,
        R,
        RHO,
        DVec3::new(0.0, 0.0, z + 2.0 * R + 0.001),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    sim.run((0.2 / dt) as u64).unwrap();
    let top = sim.index_of(2).unwrap();
    let gap = sim.particles.x[top].z - sim.particles.x[1 - top].z;
    assert!(
        gap < 2.0 * R && gap > 1.9 * R,
        "stacked: centre distance {gap}"
    );
    // a bad particle added later is refused with its id
    sim.particles
        .push(3, 0, -1.0, RHO, DVec3::ONE, DVec3::ZERO, DVec3::ZERO);
    let err = sim.step().unwrap_err();
    assert!(err.to_string().contains("particle 3: radius"), "{err}");
}

/// The size-ratio problem: a small grain resting on a large one at size ratio `ratio`, off the apex by `deg`
/// (tan deg < μs, so it must stick). Returns the small grain's largest speed over the last half
/// second, how far it moved relative to the large grain, and its angle from the apex at the end (°).
fn small_on_large(ratio: f64, deg: f64, rolling: RollingModel) -> (f64, f64, f64) {
    let (r_big, r_small) = (0.0065, 0.0065 / ratio);
    let th = deg.to_radians();
    let mut p = Particles::default();
    // The large grain is 1000× denser (material 1) so that it stays put on the plate at any ratio.
    let zb =
        r_big - (1000.0 * mass(r_big) * G / (4.0 / 3.0 * e_star() * r_big.sqrt())).powf(2.0 / 3.0);
    p.push(
        1,
        1,
        r_big,
        1000.0 * RHO,
        DVec3::new(0.0, 0.0, zb),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let d = r_big + r_small - 1e-7;
    p.push(
        2,
        0,
        r_small,
        RHO,
        DVec3::new(d * th.sin(), 0.0, zb + d * th.cos()),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let g = DVec3::new(0.0, 0.0, -G);
    let dt = 0.15 * rayleigh_time(r_small, RHO, 5e6, 0.3);
    let mut t = table(0.1, 0.6, 0.3);
    t.materials.push(Material {
        density: 1000.0 * RHO,
        ..coke()
    });
    t.pairs = vec![t.pairs[0]; 4];
    let mut sim = Sim::new(p, vec![plate(0.06)], t, params(dt, rolling, g)).unwrap();
    sim.run((1.0 / dt) as u64).unwrap(); // the heavy grain's rocking decays slowly
    let rel_pos = |s: &Sim| {
        let (a, b) = (s.index_of(1).unwrap(), s.index_of(2).unwrap());
        s.particles.x[b] - s.particles.x[a]
    };
    let r0 = rel_pos(&sim);
    let mut vmax: f64 = 0.0;
    for _ in 0..(0.5 / dt) as u64 {
        sim.step().unwrap();
        vmax = vmax.max(sim.particles.v[sim.index_of(2).unwrap()].length());
    }
    let r1 = rel_pos(&sim);
    (vmax, (r1 - r0).length(), r1.x.atan2(r1.z).to_degrees())
}

// Static limit of a small grain (radius r) on a fixed large one, placed θ off the apex: gravity
// pulls it along the surface with m g sin θ, which friction F must carry (F ≤ μs m g cos θ); F acts
// at lever r about the small grain's centre and only the rolling torque M ≤ μr R* |Fn| balances it:
// m g sin θ · r ≤ μr R* m g cos θ, so it rests while tan θ ≤ μr R*/r = μr · ratio/(1 + ratio)
// (and tan θ ≤ μs). Above that it rolls off.
#[test]
fn small_grain_rests_on_large_grain_up_to_size_ratio_13() {
    for ratio in [1.0, 3.0, 13.0] {
        let crit = (0.3f64 * ratio / (1.0 + ratio)).atan().to_degrees();
        let deg = 0.6 * crit;
        let (vmax, moved, at) = small_on_large(ratio, deg, RollingModel::Epsd);
        eprintln!("epsd ratio {ratio}, {deg:.2}° (limit {crit:.2}°): v_max {vmax:.3e} m/s, moved {moved:.3e} m, at {at:.3}°");
        assert!(
            (at - deg).abs() < 0.5,
            "ratio {ratio}: still where it was put: {at}° vs {deg}°"
        );
        assert!(
            vmax < 1e-6 && moved < 1e-7,
            "ratio {ratio}: at rest: v_max {vmax}, moved {moved}"
        );
        let deg = 1.5 * crit;
        let (_, _, at) = small_on_large(ratio, deg, RollingModel::Epsd);
        eprintln!("epsd ratio {ratio}, {deg:.2}°: ends at {at:.3}°");
        assert!(
            at > deg + 5.0,
            "ratio {ratio}: above the limit it rolls off ({at}°)"
        );
    }
}

// The same resting contact with cdt does not stay put: cdt's torque switches sign with ωr one step
// late, so the grain creeps at a rate proportional to dt — a property of the model, shared by
// LIGGGHTS 3.8 in the same two-grain deck. See `cdt_creep_is_proportional_to_dt` in
// tests/size_ratio.rs.
