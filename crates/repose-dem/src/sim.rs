//! The simulation: state, one velocity-Verlet step, neighbour rebuilds, forces, diagnostics.
//!
//! Forces are computed without races and bit-identically for any thread count: each pair of the
//! half list writes its own slot of a per-pair force buffer (and owns its history); then each
//! particle sums its pair slots in ascending pair order (CSR incidence) plus its wall contacts in
//! wall order. No floating-point atomics, no reduction whose order depends on scheduling.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::contact::{
    friction_torque, half_step_normal, hertz_energy, hertz_mindlin_sync, hertz_mindlin_with,
    tangential_damping_ratio, ContactHistory, ContactInput,
};
use crate::error::SimError;
use crate::integrator::kick_drift;
use crate::material::{ContactModel, MaterialTable, PairCoeff, RollingModel};
use crate::multigrid::MultiGrid;
use crate::neighbor::Incidence;
use crate::particles::Particles;
use crate::rolling::{cdt_torque, epsd_torque, rolling_inertia, EpsdInput};
use crate::wall::Wall;
use crate::wall_cand::WallCandidates;

/// Numerical parameters of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimParams {
    /// Time step, s.
    pub dt: f64,
    /// Gravity, m/s².
    pub gravity: DVec3,
    /// Verlet skin, m: lists are rebuilt when a particle moved more than skin/2.
    pub skin: f64,
    /// Contact-model options.
    pub contact: ContactModel,
    /// Blow-up bound on particle speed, m/s.
    pub max_speed: f64,
    /// Particles below this z are removed (SPEC: −0.05 m), at the first neighbour rebuild after
    /// they fell below it (a free-falling grain triggers one within a few steps).
    pub remove_below_z: Option<f64>,
    /// Synchronized velocity Verlet (issue 6; Vyas et al., Comput. Phys. Commun. 310, 109524,
    /// 2025; LAMMPS `synchronized_verlet`): the tangential kinematics use the half-step normal,
    /// matching the half-step velocities, and ξt is advanced in the half-step tangent plane before
    /// being rotated into the full-step one. Off (plain velocity Verlet, bit-identical to before)
    /// by default; needed past a size ratio of about 3.
    #[serde(default)]
    pub synchronized_verlet: bool,
}

impl SimParams {
    /// Defaults around a time step: gravity −9.81 z, cdt rolling, 50 m/s bound, removal below −0.05 m.
    pub fn new(dt: f64, skin: f64) -> Self {
        SimParams {
            dt,
            gravity: DVec3::new(0.0, 0.0, -9.81),
            skin,
            contact: ContactModel::default(),
            max_speed: 50.0,
            remove_below_z: Some(-0.05),
            synchronized_verlet: false,
        }
    }

    fn validate(&self) -> Result<(), String> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(format!("dt must be > 0, got {}", self.dt));
        }
        if !self.gravity.is_finite() {
            return Err("gravity must be finite".into());
        }
        if !(self.skin.is_finite() && self.skin > 0.0) {
            return Err(format!("skin must be > 0, got {}", self.skin));
        }
        if !(self.max_speed.is_finite() && self.max_speed > 0.0) {
            return Err(format!("max_speed must be > 0, got {}", self.max_speed));
        }
        if let Some(z) = self.remove_below_z {
            if !z.is_finite() {
                return Err("remove_below_z must be finite".into());
            }
        }
        Ok(())
    }
}

/// Forces of one pair: force on i (j gets −f), torques on i and on j.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PairForce {
    pub(crate) f: DVec3,
    pub(crate) ti: DVec3,
    pub(crate) tj: DVec3,
}

/// Buffers derived from the state; rebuilt after deserialisation.
#[derive(Clone, Debug, Default)]
struct Scratch {
    out: Vec<PairForce>,
    inc: Incidence,
    /// γt/γn per material pair (same indexing as `coeffs`).
    gt_ratio: Vec<f64>,
    /// Which particles may touch which wall before the next rebuild.
    walls: WallCandidates,
}

/// A running simulation. All state (including contact histories and the neighbour list) is
/// serialised, so a bincode checkpoint resumes bit-identically.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sim {
    /// Particles (re-sorted spatially at each neighbour rebuild: use `id`).
    pub particles: Particles,
    /// Walls, in the order given.
    pub walls: Vec<Wall>,
    /// Materials.
    pub materials: MaterialTable,
    /// Parameters.
    pub params: SimParams,
    /// Simulated time, s.
    pub time: f64,
    /// Steps done.
    pub step_count: u64,
    /// Particles removed so far (fell below `remove_below_z`).
    pub removed: u64,
    coeffs: Vec<PairCoeff>,
    pairs: Vec<[u32; 2]>,
    pair_hist: Vec<ContactHistory>,
    wall_hist: Vec<ContactHistory>,
    x_ref: Vec<DVec3>,
    rebuilds: u64,
    #[serde(skip)]
    scratch: Scratch,
}

