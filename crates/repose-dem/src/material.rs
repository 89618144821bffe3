//! Materials, pair properties and the derived per-pair contact coefficients (SPEC §2).

use serde::{Deserialize, Serialize};

/// Bulk properties of one material (grains or walls).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// True density ρ, kg/m³.
    pub density: f64,
    /// Young's modulus E, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (0 ≤ ν < 0.5).
    pub poisson_ratio: f64,
}

/// Interaction properties of a pair of materials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairProps {
    /// Coefficient of restitution e, 0 < e ≤ 1.
    pub restitution: f64,
    /// Sliding friction μs.
    pub friction: f64,
    /// Rolling friction μr (dimensionless, scaled by R* as LIGGGHTS).
    pub rolling_friction: f64,
    /// Rolling viscous damping ratio ηr of the epsd model (default 0.3).
    pub rolling_damping: f64,
}

/// All materials and the symmetric n×n table of pair properties (row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialTable {
    /// Materials, indexed by the `u16` material index of particles and walls.
    pub materials: Vec<Material>,
    /// n·n pair properties, row-major, symmetric.
    pub pairs: Vec<PairProps>,
}

impl MaterialTable {
    /// A table with one material interacting with itself.
    pub fn single(m: Material, p: PairProps) -> Self {
        MaterialTable {
            materials: vec![m],
            pairs: vec![p],
        }
    }

    /// Pair properties of materials `a` and `b` (panics on an index out of range; `Sim::new` validates).
    pub fn pair(&self, a: u16, b: u16) -> &PairProps {
        &self.pairs[a as usize * self.materials.len() + b as usize]
    }

    /// Checks sizes, ranges and symmetry; the error names the offending entry.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.materials.len();
        if n == 0 {
            return Err("material table is empty".into());
        }
        if n > u16::MAX as usize {
            return Err(format!("too many materials ({n})"));
        }
        for (k, m) in self.materials.iter().enumerate() {
            if !(m.density.is_finite() && m.density > 0.0) {
                return Err(format!(
                    "material {k}: density must be > 0, got {}",
                    m.density
                ));
            }
            if !(m.youngs_modulus.is_finite() && m.youngs_modulus > 0.0) {
                return Err(format!(
                    "material {k}: youngs_modulus must be > 0, got {}",
                    m.youngs_modulus
                ));
            }
            if !(m.poisson_ratio.is_finite() && (0.0..0.5).contains(&m.poisson_ratio)) {
                return Err(format!(
                    "material {k}: poisson_ratio must be in [0, 0.5), got {}",
                    m.poisson_ratio
                ));
            }
        }
        if self.pairs.len() != n * n {
            return Err(format!(
                "pair table has {} entries, expected {} ({n}×{n})",
                self.pairs.len(),
                n * n
            ));
        }
        for a in 0..n {
            for b in 0..n {
                let p = &self.pairs[a * n + b];
                let at = format!("pair ({a},{b})");
                if !(p.restitution.is_finite() && p.restitution > 0.0 && p.restitution <= 1.0) {
                    return Err(format!(
                        "{at}: restitution must be in (0, 1], got {}",
                        p.restitution
                    ));
                }
                for (name, v) in [
                    ("friction", p.friction),
                    ("rolling_friction", p.rolling_friction),
                    ("rolling_damping", p.rolling_damping),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(format!("{at}: {name} must be ≥ 0, got {v}"));
                    }
                }
                if *p != self.pairs[b * n + a] {
                    return Err(format!("pair table is not symmetric at ({a},{b})"));
                }
            }
        }
        Ok(())
    }
}

pub use crate::rolling::{CdtNormalise, RollingModel};

/// Choice of contact-model options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactModel {
    /// Rolling-resistance model.
    pub rolling: RollingModel,
    /// Normalisation of the cdt torque direction.
    pub cdt_normalise: CdtNormalise,
    /// Clamp the normal force to be non-attractive (LIGGGHTS `limitForce on`); default false.
    pub limit_force: bool,
}

