//! Particle size distributions of a case: constant, uniform, or a sieve table.
//!
//! A sieve table gives the fraction (by mass or by number) of grains between consecutive
//! sieve sizes. Within a class the cumulative curve of its own basis is taken as linear
//! between the sieve sizes (the usual interpolation of a sieve analysis):
//! - by number: the grain diameter is uniform within the class;
//! - by mass: the *mass* is uniform in diameter within the class, so the number density
//!   is ∝ d⁻³ (fine grains of a class are more numerous than coarse ones).
//!
//! All diameters are in metres.
use rand::Rng;
use serde::{Deserialize, Serialize};

/// What the fractions of a sieve table measure.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Basis {
    /// Mass (= volume, one density) fractions, as a sieve analysis gives them.
    Mass,
    /// Number fractions.
    Number,
}

/// A distribution of grain diameters (m).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum SizeDistribution {
    /// Every grain has diameter `d` (m).
    Constant {
        /// Diameter, m.
        d: f64,
    },
    /// Diameter uniform (by number) in `[d_min, d_max]` (m).
    Uniform {
        /// Smallest diameter, m.
        d_min: f64,
        /// Largest diameter, m.
        d_max: f64,
    },
    /// Sieve table: `fractions[i]` of the grains lie between `sizes[i]` and `sizes[i+1]` (m).
    Sieve {
        /// Whether `fractions` are mass or number fractions.
        basis: Basis,
        /// Sieve sizes (class edges), m, strictly increasing; one more than `fractions`.
        sizes: Vec<f64>,
        /// Fraction of each class, ≥ 0, summing to 1 (± 1 %, normalised).
        fractions: Vec<f64>,
    },
}

impl Default for SizeDistribution {
    fn default() -> Self {
        SizeDistribution::Constant { d: 0.004 }
    }
}

/// A problem with a distribution: the offending key (relative to the distribution) and why.
#[derive(Debug, Clone, PartialEq)]
pub struct PsdError {
    /// Key inside the distribution table, e.g. `d` or `sizes`.
    pub key: &'static str,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl SizeDistribution {
    /// Checks the parameters; the error names the key and the allowed range.
    pub fn validate(&self) -> Result<(), PsdError> {
        let err = |key, message: String| Err(PsdError { key, message });
        match self {
            SizeDistribution::Constant { d } => {
                if !(d.is_finite() && *d > 0.0) {
                    return err("d", format!("= {d} m; a diameter must be > 0"));
                }
            }
            SizeDistribution::Uniform { d_min, d_max } => {
                if !(d_min.is_finite() && *d_min > 0.0) {
                    return err("d_min", format!("= {d_min} m; a diameter must be > 0"));
                }
                if !(d_max.is_finite() && d_max >= d_min) {
                    return err("d_max", format!("= {d_max} m; must be ≥ d_min = {d_min} m"));
                }
            }
            SizeDistribution::Sieve {
                sizes, fractions, ..
            } => {
                if sizes.len() < 2 || sizes.len() != fractions.len() + 1 {
                    return err(
                        "sizes",
                        format!(
                            "has {} entries for {} fractions; need exactly one more size than fractions (≥ 2 sizes)",
                            sizes.len(),
                            fractions.len()
                        ),
                    );
                }
                if !(sizes[0].is_finite() && sizes[0] > 0.0) {
                    return err(
                        "sizes",
                        format!("[0] = {} m; a diameter must be > 0", sizes[0]),
                    );
                }
                if let Some(i) = sizes
                    .windows(2)
                    .position(|w| !(w[1].is_finite() && w[1] > w[0]))
                {
                    return err(
                        "sizes",
                        format!(
                            "[{}] = {} m; sieve sizes must increase strictly",
                            i + 1,
                            sizes[i + 1]
                        ),
                    );
                }
                if let Some(i) = fractions.iter().position(|f| !(f.is_finite() && *f >= 0.0)) {
                    return err(
                        "fractions",
                        format!("[{i}] = {}; a fraction must be ≥ 0", fractions[i]),
                    );
                }
                let sum: f64 = fractions.iter().sum();
                if !(0.99..=1.01).contains(&sum) {
                    return err(
                        "fractions",
                        format!("sum to {sum}; they must sum to 1 (± 0.01)"),
                    );
                }
            }
        }
        Ok(())
    }

