#[path = "../tests/common/mod.rs"]
mod common;
use repose_vision::synth::*;
use repose_vision::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args[1].parse().unwrap();
    let ppm: f64 = args[2].parse().unwrap();
    let p = common::conditions(seed, ppm);
    println!("{p:?}");
    let set = generate_set(&p, 8, seed);
    for (k, (img, t)) in set.iter().enumerate() {
        if k == 0 { img.save("/tmp/probe0.png").unwrap(); debug(img); }
        match measure_view(img, "v", 0.0, &MeasureOptions::default()) {
            Ok(m) => println!(
                "L {:+.3} R {:+.3} M {:+.3} T {:+.3} base {:+.3} pl {:+.3} pr {:+.3} warn {:?}",
                m.regression_deg.left - t.left_deg,
                m.regression_deg.right - t.right_deg,
                m.regression_deg.mean - t.regression_mean_deg,
                m.triangle_deg - t.triangle_deg,
                m.base_row - t.base_row,
                m.plate_left - t.plate_left,
                m.plate_right - t.plate_right, m.warnings
            ),
            Err(e) => println!("ERR {e}"),
        }
    }
}
#[allow(dead_code)]
pub fn debug(img: &image::DynamicImage) {
    use repose_vision::image_io::*;
    let l = to_luma8(img);
    let v = Luma::new(&l);
    let lv = repose_vision::binarize::detect_levels(&v, Polarity::Auto).unwrap();
    println!("{lv:?}");
    let t0 = 0.5 * (lv.background + lv.heap);
    let p = repose_vision::plate::find_plate(&v, &lv, t0, None).unwrap();
    println!("{p:?}");
    let b = repose_vision::boundary::extract(&v, &lv, t0, None, &p).unwrap();
    for i in (0..b.h.len()).step_by(40) { print!("{:.0}:{:.1}{} ", b.x[i], b.h[i], if b.valid[i] {""} else {"!"}); }
    println!();
}
