//! The simulated cylinder-lift test (SPEC §4) as a resumable state machine:
//! Fill → Settle → Lift → RunToRest → Done, with the report of the heap.
//!
//! [`Scenario::new`] fills the cylinder (random non-overlapping column, seeded); [`Scenario::advance`]
//! steps the simulation in chunks of `numerics.check_interval_s`. After every chunk the phase
//! criteria are checked and the observer is called with the whole scenario, so it can report
//! progress, write ParaView snapshots or checkpoints, measure the heap, or stop the run. Phase
//! changes happen only at chunk boundaries and the whole state (phase, counters, `Sim`) is
//! serialisable, so a checkpoint taken in the observer resumes to the same heap, bit for bit.
use crate::case::{Case, LiftMode};
use crate::error::SimError;
use crate::fill::{self, Amount, Column};
use crate::material::{ContactModel, Material, MaterialTable, PairProps};
use crate::particles::Particles;
use crate::rest::{self, Verdict};
use crate::sim::{Sim, SimParams};
use crate::wall::{Wall, WallShape};
use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Index of the plate in `Sim::walls`.
pub const PLATE: usize = 0;
/// Index of the cylinder in `Sim::walls`.
pub const CYLINDER: usize = 1;
/// Solid fraction of the loose poured column (sets its height before settling).
pub const COLUMN_SOLID_FRACTION: f64 = 0.3;
/// Quantile of grain tops taken as the settled fill height (robust against a few loose grains).
pub const FILL_HEIGHT_QUANTILE: f64 = 0.99;

/// Phase of the test.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Grains settle in the cylinder under gravity.
    Settle,
    /// The cylinder moves up (lift mode "speed").
    Lift,
    /// The heap collapses and comes to rest.
    RunToRest,
    /// Finished; see [`Scenario::report`].
    Done,
}

impl Phase {
    /// Lower-case name for progress lines and run.json.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Settle => "settle",
            Phase::Lift => "lift",
            Phase::RunToRest => "run-to-rest",
            Phase::Done => "done",
        }
    }
}

/// What the observer wants after a chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Keep going.
    Continue,
    /// Return from [`Scenario::advance`] now (the state stays consistent and resumable).
    Stop,
}

/// How [`Scenario::advance`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The test is complete.
    Done,
    /// The observer asked to stop.
    Stopped,
}

/// Record of one finished (or current) phase.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PhaseRecord {
    /// The phase.
    pub phase: Phase,
    /// Simulated time at its start, s.
    pub start_s: f64,
    /// Simulated time at its end, s (NaN-free: equals start until finished).
    pub end_s: f64,
    /// Steps taken in it.
    pub steps: u64,
    /// Wall-clock time spent in it, s (summed over resumed runs).
    pub wall_s: f64,
    /// Settle / run-to-rest: whether the rest criterion was met (false: stopped at max time).
    pub reached_rest: bool,
}

/// The settled bed before the lift.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FillReport {
    /// Grains filled in.
    pub particles: usize,
    /// Top of the loose poured column, m.
    pub column_top_m: f64,
    /// Settled fill height: the 99 % quantile of grain tops z + r, m.
    pub fill_height_m: f64,
    /// Highest grain top, m.
    pub fill_top_m: f64,
    /// Grains that ended above the rim of the real cylinder (would overflow it).
    pub above_rim: usize,
    /// Cylinder height (rim), m.
    pub rim_m: f64,
}

impl FillReport {
    /// The report of a settled bed of `particles` grains whose tops (z + r) are `tops`, poured
    /// from a column up to `column_top_m`, in a cylinder whose rim is at `rim_m` (also for a bed
    /// another code settled).
    pub fn from_tops(particles: usize, column_top_m: f64, tops: &[f64], rim_m: f64) -> FillReport {
        FillReport {
            particles,
            column_top_m,
            fill_height_m: fill::bed_height(tops, FILL_HEIGHT_QUANTILE).unwrap_or(0.0),
            fill_top_m: fill::bed_height(tops, 1.0).unwrap_or(0.0),
            above_rim: tops.iter().filter(|&&t| t > rim_m).count(),
            rim_m,
        }
    }

    /// A warning when the bed settled above the cylinder rim, else `None`.
    pub fn warning(&self) -> Option<String> {
        (self.fill_height_m > self.rim_m).then(|| {
            format!(
                "the settled bed is {:.1} mm high, above the cylinder rim at {:.1} mm ({} grains above the rim): a real cylinder would overflow; use fewer grains or a smaller fill height",
                self.fill_height_m * 1e3,
                self.rim_m * 1e3,
                self.above_rim
            )
        })
    }
}

