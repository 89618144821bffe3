//! A small Gaussian-process regressor for Bayesian optimisation over a box scaled to [0, 1]^d.
//!
//! Kernel: Matérn 5/2 with one length scale per dimension, plus a nugget (the DEM heap is
//! noisy: another seed gives another heap, so the surrogate must not interpolate the noise).
//! The outputs are standardised (mean 0, sd 1) before fitting; the kernel amplitude is profiled
//! out analytically (its maximum-likelihood value is yᵀK⁻¹y / n for the correlation matrix K),
//! and the length scales and the nugget maximise the profiled marginal likelihood over a small
//! grid: the best isotropic scale first, then two coordinate-wise passes per dimension. Grid
//! search instead of gradients keeps the fit deterministic and free of local-optimiser tuning,
//! and with tens of points a Cholesky factorisation costs microseconds.
use ndarray::{Array1, Array2, ArrayView1};

/// Length scales tried (in units of the box side).
const LENGTHS: [f64; 9] = [0.04, 0.07, 0.1, 0.15, 0.22, 0.33, 0.5, 0.8, 1.5];
/// Nuggets tried (as a fraction of the standardised output variance).
const NUGGETS: [f64; 5] = [1e-6, 1e-3, 1e-2, 0.05, 0.2];

/// The hyper-parameters of a fitted process.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Hyper {
    /// Length scale per input dimension (box side = 1).
    pub length: Vec<f64>,
    /// Noise variance relative to the signal variance.
    pub nugget: f64,
}

/// A fitted Gaussian process.
#[derive(Clone, Debug)]
pub struct Gp {
    x: Array2<f64>,
    chol: Array2<f64>,
    alpha: Array1<f64>,
    y_mean: f64,
    y_scale: f64,
    sigma2: f64,
    /// The hyper-parameters in use.
    pub hyper: Hyper,
}

/// Why a process cannot be fitted.
#[derive(thiserror::Error, Debug, PartialEq)]
pub enum GpError {
    #[error("need at least 2 points to fit a Gaussian process, got {0}")]
    TooFew(usize),
    #[error("{points} points but {values} values")]
    Length { points: usize, values: usize },
    #[error("the value of point {0} is not a finite number")]
    NotFinite(usize),
    #[error("the covariance matrix is not positive definite for any hyper-parameter tried")]
    Singular,
}

fn matern52(r: f64) -> f64 {
    let s = 5f64.sqrt() * r;
    (1.0 + s + s * s / 3.0) * (-s).exp()
}

fn corr(a: ArrayView1<f64>, b: ArrayView1<f64>, length: &[f64]) -> f64 {
    let r2: f64 = a
        .iter()
        .zip(b.iter())
        .zip(length)
        .map(|((p, q), l)| ((p - q) / l).powi(2))
        .sum();
    matern52(r2.sqrt())
}

/// The lower Cholesky factor of a symmetric matrix, or None if it is not positive definite.
pub fn cholesky(a: &Array2<f64>) -> Option<Array2<f64>> {
    let n = a.nrows();
    let mut l = Array2::<f64>::zeros((n, n));
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[[i, k]] * l[[j, k]]).sum();
            if i == j {
                let d = a[[i, i]] - s;
                if !(d > 0.0) {
                    return None;
                }
                l[[i, i]] = d.sqrt();
            } else {
                l[[i, j]] = (a[[i, j]] - s) / l[[j, j]];
            }
        }
    }
    Some(l)
}

/// Solves L z = b for lower-triangular L.
fn solve_lower(l: &Array2<f64>, b: &Array1<f64>) -> Array1<f64> {
    let n = b.len();
    let mut z = Array1::<f64>::zeros(n);
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[[i, k]] * z[k]).sum();
        z[i] = (b[i] - s) / l[[i, i]];
    }
    z
}

/// Solves Lᵀ x = z for lower-triangular L.
fn solve_upper_t(l: &Array2<f64>, z: &Array1<f64>) -> Array1<f64> {
    let n = z.len();
    let mut x = Array1::<f64>::zeros(n);
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[[k, i]] * x[k]).sum();
        x[i] = (z[i] - s) / l[[i, i]];
    }
    x
}

/// The factorised correlation matrix of standardised outputs `yn` and its profiled
/// log-likelihood (up to a constant).
struct Factor {
    chol: Array2<f64>,
    alpha: Array1<f64>,
    sigma2: f64,
    log_lik: f64,
}

