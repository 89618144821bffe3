//! The camera's side of a photograph: exposure and white balance, lens vignetting, a tone curve
//! with a soft shoulder (glints saturate gently), sRGB encoding, sensor noise that grows with the
//! signal (shot noise) over a floor (read noise), 8-bit quantisation and JPEG compression.
//! Applied to the linear radiance of our renderer, or to an 8-bit image another renderer
//! (POV-Ray) made, so that both go through the same "camera".
use image::{DynamicImage, GrayImage, RgbImage};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The camera and sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// linear radiance × exposure = 1 is full scale (before the shoulder)
    pub exposure: f64,
    /// white balance multipliers, linear RGB
    pub white_balance: [f64; 3],
    /// relative darkening at the image corners (0: none; 0.3: corners at 70 %), cos⁴-like
    pub vignetting: f64,
    /// noise standard deviation in 8-bit levels at full scale (shot noise, ∝ √signal)
    pub shot_noise: f64,
    /// noise floor, 8-bit levels
    pub read_noise: f64,
    /// save as JPEG at this quality (1…100); None: lossless
    pub jpeg_quality: Option<u8>,
    /// a grey (luma) image instead of colour
    pub grey: bool,
}

impl Default for Sensor {
    fn default() -> Self {
        Sensor {
            exposure: 1.0,
            white_balance: [1.0; 3],
            vignetting: 0.0,
            shot_noise: 0.0,
            read_noise: 0.0,
            jpeg_quality: None,
            grey: false,
        }
    }
}

/// Tone curve: linear up to 0.8, then a soft shoulder towards 1.
#[inline]
fn shoulder(x: f64) -> f64 {
    if x <= 0.8 {
        x.max(0.0)
    } else {
        0.8 + 0.2 * ((x - 0.8) / 0.2).tanh()
    }
}

/// sRGB encoding of a linear value 0…1.
#[inline]
pub fn srgb_encode(x: f64) -> f64 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB decoding to a linear value 0…1.
#[inline]
pub fn srgb_decode(v: f64) -> f64 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Relative illumination at pixel (x, y) of a w × h image: 1 at the centre, 1 − v at the corners.
#[inline]
fn vignette(v: f64, x: usize, y: usize, w: usize, h: usize) -> f64 {
    if v <= 0.0 {
        return 1.0;
    }
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let r2 = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)) / (cx * cx + cy * cy);
    // cos⁴ of a field angle whose corner value gives 1 − v
    let k = (1.0 - v).powf(-0.5) - 1.0;
    1.0 / (1.0 + k * r2).powi(2)
}

/// A developed photograph: the image as a program reading the file sees it, and the JPEG file's
/// bytes when the sensor saves JPEG.
#[derive(Clone, Debug, PartialEq)]
pub struct Developed {
    /// the image (for JPEG, as decoded from `jpeg`)
    pub image: DynamicImage,
    /// the JPEG file's bytes; None when the sensor saves PNG
    pub jpeg: Option<Vec<u8>>,
}

/// Develops linear radiance (row-major RGB, `w` × `h`) into the final image.
pub fn develop(linear: &[[f32; 3]], w: usize, h: usize, s: &Sensor, seed: u64) -> Developed {
    let encoded: Vec<[f64; 3]> = linear
        .iter()
        .enumerate()
        .map(|(i, px)| {
            let g = s.exposure * vignette(s.vignetting, i % w, i / w, w, h);
            let mut o = [0.0; 3];
            for c in 0..3 {
                o[c] = srgb_encode(shoulder(px[c] as f64 * g * s.white_balance[c]));
            }
            o
        })
        .collect();
    finish(encoded, w, h, s, seed)
}

/// Puts an 8-bit image rendered elsewhere (sRGB-encoded, already exposed) through the same
/// lens and sensor: vignetting, noise, quantisation, JPEG.
pub fn develop_rendered(img: &RgbImage, s: &Sensor, seed: u64) -> Developed {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let encoded: Vec<[f64; 3]> = img
        .pixels()
        .enumerate()
        .map(|(i, p)| {
            let g = vignette(s.vignetting, i % w, i / w, w, h);
            let mut o = [0.0; 3];
            for c in 0..3 {
                let lin = srgb_decode(p[c] as f64 / 255.0) * s.white_balance[c];
                o[c] = srgb_encode((lin * g).min(1.0));
            }
            o
        })
        .collect();
    finish(encoded, w, h, s, seed)
}

/// Noise, quantisation, grey conversion, JPEG.
fn finish(encoded: Vec<[f64; 3]>, w: usize, h: usize, s: &Sensor, seed: u64) -> Developed {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut noisy = |v: f64| -> u8 {
        let level = 255.0 * v;
        let sigma = (s.read_noise.powi(2) + s.shot_noise.powi(2) * v.max(0.0)).sqrt();
        let n: f64 = if sigma > 0.0 {
            let z: f64 = StandardNormal.sample(&mut rng);
            sigma * z
        } else {
            0.0
        };
        (level + n).round().clamp(0.0, 255.0) as u8
    };
    let img = if s.grey {
        let data: Vec<u8> = encoded
            .iter()
            .map(|p| noisy(0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]))
            .collect();
        DynamicImage::ImageLuma8(GrayImage::from_raw(w as u32, h as u32, data).expect("size"))
    } else {
        let data: Vec<u8> = encoded
            .iter()
            .flat_map(|p| [p[0], p[1], p[2]])
            .map(&mut noisy)
            .collect();
        DynamicImage::ImageRgb8(RgbImage::from_raw(w as u32, h as u32, data).expect("size"))
    };
    match s.jpeg_quality {
        Some(q) => {
            let bytes = jpeg_bytes(&img, q);
            let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
                .expect("decoding our own JPEG");
            Developed {
                image,
                jpeg: Some(bytes),
            }
        }
        None => Developed {
            image: img,
            jpeg: None,
        },
    }
}

/// The JPEG file of an image at quality q.
pub fn jpeg_bytes(img: &DynamicImage, q: u8) -> Vec<u8> {
    let mut bytes = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q.clamp(1, 100));
    img.write_with_encoder(enc)
        .expect("JPEG encoding into memory");
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_and_vignetting_hits_its_corner_value() {
        for v in [0.0, 0.002, 0.04, 0.3, 0.99] {
            assert!((srgb_decode(srgb_encode(v)) - v).abs() < 1e-9);
        }
        assert!((vignette(0.3, 0, 0, 1000, 600) - 0.7).abs() < 0.01);
        assert!((vignette(0.3, 500, 300, 1000, 600) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn noise_is_seeded() {
        let lin = vec![[0.3f32, 0.3, 0.3]; 64 * 48];
        let s = Sensor {
            shot_noise: 4.0,
            read_noise: 1.0,
            ..Sensor::default()
        };
        let a = develop(&lin, 64, 48, &s, 5);
        let b = develop(&lin, 64, 48, &s, 5);
        let c = develop(&lin, 64, 48, &s, 6);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
