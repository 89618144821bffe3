//! Synthetic heap photographs with known truth: two straight flanks at known angles, a
//! rounded apex, a rim step at the plate edge, grain-scale roughness, plate slab and
//! pedestal, uneven lighting, texture, blur, noise, JPEG, both polarities, stray grains.
//!
//! Geometry: image columns x, rows y (y down), pixel (i, j) covers [i, i+1) × [j, j+1).
//! The plate top is the row `base_row`, the plate spans `plate_center_x ± D/2·px_per_mm`.
//! The heap profile h(u) (mm above the plate, u in mm from the plate centre) is
//! min(left line, right line) with a circular fillet at the apex, plus zero-mean roughness;
//! both lines start `rim_step_mm` above the plate at the plate edges.
use crate::binarize::Polarity;
use image::{DynamicImage, GrayImage, ImageBuffer, Rgb};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Every condition of a generated view.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SynthParams {
    /// image width, px
    pub width: u32,
    /// image height, px
    pub height: u32,
    /// scale, px/mm
    pub px_per_mm: f64,
    /// plate diameter, mm
    pub plate_diameter_mm: f64,
    /// sub-pixel column of the plate centre
    pub plate_center_x: f64,
    /// sub-pixel row of the plate top (y down)
    pub base_row: f64,
    /// left flank angle, degrees
    pub left_deg: f64,
    /// right flank angle, degrees
    pub right_deg: f64,
    /// radius of the circular fillet at the apex, mm
    pub apex_radius_mm: f64,
    /// height of the vertical step of the heap toe at the plate rim, mm
    pub rim_step_mm: f64,
    /// RMS amplitude of the surface roughness, mm (zero-mean sum of sinusoids)
    pub roughness_mm: f64,
    /// typical wavelength of the roughness, mm
    pub roughness_scale_mm: f64,
    /// thickness of the plate slab, mm
    pub slab_mm: f64,
    /// pedestal width as a fraction of the plate diameter (0: none); it runs to the image bottom
    pub pedestal_frac: f64,
    /// grey level (0..1) of the background for a dark heap; `LightHeap` inverts all four levels
    pub background_grey: f64,
    /// grey level (0..1) of the heap
    pub heap_grey: f64,
    /// grey level (0..1) of the plate slab
    pub slab_grey: f64,
    /// grey level (0..1) of the pedestal
    pub pedestal_grey: f64,
    /// `LightHeap` inverts the grey levels; `DarkHeap` and `Auto` draw them as given
    pub polarity: Polarity,
    /// relative lighting change from the left to the right edge
    pub light_gradient_x: f64,
    /// relative lighting change from the top to the bottom edge
    pub light_gradient_y: f64,
    /// relative amplitude of the grain texture on the heap
    pub texture: f64,
    /// grain size of the texture, stray grains and specks, mm
    pub grain_mm: f64,
    /// Gaussian blur sigma, px (0: none)
    pub blur_px: f64,
    /// Gaussian noise sigma, grey levels of 255
    pub noise: f64,
    /// JPEG-compress the view at this quality
    pub jpeg_quality: Option<u8>,
    /// grains lying detached in the air above the heap
    pub stray_grains: usize,
    /// one- or two-pixel specks anywhere in the air
    pub specks: usize,
    /// produce an RGB image with a warm tint instead of grey
    pub colour: bool,
    /// spread (std, degrees) of the flank angles between the views of `generate_set`
    pub view_spread_deg: f64,
    /// seed of every random choice (roughness, texture, grains, noise): same seed, same image
    pub seed: u64,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            width: 1400,
            height: 1000,
            px_per_mm: 10.0,
            plate_diameter_mm: 120.0,
            plate_center_x: 700.3,
            base_row: 700.4,
            left_deg: 36.0,
            right_deg: 34.0,
            apex_radius_mm: 6.0,
            rim_step_mm: 1.5,
            roughness_mm: 0.25,
            roughness_scale_mm: 3.0,
            slab_mm: 8.0,
            pedestal_frac: 0.5,
            background_grey: 0.85,
            heap_grey: 0.3,
            slab_grey: 0.1,
            pedestal_grey: 0.18,
            polarity: Polarity::DarkHeap,
            light_gradient_x: 0.1,
            light_gradient_y: 0.05,
            texture: 0.12,
            grain_mm: 2.0,
            blur_px: 1.2,
            noise: 3.0,
            jpeg_quality: None,
            stray_grains: 0,
            specks: 0,
            colour: false,
            view_spread_deg: 1.5,
            seed: 1,
        }
    }
}

