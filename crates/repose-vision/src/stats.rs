//! Welch's two-sample t-test for comparing two heaps' per-view angles: the difference of the
//! means, its confidence interval with the Welch–Satterthwaite degrees of freedom, and the
//! Student t distribution it needs (CDF through the regularised incomplete beta function,
//! quantile by bisection).
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Mean, sample standard deviation (n − 1) and size of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Sample {
    /// arithmetic mean
    pub mean: f64,
    /// sample standard deviation; 0 when n = 1
    pub std: f64,
    /// number of values
    pub n: usize,
}

impl Sample {
    /// The sample of `values` (None when empty or when a value is not finite).
    pub fn of(values: &[f64]) -> Option<Sample> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(Sample { mean, std, n })
    }
}

/// The outcome of Welch's test of B − A.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Welch {
    /// mean of B − mean of A
    pub difference: f64,
    /// standard error of the difference (None when it cannot be estimated)
    pub std_error: Option<f64>,
    /// Welch–Satterthwaite degrees of freedom (None when undefined: n = 1 or both variances 0)
    pub dof: Option<f64>,
    /// confidence level of `ci`, e.g. 0.95
    pub level: f64,
    /// confidence interval of the difference (None: cannot test)
    pub ci: Option<[f64; 2]>,
    /// true when 0 lies inside the interval; None when it cannot be tested
    pub agree: Option<bool>,
    /// why the test could not be done, or a caveat
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Welch's test of B − A at confidence `level` (e.g. 0.95).
///
/// n = 1 on either side: no standard deviation, "cannot test" (ci and agree None). Both
/// variances zero: the difference is exact, so the interval is [d, d] and they agree only if
/// d = 0 (with a note).
pub fn welch(a: &Sample, b: &Sample, level: f64) -> Welch {
    let difference = b.mean - a.mean;
    let mut w = Welch {
        difference,
        std_error: None,
        dof: None,
        level,
        ci: None,
        agree: None,
        note: None,
    };
    if !(level > 0.0 && level < 1.0) {
        w.note = Some(format!(
            "confidence level {level} is not in (0, 1): cannot test"
        ));
        return w;
    }
    if a.n < 2 || b.n < 2 {
        let which = match (a.n < 2, b.n < 2) {
            (true, true) => "A and B have",
            (true, false) => "A has",
            _ => "B has",
        };
        w.note = Some(format!(
            "{which} a single value (no standard deviation): cannot test"
        ));
        return w;
    }
    let (va, vb) = (a.std * a.std / a.n as f64, b.std * b.std / b.n as f64);
    let se2 = va + vb;
    if se2 == 0.0 {
        w.std_error = Some(0.0);
        w.ci = Some([difference, difference]);
        w.agree = Some(difference == 0.0);
        w.note = Some("both samples have zero spread: the difference is taken as exact".into());
        return w;
    }
    let dof = se2 * se2 / (va * va / (a.n - 1) as f64 + vb * vb / (b.n - 1) as f64);
    let se = se2.sqrt();
    let t = student_t_quantile(0.5 + level / 2.0, dof);
    let ci = [difference - t * se, difference + t * se];
    w.std_error = Some(se);
    w.dof = Some(dof);
    w.ci = Some(ci);
    w.agree = Some(ci[0] <= 0.0 && 0.0 <= ci[1]);
    w
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; ~1e-15 relative).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..10_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < TINY { TINY } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < TINY { TINY } else { c };
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < TINY { TINY } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < TINY { TINY } else { c };
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// Regularised incomplete beta function I_x(a, b), a, b > 0, 0 ≤ x ≤ 1.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// Standard normal CDF (the limit of Student's t for infinite degrees of freedom).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// Complementary error function (Chebyshev fit, W. H. Press et al.; relative error < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let ans = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        ans
    } else {
        2.0 - ans
    }
}

/// CDF of Student's t with `dof` degrees of freedom (any real dof > 0; ∞ gives the normal).
pub fn student_t_cdf(t: f64, dof: f64) -> f64 {
    if dof.is_infinite() || dof > 1e7 {
        return normal_cdf(t);
    }
    let x = dof / (dof + t * t);
    let tail = 0.5 * incomplete_beta(dof / 2.0, 0.5, x);
    if t >= 0.0 {
        1.0 - tail
    } else {
        tail
    }
}

