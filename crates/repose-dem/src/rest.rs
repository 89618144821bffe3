//! The kinetic-energy rest criterion of the settle and run-to-rest phases, as one pure function.
//!
//! After every check interval the phase looks at its kinetic energy per grain (see
//! [`crate::scenario::Scenario::ke_per_particle`]): the phase is at rest once that stayed below the
//! threshold for `hold_s` (counted in whole checks, at least one) and at least `min_s` has passed;
//! it ends anyway at `max_s`. The exported LIGGGHTS deck runs the same loop
//! ([`crate::liggghts`]'s `rest_loop`), so both codes end their phases by one rule.
use crate::case::RestCriterion;

/// What a check decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Keep going.
    Continue,
    /// The criterion is met: the phase ends at rest.
    AtRest,
    /// `max_s` is reached without rest: the phase ends anyway.
    TimedOut,
}

/// Consecutive checks needed below the threshold: ⌈hold_s / check interval⌉, at least one.
pub fn checks_to_hold(crit: &RestCriterion, check_interval_s: f64) -> u64 {
    ((crit.hold_s / check_interval_s).ceil() as u64).max(1)
}

/// One check of the criterion.
///
/// `ke` is the current kinetic energy per grain, `calm_checks` the number of consecutive earlier
/// checks below the threshold, `elapsed` the simulated time since the phase began, `dt` the time
/// step (times within half a step of `min_s` / `max_s` count as reached, since the phase advances
/// in whole steps) and `ke_may_end` whether the criterion may end the phase at all (not when the
/// run to rest ends on settled angles only). Returns the new count of consecutive calm checks and
/// the verdict; rest wins over the time-out when both happen at the same check.
pub fn check(
    crit: &RestCriterion,
    ke: f64,
    calm_checks: u64,
    elapsed: f64,
    check_interval_s: f64,
    dt: f64,
    ke_may_end: bool,
) -> (u64, Verdict) {
    let calm_checks = if ke < crit.ke { calm_checks + 1 } else { 0 };
    let at_rest = ke_may_end
        && calm_checks >= checks_to_hold(crit, check_interval_s)
        && elapsed >= crit.min_s - 0.5 * dt;
    let verdict = if at_rest {
        Verdict::AtRest
    } else if elapsed >= crit.max_s - 0.5 * dt {
        Verdict::TimedOut
    } else {
        Verdict::Continue
    };
    (calm_checks, verdict)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-5;
    const CHECK: f64 = 0.01;

    fn crit(min_s: f64, max_s: f64, hold_s: f64) -> RestCriterion {
        RestCriterion {
            ke: 1.0,
            min_s,
            max_s,
            hold_s,
        }
    }

    /// Runs the criterion over a sequence of kinetic energies, one per check; returns the index of
    /// the check that ended the phase and how.
    fn run(c: &RestCriterion, kes: &[f64], ke_may_end: bool) -> Option<(usize, Verdict)> {
        let mut calm = 0;
        for (i, &ke) in kes.iter().enumerate() {
            let elapsed = (i + 1) as f64 * CHECK;
            let (n, v) = check(c, ke, calm, elapsed, CHECK, DT, ke_may_end);
            calm = n;
            if v != Verdict::Continue {
                return Some((i, v));
            }
        }
        None
    }

    #[test]
    fn rest_needs_hold_s_of_consecutive_calm_checks_and_a_loud_check_resets_the_streak() {
        // hold 0.03 s = 3 checks; the streak of two is broken by a loud check at index 2
        let c = crit(0.0, 1.0, 0.03);
        let kes = [0.5, 0.5, 2.0, 0.5, 0.5, 0.5, 0.5];
        assert_eq!(run(&c, &kes, true), Some((5, Verdict::AtRest)));
        // without the loud check it ends at the third calm check
        assert_eq!(run(&c, &[0.5; 7], true), Some((2, Verdict::AtRest)));
        // equal to the threshold is not below it
        assert_eq!(run(&c, &[1.0; 7], true), None);
    }

    #[test]
    fn a_hold_shorter_than_a_check_needs_one_calm_check() {
        let c = crit(0.0, 1.0, 0.0);
        assert_eq!(checks_to_hold(&c, CHECK), 1);
        assert_eq!(run(&c, &[2.0, 0.5], true), Some((1, Verdict::AtRest)));
        assert_eq!(checks_to_hold(&crit(0.0, 1.0, 0.025), CHECK), 3);
    }

    #[test]
    fn rest_is_not_declared_before_min_s() {
        // calm from the first check, min_s 0.05 s = 5 checks: ends at the fifth (index 4)
        let c = crit(0.05, 1.0, 0.0);
        assert_eq!(run(&c, &[0.5; 10], true), Some((4, Verdict::AtRest)));
    }

    #[test]
    fn the_phase_times_out_at_max_s_without_rest() {
        let c = crit(0.0, 0.1, 0.0);
        assert_eq!(run(&c, &[2.0; 20], true), Some((9, Verdict::TimedOut)));
        // rest wins when both happen at the same check
        assert_eq!(
            run(
                &c,
                &[2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.5],
                true
            ),
            Some((9, Verdict::AtRest))
        );
    }

    #[test]
    fn when_only_angles_may_end_the_run_the_energy_never_does() {
        let c = crit(0.0, 0.1, 0.0);
        assert_eq!(run(&c, &[0.5; 20], false), Some((9, Verdict::TimedOut)));
    }
}