/// The known answer for one generated view.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SynthTruth {
    /// left flank angle as drawn, degrees
    pub left_deg: f64,
    /// right flank angle as drawn, degrees
    pub right_deg: f64,
    /// mean of the two flank angles (the regression method's truth)
    pub regression_mean_deg: f64,
    /// atan(4A/D²) with A the exact area of the generated profile over the plate
    pub triangle_deg: f64,
    /// exact area of the generated profile over the plate, mm²
    pub area_mm2: f64,
    /// maximum of the profile, mm
    pub height_mm: f64,
    /// sub-pixel row of the plate top (y down)
    pub base_row: f64,
    /// sub-pixel column of the plate's left edge
    pub plate_left: f64,
    /// sub-pixel column of the plate's right edge
    pub plate_right: f64,
    /// scale, mm/px (1 / `px_per_mm`)
    pub mm_per_px: f64,
    /// the polarity as drawn: `DarkHeap` or `LightHeap`
    pub polarity: Polarity,
    /// the seed the view was generated with
    pub seed: u64,
}

/// The heap profile: two lines, a fillet at the apex and roughness.
#[derive(Clone, Debug)]
pub struct Profile {
    half_width: f64,
    step: f64,
    tan_l: f64,
    tan_r: f64,
    /// fillet: (u0, u1) tangent-point range, centre (cu, ch), radius
    fillet: Option<(f64, f64, f64, f64, f64)>,
    /// roughness components (amplitude, wavenumber, phase)
    waves: Vec<(f64, f64, f64)>,
}

impl Profile {
    /// Build the profile of `p` (roughness drawn from `rng`).
    pub fn new(p: &SynthParams, rng: &mut ChaCha8Rng) -> Profile {
        let r = p.plate_diameter_mm / 2.0;
        let (al, ar) = (p.left_deg.to_radians(), p.right_deg.to_radians());
        let (tan_l, tan_r) = (al.tan(), ar.tan());
        // apex: hs + (u + r) tl = hs + (r - u) tr
        let ua = r * (tan_r - tan_l) / (tan_l + tan_r);
        let ha = p.rim_step_mm + (ua + r) * tan_l;
        let fillet = (p.apex_radius_mm > 0.0).then(|| {
            let theta = std::f64::consts::PI - al - ar;
            let dl = (-al.cos(), -al.sin());
            let dr = (ar.cos(), -ar.sin());
            let (bx, by) = (dl.0 + dr.0, dl.1 + dr.1);
            let bn = (bx * bx + by * by).sqrt();
            let dist_c = p.apex_radius_mm / (theta / 2.0).sin();
            let dist_t = p.apex_radius_mm / (theta / 2.0).tan();
            let (cu, ch) = (ua + bx / bn * dist_c, ha + by / bn * dist_c);
            (
                ua + dl.0 * dist_t,
                ua + dr.0 * dist_t,
                cu,
                ch,
                p.apex_radius_mm,
            )
        });
        let k = 8usize;
        let amp = p.roughness_mm * (2.0 / k as f64).sqrt();
        let waves = (0..k)
            .map(|_| {
                let lambda = p.roughness_scale_mm * rng.gen_range(0.5..2.0);
                let phase = rng.gen_range(0.0..std::f64::consts::TAU);
                (amp, std::f64::consts::TAU / lambda, phase)
            })
            .collect();
        Profile {
            half_width: r,
            step: p.rim_step_mm,
            tan_l,
            tan_r,
            fillet,
            waves,
        }
    }

    /// Height (mm) above the plate at u mm from the plate centre; 0 outside the plate.
    pub fn height(&self, u: f64) -> f64 {
        if u.abs() > self.half_width {
            return 0.0;
        }
        let mut h = match self.fillet {
            Some((u0, u1, cu, ch, rad)) if u > u0 && u < u1 => {
                ch + (rad * rad - (u - cu) * (u - cu)).max(0.0).sqrt()
            }
            _ => {
                let hl = self.step + (u + self.half_width) * self.tan_l;
                let hr = self.step + (self.half_width - u) * self.tan_r;
                hl.min(hr)
            }
        };
        for &(a, k, ph) in &self.waves {
            h += a * (k * u + ph).sin();
        }
        h.max(0.0)
    }

