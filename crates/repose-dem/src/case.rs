//! The case file of a simulated cylinder-lift test (TOML), with every parameter documented and
//! defaulted from SPEC.md §1–4. All quantities are SI (m, s, kg, Pa, J).
//!
//! Loading: [`Case::load`] reads the file, applies `--set key=value` overrides (dotted keys on the
//! TOML table), deserialises (unknown keys are errors), resolves defaults that depend on other
//! values (the time step, wall friction) and validates every value against its allowed range.
//! [`Case::to_toml`] writes the fully resolved case, which reloads to an identical `Case`.
use crate::psd::SizeDistribution;
use crate::rolling::RollingModel;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod validate;

/// A problem with a case file; every variant names the file (or the `--set` argument).
#[derive(thiserror::Error, Debug)]
pub enum CaseError {
    /// The file could not be read.
    #[error("{}: cannot read the case file: {error}", path.display())]
    Io {
        /// The case file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// Malformed TOML or an unknown / mistyped key (line and column when known).
    #[error("{origin}: {message}")]
    Parse {
        /// File name (the message starts with "line L, column C:" when the parser located the problem).
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// A `--set key=value` argument that cannot be applied.
    #[error("--set {arg}: {message}")]
    Set {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{origin}: `{key}` {message}")]
    Invalid {
        /// The case file (or "case").
        origin: String,
        /// Dotted key, e.g. `friction.mu_s`.
        key: String,
        /// The value and the allowed range.
        message: String,
    },
}

/// How the cylinder is removed (SPEC §4 step 2).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LiftMode {
    /// The cylinder wall disappears at once (default).
    Instant,
    /// The cylinder moves up at `lift.speed` until its lower edge clears the bed.
    Speed,
}

/// Grain material (also the walls' material). `[material]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialCase {
    /// True density, kg/m³. Default 2120 (petroleum coke). Range [1, 1e5].
    pub density: f64,
    /// Young's modulus (effective, reduced for DEM), Pa. Default 5·10⁶. Range [1, 1e13].
    pub youngs_modulus: f64,
    /// Poisson's ratio. Default 0.3. Range [0, 0.5).
    pub poisson_ratio: f64,
}

impl Default for MaterialCase {
    fn default() -> Self {
        MaterialCase {
            density: 2120.0,
            youngs_modulus: 5.0e6,
            poisson_ratio: 0.3,
        }
    }
}

/// Contact model options. `[contact]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactCase {
    /// Coefficient of restitution e (grain–grain). Default 0.1. Range (0, 1].
    pub restitution: f64,
    /// Rolling-resistance model: "cdt" (default, as the source article), "epsd" or "none".
    pub rolling: RollingModel,
    /// What the cdt torque direction is divided by: "full" (default, SPEC §2 and LIGGGHTS 3.8:
    /// |ωᵢ − ωⱼ|, twist included, so a contact that also twists resists rolling less) or
    /// "rolling-only" (|ωr|, the rolling part of ωᵢ − ωⱼ; SPEC's former default, no LIGGGHTS
    /// equivalent, so it cannot be exported).
    pub cdt_normalise: crate::material::CdtNormalise,
    /// Viscous rolling damping ratio ηr of the epsd model. Default 0.3. Range ≥ 0.
    pub eta_r: f64,
    /// Clamp the normal force to be non-attractive (LIGGGHTS `limitForce on`). Default false.
    pub limit_force: bool,
}

impl Default for ContactCase {
    fn default() -> Self {
        ContactCase {
            restitution: 0.1,
            rolling: RollingModel::Cdt,
            cdt_normalise: crate::material::CdtNormalise::Full,
            eta_r: 0.3,
            limit_force: false,
        }
    }
}

/// Grain–grain friction. `[friction]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionCase {
    /// Sliding friction coefficient μs. Default 0.6. Range ≥ 0.
    pub mu_s: f64,
    /// Rolling friction coefficient μr (scaled by R*, as LIGGGHTS). Default 0.3. Range ≥ 0.
    pub mu_r: f64,
}

