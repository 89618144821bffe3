//! A smooth model of the backdrop's grey level over the whole image, so that uneven light,
//! a gradient on the wall and lens vignetting do not move the heap/air decision.
//!
//! The image is cut into square blocks; a block that is mostly on the background side of a
//! first classification gives the median grey level of those pixels. A cubic polynomial surface
//! in (x, y) is fitted to the block values by least squares, weighted by how many pixels each
//! block had, and refitted without the blocks that stand out from it (the plate slab, a table,
//! a shadow) until none does. A cubic follows vignetting (radial, smooth) and linear or
//! curved gradients, and extrapolates tamely under the heap, where the backdrop is hidden.
use crate::binarize::median;
use crate::image_io::Luma;

/// Terms of the cubic: 1, x, y, x², xy, y², x³, x²y, xy², y³ (x, y scaled to −1…1).
const TERMS: usize = 10;

/// The background level as a smooth function of the pixel position.
#[derive(Clone, Debug, PartialEq)]
pub struct Background {
    coef: [f64; TERMS],
    width: f64,
    height: f64,
    /// robust scatter of the block values about the surface, grey levels
    pub residual_sigma: f64,
    /// blocks used in the final fit
    pub blocks: usize,
}

#[inline]
fn basis(x: f64, y: f64) -> [f64; TERMS] {
    [
        1.0,
        x,
        y,
        x * x,
        x * y,
        y * y,
        x * x * x,
        x * x * y,
        x * y * y,
        y * y * y,
    ]
}

impl Background {
    /// A flat background at `level`.
    pub fn flat(level: f64, width: usize, height: usize) -> Background {
        let mut coef = [0.0; TERMS];
        coef[0] = level;
        Background {
            coef,
            width: width as f64,
            height: height as f64,
            residual_sigma: 0.0,
            blocks: 0,
        }
    }

    #[inline]
    fn scaled(&self, x: f64, y: f64) -> (f64, f64) {
        (2.0 * x / self.width - 1.0, 2.0 * y / self.height - 1.0)
    }

    /// The level at image position (x, y) (pixel-edge coordinates).
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let (u, v) = self.scaled(x, y);
        basis(u, v).iter().zip(&self.coef).map(|(b, c)| b * c).sum()
    }

    /// The level at every pixel centre of row `y`.
    pub fn row(&self, y: usize, out: &mut [f32]) {
        let (_, v) = self.scaled(0.0, y as f64 + 0.5);
        let c = &self.coef;
        // the cubic in u for this row
        let a0 = c[0] + c[2] * v + c[5] * v * v + c[9] * v * v * v;
        let a1 = c[1] + c[4] * v + c[8] * v * v;
        let a2 = c[3] + c[7] * v;
        let a3 = c[6];
        let k = 2.0 / self.width;
        for (x, o) in out.iter_mut().enumerate() {
            let u = (x as f64 + 0.5) * k - 1.0;
            *o = (((a3 * u + a2) * u + a1) * u + a0) as f32;
        }
    }

    /// Fits the model to the pixels for which `is_background(grey)` holds, in blocks of
    /// `block` px. None when too few blocks are background.
    pub fn fit(v: &Luma, block: usize, is_background: impl Fn(u8) -> bool) -> Option<Background> {
        let (w, h) = (v.width, v.height);
        let bs = block.max(2);
        let mut samples: Vec<(f64, f64, f64, f64)> = Vec::new(); // x, y, value, weight
        let mut hist = [0u32; 256];
        for by in (0..h).step_by(bs) {
            for bx in (0..w).step_by(bs) {
                let (x1, y1) = ((bx + bs).min(w), (by + bs).min(h));
                hist.iter_mut().for_each(|c| *c = 0);
                let mut n = 0u32;
                for y in by..y1 {
                    for &g in &v.row(y)[bx..x1] {
                        if is_background(g) {
                            hist[g as usize] += 1;
                            n += 1;
                        }
                    }
                }
                let area = ((x1 - bx) * (y1 - by)) as u32;
                if n * 10 < area * 6 {
                    continue;
                }
                let (mut acc, half) = (0u32, n.div_ceil(2));
                let med = hist
                    .iter()
                    .position(|&c| {
                        acc += c;
                        acc >= half
                    })
                    .unwrap_or(0);
                samples.push((
                    0.5 * (bx + x1) as f64,
                    0.5 * (by + y1) as f64,
                    med as f64 + 0.5,
                    n as f64,
                ));
            }
        }
        Self::fit_samples(&samples, w, h)
    }

    /// Robust weighted least squares of the cubic to (x, y, value, weight) samples.
    pub fn fit_samples(samples: &[(f64, f64, f64, f64)], w: usize, h: usize) -> Option<Background> {
        let mut model = Background::flat(0.0, w, h);
        let mut keep: Vec<bool> = vec![true; samples.len()];
        for _ in 0..6 {
            let used = keep.iter().filter(|k| **k).count();
            if used < 3 * TERMS {
                return None;
            }
            let mut ata = [[0.0f64; TERMS]; TERMS];
            let mut atb = [0.0f64; TERMS];
            for (s, _) in samples.iter().zip(&keep).filter(|(_, k)| **k) {
                let (u, v) = model.scaled(s.0, s.1);
                let b = basis(u, v);
                for i in 0..TERMS {
                    atb[i] += s.3 * b[i] * s.2;
                    for j in 0..TERMS {
                        ata[i][j] += s.3 * b[i] * b[j];
                    }
                }
            }
            model.coef = solve(ata, atb)?;
            let mut res: Vec<f64> = samples
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(s, _)| (s.2 - model.at(s.0, s.1)).abs())
                .collect();
            let sigma = (1.4826 * median(&mut res)).max(0.5);
            model.residual_sigma = sigma;
            model.blocks = used;
            let mut changed = false;
            for (s, k) in samples.iter().zip(keep.iter_mut()) {
                let out = (s.2 - model.at(s.0, s.1)).abs() > 3.5 * sigma + 1.0;
                if *k == out {
                    changed = true;
                }
                *k = !out;
            }
            if !changed {
                break;
            }
        }
        Some(model)
    }
}

