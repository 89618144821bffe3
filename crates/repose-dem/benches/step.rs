//! One DEM step on a settled dense packing of 4 mm grains in the test cylinder, and during the
//! collapse after the cylinder is removed. Run with `RAYON_NUM_THREADS=1` / `2`:
//! `RAYON_NUM_THREADS=2 cargo bench -p repose-dem --bench step`; throughput is in particle-steps
//! (criterion's "elem/s"). `REPOSE_BENCH_N` sets the particle count (default 12,315, the 4 mm case).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn bench_step(c: &mut Criterion) {
    let n: usize = std::env::var("REPOSE_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12_315);
    let mut sim = repose_dem::packing::settled_packing(n, 0.4).expect("settling the packing");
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