    /// Exact area under the profile over the plate, mm² (composite Simpson, 2·10⁵ intervals).
    pub fn area(&self) -> f64 {
        let n = 200_000usize;
        let (a, b) = (-self.half_width, self.half_width);
        let dx = (b - a) / n as f64;
        let mut s = self.height(a) + self.height(b);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * self.height(a + i as f64 * dx);
        }
        s * dx / 3.0
    }

    /// Maximum height, mm (sampled finely).
    pub fn max_height(&self) -> f64 {
        let n = 20_000;
        (0..=n)
            .map(|i| self.height(-self.half_width + 2.0 * self.half_width * i as f64 / n as f64))
            .fold(0.0, f64::max)
    }
}

/// Deterministic lattice noise in [-1, 1] (value noise, bilinear).
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (ix, iy) = (x.floor(), y.floor());
    let (fx, fy) = (x - ix, y - iy);
    let (ix, iy) = (ix as i64, iy as i64);
    let v = |a: i64, b: i64| lattice(a, b, seed);
    let top = v(ix, iy) * (1.0 - fx) + v(ix + 1, iy) * fx;
    let bot = v(ix, iy + 1) * (1.0 - fx) + v(ix + 1, iy + 1) * fx;
    top * (1.0 - fy) + bot * fy
}

fn lattice(a: i64, b: i64, seed: u64) -> f64 {
    let mut z = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Length of the overlap of [a0, a1] and [b0, b1].
#[inline]
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Separable Gaussian blur of a row-major f32 buffer (edges clamped).
fn gaussian_blur(buf: &mut [f32], w: usize, h: usize, sigma: f64) {
    if sigma <= 0.0 {
        return;
    }
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let ks: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / ks).collect();
    let mut tmp = vec![0f32; buf.len()];
    for y in 0..h {
        let row = &buf[y * w..(y + 1) * w];
        for x in 0..w {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let xx = (x as isize + j as isize - r).clamp(0, w as isize - 1) as usize;
                s += kv * row[xx];
            }
            tmp[y * w + x] = s;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let yy = (y as isize + j as isize - r).clamp(0, h as isize - 1) as usize;
                s += kv * tmp[yy * w + x];
            }
            buf[y * w + x] = s;
        }
    }
}

/// A grain (disc) drawn onto the scene: centre (px) and radius (px).
#[derive(Clone, Copy, Debug)]
struct Disc {
    x: f64,
    y: f64,
    r: f64,
}

/// Place stray grains in the air, at least one grain diameter above the surface.
fn stray_discs(p: &SynthParams, prof: &Profile, rng: &mut ChaCha8Rng) -> Vec<Disc> {
    let s = p.px_per_mm;
    let r = 0.5 * p.grain_mm * s;
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < p.stray_grains && tries < 1000 * (p.stray_grains + 1) {
        tries += 1;
        let x = rng.gen_range(2.0 * r..p.width as f64 - 2.0 * r);
        let y = rng.gen_range(2.0 * r..p.base_row);
        let u = (x - p.plate_center_x) / s;
        // clearance to the surface over the disc's width
        let mut surf = p.base_row + 10.0 * r; // below everything when off the plate
        for k in -4..=4 {
            let uk = u + k as f64 * r / 4.0 / s;
            let hk = prof.height(uk);
            if hk > 0.0 || uk.abs() <= p.plate_diameter_mm / 2.0 {
                surf = surf.min(p.base_row - hk * s);
            }
        }
        if y + 3.0 * r < surf {
            out.push(Disc { x, y, r });
        }
    }
    out
}