/// Chunk of pairs per rayon task (a multiple of the batch kernel's lane count).
const PAIR_CHUNK: usize = 2048;
const _: () = assert!(PAIR_CHUNK / crate::kernel::LANES * crate::kernel::LANES == PAIR_CHUNK);

/// Read-only view of what the force kernels need.
pub(crate) struct Ctx<'a> {
    pub(crate) x: &'a [DVec3],
    pub(crate) radius: &'a [f64],
    pub(crate) mass: &'a [f64],
    pub(crate) inertia: &'a [f64],
    pub(crate) material: &'a [u16],
    pub(crate) coeffs: &'a [PairCoeff],
    pub(crate) gt_ratio: &'a [f64],
    pub(crate) n_mat: usize,
    pub(crate) model: ContactModel,
    pub(crate) dt: f64,
    /// `SimParams::synchronized_verlet` (the batch kernel then defers to `pair`).
    pub(crate) sync: bool,
}

impl Ctx<'_> {
    /// Forces of pair (i, j); resets the history when apart. The scalar reference of
    /// [`crate::kernel`]'s batch kernel, which must stay bit-identical to it.
    #[inline(always)]
    pub(crate) fn pair(
        &self,
        v: &[DVec3],
        omega: &[DVec3],
        i: usize,
        j: usize,
        h: &mut ContactHistory,
    ) -> PairForce {
        let d = self.x[i] - self.x[j];
        let (ri, rj) = (self.radius[i], self.radius[j]);
        let rs = ri + rj;
        let dist2 = d.length_squared();
        if dist2 >= rs * rs || dist2 == 0.0 {
            if h.touching {
                h.reset();
            }
            return PairForce::default();
        }
        let dist = dist2.sqrt();
        let n = d * (1.0 / dist);
        let delta = rs - dist;
        let (wi, wj) = (omega[i], omega[j]);
        // Lever arms to the contact point (Rᵢ − δ/2, as LIGGGHTS' `cri`/`crj`): with them the
        // friction torques conserve angular momentum exactly; SPEC's Rᵢ loses −δ n×Ft per pair.
        let (ci, cj) = (ri - 0.5 * delta, rj - 0.5 * delta);
        // synchronized Verlet (issue 6): tangential kinematics with the half-step normal
        let n_kin = if self.sync {
            half_step_normal(d, v[i] - v[j], self.dt)
        } else {
            n
        };
        let v_rel = v[i] - v[j] - (ci * wi + cj * wj).cross(n_kin);
        let ci_ = self.material[i] as usize * self.n_mat + self.material[j] as usize;
        let c = &self.coeffs[ci_];
        let (mi, mj) = (self.mass[i], self.mass[j]);
        let r_eff = ri * rj / rs;
        let inp = ContactInput {
            n,
            delta,
            v_rel,
            r_eff,
            m_eff: mi * mj / (mi + mj),
            e_star: c.e_star,
            g_star: c.g_star,
            damping: c.damping,
            mu_s: c.mu_s,
            limit_force: self.model.limit_force,
        };
        let o = if self.sync {
            hertz_mindlin_sync(&inp, n_kin, h, self.dt, self.gt_ratio[ci_])
        } else {
            hertz_mindlin_with(&inp, h, self.dt, self.gt_ratio[ci_])
        };
        let m = match self.model.rolling {
            _ if c.mu_r == 0.0 => DVec3::ZERO,
            RollingModel::None => DVec3::ZERO,
            RollingModel::Cdt => cdt_torque(
                n,
                wi - wj,
                o.kn,
                delta,
                r_eff,
                c.mu_r,
                self.model.cdt_normalise,
            ),
            RollingModel::Epsd => {
                let e = EpsdInput {
                    n,
                    omega_rel: wi - wj,
                    kn: o.kn,
                    fn_mag: o.fn_mag,
                    r_eff,
                    mu_r: c.mu_r,
                    eta_r: c.eta_r,
                    i_r: rolling_inertia(self.inertia[i], mi, ri, Some((self.inertia[j], mj, rj))),
                };
                epsd_torque(&e, self.dt, &mut h.mk)
            }
        };
        PairForce {
            f: o.f_n + o.f_t,
            ti: friction_torque(ci, n, o.f_t) + m,
            tj: friction_torque(cj, n, o.f_t) - m,
        }
    }

    /// Force and torque of wall `w` on particle `p` (velocity `vp`, spin `om`); resets the
    /// history when apart.
    #[inline]
    fn wall(
        &self,
        p: usize,
        vp: DVec3,
        om: DVec3,
        w: &Wall,
        h: &mut ContactHistory,
    ) -> (DVec3, DVec3) {
        let r = self.radius[p];
        let Some((n, delta)) = w.shape.contact(self.x[p], r) else {
            if h.touching {
                h.reset();
            }
            return (DVec3::ZERO, DVec3::ZERO);
        };
        // contact-point lever arm, as for pairs (LIGGGHTS: cr = radi − δ/2)
        let cr = r - 0.5 * delta;
        // synchronized Verlet (issue 6): the normal at the half-step position x − (vp − vw)·dt/2
        let n_kin = match self.sync {
            true => w
                .shape
                .contact(self.x[p] - (0.5 * self.dt) * (vp - w.velocity), r)
                .map_or(n, |(nh, _)| nh),
            false => n,
        };
        let v_rel = vp - w.velocity - (cr * om).cross(n_kin);
        let ci_ = w.material as usize * self.n_mat + self.material[p] as usize;
        let c = &self.coeffs[ci_];
        let m_p = self.mass[p];
        let inp = ContactInput {
            n,
            delta,
            v_rel,
            r_eff: r,
            m_eff: m_p,
            e_star: c.e_star,
            g_star: c.g_star,
            damping: c.damping,
            mu_s: c.mu_s,
            limit_force: self.model.limit_force,
        };
        let o = if self.sync {
            hertz_mindlin_sync(&inp, n_kin, h, self.dt, self.gt_ratio[ci_])
        } else {
            hertz_mindlin_with(&inp, h, self.dt, self.gt_ratio[ci_])
        };
        let m = match self.model.rolling {
            _ if c.mu_r == 0.0 => DVec3::ZERO,
            RollingModel::None => DVec3::ZERO,
            RollingModel::Cdt => {
                cdt_torque(n, om, o.kn, delta, r, c.mu_r, self.model.cdt_normalise)
            }
            RollingModel::Epsd => {
                let e = EpsdInput {
                    n,
                    omega_rel: om,
                    kn: o.kn,
                    fn_mag: o.fn_mag,
                    r_eff: r,
                    mu_r: c.mu_r,
                    eta_r: c.eta_r,
                    i_r: rolling_inertia(self.inertia[p], m_p, r, None),
                };
                epsd_torque(&e, self.dt, &mut h.mk)
            }
        };
        (o.f_n + o.f_t, friction_torque(cr, n, o.f_t) + m)
    }
}