impl Default for FrictionCase {
    fn default() -> Self {
        FrictionCase {
            mu_s: 0.6,
            mu_r: 0.3,
        }
    }
}

/// Grain–wall (plate and cylinder) contact; each value defaults to the grain–grain one. `[walls]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct WallsCase {
    /// Grain–wall sliding friction. Default: `friction.mu_s`. Range ≥ 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu_s: Option<f64>,
    /// Grain–wall rolling friction. Default: `friction.mu_r`. Range ≥ 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu_r: Option<f64>,
    /// Grain–wall restitution. Default: `contact.restitution`. Range (0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
}

/// The apparatus. `[geometry]` The plate top is z = 0, the axis is x = y = 0.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// Plate diameter D, m. Default 0.120. Range ≥ cylinder_diameter.
    pub plate_diameter: f64,
    /// Cylinder inner diameter, m. Default 0.100. Range > 0.
    pub cylinder_diameter: f64,
    /// Cylinder height, m. Default 0.100. Range > 0.
    pub cylinder_height: f64,
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            plate_diameter: 0.120,
            cylinder_diameter: 0.100,
            cylinder_height: 0.100,
        }
    }
}

/// The grains. `[particles]` Give `count` or `fill_height`, not both (default count 12315).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesCase {
    /// Number of grains to fill in. Default 12315 when `fill_height` is not given. Range ≥ 1.
    /// A whole number, also when written as `1e5`.
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "whole_number"
    )]
    pub count: Option<usize>,
    /// Alternatively: target fill height, m; grains are drawn until their volume reaches
    /// `solid_fraction` × the cylinder volume up to this height. Range > 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fill_height: Option<f64>,
    /// Bulk solid fraction assumed to turn `fill_height` into a grain volume. Default 0.6.
    /// Range (0, 0.74].
    pub solid_fraction: f64,
    /// Size distribution (`[particles.size]`, `kind` = "constant" | "uniform" | "sieve").
    /// Default constant d = 0.004 m.
    pub size: SizeDistribution,
}

impl Default for ParticlesCase {
    fn default() -> Self {
        ParticlesCase {
            count: None,
            fill_height: None,
            solid_fraction: 0.6,
            size: SizeDistribution::default(),
        }
    }
}

/// A count given as an integer or as a float with no fraction (`1e5`, as people write big counts).
fn whole_number<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
    struct Whole;
    impl serde::de::Visitor<'_> for Whole {
        type Value = usize;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a whole number of grains (e.g. 12315 or 1e5)")
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<usize, E> {
            usize::try_from(v).map_err(|_| E::custom(format!("{v} grains is too many")))
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<usize, E> {
            usize::try_from(v).map_err(|_| E::custom(format!("{v} is not a number of grains")))
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<usize, E> {
            if v.fract() == 0.0 && (0.0..=9.0e15).contains(&v) {
                Ok(v as usize)
            } else {
                Err(E::custom(format!("{v} is not a whole number of grains")))
            }
        }
    }
    d.deserialize_any(Whole).map(Some)
}

