//! The contact law of SPEC §2, written once over [`Real`] (scalar `f64` for walls and the
//! reference, SIMD lanes in the pair kernel, `f32` for the mixed-precision option): Hertz normal
//! force with viscous damping, Mindlin tangential spring with Coulomb sliding, the rolling model
//! of [`crate::rolling`], and the torques. Pairs and walls share it; a wall is a particle with
//! R → ∞ and m → ∞, so only the geometry ([`pair_contact`] or the wall shape) differs.
//!
//! Branches are masks: every lane computes every branch and [`Real::select`] keeps one, so the
//! `f64` scalar instance and the `F64s` lanes give the same bits (the bit-identity test in
//! [`crate::kernel`] checks the kernel around this law against the scalar instance).
//!
//! Differences from LIGGGHTS noted here: LIGGGHTS `tangential history` first adds vt·dt and then
//! projects ξt onto the tangent plane (dropping the normal part, so the length shrinks); SPEC (and
//! this code) rotates ξt into the tangent plane keeping its length, then adds vt·dt.

use crate::material::{ContactModel, PairCoeff};
use crate::real::{Real, V3};
use crate::rolling::{rolling_torque, RollState, RollingInput, RollingLaw};

/// Per-material-pair constants of the law in the contact's number type.
#[derive(Clone, Copy, Debug)]
pub struct Coeffs<T> {
    /// E*.
    pub e_star: T,
    /// G*.
    pub g_star: T,
    /// −2√(5/6)·β ≥ 0.
    pub damping: T,
    /// μs.
    pub mu_s: T,
    /// μr.
    pub mu_r: T,
    /// ηr.
    pub eta_r: T,
    /// γt/γn = √(4G*/E*) ([`tangential_damping_ratio`]).
    pub gt_ratio: T,
}

impl<T: Real> Coeffs<T> {
    /// The same coefficients in every lane.
    #[inline(always)]
    pub fn splat(c: &PairCoeff, gt_ratio: f64) -> Self {
        Coeffs {
            e_star: T::splat(c.e_star),
            g_star: T::splat(c.g_star),
            damping: T::splat(c.damping),
            mu_s: T::splat(c.mu_s),
            mu_r: T::splat(c.mu_r),
            eta_r: T::splat(c.eta_r),
            gt_ratio: T::splat(gt_ratio),
        }
    }
}

/// γt/γn = √(St/Sn) = √(4G*/E*): a constant of the material pair, so the law derives γt from γn
/// without a square root per contact.
#[inline]
pub fn tangential_damping_ratio(e_star: f64, g_star: f64) -> f64 {
    (4.0 * g_star / e_star).sqrt()
}

/// Geometry and kinematics of one contact as seen from i (normal from j, or the wall, to i).
#[derive(Clone, Copy, Debug)]
pub struct Contact<T: Real> {
    /// Unit normal at the current positions; the forces act along and across it.
    pub n: V3<T>,
    /// Normal of the tangential kinematics: `n`, or the half-step normal with synchronized Verlet.
    pub n_kin: V3<T>,
    /// Overlap δn.
    pub delta: T,
    /// Relative velocity of i's contact point with respect to j's, built with `n_kin`.
    pub v_rel: V3<T>,
    /// ωᵢ − ωⱼ (ωᵢ for a wall).
    pub omega_rel: V3<T>,
    /// R*.
    pub r_eff: T,
    /// m*.
    pub m_eff: T,
    /// Rolling inertia (only for rolling models that need it, else zero).
    pub i_r: T,
}

/// What the law returns for one contact (on i; j gets the opposite force).
#[derive(Clone, Copy, Debug)]
pub struct Forces<T: Real> {
    /// Normal force.
    pub f_n: V3<T>,
    /// Tangential force.
    pub f_t: V3<T>,
    /// Rolling torque.
    pub m_roll: V3<T>,
    /// kn = 4/3 E* √(R* δn).
    pub kn: T,
    /// |Fn|.
    pub fn_mag: T,
    /// The contact slid (reached the Coulomb limit) this step.
    pub sliding: T::Mask,
}

/// `xi` turned into the plane normal to the unit vector `n`, its length kept (zero stays zero; a
/// vector along n becomes zero).
#[inline(always)]
pub fn rotate_into_plane<T: Real>(xi: V3<T>, n: V3<T>) -> V3<T> {
    let zero = T::splat(0.0);
    let len2 = xi.dot(xi);
    let t = xi.tangential(n);
    let t2 = t.dot(t);
    let rotated = t.scale((len2 / t2).sqrt());
    let r = V3::select(t2.eq(zero), V3::zero(), rotated);
    V3::select(len2.eq(zero), xi, r)
}

/// Unit normal at the half step (Vyas et al. 2025, LAMMPS `synchronized_verlet`): with `d` =
/// xᵢ − xⱼ at t+dt and `dv` = vᵢ − vⱼ at t+dt/2 it is (d − dv·dt/2)/|…|; `n` (the full-step unit
/// normal, or zero where `inv_dist` is not finite) where that vector vanishes.
#[inline(always)]
pub fn half_step_normal<T: Real>(d: V3<T>, dv: V3<T>, dt: T, n: V3<T>, inv_dist: T) -> V3<T> {
    let m = d.sub(V3::lmul(T::splat(0.5) * dt, dv));
    let l2 = m.dot(m);
    let unit = m.scale(T::splat(1.0) / l2.sqrt());
    let fallback = V3::select(inv_dist.lt(T::splat(f64::INFINITY)), n, V3::zero());
    V3::select(l2.gt(T::splat(0.0)), unit, fallback)
}

