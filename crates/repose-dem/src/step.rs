//! The parallel step: forces, wall contacts and velocity-Verlet updates for a stretch of steps
//! between two neighbour rebuilds, as one job of the [`Team`].
//!
//! **Partition.** Member t owns a contiguous range of particles and the pairs (i, j) of the half
//! list with i in that range (the list is sorted by (i, j), so they are contiguous too). It
//! evaluates those pairs and adds their loads to both particles, in ascending pair order, straight
//! into the force and torque arrays. A pair whose j belongs to a later member (a *boundary* pair)
//! is evaluated by the owner of j instead, at the start of the step, which adds its j side and
//! leaves the i side in a slot for the owner of i. So every pair is evaluated by the owner of
//! its j, and the ranges balance that work ([`work_weights`]: a pair weighs on its j, more if it
//! touched, a particle on its own with its wall candidates).
//!
//! **Deterministic sums.** Every particle's force is gravity, then its pairs' loads in ascending
//! pair order (first the pairs (a, p), a < p, then (p, b)), then its wall contacts in wall order:
//! the sum is the same sequence of additions whatever the partition, hence bit-identical for any
//! number of members. The boundary pairs (a, p) of a later member's particle p have a in an
//! earlier range, so they come first in p's order: the owner of p adds them before its own pairs.
//!
//! **Fused passes, one barrier per step.** Once the ascending scan has passed particle p (the
//! next pair's i is larger), p's sum is complete: p is finished at once (wall contacts, closing
//! half kick, blow-up check, and the next step's half kick and drift), while its data is in cache.
//! The members then meet at one barrier per step, where the last to arrive reduces the largest
//! displacement and the blow-up checks, applies the rebuild rule (with a budget: checks the
//! movers, see [`crate::rebuild_rule`]) and moves the walls. Boundary slots are waited for with a
//! flag per member (set right after its boundary pairs, long before anyone needs them).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use glam::DVec3;

use crate::integrator::{drift, half_kick};
use crate::kernel::{Block, PairLoads, Ptr, View, BLOCK};
use crate::law::{self, Coeffs, Contact};
use crate::material::PairCoeff;
use crate::profile::{self, Cause, Phase};
use crate::real::V3;
use crate::rebuild_rule::{mover_cap, CheckCells, RebuildRule};
use crate::rolling::{rolling_inertia_of, RollingLaw, WithRolling};
use crate::team::Team;
use crate::wall::Wall;
use crate::wall_cand::WallCandidates;

/// Who does what: particle ranges, pair ranges and boundary pairs for a number of members.
#[derive(Clone, Debug, Default)]
pub(crate) struct Plan {
    /// Particle range of member t: `first[t]..first[t + 1]`.
    pub first: Vec<usize>,
    /// Pair range of member t: `pair_first[t]..pair_first[t + 1]`.
    pub pair_first: Vec<usize>,
    /// Per member: the boundary pairs whose j it owns, ascending, with their slot.
    pub incoming: Vec<Vec<(u32, u32)>>,
    /// Per member: the slot of its first boundary pair (its slots are consecutive, ascending).
    pub slot_first: Vec<u32>,
    /// The i of each slot's pair.
    pub slot_i: Vec<u32>,
    /// Per member: its first boundary pair (the end of its pair range if none).
    pub first_boundary: Vec<usize>,
    /// Number of boundary pairs.
    pub slots: usize,
}

