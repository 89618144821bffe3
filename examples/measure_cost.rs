//! What measuring a simulated heap costs: renders the grains of a dump into the views and
//! measures them, N times, and prints the wall time of each half per call.
//!
//! `cargo run --release --example measure_cost -- HEAP.dump [PX_PER_MM] [N] [VIEWS]
//! [PLATE_MM] [--keep-boundary]` (defaults 5 px/mm, the angle history's scale, 20 calls,
//! 8 views, a 120 mm plate). With `--keep-boundary` the measurement keeps each view's boundary,
//! as the final views of `repose simulate` do (the history's measurements do not).
use anyhow::{bail, Context};
use repose::sim_measure::{atom_spheres, measure_options, render};
use repose_vision::measure_views;
use std::time::Instant;

const USAGE: &str =
    "usage: measure_cost HEAP.dump [PX_PER_MM] [N] [VIEWS] [PLATE_MM] [--keep-boundary]";

fn main() -> anyhow::Result<()> {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let keep_boundary = all.iter().any(|a| a == "--keep-boundary");
    let args: Vec<&String> = all.iter().filter(|a| *a != "--keep-boundary").collect();
    let Some(path) = args.first() else {
        bail!("{USAGE}");
    };
    let num = |k: usize, name: &str, default: f64| -> anyhow::Result<f64> {
        match args.get(k) {
            None => Ok(default),
            Some(s) => s
                .parse()
                .with_context(|| format!("{name} {s:?}: not a number ({USAGE})")),
        }
    };
    let px = num(1, "PX_PER_MM", 5.0)?;
    let n = num(2, "N", 20.0)?;
    let views = num(3, "VIEWS", 8.0)?;
    let plate_mm = num(4, "PLATE_MM", 120.0)?;
    if !(px > 0.0 && plate_mm > 0.0 && n >= 1.0 && views >= 1.0) {
        bail!("PX_PER_MM and PLATE_MM must be positive, N and VIEWS at least 1 ({USAGE})");
    }
    let (n, views) = (n as usize, views as usize);
    let dump = repose_dem::dump::read_dump(std::path::Path::new(path.as_str()))?;
    let spheres = atom_spheres(&dump.atoms, 1.0);
    let opts = measure_options(plate_mm, keep_boundary);
    let (mut t_render, mut t_measure) = (0.0, 0.0);
    let mut last = None;
    for _ in 0..n {
        let t0 = Instant::now();
        let imgs = render(&spheres, views, px, plate_mm)?;
        let t1 = Instant::now();
        let m = measure_views(&imgs, &opts);
        t_render += (t1 - t0).as_secs_f64();
        t_measure += t1.elapsed().as_secs_f64();
        let size = imgs.first().map(|(_, img)| (img.width(), img.height()));
        last = Some((size, m));
    }
    let Some((Some((w, h)), m)) = last else {
        bail!("no view was rendered");
    };
    println!(
        "{} grains, {views} views of {w}x{h} px at {px} px/mm: render {:.1} ms, measure {:.1} ms per call ({n} calls)",
        spheres.len(),
        1e3 * t_render / n as f64,
        1e3 * t_measure / n as f64
    );
    match &m.summary {
        Some(s) => println!(
            "regression {:.4}°, triangle {:.4}° over {} views",
            s.regression_deg.mean, s.triangle_deg.mean, s.views
        ),
        None => println!("no view measured: {:?}", m.failures),
    }
    Ok(())
}
