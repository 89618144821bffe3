//! One DEM step on a settled dense packing of 4 mm grains in the test cylinder, and during the
//! collapse after the cylinder is removed. Run with `RAYON_NUM_THREADS=1` / `2`:
//! `RAYON_NUM_THREADS=2 cargo bench -p repose-dem --bench step`; throughput is in particle-steps
//! (criterion's "elem/s"). `REPOSE_BENCH_N` sets the particle count (default 12,315, the 4 mm case).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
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
    let walls = vec![
        Wall {
            shape: WallShape::Disc {
                center: DVec3::ZERO,
                radius: 0.06,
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
                z_max: 0.3,
            },
            material: 0,
            velocity: DVec3::ZERO,
            active: true,
        },
    ];
    let dt = 0.15 * rayleigh_time(r, 2120.0, 5e6, 0.3);
    let mut params = SimParams::new(dt, 0.2 * r);
    params.contact.rolling = RollingModel::Cdt;
    let mut sim = Sim::new(p, walls, t, params).unwrap();
    sim.run((settle_s / dt) as u64).unwrap();
    sim
}

fn bench_step(c: &mut Criterion) {
    let n: usize = std::env::var("REPOSE_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12_315);
    let mut sim = settled_packing(n, 0.4);
    eprintln!(
        "packing: {} grains, {} contacts, {} pairs, mean speed {:.2e} m/s, threads {}",
        sim.particles.len(),
        sim.contact_count(),
        sim.pair_count(),
        sim.mean_speed(),
        rayon::current_num_threads()
    );
    if std::env::var_os("REPOSE_BENCH_SETTLE_ONLY").is_some() {
        // fixed workload for `perf stat` comparisons on a busy machine
        return;
    }
    let mut g = c.benchmark_group("step");
    g.sample_size(10);
    g.throughput(Throughput::Elements(sim.particles.len() as u64));
    g.bench_function("settled", |b| b.iter(|| sim.step().unwrap()));
    sim.set_wall_active(1, false);
    g.bench_function("collapse", |b| b.iter(|| sim.step().unwrap()));
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