impl Plan {
    /// Ranges balancing `weight` (per particle) over `members`, and the boundary pairs of `pairs`
    /// (sorted by (i, j)) for them.
    pub fn new(members: usize, weight: &[u32], pairs: &[[u32; 2]]) -> Plan {
        let n = weight.len();
        let total: u64 = weight.iter().map(|&w| w as u64).sum();
        let mut first = vec![0usize; members + 1];
        let (mut acc, mut t) = (0u64, 1usize);
        for (p, &w) in weight.iter().enumerate() {
            while t < members && acc * members as u64 >= total * t as u64 {
                first[t] = p;
                t += 1;
            }
            acc += w as u64;
        }
        for f in first.iter_mut().take(members).skip(t) {
            *f = n;
        }
        first[members] = n;
        let pair_first: Vec<usize> = first
            .iter()
            .map(|&p| pairs.partition_point(|q| (q[0] as usize) < p))
            .collect();
        let owner = |p: usize| first.partition_point(|&f| f <= p) - 1;
        let mut incoming = vec![Vec::new(); members];
        let mut slot_first = vec![0u32; members + 1];
        let mut slots = 0u32;
        let mut slot_i = Vec::new();
        let mut first_boundary = pair_first[1..].to_vec();
        for t in 0..members {
            slot_first[t] = slots;
            let end = first[t + 1];
            for k in pair_first[t]..pair_first[t + 1] {
                let j = pairs[k][1] as usize;
                if j >= end {
                    first_boundary[t] = first_boundary[t].min(k);
                    incoming[owner(j)].push((k as u32, slots));
                    slot_i.push(pairs[k][0]);
                    slots += 1;
                }
            }
        }
        slot_first[members] = slots;
        Plan {
            first,
            pair_first,
            incoming,
            slot_first,
            slot_i,
            first_boundary,
            slots: slots as usize,
        }
    }

    /// Number of members it was made for.
    pub fn members(&self) -> usize {
        self.first.len().saturating_sub(1)
    }
}

/// Relative cost of a force evaluation's parts, for the partition: a particle's own finishing
/// (sums, kicks, drift), a listed pair's separation test, the law of a touching pair, a wall
/// the particle may touch.
const COST_PARTICLE: u32 = 2;
const COST_PAIR: u32 = 1;
const COST_TOUCHING: u32 = 4;
const COST_WALL: u32 = 6;

/// Each particle's share of a force evaluation's work, for [`Plan::new`]: its own finishing,
/// its wall candidates (`walls(p)` of them), and the pairs whose j it is: every pair is
/// evaluated by the owner of its j (the owner of both, or, for a boundary pair, the later
/// member), a pair that touched at the last evaluation (`touching`) costing the law. The plan
/// is made at each neighbour rebuild; wall candidates rebuilt in between (a wall moved) do not
/// change it until the next (the partition decides only who computes, never a sum).
pub(crate) fn work_weights(
    pairs: &[[u32; 2]],
    touching: &[bool],
    n: usize,
    walls: impl Fn(usize) -> u32,
) -> Vec<u32> {
    let mut w: Vec<u32> = (0..n)
        .map(|p| COST_PARTICLE + COST_WALL * walls(p))
        .collect();
    for (pair, &t) in pairs.iter().zip(touching) {
        w[pair[1] as usize] += COST_PAIR + COST_TOUCHING * u32::from(t);
    }
    w
}

/// Wall contact histories: one slot per (particle, wall), `stride` walls per particle.
pub(crate) struct WallHist {
    pub touching: Ptr<bool>,
    pub xi: Ptr<DVec3>,
    pub roll: Ptr<f64>,
    pub roll_stride: usize,
    pub stride: usize,
}

/// Everything a step reads and writes besides the kernel's view.
pub(crate) struct Stepper<'a> {
    pub view: View<'a>,
    pub force: Ptr<DVec3>,
    pub torque: Ptr<DVec3>,
    pub x_ref: &'a [DVec3],
    /// The walls; moved by the last member at the barrier, read by all in between.
    pub walls: Ptr<Wall>,
    pub wall_hist: WallHist,
    pub cand: &'a WallCandidates,
    pub plan: &'a Plan,
    pub slots: Ptr<PairLoads>,
    pub gravity: DVec3,
    pub max_speed: f64,
    /// When to rebuild the neighbour list.
    pub rule: RebuildRule,
    /// The relative rule's cells over `x_ref` (made at the first mover after a rebuild).
    pub check: &'a OnceLock<CheckCells>,
}

