//! What one neighbour rebuild costs on a saved heap: `rebuild_cost HEAP.dump [SKIN_MM] [N]`.
//!
//! Reads a LIGGGHTS-style dump (id, x, y, z, radius), then times, N times each (default 200),
//! the grid fit, the spatial order and the half list of `MultiGrid` on the sorted grains, then
//! the single grid's cell starts and `neighbor::half_list` alone, on the pool of
//! RAYON_NUM_THREADS threads, and prints the mean per call in µs and what the call returned (the
//! pair count for the lists).
use std::time::Instant;

use glam::DVec3;
use repose_dem::dump::read_dump;
use repose_dem::multigrid::MultiGrid;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: rebuild_cost HEAP.dump [SKIN_MM] [N]");
        std::process::exit(2);
    };
    let skin = args.get(1).map_or(0.4, |s| s.parse().expect("SKIN_MM")) * 1e-3;
    let n: usize = args.get(2).map_or(200, |s| s.parse().expect("N"));
    let d = read_dump(std::path::Path::new(path)).unwrap_or_else(|e| {
        eprintln!("error: {path}: {e}");
        std::process::exit(1)
    });
    let x: Vec<DVec3> = d.atoms.iter().map(|a| DVec3::from_array(a.x)).collect();
    let r: Vec<f64> = d.atoms.iter().map(|a| a.radius).collect();
    let id: Vec<u64> = d.atoms.iter().map(|a| a.id).collect();
    let grid = MultiGrid::fit(&x, &r, skin);
    let perm = grid.spatial_order(&x, &r, &id);
    let xs: Vec<DVec3> = perm.iter().map(|&k| x[k as usize]).collect();
    let rs: Vec<f64> = perm.iter().map(|&k| r[k as usize]).collect();
    let time = |name: &str, f: &mut dyn FnMut() -> usize| {
        let t = Instant::now();
        let mut out = 0;
        for _ in 0..n {
            out = f();
        }
        let us = t.elapsed().as_secs_f64() / n as f64 * 1e6;
        println!("{name:<14} {us:9.1} µs  ({out})");
    };
    println!(
        "{} grains, {} level(s), skin {} mm",
        x.len(),
        grid.levels(),
        skin * 1e3
    );
    time("fit", &mut || MultiGrid::fit(&xs, &rs, skin).levels());
    time("spatial_order", &mut || {
        grid.spatial_order(&xs, &rs, &id).len()
    });
    time("half_list", &mut || grid.half_list(&xs, &rs, skin).len());
    let g = repose_dem::neighbor::Grid::fit(&xs, grid.cell_sizes()[0]);
    let starts = repose_dem::neighbor::cell_starts(&xs, &g);
    println!("grid dims {:?}", g.dims());
    time("cell_starts", &mut || {
        repose_dem::neighbor::cell_starts(&xs, &g).len()
    });
    time("single list", &mut || {
        repose_dem::neighbor::half_list(&xs, &rs, skin, &g, &starts).len()
    });
}
