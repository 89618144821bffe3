//! The response surface of a sweep: a least-squares quadratic (linregress) of the angle in the
//! swept parameters — angle ~ 1 + a + b + a² + b² + a·b for two axes (a = μs, b = μr), angle ~ 1
//! + a + a² for one — and its target iso-line with a 95 % confidence band.
//!
//! The band is where the target lies within the 95 % confidence interval of the fitted mean
//! angle: |f̂(a, b) − target| ≤ t(0.975, n − p) · se(f̂(a, b)), with se² = xᵀ C x, C = s² (XᵀX)⁻¹
//! the covariance of the parameters (its diagonal is the square of linregress' standard errors;
//! the off-diagonal terms matter: the quadratic terms are strongly correlated with the linear
//! ones, so a band from the standard errors alone, as if independent, would be far too wide).
use crate::grid::calibrate::{band, crossings};
use anyhow::{anyhow, bail, Result};
use linregress::{FormulaRegressionBuilder, RegressionDataBuilder};
use repose_vision::stats::student_t_quantile;
use serde::Serialize;

/// A fitted quadratic surface.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct Surface {
    /// The terms, in the order of the coefficients (e.g. "1", "mu_s", "mu_r", "mu_s^2", …).
    pub terms: Vec<String>,
    /// Least-squares coefficients, degrees per unit of each term.
    pub coefficients: Vec<f64>,
    /// Their standard errors (linregress).
    pub std_errors: Vec<f64>,
    /// Coefficient of determination.
    pub r_squared: f64,
    /// Residual standard deviation s, degrees.
    pub residual_sd_deg: f64,
    /// Residual degrees of freedom n − p.
    pub dof: usize,
    /// Covariance of the coefficients, s² (XᵀX)⁻¹.
    #[serde(skip)]
    pub covariance: Vec<Vec<f64>>,
}

/// The term values of a point (1 or 2 parameters).
fn features(x: &[f64]) -> Vec<f64> {
    match *x {
        [a] => vec![1.0, a, a * a],
        [a, b] => vec![1.0, a, b, a * a, b * b, a * b],
        _ => unreachable!("1 or 2 parameters"),
    }
}

/// Inverts a small symmetric positive-definite matrix (Gauss–Jordan with partial pivoting).
fn invert(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let mut a: Vec<Vec<f64>> = m
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = r.clone();
            row.extend((0..n).map(|j| (i == j) as u8 as f64));
            row
        })
        .collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        let d = a[c][c];
        a[c].iter_mut().for_each(|v| *v /= d);
        for r in 0..n {
            if r != c {
                let f = a[r][c];
                let pivot = a[c].clone();
                a[r].iter_mut().zip(&pivot).for_each(|(v, p)| *v -= f * p);
            }
        }
    }
    Some(a.into_iter().map(|r| r[n..].to_vec()).collect())
}