/// Numerical parameters. `[numerics]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    /// Time step, s. Default `dt_fraction` × the Rayleigh time of the smallest grain.
    /// Range (0, 0.5 T_R] unless `force = true`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Default time step as a fraction of the Rayleigh time. Default 0.15. Range (0, 0.5].
    pub dt_fraction: f64,
    /// Accept a time step above 0.5 T_R (also `repose simulate --force`). Default false.
    pub force: bool,
    /// Verlet skin of the neighbour list, as a fraction of the smallest grain diameter (the
    /// small grains dominate the pair count of a wide size distribution). Default 0.1. Range (0, 1].
    pub skin: f64,
    /// Rebuild budget, as a fraction of the smallest grain diameter: grains moving together with
    /// their neighbours (a falling stream, a sliding layer) may go (skin + budget)/2 from where the
    /// neighbour list was built, instead of skin/2, before it is rebuilt; a grain that moved more
    /// than skin/2 still triggers one as soon as its displacement differs from a neighbour's by
    /// the skin. The same contacts (the rule is exact: see `repose_dem::rebuild_rule`), fewer
    /// rebuilds where grains move together, hardly fewer in mass flow; the heap differs from the
    /// classic rule's in the round-off only. Default 0 (the classic rule, as LIGGGHTS'
    /// `neigh_modify check yes`). Range [0, 4].
    pub rebuild_budget: f64,
    /// Blow-up bound: a grain faster than this stops the run with an error, m/s. Default 10.
    /// Range > 0.
    pub max_speed: f64,
    /// Grains below this height are removed and counted as fallen off, m. Default -0.05.
    /// Range < 0.
    pub remove_below_z: f64,
    /// Interval at which the rest criteria are checked and the observer is called, s of
    /// simulated time. Default 0.01. Range ≥ dt.
    pub check_interval_s: f64,
    /// Seed of the random fill (ChaCha8). Default 1.
    pub seed: u64,
    /// Synchronized velocity Verlet (Vyas et al., Comput. Phys. Commun. 310, 109524, 2025;
    /// LAMMPS `synchronized_verlet`): the tangential kinematics use the half-step normal, which
    /// removes the time-step error plain velocity Verlet makes with static friction once the size
    /// ratio exceeds about 3. Default false (plain velocity Verlet, as LIGGGHTS 3.8); turn it on
    /// for wide size distributions.
    pub synchronized_verlet: bool,
    /// Number type of the pair contact law: "double" (default; everything in f64, results
    /// bit-identical on every CPU and thread count) or "mixed" (the law in f32 lanes, twice as
    /// many per SIMD register; positions, velocities, contact histories and force sums stay f64).
    pub precision: crate::kernel::Precision,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            dt: None,
            dt_fraction: crate::timestep::DEFAULT_DT_FRACTION,
            force: false,
            skin: 0.1,
            rebuild_budget: 0.0,
            max_speed: 10.0,
            remove_below_z: -0.05,
            check_interval_s: 0.01,
            seed: 1,
            synchronized_verlet: false,
            precision: crate::kernel::Precision::Double,
        }
    }
}

/// A kinetic-energy rest criterion: the mean translational kinetic energy per grain
/// must stay below `ke` for `hold_s`, after at least `min_s`, within at most `max_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct RestCriterion {
    /// Kinetic-energy threshold per grain, J.
    pub ke: f64,
    /// Minimum duration of the phase, s.
    pub min_s: f64,
    /// Maximum duration of the phase (it ends even if not at rest), s.
    pub max_s: f64,
    /// How long the kinetic energy must stay below `ke`, s.
    pub hold_s: f64,
}

