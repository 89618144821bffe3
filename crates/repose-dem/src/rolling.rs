//! Rolling resistance (SPEC §2): the interface every rolling model implements, and the list of
//! models. Each model is one file in `rolling/` (as LIGGGHTS' `rolling_model_*.h`): its torque,
//! written once over [`Real`] (scalar `f64`, SIMD lanes, `f32`), the per-contact history it keeps
//! and how that history changes sign when the two grains of a pair swap roles, and the case
//! parameters it reads. Pairs and walls call the same model; for a wall ωⱼ = 0 and R* = Rᵢ.
//!
//! **Adding a model:** write `rolling/<name>.rs` with a type implementing [`RollingLaw`], and add
//! one line to the `rolling_models!` list below (its variant name, as written in case files in
//! lower case, and its type). The pair kernel, the wall contacts, the history storage and
//! carry-over, checkpoints and case files pick it up from there.
//!
//! Both shipped torque models use ωr = ωᵢ − ωⱼ with its torsional part along n removed, and
//! return the torque on i (j receives the opposite).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::material::ContactModel;
use crate::real::{Real, V3};

pub use cdt::{CdtNormalise, CDT_OMEGA_MIN};

/// How one history value of a contact changes when the pair's order flips (i ↔ j), as LAMMPS'
/// `transfer_history_factor`: a quantity "of i relative to j" that flips with n is odd.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parity {
    /// Unchanged.
    Even,
    /// Negated.
    Odd,
}

impl Parity {
    /// `v` seen from the other grain of the pair.
    #[inline]
    pub fn flip(self, v: f64) -> f64 {
        match self {
            Parity::Even => v,
            Parity::Odd => -v,
        }
    }
}

/// Most history values a rolling model may keep per contact.
pub const ROLL_MAX: usize = 3;

/// A rolling model's history of one contact (the first `HISTORY.len()` values are used).
pub type RollState<T> = [T; ROLL_MAX];

/// What a rolling model sees of one contact, in the contact's number type.
#[derive(Clone, Copy, Debug)]
pub struct RollingInput<T: Real> {
    /// Unit normal from j (or the wall) to i.
    pub n: V3<T>,
    /// ωᵢ − ωⱼ (ωᵢ for a wall).
    pub omega_rel: V3<T>,
    /// Normal stiffness kn = 4/3 E* √(R* δn).
    pub kn: T,
    /// Overlap δn.
    pub delta: T,
    /// |Fn|.
    pub fn_mag: T,
    /// R*.
    pub r_eff: T,
    /// μr of the material pair.
    pub mu_r: T,
    /// ηr of the material pair.
    pub eta_r: T,
    /// Rolling inertia Ir ([`rolling_inertia`]); only filled for models with
    /// [`RollingLaw::NEEDS_INERTIA`], zero otherwise.
    pub i_r: T,
    /// Time step (0 for an evaluation that must not advance the history).
    pub dt: T,
}

/// A rolling-resistance model: a stateless torque law over any [`Real`], with its history kept
/// by the caller.
pub trait RollingLaw {
    /// The history values it keeps per contact and their parity under i ↔ j (empty: none).
    const HISTORY: &'static [Parity];
    /// The case keys it reads (for documentation and error messages).
    const PARAMETERS: &'static [&'static str];
    /// Whether [`RollingInput::i_r`] must be filled (costs gathers of the inertias).
    const NEEDS_INERTIA: bool = false;
    /// The torque on i; advances `hist` (the contact's history, as last returned, zero at first
    /// touch). Called only where μr ≠ 0 matters: the caller discards the result (and keeps the old
    /// history) for lanes with μr = 0.
    fn torque<T: Real>(inp: &RollingInput<T>, opt: &ContactModel, hist: &mut RollState<T>)
        -> V3<T>;
}

/// Something to do with the rolling law of a [`RollingModel`], generic over the law (so that the
/// choice is made once per batch, not per contact).
pub trait WithRolling {
    /// What it returns.
    type Output;
    /// Run with law `R`.
    fn run<R: RollingLaw>(self) -> Self::Output;
}

