//! epsd, elastic–plastic spring–dashpot (SPEC §2; Ai et al. 2011 model C, LIGGGHTS `epsd`):
//! kr = 2.25 kn μr² R*²; a spring torque Mk kept per contact, advanced by −kr ωr dt and capped
//! at μr R* |Fn|; plus the viscous torque −Cr ωr with Cr = ηr·2√(Ir kr), switched off while the
//! spring is at its cap. The spring torque is not rotated with the contact frame (as LIGGGHTS).

use super::{Parity, RollState, RollingInput, RollingLaw};
use crate::material::ContactModel;
use crate::real::{Real, V3};

/// The epsd law; history: Mk (the spring torque on i, odd under i ↔ j).
pub struct Epsd;

impl RollingLaw for Epsd {
    const HISTORY: &'static [Parity] = &[Parity::Odd, Parity::Odd, Parity::Odd];
    const PARAMETERS: &'static [&'static str] = &["friction.mu_r", "contact.eta_r"];
    const NEEDS_INERTIA: bool = true;

    #[inline(always)]
    fn torque<T: Real>(inp: &RollingInput<T>, _: &ContactModel, h: &mut RollState<T>) -> V3<T> {
        let wr = inp.omega_rel.tangential(inp.n);
        let kr = T::splat(2.25) * inp.kn * inp.mu_r * inp.mu_r * inp.r_eff * inp.r_eff;
        let mk = V3::new(h[0], h[1], h[2]).sub(V3::lmul(kr * inp.dt, wr));
        let cap = inp.mu_r * inp.r_eff * inp.fn_mag;
        let m2 = mk.dot(mk);
        let capped = m2.gt(cap * cap);
        let mk = V3::select(capped, mk.scale(cap / m2.sqrt()), mk);
        *h = [mk.x, mk.y, mk.z];
        let cr = inp.eta_r * T::splat(2.0) * (inp.i_r * kr).sqrt();
        V3::select(capped, mk, mk.sub(V3::lmul(cr, wr)))
    }
}