fn factor(x: &Array2<f64>, yn: &Array1<f64>, hyper: &Hyper) -> Option<Factor> {
    let n = x.nrows();
    let mut k = Array2::<f64>::zeros((n, n));
    for i in 0..n {
        for j in 0..=i {
            let c = corr(x.row(i), x.row(j), &hyper.length);
            k[[i, j]] = c;
            k[[j, i]] = c;
        }
        k[[i, i]] += hyper.nugget;
    }
    let chol = cholesky(&k)?;
    let alpha = solve_upper_t(&chol, &solve_lower(&chol, yn));
    let sigma2 = (yn.dot(&alpha) / n as f64).max(1e-12);
    let log_det: f64 = (0..n).map(|i| chol[[i, i]].ln()).sum();
    let log_lik = -0.5 * n as f64 * sigma2.ln() - log_det;
    Some(Factor {
        chol,
        alpha,
        sigma2,
        log_lik,
    })
}

impl Gp {
    /// Fits a process to points `x` (n × d, each coordinate in [0, 1]) and values `y`, choosing
    /// the hyper-parameters by maximum likelihood over the grid.
    pub fn fit(x: &Array2<f64>, y: &[f64]) -> Result<Gp, GpError> {
        let (x, yn, y_mean, y_scale) = standardise(x, y)?;
        let d = x.ncols();
        let score = |h: &Hyper| factor(&x, &yn, h).map(|f| f.log_lik);
        let mut best: Option<(f64, Hyper)> = None;
        let consider = |h: Hyper, best: &mut Option<(f64, Hyper)>| {
            if let Some(ll) = score(&h) {
                // Strictly better only: ties keep the earlier (deterministic) choice.
                if best.as_ref().is_none_or(|(b, _)| ll > *b) {
                    *best = Some((ll, h));
                }
            }
        };
        for &nugget in &NUGGETS {
            for &l in &LENGTHS {
                consider(
                    Hyper {
                        length: vec![l; d],
                        nugget,
                    },
                    &mut best,
                );
            }
        }
        if best.is_none() {
            return Err(GpError::Singular);
        }
        if d > 1 {
            for _pass in 0..2 {
                for dim in 0..d {
                    let start = best.as_ref().map(|(_, h)| h.clone()).expect("set above");
                    for &l in &LENGTHS {
                        let mut h = start.clone();
                        h.length[dim] = l;
                        consider(h, &mut best);
                    }
                }
            }
        }
        let (_, hyper) = best.ok_or(GpError::Singular)?;
        Gp::assemble(x, yn, y_mean, y_scale, hyper)
    }

    /// Fits a process with given hyper-parameters (e.g. those of an earlier fit, as the
    /// "kriging believer" batch rule does after adding a believed value).
    pub fn with_hyper(x: &Array2<f64>, y: &[f64], hyper: Hyper) -> Result<Gp, GpError> {
        let (x, yn, y_mean, y_scale) = standardise(x, y)?;
        Gp::assemble(x, yn, y_mean, y_scale, hyper)
    }

    fn assemble(
        x: Array2<f64>,
        yn: Array1<f64>,
        y_mean: f64,
        y_scale: f64,
        hyper: Hyper,
    ) -> Result<Gp, GpError> {
        let f = factor(&x, &yn, &hyper).ok_or(GpError::Singular)?;
        Ok(Gp {
            x,
            chol: f.chol,
            alpha: f.alpha,
            y_mean,
            y_scale,
            sigma2: f.sigma2,
            hyper,
        })
    }

    /// The predicted mean and standard deviation of the (noise-free) function at `p`.
    pub fn predict(&self, p: &[f64]) -> (f64, f64) {
        let p = ArrayView1::from(p);
        let k: Array1<f64> = self
            .x
            .rows()
            .into_iter()
            .map(|xi| corr(p, xi, &self.hyper.length))
            .collect();
        let mean = self.y_mean + self.y_scale * k.dot(&self.alpha);
        let v = solve_lower(&self.chol, &k);
        let var = (self.sigma2 * (1.0 - v.dot(&v))).max(0.0);
        (mean, self.y_scale * var.sqrt())
    }
}