/// A pair history seen from the other side. The tangential displacement ξt (of i relative to
/// j) and the epsd spring torque Mk (on i) are both odd under exchanging i and j, since n flips.
/// A stored history is in the frame of its pair's i; the spatial re-sort at a rebuild can swap
/// which particle of a pair comes first, so `flip` converts between the frames.
#[inline]
fn oriented(h: ContactHistory, flip: bool) -> ContactHistory {
    if flip {
        ContactHistory {
            xi: -h.xi,
            mk: -h.mk,
            touching: h.touching,
        }
    } else {
        h
    }
}

/// Sort key of a pair of particle indices, smaller first.
#[inline]
fn index_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    ((lo as u64) << 32) | hi as u64
}

/// The history of each pair of `pairs` (sorted by (i, j), i < j): the entry of `old` (sorted by
/// key) with its key, or a fresh one. A merge, parallel over chunks of `pairs`.
fn carry_histories(pairs: &[[u32; 2]], old: &[(u64, ContactHistory)]) -> Vec<ContactHistory> {
    const CHUNK: usize = 4096;
    pairs
        .par_chunks(CHUNK)
        .flat_map_iter(|chunk| {
            let first = index_key(chunk[0][0], chunk[0][1]);
            let mut k = old.partition_point(|e| e.0 < first);
            chunk.iter().map(move |p| {
                let key = index_key(p[0], p[1]);
                while k < old.len() && old[k].0 < key {
                    k += 1;
                }
                if k < old.len() && old[k].0 == key {
                    old[k].1
                } else {
                    ContactHistory::default()
                }
            })
        })
        .collect()
}

