//! No rolling resistance.

use super::{RollState, RollingInput, RollingLaw};
use crate::material::ContactModel;
use crate::real::{Real, V3};

/// No rolling torque, no history.
pub struct NoRolling;

impl RollingLaw for NoRolling {
    const HISTORY: &'static [super::Parity] = &[];
    const PARAMETERS: &'static [&'static str] = &[];

    #[inline(always)]
    fn torque<T: Real>(_: &RollingInput<T>, _: &ContactModel, _: &mut RollState<T>) -> V3<T> {
        V3::zero()
    }
}
