//! Fixed-work step runner for profiling and the LIGGGHTS comparison.
//!
//! `cargo run --release -p repose-dem --example steps -- [--n N] [--settle S] [--save F]
//! [--load F] [--dump F] [--steps K] [--collapse]`
//!
//! Builds the same settled 4 mm packing as `benches/step.rs` (or loads one saved with `--save`,
//! bincode of the whole `Sim`; `--dump` writes it as a LIGGGHTS `dump custom` file), then runs K steps with the cylinder kept (default) or removed
//! (`--collapse`) and prints one line: `steps K particles N wall_s T p_steps_per_s X rebuilds R`.
//! The fixed workload makes instruction counts (`valgrind --tool=callgrind`) comparable across
//! versions of the engine on a busy machine.

use std::time::Instant;

use glam::DVec3;
use rand::{Rng, SeedableRng};
use repose_dem::material::{Material, MaterialTable, PairProps, RollingModel};
use repose_dem::particles::Particles;
use repose_dem::sim::{Sim, SimParams};
use repose_dem::timestep::rayleigh_time;
use repose_dem::wall::{Wall, WallShape};

/// Grains on a jittered lattice in the 100 mm cylinder, settled under gravity for `settle_s`.
fn settled_packing(n: usize, settle_s: f64) -> Sim {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (r, rc) = (0.002, 0.05);
    let step = 2.2 * r;
    let mut p = Particles::default();
    let mut k = 0u64;
    'fill: for l in 0.. {
        for i in -12i32..=12 {
            for j in -12i32..=12 {
                let x = DVec3::new(i as f64 * step, j as f64 * step, r + l as f64 * step);
                if (x.x * x.x + x.y * x.y).sqrt() + r + 0.1 * r > rc {
                    continue;
                }
                let jitter = DVec3::new(rng.gen(), rng.gen(), 0.0) * (0.1 * r);
                p.push(k, 0, r, 2120.0, x + jitter, DVec3::ZERO, DVec3::ZERO);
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
            restitution: 0.1,
            friction: 0.6,
            rolling_friction: 0.3,
            rolling_damping: 0.3,
        },
    );
    let wall = |shape| Wall {
        shape,
        material: 0,
        velocity: DVec3::ZERO,
        active: true,
    };
    let walls = vec![
        wall(WallShape::Disc {
            center: DVec3::ZERO,
            radius: 0.06,
        }),
        wall(WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: rc,
            z_min: 0.0,
            z_max: 0.3,
        }),
    ];
    let dt = 0.15 * rayleigh_time(r, 2120.0, 5e6, 0.3);
    let mut params = SimParams::new(dt, 0.2 * r);
    params.contact.rolling = RollingModel::Cdt;
    let mut sim = Sim::new(p, walls, t, params).expect("valid packing");
    sim.run((settle_s / dt) as u64).expect("settling");
    sim
}

/// Value following `flag` in `args`, parsed.
fn arg<T: std::str::FromStr>(args: &[String], flag: &str) -> Option<T> {
    let k = args.iter().position(|a| a == flag)?;
    let v = args.get(k + 1)?;
    match v.parse() {
        Ok(x) => Some(x),
        Err(_) => {
            eprintln!("error: {flag}: cannot parse {v:?}");
            std::process::exit(2);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut sim = match arg::<String>(&args, "--load") {
        Some(f) => {
            let bytes = std::fs::read(&f).unwrap_or_else(|e| {
                eprintln!("error: {f}: {e}");
                std::process::exit(1)
            });
            let mut s: Sim = bincode::deserialize(&bytes).unwrap_or_else(|e| {
                eprintln!("error: {f}: not a saved packing: {e}");
                std::process::exit(1)
            });
            s.resync().expect("resync");
            s
        }
        None => settled_packing(
            arg(&args, "--n").unwrap_or(12_315),
            arg(&args, "--settle").unwrap_or(0.4),
        ),
    };
    if let Some(f) = arg::<String>(&args, "--save") {
        let bytes = bincode::serialize(&sim).expect("serialise");
        std::fs::write(&f, bytes).unwrap_or_else(|e| {
            eprintln!("error: {f}: {e}");
            std::process::exit(1)
        });
    }
    if let Some(f) = arg::<String>(&args, "--dump") {
        // LIGGGHTS needs ids ≥ 1; the bench packing numbers its grains from 0
        let mut atoms = repose_dem::dump::atoms_of(&sim.particles, |_| true);
        atoms.iter_mut().for_each(|a| a.id += 1);
        repose_dem::dump::write_atoms(std::path::Path::new(&f), sim.step_count, &atoms)
            .unwrap_or_else(|e| {
                eprintln!("error: {e}");
                std::process::exit(1)
            });
    }
    if args.iter().any(|a| a == "--collapse") {
        sim.set_wall_active(1, false);
    }
    let steps: u64 = arg(&args, "--steps").unwrap_or(200);
    let r0 = sim.rebuild_count();
    let t = Instant::now();
    sim.run(steps).expect("run");
    let wall_s = t.elapsed().as_secs_f64();
    let n = sim.particles.len();
    println!(
        "steps {steps} particles {n} wall_s {wall_s:.4} p_steps_per_s {:.4e} rebuilds {} pairs {} contacts {} threads {}",
        steps as f64 * n as f64 / wall_s,
        sim.rebuild_count() - r0,
        sim.pair_count(),
        sim.contact_count(),
        rayon::current_num_threads()
    );
}
