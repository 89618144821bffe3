//! Grey-level classification: histogram, Otsu's threshold, polarity detection, background and
//! heap levels, and the sub-pixel crossing of a level along a 1-D grey profile.
use crate::error::MeasureError;
use crate::image_io::Luma;
use serde::{Deserialize, Serialize};

/// Which way round the heap and the background are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Polarity {
    /// detect from the image (the top rows are background)
    #[default]
    #[serde(rename = "auto")]
    Auto,
    /// dark heap on a light background
    #[serde(rename = "dark")]
    DarkHeap,
    /// light heap on a dark background
    #[serde(rename = "light")]
    LightHeap,
}

impl std::str::FromStr for Polarity {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Polarity::Auto),
            "dark" | "darkheap" | "dark-heap" => Ok(Polarity::DarkHeap),
            "light" | "lightheap" | "light-heap" => Ok(Polarity::LightHeap),
            _ => Err(format!(
                "unknown polarity '{s}' (expected auto, dark or light)"
            )),
        }
    }
}

impl std::fmt::Display for Polarity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Polarity::Auto => "auto",
            Polarity::DarkHeap => "dark",
            Polarity::LightHeap => "light",
        })
    }
}

/// Histogram of grey levels over rows `y0..y1` and columns `x0..x1`.
pub fn histogram(v: &Luma, x0: usize, x1: usize, y0: usize, y1: usize) -> [u64; 256] {
    let mut h = [0u64; 256];
    for y in y0..y1.min(v.height) {
        for &g in &v.row(y)[x0..x1.min(v.width)] {
            h[g as usize] += 1;
        }
    }
    h
}

/// Histogram of every `step`-th pixel of every `step`-th row (for robust levels, cheaply).
pub fn histogram_sparse(v: &Luma, step: usize) -> [u64; 256] {
    let mut h = [0u64; 256];
    for y in (0..v.height).step_by(step) {
        for &g in v.row(y).iter().step_by(step) {
            h[g as usize] += 1;
        }
    }
    h
}

/// Otsu's threshold from a histogram: levels `<= t` form one class. None if one level only.
pub fn otsu(hist: &[u64; 256]) -> Option<u8> {
    let total: u64 = hist.iter().sum();
    let sum: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut s0, mut best, mut best_t) = (0u64, 0.0f64, -1.0f64, None);
    for (t, &c) in hist.iter().enumerate().take(255) {
        w0 += c;
        s0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let (m0, m1) = (s0 / w0 as f64, (sum - s0) / w1 as f64);
        let between = w0 as f64 * w1 as f64 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = Some(t as u8);
        }
    }
    best_t
}

/// The grey level below which a fraction `q` of the histogram lies.
pub fn quantile(hist: &[u64; 256], q: f64) -> u8 {
    let total: u64 = hist.iter().sum();
    let target = (q * total as f64).ceil().max(1.0) as u64;
    let mut acc = 0;
    for (i, &c) in hist.iter().enumerate() {
        acc += c;
        if acc >= target {
            return i as u8;
        }
    }
    255
}

/// Median of a small slice (sorted copy).
pub fn median(vals: &mut [f64]) -> f64 {
    if vals.is_empty() {
        return f64::NAN;
    }
    vals.sort_by(|a, b| a.total_cmp(b));
    let n = vals.len();
    if n % 2 == 1 {
        vals[n / 2]
    } else {
        0.5 * (vals[n / 2 - 1] + vals[n / 2])
    }
}

/// Background and heap grey levels and the polarity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levels {
    /// median grey level of the top rows (the backdrop), 0…255
    pub background: f64,
    /// typical grey level of the heap where columns down the middle first meet it, 0…255
    pub heap: f64,
    /// true when the heap is darker than the background
    pub dark_heap: bool,
    /// pixel noise sigma estimated on the background, grey levels
    pub noise: f64,
}

impl Levels {
    /// Signed "heapness" of a grey level: > 0 on the heap side of `t`.
    #[inline]
    pub fn heap_side(&self, g: f64, t: f64) -> bool {
        if self.dark_heap {
            g < t
        } else {
            g > t
        }
    }
    /// The same test as `heap_side` as a 256-entry lookup table over 8-bit grey levels.
    pub fn heap_lut(&self, t: f64) -> [bool; 256] {
        let mut lut = [false; 256];
        for (g, e) in lut.iter_mut().enumerate() {
            *e = self.heap_side(g as f64, t);
        }
        lut
    }
    /// Contrast between heap and background, grey levels (> 0).
    pub fn contrast(&self) -> f64 {
        (self.heap - self.background).abs()
    }
}