/// Fits the quadratic surface to `points` (parameter values) and `angles`; `labels` name the
/// parameters. Needs at least one point more than terms.
pub fn fit(labels: &[String], points: &[Vec<f64>], angles: &[f64]) -> Result<Surface> {
    let dims = labels.len();
    if !(1..=2).contains(&dims) {
        bail!("the response surface is fitted over 1 or 2 parameters, not {dims}");
    }
    let p = if dims == 1 { 3 } else { 6 };
    if points.len() <= p {
        bail!(
            "the quadratic response surface has {p} terms: it needs at least {} points, the sweep has {}",
            p + 1,
            points.len()
        );
    }
    let cols: Vec<Vec<f64>> = (1..p)
        .map(|k| points.iter().map(|x| features(x)[k]).collect())
        .collect();
    let names: Vec<String> = (1..p).map(|k| format!("t{k}")).collect();
    let mut data: Vec<(String, Vec<f64>)> = vec![("y".into(), angles.to_vec())];
    data.extend(names.iter().cloned().zip(cols));
    let data = RegressionDataBuilder::new()
        .build_from(data)
        .map_err(|e| anyhow!("response surface: {e}"))?;
    let model = FormulaRegressionBuilder::new()
        .data(&data)
        .data_columns("y", names.iter().map(String::as_str))
        .fit()
        .map_err(|e| anyhow!("response surface: {e} (are the swept values distinct enough?)"))?;
    // (XᵀX)⁻¹ for the covariance of the mean response
    let mut xtx = vec![vec![0.0; p]; p];
    for x in points {
        let f = features(x);
        for i in 0..p {
            for j in 0..p {
                xtx[i][j] += f[i] * f[j];
            }
        }
    }
    let inv = invert(&xtx).ok_or_else(|| anyhow!("response surface: singular design"))?;
    let s2 = model.scale();
    let (a, b) = (&labels[0], labels.get(1));
    let terms = match b {
        None => vec!["1".into(), a.clone(), format!("{a}^2")],
        Some(b) => vec![
            "1".into(),
            a.clone(),
            b.clone(),
            format!("{a}^2"),
            format!("{b}^2"),
            format!("{a}*{b}"),
        ],
    };
    Ok(Surface {
        terms,
        coefficients: model.parameters().to_vec(),
        std_errors: model.se().to_vec(),
        r_squared: model.rsquared(),
        residual_sd_deg: s2.sqrt(),
        dof: points.len() - p,
        covariance: inv
            .iter()
            .map(|r| r.iter().map(|v| v * s2).collect())
            .collect(),
    })
}

impl Surface {
    /// The fitted angle at `x` and its standard error (of the mean response).
    pub fn predict(&self, x: &[f64]) -> (f64, f64) {
        let f = features(x);
        let y: f64 = f.iter().zip(&self.coefficients).map(|(a, b)| a * b).sum();
        let mut var = 0.0;
        for (i, fi) in f.iter().enumerate() {
            for (j, fj) in f.iter().enumerate() {
                var += fi * self.covariance[i][j] * fj;
            }
        }
        (y, var.max(0.0).sqrt())
    }

    /// The two-sided 95 % Student t factor of the residual degrees of freedom.
    pub fn t95(&self) -> f64 {
        student_t_quantile(0.975, self.dof as f64)
    }
}

/// One point of the iso-line: at first-parameter value `x`, the second-parameter values where
/// the surface equals the target, and the intervals of the 95 % band.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct IsoPoint {
    pub x: f64,
    pub hits: Vec<f64>,
    pub band: Vec<(f64, f64)>,
}

/// Samples of an interval.
fn samples(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect()
}

/// Where along `ys` (at fixed other coordinates given by `at`) the surface hits `target`, and
/// where the target is inside the 95 % interval of the surface.
fn along(s: &Surface, ys: &[f64], at: impl Fn(f64) -> Vec<f64>, target: f64) -> IsoPoint {
    let t = s.t95();
    let (f, g): (Vec<f64>, Vec<f64>) = ys
        .iter()
        .map(|&y| {
            let (v, se) = s.predict(&at(y));
            (v, (v - target).abs() - t * se)
        })
        .unzip();
    IsoPoint {
        x: f64::NAN,
        hits: crossings(ys, &f, target),
        band: band(ys, &g, f64::NEG_INFINITY, 0.0),
    }
}

