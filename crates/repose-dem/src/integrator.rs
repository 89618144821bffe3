//! Velocity-Verlet pieces (SPEC §3): the half kick and the drift, element-wise and parallel.
//! Each element is updated by the same arithmetic whatever the thread count.

use glam::DVec3;
use rayon::prelude::*;

/// Minimum elements per rayon task for the element-wise loops.
pub const MIN_LEN: usize = 1024;

/// Half kick: v += F/m·h, ω += T/I·h.
pub fn kick(
    v: &mut [DVec3],
    omega: &mut [DVec3],
    force: &[DVec3],
    torque: &[DVec3],
    mass: &[f64],
    inertia: &[f64],
    h: f64,
) {
    v.par_iter_mut()
        .zip(omega.par_iter_mut())
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(k, (v, w))| {
            *v += force[k] * (h / mass[k]);
            *w += torque[k] * (h / inertia[k]);
        });
}

/// Drift: x += v·dt. Returns the largest squared displacement from `x_ref`.
pub fn drift(x: &mut [DVec3], v: &[DVec3], x_ref: &[DVec3], dt: f64) -> f64 {
    x.par_iter_mut()
        .zip(v.par_iter())
        .zip(x_ref.par_iter())
        .with_min_len(MIN_LEN)
        .map(|((x, v), r)| {
            *x += *v * dt;
            (*x - *r).length_squared()
        })
        .reduce(|| 0.0, f64::max)
}

/// First half of a velocity-Verlet step in one pass: half kick (v += F/m·h, ω += T/I·h), then
/// drift (x += v·dt). Returns the largest squared displacement from `x_ref`.
#[allow(clippy::too_many_arguments)]
pub fn kick_drift(
    x: &mut [DVec3],
    v: &mut [DVec3],
    omega: &mut [DVec3],
    force: &[DVec3],
    torque: &[DVec3],
    mass: &[f64],
    inertia: &[f64],
    x_ref: &[DVec3],
    h: f64,
    dt: f64,
) -> f64 {
    x.par_iter_mut()
        .zip(v.par_iter_mut())
        .zip(omega.par_iter_mut())
        .enumerate()
        .with_min_len(MIN_LEN)
        .map(|(k, ((x, v), w))| {
            *v += force[k] * (h / mass[k]);
            *w += torque[k] * (h / inertia[k]);
            *x += *v * dt;
            (*x - x_ref[k]).length_squared()
        })
        .reduce(|| 0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fused_kick_drift_equals_kick_then_drift() {
        let f = vec![DVec3::new(0.1, -0.2, 0.3); 3];
        let t = vec![DVec3::new(1e-3, 0.0, -2e-3); 3];
        let (m, i) = (vec![1e-4; 3], vec![1e-9; 3]);
        let x0: Vec<DVec3> = (0..3).map(|k| DVec3::splat(k as f64 * 0.01)).collect();
        let (mut xa, mut va, mut wa) = (x0.clone(), vec![DVec3::X; 3], vec![DVec3::ZERO; 3]);
        let (mut xb, mut vb, mut wb) = (xa.clone(), va.clone(), wa.clone());
        kick(&mut va, &mut wa, &f, &t, &m, &i, 5e-6);
        let da = drift(&mut xa, &va, &x0, 1e-5);
        let db = kick_drift(&mut xb, &mut vb, &mut wb, &f, &t, &m, &i, &x0, 5e-6, 1e-5);
        assert_eq!((xa, va, wa, da), (xb, vb, wb, db));
    }

    #[test]
    fn free_flight_under_constant_force_is_exact_parabola() {
        // Velocity Verlet integrates constant acceleration exactly.
        let g = DVec3::new(0.0, 0.0, -9.81);
        let (m, dt) = (2.0, 1e-3);
        let mut x = vec![DVec3::ZERO];
        let mut v = vec![DVec3::new(1.0, 0.0, 2.0)];
        let mut w = vec![DVec3::ZERO];
        let f = vec![g * m];
        let t = vec![DVec3::ZERO];
        for _ in 0..1000 {
            kick(&mut v, &mut w, &f, &t, &[m], &[1.0], 0.5 * dt);
            drift(&mut x, &v, &[DVec3::ZERO], dt);
            kick(&mut v, &mut w, &f, &t, &[m], &[1.0], 0.5 * dt);
        }
        let expect = DVec3::new(1.0, 0.0, 2.0) + 0.5 * g;
        assert!((x[0] - expect).length() < 1e-10, "{:?}", x[0]);
    }
}