impl Sim {
    /// Validate the input, sort particles spatially, build the neighbour list and evaluate the
    /// initial forces.
    pub fn new(
        particles: Particles,
        walls: Vec<Wall>,
        materials: MaterialTable,
        params: SimParams,
    ) -> Result<Sim, SimError> {
        let bad = SimError::InvalidInput;
        materials.validate().map_err(bad)?;
        params.validate().map_err(bad)?;
        validate_particles(&particles, materials.materials.len()).map_err(bad)?;
        let n_mat = materials.materials.len();
        let mut walls = walls;
        for (k, w) in walls.iter_mut().enumerate() {
            w.shape
                .validate()
                .map_err(|e| bad(format!("wall {k}: {e}")))?;
            if w.material as usize >= n_mat {
                return Err(bad(format!(
                    "wall {k}: material {} does not exist ({n_mat} materials)",
                    w.material
                )));
            }
            if !w.velocity.is_finite() {
                return Err(bad(format!("wall {k}: velocity must be finite")));
            }
        }
        let stride = walls.len().max(1);
        let n = particles.len();
        let mut sim = Sim {
            coeffs: materials.coefficients(),
            particles,
            walls,
            materials,
            params,
            time: 0.0,
            step_count: 0,
            removed: 0,
            pairs: Vec::new(),
            pair_hist: Vec::new(),
            wall_hist: vec![ContactHistory::default(); n * stride],
            x_ref: Vec::new(),
            rebuilds: 0,
            scratch: Scratch::default(),
        };
        sim.rebuild(false);
        sim.compute_forces(0.0, None);
        Ok(sim)
    }

    fn stride(&self) -> usize {
        self.walls.len().max(1)
    }

    /// Rebuild the neighbour list: optionally remove fallen grains, sort spatially, carry the pair
    /// histories over.
    ///
    /// The touching histories are re-keyed by the particles' new indices (frame "i = the smaller
    /// new index") and sorted, so they are matched to the new list, which is sorted by (i, j),
    /// in one linear merge: no search by id, no random access.
    fn rebuild(&mut self, remove: bool) {
        let stride = self.stride();
        let n0 = self.particles.len();
        // kept[k] = the index before this rebuild of the particle now at k (after removal)
        let mut kept: Option<Vec<u32>> = None;
        if let (true, Some(z)) = (remove, self.params.remove_below_z) {
            let perm: Vec<u32> = (0..n0 as u32)
                .filter(|&k| {
                    let zk = self.particles.x[k as usize].z;
                    zk >= z || zk.is_nan() // a NaN is kept for the blow-up report
                })
                .collect();
            let gone = n0 - perm.len();
            if gone > 0 {
                self.removed += gone as u64;
                self.particles.permute(&perm);
                self.wall_hist = permute_strided(&self.wall_hist, &perm, stride);
                kept = Some(perm);
            }
        }
        // multi-level grid: one level (the single d_max + skin grid) unless the size ratio is ≥ 2
        let (x, r) = (&self.particles.x, &self.particles.radius);
        let grid = MultiGrid::fit(x, r, self.params.skin);
        let perm = grid.spatial_order(x, r, &self.particles.id);
        self.particles.permute(&perm);
        self.wall_hist = permute_strided(&self.wall_hist, &perm, stride);

        // new index of each index before the rebuild (u32::MAX: removed)
        let mut new_of = vec![u32::MAX; n0];
        for (k, &q) in perm.iter().enumerate() {
            let before = kept.as_ref().map_or(q, |kp| kp[q as usize]);
            new_of[before as usize] = k as u32;
        }
        // the old list's touching histories, keyed by the new indices
        let mut old: Vec<(u64, ContactHistory)> = self
            .pairs
            .par_iter()
            .zip(&self.pair_hist)
            .filter_map(|(p, h)| {
                let (a, b) = (new_of[p[0] as usize], new_of[p[1] as usize]);
                (h.touching && a != u32::MAX && b != u32::MAX)
                    .then(|| (index_key(a, b), oriented(*h, a > b)))
            })
            .collect();
        // keys are unique (a pair appears once), so the unstable parallel sort is deterministic
        old.par_sort_unstable_by_key(|e| e.0);
        self.pairs = grid.half_list(&self.particles.x, &self.particles.radius, self.params.skin);
        self.pair_hist = carry_histories(&self.pairs, &old);
        self.x_ref.clone_from(&self.particles.x);
        self.rebuilds += 1;
        self.rebuild_scratch();
    }

    fn rebuild_scratch(&mut self) {
        self.scratch.inc = Incidence::build(self.particles.len(), &self.pairs);
        self.scratch.out.clear();
        self.scratch
            .out
            .resize(self.pairs.len(), PairForce::default());
        self.scratch.gt_ratio = self
            .coeffs
            .iter()
            .map(|c| tangential_damping_ratio(c.e_star, c.g_star))
            .collect();
        self.scratch.walls.invalidate();
    }

