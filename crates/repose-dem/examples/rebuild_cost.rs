//! What one neighbour rebuild costs on a saved heap: `rebuild_cost HEAP.dump [SKIN_MM] [N]`.
//!
//! Reads a LIGGGHTS-style dump (id, x, y, z, radius), then times, N times each (default 200),
//! the grid fit, the spatial order and the half list of `MultiGrid` on the sorted grains and,
//! for a one-level grid, its cell starts and `neighbor::half_list` alone, on the pool of
//! RAYON_NUM_THREADS threads. Prints the mean per call in µs and what the call returned (the
//! pair count for the lists).
use std::time::Instant;

use glam::DVec3;
use repose_dem::dump::read_dump;
use repose_dem::multigrid::MultiGrid;
use repose_dem::neighbor::{self, Grid};

const USAGE: &str = "usage: rebuild_cost HEAP.dump [SKIN_MM] [N]";

fn fail(msg: String) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2)
}

/// `v` in the order `perm` (new position k holds old index `perm[k]`).
fn sorted<T: Copy>(v: &[T], perm: &[u32]) -> Vec<T> {
    perm.iter().map(|&k| v[k as usize]).collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        fail(USAGE.into())
    };
    let skin_mm: f64 = match args.get(1) {
        None => 0.4,
        Some(s) => s
            .parse()
            .ok()
            .filter(|v: &f64| *v > 0.0)
            .unwrap_or_else(|| fail(format!("SKIN_MM {s:?}: not a positive number ({USAGE})"))),
    };
    let n: usize = match args.get(2) {
        None => 200,
        Some(s) => s
            .parse()
            .ok()
            .filter(|&v| v > 0)
            .unwrap_or_else(|| fail(format!("N {s:?}: not a positive count ({USAGE})"))),
    };
    let skin = skin_mm * 1e-3;
    let d = read_dump(std::path::Path::new(path)).unwrap_or_else(|e| fail(e.to_string()));
    let x: Vec<DVec3> = d.atoms.iter().map(|a| DVec3::from_array(a.x)).collect();
    let r: Vec<f64> = d.atoms.iter().map(|a| a.radius).collect();
    let id: Vec<u64> = d.atoms.iter().map(|a| a.id).collect();
    let grid = MultiGrid::fit(&x, &r, skin);
    let perm = grid.spatial_order(&x, &r, &id);
    let (xs, rs, ids) = (sorted(&x, &perm), sorted(&r, &perm), sorted(&id, &perm));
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
        "{} grains, {} level(s), skin {skin_mm} mm",
        x.len(),
        grid.levels()
    );
    time("fit", &mut || MultiGrid::fit(&xs, &rs, skin).levels());
    time("spatial_order", &mut || {
        grid.spatial_order(&xs, &rs, &ids).len()
    });
    time("half_list", &mut || grid.half_list(&xs, &rs, skin).len());
    if grid.levels() != 1 {
        println!("(more than one level: the single-grid list does not apply)");
        return;
    }
    // the grid the grains were sorted by (fitted on the unsorted positions, as `MultiGrid::fit`)
    let g = Grid::fit(&x, grid.cell_sizes()[0]);
    let starts = neighbor::cell_starts(&xs, &g);
    println!("grid dims {:?}", g.dims());
    time("cell_starts", &mut || neighbor::cell_starts(&xs, &g).len());
    time("single list", &mut || {
        neighbor::half_list(&xs, &rs, skin, &g, &starts).len()
    });
}