/// The target iso-line over the swept ranges: for two parameters, at `steps + 1` values of the
/// first across its range, the second's hits and band within its range; for one parameter, one
/// point (x NaN) with the hits and band along it.
pub fn iso_line(s: &Surface, ranges: &[(f64, f64)], target: f64, steps: usize) -> Vec<IsoPoint> {
    const FINE: usize = 800;
    match *ranges {
        [(lo, hi)] => vec![along(s, &samples(lo, hi, FINE), |a| vec![a], target)],
        [(alo, ahi), (blo, bhi)] => {
            let ys = samples(blo, bhi, FINE);
            samples(alo, ahi, steps)
                .into_iter()
                .map(|a| IsoPoint {
                    x: a,
                    ..along(s, &ys, |b| vec![a, b], target)
                })
                .collect()
        }
        _ => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible normal deviate (Box–Muller on a linear congruential generator).
    fn noise(state: &mut u64) -> f64 {
        let mut u = || {
            *state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((*state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    fn truth(a: f64, b: f64) -> f64 {
        18.0 + 25.0 * a + 30.0 * b - 8.0 * a * a - 12.0 * b * b + 5.0 * a * b
    }

    fn grid() -> Vec<Vec<f64>> {
        let v = [0.2, 0.35, 0.5, 0.65, 0.8];
        v.iter()
            .flat_map(|&a| v.iter().map(move |&b| vec![a, b]))
            .collect()
    }

    #[test]
    fn an_exact_quadratic_is_recovered_with_its_iso_line() {
        let pts = grid();
        let y: Vec<f64> = pts.iter().map(|p| truth(p[0], p[1])).collect();
        let labels = vec!["mu_s".to_string(), "mu_r".to_string()];
        let s = fit(&labels, &pts, &y).unwrap();
        let want = [18.0, 25.0, 30.0, -8.0, -12.0, 5.0];
        for (c, w) in s.coefficients.iter().zip(want) {
            assert!((c - w).abs() < 1e-9, "{:?}", s.coefficients);
        }
        assert_eq!(s.terms[5], "mu_s*mu_r");
        assert!(s.r_squared > 1.0 - 1e-12);
        // every hit is on the analytic iso-line
        for p in iso_line(&s, &[(0.2, 0.8), (0.2, 0.8)], 38.0, 6) {
            for &b in &p.hits {
                assert!((truth(p.x, b) - 38.0).abs() < 1e-3, "{p:?}");
            }
        }
    }

    #[test]
    fn the_covariance_has_the_standard_errors_on_its_diagonal() {
        let pts = grid();
        let mut st = 7;
        let y: Vec<f64> = pts
            .iter()
            .map(|p| truth(p[0], p[1]) + 0.8 * noise(&mut st))
            .collect();
        let s = fit(&["a".into(), "b".into()], &pts, &y).unwrap();
        for (k, se) in s.std_errors.iter().enumerate() {
            assert!((s.covariance[k][k].sqrt() / se - 1.0).abs() < 1e-6, "{k}");
        }
        // at a design point, se(f̂) < s (averaging), and > 0
        let (_, se) = s.predict(&[0.5, 0.5]);
        assert!(se > 0.0 && se < s.residual_sd_deg);
    }

    #[test]
    fn the_band_covers_the_true_iso_line_95_percent_of_the_time() {
        // Many noisy sweeps of the same surface: the fraction of sweeps whose band (at a = 0.5)
        // contains the true μr of the target must be near 95 %.
        let pts = grid();
        let labels = vec!["a".to_string(), "b".to_string()];
        // truth(0.5, b) = 38 at b = b0
        let b0 = {
            let (mut lo, mut hi) = (0.2, 0.8);
            for _ in 0..100 {
                let m = 0.5 * (lo + hi);
                if truth(0.5, m) < 38.0 {
                    lo = m
                } else {
                    hi = m
                }
            }
            0.5 * (lo + hi)
        };
        let (mut covered, trials, mut st) = (0, 400, 99u64);
        for _ in 0..trials {
            let y: Vec<f64> = pts
                .iter()
                .map(|p| truth(p[0], p[1]) + 1.0 * noise(&mut st))
                .collect();
            let s = fit(&labels, &pts, &y).unwrap();
            let p = &iso_line(&s, &[(0.5, 0.5), (0.2, 0.8)], 38.0, 1)[0];
            covered += p.band.iter().any(|&(lo, hi)| lo <= b0 && b0 <= hi) as usize;
        }
        let rate = covered as f64 / trials as f64;
        assert!((0.91..=0.985).contains(&rate), "coverage {rate}");
    }

    #[test]
    fn too_few_points_are_refused() {
        let pts: Vec<Vec<f64>> = grid().into_iter().take(6).collect();
        let e = fit(&["a".into(), "b".into()], &pts, &[1.0; 6]).unwrap_err();
        assert!(e.to_string().contains("at least 7 points"), "{e}");
    }
}