macro_rules! criterion_section {
    ($(#[$doc:meta])* $name:ident, $ke:expr, $min:expr, $max:expr, $hold:expr) => {
        $(#[$doc])*
        #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            /// Threshold of the mean translational kinetic energy per grain, J (while settling:
            /// all grains; after the lift: the grains on the plate). Range > 0.
            pub ke: f64,
            /// Minimum duration of the phase, s. Range ≥ 0.
            pub min_s: f64,
            /// Maximum duration of the phase (it ends even if not at rest), s. Range ≥ min_s.
            pub max_s: f64,
            /// How long the kinetic energy must stay below `ke`, s. Range ≥ 0.
            pub hold_s: f64,
        }
        impl Default for $name {
            fn default() -> Self {
                $name { ke: $ke, min_s: $min, max_s: $max, hold_s: $hold }
            }
        }
        impl $name {
            /// As a [`RestCriterion`].
            pub fn criterion(&self) -> RestCriterion {
                RestCriterion { ke: self.ke, min_s: self.min_s, max_s: self.max_s, hold_s: self.hold_s }
            }
        }
    };
}

criterion_section!(
    /// Settling of the filled cylinder. `[settle]` Defaults: ke 1e-9 J, min 0.2 s, max 3 s, hold 0.05 s.
    SettleCase, 1e-9, 0.2, 3.0, 0.05
);
/// Which criterion ends the run to rest (besides `rest.max_s`). `rest.stop_on`
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum StopOn {
    /// The kinetic-energy criterion (`rest.ke` held for `rest.hold_s`; default: the exported
    /// LIGGGHTS deck ends its run to rest by the same rule).
    Ke,
    /// The measured angles have settled (`measure.settle_tol_deg` over `measure.settle_window_s`;
    /// the measuring is done by the caller of the scenario, e.g. `repose simulate`).
    Angles,
    /// Whichever of the two comes first.
    Either,
}

impl StopOn {
    /// Whether the kinetic-energy criterion may end the run to rest.
    pub fn on_ke(self) -> bool {
        matches!(self, StopOn::Ke | StopOn::Either)
    }

    /// Whether settled angles may end the run to rest.
    pub fn on_angles(self) -> bool {
        matches!(self, StopOn::Angles | StopOn::Either)
    }
}

/// Run to rest after the lift. `[rest]` Defaults: ke 1e-9 J, min 0.5 s, max 5 s, hold 0.1 s,
/// stop_on "ke".
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RestCase {
    /// Threshold of the mean translational kinetic energy per grain on the plate, J. Range > 0.
    pub ke: f64,
    /// Minimum duration of the phase, s (neither criterion ends it earlier). Range ≥ 0.
    pub min_s: f64,
    /// Maximum duration of the phase (it ends even if not at rest), s. Range ≥ min_s.
    pub max_s: f64,
    /// How long the kinetic energy must stay below `ke`, s. Range ≥ 0.
    pub hold_s: f64,
    /// What ends the phase before `max_s`: "ke" (default: the same rule as the exported LIGGGHTS
    /// deck), "angles" (needs `measure.interval_s` > 0) or "either" (whichever comes first).
    pub stop_on: StopOn,
}

impl Default for RestCase {
    fn default() -> Self {
        RestCase {
            ke: 1e-9,
            min_s: 0.5,
            max_s: 5.0,
            hold_s: 0.1,
            stop_on: StopOn::Ke,
        }
    }
}

impl RestCase {
    /// As a [`RestCriterion`] (the kinetic-energy part).
    pub fn criterion(&self) -> RestCriterion {
        RestCriterion {
            ke: self.ke,
            min_s: self.min_s,
            max_s: self.max_s,
            hold_s: self.hold_s,
        }
    }
}

/// Measuring the simulated heap through the photo pipeline (done by `repose simulate`, not by
/// the engine). `[measure]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MeasureCase {
    /// Number of views of the final heap over 180° (view k at k·180°/n). Default 8. Range 1..=360.
    pub views: usize,
    /// Scale of the final views, pixels per mm. Default 10. Range (0, 200].
    pub px_per_mm: f64,
    /// Interval of the measurements during the run to rest (angle versus time), s of simulated
    /// time; 0 switches them (and the angle stop rule) off. Default 0.05. Range ≥ 0.
    pub interval_s: f64,
    /// Scale of those interval measurements, pixels per mm (coarser is cheaper). Default 5.
    /// Range (0, 200].
    pub history_px_per_mm: f64,
    /// Angle stop rule: both methods' mean angles vary by less than this over the window, °.
    /// Default 0.1. Range > 0.
    pub settle_tol_deg: f64,
    /// Angle stop rule: the window, s of simulated time. Default 0.1. Range ≥ `interval_s`.
    pub settle_window_s: f64,
}

impl Default for MeasureCase {
    fn default() -> Self {
        MeasureCase {
            views: 8,
            px_per_mm: 10.0,
            interval_s: 0.05,
            history_px_per_mm: 5.0,
            settle_tol_deg: 0.1,
            settle_window_s: 0.1,
        }
    }
}