/// How a run of steps (a region) ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum End {
    /// All requested force evaluations done.
    Done,
    /// A particle moved more than its skin budget in the last drift: rebuild the list.
    Rebuild,
    /// A wall moved too far for its candidate lists.
    Walls,
    /// The first particle (index) that failed the blow-up check.
    BlewUp(usize),
}

/// What a region did.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Outcome {
    /// Force evaluations done (each completes a step).
    pub forces: u64,
    /// Drifts done (each starts a step: counters advanced, walls moved).
    pub drifts: u64,
    /// Why it stopped.
    pub end: End,
}

/// What to run.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Job {
    /// Start with a half kick and drift (the first step of a run).
    pub drift_first: bool,
    /// Force evaluations to do at most.
    pub forces: u64,
    /// Apply the closing half kick and the blow-up check (false: the initial evaluation).
    pub kick: bool,
}

/// Where a member is in its boundary slots during a force evaluation.
struct Boundary<'f> {
    next: usize,
    end: usize,
    /// The owners of the boundary pairs' j have filled the slots.
    ready: bool,
    step: u64,
    flags: &'f [Flag],
}

/// A member's contribution to a barrier's decision, on its own cache line.
#[repr(align(64))]
#[derive(Default)]
struct Local {
    max_d2: std::cell::Cell<f64>,
    fail: std::cell::Cell<usize>,
    /// Grains that moved more than skin/2 in this step's drift (relative rule only; at most the
    /// cap are kept), and how many there were.
    movers: UnsafeCell<Vec<u32>>,
    n_movers: std::cell::Cell<usize>,
}

impl Local {
    /// Start a drift: no displacement, no movers yet.
    fn clear(&self) {
        self.max_d2.set(0.0);
        self.n_movers.set(0);
        // SAFETY: only the owning member calls this, outside the barrier's serial section.
        unsafe { (*self.movers.get()).clear() };
    }

    /// Note particle `p`'s squared displacement `d2` (a mover if above `mover2`, kept up to `cap`).
    #[inline(always)]
    fn note(&self, p: usize, d2: f64, mover2: f64, cap: usize) {
        self.max_d2.set(self.max_d2.get().max(d2));
        if d2 > mover2 {
            let n = self.n_movers.get();
            if n < cap {
                // SAFETY: only the owning member writes, outside the barrier's serial section.
                unsafe { (*self.movers.get()).push(p as u32) };
            }
            self.n_movers.set(n + 1);
        }
    }
}

// SAFETY: each `Local` is written only by its member, and read by the last member at the
// barrier, while the writer waits.
unsafe impl Sync for Local {}

#[repr(align(64))]
#[derive(Default)]
struct Flag(AtomicU64);

/// The region's shared decision state, written by the last member at each barrier.
struct Shared {
    forces: std::cell::Cell<u64>,
    drifts: std::cell::Cell<u64>,
    end: std::cell::Cell<Option<End>>,
}

// SAFETY: written only inside the barrier's serial section, read after it.
unsafe impl Sync for Shared {}

