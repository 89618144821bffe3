//! Angles from the boundary: least-squares flank lines over a height band (regression angle)
//! and the equal-area triangle on the plate diameter (triangle angle).
use crate::boundary::Boundary;
use crate::error::MeasureError;
use crate::result::Line;
use serde::{Deserialize, Serialize};

/// How the flank lines are fitted over the height band.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FitMethod {
    /// SPEC.md §5: the points whose height is in the band, then again the points over the
    /// x range where that first line lies in the band
    #[default]
    #[serde(rename = "two-pass")]
    TwoPass,
    /// the first pass alone: the points whose height lies in the band (as tools that select
    /// points by height do; biased low by 1–2° on real heaps)
    #[serde(rename = "height-band")]
    HeightBand,
}

impl std::str::FromStr for FitMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "two-pass" | "twopass" => Ok(FitMethod::TwoPass),
            "height-band" | "heightband" => Ok(FitMethod::HeightBand),
            _ => Err(format!(
                "unknown fit '{s}' (expected two-pass or height-band)"
            )),
        }
    }
}

impl std::fmt::Display for FitMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FitMethod::TwoPass => "two-pass",
            FitMethod::HeightBand => "height-band",
        })
    }
}

/// Ordinary least squares h = a x + b; None for fewer than 3 points or no x spread.
pub fn fit_line(x: &[f64], h: &[f64]) -> Option<Line> {
    let n = x.len();
    if n < 3 || h.len() != n {
        return None;
    }
    let mx = x.iter().sum::<f64>() / n as f64;
    let mh = h.iter().sum::<f64>() / n as f64;
    let (mut sxx, mut sxh) = (0.0, 0.0);
    for (xi, hi) in x.iter().zip(h) {
        sxx += (xi - mx) * (xi - mx);
        sxh += (xi - mx) * (hi - mh);
    }
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxh / sxx;
    let intercept = mh - slope * mx;
    let rss: f64 = x
        .iter()
        .zip(h)
        .map(|(xi, hi)| (hi - slope * xi - intercept).powi(2))
        .sum();
    Some(Line {
        slope,
        intercept,
        x_min: x.iter().cloned().fold(f64::INFINITY, f64::min),
        x_max: x.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        n_points: n,
        rms_px: (rss / n as f64).sqrt(),
    })
}

/// Heap height (px) and the index of the apex: the maximum of the boundary smoothed over
/// ±`k` columns (so single noisy columns do not set the height).
pub fn apex(b: &Boundary, k: usize) -> (f64, usize) {
    let n = b.h.len();
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + b.h[i];
    }
    let mut best = (f64::NEG_INFINITY, 0);
    for i in 0..n {
        let (lo, hi) = (i.saturating_sub(k), (i + k + 1).min(n));
        let m = (prefix[hi] - prefix[lo]) / (hi - lo) as f64;
        if m > best.0 {
            best = (m, i);
        }
    }
    best
}

/// The two flank fits over the band `(lo, hi)` of heap height `height` px.
/// Points are first chosen by height; the fit is then repeated over the x range where the first
/// line lies inside the band, which removes the bias of selecting noisy points by their height.
pub fn flank_fits(
    b: &Boundary,
    band: (f64, f64),
    height: f64,
    apex_i: usize,
    method: FitMethod,
) -> Result<(Line, Line), MeasureError> {
    let (hlo, hhi) = (band.0 * height, band.1 * height);
    let side = |left: bool| -> Result<Line, MeasureError> {
        let name = if left { "left" } else { "right" };
        let range: Vec<usize> = if left {
            (0..apex_i).collect()
        } else {
            (apex_i + 1..b.h.len()).collect()
        };
        let pick = |keep: &dyn Fn(usize) -> bool| -> (Vec<f64>, Vec<f64>) {
            range
                .iter()
                .filter(|&&i| b.valid[i] && keep(i))
                .map(|&i| (b.x[i], b.h[i]))
                .unzip()
        };
        let (x, h) = pick(&|i| b.h[i] >= hlo && b.h[i] <= hhi);
        let first = fit_line(&x, &h).ok_or_else(|| {
            MeasureError::Fit(format!(
                "only {} points of the heap's {name} flank lie between {:.0} % and {:.0} % of \
                 its height: that flank is hidden, cut off or merged with the background \
                 (see the mask in the overlay)",
                x.len(),
                100.0 * band.0,
                100.0 * band.1
            ))
        })?;
        if first.slope == 0.0 || method == FitMethod::HeightBand {
            return Ok(first);
        }
        let xa = (hlo - first.intercept) / first.slope;
        let xb = (hhi - first.intercept) / first.slope;
        let (xa, xb) = (xa.min(xb), xa.max(xb));
        let (x2, h2) = pick(&|i| b.x[i] >= xa && b.x[i] <= xb);
        Ok(fit_line(&x2, &h2).unwrap_or(first))
    };
    let l = side(true)?;
    let r = side(false)?;
    if !(l.slope > 0.0 && r.slope < 0.0) {
        return Err(MeasureError::Fit(format!(
            "the outline found does not rise from both sides to a top (left flank slope {:.3}, \
             right flank slope {:.3}): it is not the outline of a heap; look at the mask in the \
             overlay for what was taken as heap",
            l.slope, r.slope
        )));
    }
    Ok((l, r))
}