macro_rules! rolling_models {
    ($( $(#[$doc:meta])* $variant:ident => $module:ident :: $law:ident, )*) => {
        $(mod $module;)*
        $(pub use $module::$law;)*

        /// Rolling-resistance model (SPEC §2); in case files `"none"`, `"cdt"`, `"epsd"`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
        #[serde(rename_all = "lowercase")]
        pub enum RollingModel {
            $( $(#[$doc])* $variant, )*
        }

        impl RollingModel {
            /// Every model.
            pub const ALL: &'static [RollingModel] = &[$(RollingModel::$variant),*];

            /// Its history values per contact and their parity under i ↔ j.
            pub fn history(self) -> &'static [Parity] {
                match self {
                    $(RollingModel::$variant => <$module::$law as RollingLaw>::HISTORY,)*
                }
            }

            /// The case keys it reads.
            pub fn parameters(self) -> &'static [&'static str] {
                match self {
                    $(RollingModel::$variant => <$module::$law as RollingLaw>::PARAMETERS,)*
                }
            }

            /// `w.run::<Law>()` with this model's law.
            #[inline(always)]
            pub fn with<W: WithRolling>(self, w: W) -> W::Output {
                match self {
                    $(RollingModel::$variant => w.run::<$module::$law>(),)*
                }
            }
        }
    };
}

rolling_models! {
    /// No rolling resistance.
    None => none::NoRolling,
    /// Constant directional torque (LIGGGHTS `cdt`, the source article's model; chatters in
    /// static heaps).
    Cdt => cdt::Cdt,
    /// Elastic–plastic spring–dashpot (Ai et al. 2011 model C, LIGGGHTS `epsd`; holds static
    /// heaps still).
    Epsd => epsd::Epsd,
}

/// The rolling torque of model `R` with μr = 0 meaning none, per lane: where μr = 0 the torque is
/// zero and the history unchanged.
#[inline(always)]
pub fn rolling_torque<T: Real, R: RollingLaw>(
    inp: &RollingInput<T>,
    opt: &ContactModel,
    hist: &mut RollState<T>,
) -> V3<T> {
    let mut h = *hist;
    let m = R::torque(inp, opt, &mut h);
    let off = inp.mu_r.eq(T::splat(0.0));
    for (k, v) in h.iter().enumerate().take(R::HISTORY.len()) {
        hist[k] = T::select(off, hist[k], *v);
    }
    V3::select(off, V3::zero(), m)
}

/// Rolling inertia of the epsd dashpot: 1/Ir = 1/(Iᵢ + mᵢRᵢ²) + 1/(Iⱼ + mⱼRⱼ²); `None` for a wall.
#[inline(always)]
pub fn rolling_inertia_of<T: Real>(ii: T, mi: T, ri: T, j: Option<(T, T, T)>) -> T {
    let a = ii + mi * ri * ri;
    match j {
        None => a,
        Some((ij, mj, rj)) => {
            let b = ij + mj * rj * rj;
            a * b / (a + b)
        }
    }
}

// ---- scalar f64 entry points (reference API, used by tests and prototypes) ----

/// Part of `w` perpendicular to `n`.
#[inline]
pub fn tangential_part(w: DVec3, n: DVec3) -> DVec3 {
    w - w.dot(n) * n
}

/// cdt: M = −μr · kn δn · R* · ωr/|ωᵢ − ωⱼ| (torque on i), SPEC §2 and LIGGGHTS 3.8; with
/// [`CdtNormalise::RollingOnly`] the divisor is |ωr|.
pub fn cdt_torque(
    n: DVec3,
    omega_rel: DVec3,
    kn: f64,
    delta: f64,
    r_eff: f64,
    mu_r: f64,
    norm: CdtNormalise,
) -> DVec3 {
    let inp = RollingInput {
        n: V3::from_dvec3(n),
        omega_rel: V3::from_dvec3(omega_rel),
        kn,
        delta,
        fn_mag: 0.0,
        r_eff,
        mu_r,
        eta_r: 0.0,
        i_r: 0.0,
        dt: 0.0,
    };
    let opt = ContactModel {
        rolling: RollingModel::Cdt,
        cdt_normalise: norm,
        ..ContactModel::default()
    };
    Cdt::torque(&inp, &opt, &mut [0.0; ROLL_MAX]).to_dvec3()
}

/// Rolling inertia of the epsd dashpot (scalar), see [`rolling_inertia_of`].
#[inline]
pub fn rolling_inertia(ii: f64, mi: f64, ri: f64, j: Option<(f64, f64, f64)>) -> f64 {
    rolling_inertia_of(ii, mi, ri, j)
}

/// Parameters of one scalar epsd evaluation ([`epsd_torque`]).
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
pub fn epsd_torque(inp: &EpsdInput, dt: f64, mk: &mut DVec3) -> DVec3 {
    let r = RollingInput {
        n: V3::from_dvec3(inp.n),
        omega_rel: V3::from_dvec3(inp.omega_rel),
        kn: inp.kn,
        delta: 0.0,
        fn_mag: inp.fn_mag,
        r_eff: inp.r_eff,
        mu_r: inp.mu_r,
        eta_r: inp.eta_r,
        i_r: inp.i_r,
        dt,
    };
    let mut h = [mk.x, mk.y, mk.z];
    let m = Epsd::torque(&r, &ContactModel::default(), &mut h);
    *mk = DVec3::new(h[0], h[1], h[2]);
    m.to_dvec3()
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
        let twist = DVec3::new(0.0, 0.0, 7.0);
        let full = CdtNormalise::Full;
        assert_eq!(
            cdt_torque(n, twist, 1e3, 1e-5, 1e-3, 0.5, full),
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

    #[test]
    fn mu_r_zero_gives_no_torque_and_keeps_the_history() {
        let mut inp = RollingInput {
            n: V3::from_dvec3(DVec3::Z),
            omega_rel: V3::from_dvec3(DVec3::new(2.0, 1.0, 0.0)),
            kn: 1e3,
            delta: 1e-5,
            fn_mag: 0.01,
            r_eff: 1e-3,
            mu_r: 0.0,
            eta_r: 0.3,
            i_r: 1e-9,
            dt: 1e-5,
        };
        let opt = ContactModel::default();
        let mut h = [1e-7, -2e-7, 0.0];
        let m = rolling_torque::<f64, Epsd>(&inp, &opt, &mut h);
        assert_eq!((m.to_dvec3(), h), (DVec3::ZERO, [1e-7, -2e-7, 0.0]));
        inp.mu_r = 0.3;
        let m = rolling_torque::<f64, Epsd>(&inp, &opt, &mut h);
        assert!(m.to_dvec3() != DVec3::ZERO && h != [1e-7, -2e-7, 0.0]);
    }

    #[test]
    fn every_model_declares_odd_histories_only_as_vectors_it_keeps() {
        assert!(RollingModel::None.history().is_empty());
        assert!(RollingModel::Cdt.history().is_empty());
        assert_eq!(RollingModel::Epsd.history(), &[Parity::Odd; 3]);
        for m in RollingModel::ALL {
            assert!(m.history().len() <= ROLL_MAX, "{m:?}");
        }
    }
}
