use repose_vision::synth::*;
use repose_vision::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ppm: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(10.0);
    let pol = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(Polarity::DarkHeap);
    let seed: u64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(1);
    let s = ppm / 10.0;
    let p = SynthParams {
        px_per_mm: ppm,
        width: (1400.0 * s).max(420.0) as u32,
        height: (1000.0 * s).max(300.0) as u32,
        plate_center_x: (700.0 * s).max(210.0) + 0.31,
        base_row: (700.0 * s).max(210.0) + 0.43,
        polarity: pol,
        jpeg_quality: Some(90),
        stray_grains: 5,
        specks: 20,
        ..SynthParams::default()
    };
    let set = generate_set(&p, 8, seed);
    for (k, (img, t)) in set.iter().enumerate() {
        if k == 0 { img.save("/tmp/probe0.png").unwrap(); }
        match measure_view(img, "v", 0.0, &MeasureOptions::default()) {
            Ok(m) => println!(
                "L {:+.3} R {:+.3} M {:+.3} T {:+.3} base {:+.3} pl {:+.3} pr {:+.3}",
                m.regression_deg.left - t.left_deg,
                m.regression_deg.right - t.right_deg,
                m.regression_deg.mean - t.regression_mean_deg,
                m.triangle_deg - t.triangle_deg,
                m.base_row - t.base_row,
                m.plate_left - t.plate_left,
                m.plate_right - t.plate_right
            ),
            Err(e) => println!("ERR {e}"),
        }
    }
}
