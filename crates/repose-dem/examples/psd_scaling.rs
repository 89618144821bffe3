//! Speed and memory of a case at a given grain count, and the projected wall time of the whole test
//! (e.g. the 1–13 mm coke case of examples/coke-psd.toml, 262,560 grains).
//!
//! `cargo run --release -p repose-dem --example psd_scaling -- --config examples/coke-psd.toml
//! --count N [--settle-s S] [--collapse-s C] [--save F] [--set key=value ...]`
//!
//! Fills the cylinder (as `repose simulate`), lets the grains settle for S simulated seconds
//! (default 0.1), then removes the cylinder and runs C more simulated seconds (default 0.02). It
//! prints a progress line per 0.01 s and one final line, `count N particles P dt DT fill_s F
//! settle_steps_per_s A collapse_steps_per_s B p_steps_per_s_settle X p_steps_per_s_collapse Y
//! pairs_per_grain Q contacts_per_grain K rebuild_every R peak_rss_mb M projected_h H`, where the
//! projection is fill + (settle.min_s + 2 s) at the measured rates: settle.min_s at the settling
//! rate, the 2 s of collapse and run to rest at the collapse rate (SPEC §4 at the default dt).
//! Peak memory is the process' VmHWM. `--save F` writes the settled `Sim` (bincode) for
//! `examples/steps.rs --load F`. Run one count per process so that the figure is its own.

use std::time::Instant;

use repose_dem::case::Case;
use repose_dem::scenario::{Scenario, CYLINDER};

fn arg<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    let k = args.iter().position(|a| a == flag)?;
    args.get(k + 1).map(String::as_str)
}

fn num(args: &[String], flag: &str, default: f64) -> f64 {
    match arg(args, flag) {
        None => default,
        Some(v) => v.parse().unwrap_or_else(|_| {
            eprintln!("error: {flag}: cannot parse {v:?}");
            std::process::exit(2)
        }),
    }
}

/// Runs `seconds` of simulated time in 0.01 s slices with a progress line each; returns
/// (steps, wall seconds, rebuilds).
fn run_for(sc: &mut Scenario, seconds: f64, label: &str) -> (u64, f64, u64) {
    let dt = sc.sim.params.dt;
    let total = (seconds / dt).round() as u64;
    let slice = ((0.01 / dt).round() as u64).max(1);
    let (t0, r0) = (Instant::now(), sc.sim.rebuild_count());
    let mut done = 0;
    while done < total {
        let k = slice.min(total - done);
        if let Err(e) = sc.sim.run(k) {
            eprintln!("error: {label}: {e}");
            std::process::exit(1);
        }
        done += k;
        let w = t0.elapsed().as_secs_f64();
        let (ke_t, ke_r) = sc.sim.kinetic_energy();
        eprintln!(
            "{label}: t = {:.3} s, {done}/{total} steps, {:.1} steps/s, KE {:.3e} J, contacts/grain {:.2}, wall {w:.0} s",
            sc.sim.time,
            done as f64 / w,
            ke_t + ke_r,
            sc.sim.contact_count() as f64 / sc.sim.particles.len().max(1) as f64,
        );
    }
    (
        total,
        t0.elapsed().as_secs_f64(),
        sc.sim.rebuild_count() - r0,
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let config = arg(&args, "--config").unwrap_or("examples/coke-psd.toml");
    let mut sets: Vec<String> = args
        .windows(2)
        .filter(|w| w[0] == "--set")
        .map(|w| w[1].clone())
        .collect();
    if let Some(n) = arg(&args, "--count") {
        sets.push(format!("particles.count={n}"));
    }
    let case = Case::load(std::path::Path::new(config), &sets, false).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let settle_s = num(&args, "--settle-s", 0.1);
    let collapse_s = num(&args, "--collapse-s", 0.02);
    let settle_min = case.settle.min_s;

    let t = Instant::now();
    let mut sc = Scenario::new(case).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let fill_s = t.elapsed().as_secs_f64();
    let n = sc.sim.particles.len();
    let dt = sc.sim.params.dt;
    eprintln!("filled {n} grains in {fill_s:.1} s, dt {dt:.3e} s");

    // the second half of the settling is the representative (dense) part
    run_for(&mut sc, 0.5 * settle_s, "settle (first half)");
    let (s_steps, s_wall, _) = run_for(&mut sc, 0.5 * settle_s, "settle");
    let pairs = sc.sim.pair_count() as f64 / n as f64;
    let contacts = sc.sim.contact_count() as f64 / n as f64;
    if let Some(f) = arg(&args, "--save") {
        // the settled bed, for `examples/steps.rs --load F` (profiling at this size)
        let bytes = bincode::serialize(&sc.sim).expect("serialise");
        std::fs::write(f, bytes).unwrap_or_else(|e| {
            eprintln!("error: {f}: {e}");
            std::process::exit(1)
        });
    }
    sc.sim.set_wall_active(CYLINDER, false);
    let (c_steps, c_wall, c_rebuilds) = run_for(&mut sc, collapse_s, "collapse");
    let settle_rate = s_steps as f64 / s_wall;
    let collapse_rate = c_steps as f64 / c_wall;
    let projected_s = fill_s + settle_min / dt / settle_rate + 2.0 / dt / collapse_rate;
    println!(
        "count {n} particles {} dt {dt:.4e} fill_s {fill_s:.2} settle_steps_per_s {settle_rate:.2} \
         collapse_steps_per_s {collapse_rate:.2} p_steps_per_s_settle {:.4e} p_steps_per_s_collapse {:.4e} \
         pairs_per_grain {pairs:.2} contacts_per_grain {contacts:.2} rebuild_every {:.1} peak_rss_mb {:.0} \
         projected_h {:.2} threads {}",
        sc.sim.particles.len(),
        settle_rate * n as f64,
        collapse_rate * sc.sim.particles.len() as f64,
        c_steps as f64 / c_rebuilds.max(1) as f64,
        repose_dem::memory::process_mb("VmHWM:").unwrap_or(0.0),
        projected_s / 3600.0,
        rayon::current_num_threads(),
    );
}