/// Quantile of Student's t: the t with CDF(t) = p, for 0 < p < 1 and dof > 0 (∞ allowed),
/// by bisection to ~1e-12.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    assert!(
        p > 0.0 && p < 1.0 && dof > 0.0,
        "student_t_quantile: p in (0,1), dof > 0"
    );
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, dof);
    }
    let mut hi = 1.0;
    while student_t_cdf(hi, dof) < p && hi < 1e12 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, dof) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 * hi.max(1.0) {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_tables() {
        for (dof, want) in [
            (1.0, 12.706),
            (2.0, 4.303),
            (5.0, 2.571),
            (10.0, 2.228),
            (30.0, 2.042),
            (f64::INFINITY, 1.960),
        ] {
            let t = student_t_quantile(0.975, dof);
            assert!((t - want).abs() < 6e-4, "dof {dof}: {t} vs {want}");
        }
        assert!((student_t_quantile(0.995, 7.0) - 3.499).abs() < 6e-4);
        assert!((student_t_quantile(0.025, 5.0) + 2.571).abs() < 6e-4);
        // a non-integer dof lies between its neighbours
        let t = student_t_quantile(0.975, 3.5);
        assert!(t < student_t_quantile(0.975, 3.0) && t > student_t_quantile(0.975, 4.0));
    }

    #[test]
    fn t_cdf_of_cauchy_is_closed_form() {
        // dof = 1 is the Cauchy distribution: F(t) = 1/2 + atan(t)/π
        for t in [-3.0, -0.4, 0.0, 0.7, 5.0, 40.0] {
            let f = 0.5 + f64::atan(t) / std::f64::consts::PI;
            assert!((student_t_cdf(t, 1.0) - f).abs() < 1e-12, "t {t}");
        }
        // dof = 2: F(t) = 1/2 + t / (2 sqrt(2 + t²))
        for t in [-2.0, 0.3, 3.0] {
            let f = 0.5 + t / (2.0 * (2.0f64 + t * t).sqrt());
            assert!((student_t_cdf(t, 2.0) - f).abs() < 1e-12, "t {t}");
        }
    }

    #[test]
    fn welch_matches_a_hand_computed_example() {
        // A = 1..5: mean 3, var 2.5; B = 2, 4, 6: mean 4, var 4
        let a = Sample::of(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let b = Sample::of(&[2.0, 4.0, 6.0]).unwrap();
        assert!(a.mean == 3.0 && (a.std * a.std - 2.5).abs() < 1e-12 && a.n == 5);
        let w = welch(&a, &b, 0.95);
        assert_eq!(w.difference, 1.0);
        // se² = 2.5/5 + 4/3 = 11/6; dof = (11/6)² / (0.5²/4 + (4/3)²/2) = 3.5328…
        let se = (11.0f64 / 6.0).sqrt();
        let dof = (11.0f64 / 6.0).powi(2) / (0.0625 + 16.0 / 18.0);
        assert!((w.std_error.unwrap() - se).abs() < 1e-12);
        assert!((w.dof.unwrap() - dof).abs() < 1e-12);
        assert!((dof - 3.5328).abs() < 1e-4);
        // t_{0.975, 3.5328} ≈ 2.9167 (between 3.182 at 3 and 2.776 at 4)
        let t = (w.ci.unwrap()[1] - 1.0) / se;
        assert!((student_t_cdf(t, dof) - 0.975).abs() < 1e-10);
        assert!(t > 2.776 && t < 3.182, "{t}");
        assert_eq!(w.agree, Some(true));
    }

    #[test]
    fn clearly_different_samples_disagree() {
        let a = Sample::of(&[38.0, 38.2, 37.9, 38.1, 38.0, 37.8, 38.1, 38.0]).unwrap();
        let b = Sample::of(&[40.0, 40.1, 39.9, 40.2, 40.0, 39.8, 40.1, 40.0]).unwrap();
        let w = welch(&a, &b, 0.95);
        assert_eq!(w.agree, Some(false));
        let [lo, hi] = w.ci.unwrap();
        assert!(lo < w.difference && w.difference < hi && lo > 1.5 && hi < 2.5);
    }

    #[test]
    fn degenerate_samples_are_handled() {
        let one = Sample::of(&[38.0]).unwrap();
        let many = Sample::of(&[37.0, 39.0]).unwrap();
        let w = welch(&one, &many, 0.95);
        assert_eq!((w.ci, w.agree), (None, None));
        assert!(w.note.unwrap().contains("cannot test"));
        let z1 = Sample::of(&[38.0, 38.0]).unwrap();
        let z2 = Sample::of(&[38.0, 38.0, 38.0]).unwrap();
        assert_eq!(welch(&z1, &z2, 0.95).agree, Some(true));
        let z3 = Sample::of(&[39.0, 39.0]).unwrap();
        let w = welch(&z1, &z3, 0.95);
        assert_eq!((w.ci, w.agree), (Some([1.0, 1.0]), Some(false)));
        // one zero variance: dof = n_other − 1
        let w = welch(&z1, &Sample::of(&[1.0, 2.0, 3.0, 4.0]).unwrap(), 0.95);
        assert!((w.dof.unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(Sample::of(&[]), None);
        assert_eq!(Sample::of(&[1.0, f64::NAN]), None);
    }
}