/// The result of the test.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct HeapReport {
    /// Grains filled in.
    pub particles_initial: usize,
    /// Grains left on the plate (the heap).
    pub particles_on_plate: usize,
    /// Grains not on the plate (removed below the plate or still falling), = initial − on plate.
    pub fell_off: usize,
    /// Of those, grains removed below `numerics.remove_below_z`.
    pub removed: u64,
    /// Heap height: highest grain top on the plate, mm.
    pub heap_height_mm: f64,
    /// Mean grain speed on the plate at the end, m/s.
    pub mean_speed_m_s: f64,
    /// Translational kinetic energy per grain on the plate at the end, J.
    pub ke_per_particle_j: f64,
}

/// Errors of the scenario.
#[derive(thiserror::Error, Debug)]
pub enum ScenarioError {
    /// The simulation could not be built or blew up.
    #[error("{phase} phase, t = {time:.6} s: {error}")]
    Sim {
        /// Phase name.
        phase: &'static str,
        /// Simulated time, s.
        time: f64,
        /// The engine's error (names step and particle).
        error: SimError,
    },
}

/// The whole resumable state of a simulated test.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct Scenario {
    /// The resolved case (stored as its TOML text: the case uses serde features bincode lacks).
    #[serde(with = "case_as_toml")]
    pub case: Case,
    /// The simulation.
    pub sim: Sim,
    /// Current phase.
    pub phase: Phase,
    /// Grains filled in.
    pub particles_initial: usize,
    /// Consecutive checks with the kinetic energy below the current phase's threshold.
    pub calm_checks: u64,
    /// One record per phase entered so far (the last one is the current one).
    pub phases: Vec<PhaseRecord>,
    /// The fill, once settled.
    pub fill: Option<FillReport>,
    /// Top of the poured column, m.
    pub column_top_m: f64,
}

/// (De)serialises a [`Case`] as its resolved TOML text.
mod case_as_toml {
    use crate::case::Case;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(case: &Case, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&case.to_toml())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Case, D::Error> {
        let text = String::deserialize(d)?;
        Case::from_toml_str(&text, "case stored in the checkpoint", &[], false)
            .map_err(D::Error::custom)
    }
}

/// Builds the material table: 0 = grains, 1 = walls (same bulk material, own pair properties).
pub fn materials(case: &Case) -> MaterialTable {
    let m = Material {
        density: case.material.density,
        youngs_modulus: case.material.youngs_modulus,
        poisson_ratio: case.material.poisson_ratio,
    };
    let gg = PairProps {
        restitution: case.contact.restitution,
        friction: case.friction.mu_s,
        rolling_friction: case.friction.mu_r,
        rolling_damping: case.contact.eta_r,
    };
    let gw = PairProps {
        restitution: case.wall_restitution(),
        friction: case.wall_mu_s(),
        rolling_friction: case.wall_mu_r(),
        rolling_damping: case.contact.eta_r,
    };
    MaterialTable {
        materials: vec![m.clone(), m],
        pairs: vec![gg, gw, gw, gw],
    }
}

/// The plate (wall [`PLATE`]) and the cylinder (wall [`CYLINDER`]) of the case. The cylinder
/// reaches at least `top`: it is extended upward while filling so the poured column stays inside.
pub fn apparatus_walls(case: &Case, top: f64) -> Vec<Wall> {
    let g = &case.geometry;
    vec![
        Wall {
            shape: WallShape::Disc {
                center: DVec3::ZERO,
                radius: 0.5 * g.plate_diameter,
            },
            material: 1,
            velocity: DVec3::ZERO,
            active: true,
        },
        Wall {
            shape: WallShape::Cylinder {
                center_xy: [0.0, 0.0],
                radius: 0.5 * g.cylinder_diameter,
                z_min: 0.0,
                z_max: g.cylinder_height.max(top),
            },
            material: 1,
            velocity: DVec3::ZERO,
            active: true,
        },
    ]
}

/// The engine's parameters for a case.
pub fn sim_params(case: &Case) -> SimParams {
    SimParams {
        dt: case.dt(),
        gravity: DVec3::new(0.0, 0.0, -9.81),
        skin: case.skin(),
        contact: ContactModel {
            rolling: case.contact.rolling,
            cdt_normalise: case.contact.cdt_normalise,
            limit_force: case.contact.limit_force,
        },
        max_speed: case.numerics.max_speed,
        remove_below_z: Some(case.numerics.remove_below_z),
        synchronized_verlet: case.numerics.synchronized_verlet,
        precision: case.numerics.precision,
        rebuild_budget: case.numerics.rebuild_budget * case.particles.size.d_min(),
    }
}

