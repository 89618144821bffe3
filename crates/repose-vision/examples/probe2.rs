use repose_vision::synth::*;
fn main() {
    let p = SynthParams { noise: 0.0, texture: 0.0, light_gradient_x: 0.0, light_gradient_y: 0.0, ..SynthParams::default() };
    let (img, t) = generate(&p);
    let g = img.to_luma8();
    let y = (t.base_row + 40.0) as u32;
    println!("plate_left {}", t.plate_left);
    for x in 94..107 { print!("{}:{} ", x, g.get_pixel(x, y)[0]); }
    println!();
}
