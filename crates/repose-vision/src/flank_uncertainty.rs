//! How well the flank fits pin the angles down: per flank the slope's standard error and R², per
//! view a 95 % interval of the regression angle, per heap 95 % intervals of both angles.
//!
//! The boundary is sampled every pixel column, but its residuals about the fitted line are not
//! independent: a grain on the surface bends the boundary over about one grain diameter, so
//! neighbouring residuals move together and the ordinary least-squares standard error (which
//! counts every column as an independent sample) is far too small. The effective sample size
//! n_eff = n / τ uses the integrated autocorrelation time τ = 1 + 2 Σₖ ρₖ of the residuals in
//! column order (summed while ρₖ > 0, i.e. over about one grain), and the slope's variance is
//! s² / Sxx with s² = SSE / (n_eff − 2) (the effective-sample-size correction of Santer et al.,
//! J. Geophys. Res. 105 (2000) 7337, with τ in place of their AR(1) estimate, which assumes an
//! exponential decay that a bumpy boundary does not have). The 95 % interval uses Student's t
//! with n_eff − 2 degrees of freedom.
//!
//! The heap's interval is the Student t interval of the mean over the views (their scatter
//! already holds the fit noise and the heap's own asymmetry); with one view, that view's.
use crate::boundary::Boundary;
use crate::result::{Line, ViewMeasurement};
use crate::stats::student_t_quantile;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The quality of one flank fit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct FlankFit {
    /// Standard error of the slope (px/px), corrected for correlated residuals; None when the
    /// residuals are so correlated that fewer than 3 effective samples remain.
    pub slope_se: Option<f64>,
    /// Standard error of the flank angle, degrees.
    pub angle_se_deg: Option<f64>,
    /// Coefficient of determination of the fit.
    pub r_squared: f64,
    /// Effective number of independent boundary samples (n / τ).
    pub n_eff: f64,
}

/// The uncertainty of one view's regression angle.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct ViewUncertainty {
    /// the left flank's fit
    pub left: FlankFit,
    /// the right flank's fit
    pub right: FlankFit,
    /// 95 % interval of the view's regression angle (the mean of the two flanks), degrees.
    pub regression_ci95_deg: Option<[f64; 2]>,
}

/// 95 % intervals of the heap's mean angles, degrees.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct HeapIntervals {
    /// Student t interval of the mean regression angle over the views (one view: that view's
    /// own interval); None when it cannot be formed.
    pub regression_ci95_deg: Option<[f64; 2]>,
    /// Student t interval of the mean triangle angle over the views; None for fewer than two
    /// views.
    pub triangle_ci95_deg: Option<[f64; 2]>,
}

/// The integrated autocorrelation time of `e` (in sample order): 1 + 2 Σ ρₖ over the lags
/// while ρₖ > 0 (at most n/2 lags); 1 for uncorrelated or too few samples.
pub fn autocorrelation_time(e: &[f64]) -> f64 {
    let n = e.len();
    let c0: f64 = e.iter().map(|v| v * v).sum();
    if n < 4 || c0 <= 0.0 {
        return 1.0;
    }
    let mut tau = 1.0;
    for k in 1..n / 2 {
        let ck: f64 = e[..n - k].iter().zip(&e[k..]).map(|(a, b)| a * b).sum();
        let rho = ck / c0;
        if rho <= 0.0 {
            break;
        }
        tau += 2.0 * rho;
    }
    tau.min(n as f64)
}

/// The fit statistics of the line `l` through the points (x ascending, h).
pub fn flank_fit(x: &[f64], h: &[f64], l: &Line) -> FlankFit {
    let n = x.len();
    let mx = x.iter().sum::<f64>() / n.max(1) as f64;
    let mh = h.iter().sum::<f64>() / n.max(1) as f64;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sst: f64 = h.iter().map(|v| (v - mh).powi(2)).sum();
    let e: Vec<f64> = x
        .iter()
        .zip(h)
        .map(|(xi, hi)| hi - l.slope * xi - l.intercept)
        .collect();
    let sse: f64 = e.iter().map(|v| v * v).sum();
    let n_eff = n as f64 / autocorrelation_time(&e);
    let slope_se = (n_eff > 3.0 && sxx > 0.0).then(|| (sse / (n_eff - 2.0) / sxx).sqrt());
    // dθ/ds = 1 / (1 + s²) rad
    let angle_se_deg = slope_se.map(|se| (se / (1.0 + l.slope * l.slope)).to_degrees());
    FlankFit {
        slope_se,
        angle_se_deg,
        r_squared: if sst > 0.0 { 1.0 - sse / sst } else { 1.0 },
        n_eff,
    }
}

/// The boundary points a flank line was fitted to: the valid columns of its side of the apex
/// within the line's x range (what the second pass of the fit selects).
fn points(b: &Boundary, apex_i: usize, l: &Line, left: bool) -> (Vec<f64>, Vec<f64>) {
    let side: Box<dyn Iterator<Item = usize>> = if left {
        Box::new(0..apex_i.min(b.h.len()))
    } else {
        Box::new(apex_i + 1..b.h.len())
    };
    side.filter(|&i| b.valid[i] && b.x[i] >= l.x_min && b.x[i] <= l.x_max)
        .map(|i| (b.x[i], b.h[i]))
        .unzip()
}