    /// Evaluate all forces and torques at the current state into `particles.force/torque`,
    /// advancing contact histories by `dt` (0 for the initial evaluation). With `kick = Some(h)`
    /// the closing half kick (v += F/m·h, ω += T/I·h) is fused in, and the index of the first
    /// particle that is non-finite or faster than `max_speed` afterwards is returned.
    fn compute_forces(&mut self, dt: f64, kick: Option<f64>) -> Option<usize> {
        let stride = self.stride();
        let half_skin = 0.5 * self.params.skin;
        let n = self.particles.len();
        if !self.scratch.walls.is_current(&self.walls, n, half_skin) {
            let wh = &self.wall_hist;
            self.scratch.walls.build(
                &self.walls,
                &self.x_ref,
                &self.particles.radius,
                |p, k| wh[p * stride + k].touching,
                half_skin,
            );
        }
        let Particles {
            x,
            v,
            omega,
            radius,
            mass,
            inertia,
            material,
            force,
            torque,
            ..
        } = &mut self.particles;
        let ctx = Ctx {
            x,
            radius,
            mass,
            inertia,
            material,
            coeffs: &self.coeffs,
            gt_ratio: &self.scratch.gt_ratio,
            n_mat: self.materials.materials.len(),
            model: self.params.contact,
            dt,
            sync: self.params.synchronized_verlet,
        };
        let pairs = &self.pairs;
        {
            let (v, omega): (&[DVec3], &[DVec3]) = (v, omega);
            self.scratch
                .out
                .par_chunks_mut(PAIR_CHUNK)
                .zip(self.pair_hist.par_chunks_mut(PAIR_CHUNK))
                .enumerate()
                .for_each(|(c, (out, hist))| {
                    let base = c * PAIR_CHUNK;
                    let p = &pairs[base..base + out.len()];
                    crate::kernel::pair_forces(&ctx, v, omega, p, out, hist);
                });
        }
        let out = &self.scratch.out;
        let inc = &self.scratch.inc;
        let walls = &self.walls;
        let cand = &self.scratch.walls;
        let g = self.params.gravity;
        let vmax2 = self.params.max_speed * self.params.max_speed;
        force
            .par_iter_mut()
            .zip(torque.par_iter_mut())
            .zip(v.par_iter_mut())
            .zip(omega.par_iter_mut())
            .zip(self.wall_hist.par_chunks_mut(stride))
            .enumerate()
            .with_min_len(256)
            .filter_map(|(p, ((((f_out, t_out), vp), wp), wh))| {
                let mut f = g * ctx.mass[p];
                let mut t = DVec3::ZERO;
                for &e in &inc.entries[inc.start[p] as usize..inc.start[p + 1] as usize] {
                    let o = &out[(e >> 1) as usize];
                    if e & 1 == 0 {
                        f += o.f;
                        t += o.ti;
                    } else {
                        f -= o.f;
                        t += o.tj;
                    }
                }
                // non-candidates are out of reach (see `wall_cand`): same result, no test
                let lost = !ctx.x[p].is_finite();
                for (k, (w, h)) in walls.iter().zip(wh.iter_mut()).enumerate() {
                    if w.active && (cand.may_touch(p, k) || lost) {
                        let (fw, tw) = ctx.wall(p, *vp, *wp, w, h);
                        f += fw;
                        t += tw;
                    }
                }
                *f_out = f;
                *t_out = t;
                let h = kick?;
                *vp += f * (h / ctx.mass[p]);
                *wp += t * (h / ctx.inertia[p]);
                let ok = ctx.x[p].is_finite()
                    && vp.is_finite()
                    && wp.is_finite()
                    && vp.length_squared() <= vmax2;
                (!ok).then_some(p)
            })
            .min()
    }

