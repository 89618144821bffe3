//! One Hertz–Mindlin contact at a time in `f64` with glam vectors: the scalar entry points to the
//! contact law of [`crate::law`] (which the simulation evaluates in lanes), for tests, prototypes
//! and analytic checks.
//!
//! The same function serves particle–particle and particle–wall contacts: for a wall pass
//! R* = Rᵢ, m* = mᵢ and the wall velocity inside the relative velocity.

use glam::DVec3;
use serde::{Deserialize, Serialize};

pub use crate::law::tangential_damping_ratio;
use crate::law::{self, Coeffs, Contact};
use crate::material::ContactModel;
use crate::real::V3;
use crate::rolling::{NoRolling, RollingModel};

/// Geometry, kinematics and coefficients of one contact, as seen from particle i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactInput {
    /// Unit normal pointing from j (or the wall) to i.
    pub n: DVec3,
    /// Overlap δn > 0, m.
    pub delta: f64,
    /// Relative velocity of i's contact point with respect to j's: vᵢ − vⱼ − (Rᵢωᵢ + Rⱼωⱼ) × n.
    pub v_rel: DVec3,
    /// R*, m.
    pub r_eff: f64,
    /// m*, kg.
    pub m_eff: f64,
    /// E*, Pa.
    pub e_star: f64,
    /// G*, Pa.
    pub g_star: f64,
    /// −2√(5/6)·β ≥ 0.
    pub damping: f64,
    /// Sliding friction μs.
    pub mu_s: f64,
    /// Clamp the normal force to be non-attractive.
    pub limit_force: bool,
}

/// State kept per contact from first touch to separation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Tangential displacement ξt, m.
    pub xi: DVec3,
    /// epsd spring torque Mk on i, N·m.
    pub mk: DVec3,
    /// Whether the pair touched at the last force evaluation.
    pub touching: bool,
}

impl ContactHistory {
    /// Forget everything (on separation).
    #[inline]
    pub fn reset(&mut self) {
        *self = ContactHistory::default();
    }
}

/// Forces of one contact on particle i (j gets the opposite).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOutput {
    /// Normal force on i, N.
    pub f_n: DVec3,
    /// Tangential force on i, N.
    pub f_t: DVec3,
    /// Normal stiffness kn = 4/3 E* √(R* δn), N/m.
    pub kn: f64,
    /// |Fn| (signed normal component's magnitude), N.
    pub fn_mag: f64,
    /// The contact slid (Coulomb limit reached) this step.
    pub sliding: bool,
}

/// Hertz elastic normal force magnitude 4/3 E* √R* δ^{3/2}.
#[inline]
pub fn hertz_force(e_star: f64, r_eff: f64, delta: f64) -> f64 {
    4.0 / 3.0 * e_star * (r_eff * delta).sqrt() * delta
}

/// Hertz elastic energy 8/15 E* √R* δ^{5/2} (the potential of [`hertz_force`]).
#[inline]
pub fn hertz_energy(e_star: f64, r_eff: f64, delta: f64) -> f64 {
    8.0 / 15.0 * e_star * (r_eff * delta).sqrt() * delta * delta
}

/// Rotate `xi` into the plane normal to `n`, keeping its length.
#[inline]
pub fn rotate_into_plane(xi: DVec3, n: DVec3) -> DVec3 {
    law::rotate_into_plane(V3::from_dvec3(xi), V3::from_dvec3(n)).to_dvec3()
}

/// One Hertz–Mindlin contact evaluation (SPEC §2); updates the history (`dt` = 0 evaluates without
/// advancing ξt, used for the initial force evaluation).
pub fn hertz_mindlin(inp: &ContactInput, hist: &mut ContactHistory, dt: f64) -> ContactOutput {
    hertz_mindlin_with(
        inp,
        hist,
        dt,
        tangential_damping_ratio(inp.e_star, inp.g_star),
    )
}

/// [`hertz_mindlin`] with γt/γn = `gt_ratio` given (see [`tangential_damping_ratio`]).
pub fn hertz_mindlin_with(
    inp: &ContactInput,
    hist: &mut ContactHistory,
    dt: f64,
    gt_ratio: f64,
) -> ContactOutput {
    evaluate(inp, inp.n, false, hist, dt, gt_ratio)
}

/// Unit normal at the half step (Vyas et al. 2025, LAMMPS `synchronized_verlet`): the positions
/// at t+dt/2 are x(t+dt) − v(t+dt/2)·dt/2 exactly under the drift, so with `d` = xᵢ − xⱼ at t+dt
/// and `dv` = vᵢ − vⱼ at t+dt/2 the normal there is (d − dv·dt/2)/|…|. Falls back to d/|d| when
/// that vector vanishes.
pub fn half_step_normal(d: DVec3, dv: DVec3, dt: f64) -> DVec3 {
    let inv = 1.0 / d.length();
    let n = V3::from_dvec3(d).scale(inv);
    law::half_step_normal(V3::from_dvec3(d), V3::from_dvec3(dv), dt, n, inv).to_dvec3()
}

