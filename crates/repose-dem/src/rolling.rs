//! Rolling resistance torques (SPEC §2): constant directional torque (`cdt`) and elastic–plastic
//! spring–dashpot (`epsd`).
//!
//! Both use ωr = ωᵢ − ωⱼ with its torsional part along n removed, and return the torque on i
//! (j receives the opposite). For a wall ωⱼ = 0, R* = Rᵢ.
//!
//! cdt, as LIGGGHTS 3.8 and SPEC §2: normalise the full ωᵢ − ωⱼ and remove the torsional part of the
//! torque afterwards (so the magnitude shrinks when there is spin about n). The option
//! [`CdtNormalise::RollingOnly`] projects ωr first, so |M| = μr kn δn R* whenever ωr ≠ 0 (SPEC's
//! former form; no LIGGGHTS equivalent). For walls LIGGGHTS
//! `cdt` uses kn·(R − r) as the normal force; the same kn δn here. The epsd spring torque is not
//! rotated with the contact frame (as in LIGGGHTS).

use glam::DVec3;

use crate::material::CdtNormalise;

/// Below this |ωr| (rad/s) the cdt torque is zero.
pub const CDT_OMEGA_MIN: f64 = 1e-12;

/// Part of `w` perpendicular to `n`.
#[inline]
pub fn tangential_part(w: DVec3, n: DVec3) -> DVec3 {
    w - w.dot(n) * n
}

/// cdt: M = −μr · kn δn · R* · ωr/|ωr| (torque on i), SPEC §2; with [`CdtNormalise::Full`]
/// the divisor is |ωᵢ − ωⱼ| (twist included), as LIGGGHTS 3.8.
#[inline(always)]
pub fn cdt_torque(
    n: DVec3,
    omega_rel: DVec3,
    kn: f64,
    delta: f64,
    r_eff: f64,
    mu_r: f64,
    norm: CdtNormalise,
) -> DVec3 {
    let wr = tangential_part(omega_rel, n);
    let mag = match norm {
        CdtNormalise::RollingOnly => wr.length(),
        CdtNormalise::Full => omega_rel.length(),
    };
    if mag < CDT_OMEGA_MIN || wr == DVec3::ZERO {
        return DVec3::ZERO;
    }
    wr * (-mu_r * kn * delta * r_eff / mag)
}

/// Rolling inertia of the epsd dashpot: 1/Ir = 1/(Iᵢ + mᵢRᵢ²) + 1/(Iⱼ + mⱼRⱼ²); pass `None` for a wall.
#[inline]
pub fn rolling_inertia(ii: f64, mi: f64, ri: f64, j: Option<(f64, f64, f64)>) -> f64 {
    let a = ii + mi * ri * ri;
    match j {
        None => a,
        Some((ij, mj, rj)) => {
            let b = ij + mj * rj * rj;
            a * b / (a + b)
        }
    }
}

/// Parameters of one epsd evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpsdInput {
    /// Unit normal from j to i.
    pub n: DVec3,
    /// ωᵢ − ωⱼ (torsion is removed inside).
    pub omega_rel: DVec3,
    /// Normal stiffness kn of the contact.
    pub kn: f64,
    /// |Fn| of the contact.
    pub fn_mag: f64,
    /// R*.
    pub r_eff: f64,
    /// μr.
    pub mu_r: f64,
    /// ηr.
    pub eta_r: f64,
    /// Ir (see [`rolling_inertia`]).
    pub i_r: f64,
}

/// epsd: kr = 2.25 kn μr² R*²; Mk ← Mk − kr ωr dt, capped at μr R* |Fn|; plus −Cr ωr with
/// Cr = ηr·2√(Ir kr) unless the spring is at its cap. Returns the torque on i; updates `mk`.
#[inline(always)]
pub fn epsd_torque(inp: &EpsdInput, dt: f64, mk: &mut DVec3) -> DVec3 {
    let wr = tangential_part(inp.omega_rel, inp.n);
    let kr = 2.25 * inp.kn * inp.mu_r * inp.mu_r * inp.r_eff * inp.r_eff;
    let mut m = *mk - kr * dt * wr;
    let cap = inp.mu_r * inp.r_eff * inp.fn_mag;
    let m2 = m.length_squared();
    if m2 > cap * cap {
        m *= cap / m2.sqrt();
        *mk = m;
        m
    } else {
        *mk = m;
        let cr = inp.eta_r * 2.0 * (inp.i_r * kr).sqrt();
        m - cr * wr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdt_opposes_rolling_and_ignores_torsion() {
        let n = DVec3::Z;
        let r = CdtNormalise::RollingOnly;
        let m = cdt_torque(n, DVec3::new(0.0, 3.0, 50.0), 1e3, 1e-5, 1e-3, 0.5, r);
        assert!((m - DVec3::new(0.0, -0.5 * 1e3 * 1e-5 * 1e-3, 0.0)).length() < 1e-18);
        assert_eq!(
            cdt_torque(n, DVec3::new(0.0, 0.0, 7.0), 1e3, 1e-5, 1e-3, 0.5, r),
            DVec3::ZERO
        );
    }

    #[test]
    fn cdt_full_normalisation_shrinks_with_twist_as_liggghts() {
        // ωr = (0, 3, 0), twist 4 about n: |ω_rel| = 5, so |M| = 3/5 of the rolling-normalised one
        let n = DVec3::Z;
        let w = DVec3::new(0.0, 3.0, 4.0);
        let full = cdt_torque(n, w, 1e3, 1e-5, 1e-3, 0.5, CdtNormalise::Full);
        let spec = cdt_torque(n, w, 1e3, 1e-5, 1e-3, 0.5, CdtNormalise::RollingOnly);
        assert!((full - 0.6 * spec).length() < 1e-20, "{full} vs {spec}");
        assert_eq!(full.z, 0.0, "no twisting torque");
        // without twist both agree exactly
        let w = DVec3::new(1.0, -2.0, 0.0);
        assert_eq!(
            cdt_torque(n, w, 1e3, 1e-5, 1e-3, 0.5, CdtNormalise::Full),
            cdt_torque(n, w, 1e3, 1e-5, 1e-3, 0.5, CdtNormalise::RollingOnly)
        );
        assert_eq!(
            cdt_torque(
                n,
                DVec3::new(0.0, 0.0, 7.0),
                1e3,
                1e-5,
                1e-3,
                0.5,
                CdtNormalise::Full
            ),
            DVec3::ZERO
        );
    }

    #[test]
    fn epsd_spring_caps_and_drops_damping() {
        let inp = EpsdInput {
            n: DVec3::Z,
            omega_rel: DVec3::new(1.0, 0.0, 0.0),
            kn: 1e3,
            fn_mag: 0.01,
            r_eff: 1e-3,
            mu_r: 0.3,
            eta_r: 0.3,
            i_r: 1e-9,
        };
        let mut mk = DVec3::ZERO;
        let kr = 2.25 * 1e3 * 0.09 * 1e-6;
        let m = epsd_torque(&inp, 1e-6, &mut mk);
        assert!(
            (mk.x + kr * 1e-6).abs() < 1e-20,
            "spring advanced by −kr ωr dt"
        );
        let cr = 0.3 * 2.0 * (1e-9 * kr).sqrt();
        assert!(
            (m.x - (mk.x - cr)).abs() < 1e-18,
            "damping while below the cap"
        );
        let m = epsd_torque(&inp, 10.0, &mut mk);
        let cap = 0.3 * 1e-3 * 0.01;
        assert!(
            (m.x + cap).abs() < 1e-18 && (mk.x + cap).abs() < 1e-18,
            "capped, no damping"
        );
    }
}