/// Find the polarity and the background and heap levels: the top rows are background; going
/// down columns across the middle of the image, the first lasting departure (1/60 of the
/// image height) from the background is the heap (the highest half of these departures
/// decides, which ignores columns that only meet the plate or the floor).
pub fn detect_levels(v: &Luma, polarity: Polarity) -> Result<Levels, MeasureError> {
    let (w, h) = (v.width, v.height);
    let top = (h / 50).max(2);
    let full = histogram_sparse(v, 2);
    let (p1, p99) = (quantile(&full, 0.01) as f64, quantile(&full, 0.99) as f64);
    if p99 - p1 < 10.0 {
        return Err(MeasureError::NoHeap(format!(
            "the image is nearly uniform (98 % of its grey levels within {p1}..{p99})"
        )));
    }
    let mut diffs: Vec<f64> = (0..top)
        .flat_map(|y| {
            v.row(y)
                .windows(2)
                .map(|p| (p[1] as f64 - p[0] as f64).abs())
        })
        .collect();
    let noise = (median(&mut diffs) * 1.4826 / std::f64::consts::SQRT_2).max(0.5);
    let delta = (0.2 * (p99 - p1)).max(6.0 * noise);
    let ncols = 64.min(w);
    // a departure must last this long: thin dark lines (a drum's outline, a wire) are not heaps
    let need = (h / 60).max(4);
    let mut found: Vec<(usize, f64, f64)> = Vec::new(); // (row, signed departure, level)
    for i in 0..ncols {
        let x = w / 5 + i * (3 * w / 5) / ncols;
        let bg: f64 = (0..top).map(|y| v.get(x, y) as f64).sum::<f64>() / top as f64;
        let mut run = 0;
        for y in top..h {
            let d = v.get(x, y) as f64 - bg;
            if d.abs() > delta {
                run += 1;
                if run == need {
                    let y0 = y + 1 - need;
                    let mut lv: Vec<f64> = (y0 + 2..(y0 + 2 + need).min(h))
                        .map(|yy| v.get(x, yy) as f64)
                        .collect();
                    found.push((y0, d, median(&mut lv) - bg));
                    break;
                }
            } else {
                run = 0;
            }
        }
    }
    if found.is_empty() {
        return Err(MeasureError::NoHeap(
            "nothing below the top rows differs from the background".into(),
        ));
    }
    found.sort_by_key(|f| f.0);
    let high = &found[..found.len().div_ceil(2)];
    let dark_votes = high.iter().filter(|f| f.1 < 0.0).count();
    let dark_heap = match polarity {
        Polarity::DarkHeap => true,
        Polarity::LightHeap => false,
        Polarity::Auto => 2 * dark_votes >= high.len(),
    };
    let mut heap_rel: Vec<f64> = high
        .iter()
        .filter(|f| (f.1 < 0.0) == dark_heap)
        .map(|f| f.2)
        .collect();
    if heap_rel.is_empty() {
        return Err(MeasureError::NoHeap(format!(
            "no region {} than the background was found (wrong polarity?)",
            if dark_heap { "darker" } else { "lighter" }
        )));
    }
    let mut tops: Vec<f64> = (0..top)
        .flat_map(|y| v.row(y).iter().map(|&g| g as f64))
        .collect();
    let background = median(&mut tops);
    let heap = background + median(&mut heap_rel);
    Ok(Levels {
        background,
        heap,
        dark_heap,
        noise,
    })
}

/// Sub-pixel position where `profile` crosses `level`, searching outward from index `near`
/// for the sign change closest to it within `reach` samples. `profile[i]` is sampled at
/// position `i + 0.5` (pixel centres), so the result is in pixel-edge coordinates.
pub fn crossing(profile: &[f64], level: f64, near: usize, reach: usize) -> Option<f64> {
    let n = profile.len();
    if n < 2 {
        return None;
    }
    let near = near.min(n - 2);
    let at = |i: usize| -> Option<f64> {
        let (a, b) = (profile[i] - level, profile[i + 1] - level);
        if a == 0.0 {
            return Some(i as f64 + 0.5);
        }
        if (a < 0.0) != (b < 0.0) || b == 0.0 {
            Some(i as f64 + 0.5 + a / (a - b))
        } else {
            None
        }
    };
    for d in 0..=reach {
        if let Some(c) = at(near.saturating_sub(d)) {
            if near >= d {
                return Some(c);
            }
        }
        if near + d <= n - 2 {
            if let Some(c) = at(near + d) {
                return Some(c);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_modes() {
        let mut h = [0u64; 256];
        h[40] = 500;
        h[41] = 500;
        h[200] = 300;
        let t = otsu(&h).unwrap();
        assert!((41..200).contains(&t), "{t}");
    }

    #[test]
    fn crossing_interpolates_linearly() {
        let p = [10.0, 10.0, 20.0, 30.0, 30.0];
        // level 25 between samples 2 (20) and 3 (30): 2.5 + 0.5
        assert!((crossing(&p, 25.0, 1, 3).unwrap() - 3.0).abs() < 1e-12);
        assert!(crossing(&p, 50.0, 1, 3).is_none());
    }

    #[test]
    fn polarity_parses() {
        assert_eq!("dark".parse::<Polarity>().unwrap(), Polarity::DarkHeap);
        assert_eq!("LIGHT".parse::<Polarity>().unwrap(), Polarity::LightHeap);
        assert!("sideways".parse::<Polarity>().is_err());
    }
}