    /// Smallest diameter that can be drawn (m).
    pub fn d_min(&self) -> f64 {
        match self {
            SizeDistribution::Constant { d } => *d,
            SizeDistribution::Uniform { d_min, .. } => *d_min,
            SizeDistribution::Sieve {
                sizes, fractions, ..
            } => {
                let first = fractions.iter().position(|f| *f > 0.0).unwrap_or(0);
                sizes[first]
            }
        }
    }

    /// Largest diameter that can be drawn (m).
    pub fn d_max(&self) -> f64 {
        match self {
            SizeDistribution::Constant { d } => *d,
            SizeDistribution::Uniform { d_max, .. } => *d_max,
            SizeDistribution::Sieve {
                sizes, fractions, ..
            } => {
                let last = fractions
                    .iter()
                    .rposition(|f| *f > 0.0)
                    .unwrap_or(fractions.len() - 1);
                sizes[last + 1]
            }
        }
    }

    /// Number fraction of each sieve class (sums to 1); one class `[d, d]` or `[d_min, d_max]`
    /// for the other kinds.
    pub fn number_fractions(&self) -> Vec<f64> {
        match self {
            SizeDistribution::Sieve {
                basis,
                sizes,
                fractions,
            } => {
                let raw: Vec<f64> = match basis {
                    Basis::Number => fractions.clone(),
                    Basis::Mass => fractions
                        .iter()
                        .zip(sizes.windows(2))
                        .map(|(f, w)| f / mean_cube_mass_class(w[0], w[1]))
                        .collect(),
                };
                let total: f64 = raw.iter().sum();
                raw.iter().map(|f| f / total).collect()
            }
            _ => vec![1.0],
        }
    }

    /// Number-weighted mean of d³ (m³); the mean grain volume is π/6 times this.
    pub fn mean_cube(&self) -> f64 {
        match self {
            SizeDistribution::Constant { d } => d * d * d,
            SizeDistribution::Uniform { d_min, d_max } => mean_cube_uniform(*d_min, *d_max),
            SizeDistribution::Sieve { basis, sizes, .. } => self
                .number_fractions()
                .iter()
                .zip(sizes.windows(2))
                .map(|(f, w)| f * class_mean_cube(*basis, w[0], w[1]))
                .sum(),
        }
    }

    /// Number-weighted mean grain volume (m³).
    pub fn mean_volume(&self) -> f64 {
        std::f64::consts::PI / 6.0 * self.mean_cube()
    }

    /// Draws one diameter (m). The distribution must be valid.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            SizeDistribution::Constant { d } => *d,
            SizeDistribution::Uniform { d_min, d_max } => {
                d_min + (d_max - d_min) * rng.gen::<f64>()
            }
            SizeDistribution::Sieve { basis, sizes, .. } => {
                let fr = self.number_fractions();
                let u: f64 = rng.gen();
                let mut acc = 0.0;
                let mut class = fr.len() - 1;
                for (i, f) in fr.iter().enumerate() {
                    acc += f;
                    if u < acc && *f > 0.0 {
                        class = i;
                        break;
                    }
                }
                while fr[class] == 0.0 && class > 0 {
                    class -= 1;
                }
                let (a, b) = (sizes[class], sizes[class + 1]);
                class_quantile(*basis, a, b, rng.gen())
            }
        }
    }
}

/// Number-weighted mean of d³ over one class [a, b] whose fraction is measured by `basis`
/// (m³): d uniform by number, or number density ∝ d⁻³ by mass.
pub fn class_mean_cube(basis: Basis, a: f64, b: f64) -> f64 {
    match basis {
        Basis::Number => mean_cube_uniform(a, b),
        Basis::Mass => mean_cube_mass_class(a, b),
    }
}

/// The diameter at number quantile `u` ∈ [0, 1] of one class [a, b] whose fraction is measured
/// by `basis` (m): the inverse of the class's cumulative number curve.
pub fn class_quantile(basis: Basis, a: f64, b: f64, u: f64) -> f64 {
    match basis {
        Basis::Number => a + (b - a) * u,
        Basis::Mass => sample_inverse_cube(a, b, u),
    }
}