/// Geometry of pair (i, j) from d = xᵢ − xⱼ, the radii, dv = vᵢ − vⱼ and the spins; with
/// `sync` the tangential kinematics use the half-step normal. Returns the contact, the lever
/// arms (Rᵢ − δ/2, Rⱼ − δ/2: as LIGGGHTS' `cri`/`crj`, so that the friction torques conserve
/// angular momentum exactly) and the lanes that do not overlap (or whose centres coincide).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn pair_contact<T: Real>(
    d: V3<T>,
    (ri, rj): (T, T),
    dv: V3<T>,
    (wi, wj): (V3<T>, V3<T>),
    (mi, mj): (T, T),
    i_r: T,
    sync: bool,
    dt: T,
) -> (Contact<T>, (T, T), T::Mask) {
    let rs = ri + rj;
    let dist2 = d.dot(d);
    let apart = dist2.ge(rs * rs) | dist2.eq(T::splat(0.0));
    let dist = dist2.sqrt();
    let inv_dist = T::splat(1.0) / dist;
    let n = d.scale(inv_dist);
    let delta = rs - dist;
    let half_delta = T::splat(0.5) * delta;
    let (ci, cj) = (ri - half_delta, rj - half_delta);
    let n_kin = if sync {
        half_step_normal(d, dv, dt, n, inv_dist)
    } else {
        n
    };
    let v_rel = dv.sub(V3::lmul(ci, wi).add(V3::lmul(cj, wj)).cross(n_kin));
    let c = Contact {
        n,
        n_kin,
        delta,
        v_rel,
        omega_rel: wi.sub(wj),
        r_eff: ri * rj / rs,
        m_eff: mi * mj / (mi + mj),
        i_r,
    };
    (c, (ci, cj), apart)
}

/// Hertz–Mindlin with Coulomb friction and the rolling model `R` (SPEC §2) for one contact:
/// advances the tangential displacement `xi` (the history, as last returned, zero at first touch)
/// and the rolling history `roll` by `dt` (0: evaluate without advancing). With `sync` (the
/// synchronized Verlet of Vyas et al., Comput. Phys. Commun. 310, 109524, 2025) `c.v_rel` is split
/// along `c.n_kin`, ξt is rotated into the half-step plane, advanced there and rotated into the
/// full-step plane, where the forces act, and the dashpot uses vt rotated into that plane.
#[inline(always)]
pub fn contact_law<T: Real, R: RollingLaw>(
    c: &Contact<T>,
    k: &Coeffs<T>,
    opt: &ContactModel,
    sync: bool,
    dt: T,
    xi: &mut V3<T>,
    roll: &mut RollState<T>,
) -> Forces<T> {
    let n = c.n;
    let s = (c.r_eff * c.delta).sqrt();
    let sn = T::splat(2.0) * k.e_star * s;
    let kt = T::splat(8.0) * k.g_star * s;
    let kn = T::splat(4.0 / 3.0) * k.e_star * s;
    let gamma_n = k.damping * (sn * c.m_eff).sqrt();
    let gamma_t = gamma_n * k.gt_ratio;

    let vn = c.v_rel.dot(c.n_kin);
    let vt_kin = c.v_rel.sub(V3::lmul(vn, c.n_kin));
    let mut fn_scalar = kn * c.delta - gamma_n * vn;
    if opt.limit_force {
        let zero = T::splat(0.0);
        fn_scalar = T::select(fn_scalar.lt(zero), zero, fn_scalar);
    }
    let fn_mag = fn_scalar.abs();

    let (x, vt) = if sync {
        let x = rotate_into_plane(*xi, c.n_kin).add(vt_kin.scale(dt));
        (rotate_into_plane(x, n), rotate_into_plane(vt_kin, n))
    } else {
        (rotate_into_plane(*xi, n).add(vt_kin.scale(dt)), vt_kin)
    };
    let fs = V3::lmul(-kt, x);
    let limit = k.mu_s * fn_mag;
    let fs2 = fs.dot(fs);
    let sliding = fs2.gt(limit * limit);
    // |Fs| = kt|ξ| > limit: scale both by limit/|Fs| (ξ = −Fs/kt stays exact up to round-off)
    let scale = limit / fs2.sqrt();
    let f_t = V3::select(sliding, fs.scale(scale), fs.sub(V3::lmul(gamma_t, vt)));
    *xi = V3::select(sliding, x.scale(scale), x);

    let r = RollingInput {
        n,
        omega_rel: c.omega_rel,
        kn,
        delta: c.delta,
        fn_mag,
        r_eff: c.r_eff,
        mu_r: k.mu_r,
        eta_r: k.eta_r,
        i_r: c.i_r,
        dt,
    };
    let m_roll = rolling_torque::<T, R>(&r, opt, roll);
    Forces {
        f_n: V3::lmul(fn_scalar, n),
        f_t,
        m_roll,
        kn,
        fn_mag,
        sliding,
    }
}

/// Friction torque on a grain whose contact point is at lever arm `r` along −n: (−r n) × Ft.
#[inline(always)]
pub fn friction_torque<T: Real>(r: T, n: V3<T>, f_t: V3<T>) -> V3<T> {
    V3::lmul(-r, n).cross(f_t)
}

/// Force on i and torques on i and j of a pair from the law's result and the lever arms.
#[inline(always)]
pub fn pair_loads<T: Real>(f: &Forces<T>, n: V3<T>, (ci, cj): (T, T)) -> [V3<T>; 3] {
    [
        f.f_n.add(f.f_t),
        friction_torque(ci, n, f.f_t).add(f.m_roll),
        friction_torque(cj, n, f.f_t).sub(f.m_roll),
    ]
}
