//! The simulation: state, the velocity-Verlet step, neighbour rebuilds, diagnostics.
//!
//! Forces are computed without races and bit-identically for any thread count (see the private
//! `step` module): every particle sums gravity, its pairs' loads in ascending pair order and
//! its wall contacts in wall order, whoever computes them. No floating-point atomics, no reduction
//! whose order depends on scheduling. A stretch of steps between two neighbour rebuilds runs as
//! one job of a persistent thread team (one barrier per step); rebuilds use rayon.

use std::sync::OnceLock;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::contact::{hertz_energy, ContactHistory};
use crate::error::SimError;
use crate::history::{self, Histories};
use crate::kernel::{PairLoads, Precision, Ptr, View};
use crate::law::tangential_damping_ratio;
use crate::material::{ContactModel, MaterialTable, PairCoeff};
use crate::multigrid::MultiGrid;
use crate::particles::Particles;
use crate::profile::{self, Phase};
use crate::rebuild_rule::{CheckCells, RebuildRule};
use crate::step::{End, Job, Outcome, Plan, Stepper, WallHist};
use crate::team::Team;
use crate::verify;
use crate::wall::Wall;
use crate::wall_cand::WallCandidates;

/// Numerical parameters of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimParams {
    /// Time step, s.
    pub dt: f64,
    /// Gravity, m/s².
    pub gravity: DVec3,
    /// Verlet skin, m: lists are rebuilt when a particle moved more than skin/2 (the classic rule;
    /// see `rebuild_budget` for the relative one).
    pub skin: f64,
    /// Contact-model options.
    pub contact: ContactModel,
    /// Blow-up bound on particle speed, m/s.
    pub max_speed: f64,
    /// Particles below this z are removed (SPEC: −0.05 m), at the first neighbour rebuild after
    /// they fell below it (a free-falling grain triggers one within a few steps).
    pub remove_below_z: Option<f64>,
    /// Synchronized velocity Verlet (Vyas et al., Comput. Phys. Commun. 310, 109524,
    /// 2025; LAMMPS `synchronized_verlet`): the tangential kinematics use the half-step normal,
    /// matching the half-step velocities, and ξt is advanced in the half-step tangent plane before
    /// being rotated into the full-step one. Off (plain velocity Verlet, the integration of LIGGGHTS 3.8)
    /// by default; needed past a size ratio of about 3.
    #[serde(default)]
    pub synchronized_verlet: bool,
    /// Number type of the pair law: `Double` (default) or `Mixed` (the law in `f32`, geometry,
    /// state and sums in `f64`; see [`crate::kernel`]).
    #[serde(default)]
    pub precision: Precision,
    /// Rebuild budget B, m: grains moving with their neighbours may go (skin + B)/2 from their
    /// reference positions between two rebuilds instead of skin/2 (see [`crate::rebuild_rule`]).
    /// 0 (default): the classic rule, LIGGGHTS' `neigh_modify check yes`.
    #[serde(default)]
    pub rebuild_budget: f64,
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
            precision: Precision::Double,
            rebuild_budget: 0.0,
        }
    }

    /// The neighbour-list rebuild rule of these parameters.
    pub fn rebuild_rule(&self) -> RebuildRule {
        RebuildRule {
            skin: self.skin,
            budget: self.rebuild_budget,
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
        if !(self.rebuild_budget.is_finite() && self.rebuild_budget >= 0.0) {
            return Err(format!(
                "rebuild_budget must be ≥ 0, got {}",
                self.rebuild_budget
            ));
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

/// Fewest particles per member of the thread team.
const MIN_PER_MEMBER: usize = 512;

/// Buffers derived from the state; rebuilt after deserialisation.
#[derive(Default)]
struct Scratch {
    /// γt/γn per material pair (same indexing as `coeffs`).
    gt_ratio: Vec<f64>,
    /// Which particles may touch which wall before the next rebuild.
    walls: WallCandidates,
    /// The team's partition of particles and pairs, if current.
    plan: Option<Plan>,
    /// Boundary-pair loads (see `crate::step`).
    slots: Vec<PairLoads>,
    /// The thread team (not shared by clones).
    team: Option<Team>,
    /// Team size forced by tests.
    members: Option<usize>,
    /// The relative rebuild rule's cells over `x_ref`, made when first needed after a rebuild.
    check: OnceLock<CheckCells>,
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch {
            gt_ratio: self.gt_ratio.clone(),
            walls: self.walls.clone(),
            plan: None,
            slots: Vec::new(),
            team: None,
            members: self.members,
            check: OnceLock::new(),
        }
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scratch")
            .field("team", &self.team)
            .finish_non_exhaustive()
    }
}

/// A running simulation. All state (including contact histories and the neighbour list) is
/// serialised, so a bincode checkpoint resumes bit-identically.
///
/// A grain in free fall gains g·t of speed (velocity Verlet is exact under a constant force):
///
/// ```
/// use glam::DVec3;
/// use repose_dem::material::{Material, MaterialTable, PairProps};
/// use repose_dem::particles::Particles;
/// use repose_dem::sim::{Sim, SimParams};
///
/// let coke = Material { density: 2120.0, youngs_modulus: 5e6, poisson_ratio: 0.3 };
/// let pair = PairProps { restitution: 0.5, friction: 0.5, rolling_friction: 0.1, rolling_damping: 0.3 };
/// let mut grains = Particles::default();
/// // id 1, material 0, radius 2 mm, 2120 kg/m³, at rest 0.1 m up
/// grains.push(1, 0, 0.002, 2120.0, DVec3::new(0.0, 0.0, 0.1), DVec3::ZERO, DVec3::ZERO);
/// let params = SimParams::new(1e-5, 0.0004); // dt 10 µs, skin 0.4 mm, gravity −9.81 m/s² z
/// let mut sim = Sim::new(grains, Vec::new(), MaterialTable::single(coke, pair), params)?;
/// sim.run(1000)?; // 0.01 s
/// assert!((sim.time - 0.01).abs() < 1e-12);
/// let v = sim.particles.v[0];
/// assert!((v.z + 9.81 * 0.01).abs() < 1e-9, "{v}");
/// let z = sim.particles.x[0].z;
/// assert!((z - (0.1 - 0.5 * 9.81 * 0.01 * 0.01)).abs() < 1e-9, "{z}");
/// # Ok::<(), repose_dem::error::SimError>(())
/// ```
///
/// Two overlapping grains without gravity push each other apart, equally and oppositely:
///
/// ```
/// use glam::DVec3;
/// use repose_dem::material::{Material, MaterialTable, PairProps};
/// use repose_dem::particles::Particles;
/// use repose_dem::sim::{Sim, SimParams};
///
/// let coke = Material { density: 2120.0, youngs_modulus: 5e6, poisson_ratio: 0.3 };
/// let pair = PairProps { restitution: 0.5, friction: 0.5, rolling_friction: 0.1, rolling_damping: 0.3 };
/// let r = 0.002;
/// let mut grains = Particles::default();
/// // centres 2r − 20 µm apart along x: an overlap of 20 µm
/// for (id, x) in [(1, -(r - 1e-5)), (2, r - 1e-5)] {
///     grains.push(id, 0, r, 2120.0, DVec3::new(x, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO);
/// }
/// let mut params = SimParams::new(1e-5, 0.0004);
/// params.gravity = DVec3::ZERO;
/// let mut sim = Sim::new(grains, Vec::new(), MaterialTable::single(coke, pair), params)?;
/// assert_eq!(sim.contact_count(), 1);
/// sim.run(500)?;
/// let (a, b) = (sim.index_of(1).unwrap(), sim.index_of(2).unwrap());
/// let (xa, xb) = (sim.particles.x[a], sim.particles.x[b]);
/// let (va, vb) = (sim.particles.v[a], sim.particles.v[b]);
/// assert!(xb.x - xa.x > 2.0 * r, "still touching");
/// assert_eq!(sim.contact_count(), 0);
/// assert!(va.x < 0.0 && vb.x > 0.0, "{va} {vb}");
/// assert!((va + vb).length() < 1e-9 * vb.length(), "momentum {}", va + vb);
/// # Ok::<(), repose_dem::error::SimError>(())
/// ```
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
    pair_hist: Histories,
    /// One slot per (particle, wall), `stride()` per particle.
    wall_hist: Histories,
    x_ref: Vec<DVec3>,
    rebuilds: u64,
    #[serde(skip)]
    scratch: Scratch,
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
        let roll = params.contact.rolling.history().len();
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
            pair_hist: Histories::new(0, roll),
            wall_hist: Histories::new(n * stride, roll),
            x_ref: Vec::new(),
            rebuilds: 0,
            scratch: Scratch::default(),
        };
        sim.rebuild(false);
        sim.evaluate_forces();
        Ok(sim)
    }

    fn stride(&self) -> usize {
        self.walls.len().max(1)
    }

    /// Rebuild the neighbour list: optionally remove fallen grains, sort spatially, carry the pair
    /// histories over (see [`history::carry`]).
    fn rebuild(&mut self, remove: bool) {
        let stride = self.stride();
        let n0 = self.particles.len();
        // kept[k] = the index before this rebuild of the particle now at k (after removal)
        let mut kept: Option<Vec<u32>> = None;
        let t_removal = profile::time(Phase::Removal);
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
                self.wall_hist = self.wall_hist.permute_blocks(&perm, stride);
                kept = Some(perm);
            }
        }
        drop(t_removal);
        let t_sort = profile::time(Phase::Sort);
        // multi-level grid: one level (the single d_max + skin grid) unless the size ratio is ≥ 2
        let (x, r) = (&self.particles.x, &self.particles.radius);
        let grid = MultiGrid::fit(x, r, self.params.skin);
        let perm = grid.spatial_order(x, r, &self.particles.id);
        self.particles.permute(&perm);
        self.wall_hist = self.wall_hist.permute_blocks(&perm, stride);
        // index before the rebuild of the particle now at k
        let old_of: Vec<u32> = match &kept {
            Some(kp) => perm.iter().map(|&q| kp[q as usize]).collect(),
            None => perm,
        };
        drop(t_sort);
        let t_list = profile::time(Phase::NeighbourList);
        let pairs = grid.half_list(&self.particles.x, &self.particles.radius, self.params.skin);
        drop(t_list);
        let t_merge = profile::time(Phase::HistoryMerge);
        let parity = self.params.contact.rolling.history();
        if self.pair_hist.roll_stride != parity.len() {
            // the rolling model changed through the pub field: start its histories afresh
            self.pair_hist = Histories::new(self.pairs.len(), parity.len());
        }
        self.pair_hist = history::carry(&self.pairs, &self.pair_hist, &old_of, &pairs, parity);
        self.pairs = pairs;
        drop(t_merge);
        self.x_ref.clone_from(&self.particles.x);
        self.rebuilds += 1;
        let _t = profile::time(Phase::Scratch);
        self.rebuild_scratch();
    }

    fn rebuild_scratch(&mut self) {
        self.scratch.gt_ratio = self
            .coeffs
            .iter()
            .map(|c| tangential_damping_ratio(c.e_star, c.g_star))
            .collect();
        self.scratch.walls.invalidate();
        self.scratch.plan = None;
        self.scratch.check = OnceLock::new();
    }

    /// Make the team, its partition and the wall candidate lists current.
    fn prepare(&mut self) {
        // a small system runs on fewer members: below ~500 grains per member a step is too short
        // to pay for the hand-offs (the results are the same whatever the count)
        let members = self.scratch.members.unwrap_or_else(|| {
            rayon::current_num_threads()
                .min(self.particles.len() / MIN_PER_MEMBER)
                .max(1)
        });
        if self.scratch.team.as_ref().map(Team::size) != Some(members) {
            self.scratch.team = Some(Team::new(members));
            self.scratch.plan = None;
        }
        if self.scratch.gt_ratio.len() != self.coeffs.len() {
            self.rebuild_scratch();
        }
        if (self.scratch.check.get()).is_some_and(|c| c.rule != self.params.rebuild_rule()) {
            // the rule changed through the pub fields: its cells are made again
            self.scratch.check = OnceLock::new();
        }
        let half_skin = 0.5 * self.params.skin;
        let max_move = self.params.rebuild_rule().max_move();
        let n = self.particles.len();
        if !self
            .scratch
            .walls
            .is_current(&self.walls, n, half_skin, max_move)
        {
            let wh = &self.wall_hist;
            let stride = self.walls.len().max(1);
            self.scratch.walls.build(
                &self.walls,
                &self.x_ref,
                &self.particles.radius,
                |p, k| wh.touching[p * stride + k],
                half_skin,
                max_move,
            );
        }
        if self.scratch.plan.is_none() {
            let w = crate::step::work_weights(
                &self.pairs,
                &self.pair_hist.touching,
                self.particles.len(),
                |p| self.scratch.walls.count(p, &self.walls),
            );
            let plan = Plan::new(members, &w, &self.pairs);
            self.scratch.slots.clear();
            self.scratch.slots.resize(plan.slots, PairLoads::default());
            self.scratch.plan = Some(plan);
        }
    }

    /// Run `job` on the team (after [`Sim::prepare`]) with time step `dt` for the contact
    /// histories (0: evaluate without advancing them).
    fn region(&mut self, job: Job, dt: f64) -> Outcome {
        let t_prep = profile::time(Phase::Scratch);
        self.prepare();
        drop(t_prep);
        let stride = self.stride();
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
        let ph = &mut self.pair_hist;
        let wh = &mut self.wall_hist;
        let sc = &mut self.scratch;
        let stepper = Stepper {
            view: View {
                x: Ptr::new(x),
                v: Ptr::new(v),
                omega: Ptr::new(omega),
                radius,
                mass,
                inertia,
                material,
                pairs: &self.pairs,
                touching: Ptr::new(&mut ph.touching),
                xi: Ptr::new(&mut ph.xi),
                roll: Ptr::new(&mut ph.roll),
                roll_stride: ph.roll_stride,
                coeffs: &self.coeffs,
                gt_ratio: &sc.gt_ratio,
                n_mat: self.materials.materials.len(),
                model: self.params.contact,
                sync: self.params.synchronized_verlet,
                dt,
                precision: self.params.precision,
                isa: crate::kernel::selected(),
            },
            force: Ptr::new(force),
            torque: Ptr::new(torque),
            x_ref: &self.x_ref,
            walls: Ptr::new(&mut self.walls),
            wall_hist: WallHist {
                touching: Ptr::new(&mut wh.touching),
                xi: Ptr::new(&mut wh.xi),
                roll: Ptr::new(&mut wh.roll),
                roll_stride: wh.roll_stride,
                stride,
            },
            cand: &sc.walls,
            plan: sc.plan.as_ref().expect("a plan"),
            slots: Ptr::new(&mut sc.slots),
            gravity: self.params.gravity,
            max_speed: self.params.max_speed,
            rule: self.params.rebuild_rule(),
            check: &sc.check,
        };
        let t_steps = profile::time(Phase::Steps);
        let out = stepper.run(sc.team.as_ref().expect("a team"), job);
        drop(t_steps);
        for _ in 0..out.drifts {
            self.step_count += 1;
            self.time += self.params.dt;
        }
        out
    }

    /// Evaluate all forces and torques at the current state (contact histories not advanced),
    /// after particles, walls or the list changed.
    fn evaluate_forces(&mut self) {
        let job = Job {
            drift_first: false,
            forces: 1,
            kick: false,
        };
        self.region(job, 0.0);
    }

    /// One velocity-Verlet step (SPEC §3): half kick and drift (walls move too), neighbour rebuild
    /// if the rebuild rule asks for one ([`crate::rebuild_rule`]; grains below `remove_below_z`
    /// are removed then),
    /// forces, half kick, blow-up check.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.run(1)
    }

    /// Whether the derived state still matches the particles and walls (else [`Sim::resync`]).
    fn in_sync(&self) -> bool {
        let n = self.particles.len();
        self.x_ref.len() == n
            && self.wall_hist.len() == n * self.stride()
            && self.pair_hist.len() == self.pairs.len()
            && self.pair_hist.roll_stride == self.params.contact.rolling.history().len()
            && self.wall_hist.roll_stride == self.pair_hist.roll_stride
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
        let roll = self.params.contact.rolling.history().len();
        if self.x_ref.len() != n || self.pair_hist.len() != self.pairs.len() {
            self.pairs.clear();
            self.pair_hist = Histories::new(0, roll);
        }
        if self.wall_hist.len() != n * self.stride()
            || self.x_ref.len() != n
            || self.wall_hist.roll_stride != roll
        {
            self.wall_hist = Histories::new(n * self.stride(), roll);
        }
        self.rebuild(false);
        self.evaluate_forces();
        Ok(())
    }

    /// Run `n` steps, stopping at the first error. Between two neighbour rebuilds the steps run
    /// as one job of the thread team (`rayon::current_num_threads()` members). After an error
    /// (a blow-up) the state is not meant to be continued.
    pub fn run(&mut self, n: u64) -> Result<(), SimError> {
        if verify::enabled() {
            // one step at a time (the same bits as one run: see the relative rule's test), the
            // lists checked against the positions after each
            for _ in 0..n {
                self.run_steps(1)?;
                self.check_lists();
            }
            return Ok(());
        }
        self.run_steps(n)
    }

    /// [`Sim::run`] without the diagnostics.
    fn run_steps(&mut self, n: u64) -> Result<(), SimError> {
        if n == 0 {
            return Ok(());
        }
        if !self.in_sync() {
            self.resync()?;
        }
        let mut left = n;
        let mut drift_first = true;
        loop {
            let job = Job {
                drift_first,
                forces: left,
                kick: true,
            };
            let out = self.region(job, self.params.dt);
            left -= out.forces;
            match out.end {
                End::Done => return Ok(()),
                End::BlewUp(k) => return Err(self.blowup(k)),
                // fallen grains are removed at the next rebuild, not at once: a rebuild costs
                // several steps, and one per fallen grain made the run to rest rebuild every ~3
                End::Rebuild => self.rebuild(true),
                End::Walls => {}
            }
            drift_first = false;
        }
    }

    /// Diagnostics (`REPOSE_DEM_VERIFY_LISTS=1`, [`crate::verify`]): counts the touching pairs
    /// missing from the neighbour list and the touching (particle, active wall) contacts missing
    /// from the wall candidates at the current positions, adds them to the process-wide tallies
    /// and prints the first few misses. Brute force over a fresh list: about a millisecond per check.
    fn check_lists(&mut self) {
        if !self.in_sync() {
            return;
        }
        // the wall candidates the next force evaluation will use (made again after a rebuild,
        // as the next step would; the same lists, hence the same bits)
        self.prepare();
        let p = &self.particles;
        let grid = MultiGrid::fit(&p.x, &p.radius, 0.0);
        let touching = grid.half_list(&p.x, &p.radius, 0.0);
        let mut missed_pairs = 0u64;
        for key in &touching {
            if self.pairs.binary_search(key).is_err() {
                missed_pairs += 1;
                if verify::print_next_miss() {
                    let (i, j) = (key[0] as usize, key[1] as usize);
                    eprintln!(
                        "verify: step {}: touching pair ids {} {} not in the list (gap {:.3e} m)",
                        self.step_count,
                        p.id[i],
                        p.id[j],
                        (p.x[i] - p.x[j]).length() - p.radius[i] - p.radius[j]
                    );
                }
            }
        }
        let mut missed_walls = 0u64;
        let cand = &self.scratch.walls;
        for (k, w) in self.walls.iter().enumerate() {
            if !w.active {
                continue;
            }
            for i in 0..p.len() {
                if w.shape.contact(p.x[i], p.radius[i]).is_some() && !cand.may_touch(i, k) {
                    missed_walls += 1;
                    if verify::print_next_miss() {
                        eprintln!(
                            "verify: step {}: grain id {} touches wall {k} but is not a candidate",
                            self.step_count, p.id[i]
                        );
                    }
                }
            }
        }
        verify::record(touching.len() as u64, missed_pairs + missed_walls);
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
                self.wall_hist.reset(p * stride + k);
            }
        }
    }

    /// Set the velocity of wall `k`. Panics if `k` is out of range.
    pub fn set_wall_velocity(&mut self, k: usize, v: DVec3) {
        self.walls[k].velocity = v;
    }

    /// Number of touching contacts (pairs and particle–wall) at the last force evaluation.
    pub fn contact_count(&self) -> usize {
        let walls = if self.walls.is_empty() {
            0
        } else {
            self.wall_hist.touching_count()
        };
        self.pair_hist.touching_count() + walls
    }

    /// Number of pairs in the neighbour list (touching or within the skin).
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Neighbour-list builds so far (including the initial one).
    pub fn rebuild_count(&self) -> u64 {
        self.rebuilds
    }

    /// The history of pair (id `a`, id `b`) in the frame of `a`, if the pair is in the list.
    pub fn pair_history(&self, a: u64, b: u64) -> Option<ContactHistory> {
        let (i, j) = (self.index_of(a)? as u32, self.index_of(b)? as u32);
        let key = [i.min(j), i.max(j)];
        let k = self.pairs.binary_search(&key).ok()?;
        let h = &self.pair_hist;
        let flip = if i > j { -1.0 } else { 1.0 };
        let r = h.roll_of(k);
        let mk = if r.len() == 3 {
            DVec3::new(r[0], r[1], r[2]) * flip
        } else {
            DVec3::ZERO
        };
        Some(ContactHistory {
            xi: h.xi[k] * flip,
            mk,
            touching: h.touching[k],
        })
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

    /// The contact-model options in force.
    pub fn contact_model(&self) -> ContactModel {
        self.params.contact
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
            .filter_map(|p| {
                let (a, b) = (id[p[0] as usize], id[p[1] as usize]);
                let (a, b) = (a.min(b), a.max(b));
                let h = sim.pair_history(a, b).expect("a listed pair");
                h.touching.then_some(((a, b), h))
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
        assert!(sim.pair_hist.is_consistent());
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

    /// The moving, polydisperse bed of the team-size test: 700 grains of 3.6–6 mm in flight over
    /// a disc that rises through them, epsd rolling (a rolling history).
    fn flying_bed(budget: f64) -> Sim {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut p = Particles::default();
        for k in 0..700u64 {
            let c = DVec3::new((k % 9) as f64, (k / 9 % 9) as f64, (k / 81) as f64);
            let x = c * 0.0052 + DVec3::new(-0.02, -0.02, 0.003);
            let v = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.4 - DVec3::splat(0.2);
            p.push(
                k,
                0,
                rng.gen_range(0.0018..0.003),
                2120.0,
                x,
                v,
                DVec3::ZERO,
            );
        }
        let mut params = SimParams::new(2e-6, 2e-4);
        params.contact.rolling = crate::material::RollingModel::Epsd;
        params.rebuild_budget = budget;
        let mut sim = Sim::new(p, vec![disc(0.1)], coke(0.3), params).unwrap();
        sim.set_wall_velocity(0, DVec3::new(0.0, 0.0, 0.05));
        sim
    }

    #[test]
    fn any_team_size_gives_the_same_bits() {
        // boundary pairs between up to 5 members, a wall moving through the bed; under the
        // classic rule and the relative one, whose decisions must not depend on the team either
        for budget in [0.0, 1e-3] {
            let run = |members: usize| {
                let mut sim = flying_bed(budget);
                sim.scratch.members = Some(members);
                sim.scratch.team = None;
                sim.run(400).unwrap();
                assert!(sim.rebuild_count() > 3);
                assert_eq!(sim.scratch.team.as_ref().map(Team::size), Some(members));
                bincode::serialize(&sim).unwrap()
            };
            let one = run(1);
            for m in [2, 3, 5] {
                assert!(
                    run(m) == one,
                    "budget {budget}: {m} members differ from one"
                );
            }
        }
    }

    /// A lattice of 343 grains at rest (4 mm, 2 mm gaps, no gravity) and 30 grains of 4 mm
    /// falling at 2 m/s: `through` of them into the lattice's gaps (they hit its grains), the
    /// others 40 mm beside it, each alone.
    fn fallers(budget: f64, through: u64) -> Sim {
        let mut p = Particles::default();
        for k in 0..343u64 {
            let c = DVec3::new((k % 7) as f64, (k / 7 % 7) as f64, (k / 49) as f64);
            p.push(k, 0, 0.002, 2120.0, c * 0.006, DVec3::ZERO, DVec3::ZERO);
        }
        for k in 0..30u64 {
            let (i, j) = ((k % 6) as f64, (k / 6) as f64);
            let x = if k < through {
                DVec3::new(0.003 + 0.006 * i, 0.0035 + 0.006 * j, 0.04)
            } else {
                DVec3::new(0.08 + 0.012 * i, 0.012 * j, 0.04)
            };
            p.push(
                1000 + k,
                0,
                0.002,
                2120.0,
                x,
                DVec3::new(0.0, 0.0, -2.0),
                DVec3::ZERO,
            );
        }
        let mut params = SimParams::new(2e-6, 2e-4);
        params.gravity = DVec3::ZERO;
        params.rebuild_budget = budget;
        Sim::new(p, Vec::new(), coke(0.3), params).unwrap()
    }

    #[test]
    fn the_relative_rule_never_misses_a_contact_and_resumes_bit_identically() {
        // 10 grains fall into the lattice: every step, each touching pair must be in the list
        // (brute force over all pairs); and straight through against stopping halfway, saving,
        // loading and going on (the rule's cells are not saved: they are made again)
        let mut straight = fallers(1e-3, 10);
        let mut half = fallers(1e-3, 10);
        half.run(9000).unwrap();
        let mut resumed: Sim = bincode::deserialize(&bincode::serialize(&half).unwrap()).unwrap();
        resumed.run(9000).unwrap();
        let mut touched = 0;
        for _ in 0..18_000 {
            straight.run(1).unwrap();
            let p = &straight.particles;
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    if (p.x[i] - p.x[j]).length() < p.radius[i] + p.radius[j] {
                        touched += 1;
                        let key = [i as u32, j as u32];
                        assert!(
                            straight.pairs.binary_search(&key).is_ok(),
                            "step {}: touching pair {i},{j} not in the list",
                            straight.step_count
                        );
                    }
                }
            }
        }
        assert!(
            touched > 1000,
            "the fallers hardly hit the lattice: {touched}"
        );
        assert!(bincode::serialize(&resumed).unwrap() == bincode::serialize(&straight).unwrap());
    }

    #[test]
    fn the_list_check_finds_no_miss_in_a_sound_run_and_finds_a_dropped_pair() {
        // the diagnostics behind REPOSE_DEM_VERIFY_LISTS: silent while the rule holds, a miss
        // counted as soon as a touching pair is taken out of the list (counters are
        // process-wide: only this test adds to them, so their differences are this test's)
        let mut sim = fallers(1e-3, 10);
        let touching_pair = |sim: &Sim| {
            let p = &sim.particles;
            (0..sim.pairs.len()).find(|&k| {
                let [i, j] = sim.pairs[k].map(|q| q as usize);
                (p.x[i] - p.x[j]).length() < p.radius[i] + p.radius[j]
            })
        };
        let (c0, t0, m0) = verify::report();
        let mut steps = 0;
        let mut found = None;
        while steps < 18_000 && found.is_none() {
            sim.run(1).unwrap();
            sim.check_lists();
            steps += 1;
            if steps >= 3000 {
                found = touching_pair(&sim);
            }
        }
        let (c1, t1, m1) = verify::report();
        assert_eq!(c1 - c0, steps);
        assert!(t1 - t0 > 0, "the fallers never touched");
        assert_eq!(m1, m0, "misses in a sound run");
        let k = found.expect("a touching pair after 3000 steps");
        sim.pairs.remove(k);
        sim.pair_hist = Histories::new(sim.pairs.len(), sim.pair_hist.roll_stride);
        sim.check_lists();
        assert_eq!(verify::report().2 - m1, 1);
    }

    #[test]
    fn a_budget_changed_between_runs_gets_new_cells() {
        // the fallers are movers after 25 steps, within the budget for 150: the cells exist
        let mut sim = fallers(1e-3, 0);
        sim.run(60).unwrap();
        assert_eq!(sim.scratch.check.get().map(|c| c.rule.budget), Some(1e-3));
        sim.params.rebuild_budget = 2e-3;
        sim.run(1).unwrap();
        let budget = sim.scratch.check.get().map(|c| c.rule.budget);
        assert!(budget.is_none() || budget == Some(2e-3), "{budget:?}");
    }

    #[test]
    fn grains_falling_alone_need_fewer_rebuilds_under_the_relative_rule() {
        let count = |budget: f64| {
            let mut sim = fallers(budget, 0);
            sim.run(2000).unwrap();
            sim.rebuild_count()
        };
        let (classic, relative) = (count(0.0), count(1e-3));
        // 8 mm of fall: classic every 0.1 mm, relative every 0.7 mm
        assert!(classic > 70, "classic {classic}");
        assert!(
            relative > 5 && 4 * relative < classic,
            "relative {relative}, classic {classic}"
        );
    }
}