/// Removal of the cylinder. `[lift]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LiftCase {
    /// "instant" (default) or "speed".
    pub mode: LiftMode,
    /// Lift speed for mode "speed", m/s. Default 0.005. Range > 0.
    pub speed: f64,
    /// With mode "speed": the cylinder is removed once its lower edge is this far above the
    /// highest grain, m. Default 0.002. Range ≥ 0.
    pub clearance: f64,
}

impl Default for LiftCase {
    fn default() -> Self {
        LiftCase {
            mode: LiftMode::Instant,
            speed: 0.005,
            clearance: 0.002,
        }
    }
}

/// Output intervals, in simulated seconds; 0 switches the output off. `[output]`
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputCase {
    /// ParaView `.vtu` snapshot interval, s. Default 0.05. Range ≥ 0.
    pub vtk_interval_s: f64,
    /// Checkpoint interval, s. Default 0.1. Range ≥ 0.
    pub checkpoint_interval_s: f64,
    /// Wall-clock seconds between plain progress lines when stderr is not a terminal (the
    /// progress bar on a terminal updates continuously). Default 5. Range ≥ 0.
    pub progress_interval_s: f64,
}

impl Default for OutputCase {
    fn default() -> Self {
        OutputCase {
            vtk_interval_s: 0.05,
            checkpoint_interval_s: 0.1,
            progress_interval_s: 5.0,
        }
    }
}

/// A whole case. Every section and key is optional in the file.
///
/// ```
/// use repose_dem::case::{Case, CaseError};
///
/// let text = "name = \"demo\"\n[friction]\nmu_s = 0.45\n";
/// let case = Case::from_toml_str(text, "demo.toml", &[], false)?;
/// assert_eq!(case.name, "demo");
/// assert_eq!(case.friction.mu_s, 0.45);
/// assert_eq!(case.friction.mu_r, 0.3); // the default
/// assert_eq!(case.wall_mu_s(), 0.45); // walls take the grain–grain value unless given
///
/// // `--set` overrides apply before validation
/// let set = ["friction.mu_s=0.7".to_string()];
/// assert_eq!(Case::from_toml_str(text, "demo.toml", &set, false)?.friction.mu_s, 0.7);
///
/// // errors name the file, the key and the allowed range
/// let e = Case::from_toml_str("[friction]\nmu_s = -0.1\n", "bad.toml", &[], false).unwrap_err();
/// assert!(matches!(e, CaseError::Invalid { .. }));
/// assert!(e.to_string().starts_with("bad.toml: `friction.mu_s`"), "{e}");
/// assert!(e.to_string().contains("≥ 0"), "{e}");
///
/// // ... or the line of an unknown key
/// let e = Case::from_toml_str("[friction]\nmu_x = 0.3\n", "bad.toml", &[], false).unwrap_err();
/// assert!(matches!(e, CaseError::Parse { .. }));
/// let msg = e.to_string();
/// assert!(msg.contains("bad.toml: line 2") && msg.contains("unknown field `mu_x`"), "{msg}");
/// # Ok::<(), CaseError>(())
/// ```
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Case {
    /// Free-text name of the case. Default "".
    pub name: String,
    /// `[material]`
    pub material: MaterialCase,
    /// `[contact]`
    pub contact: ContactCase,
    /// `[friction]`
    pub friction: FrictionCase,
    /// `[walls]`
    pub walls: WallsCase,
    /// `[geometry]`
    pub geometry: Geometry,
    /// `[particles]`
    pub particles: ParticlesCase,
    /// `[numerics]`
    pub numerics: Numerics,
    /// `[settle]`
    pub settle: SettleCase,
    /// `[rest]`
    pub rest: RestCase,
    /// `[lift]`
    pub lift: LiftCase,
    /// `[output]`
    pub output: OutputCase,
    /// `[measure]`
    pub measure: MeasureCase,
}