/// The uncertainty of a view whose flanks `lf`, `rf` were fitted to boundary `b` (apex at
/// column index `apex_i`).
pub fn view_uncertainty(b: &Boundary, apex_i: usize, lf: &Line, rf: &Line) -> ViewUncertainty {
    let fit = |l: &Line, left: bool| {
        let (x, h) = points(b, apex_i, l, left);
        flank_fit(&x, &h, l)
    };
    let (left, right) = (fit(lf, true), fit(rf, false));
    let regression_ci95_deg = match (left.angle_se_deg, right.angle_se_deg) {
        (Some(a), Some(c)) => {
            let mean = 0.5
                * (crate::fit::slope_angle_deg(lf.slope) + crate::fit::slope_angle_deg(rf.slope));
            // the mean of two independent flanks: se² = (a² + c²)/4, Welch–Satterthwaite dof
            let se = 0.5 * (a * a + c * c).sqrt();
            let dof = welch_dof(&[(a * a, left.n_eff - 2.0), (c * c, right.n_eff - 2.0)]);
            let half = student_t_quantile(0.975, dof) * se;
            Some([mean - half, mean + half])
        }
        _ => None,
    };
    ViewUncertainty {
        left,
        right,
        regression_ci95_deg,
    }
}

/// Welch–Satterthwaite degrees of freedom of a sum of variances (variance, its dof).
fn welch_dof(parts: &[(f64, f64)]) -> f64 {
    let total: f64 = parts.iter().map(|p| p.0).sum();
    let denom: f64 = parts.iter().map(|(v, d)| v * v / d).sum();
    if denom > 0.0 {
        total * total / denom
    } else {
        f64::INFINITY
    }
}

/// The Student t 95 % interval of the mean of `v` (None for fewer than 2 values).
fn mean_interval(v: &[f64]) -> Option<[f64; 2]> {
    let n = v.len();
    if n < 2 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let half = student_t_quantile(0.975, (n - 1) as f64) * sd / (n as f64).sqrt();
    Some([mean - half, mean + half])
}

/// The heap's intervals over its measured views (with one view: its own regression interval).
pub fn heap_intervals(views: &[ViewMeasurement]) -> HeapIntervals {
    let reg: Vec<f64> = views.iter().map(|v| v.regression_deg.mean).collect();
    let tri: Vec<f64> = views.iter().map(|v| v.triangle_deg).collect();
    HeapIntervals {
        regression_ci95_deg: match views {
            [one] => one.uncertainty.as_ref().and_then(|u| u.regression_ci95_deg),
            _ => mean_interval(&reg),
        },
        triangle_ci95_deg: mean_interval(&tri),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::fit_line;

    /// Reproducible normal deviates.
    struct Normal(u64);
    impl Normal {
        fn next(&mut self) -> f64 {
            let mut u = || {
                self.0 = self
                    .0
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        }
    }

    /// A flank of slope 0.7 over 300 columns with a surface of grains: white noise averaged
    /// over `grain` columns (neighbouring residuals move together over one grain).
    fn flank(rng: &mut Normal, grain: usize) -> (Vec<f64>, Vec<f64>) {
        let n = 300;
        let white: Vec<f64> = (0..n + grain).map(|_| rng.next()).collect();
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let h = (0..n)
            .map(|i| {
                0.7 * i as f64
                    + 5.0
                    + 2.0 * white[i..i + grain].iter().sum::<f64>() / (grain as f64).sqrt()
            })
            .collect();
        (x, h)
    }

    #[test]
    fn white_residuals_keep_every_sample() {
        let mut rng = Normal(3);
        let (x, h) = flank(&mut rng, 1);
        let l = fit_line(&x, &h).unwrap();
        let f = flank_fit(&x, &h, &l);
        assert!(f.n_eff > 200.0, "{f:?}");
        assert!(f.r_squared > 0.99 && f.r_squared < 1.0);
    }

    #[test]
    fn the_interval_covers_the_true_slope_95_percent_of_the_time_over_correlated_grains() {
        let (mut rng, trials, grain) = (Normal(11), 400, 15);
        let (mut covered, mut naive_covered) = (0, 0);
        for _ in 0..trials {
            let (x, h) = flank(&mut rng, grain);
            let l = fit_line(&x, &h).unwrap();
            let f = flank_fit(&x, &h, &l);
            let se = f.slope_se.unwrap();
            let t = student_t_quantile(0.975, f.n_eff - 2.0);
            covered += ((l.slope - 0.7).abs() <= t * se) as usize;
            // the textbook interval, every column independent
            let n = x.len() as f64;
            let sxx: f64 = x.iter().map(|v| (v - 149.5f64).powi(2)).sum();
            let naive = (l.rms_px * l.rms_px * n / (n - 2.0) / sxx).sqrt();
            naive_covered += ((l.slope - 0.7).abs() <= 1.968 * naive) as usize;
            // the correlation length is about one grain
            assert!(
                f.n_eff > 300.0 / (3.0 * grain as f64) && f.n_eff < 300.0 / (0.3 * grain as f64),
                "{f:?}"
            );
        }
        let (rate, naive) = (
            covered as f64 / trials as f64,
            naive_covered as f64 / trials as f64,
        );
        assert!((0.90..=0.99).contains(&rate), "coverage {rate}");
        assert!(
            naive < 0.6,
            "the uncorrected interval should be far too narrow: {naive}"
        );
    }

    #[test]
    fn the_heap_interval_is_the_mean_over_the_views() {
        assert_eq!(mean_interval(&[1.0]), None);
        let [lo, hi] = mean_interval(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        // mean 3, sd √2.5, t(0.975, 4) = 2.776
        let half = 2.776_445 * (2.5f64).sqrt() / 5f64.sqrt();
        assert!((lo - (3.0 - half)).abs() < 1e-4 && (hi - (3.0 + half)).abs() < 1e-4);
    }
}