/// Draws and places the grains of a case (deterministic in `numerics.seed`).
pub fn fill_particles(case: &Case) -> Vec<fill::Placed> {
    let mut rng = ChaCha8Rng::seed_from_u64(case.numerics.seed);
    let rc = 0.5 * case.geometry.cylinder_diameter;
    let amount = match (case.particles.count, case.particles.fill_height) {
        (_, Some(h)) => {
            Amount::SolidVolume(fill::solid_volume(rc, h, case.particles.solid_fraction))
        }
        (Some(n), None) => Amount::Count(n),
        (None, None) => Amount::Count(crate::case::DEFAULT_COUNT),
    };
    let d = fill::draw_diameters(&case.particles.size, amount, &mut rng);
    let column = Column {
        radius: rc,
        z0: 0.0,
        solid_fraction: COLUMN_SOLID_FRACTION,
        gap: 0.01,
    };
    fill::place(&d, &column, &mut rng)
}

impl Scenario {
    /// Fills the cylinder and builds the simulation (phase Settle).
    pub fn new(case: Case) -> Result<Scenario, ScenarioError> {
        let placed = fill_particles(&case);
        let mut particles = Particles::default();
        for (k, p) in placed.iter().enumerate() {
            particles.push(
                k as u64 + 1,
                0,
                p.r,
                case.material.density,
                p.x,
                DVec3::ZERO,
                DVec3::ZERO,
            );
        }
        let column_top = placed.iter().map(|p| p.x.z + p.r).fold(0.0, f64::max);
        let d_max = case.particles.size.d_max();
        Scenario::from_particles(
            case,
            particles,
            column_top,
            column_top + d_max,
            Phase::Settle,
        )
        .map_err(|error| ScenarioError::Sim {
            phase: "fill",
            time: 0.0,
            error,
        })
    }

    /// A scenario of `particles` in the apparatus of `case`, entering `phase` at t = 0: the walls
    /// of [`apparatus_walls`] with the cylinder reaching at least `wall_top`, all of them at rest
    /// and active (the caller sets them for the phase), `column_top` as the top of the poured
    /// column, no fill report yet.
    pub fn from_particles(
        case: Case,
        particles: Particles,
        column_top: f64,
        wall_top: f64,
        phase: Phase,
    ) -> Result<Scenario, SimError> {
        let particles_initial = particles.len();
        let walls = apparatus_walls(&case, wall_top);
        let sim = Sim::new(particles, walls, materials(&case), sim_params(&case))?;
        Ok(Scenario {
            particles_initial,
            case,
            sim,
            phase,
            calm_checks: 0,
            phases: vec![PhaseRecord {
                phase,
                start_s: 0.0,
                end_s: 0.0,
                steps: 0,
                wall_s: 0.0,
                reached_rest: false,
            }],
            fill: None,
            column_top_m: column_top,
        })
    }

    /// Steps per chunk (one check interval).
    pub fn chunk_steps(&self) -> u64 {
        ((self.case.numerics.check_interval_s / self.sim.params.dt).round() as u64).max(1)
    }

    /// The rest criterion's measure: the mean translational kinetic energy per grain, J, of all
    /// grains while settling and lifting, and of the grains on the plate (the heap) from the run
    /// to rest on, so that grains falling past the rim do not hold it up; 0 without such grains.
    /// Rotation is left out: spin about a contact normal is resisted by neither rolling model, so
    /// a grain twisting in place on a still heap would hold the criterion up. The exported
    /// LIGGGHTS deck computes the same quantity (`liggghts::KE_ALL`, `liggghts::KE_PLATE`).
    pub fn ke_per_particle(&self) -> f64 {
        let p = &self.sim.particles;
        let heap_only = matches!(self.phase, Phase::RunToRest | Phase::Done);
        let (mut sum, mut n) = (0.0, 0usize);
        for k in 0..p.len() {
            if heap_only && !self.on_plate(k) {
                continue;
            }
            sum += 0.5 * p.mass[k] * p.v[k].length_squared();
            n += 1;
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f64
        }
    }

    /// Upper bound of the simulated time at which the test ends, s (for an ETA).
    pub fn time_budget(&self) -> f64 {
        let c = &self.case;
        let lift = match c.lift.mode {
            LiftMode::Instant => 0.0,
            LiftMode::Speed => (self.column_top_m + c.lift.clearance) / c.lift.speed,
        };
        let settle_end = match self
            .phases
            .iter()
            .find(|p| p.phase == Phase::Settle && self.phase != Phase::Settle)
        {
            Some(p) => p.end_s,
            None => c.settle().max_s,
        };
        let lift_end = match self
            .phases
            .iter()
            .find(|p| p.phase == Phase::Lift && self.phase == Phase::RunToRest)
        {
            Some(p) => p.end_s,
            None => settle_end + lift,
        };
        lift_end + c.rest().max_s
    }