    /// One velocity-Verlet step (SPEC §3): half kick and drift (walls move too), neighbour rebuild
    /// if a particle moved more than skin/2 (grains below `remove_below_z` are removed then),
    /// forces, half kick, blow-up check.
    pub fn step(&mut self) -> Result<(), SimError> {
        let n = self.particles.len();
        if self.x_ref.len() != n || self.wall_hist.len() != n * self.stride() {
            self.resync()?;
        }
        if self.scratch.inc.start.len() != n + 1 || self.scratch.out.len() != self.pairs.len() {
            self.rebuild_scratch();
        }
        let dt = self.params.dt;
        let h = 0.5 * dt;
        let p = &mut self.particles;
        let max_d2 = kick_drift(
            &mut p.x,
            &mut p.v,
            &mut p.omega,
            &p.force,
            &p.torque,
            &p.mass,
            &p.inertia,
            &self.x_ref,
            h,
            dt,
        );
        for w in &mut self.walls {
            if w.velocity != DVec3::ZERO {
                w.shape.translate(w.velocity * dt);
            }
        }
        self.step_count += 1;
        self.time += dt;
        let half_skin = 0.5 * self.params.skin;
        // Fallen grains are removed at the next rebuild, not at once: a rebuild costs several
        // steps, and one per fallen grain made the run to rest rebuild every ~3 steps.
        if max_d2 > half_skin * half_skin {
            self.rebuild(true);
        }
        match self.compute_forces(dt, Some(h)) {
            None => Ok(()),
            Some(k) => Err(self.blowup(k)),
        }
    }

    /// Re-validate and rebuild everything derived after particles or walls were added or removed
    /// directly through the pub fields (called by `step` when it notices a size change). Pair
    /// histories are kept only if the particle count is unchanged; wall histories only if neither
    /// count changed. Forces are re-evaluated at the current state.
    pub fn resync(&mut self) -> Result<(), SimError> {
        let n_mat = self.materials.materials.len();
        validate_particles(&self.particles, n_mat).map_err(SimError::InvalidInput)?;
        for (k, w) in self.walls.iter_mut().enumerate() {
            w.shape
                .validate()
                .map_err(|e| SimError::InvalidInput(format!("wall {k}: {e}")))?;
            if w.material as usize >= n_mat {
                return Err(SimError::InvalidInput(format!(
                    "wall {k}: material {} does not exist",
                    w.material
                )));
            }
        }
        let n = self.particles.len();
        if self.x_ref.len() != n {
            self.pairs.clear();
            self.pair_hist.clear();
        }
        if self.wall_hist.len() != n * self.stride() || self.x_ref.len() != n {
            self.wall_hist = vec![ContactHistory::default(); n * self.stride()];
        }
        self.rebuild(false);
        self.compute_forces(0.0, None);
        Ok(())
    }

    /// Run `n` steps, stopping at the first error.
    pub fn run(&mut self, n: u64) -> Result<(), SimError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// The error for particle index `k` that failed the blow-up check.
    fn blowup(&self, k: usize) -> SimError {
        let p = &self.particles;
        let what = if !p.x[k].is_finite() {
            "has a non-finite position".to_string()
        } else if !(p.v[k].is_finite() && p.omega[k].is_finite()) {
            "has a non-finite velocity or spin".to_string()
        } else {
            format!(
                "has speed {:.3} m/s, above the bound max_speed = {} m/s (time step too large or overlaps too deep?)",
                p.v[k].length(),
                self.params.max_speed
            )
        };
        SimError::BlewUp {
            step: self.step_count,
            id: p.id[k],
            what,
        }
    }

