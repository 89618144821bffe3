//! Grain sizes as LIGGGHTS particle templates: a constant size maps exactly; a continuous class
//! (uniform, sieve) becomes K sizes of equal number fraction, each the volume-mean size of its
//! number quantile, so that number and mass are kept.
use super::ExportError;
use crate::psd::{class_mean_cube, class_quantile, Basis, SizeDistribution};

/// One particle template of the deck: a diameter and its number fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeTemplate {
    /// Diameter, m.
    pub diameter: f64,
    /// Number fraction (all templates sum to 1).
    pub number_fraction: f64,
}

/// The particle templates for a size distribution; uniform and sieve distributions need
/// `discretise = Some(K)` (K ≥ 1 sizes per class), else they are refused.
pub fn size_templates(
    psd: &SizeDistribution,
    discretise: Option<usize>,
) -> Result<Vec<SizeTemplate>, ExportError> {
    let refuse = |kind: &str| {
        ExportError::Unsupported {
        setting: "particles.size".into(),
        message: format!(
            "kind = \"{kind}\" draws diameters continuously, but LIGGGHTS 3.8's particletemplate/sphere only has \
             `radius constant`; pass --discretise K to represent each size class by K discrete sizes \
             (equal number fractions, volume-mean size of each quantile)"
        ),
    }
    };
    // (class edges, number fraction, what the class fraction measures)
    let classes: Vec<(f64, f64, f64, Basis)> = match psd {
        SizeDistribution::Constant { d } => {
            return Ok(vec![SizeTemplate {
                diameter: *d,
                number_fraction: 1.0,
            }])
        }
        SizeDistribution::Uniform { d_min, d_max } => {
            if discretise.is_none() {
                return Err(refuse("uniform"));
            }
            vec![(*d_min, *d_max, 1.0, Basis::Number)]
        }
        SizeDistribution::Sieve { basis, sizes, .. } => {
            if discretise.is_none() {
                return Err(refuse("sieve"));
            }
            let fr = psd.number_fractions();
            sizes
                .windows(2)
                .zip(fr)
                .map(|(w, f)| (w[0], w[1], f, *basis))
                .collect()
        }
    };
    let k = discretise.unwrap_or(1);
    if k == 0 {
        return Err(ExportError::Unsupported {
            setting: "--discretise".into(),
            message: "must be ≥ 1 sizes per class".into(),
        });
    }
    let mut out = Vec::new();
    for (a, b, f, basis) in classes {
        if f <= 0.0 {
            continue;
        }
        for j in 0..k {
            let (u0, u1) = (j as f64 / k as f64, (j + 1) as f64 / k as f64);
            let lo = class_quantile(basis, a, b, u0);
            let hi = class_quantile(basis, a, b, u1);
            out.push(SizeTemplate {
                diameter: class_mean_cube(basis, lo, hi).cbrt(),
                number_fraction: f / k as f64,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::tests::case;
    use super::*;

    #[test]
    fn continuous_sizes_are_refused_unless_discretised() {
        let c = case("[particles.size]\nkind = \"uniform\"\nd_min = 0.003\nd_max = 0.005\n");
        let e = size_templates(&c.particles.size, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("particles.size") && e.contains("--discretise"),
            "{e}"
        );
        let t = size_templates(&c.particles.size, Some(4)).unwrap();
        assert_eq!(t.len(), 4);
        let mean_cube: f64 = t
            .iter()
            .map(|t| t.number_fraction * t.diameter.powi(3))
            .sum();
        assert!((mean_cube / c.particles.size.mean_cube() - 1.0).abs() < 1e-12);
        assert!(t.windows(2).all(|w| w[1].diameter > w[0].diameter));
        assert!(t.iter().all(|t| (0.003..=0.005).contains(&t.diameter)));
    }

    #[test]
    fn mass_sieve_discretisation_keeps_number_and_volume() {
        let psd = SizeDistribution::Sieve {
            basis: Basis::Mass,
            sizes: vec![0.001, 0.002, 0.004, 0.008],
            fractions: vec![0.2, 0.3, 0.5],
        };
        let t = size_templates(&psd, Some(3)).unwrap();
        assert_eq!(t.len(), 9);
        let total: f64 = t.iter().map(|t| t.number_fraction).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let mean_cube: f64 = t
            .iter()
            .map(|t| t.number_fraction * t.diameter.powi(3))
            .sum();
        assert!(
            (mean_cube / psd.mean_cube() - 1.0).abs() < 1e-9,
            "{mean_cube} vs {}",
            psd.mean_cube()
        );
        // mass fractions of the classes are kept
        let class_mass = |lo: f64, hi: f64| -> f64 {
            t.iter()
                .filter(|t| t.diameter > lo && t.diameter < hi)
                .map(|t| t.number_fraction * t.diameter.powi(3))
                .sum::<f64>()
                / mean_cube
        };
        assert!((class_mass(0.001, 0.002) - 0.2).abs() < 1e-9);
        assert!((class_mass(0.004, 0.008) - 0.5).abs() < 1e-9);
    }
}