    /// Runs until the test is done or the observer returns [`Control::Stop`].
    pub fn advance<F: FnMut(&Scenario) -> Control>(
        &mut self,
        mut observer: F,
    ) -> Result<Outcome, ScenarioError> {
        while self.phase != Phase::Done {
            let started = std::time::Instant::now();
            let n = self.chunk_steps();
            let result = self.sim.run(n);
            let rec = self.phases.last_mut().expect("a phase record");
            rec.wall_s += started.elapsed().as_secs_f64();
            if let Err(error) = result {
                return Err(ScenarioError::Sim {
                    phase: self.phase.name(),
                    time: self.sim.time,
                    error,
                });
            }
            self.check();
            if observer(self) == Control::Stop && self.phase != Phase::Done {
                return Ok(Outcome::Stopped);
            }
        }
        Ok(Outcome::Done)
    }

    /// Checks the current phase's criteria and changes phase when they are met.
    fn check(&mut self) {
        let t = self.sim.time;
        let start = self.phases.last().map_or(0.0, |p| p.start_s);
        let elapsed = t - start;
        let ke = self.ke_per_particle();
        let check = self.case.numerics.check_interval_s;
        match self.phase {
            Phase::Settle | Phase::RunToRest => {
                let crit = if self.phase == Phase::Settle {
                    self.case.settle()
                } else {
                    self.case.rest()
                };
                let ke_may_end = self.phase == Phase::Settle || self.case.rest.stop_on.on_ke();
                let (calm_checks, verdict) = rest::check(
                    &crit,
                    ke,
                    self.calm_checks,
                    elapsed,
                    check,
                    self.sim.params.dt,
                    ke_may_end,
                );
                self.calm_checks = calm_checks;
                if verdict != Verdict::Continue {
                    self.finish_phase(verdict == Verdict::AtRest);
                    if self.phase == Phase::Settle {
                        self.fill = Some(self.fill_report());
                        self.start_lift();
                    } else {
                        self.enter(Phase::Done);
                    }
                }
            }
            Phase::Lift => {
                let top = self
                    .sim
                    .particles
                    .x
                    .iter()
                    .zip(&self.sim.particles.radius)
                    .map(|(x, r)| x.z + r)
                    .fold(0.0, f64::max);
                if let WallShape::Cylinder { z_min, .. } = self.sim.walls[CYLINDER].shape {
                    if z_min >= top + self.case.lift.clearance
                        || z_min >= self.column_top_m + self.case.lift.clearance
                    {
                        self.sim.set_wall_velocity(CYLINDER, DVec3::ZERO);
                        self.sim.set_wall_active(CYLINDER, false);
                        self.finish_phase(true);
                        self.enter(Phase::RunToRest);
                    }
                }
            }
            Phase::Done => {}
        }
    }

    /// Ends the run to rest now as having reached rest (for a stop rule decided by the
    /// observer, e.g. settled angles): the phase record is closed with `reached_rest = true` and
    /// the phase becomes Done. Returns false (and changes nothing) in any other phase.
    pub fn end_run_to_rest(&mut self) -> bool {
        if self.phase != Phase::RunToRest {
            return false;
        }
        self.finish_phase(true);
        self.enter(Phase::Done);
        true
    }

    /// Simulated time since the run to rest began, s (None before it).
    pub fn time_in_run_to_rest(&self) -> Option<f64> {
        self.phases
            .iter()
            .find(|p| p.phase == Phase::RunToRest)
            .map(|p| self.sim.time - p.start_s)
    }

    fn start_lift(&mut self) {
        match self.case.lift.mode {
            LiftMode::Instant => {
                self.sim.set_wall_active(CYLINDER, false);
                self.enter(Phase::RunToRest);
            }
            LiftMode::Speed => {
                self.sim
                    .set_wall_velocity(CYLINDER, DVec3::new(0.0, 0.0, self.case.lift.speed));
                self.enter(Phase::Lift);
            }
        }
    }

    fn finish_phase(&mut self, reached_rest: bool) {
        let (t, steps) = (self.sim.time, self.sim.step_count);
        let start_steps: u64 = self.phases[..self.phases.len() - 1]
            .iter()
            .map(|p| p.steps)
            .sum();
        let rec = self.phases.last_mut().expect("a phase record");
        rec.end_s = t;
        rec.steps = steps - start_steps;
        rec.reached_rest = reached_rest;
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.calm_checks = 0;
        let t = self.sim.time;
        if phase != Phase::Done {
            self.phases.push(PhaseRecord {
                phase,
                start_s: t,
                end_s: t,
                steps: 0,
                wall_s: 0.0,
                reached_rest: false,
            });
        }
    }