    /// (translational, rotational) kinetic energy, J.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let p = &self.particles;
        let mut t = 0.0;
        let mut r = 0.0;
        for k in 0..p.len() {
            t += 0.5 * p.mass[k] * p.v[k].length_squared();
            r += 0.5 * p.inertia[k] * p.omega[k].length_squared();
        }
        (t, r)
    }

    /// Largest particle speed, m/s (0 without particles).
    pub fn max_speed(&self) -> f64 {
        self.particles
            .v
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max)
    }

    /// Mean particle speed, m/s (0 without particles).
    pub fn mean_speed(&self) -> f64 {
        let n = self.particles.len();
        if n == 0 {
            return 0.0;
        }
        self.particles.v.iter().map(|v| v.length()).sum::<f64>() / n as f64
    }

    /// Switch wall `k` on or off; switching off drops its contact histories. Panics if `k` is out of range.
    pub fn set_wall_active(&mut self, k: usize, active: bool) {
        self.walls[k].active = active;
        if !active {
            let stride = self.stride();
            for p in 0..self.particles.len() {
                self.wall_hist[p * stride + k].reset();
            }
        }
    }

    /// Set the velocity of wall `k`. Panics if `k` is out of range.
    pub fn set_wall_velocity(&mut self, k: usize, v: DVec3) {
        self.walls[k].velocity = v;
    }

    /// Number of touching contacts (pairs and particle–wall) at the last force evaluation.
    pub fn contact_count(&self) -> usize {
        let stride = self.stride();
        let pairs = self.pair_hist.iter().filter(|h| h.touching).count();
        let walls = if self.walls.is_empty() {
            0
        } else {
            self.wall_hist
                .chunks(stride)
                .map(|c| c.iter().filter(|h| h.touching).count())
                .sum()
        };
        pairs + walls
    }

    /// Number of pairs in the neighbour list (touching or within the skin).
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Neighbour-list builds so far (including the initial one).
    pub fn rebuild_count(&self) -> u64 {
        self.rebuilds
    }

    /// Hertz elastic energy stored in all current overlaps (8/15 E* √R* δ^{5/2}), J.
    pub fn elastic_energy(&self) -> f64 {
        let p = &self.particles;
        let n_mat = self.materials.materials.len();
        let mut e = 0.0;
        for &[i, j] in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            let rs = p.radius[i] + p.radius[j];
            let delta = rs - (p.x[i] - p.x[j]).length();
            if delta > 0.0 {
                let c = &self.coeffs[p.material[i] as usize * n_mat + p.material[j] as usize];
                e += hertz_energy(c.e_star, p.radius[i] * p.radius[j] / rs, delta);
            }
        }
        for w in self.walls.iter().filter(|w| w.active) {
            for k in 0..p.len() {
                if let Some((_, delta)) = w.shape.contact(p.x[k], p.radius[k]) {
                    let c = &self.coeffs[w.material as usize * n_mat + p.material[k] as usize];
                    e += hertz_energy(c.e_star, p.radius[k], delta);
                }
            }
        }
        e
    }

    /// Index of the particle with this id (the order changes at rebuilds).
    pub fn index_of(&self, id: u64) -> Option<usize> {
        self.particles.id.iter().position(|&i| i == id)
    }
}

/// Checks every particle (radius, mass, finiteness, material index) and id uniqueness; the error
/// names the particle id.
fn validate_particles(p: &Particles, n_mat: usize) -> Result<(), String> {
    if !p.is_consistent() {
        return Err("particle arrays have different lengths".into());
    }
    if p.len() >= u32::MAX as usize / 2 {
        return Err(format!("too many particles ({})", p.len()));
    }
    for k in 0..p.len() {
        let id = p.id[k];
        let r = p.radius[k];
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("particle {id}: radius must be > 0, got {r}"));
        }
        if !(p.mass[k].is_finite()
            && p.mass[k] > 0.0
            && p.inertia[k].is_finite()
            && p.inertia[k] > 0.0)
        {
            return Err(format!("particle {id}: mass and inertia must be > 0"));
        }
        if !(p.x[k].is_finite() && p.v[k].is_finite() && p.omega[k].is_finite()) {
            return Err(format!(
                "particle {id}: position, velocity and spin must be finite"
            ));
        }
        if p.material[k] as usize >= n_mat {
            return Err(format!(
                "particle {id}: material {} does not exist ({n_mat} materials)",
                p.material[k]
            ));
        }
    }
    let mut ids = p.id.clone();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("particle id {} is used twice", w[0]));
    }
    Ok(())
}