impl Stepper<'_> {
    /// Run `job` on `team` (whose size the plan was made for).
    pub fn run(&self, team: &Team, job: Job) -> Outcome {
        let m = team.size();
        assert_eq!(m, self.plan.members(), "plan made for another team size");
        let locals: Vec<Local> = (0..m).map(|_| Local::default()).collect();
        let flags: Vec<Flag> = (0..m).map(|_| Flag::default()).collect();
        let shared = Shared {
            forces: 0.into(),
            drifts: 0.into(),
            end: None.into(),
        };
        team.run(&|t| self.member(team, t, job, &locals, &flags, &shared));
        Outcome {
            forces: shared.forces.get(),
            drifts: shared.drifts.get(),
            end: shared.end.get().unwrap_or(End::Done),
        }
    }

    /// The work of member `t`.
    fn member(
        &self,
        team: &Team,
        t: usize,
        job: Job,
        locals: &[Local],
        flags: &[Flag],
        sh: &Shared,
    ) {
        let (a, b) = (self.plan.first[t], self.plan.first[t + 1]);
        let me = &locals[t];
        let mut block = Block::boxed();
        let mut step = 0u64;
        let (mover2, cap) = self.mover_limits();
        let decide = |drifted: bool, forced: bool| {
            // the last member to arrive: combine and decide (the others wait)
            let fail = locals
                .iter()
                .map(|l| l.fail.get())
                .min()
                .unwrap_or(usize::MAX);
            if forced {
                sh.forces.set(sh.forces.get() + 1);
            }
            if fail != usize::MAX {
                sh.end.set(Some(End::BlewUp(fail)));
                return;
            }
            if drifted {
                sh.drifts.set(sh.drifts.get() + 1);
                // SAFETY: every member waits at the barrier: nobody reads the walls now.
                unsafe { self.move_walls() };
                let d2 = locals.iter().map(|l| l.max_d2.get()).fold(0.0, f64::max);
                let max_move = self.rule.max_move();
                let cause = if d2 > max_move * max_move {
                    Some(Cause::Moved)
                } else if d2 > mover2 {
                    self.movers_hold(locals, cap).err()
                } else {
                    None
                };
                if let Some(c) = cause {
                    profile::count(c);
                    sh.end.set(Some(End::Rebuild));
                } else if !self.walls_current() {
                    sh.end.set(Some(End::Walls));
                }
            }
            if sh.forces.get() >= job.forces && sh.end.get().is_none() {
                sh.end.set(Some(End::Done));
            }
        };
        me.fail.set(usize::MAX);
        if job.drift_first {
            me.clear();
            for p in a..b {
                // SAFETY: p is this member's particle
                me.note(p, unsafe { self.kick_drift(p) }, mover2, cap);
            }
            team.barrier(|| decide(true, false));
            if sh.end.get().is_some_and(|e| e != End::Done) || job.forces == 0 {
                return;
            }
        }
        loop {
            // every evaluation but the run's last is followed by the next step's drift
            let drift = sh.forces.get() + 1 < job.forces;
            step += 1;
            me.clear();
            // SAFETY: the plan gives disjoint particle and pair sets to the members, and the
            // barrier separates steps (see the module notes).
            unsafe {
                self.forces_of(t, &mut block, step, flags, team, drift, job.kick, me);
            }
            team.barrier(|| decide(drift, true));
            if sh.end.get().is_some() {
                return;
            }
        }
    }

    /// One force evaluation of member `t`, with the closing half kick (if `kick`) and, if
    /// `drift`, the next step's half kick and drift of each particle once its sum is complete.
    #[allow(clippy::too_many_arguments)]
    unsafe fn forces_of(
        &self,
        t: usize,
        block: &mut Block,
        step: u64,
        flags: &[Flag],
        team: &Team,
        drift: bool,
        kick: bool,
        me: &Local,
    ) {
        let plan = self.plan;
        let (a, b) = (plan.first[t], plan.first[t + 1]);
        let v = &self.view;
        let (mover2, cap) = self.mover_limits();
        for p in a..b {
            self.force.set(p, self.gravity * v.mass[p]);
            self.torque.set(p, DVec3::ZERO);
        }
        let mut ks = [0u32; BLOCK];
        // boundary pairs (q, p) with p ours: their j side here, the i side to a slot
        for chunk in plan.incoming[t].chunks(BLOCK) {
            for (q, &(k, s)) in chunk.iter().enumerate() {
                ks[q] = k;
                self.slots.set(s as usize, PairLoads::default());
            }
            block.eval(v, &ks[..chunk.len()]);
            for m in 0..block.live() {
                let (_, j, q) = block.pair(m);
                let l = block.loads(m);
                self.force.set(j, self.force.get(j) - l.f);
                self.torque.set(j, self.torque.get(j) + l.tj);
                self.slots.set(chunk[q].1 as usize, l);
            }
        }
        flags[t].0.store(step, Ordering::Release);
        let mut fin = Boundary {
            next: plan.slot_first[t] as usize,
            end: plan.slot_first[t + 1] as usize,
            ready: t + 1 == plan.members(),
            step,
            flags: &flags[t + 1..],
        };
        let mut done = a; // particles below this are finished
        let (pa, pb) = (plan.pair_first[t], plan.pair_first[t + 1]);
        let mut k0 = pa;
        while k0 < pb {
            let k1 = (k0 + BLOCK).min(pb);
            // the boundary pairs' loads come from their slots, in `finish`
            let mut n = k1 - k0;
            if k1 <= plan.first_boundary[t] {
                for (q, k) in ks[..n].iter_mut().zip(k0 as u32..) {
                    *q = k;
                }
            } else {
                n = 0;
                for k in k0..k1 {
                    ks[n] = k as u32;
                    n += usize::from((v.pairs[k][1] as usize) < b);
                }
            }
            block.eval(v, &ks[..n]);
            // i's own pairs are consecutive and come after every pair where i is the j: sum
            // them in registers (the same additions in the same order), j sides in memory
            let mut cur = usize::MAX;
            let (mut fi, mut ti) = (DVec3::ZERO, DVec3::ZERO);
            for m in 0..block.live() {
                let (i, j, _) = block.pair(m);
                let l = block.loads(m);
                if i != cur {
                    if cur != usize::MAX {
                        self.force.set(cur, fi);
                        self.torque.set(cur, ti);
                    }
                    cur = i;
                    fi = self.force.get(i);
                    ti = self.torque.get(i);
                }
                fi += l.f;
                ti += l.ti;
                self.force.set(j, self.force.get(j) - l.f);
                self.torque.set(j, self.torque.get(j) + l.tj);
            }
            if cur != usize::MAX {
                self.force.set(cur, fi);
                self.torque.set(cur, ti);
            }
            let upto = if k1 < pb { v.pairs[k1][0] as usize } else { b };
            for p in done..upto {
                self.finish(p, drift, kick, me, &mut fin, team, mover2, cap);
            }
            done = upto;
            k0 = k1;
        }
        for p in done..b {
            self.finish(p, drift, kick, me, &mut fin, team, mover2, cap);
        }
    }

    /// Particle `p`'s boundary-pair loads, wall contacts, closing half kick and check, and with
    /// `drift` the next step's half kick and drift.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn finish(
        &self,
        p: usize,
        next: bool,
        kick: bool,
        me: &Local,
        fin: &mut Boundary,
        team: &Team,
        mover2: f64,
        cap: usize,
    ) {
        let v = &self.view;
        let mut f = self.force.get(p);
        let mut t = self.torque.get(p);
        // its boundary pairs are its last pairs (largest j): their loads come after all others
        while fin.next < fin.end && self.plan.slot_i[fin.next] as usize == p {
            if !fin.ready {
                team.wait_for(|| {
                    fin.flags
                        .iter()
                        .all(|f| f.0.load(Ordering::Acquire) >= fin.step)
                });
                fin.ready = true;
            }
            let l = self.slots.get(fin.next);
            f += l.f;
            t += l.ti;
            fin.next += 1;
        }
        let (mut vp, mut wp) = (v.v.get(p), v.omega.get(p));
        let x = v.x.get(p);
        let lost = !x.is_finite();
        // most grains are near no wall and skip the loop
        if lost || self.cand.may_touch_any(p) {
            for k in 0..self.wall_hist.stride.min(self.walls.len()) {
                let w = &*self.walls.as_ptr().add(k);
                if w.active && (self.cand.may_touch(p, k) || lost) {
                    let (fw, tw) = self.wall(p, vp, wp, w, p * self.wall_hist.stride + k);
                    f += fw;
                    t += tw;
                }
            }
        }
        self.force.set(p, f);
        self.torque.set(p, t);
        if !kick {
            return;
        }
        let h = 0.5 * v.dt;
        let (hm, hi) = (h / v.mass[p], h / v.inertia[p]);
        (vp, wp) = half_kick(vp, wp, f, t, hm, hi);
        // all nine components finite: their sum is (a NaN or an infinity makes it NaN or
        // infinite; finite ones overflow only near 1e308 m or rad/s, a grain blown up anyway)
        let sum = (x.x + x.y + x.z) + (vp.x + vp.y + vp.z) + (wp.x + wp.y + wp.z);
        let ok = sum.is_finite() && vp.length_squared() <= self.max_speed * self.max_speed;
        if !ok {
            if p < me.fail.get() {
                me.fail.set(p);
            }
            v.v.set(p, vp);
            v.omega.set(p, wp);
            return;
        }
        if next {
            (vp, wp) = half_kick(vp, wp, f, t, hm, hi);
            let xn = drift(x, vp, v.dt);
            v.x.set(p, xn);
            me.note(p, (xn - self.x_ref[p]).length_squared(), mover2, cap);
        }
        v.v.set(p, vp);
        v.omega.set(p, wp);
    }

    /// Half kick and drift of particle `p`; its squared displacement from the reference.
    unsafe fn kick_drift(&self, p: usize) -> f64 {
        let v = &self.view;
        let h = 0.5 * v.dt;
        let (f, t) = (self.force.get(p), self.torque.get(p));
        let (hm, hi) = (h / v.mass[p], h / v.inertia[p]);
        let (vp, wp) = half_kick(v.v.get(p), v.omega.get(p), f, t, hm, hi);
        let x = drift(v.x.get(p), vp, v.dt);
        v.v.set(p, vp);
        v.omega.set(p, wp);
        v.x.set(p, x);
        (x - self.x_ref[p]).length_squared()
    }

    /// (squared displacement above which a grain is a mover, most movers checked). Under the
    /// classic rule nobody is a mover: skin/2 is the rebuild limit itself.
    fn mover_limits(&self) -> (f64, usize) {
        if self.rule.budget > 0.0 {
            let m = self.rule.mover_move();
            (m * m, mover_cap(self.view.radius.len()))
        } else {
            (f64::INFINITY, 0)
        }
    }

    /// Tests 2 and 3 of the relative rule ([`crate::rebuild_rule`]) on this step's movers; the
    /// failing test's cause. Called at the barrier, where every position is final and nobody
    /// writes.
    fn movers_hold(&self, locals: &[Local], cap: usize) -> Result<(), Cause> {
        let _t = profile::time(Phase::MoverCheck);
        if locals.iter().map(|l| l.n_movers.get()).sum::<usize>() > cap {
            return Err(Cause::ManyMovers);
        }
        let v = &self.view;
        let cells = self
            .check
            .get_or_init(|| CheckCells::build(self.x_ref, v.radius, self.rule));
        // SAFETY: at the barrier nobody writes the positions or the movers.
        let d = |k: usize| unsafe { v.x.get(k) } - self.x_ref[k];
        let movers = locals.iter().flat_map(|l| unsafe { &*l.movers.get() });
        if cells.movers_hold(movers.map(|&i| i as usize), self.rule.skin, d) {
            Ok(())
        } else {
            Err(Cause::Relative)
        }
    }

    /// Move the walls by one step of their velocity.
    ///
    /// # Safety
    /// No member reads the walls meanwhile.
    unsafe fn move_walls(&self) {
        for k in 0..self.walls.len() {
            let w = &mut *self.walls.as_ptr().add(k);
            if w.velocity != DVec3::ZERO {
                w.shape.translate(w.velocity * self.view.dt);
            }
        }
    }

    /// Whether the wall candidate lists still hold for the walls as they are now.
    fn walls_current(&self) -> bool {
        // SAFETY: called at the barrier, where nobody writes the walls.
        let walls = unsafe { std::slice::from_raw_parts(self.walls.as_ptr(), self.walls.len()) };
        self.cand.is_current(
            walls,
            self.view.radius.len(),
            0.5 * self.rule.skin,
            self.rule.max_move(),
        )
    }

    /// Force and torque of wall `w` on particle `p` (velocity `vp`, spin `om`); history slot `h`.
    #[inline(always)]
    unsafe fn wall(&self, p: usize, vp: DVec3, om: DVec3, w: &Wall, h: usize) -> (DVec3, DVec3) {
        struct Go<'s, 'a> {
            s: &'s Stepper<'a>,
            p: usize,
            vp: DVec3,
            om: DVec3,
            w: &'s Wall,
            h: usize,
        }
        impl WithRolling for Go<'_, '_> {
            type Output = (DVec3, DVec3);
            #[inline(always)]
            fn run<R: RollingLaw>(self) -> (DVec3, DVec3) {
                // SAFETY: as `Stepper::wall`.
                unsafe {
                    self.s
                        .wall_with::<R>(self.p, self.vp, self.om, self.w, self.h)
                }
            }
        }
        self.view.model.rolling.with(Go {
            s: self,
            p,
            vp,
            om,
            w,
            h,
        })
    }

    #[inline(always)]
    unsafe fn wall_with<R: RollingLaw>(
        &self,
        p: usize,
        vp: DVec3,
        om: DVec3,
        w: &Wall,
        h: usize,
    ) -> (DVec3, DVec3) {
        let v = &self.view;
        let wh = &self.wall_hist;
        let r = v.radius[p];
        let x = v.x.get(p);
        let Some((n, delta)) = w.shape.contact(x, r) else {
            if wh.touching.get(h) {
                wh.touching.set(h, false);
                wh.xi.set(h, DVec3::ZERO);
                for q in 0..wh.roll_stride {
                    wh.roll.set(h * wh.roll_stride + q, 0.0);
                }
            }
            return (DVec3::ZERO, DVec3::ZERO);
        };
        // contact-point lever arm, as for pairs (LIGGGHTS: cr = radi − δ/2)
        let cr = r - 0.5 * delta;
        // synchronized Verlet: the normal at the half-step position x − (vp − vw)·dt/2
        let n_kin = if v.sync {
            w.shape
                .contact(x - (0.5 * v.dt) * (vp - w.velocity), r)
                .map_or(n, |(nh, _)| nh)
        } else {
            n
        };
        let v_rel = vp - w.velocity - (cr * om).cross(n_kin);
        let m_p = v.mass[p];
        let c = Contact {
            n: V3::from_dvec3(n),
            n_kin: V3::from_dvec3(n_kin),
            delta,
            v_rel: V3::from_dvec3(v_rel),
            omega_rel: V3::from_dvec3(om),
            r_eff: r,
            m_eff: m_p,
            i_r: if R::NEEDS_INERTIA {
                rolling_inertia_of(v.inertia[p], m_p, r, None)
            } else {
                0.0
            },
        };
        let m = w.material as usize * v.n_mat + v.material[p] as usize;
        let k = coeffs(&v.coeffs[m], v.gt_ratio[m]);
        let mut xi = V3::from_dvec3(wh.xi.get(h));
        let mut roll = [0.0; crate::rolling::ROLL_MAX];
        let nh = R::HISTORY.len();
        for (q, r) in roll.iter_mut().enumerate().take(nh) {
            *r = wh.roll.get(h * wh.roll_stride + q);
        }
        let o = law::contact_law::<f64, R>(&c, &k, &v.model, v.sync, v.dt, &mut xi, &mut roll);
        wh.xi.set(h, xi.to_dvec3());
        for (q, r) in roll.iter().enumerate().take(nh) {
            wh.roll.set(h * wh.roll_stride + q, *r);
        }
        wh.touching.set(h, true);
        let f = o.f_n.add(o.f_t).to_dvec3();
        let t = law::friction_torque(cr, c.n, o.f_t)
            .add(o.m_roll)
            .to_dvec3();
        (f, t)
    }
}