/// Render the view and its truth.
pub fn generate(p: &SynthParams) -> (DynamicImage, SynthTruth) {
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let prof = Profile::new(p, &mut rng);
    let (w, h) = (p.width as usize, p.height as usize);
    let s = p.px_per_mm;
    let half = p.plate_diameter_mm / 2.0 * s;
    let (pl, pr) = (p.plate_center_x - half, p.plate_center_x + half);
    let ped_half = p.pedestal_frac * half;
    let (ql, qr) = (p.plate_center_x - ped_half, p.plate_center_x + ped_half);
    let slab_bot = p.base_row + p.slab_mm * s;
    let inv = matches!(p.polarity, Polarity::LightHeap);
    let lvl = |g: f64| if inv { 1.0 - g } else { g };
    let (g_bg, g_heap, g_slab, g_ped) = (
        lvl(p.background_grey),
        lvl(p.heap_grey),
        lvl(p.slab_grey),
        lvl(p.pedestal_grey),
    );
    const NSUB: usize = 4;
    let grain_px = (p.grain_mm * s).max(1.0);
    let tex_seed = p.seed ^ 0xA5A5_5A5A;
    let mut buf = vec![0f32; w * h];
    // per column: the part of [x, x+1] over the plate (exact), sub-sampled tops of the heap
    // there, and the part over the pedestal
    let mut tops = vec![[f64::INFINITY; NSUB]; w];
    let mut plate_frac = vec![0.0; w];
    let mut ped_frac = vec![0.0; w];
    for x in 0..w {
        let (a, b) = (x as f64, x as f64 + 1.0);
        plate_frac[x] = overlap(a, b, pl, pr);
        ped_frac[x] = overlap(a, b, ql, qr);
        if plate_frac[x] > 0.0 {
            let a0 = a.max(pl);
            for (k, top) in tops[x].iter_mut().enumerate() {
                let xs = a0 + (k as f64 + 0.5) / NSUB as f64 * plate_frac[x];
                *top = p.base_row - prof.height((xs - p.plate_center_x) / s) * s;
            }
        }
    }
    for y in 0..h {
        let (y0, y1) = (y as f64, y as f64 + 1.0);
        let light = 1.0 + p.light_gradient_y * ((y as f64 + 0.5) / h as f64 - 0.5);
        for x in 0..w {
            let mut fh = 0.0;
            if plate_frac[x] > 0.0 {
                for &top in &tops[x] {
                    fh += overlap(y0, y1, top, p.base_row);
                }
                fh *= plate_frac[x] / NSUB as f64;
            }
            let fs = plate_frac[x] * overlap(y0, y1, p.base_row, slab_bot);
            let fp = ped_frac[x] * overlap(y0, y1, slab_bot, f64::INFINITY);
            let mut heap_v = g_heap;
            if p.texture > 0.0 && fh > 0.0 {
                let t = value_noise(x as f64 / grain_px, y as f64 / grain_px, tex_seed)
                    + 0.5
                        * value_noise(
                            x as f64 * 2.0 / grain_px,
                            y as f64 * 2.0 / grain_px,
                            !tex_seed,
                        );
                heap_v = (g_heap * (1.0 + p.texture * t / 1.5)).clamp(0.0, 1.0);
            }
            let v = fh * heap_v + fs * g_slab + fp * g_ped + (1.0 - fh - fs - fp).max(0.0) * g_bg;
            let lx = p.light_gradient_x * ((x as f64 + 0.5) / w as f64 - 0.5);
            buf[y * w + x] = (v * (light + lx) * 255.0) as f32;
        }
    }
    draw_grains(&mut buf, w, h, p, &prof, &mut rng, g_heap);
    gaussian_blur(&mut buf, w, h, p.blur_px);
    let noise = Normal::new(0.0, p.noise.max(1e-9)).expect("finite sigma");
    let grey: Vec<u8> = buf
        .iter()
        .map(|&v| {
            let n = if p.noise > 0.0 {
                noise.sample(&mut rng)
            } else {
                0.0
            };
            (v as f64 + n).round().clamp(0.0, 255.0) as u8
        })
        .collect();
    let grey = GrayImage::from_raw(p.width, p.height, grey).expect("buffer size");
    let mut img = if p.colour {
        let rgb = ImageBuffer::from_fn(p.width, p.height, |x, y| {
            let g = grey.get_pixel(x, y)[0] as f64;
            Rgb([
                (g * 1.05).min(255.0) as u8,
                (g * 0.97) as u8,
                (g * 0.85) as u8,
            ])
        });
        DynamicImage::ImageRgb8(rgb)
    } else {
        DynamicImage::ImageLuma8(grey)
    };
    if let Some(q) = p.jpeg_quality {
        img = jpeg_roundtrip(&img, q);
    }
    let area = prof.area();
    let d = p.plate_diameter_mm;
    let truth = SynthTruth {
        left_deg: p.left_deg,
        right_deg: p.right_deg,
        regression_mean_deg: 0.5 * (p.left_deg + p.right_deg),
        triangle_deg: (4.0 * area / (d * d)).atan().to_degrees(),
        area_mm2: area,
        height_mm: prof.max_height(),
        base_row: p.base_row,
        plate_left: pl,
        plate_right: pr,
        mm_per_px: 1.0 / s,
        polarity: if inv {
            Polarity::LightHeap
        } else {
            Polarity::DarkHeap
        },
        seed: p.seed,
    };
    (img, truth)
}