/// Reorder per-particle blocks of `stride` entries by `perm`.
fn permute_strided(v: &[ContactHistory], perm: &[u32], stride: usize) -> Vec<ContactHistory> {
    perm.par_iter()
        .flat_map_iter(|&p| {
            let s = p as usize * stride;
            v[s..s + stride].iter().copied()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, PairProps};
    use crate::wall::WallShape;
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeMap;

    /// Coke-like grains (2120 kg/m³, E 5 MPa, ν 0.3), e 0.3, μs 0.6, μr = ηr = `mu_r`.
    fn coke(mu_r: f64) -> MaterialTable {
        MaterialTable::single(
            Material {
                density: 2120.0,
                youngs_modulus: 5e6,
                poisson_ratio: 0.3,
            },
            PairProps {
                restitution: 0.3,
                friction: 0.6,
                rolling_friction: mu_r,
                rolling_damping: mu_r,
            },
        )
    }

    /// A fixed disc of `radius` at z = 0.
    fn disc(radius: f64) -> Wall {
        Wall {
            shape: WallShape::Disc {
                center: DVec3::ZERO,
                radius,
            },
            material: 0,
            velocity: DVec3::ZERO,
            active: true,
        }
    }

    /// Touching histories by (smaller id, larger id), in the frame of the smaller id.
    fn touching_by_id(sim: &Sim) -> BTreeMap<(u64, u64), ContactHistory> {
        let id = &sim.particles.id;
        sim.pairs
            .iter()
            .zip(&sim.pair_hist)
            .filter(|(_, h)| h.touching)
            .map(|(p, h)| {
                let (a, b) = (id[p[0] as usize], id[p[1] as usize]);
                ((a.min(b), a.max(b)), oriented(*h, a > b))
            })
            .collect()
    }

    #[test]
    fn rebuild_carries_every_touching_history_and_removes_fallen_grains() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut p = Particles::default();
        for k in 0..400u64 {
            // a lattice of 5.6 mm with grains of up to 6 mm: many light overlaps
            let c = DVec3::new((k % 8) as f64, (k / 8 % 8) as f64, (k / 64) as f64);
            let x = c * 0.0056 + DVec3::new(0.0, 0.0, 0.003);
            let v = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.2 - DVec3::splat(0.1);
            let r = rng.gen_range(0.0027..0.003);
            // ids out of index order, so that the re-sort permutes
            p.push(997 * k % 1009, 0, r, 2120.0, x, v, DVec3::ZERO);
        }
        let mut params = SimParams::new(2e-6, 2e-4);
        params.contact.rolling = crate::material::RollingModel::Epsd;
        let mut sim = Sim::new(p, vec![disc(0.1)], coke(0.3), params).unwrap();
        sim.run(300).unwrap();
        let before = touching_by_id(&sim);
        assert!(before.len() > 100, "{} touching pairs", before.len());
        assert!(before
            .values()
            .any(|h| h.mk != DVec3::ZERO && h.xi != DVec3::ZERO));
        // one grain with contacts falls below the removal height
        let (&(gone, _), _) = before.iter().next().unwrap();
        let k = sim.index_of(gone).unwrap();
        sim.particles.x[k].z = -0.2;
        sim.rebuild(true);
        assert_eq!((sim.removed, sim.particles.len()), (1, 399));
        assert!(sim.index_of(gone).is_none());
        let expected: BTreeMap<_, _> = before
            .into_iter()
            .filter(|(key, _)| key.0 != gone && key.1 != gone)
            .collect();
        assert_eq!(touching_by_id(&sim), expected);
        assert_eq!(sim.pair_hist.len(), sim.pairs.len());
        assert!(sim.pairs.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn a_falling_grain_is_removed_within_a_few_steps_of_crossing() {
        // two grains: one at rest on a disc, one falling past the disc's edge from z = −0.04 m
        let mut p = Particles::default();
        p.push(
            1,
            0,
            0.002,
            2120.0,
            DVec3::new(0.0, 0.0, 0.002),
            DVec3::ZERO,
            DVec3::ZERO,
        );
        p.push(
            2,
            0,
            0.002,
            2120.0,
            DVec3::new(0.2, 0.0, -0.04),
            DVec3::ZERO,
            DVec3::ZERO,
        );
        let mut sim = Sim::new(p, vec![disc(0.06)], coke(0.0), SimParams::new(1e-5, 4e-4)).unwrap();
        let mut crossed_at = None;
        for step in 0..20_000u64 {
            sim.step().unwrap();
            let below = sim.index_of(2).map(|k| sim.particles.x[k].z < -0.05);
            match (below, crossed_at) {
                (Some(true), None) => crossed_at = Some(step),
                (None, Some(c)) => {
                    // v ≈ 0.44 m/s at the crossing: half the skin (0.2 mm) in ≤ 46 steps
                    assert!(step - c <= 50, "removed {} steps after crossing", step - c);
                    assert_eq!((sim.removed, sim.particles.len()), (1, 1));
                    assert!(sim.index_of(1).is_some());
                    return;
                }
                (None, None) => panic!("removed before it fell below −0.05 m"),
                _ => {}
            }
        }
        panic!("never removed (crossed at {crossed_at:?})");
    }

    #[test]
    fn carry_histories_matches_keys_across_chunks() {
        let h = |x: f64| ContactHistory {
            xi: DVec3::splat(x),
            mk: DVec3::ZERO,
            touching: true,
        };
        let pairs: Vec<[u32; 2]> = (0..10_000u32).map(|k| [k / 3, k / 3 + 1 + k % 3]).collect();
        let old: Vec<(u64, ContactHistory)> = (0..10_000u32)
            .filter(|k| k % 7 == 0)
            .map(|k| (index_key(k / 3 + 1 + k % 3, k / 3), h(k as f64)))
            .collect();
        let got = carry_histories(&pairs, &old);
        for (k, g) in got.iter().enumerate() {
            let want = if k % 7 == 0 {
                h(k as f64)
            } else {
                ContactHistory::default()
            };
            assert_eq!(*g, want, "pair {k}");
        }
    }
}
