//! Same input, same output bit for bit: for 1 or 2 threads, and across a bincode checkpoint.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use repose_dem::material::{Material, MaterialTable, PairProps, RollingModel};
use repose_dem::particles::Particles;
use repose_dem::sim::{Sim, SimParams};
use repose_dem::timestep::rayleigh_time;
use repose_dem::wall::{Wall, WallShape};

/// A dense, polydisperse, jittered lattice of ~`n` grains in a cylinder on the plate, moving.
fn packing(n: usize, rolling: RollingModel, seed: u64) -> Sim {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (r_max, rc) = (0.0025, 0.035);
    let step = 2.0 * r_max;
    let mut p = Particles::default();
    let mut k = 0u64;
    'fill: for l in 0.. {
        for i in -7i32..=7 {
            for j in -7i32..=7 {
                let x = DVec3::new(i as f64 * step, j as f64 * step, r_max + l as f64 * step);
                if (x.x * x.x + x.y * x.y).sqrt() + r_max > rc {
                    continue;
                }
                let r = rng.gen_range(0.0015..r_max);
                let jitter = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * (r_max - r);
                let v = DVec3::new(
                    rng.gen_range(-0.1..0.1),
                    rng.gen_range(-0.1..0.1),
                    rng.gen_range(-0.1..0.1),
                );
                p.push(k * 7 + 3, 0, r, 2120.0, x + jitter, v, DVec3::ZERO);
                k += 1;
                if k as usize == n {
                    break 'fill;
                }
            }
        }
    }
    let mat = Material {
        density: 2120.0,
        youngs_modulus: 5e6,
        poisson_ratio: 0.3,
    };
    let t = MaterialTable::single(
        mat,
        PairProps {
            restitution: 0.3,
            friction: 0.6,
            rolling_friction: 0.3,
            rolling_damping: 0.3,
        },
    );
    let walls = vec![
        Wall {
            shape: WallShape::Disc {
                center: DVec3::ZERO,
                radius: 0.05,
            },
            material: 0,
            velocity: DVec3::ZERO,
            active: true,
        },
        Wall {
            shape: WallShape::Cylinder {
                center_xy: [0.0, 0.0],
                radius: rc,
                z_min: 0.0,
                z_max: 0.2,
            },
            material: 0,
            velocity: DVec3::ZERO,
            active: true,
        },
    ];
    let mut params = SimParams::new(0.15 * rayleigh_time(0.0015, 2120.0, 5e6, 0.3), 0.0005);
    params.contact.rolling = rolling;
    Sim::new(p, walls, t, params).unwrap()
}

fn state(sim: &Sim) -> Vec<u8> {
    bincode::serialize(sim).unwrap()
}

fn run_in_pool(threads: usize, rolling: RollingModel, steps: u64) -> Sim {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        // settle (0.15 s), then lift the cylinder fast and follow the collapse
        let mut sim = packing(1500, rolling, 42);
        sim.run(6000).unwrap();
        sim.set_wall_velocity(1, DVec3::new(0.0, 0.0, 0.5));
        sim.run(steps).unwrap();
        sim
    })
}

#[test]
fn one_and_two_threads_give_identical_state() {
    for rolling in [RollingModel::Cdt, RollingModel::Epsd] {
        let a = run_in_pool(1, rolling, 400);
        let b = run_in_pool(2, rolling, 400);
        assert!(
            a.rebuild_count() > 2,
            "the run re-sorts and rebuilds ({})",
            a.rebuild_count()
        );
        eprintln!(
            "{rolling:?}: {} contacts, {} rebuilds",
            a.contact_count(),
            a.rebuild_count()
        );
        assert!(
            a.contact_count() > 1500,
            "dense: {} contacts",
            a.contact_count()
        );
        assert_eq!(a.particles, b.particles, "{rolling:?}: particles differ");
        assert_eq!(state(&a), state(&b), "{rolling:?}: full state differs");
    }
}

#[test]
fn checkpoint_resumes_bit_identically() {
    let mut full = packing(300, RollingModel::Epsd, 7);
    full.run(300).unwrap();

    let mut first = packing(300, RollingModel::Epsd, 7);
    first.run(137).unwrap();
    let bytes = state(&first);
    drop(first);
    let mut resumed: Sim = bincode::deserialize(&bytes).unwrap();
    resumed.run(163).unwrap();
    assert_eq!(resumed.step_count, 300);
    assert_eq!(state(&resumed), state(&full));
}

#[test]
fn different_seeds_differ() {
    // Guards the comparisons above against comparing trivially equal states.
    let mut a = packing(200, RollingModel::Cdt, 1);
    let mut b = packing(200, RollingModel::Cdt, 2);
    a.run(10).unwrap();
    b.run(10).unwrap();
    assert_ne!(state(&a), state(&b));
}