/// Default particle count when neither `count` nor `fill_height` is given (SPEC §1).
pub const DEFAULT_COUNT: usize = 12_315;
/// The smallest time step, as a fraction of the Rayleigh time T_R (production runs use
/// 0.05–0.3 T_R; a million times smaller would not end).
pub const MIN_DT_FRACTION: f64 = 1e-6;
/// The largest `particles.count`: the engine indexes contact pairs with `u32`.
pub const MAX_COUNT: usize = u32::MAX as usize;

impl Case {
    /// Reads, overrides (`key=value` strings), resolves and validates a case file.
    pub fn load(path: &Path, overrides: &[String], force: bool) -> Result<Case, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|error| CaseError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Case::from_toml_str(&text, &path.display().to_string(), overrides, force)
    }

    /// The case file's text as a TOML table, for resolving many variants of one case (a sweep's
    /// points) with [`Case::from_table`] without parsing the file each time.
    pub fn parse_table(text: &str, origin: &str) -> Result<toml::Table, CaseError> {
        toml::from_str(text).map_err(|e| parse_error(origin, text, &e))
    }

    /// As [`Case::from_toml_str`] from a table made by [`Case::parse_table`].
    pub fn from_table(
        table: &toml::Table,
        origin: &str,
        overrides: &[String],
        force: bool,
    ) -> Result<Case, CaseError> {
        let mut table = table.clone();
        for arg in overrides {
            apply_set(&mut table, arg)?;
        }
        let mut case: Case =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| CaseError::Parse {
                    origin: format!("{origin} (after --set)"),
                    message: e.message().trim().to_string(),
                })?;
        if force {
            case.numerics.force = true;
        }
        case.resolve(origin)?;
        Ok(case)
    }

    /// The number of grains the fill will make: `particles.count`, or for `fill_height` the
    /// solid volume over the mean grain volume (an estimate, for memory checks).
    pub fn estimated_grains(&self) -> f64 {
        let p = &self.particles;
        match (p.count, p.fill_height) {
            (_, Some(h)) => {
                let r = 0.5 * self.geometry.cylinder_diameter;
                crate::fill::solid_volume(r, h, p.solid_fraction) / p.size.mean_volume()
            }
            (Some(n), None) => n as f64,
            (None, None) => DEFAULT_COUNT as f64,
        }
    }

    /// As [`Case::load`] from a string; `origin` names the source in errors.
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        overrides: &[String],
        force: bool,
    ) -> Result<Case, CaseError> {
        let mut case: Case = if overrides.is_empty() {
            toml::from_str(text).map_err(|e| parse_error(origin, text, &e))?
        } else {
            let mut table: toml::Table =
                toml::from_str(text).map_err(|e| parse_error(origin, text, &e))?;
            for arg in overrides {
                apply_set(&mut table, arg)?;
            }
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| CaseError::Parse {
                    origin: format!("{origin} (after --set)"),
                    message: e.message().trim().to_string(),
                })?
        };
        if force {
            case.numerics.force = true;
        }
        case.resolve(origin)?;
        Ok(case)
    }

    /// The fully resolved case as TOML (reloads to an identical `Case`).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Case always serialises to TOML")
    }

    /// Rayleigh time of the smallest grain (SPEC §3), s.
    pub fn rayleigh_time(&self) -> f64 {
        crate::timestep::rayleigh_time(
            0.5 * self.particles.size.d_min(),
            self.material.density,
            self.material.youngs_modulus,
            self.material.poisson_ratio,
        )
    }

    /// The Verlet skin (resolved): `numerics.skin` × the smallest diameter, m.
    pub fn skin(&self) -> f64 {
        self.numerics.skin * self.particles.size.d_min()
    }

    /// The time step (resolved), s.
    pub fn dt(&self) -> f64 {
        self.numerics
            .dt
            .unwrap_or_else(|| self.numerics.dt_fraction * self.rayleigh_time())
    }

    /// Grain–wall sliding friction (resolved).
    pub fn wall_mu_s(&self) -> f64 {
        self.walls.mu_s.unwrap_or(self.friction.mu_s)
    }

    /// Grain–wall rolling friction (resolved).
    pub fn wall_mu_r(&self) -> f64 {
        self.walls.mu_r.unwrap_or(self.friction.mu_r)
    }

    /// Grain–wall restitution (resolved).
    pub fn wall_restitution(&self) -> f64 {
        self.walls.restitution.unwrap_or(self.contact.restitution)
    }

    /// The `[settle]` criterion.
    pub fn settle(&self) -> RestCriterion {
        self.settle.criterion()
    }

    /// The `[rest]` criterion.
    pub fn rest(&self) -> RestCriterion {
        self.rest.criterion()
    }

    /// Validates, then fills the defaults that depend on other values (dt, wall friction, count).
    fn resolve(&mut self, origin: &str) -> Result<(), CaseError> {
        if self.particles.count.is_none() && self.particles.fill_height.is_none() {
            self.particles.count = Some(DEFAULT_COUNT);
        }
        self.validate(origin)?;
        self.numerics.dt = Some(self.dt());
        self.walls.mu_s = Some(self.wall_mu_s());
        self.walls.mu_r = Some(self.wall_mu_r());
        self.walls.restitution = Some(self.wall_restitution());
        Ok(())
    }
}

