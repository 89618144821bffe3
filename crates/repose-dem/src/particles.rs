//! Particle data as structure of arrays.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// All particles, one `Vec` per quantity (structure of arrays). The order is changed by the
/// simulation at every neighbour rebuild (spatial sort); identify particles by `id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Unique id, stable across re-sorting.
    pub id: Vec<u64>,
    /// Material index.
    pub material: Vec<u16>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// Moment of inertia 2/5 m R², kg m².
    pub inertia: Vec<f64>,
    /// Centre position, m.
    pub x: Vec<DVec3>,
    /// Velocity, m/s.
    pub v: Vec<DVec3>,
    /// Angular velocity, rad/s.
    pub omega: Vec<DVec3>,
    /// Total force at the last evaluation (incl. gravity), N — part of the integrator state.
    pub force: Vec<DVec3>,
    /// Total torque at the last evaluation, N m — part of the integrator state.
    pub torque: Vec<DVec3>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// No particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Append a sphere; mass ρ·4/3·π·R³ and inertia 2/5·m·R² are derived from `density`.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        id: u64,
        material: u16,
        radius: f64,
        density: f64,
        x: DVec3,
        v: DVec3,
        omega: DVec3,
    ) {
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius;
        self.id.push(id);
        self.material.push(material);
        self.radius.push(radius);
        self.mass.push(mass);
        self.inertia.push(0.4 * mass * radius * radius);
        self.x.push(x);
        self.v.push(v);
        self.omega.push(omega);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
    }

    /// All vectors have the same length.
    pub fn is_consistent(&self) -> bool {
        let n = self.id.len();
        [
            self.material.len(),
            self.radius.len(),
            self.mass.len(),
            self.inertia.len(),
            self.x.len(),
            self.v.len(),
            self.omega.len(),
            self.force.len(),
            self.torque.len(),
        ]
        .iter()
        .all(|&l| l == n)
    }

    /// Reorder every array so that new index k holds old index `perm[k]`.
    pub fn permute(&mut self, perm: &[u32]) {
        // the arrays two by two on the pool's threads, each a plain serial gather (one parallel
        // gather per array paid a fork-join each)
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let out: Vec<T> = perm.iter().map(|&p| v[p as usize]).collect();
            *v = out;
        }
        let Particles {
            id,
            material,
            radius,
            mass,
            inertia,
            x,
            v,
            omega,
            force,
            torque,
        } = self;
        rayon::scope(|s| {
            s.spawn(|_| apply(x, perm));
            s.spawn(|_| apply(v, perm));
            s.spawn(|_| apply(omega, perm));
            s.spawn(|_| {
                apply(force, perm);
                apply(torque, perm);
            });
            s.spawn(|_| {
                apply(id, perm);
                apply(material, perm);
                apply(radius, perm);
                apply(mass, perm);
                apply(inertia, perm);
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_derives_mass_and_inertia() {
        let mut p = Particles::default();
        p.push(7, 0, 0.002, 2120.0, DVec3::ZERO, DVec3::X, DVec3::ZERO);
        let m = 2120.0 * 4.0 / 3.0 * std::f64::consts::PI * 8e-9;
        assert!((p.mass[0] - m).abs() < 1e-18);
        assert!((p.inertia[0] - 0.4 * m * 4e-6).abs() < 1e-22);
        assert!(p.is_consistent());
        assert_eq!(p.len(), 1);
    }

    #[test]
    fn permute_moves_every_field() {
        let mut p = Particles::default();
        for k in 0..3 {
            p.push(
                k,
                0,
                0.001 * (k + 1) as f64,
                1000.0,
                DVec3::splat(k as f64),
                DVec3::ZERO,
                DVec3::ZERO,
            );
        }
        p.permute(&[2, 0, 1]);
        assert_eq!(p.id, vec![2, 0, 1]);
        assert_eq!(p.x[0], DVec3::splat(2.0));
        assert_eq!(p.radius[1], 0.001);
    }
}
