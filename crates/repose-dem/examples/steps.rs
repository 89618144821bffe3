//! Fixed-work step runner for profiling and the LIGGGHTS comparison.
//!
//! `cargo run --release -p repose-dem --example steps -- [--n N] [--settle S] [--save F]
//! [--load F] [--dump F] [--steps K] [--collapse] [--skin M] [--budget M]
//! [--precision double|mixed] [--save-particles F]`
//!
//! Builds the same settled 4 mm packing as `benches/step.rs` (or loads one saved with `--save`,
//! bincode of the whole `Sim`; `--dump` writes it as a LIGGGHTS `dump custom` file), then runs K steps with the cylinder kept (default) or removed
//! (`--collapse`) and prints one line: `steps K particles N wall_s T p_steps_per_s X rebuilds R
//! ... kernel ISA precision P`; `REPOSE_DEM_PROFILE=1` adds the time of each phase.
//! The fixed workload makes instruction counts (`valgrind --tool=callgrind`) comparable across
//! versions of the engine on a busy machine.

use std::time::Instant;

use repose_dem::sim::Sim;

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
    // inside a pool, as `repose simulate` runs (RAYON_NUM_THREADS threads, default all cores):
    // the calling thread is then one of the workers, as in the CLI
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("cannot start the worker threads");
    pool.install(run);
}

fn run() {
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
        None => repose_dem::packing::settled_packing(
            arg(&args, "--n").unwrap_or(12_315),
            arg(&args, "--settle").unwrap_or(0.4),
        )
        .expect("settling the packing"),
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
    if let Some(skin) = arg::<f64>(&args, "--skin") {
        // a different Verlet skin, m (the neighbour list is rebuilt with it)
        sim.params.skin = skin;
        sim.resync().expect("resync");
    }
    if let Some(b) = arg::<f64>(&args, "--budget") {
        // the relative rebuild rule with this budget, m (`SimParams::rebuild_budget`)
        sim.params.rebuild_budget = b;
    }
    if let Some(p) = arg::<String>(&args, "--precision") {
        sim.params.precision = match p.as_str() {
            "double" => repose_dem::kernel::Precision::Double,
            "mixed" => repose_dem::kernel::Precision::Mixed,
            _ => {
                eprintln!("error: --precision: expected double or mixed, got {p:?}");
                std::process::exit(2);
            }
        };
    }
    if args.iter().any(|a| a == "--collapse") {
        sim.set_wall_active(1, false);
    }
    let steps: u64 = arg(&args, "--steps").unwrap_or(200);
    let r0 = sim.rebuild_count();
    repose_dem::profile::reset();
    let t = Instant::now();
    sim.run(steps).expect("run");
    let wall_s = t.elapsed().as_secs_f64();
    let n = sim.particles.len();
    if let Some(f) = arg::<String>(&args, "--save-particles") {
        // the particle state after the run, to compare engines bit for bit
        let bytes = bincode::serialize(&sim.particles).expect("serialise");
        std::fs::write(&f, bytes).unwrap_or_else(|e| {
            eprintln!("error: {f}: {e}");
            std::process::exit(1)
        });
    }
    if repose_dem::profile::enabled() {
        let total = wall_s.max(1e-12);
        for (name, s) in repose_dem::profile::report() {
            println!("phase {name:<16} {s:9.4} s {:6.1} %", 100.0 * s / total);
        }
        for (name, k) in repose_dem::profile::causes() {
            println!("cause {name:<24} {k} rebuilds");
        }
    }
    println!(
        "steps {steps} particles {n} wall_s {wall_s:.4} p_steps_per_s {:.4e} rebuilds {} pairs {} contacts {} threads {} kernel {} precision {:?} budget {}",
        steps as f64 * n as f64 / wall_s,
        sim.rebuild_count() - r0,
        sim.pair_count(),
        sim.contact_count(),
        rayon::current_num_threads(),
        repose_dem::kernel::selected().name(),
        sim.params.precision,
        sim.params.rebuild_budget
    );
}