/// [`hertz_mindlin_with`] with the synchronized velocity-Verlet kinematics of Vyas et al. (Comput.
/// Phys. Commun. 310, 109524, 2025; LAMMPS `pair granular ... synchronized_verlet`). The velocities
/// are at the half step, so `inp.v_rel` must be built with `n_half` ([`half_step_normal`]); see
/// [`law::contact_law`]. With `n_half` = `inp.n` this is [`hertz_mindlin_with`] up to the (then
/// no-op) second rotation.
pub fn hertz_mindlin_sync(
    inp: &ContactInput,
    n_half: DVec3,
    hist: &mut ContactHistory,
    dt: f64,
    gt_ratio: f64,
) -> ContactOutput {
    evaluate(inp, n_half, true, hist, dt, gt_ratio)
}

/// The scalar instance of [`law::contact_law`] without rolling resistance.
fn evaluate(
    inp: &ContactInput,
    n_kin: DVec3,
    sync: bool,
    hist: &mut ContactHistory,
    dt: f64,
    gt_ratio: f64,
) -> ContactOutput {
    let c = Contact {
        n: V3::from_dvec3(inp.n),
        n_kin: V3::from_dvec3(n_kin),
        delta: inp.delta,
        v_rel: V3::from_dvec3(inp.v_rel),
        omega_rel: V3::zero(),
        r_eff: inp.r_eff,
        m_eff: inp.m_eff,
        i_r: 0.0,
    };
    let k = Coeffs {
        e_star: inp.e_star,
        g_star: inp.g_star,
        damping: inp.damping,
        mu_s: inp.mu_s,
        mu_r: 0.0,
        eta_r: 0.0,
        gt_ratio,
    };
    let opt = ContactModel {
        rolling: RollingModel::None,
        limit_force: inp.limit_force,
        ..ContactModel::default()
    };
    let mut xi = V3::from_dvec3(hist.xi);
    let o = law::contact_law::<f64, NoRolling>(&c, &k, &opt, sync, dt, &mut xi, &mut [0.0; 3]);
    hist.xi = xi.to_dvec3();
    hist.touching = true;
    ContactOutput {
        f_n: o.f_n.to_dvec3(),
        f_t: o.f_t.to_dvec3(),
        kn: o.kn,
        fn_mag: o.fn_mag,
        sliding: o.sliding,
    }
}

/// Friction torque on a particle of radius `r` from tangential force `f_t`: (−r n) × Ft.
#[inline]
pub fn friction_torque(r: f64, n: DVec3, f_t: DVec3) -> DVec3 {
    law::friction_torque(r, V3::from_dvec3(n), V3::from_dvec3(f_t)).to_dvec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(delta: f64, v_rel: DVec3) -> ContactInput {
        ContactInput {
            n: DVec3::Z,
            delta,
            v_rel,
            r_eff: 0.001,
            m_eff: 1e-4,
            e_star: 2.7e6,
            g_star: 1.1e6,
            damping: 0.5,
            mu_s: 0.5,
            limit_force: false,
        }
    }

    #[test]
    fn rotation_keeps_length_and_lands_in_plane() {
        let n = DVec3::new(1.0, 2.0, 2.0).normalize();
        let xi = DVec3::new(0.3, -0.1, 0.7);
        let r = rotate_into_plane(xi, n);
        assert!(r.dot(n).abs() < 1e-15);
        assert!((r.length() - xi.length()).abs() < 1e-15);
    }

    #[test]
    fn static_contact_has_pure_hertz_force() {
        let mut h = ContactHistory::default();
        let o = hertz_mindlin(&input(1e-5, DVec3::ZERO), &mut h, 1e-5);
        let expect = hertz_force(2.7e6, 0.001, 1e-5);
        assert!((o.f_n.z - expect).abs() < 1e-12 * expect);
        assert_eq!(o.f_t, DVec3::ZERO);
    }

    #[test]
    fn limit_force_clamps_attraction() {
        let mut h = ContactHistory::default();
        let mut i = input(1e-7, DVec3::new(0.0, 0.0, 5.0)); // separating fast
        let o = hertz_mindlin(&i, &mut h, 0.0);
        assert!(o.f_n.z < 0.0, "default lets the force turn attractive");
        i.limit_force = true;
        let o = hertz_mindlin(&i, &mut h, 0.0);
        assert_eq!(o.f_n.z, 0.0);
    }
}