/// Gaussian elimination with partial pivoting of a small dense system; None if singular.
fn solve(mut a: [[f64; TERMS]; TERMS], mut b: [f64; TERMS]) -> Option<[f64; TERMS]> {
    for col in 0..TERMS {
        let piv = (col..TERMS).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..TERMS {
            let f = a[r][col] / a[col][col];
            for c in col..TERMS {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; TERMS];
    for r in (0..TERMS).rev() {
        let s: f64 = (r + 1..TERMS).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GrayImage;

    #[test]
    fn a_vignetted_gradient_with_a_dark_object_is_recovered() {
        let (w, h) = (320usize, 200usize);
        let truth = |x: f64, y: f64| {
            let r2 =
                ((x - 160.0).powi(2) + (y - 100.0).powi(2)) / (160.0f64.powi(2) + 100.0f64.powi(2));
            (200.0 - 0.1 * y) * (1.0 - 0.25 * r2)
        };
        let img = GrayImage::from_fn(w as u32, h as u32, |x, y| {
            let (xf, yf) = (x as f64 + 0.5, y as f64 + 0.5);
            // a dark triangle (the heap) and a grey band (a slab) hide part of it
            let heap = yf > 80.0 && (xf - 160.0).abs() < (yf - 80.0) * 1.2 && yf < 150.0;
            let slab = (150.0..165.0).contains(&yf) && (xf - 160.0).abs() < 120.0;
            image::Luma([if heap {
                30
            } else if slab {
                (0.8 * truth(xf, yf)) as u8
            } else {
                truth(xf, yf).round() as u8
            }])
        });
        let v = Luma::new(&img);
        let b = Background::fit(&v, 8, |g| g > 100).unwrap();
        let mut row = vec![0f32; w];
        for y in [10usize, 100, 190] {
            b.row(y, &mut row);
            for x in [5usize, 160, 315] {
                let t = truth(x as f64 + 0.5, y as f64 + 0.5);
                assert!(
                    (row[x] as f64 - t).abs() < 1.5,
                    "({x},{y}): {} vs {t}",
                    row[x]
                );
                assert!((b.at(x as f64 + 0.5, y as f64 + 0.5) - row[x] as f64).abs() < 1e-3);
            }
        }
    }
}