/// Stray grains (discs, supersampled) and specks, in the heap's grey level.
fn draw_grains(
    buf: &mut [f32],
    w: usize,
    h: usize,
    p: &SynthParams,
    prof: &Profile,
    rng: &mut ChaCha8Rng,
    g_heap: f64,
) {
    let discs = stray_discs(p, prof, rng);
    let val = (g_heap * 255.0) as f32;
    for d in &discs {
        let (x0, x1) = (
            (d.x - d.r).floor() as usize,
            ((d.x + d.r).ceil() as usize).min(w - 1),
        );
        let (y0, y1) = (
            (d.y - d.r).floor() as usize,
            ((d.y + d.r).ceil() as usize).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                let mut c = 0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f64 + (sx as f64 + 0.5) / 4.0 - d.x;
                        let py = y as f64 + (sy as f64 + 0.5) / 4.0 - d.y;
                        if px * px + py * py <= d.r * d.r {
                            c += 1;
                        }
                    }
                }
                let f = c as f32 / 16.0;
                let i = y * w + x;
                buf[i] = buf[i] * (1.0 - f) + val * f;
            }
        }
    }
    for _ in 0..p.specks {
        let x = rng.gen_range(0..w - 1);
        let y = rng.gen_range(0..(p.base_row as usize).min(h - 1).max(1));
        let size = rng.gen_range(1..=2usize);
        for dy in 0..size {
            for dx in 0..size {
                if y + dy < h && x + dx < w {
                    buf[(y + dy) * w + x + dx] = val;
                }
            }
        }
    }
}

/// Encode as JPEG at quality q and decode again.
fn jpeg_roundtrip(img: &DynamicImage, q: u8) -> DynamicImage {
    let mut bytes = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q.clamp(1, 100));
    img.write_with_encoder(enc)
        .expect("JPEG encoding into memory");
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .expect("decoding our own JPEG")
}

/// Views of one heap: the flanks vary around `base`'s angles by `view_spread_deg` (normal),
/// every view gets its own roughness, texture and noise.
pub fn generate_set(
    base: &SynthParams,
    n_views: usize,
    seed: u64,
) -> Vec<(DynamicImage, SynthTruth)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let spread = Normal::new(0.0, base.view_spread_deg.max(0.0)).expect("finite spread");
    (0..n_views)
        .map(|k| {
            let mut p = base.clone();
            p.left_deg = base.left_deg + spread.sample(&mut rng);
            p.right_deg = base.right_deg + spread.sample(&mut rng);
            p.seed = seed
                .wrapping_mul(1_000_003)
                .wrapping_add(k as u64 * 7919 + 1);
            generate(&p)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_of_a_plain_triangle_is_analytic() {
        let p = SynthParams {
            apex_radius_mm: 0.0,
            rim_step_mm: 0.0,
            roughness_mm: 0.0,
            left_deg: 35.0,
            right_deg: 35.0,
            ..SynthParams::default()
        };
        let prof = Profile::new(&p, &mut ChaCha8Rng::seed_from_u64(0));
        let exact = 60.0 * 60.0 * 35f64.to_radians().tan();
        assert!(
            (prof.area() - exact).abs() < 1e-6 * exact,
            "{} vs {}",
            prof.area(),
            exact
        );
        assert!((prof.max_height() - 60.0 * 35f64.to_radians().tan()).abs() < 1e-2);
    }

    #[test]
    fn fillet_is_tangent_to_both_flanks() {
        let p = SynthParams {
            roughness_mm: 0.0,
            left_deg: 40.0,
            right_deg: 30.0,
            apex_radius_mm: 8.0,
            ..SynthParams::default()
        };
        let prof = Profile::new(&p, &mut ChaCha8Rng::seed_from_u64(0));
        let (u0, u1, ..) = prof.fillet.unwrap();
        for u in [u0, u1] {
            let hl = prof.step + (u + 60.0) * prof.tan_l;
            let hr = prof.step + (60.0 - u) * prof.tan_r;
            let line = hl.min(hr);
            assert!((prof.height(u - 1e-9) - line).abs() < 1e-6);
            assert!((prof.height(u + 1e-9) - line).abs() < 1e-6);
        }
    }

    #[test]
    fn same_seed_same_image() {
        let p = SynthParams {
            width: 300,
            height: 200,
            px_per_mm: 2.0,
            plate_center_x: 150.0,
            base_row: 150.0,
            ..SynthParams::default()
        };
        let (a, ta) = generate(&p);
        let (b, tb) = generate(&p);
        assert_eq!(a.as_bytes(), b.as_bytes());
        assert_eq!(ta, tb);
    }
}