impl Default for ContactModel {
    fn default() -> Self {
        ContactModel {
            rolling: RollingModel::Cdt,
            cdt_normalise: CdtNormalise::Full,
            limit_force: false,
        }
    }
}

/// β = ln e / √(ln² e + π²) (SPEC §2); β ≤ 0, β = 0 for e = 1.
pub fn beta(restitution: f64) -> f64 {
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Effective Young's modulus: 1/E* = (1−νa²)/Ea + (1−νb²)/Eb.
pub fn effective_youngs(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus
        + (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus)
}

/// Effective shear modulus (Mindlin / LIGGGHTS form): 1/G* = 2(2−νa)(1+νa)/Ea + 2(2−νb)(1+νb)/Eb.
pub fn effective_shear(a: &Material, b: &Material) -> f64 {
    let f =
        |m: &Material| 2.0 * (2.0 - m.poisson_ratio) * (1.0 + m.poisson_ratio) / m.youngs_modulus;
    1.0 / (f(a) + f(b))
}

/// Per-material-pair constants of the contact law, precomputed once.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairCoeff {
    /// E*, Pa.
    pub e_star: f64,
    /// G*, Pa.
    pub g_star: f64,
    /// −2√(5/6)·β ≥ 0, so that γ = damping·√(S m*).
    pub damping: f64,
    /// μs.
    pub mu_s: f64,
    /// μr.
    pub mu_r: f64,
    /// ηr.
    pub eta_r: f64,
}

impl PairCoeff {
    /// Coefficients of materials `a`, `b` with pair properties `p`.
    pub fn new(a: &Material, b: &Material, p: &PairProps) -> Self {
        PairCoeff {
            e_star: effective_youngs(a, b),
            g_star: effective_shear(a, b),
            damping: -2.0 * (5.0f64 / 6.0).sqrt() * beta(p.restitution),
            mu_s: p.friction,
            mu_r: p.rolling_friction,
            eta_r: p.rolling_damping,
        }
    }
}

impl MaterialTable {
    /// The n×n table of [`PairCoeff`], row-major.
    pub fn coefficients(&self) -> Vec<PairCoeff> {
        let n = self.materials.len();
        let mut out = Vec::with_capacity(n * n);
        for a in 0..n {
            for b in 0..n {
                out.push(PairCoeff::new(
                    &self.materials[a],
                    &self.materials[b],
                    &self.pairs[a * n + b],
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coke() -> Material {
        Material {
            density: 2120.0,
            youngs_modulus: 5e6,
            poisson_ratio: 0.3,
        }
    }

    #[test]
    fn beta_limits() {
        assert_eq!(beta(1.0), 0.0);
        assert!(beta(0.1) < 0.0);
        // ln 0.5 = −0.693…; β = −0.693/√(0.480+9.870) = −0.2155
        assert!((beta(0.5) + 0.215_4).abs() < 1e-3, "{}", beta(0.5));
    }

    #[test]
    fn effective_moduli_of_identical_materials() {
        let m = coke();
        assert!((effective_youngs(&m, &m) - 5e6 / (2.0 * 0.91)).abs() < 1e-6);
        let g = 5e6 / (4.0 * 1.7 * 1.3);
        assert!((effective_shear(&m, &m) - g).abs() < 1e-6);
    }

    #[test]
    fn validate_rejects_asymmetric_and_bad_values() {
        let p = PairProps {
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.1,
            rolling_damping: 0.3,
        };
        let mut t = MaterialTable {
            materials: vec![coke(), coke()],
            pairs: vec![p; 4],
        };
        assert!(t.validate().is_ok());
        t.pairs[1].friction = 0.7;
        assert!(t.validate().unwrap_err().contains("symmetric"));
        let mut s = MaterialTable::single(coke(), p);
        s.pairs[0].restitution = 0.0;
        assert!(s.validate().unwrap_err().contains("restitution"));
        s.pairs[0].restitution = 0.5;
        s.materials[0].youngs_modulus = -1.0;
        assert!(s.validate().unwrap_err().contains("youngs_modulus"));
    }
}