/// Flank angle in degrees from a slope in px/px (square pixels).
pub fn slope_angle_deg(slope: f64) -> f64 {
    slope.abs().atan().to_degrees()
}

/// Area (px²) under the boundary between the plate edges `left`..`right` (sub-pixel):
/// midpoint rule over the columns, plus the partial columns at both ends.
pub fn area_px(b: &Boundary, left: f64, right: f64) -> f64 {
    let n = b.h.len();
    if n == 0 {
        return 0.0;
    }
    let inner: f64 = b.h.iter().sum();
    // the columns span [x0 - 0.5, x_last + 0.5]; correct to [left, right]
    let lead = (b.x[0] - 0.5) - left;
    let trail = right - (b.x[n - 1] + 0.5);
    inner + lead * b.h[0] + trail * b.h[n - 1]
}

/// Triangle angle (degrees): the base angle of the isosceles triangle of base `d` with area `a`.
pub fn triangle_angle_deg(a: f64, d: f64) -> f64 {
    (4.0 * a / (d * d)).atan().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_line() {
        let x: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let h: Vec<f64> = x.iter().map(|x| 0.7 * x + 3.0).collect();
        let l = fit_line(&x, &h).unwrap();
        assert!((l.slope - 0.7).abs() < 1e-12 && (l.intercept - 3.0).abs() < 1e-10);
        assert!(l.rms_px < 1e-10);
    }

    /// A heap with a 25° toe below 15 % of its height and a 10° rounded cap above 85 %, and
    /// straight 40° flanks between: the fit over the default band (20–80 %) must see the
    /// straight part only, exactly; a band reaching into the toe or the cap would not.
    #[test]
    fn the_band_keeps_the_toe_and_the_cap_out_of_the_fit() {
        let height = 100.0;
        let [toe, flank, cap] = [25f64, 40.0, 10.0].map(|a| a.to_radians().tan());
        let d1 = 0.15 * height / cap;
        let d2 = d1 + 0.7 * height / flank;
        let d3 = d2 + 0.15 * height / toe;
        // height at distance d from the apex
        let profile = |d: f64| {
            if d <= d1 {
                height - d * cap
            } else if d <= d2 {
                0.85 * height - (d - d1) * flank
            } else {
                (0.15 * height - (d - d2) * toe).max(0.0)
            }
        };
        let c = d3 + 10.3;
        let n = (2.0 * c) as usize;
        let x: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
        let h: Vec<f64> = x.iter().map(|&x| profile((x - c).abs())).collect();
        let b = Boundary {
            x,
            h,
            valid: vec![true; n],
        };
        let (hh, i) = apex(&b, 0);
        let (l, r) = flank_fits(&b, (0.2, 0.8), hh, i, FitMethod::TwoPass).unwrap();
        for line in [l, r] {
            assert!(
                (slope_angle_deg(line.slope) - 40.0).abs() < 1e-6,
                "{}",
                slope_angle_deg(line.slope)
            );
        }
    }

    #[test]
    fn triangle_area_gives_its_angle() {
        // isosceles triangle of base 200 px and base angle 35°: area = 100² tan 35°
        let n = 200;
        let t = 35f64.to_radians().tan();
        let x: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
        let h: Vec<f64> = x.iter().map(|&x| t * (100.0 - (x - 100.0).abs())).collect();
        let b = Boundary {
            x,
            h,
            valid: vec![true; n],
        };
        let a = area_px(&b, 0.0, 200.0);
        assert!((triangle_angle_deg(a, 200.0) - 35.0).abs() < 0.01);
        let (hh, i) = apex(&b, 0);
        assert!((hh - t * 99.5).abs() < 1e-9 && (i == 99 || i == 100));
        let (l, r) = flank_fits(&b, (0.2, 0.8), hh, i, FitMethod::TwoPass).unwrap();
        assert!((slope_angle_deg(l.slope) - 35.0).abs() < 1e-9);
        assert!((slope_angle_deg(r.slope) - 35.0).abs() < 1e-9);
    }
}
