use repose_vision::image_io::*;
use repose_vision::synth::*;
use repose_vision::*;
use std::time::Instant;
fn main() {
    let (img, _) = generate(&SynthParams { jpeg_quality: Some(90), ..SynthParams::default() });
    let o = MeasureOptions::default();
    for _ in 0..3 {
        let t0 = Instant::now();
        let l = to_luma8(&img);
        let v = Luma::new(&l);
        let lv = binarize::detect_levels(&v, Polarity::Auto).unwrap();
        let t1 = Instant::now();
        let tt = 0.5 * (lv.background + lv.heap);
        let f = plate::first_heap_rows(&v, &lv, tt);
        let t2 = Instant::now();
        let p = plate::find_plate(&v, &lv, tt, None).unwrap();
        let t3 = Instant::now();
        let b = boundary::extract(&v, &lv, tt, None, &p).unwrap();
        let t4 = Instant::now();
        let m = measure_view(&img, "v", 0.0, &o).unwrap();
        let t5 = Instant::now();
        println!("levels {:?} first {:?} plate(incl first) {:?} boundary {:?} total {:?} {} {}", t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, f.len(), b.h.len() + m.boundary.len());
    }
}