/// A TOML error as `origin:line:column: message`.
fn parse_error(origin: &str, text: &str, e: &toml::de::Error) -> CaseError {
    let message = e.message().trim().to_string();
    match e.span() {
        Some(span) => {
            let (line, col) = line_column(text, span.start);
            CaseError::Parse {
                origin: origin.to_string(),
                message: format!("line {line}, column {col}: {message}"),
            }
        }
        None => CaseError::Parse {
            origin: origin.into(),
            message,
        },
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Applies one `dotted.key=value` override; the value is parsed as TOML, else taken as a string.
pub fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), CaseError> {
    let err = |message: String| CaseError::Set {
        arg: arg.to_string(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected key=value".into()))?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("`{key}` is not a dotted key")));
    }
    let value = parse_value(raw.trim());
    let mut cur = table;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            err(format!(
                "`{}` is a value, not a table",
                parts[..=i].join(".")
            ))
        })?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// A `--set` value: TOML (number, bool, array, quoted string) or else a bare string.
fn parse_value(raw: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_whole_numbers_also_in_exponent_form() {
        let count = |v: &str| {
            Case::from_toml_str(&format!("[particles]\ncount = {v}\n"), "t", &[], false)
                .map(|c| c.particles.count.unwrap())
                .map_err(|e| e.to_string())
        };
        assert_eq!(count("1e5"), Ok(100_000));
        assert_eq!(count("2000"), Ok(2000));
        assert!(count("2.5").unwrap_err().contains("not a whole number"));
        assert!(count("-3").unwrap_err().contains("not a number of grains"));
        assert!(count("0").unwrap_err().contains("particles.count"));
        assert!(count("1e10")
            .unwrap_err()
            .contains("contact pairs are indexed with 32 bits"));
        let c = Case::from_toml_str("[particles]\nfill_height = 0.05\n", "t", &[], false).unwrap();
        // 0.6 × π (0.05 m)² × 0.05 m of 4 mm grains.
        let expected = 0.6 * std::f64::consts::PI * 0.05f64.powi(2) * 0.05
            / (std::f64::consts::PI / 6.0 * 0.004f64.powi(3));
        assert!((c.estimated_grains() / expected - 1.0).abs() < 1e-12);
    }

    #[test]
    fn implausible_materials_and_vanishing_steps_are_refused() {
        let err = |text: &str| {
            Case::from_toml_str(text, "t", &[], false)
                .unwrap_err()
                .to_string()
        };
        // Density that underflows the Rayleigh time (and so the time step) to 0.
        assert!(err("[material]\ndensity = 1e-320\n").contains("material.density"));
        assert!(err("[material]\nyoungs_modulus = 1e300\n").contains("material.youngs_modulus"));
        let e = err("[numerics]\ndt_fraction = 1e-9\n");
        assert!(
            e.contains("numerics.dt_fraction") && e.contains("take forever"),
            "{e}"
        );
        assert!(err("[numerics]\ndt = 1e-300\n").contains("numerics.dt"));
        Case::from_toml_str("[numerics]\ndt_fraction = 1e-5\n", "t", &[], false).unwrap();
    }

    #[test]
    fn a_table_parsed_once_resolves_like_the_text() {
        let text = "[friction]\nmu_s = 0.4\n";
        let table = Case::parse_table(text, "t").unwrap();
        let set = ["friction.mu_r=0.2".to_string()];
        assert_eq!(
            Case::from_table(&table, "t", &set, false).unwrap(),
            Case::from_toml_str(text, "t", &set, false).unwrap()
        );
        assert!(Case::parse_table("[friction\n", "t.toml")
            .unwrap_err()
            .to_string()
            .starts_with("t.toml: line 1"));
    }

    #[test]
    fn empty_case_takes_spec_defaults() {
        let c = Case::from_toml_str("", "t", &[], false).unwrap();
        assert_eq!(c.particles.count, Some(DEFAULT_COUNT));
        assert_eq!(c.material.density, 2120.0);
        let dt = c.numerics.dt.unwrap();
        assert!((dt / c.rayleigh_time() - 0.15).abs() < 1e-12);
        assert_eq!(c.walls.mu_s, Some(0.6));
    }

    #[test]
    fn stop_on_and_the_measure_section_are_read_and_checked() {
        let c = Case::from_toml_str("", "t", &[], false).unwrap();
        assert_eq!(c.rest.stop_on, StopOn::Ke);
        assert_eq!(c.measure, MeasureCase::default());
        let c = Case::from_toml_str(
            "[rest]\nstop_on = \"angles\"\n[measure]\ninterval_s = 0.02\nviews = 4\n",
            "t",
            &[],
            false,
        )
        .unwrap();
        assert!(c.rest.stop_on.on_angles() && !c.rest.stop_on.on_ke());
        assert_eq!((c.measure.views, c.measure.interval_s), (4, 0.02));
        let again = Case::from_toml_str(&c.to_toml(), "t", &[], false).unwrap();
        assert_eq!(again, c);
        let err = |text: &str| {
            Case::from_toml_str(text, "t", &[], false)
                .unwrap_err()
                .to_string()
        };
        assert!(
            err("[rest]\nstop_on = \"angles\"\n[measure]\ninterval_s = 0\n")
                .contains("rest.stop_on")
        );
        assert!(err("[rest]\nstop_on = \"speed\"\n").contains("either"));
        assert!(err("[measure]\npx_per_mm = 0\n").contains("measure.px_per_mm"));
        assert!(err("[measure]\nsettle_window_s = 0.01\n").contains("measure.settle_window_s"));
        assert!(err("[measure]\nviews = 0\n").contains("measure.views"));
    }

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("ab", 0), (1, 1));
    }

    #[test]
    fn set_creates_nested_tables_and_parses_values() {
        let mut t = toml::Table::new();
        apply_set(&mut t, "friction.mu_s=0.5").unwrap();
        apply_set(&mut t, "contact.rolling=epsd").unwrap();
        assert_eq!(t["friction"]["mu_s"].as_float(), Some(0.5));
        assert_eq!(t["contact"]["rolling"].as_str(), Some("epsd"));
        assert!(apply_set(&mut t, "friction.mu_s.x=1").is_err());
        assert!(apply_set(&mut t, "novalue").is_err());
    }
}