/// Checks the data and standardises the outputs: (x, y normalised, mean, scale).
fn standardise(
    x: &Array2<f64>,
    y: &[f64],
) -> Result<(Array2<f64>, Array1<f64>, f64, f64), GpError> {
    let n = x.nrows();
    if n != y.len() {
        return Err(GpError::Length {
            points: n,
            values: y.len(),
        });
    }
    if n < 2 {
        return Err(GpError::TooFew(n));
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(GpError::NotFinite(i));
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let scale = if var > 0.0 { var.sqrt() } else { 1.0 };
    let yn = y.iter().map(|v| (v - mean) / scale).collect();
    Ok((x.clone(), yn, mean, scale))
}

/// The standard normal cumulative distribution (the measurement's own, shared).
use repose_vision::stats::normal_cdf;

/// Expected improvement below `best` of a normal prediction (mean, sd), for minimisation.
pub fn expected_improvement(mean: f64, sd: f64, best: f64) -> f64 {
    let gain = best - mean;
    if sd <= 0.0 {
        return gain.max(0.0);
    }
    let z = gain / sd;
    let pdf = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (gain * normal_cdf(z) + sd * pdf).max(0.0)
}

/// `k` new points from `candidates` for the minimisation of the function sampled at `x` with
/// values `y`: each the maximiser of the expected improvement, after which it is added to the
/// data with its predicted mean as if observed (the "kriging believer" batch rule, so that one
/// batch spreads out instead of piling on one spot). Returns the indices of the chosen
/// candidates and the process fitted to the real data. Deterministic: ties go to the first
/// candidate.
pub fn propose(
    x: &Array2<f64>,
    y: &[f64],
    candidates: &[Vec<f64>],
    k: usize,
) -> Result<(Vec<usize>, Gp), GpError> {
    let gp = Gp::fit(x, y)?;
    let d = x.ncols();
    let (mut xs, mut ys) = (x.clone(), y.to_vec());
    let best = y.iter().copied().fold(f64::INFINITY, f64::min);
    let mut chosen = Vec::new();
    let mut current = gp.clone();
    for _ in 0..k.min(candidates.len()) {
        let mut pick: Option<(usize, f64, f64)> = None; // (index, EI, sd)
        for (i, c) in candidates.iter().enumerate() {
            if chosen.contains(&i) {
                continue;
            }
            let (m, s) = current.predict(c);
            let ei = expected_improvement(m, s, best);
            // EI first; where it vanishes everywhere, the most uncertain candidate.
            let better = pick.is_none_or(|(_, e, sd)| ei > e || (ei == e && s > sd));
            if better {
                pick = Some((i, ei, s));
            }
        }
        let Some((i, _, _)) = pick else { break };
        chosen.push(i);
        let (m, _) = current.predict(&candidates[i]);
        let row = Array2::from_shape_vec((1, d), candidates[i].clone()).expect("d values");
        xs = ndarray::concatenate![ndarray::Axis(0), xs, row];
        ys.push(m);
        current = Gp::with_hyper(&xs, &ys, gp.hyper.clone())?;
    }
    Ok((chosen, gp))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(v: &[[f64; 2]]) -> Array2<f64> {
        Array2::from_shape_vec((v.len(), 2), v.iter().flatten().copied().collect()).unwrap()
    }

    fn grid(n: usize) -> Vec<[f64; 2]> {
        (0..n * n)
            .map(|k| {
                [
                    (k / n) as f64 / (n - 1) as f64,
                    (k % n) as f64 / (n - 1) as f64,
                ]
            })
            .collect()
    }

    fn smooth(p: &[f64]) -> f64 {
        (3.0 * p[0]).sin() + (p[1] - 0.3).powi(2) * 2.0
    }

    #[test]
    fn cholesky_reproduces_the_matrix() {
        let a = Array2::from_shape_vec((3, 3), vec![4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0])
            .unwrap();
        let l = cholesky(&a).unwrap();
        let back = l.dot(&l.t());
        for (p, q) in back.iter().zip(a.iter()) {
            assert!((p - q).abs() < 1e-12);
        }
        let not_pd = Array2::from_shape_vec((2, 2), vec![1.0, 2.0, 2.0, 1.0]).unwrap();
        assert!(cholesky(&not_pd).is_none());
    }

    #[test]
    fn the_normal_cdf_matches_known_values() {
        for (z, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.959_964, 0.025),
            (3.0, 0.998_650_102),
        ] {
            assert!(
                (normal_cdf(z) - p).abs() < 2e-7,
                "Φ({z}) = {}",
                normal_cdf(z)
            );
        }
    }

    #[test]
    fn it_interpolates_noise_free_training_points() {
        let pts = grid(4);
        let x = points(&pts);
        let y: Vec<f64> = pts.iter().map(|p| smooth(p)).collect();
        let gp = Gp::fit(&x, &y).unwrap();
        for (p, v) in pts.iter().zip(&y) {
            let (m, s) = gp.predict(p);
            assert!((m - v).abs() < 0.02, "at {p:?}: {m} vs {v}");
            assert!(s < 0.05, "sd {s} at a training point");
        }
    }

    #[test]
    fn it_predicts_a_smooth_function_between_the_points() {
        let pts = grid(6);
        let x = points(&pts);
        let y: Vec<f64> = pts.iter().map(|p| smooth(p)).collect();
        let gp = Gp::fit(&x, &y).unwrap();
        let mut worst = 0f64;
        for k in 0..50 {
            let p = [(k as f64 * 0.137) % 1.0, (k as f64 * 0.291 + 0.05) % 1.0];
            worst = worst.max((gp.predict(&p).0 - smooth(&p)).abs());
        }
        // The function spans about 1.5; a good surrogate is within a few per cent.
        assert!(worst < 0.05, "worst error {worst}");
    }

    #[test]
    fn the_variance_shrinks_near_the_data() {
        let pts = [[0.1, 0.1], [0.2, 0.15], [0.15, 0.3], [0.3, 0.2]];
        let x = points(&pts);
        let y: Vec<f64> = pts.iter().map(|p| smooth(p)).collect();
        let gp = Gp::fit(&x, &y).unwrap();
        let near = gp.predict(&[0.18, 0.18]).1;
        let far = gp.predict(&[0.95, 0.9]).1;
        assert!(near < 0.5 * far, "near {near}, far {far}");
    }

    #[test]
    fn noisy_data_get_a_nugget() {
        // The same smooth function plus a pseudo-random ±0.3 "seed" noise: interpolating it
        // exactly would be overfitting, and the likelihood prefers a nugget.
        let pts = grid(6);
        let x = points(&pts);
        let noise = |k: u64| {
            let h = k
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((h >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.6
        };
        let y: Vec<f64> = pts
            .iter()
            .enumerate()
            .map(|(k, p)| smooth(p) + noise(k as u64))
            .collect();
        let gp = Gp::fit(&x, &y).unwrap();
        assert!(gp.hyper.nugget >= 1e-2, "{:?}", gp.hyper);
    }

    #[test]
    fn expected_improvement_rewards_low_means_and_uncertainty() {
        assert!(expected_improvement(0.0, 1.0, 1.0) > expected_improvement(0.5, 1.0, 1.0));
        assert!(expected_improvement(1.0, 2.0, 1.0) > expected_improvement(1.0, 1.0, 1.0));
        assert_eq!(expected_improvement(2.0, 0.0, 1.0), 0.0);
        // EI(mean = best, sd = 1) = φ(0) = 1/√(2π)
        assert!((expected_improvement(1.0, 1.0, 1.0) - 0.398_942_28).abs() < 1e-6);
    }

    #[test]
    fn proposals_head_for_the_minimum_and_are_deterministic() {
        // f = distance² to (0.7, 0.4), sampled on a coarse grid far from it.
        let f = |p: &[f64]| (p[0] - 0.7).powi(2) + (p[1] - 0.4).powi(2);
        let mut pts = grid(3);
        pts.push([0.3, 0.8]);
        let x = points(&pts);
        let y: Vec<f64> = pts.iter().map(|p| f(p)).collect();
        let cands: Vec<Vec<f64>> = grid(21).iter().map(|p| p.to_vec()).collect();
        let (a, _) = propose(&x, &y, &cands, 3).unwrap();
        let (b, _) = propose(&x, &y, &cands, 3).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 3);
        let first = &cands[a[0]];
        assert!(f(first) < 0.03, "first proposal {first:?}");
        // The batch spreads: no two proposals coincide.
        assert!(a[0] != a[1] && a[1] != a[2] && a[0] != a[2]);
    }
}