    /// The settled bed now.
    pub fn fill_report(&self) -> FillReport {
        let p = &self.sim.particles;
        let tops: Vec<f64> = p.x.iter().zip(&p.radius).map(|(x, r)| x.z + r).collect();
        FillReport::from_tops(
            self.particles_initial,
            self.column_top_m,
            &tops,
            self.case.geometry.cylinder_height,
        )
    }

    /// Whether particle `k` (index into `sim.particles`) is on the plate: centre above the plate
    /// top and within the plate radius plus its own radius.
    pub fn on_plate(&self, k: usize) -> bool {
        let p = &self.sim.particles;
        let x = p.x[k];
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        x.z > 0.0 && rho < 0.5 * self.case.geometry.plate_diameter + p.radius[k]
    }

    /// The heap now (meaningful once done).
    pub fn report(&self) -> HeapReport {
        let p = &self.sim.particles;
        let on: Vec<usize> = (0..p.len()).filter(|&k| self.on_plate(k)).collect();
        let height = on
            .iter()
            .map(|&k| p.x[k].z + p.radius[k])
            .fold(0.0, f64::max);
        let mean_speed = if on.is_empty() {
            0.0
        } else {
            on.iter().map(|&k| p.v[k].length()).sum::<f64>() / on.len() as f64
        };
        HeapReport {
            particles_initial: self.particles_initial,
            particles_on_plate: on.len(),
            fell_off: self.particles_initial - on.len(),
            removed: self.sim.removed,
            heap_height_mm: height * 1e3,
            mean_speed_m_s: mean_speed,
            ke_per_particle_j: self.ke_per_particle(),
        }
    }

    /// The grains on the plate as (centre, radius), in particle order (for rendering the heap
    /// during or after the run).
    pub fn heap_spheres(&self) -> Vec<(DVec3, f64)> {
        let p = &self.sim.particles;
        (0..p.len())
            .filter(|&k| self.on_plate(k))
            .map(|k| (p.x[k], p.radius[k]))
            .collect()
    }

    /// The grains on the plate as dump atoms (type = material + 1), sorted by id.
    pub fn heap_atoms(&self) -> Vec<crate::dump::DumpAtom> {
        crate::dump::atoms_of(&self.sim.particles, |k| self.on_plate(k))
    }
}

/// Checks of a state read back from a checkpoint. The checkpoint's checksum already refuses
/// damaged files; these catch a state that decodes but could not have been saved by a run (so
/// that resuming never panics deep inside the engine).
impl Scenario {
    /// `Err(what is wrong)` when the restored state is inconsistent.
    pub fn check_restored(&self) -> Result<(), String> {
        let last = self
            .phases
            .last()
            .ok_or("no phase record (a run always has at least the settle phase)")?;
        let current_ok = last.phase == self.phase || self.phase == Phase::Done;
        if !current_ok {
            return Err(format!(
                "the current phase is {} but the last phase record is {}",
                self.phase.name(),
                last.phase.name()
            ));
        }
        let p = &self.sim.particles;
        let n = p.len();
        let lengths = [
            p.material.len(),
            p.radius.len(),
            p.mass.len(),
            p.inertia.len(),
            p.x.len(),
            p.v.len(),
            p.omega.len(),
            p.force.len(),
            p.torque.len(),
        ];
        if lengths.iter().any(|&l| l != n) {
            return Err(format!(
                "particle arrays of different lengths ({n} ids, {lengths:?})"
            ));
        }
        if n > self.particles_initial {
            return Err(format!(
                "{n} particles but only {} were filled in",
                self.particles_initial
            ));
        }
        let n_mat = self.sim.materials.materials.len();
        if let Some(&m) = p.material.iter().find(|&&m| m as usize >= n_mat) {
            return Err(format!("material index {m} but {n_mat} materials"));
        }
        let finite = |v: &DVec3| v.is_finite();
        if !(p.x.iter().all(finite) && p.v.iter().all(finite) && p.omega.iter().all(finite)) {
            return Err("a non-finite particle position or velocity".into());
        }
        let dt = self.sim.params.dt;
        if !(dt > 0.0 && dt.is_finite() && self.sim.time.is_finite() && self.sim.time >= 0.0) {
            return Err(format!("time step {dt} s or time {} s", self.sim.time));
        }
        Ok(())
    }
}
