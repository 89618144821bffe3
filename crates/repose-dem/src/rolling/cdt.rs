//! cdt, constant directional torque (SPEC §2, LIGGGHTS 3.8 `rolling_friction cdt`):
//! M = −μr · kn δn · R* · ωr / |ωᵢ − ωⱼ|.
//!
//! As LIGGGHTS, the direction is the whole ωᵢ − ωⱼ normalised, with its torsional part along n
//! removed afterwards (so the magnitude shrinks when the contact also twists). The option
//! [`CdtNormalise::RollingOnly`] divides by |ωr| instead, so |M| = μr kn δn R* whenever ωr ≠ 0
//! (SPEC's former form; no LIGGGHTS equivalent). For walls LIGGGHTS `cdt` uses kn·(R − r) as the
//! normal force; the same kn δn here. No history.

use serde::{Deserialize, Serialize};

use super::{Parity, RollState, RollingInput, RollingLaw};
use crate::material::ContactModel;
use crate::real::{Real, V3};

/// Below this |ω| (rad/s) the cdt torque is zero.
pub const CDT_OMEGA_MIN: f64 = 1e-12;

/// What the cdt torque direction is normalised by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CdtNormalise {
    /// LIGGGHTS 3.8 `rolling_friction cdt` and SPEC §2 (the default):
    /// M = −μr kn δn R* ωr/|ωᵢ − ωⱼ|, the direction of the whole relative spin with its twist
    /// about n removed, so a contact that also twists resists rolling less.
    #[default]
    #[serde(rename = "full")]
    Full,
    /// Divided by the rolling part only: M = −μr kn δn R* ωr/|ωr|, ωr = ωᵢ − ωⱼ without its twist
    /// about n, so |M| = μr kn δn R* whenever the contact rolls (SPEC's former default; no
    /// LIGGGHTS equivalent). Case files may also spell it "rolling".
    #[serde(rename = "rolling-only", alias = "rolling")]
    RollingOnly,
}

/// The cdt law.
pub struct Cdt;

impl RollingLaw for Cdt {
    const HISTORY: &'static [Parity] = &[];
    const PARAMETERS: &'static [&'static str] = &["friction.mu_r", "contact.cdt_normalise"];

    #[inline(always)]
    fn torque<T: Real>(inp: &RollingInput<T>, opt: &ContactModel, _: &mut RollState<T>) -> V3<T> {
        let orel = inp.omega_rel;
        let wr = orel.tangential(inp.n);
        let mag = match opt.cdt_normalise {
            CdtNormalise::RollingOnly => wr.dot(wr).sqrt(),
            CdtNormalise::Full => orel.dot(orel).sqrt(),
        };
        let k = -inp.mu_r * inp.kn * inp.delta * inp.r_eff / mag;
        let off = mag.lt(T::splat(CDT_OMEGA_MIN)) | wr.is_zero();
        V3::select(off, V3::zero(), wr.scale(k))
    }
}
