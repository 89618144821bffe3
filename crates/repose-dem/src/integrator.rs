//! Velocity Verlet (SPEC §3), one particle at a time: the half kick and the drift. The step
//! (`crate::step`) applies them to each particle as soon as its force is complete; the same
//! arithmetic runs whatever the thread count.

use glam::DVec3;

/// Half kick: v + F·(h/m), ω + T·(h/I), with `hm` = h/m and `hi` = h/I (computed once per
/// particle and step, for both half kicks).
#[inline(always)]
pub fn half_kick(v: DVec3, omega: DVec3, f: DVec3, t: DVec3, hm: f64, hi: f64) -> (DVec3, DVec3) {
    (v + f * hm, omega + t * hi)
}

/// Drift: x + v·dt.
#[inline(always)]
pub fn drift(x: DVec3, v: DVec3, dt: f64) -> DVec3 {
    x + v * dt
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_flight_under_constant_force_is_exact_parabola() {
        // Velocity Verlet integrates constant acceleration exactly.
        let g = DVec3::new(0.0, 0.0, -9.81);
        let (m, dt) = (2.0, 1e-3);
        let (mut x, mut v, mut w) = (DVec3::ZERO, DVec3::new(1.0, 0.0, 2.0), DVec3::ZERO);
        let (hm, hi) = (0.5 * dt / m, 0.5 * dt);
        for _ in 0..1000 {
            (v, w) = half_kick(v, w, g * m, DVec3::ZERO, hm, hi);
            x = drift(x, v, dt);
            (v, w) = half_kick(v, w, g * m, DVec3::ZERO, hm, hi);
        }
        let expect = DVec3::new(1.0, 0.0, 2.0) + 0.5 * g;
        assert!((x - expect).length() < 1e-10, "{x:?}");
        assert_eq!(w, DVec3::ZERO);
    }

    #[test]
    fn spin_follows_torque_over_inertia() {
        let (_, w) = half_kick(
            DVec3::ZERO,
            DVec3::X,
            DVec3::ZERO,
            DVec3::Y * 2.0,
            1.0,
            0.25,
        );
        assert_eq!(w, DVec3::new(1.0, 0.5, 0.0));
    }
}