#[inline(always)]
fn coeffs(c: &PairCoeff, gt: f64) -> Coeffs<f64> {
    Coeffs::splat(c, gt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_pair_weighs_on_its_j_more_if_touching_and_walls_count() {
        let pairs = [[0, 1], [0, 3], [2, 3]];
        let touching = [true, false, true];
        let w = work_weights(&pairs, &touching, 4, |p| u32::from(p == 2));
        let (p, q, t, wall) = (COST_PARTICLE, COST_PAIR, COST_TOUCHING, COST_WALL);
        assert_eq!(w, vec![p, p + q + t, p + wall, p + q + (q + t)]);
    }

    /// The cost a member of `plan` really spends: its particles' own and wall shares, and the
    /// pairs it evaluates (its own pairs but the outgoing boundary ones, and the incoming ones).
    fn spent(plan: &Plan, t: usize, own: &[u32], pairs: &[[u32; 2]], pair_cost: &[u32]) -> u64 {
        let (a, b) = (plan.first[t], plan.first[t + 1]);
        let parts: u64 = (a..b).map(|p| own[p] as u64).sum();
        let mine: u64 = (plan.pair_first[t]..plan.pair_first[t + 1])
            .filter(|&k| (pairs[k][1] as usize) < b)
            .map(|k| pair_cost[k] as u64)
            .sum();
        let incoming: u64 = plan.incoming[t]
            .iter()
            .map(|&(k, _)| pair_cost[k as usize] as u64)
            .sum();
        parts + mine + incoming
    }

    #[test]
    fn the_partition_balances_the_work_each_member_does() {
        let mut r = ChaCha8Rng::seed_from_u64(7);
        for case in 0..40 {
            // a cell-ordered list: neighbours within a window of indices, as after the sort
            let n = r.gen_range(200..2000);
            let window = r.gen_range(5..200);
            let mut pairs = Vec::new();
            for i in 0..n {
                for _ in 0..r.gen_range(0..8) {
                    let j = (i + r.gen_range(1..=window)).min(n - 1);
                    if j > i {
                        pairs.push([i as u32, j as u32]);
                    }
                }
            }
            pairs.sort();
            pairs.dedup();
            let touching: Vec<bool> = pairs.iter().map(|_| r.gen_bool(0.6)).collect();
            let walls: Vec<u32> = (0..n).map(|_| u32::from(r.gen_bool(0.1))).collect();
            let w = work_weights(&pairs, &touching, n, |p| walls[p]);
            let own: Vec<u32> = walls
                .iter()
                .map(|&k| COST_PARTICLE + COST_WALL * k)
                .collect();
            let pair_cost: Vec<u32> = touching
                .iter()
                .map(|&t| COST_PAIR + COST_TOUCHING * u32::from(t))
                .collect();
            let total: u64 = w.iter().map(|&x| x as u64).sum();
            let heaviest = *w.iter().max().unwrap() as u64;
            for members in 2..=4 {
                let plan = Plan::new(members, &w, &pairs);
                let work: Vec<u64> = (0..members)
                    .map(|t| spent(&plan, t, &own, &pairs, &pair_cost))
                    .collect();
                assert_eq!(work.iter().sum::<u64>(), total, "case {case}");
                let ideal = total / members as u64;
                for (t, &x) in work.iter().enumerate() {
                    assert!(
                        x.abs_diff(ideal) <= 2 * heaviest,
                        "case {case}, {members} members: member {t} does {x}, ideal {ideal}, \
                         heaviest particle {heaviest} ({work:?})"
                    );
                }
            }
        }
    }
}
