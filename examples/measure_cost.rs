//! What measuring a simulated heap costs: renders the grains of a dump into the views and
//! measures them, N times, and prints the wall time of each half per call.
//!
//! `cargo run --release --example measure_cost -- HEAP.dump [PX_PER_MM] [N] [VIEWS]`
//! (defaults 5 px/mm, the history's scale, 20 calls, 8 views).
use repose::sim_measure::{atom_spheres, measure_options, render};
use repose_vision::measure_views;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .expect("usage: measure_cost HEAP.dump [PX_PER_MM] [N] [VIEWS]");
    let px: f64 = args.get(1).map_or(Ok(5.0), |s| s.parse())?;
    let n: usize = args.get(2).map_or(Ok(20), |s| s.parse())?;
    let views: usize = args.get(3).map_or(Ok(8), |s| s.parse())?;
    let dump = repose_dem::dump::read_dump(std::path::Path::new(path))?;
    let spheres = atom_spheres(&dump.atoms, 1.0);
    let opts = measure_options(120.0, false);
    let (mut t_render, mut t_measure) = (0.0, 0.0);
    let mut last = None;
    for _ in 0..n {
        let t0 = Instant::now();
        let imgs = render(&spheres, views, px, 120.0)?;
        let t1 = Instant::now();
        let m = measure_views(&imgs, &opts);
        t_render += (t1 - t0).as_secs_f64();
        t_measure += t1.elapsed().as_secs_f64();
        last = Some((imgs[0].1.width(), imgs[0].1.height(), m));
    }
    let (w, h, m) = last.expect("n > 0");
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