/// Mean of d³ for d uniform on [a, b].
fn mean_cube_uniform(a: f64, b: f64) -> f64 {
    if b - a <= f64::EPSILON * b {
        return a * a * a;
    }
    (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
}

/// Mean of d³ for number density ∝ d⁻³ on [a, b] (mass uniform in d); d³ itself for a class
/// too narrow for the formula.
fn mean_cube_mass_class(a: f64, b: f64) -> f64 {
    if b - a <= f64::EPSILON * b {
        return a * a * a;
    }
    (b - a) / (0.5 * (a.powi(-2) - b.powi(-2)))
}

/// Inverse CDF of the number density ∝ d⁻³ on [a, b] at quantile `u` ∈ [0, 1).
fn sample_inverse_cube(a: f64, b: f64, u: f64) -> f64 {
    let (ia, ib) = (a.powi(-2), b.powi(-2));
    (ia - u * (ia - ib)).powf(-0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sieve(basis: Basis) -> SizeDistribution {
        SizeDistribution::Sieve {
            basis,
            sizes: vec![0.001, 0.002, 0.004, 0.008],
            fractions: vec![0.2, 0.3, 0.5],
        }
    }

    #[test]
    fn uniform_sample_statistics_match_analytic_moments() {
        let psd = SizeDistribution::Uniform {
            d_min: 0.002,
            d_max: 0.006,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| psd.sample(&mut rng)).collect();
        assert!(samples.iter().all(|d| (0.002..=0.006).contains(d)));
        let mean = samples.iter().sum::<f64>() / n as f64;
        assert!((mean - 0.004).abs() < 0.004 * 0.005, "mean {mean}");
        let cube = samples.iter().map(|d| d * d * d).sum::<f64>() / n as f64;
        assert!((cube / psd.mean_cube() - 1.0).abs() < 0.01);
    }

    #[test]
    fn number_sieve_reproduces_class_fractions() {
        let psd = sieve(Basis::Number);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let mut counts = [0usize; 3];
        for _ in 0..n {
            let d = psd.sample(&mut rng);
            let c = [0.002, 0.004, 0.008]
                .iter()
                .position(|e| d < *e)
                .unwrap_or(2);
            counts[c] += 1;
        }
        for (c, f) in counts.iter().zip([0.2, 0.3, 0.5]) {
            let got = *c as f64 / n as f64;
            assert!((got - f).abs() < 0.005, "{got} vs {f}");
        }
    }

    #[test]
    fn mass_sieve_reproduces_mass_fractions_and_mean_volume() {
        let psd = sieve(Basis::Mass);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 400_000;
        let mut mass = [0.0f64; 3];
        let mut cube_sum = 0.0;
        for _ in 0..n {
            let d = psd.sample(&mut rng);
            assert!((0.001..=0.008).contains(&d));
            let c = [0.002, 0.004, 0.008]
                .iter()
                .position(|e| d < *e)
                .unwrap_or(2);
            mass[c] += d * d * d;
            cube_sum += d * d * d;
        }
        let total: f64 = mass.iter().sum();
        for (m, f) in mass.iter().zip([0.2, 0.3, 0.5]) {
            let got = m / total;
            assert!((got - f).abs() < 0.02, "mass fraction {got} vs {f}");
        }
        let mean_cube = cube_sum / n as f64;
        assert!(
            (mean_cube / psd.mean_cube() - 1.0).abs() < 0.03,
            "{mean_cube} vs {}",
            psd.mean_cube()
        );
    }

    #[test]
    fn inverse_cube_sampling_hits_the_class_edges() {
        assert!((sample_inverse_cube(0.001, 0.002, 0.0) - 0.001).abs() < 1e-15);
        assert!((sample_inverse_cube(0.001, 0.002, 1.0) - 0.002).abs() < 1e-15);
        // Median of d^-3 on [1, 2]: half the number below d = sqrt(8/5).
        assert!((sample_inverse_cube(1.0, 2.0, 0.5) - (8.0f64 / 5.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_key() {
        assert_eq!(
            SizeDistribution::Constant { d: -0.001 }
                .validate()
                .unwrap_err()
                .key,
            "d"
        );
        let bad = SizeDistribution::Sieve {
            basis: Basis::Mass,
            sizes: vec![0.001, 0.002],
            fractions: vec![0.5],
        };
        assert_eq!(bad.validate().unwrap_err().key, "fractions");
        let bad = SizeDistribution::Sieve {
            basis: Basis::Mass,
            sizes: vec![0.002, 0.001],
            fractions: vec![1.0],
        };
        assert_eq!(bad.validate().unwrap_err().key, "sizes");
        assert!(sieve(Basis::Mass).validate().is_ok());
    }

    #[test]
    fn extreme_sizes_skip_empty_classes() {
        let psd = SizeDistribution::Sieve {
            basis: Basis::Number,
            sizes: vec![0.001, 0.002, 0.003, 0.004],
            fractions: vec![0.0, 1.0, 0.0],
        };
        assert_eq!((psd.d_min(), psd.d_max()), (0.002, 0.003));
    }
}
