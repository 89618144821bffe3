//! Export a repose [`Case`] as a LIGGGHTS 3.8 input deck, and read what LIGGGHTS leaves behind.
//!
//! [`export_deck`] turns a resolved case into the files of a deck folder: `in.heap` (fill, settle,
//! cylinder removal or lift, run to rest, final `dump custom` of the grains on the plate to
//! `heap.dump`), `plate.stl` (the disc plate, top face at z = 0), `cylinder.stl` (only for a lift at
//! speed: the cylinder as a moving mesh) and, when the run starts from a given packing, `packing.data`
//! (a LIGGGHTS `read_data` file, atom_style granular). Run it with
//! `cd DIR && mpirun -np N liggghts -in in.heap`.
//!
//! Every setting of the case is mapped; settings LIGGGHTS cannot express are refused with an error
//! naming the setting ([`ExportError::Unsupported`]), never silently changed:
//! - materials: one grain material (atom type 1), the walls (plate, cylinder) as atom type 2 with the
//!   same bulk properties and the `[walls]` pair values — `youngsModulus`, `poissonsRatio`,
//!   `coefficientRestitution`, `coefficientFriction`, `coefficientRollingFriction`,
//!   `coefficientRollingViscousDamping` (epsd only). A modulus below 5 MPa needs LIGGGHTS'
//!   `soft_particles yes`, which the deck then sets.
//! - contact: `pair_style gran model hertz tangential history [rolling_friction cdt|epsd]
//!   [limitForce on]`, the same model on the walls (`fix wall/gran`).
//! - sizes: LIGGGHTS 3.8 templates have a constant radius only, so a constant size maps exactly;
//!   uniform and sieve distributions (continuous within each class) are refused unless the user asks
//!   for a discretisation ([`ExportOptions::discretise`]): each class becomes K sizes of equal number
//!   fraction, each the volume-mean size of its number quantile, so mass and number are kept.
//! - rest criteria (`[settle]`, `[rest]`), the same definition as repose's: the mean translational
//!   kinetic energy per grain — of all grains while settling, of the grains on the plate in the run
//!   to rest ([`KE_ALL`], [`KE_PLATE`]) — is checked every `numerics.check_interval_s`; the phase
//!   ends once it stayed below `ke` for `hold_s` after at least `min_s`, or at `max_s`. Only
//!   `rest.stop_on = "ke"` can be exported (the deck cannot measure angles).
//! - lift `instant`: the cylinder is a primitive `zcylinder` wall that is unfixed after settling.
//!   Lift `speed`: a mesh tube as tall as the loose fill column moves up at `lift.speed` until its
//!   lower edge is `lift.clearance` above the highest grain top; then it stops there, out of reach
//!   (LIGGGHTS allows one mesh wall fix, so plate and tube share it). `[rest]` starts then.
//! - `numerics.remove_below_z` is the floor of the simulation box: grains leaving it are deleted
//!   (`thermo_modify lost ignore`). The neighbour skin is `numerics.skin` × the smallest diameter.
//!
//! The random fill of LIGGGHTS (`fix insert/pack`) cannot reproduce repose's; to collapse the same
//! initial state in both codes, start from a packing ([`ExportOptions::packing`]).
use crate::case::{Case, LiftMode, RestCriterion, StopOn};
use crate::dump::{DumpAtom, DumpData};
use crate::material::{CdtNormalise, MaterialTable};
use crate::particles::Particles;
use crate::psd::{Basis, SizeDistribution};
use crate::rolling::RollingModel;
use crate::scenario::{self, Phase, PhaseRecord, Scenario};
use crate::sim::Sim;
use glam::DVec3;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// LIGGGHTS atom type of the grains.
pub const GRAIN_TYPE: u32 = 1;
/// LIGGGHTS atom type of the walls (plate and cylinder).
pub const WALL_TYPE: u32 = 2;
/// Smallest Young's modulus LIGGGHTS accepts in SI units without `soft_particles yes`, Pa.
pub const LIGGGHTS_MIN_MODULUS: f64 = 5.0e6;
/// Solid fraction assumed for the loose random fill column of `fix insert/pack`.
pub const FILL_SOLID_FRACTION: f64 = 0.22;

/// Options of the export beyond the case itself.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    /// Represent each size class of a uniform or sieve distribution by this many discrete sizes
    /// (`None`: refuse such distributions, since LIGGGHTS cannot express them exactly).
    pub discretise: Option<usize>,
    /// Start from this packing (e.g. repose's settled bed) instead of LIGGGHTS' own fill and settle.
    pub packing: Option<Packing>,
}

/// A packing to start from: the grains of a dump and where they came from (for error messages).
#[derive(Clone, Debug)]
pub struct Packing {
    /// The dump snapshot.
    pub dump: DumpData,
    /// The file it was read from.
    pub source: PathBuf,
}

/// One file of a deck.
#[derive(Clone, Debug, PartialEq)]
pub struct DeckFile {
    /// File name inside the deck folder.
    pub name: String,
    /// Contents.
    pub contents: String,
}

/// A complete deck: `in.heap` first, then the files it reads.
#[derive(Clone, Debug, PartialEq)]
pub struct Deck {
    /// The files, `in.heap` first.
    pub files: Vec<DeckFile>,
}

impl Deck {
    /// The contents of the file called `name`.
    pub fn file(&self, name: &str) -> Option<&str> {
        self.files
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.contents.as_str())
    }
}

/// What can go wrong exporting a deck or running LIGGGHTS.
#[derive(thiserror::Error, Debug)]
pub enum ExportError {
    /// A case setting LIGGGHTS cannot express.
    #[error("`{setting}` cannot be exported to LIGGGHTS: {message}")]
    Unsupported {
        /// Dotted case key.
        setting: String,
        /// Why, and what to do.
        message: String,
    },
    /// The packing to start from is unusable.
    #[error("{}: {message}", file.display())]
    Packing {
        /// The packing file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// LIGGGHTS failed or is missing.
    #[error("LIGGGHTS run in {}: {message}", dir.display())]
    Run {
        /// The deck folder.
        dir: PathBuf,
        /// What happened (with the tail of its output).
        message: String,
    },
}

/// One particle template of the deck: a diameter and its number fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeTemplate {
    /// Diameter, m.
    pub diameter: f64,
    /// Number fraction (all templates sum to 1).
    pub number_fraction: f64,
}

/// The particle templates for a size distribution; uniform and sieve distributions need
/// `discretise = Some(K)` (K ≥ 1 sizes per class), else they are refused.
pub fn size_templates(
    psd: &SizeDistribution,
    discretise: Option<usize>,
) -> Result<Vec<SizeTemplate>, ExportError> {
    let refuse = |kind: &str| {
        ExportError::Unsupported {
        setting: "particles.size".into(),
        message: format!(
            "kind = \"{kind}\" draws diameters continuously, but LIGGGHTS 3.8's particletemplate/sphere only has \
             `radius constant`; pass --discretise K to represent each size class by K discrete sizes \
             (equal number fractions, volume-mean size of each quantile)"
        ),
    }
    };
    // (class edges, number fraction, mass basis?)
    let classes: Vec<(f64, f64, f64, bool)> = match psd {
        SizeDistribution::Constant { d } => {
            return Ok(vec![SizeTemplate {
                diameter: *d,
                number_fraction: 1.0,
            }])
        }
        SizeDistribution::Uniform { d_min, d_max } => {
            if discretise.is_none() {
                return Err(refuse("uniform"));
            }
            vec![(*d_min, *d_max, 1.0, false)]
        }
        SizeDistribution::Sieve { basis, sizes, .. } => {
            if discretise.is_none() {
                return Err(refuse("sieve"));
            }
            let fr = psd.number_fractions();
            sizes
                .windows(2)
                .zip(fr)
                .map(|(w, f)| (w[0], w[1], f, *basis == Basis::Mass))
                .collect()
        }
    };
    let k = discretise.unwrap_or(1);
    if k == 0 {
        return Err(ExportError::Unsupported {
            setting: "--discretise".into(),
            message: "must be ≥ 1 sizes per class".into(),
        });
    }
    let mut out = Vec::new();
    for (a, b, f, mass_basis) in classes {
        if f <= 0.0 {
            continue;
        }
        for j in 0..k {
            let (u0, u1) = (j as f64 / k as f64, (j + 1) as f64 / k as f64);
            let (lo, hi) = if mass_basis {
                (
                    inverse_cube_quantile(a, b, u0),
                    inverse_cube_quantile(a, b, u1),
                )
            } else {
                (a + (b - a) * u0, a + (b - a) * u1)
            };
            let mean_cube = if mass_basis {
                mean_cube_inverse_cube(lo, hi)
            } else {
                mean_cube_uniform(lo, hi)
            };
            out.push(SizeTemplate {
                diameter: mean_cube.cbrt(),
                number_fraction: f / k as f64,
            });
        }
    }
    Ok(out)
}

/// Mean of d³ for d uniform on [a, b].
fn mean_cube_uniform(a: f64, b: f64) -> f64 {
    if b - a <= f64::EPSILON * b {
        return a * a * a;
    }
    (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
}

/// Mean of d³ for a number density ∝ d⁻³ on [a, b] (a sieve class by mass).
fn mean_cube_inverse_cube(a: f64, b: f64) -> f64 {
    if b - a <= f64::EPSILON * b {
        return a * a * a;
    }
    (b - a) / (0.5 * (a.powi(-2) - b.powi(-2)))
}

/// Quantile `u` of a number density ∝ d⁻³ on [a, b].
fn inverse_cube_quantile(a: f64, b: f64, u: f64) -> f64 {
    let (ia, ib) = (a.powi(-2), b.powi(-2));
    (ia - u * (ia - ib)).powf(-0.5)
}

/// Whether `n` is prime (trial division; n is small).
fn is_prime(n: u64) -> bool {
    if n < 2 {
        return false;
    }
    let mut k = 2;
    while k * k <= n {
        if n % k == 0 {
            return false;
        }
        k += 1;
    }
    true
}

/// The `i`-th LIGGGHTS random seed for a case seed: a prime > 10000, as LIGGGHTS requires.
pub fn liggghts_seed(case_seed: u64, i: u64) -> u64 {
    let mix = case_seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    let mut n = 100_003 + (mix >> 11) % 90_000_000;
    while !is_prime(n) {
        n += 1;
    }
    n
}

/// A number as LIGGGHTS reads it back exactly (shortest round-trip, exponent form).
fn num(x: f64) -> String {
    format!("{x:e}")
}

/// ASCII STL of a horizontal disc of `radius` at height z = 0, normal +z: `rings` concentric rings,
/// ring k with 6k vertices, so the triangles are nearly equilateral.
pub fn plate_stl(radius: f64, rings: usize) -> String {
    let rings = rings.max(1);
    let ring = |k: usize| -> Vec<[f64; 2]> {
        if k == 0 {
            return vec![[0.0, 0.0]];
        }
        let n = 6 * k;
        let r = radius * k as f64 / rings as f64;
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    };
    let mut tris: Vec<[[f64; 2]; 3]> = Vec::new();
    for k in 1..=rings {
        let (inner, outer) = (ring(k - 1), ring(k));
        let (ni, no) = (inner.len(), outer.len());
        if ni == 1 {
            for j in 0..no {
                tris.push([inner[0], outer[j], outer[(j + 1) % no]]);
            }
            continue;
        }
        // merge walk around the annulus by angle
        let (mut i, mut j) = (0, 0);
        while i < ni || j < no {
            let ai = (i + 1) as f64 / ni as f64;
            let aj = (j + 1) as f64 / no as f64;
            if j < no && (i >= ni || aj <= ai) {
                tris.push([inner[i % ni], outer[j % no], outer[(j + 1) % no]]);
                j += 1;
            } else {
                tris.push([inner[i % ni], outer[j % no], inner[(i + 1) % ni]]);
                i += 1;
            }
        }
    }
    let mut s = String::from("solid plate\n");
    for mut t in tris {
        let cross =
            (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]);
        if cross < 0.0 {
            t.swap(1, 2);
        }
        let v: Vec<[f64; 3]> = t.iter().map(|p| [p[0], p[1], 0.0]).collect();
        facet(&mut s, [0.0, 0.0, 1.0], &v);
    }
    s.push_str("endsolid plate\n");
    s
}

/// ASCII STL of an open vertical tube (the cylinder) around the z axis from `z0` to `z1`:
/// `segments` flat faces whose centres lie at `radius` (the vertices slightly outside it), split
/// vertically into nearly square panels; normals point inwards.
pub fn tube_stl(radius: f64, z0: f64, z1: f64, segments: usize) -> String {
    let n = segments.max(3);
    let rv = radius / (std::f64::consts::PI / n as f64).cos();
    let width = 2.0 * rv * (std::f64::consts::PI / n as f64).sin();
    let nz = ((z1 - z0) / width).ceil().max(1.0) as usize;
    let p = |i: usize, k: usize| -> [f64; 3] {
        let a = std::f64::consts::TAU * (i % n) as f64 / n as f64;
        [
            rv * a.cos(),
            rv * a.sin(),
            z0 + (z1 - z0) * k as f64 / nz as f64,
        ]
    };
    let mut s = String::from("solid cylinder\n");
    for i in 0..n {
        let am = std::f64::consts::TAU * (i as f64 + 0.5) / n as f64;
        let normal = [-am.cos(), -am.sin(), 0.0];
        for k in 0..nz {
            // counter-clockwise seen from the axis (normal inwards)
            facet(&mut s, normal, &[p(i, k), p(i, k + 1), p(i + 1, k)]);
            facet(&mut s, normal, &[p(i + 1, k), p(i, k + 1), p(i + 1, k + 1)]);
        }
    }
    s.push_str("endsolid cylinder\n");
    s
}

/// Appends one STL facet.
fn facet(s: &mut String, normal: [f64; 3], v: &[[f64; 3]]) {
    let _ = writeln!(
        s,
        " facet normal {} {} {}\n  outer loop",
        num(normal[0]),
        num(normal[1]),
        num(normal[2])
    );
    for p in v {
        let _ = writeln!(s, "   vertex {} {} {}", num(p[0]), num(p[1]), num(p[2]));
    }
    s.push_str("  endloop\n endfacet\n");
}

/// The simulation box: [[xlo, xhi], [ylo, yhi], [zlo, zhi]].
pub type SimBox = [[f64; 2]; 3];

/// A LIGGGHTS `read_data` file (atom_style granular: id type diameter density x y z; velocities
/// when the dump has them, angular velocities zero) for the grains of `atoms`.
pub fn data_file(atoms: &[DumpAtom], density: f64, sim_box: &SimBox, title: &str) -> String {
    let mut s = format!("LIGGGHTS data file written by repose: {title}\n\n");
    let _ = writeln!(s, "{} atoms\n2 atom types\n", atoms.len());
    for (b, ax) in sim_box.iter().zip(["x", "y", "z"]) {
        let _ = writeln!(s, "{} {} {ax}lo {ax}hi", num(b[0]), num(b[1]));
    }
    s.push_str("\nAtoms\n\n");
    for a in atoms {
        let _ = writeln!(
            s,
            "{} {GRAIN_TYPE} {} {} {} {} {}",
            a.id,
            num(2.0 * a.radius),
            num(density),
            num(a.x[0]),
            num(a.x[1]),
            num(a.x[2])
        );
    }
    if atoms.iter().any(|a| a.v.is_some()) {
        s.push_str("\nVelocities\n\n");
        for a in atoms {
            let v = a.v.unwrap_or([0.0; 3]);
            let _ = writeln!(
                s,
                "{} {} {} {} 0 0 0",
                a.id,
                num(v[0]),
                num(v[1]),
                num(v[2])
            );
        }
    }
    s
}

/// Everything the deck text needs, derived from the case once.
struct Plan {
    templates: Vec<SizeTemplate>,
    n: usize,
    d_max: f64,
    dt: f64,
    /// top of the insertion column (LIGGGHTS fill) or of the packing's highest grain, m
    column_top: f64,
    fill_top: f64,
    tube_top: f64,
    sim_box: SimBox,
}

/// Number of grains of the case (from `count`, or from `fill_height` with the mean grain volume).
pub fn particle_count(case: &Case) -> usize {
    let p = &case.particles;
    match (p.count, p.fill_height) {
        (Some(n), _) => n,
        (None, Some(h)) => {
            let r = 0.5 * case.geometry.cylinder_diameter;
            let v = p.solid_fraction * std::f64::consts::PI * r * r * h;
            (v / p.size.mean_volume()).round().max(1.0) as usize
        }
        (None, None) => crate::case::DEFAULT_COUNT,
    }
}

/// Builds the plan (box, fill column, sizes) and checks the packing against it.
fn plan(case: &Case, opts: &ExportOptions) -> Result<Plan, ExportError> {
    let templates = size_templates(&case.particles.size, opts.discretise)?;
    let d_max = templates.iter().map(|t| t.diameter).fold(0.0, f64::max);
    let mean_vol: f64 = templates
        .iter()
        .map(|t| t.number_fraction * std::f64::consts::PI / 6.0 * t.diameter.powi(3))
        .sum();
    let r_cyl = 0.5 * case.geometry.cylinder_diameter;
    let (n, bed_top) = match &opts.packing {
        Some(p) => {
            let top = p
                .dump
                .atoms
                .iter()
                .map(|a| a.x[2] + a.radius)
                .fold(0.0, f64::max);
            (p.dump.atoms.len(), top)
        }
        None => (particle_count(case), 0.0),
    };
    let fill_r = r_cyl - 0.5 * d_max;
    let fill_top = if opts.packing.is_some() {
        bed_top + d_max
    } else {
        0.5 * d_max
            + n as f64 * mean_vol / (std::f64::consts::PI * fill_r * fill_r * FILL_SOLID_FRACTION)
    };
    let column_top = if opts.packing.is_some() {
        bed_top
    } else {
        fill_top
    };
    let tube_top = fill_top.max(case.geometry.cylinder_height);
    let half = 0.5 * case.geometry.plate_diameter + 2.0 * d_max.max(0.005);
    let zhi = match case.lift.mode {
        LiftMode::Instant => tube_top + 2.0 * d_max,
        LiftMode::Speed => 2.0 * tube_top + case.lift.clearance + 2.0 * d_max,
    };
    let sim_box = [
        [-half, half],
        [-half, half],
        [case.numerics.remove_below_z, zhi],
    ];
    if let Some(p) = &opts.packing {
        check_packing(p, case, &sim_box)?;
    }
    let dt = case.dt();
    Ok(Plan {
        templates,
        n,
        d_max,
        dt,
        column_top,
        fill_top,
        tube_top,
        sim_box,
    })
}

/// Refuses a packing LIGGGHTS could not start from, naming the file and the grain.
fn check_packing(p: &Packing, case: &Case, sim_box: &SimBox) -> Result<(), ExportError> {
    let err = |message: String| ExportError::Packing {
        file: p.source.clone(),
        message,
    };
    if p.dump.atoms.is_empty() {
        return Err(err("has no grains to start from".into()));
    }
    let r_cyl = 0.5 * case.geometry.cylinder_diameter;
    let mut ids = HashSet::new();
    for a in &p.dump.atoms {
        if a.id == 0 || !ids.insert(a.id) {
            return Err(err(format!(
                "atom id {} is zero or repeated; LIGGGHTS needs unique ids ≥ 1",
                a.id
            )));
        }
        if a.kind != GRAIN_TYPE {
            return Err(err(format!(
                "atom {} has type {}; the case has one grain material, exported as type {GRAIN_TYPE}",
                a.id, a.kind
            )));
        }
        if !(a.radius.is_finite() && a.radius > 0.0)
            || a.x
                .iter()
                .chain(a.v.iter().flatten())
                .any(|c| !c.is_finite())
        {
            return Err(err(format!(
                "atom {} has a non-finite position, velocity or radius",
                a.id
            )));
        }
        let inside_box = (0..3).all(|k| a.x[k] > sim_box[k][0] && a.x[k] < sim_box[k][1]);
        let rxy = (a.x[0] * a.x[0] + a.x[1] * a.x[1]).sqrt();
        // resting contacts overlap the walls: the soft DEM modulus lets a large grain at the
        // bottom of a tall polydisperse bed sink 6 % of its radius into the plate (seen: a
        // 3.9 mm grain under 80 mm of 1–13 mm coke, 0.12 mm); a quarter of the radius is no
        // settled state of this case
        let tol = 0.25 * a.radius;
        // the cylinder only matters when it is there at the start (a lift at speed)
        let outside_cyl = case.lift.mode == LiftMode::Speed && rxy + a.radius > r_cyl + tol;
        // over the plate a grain may not sink into it (past its rim it may hang lower)
        let in_plate = rxy < 0.5 * case.geometry.plate_diameter && a.x[2] - a.radius < -tol;
        if !inside_box || outside_cyl || in_plate {
            return Err(err(format!(
                "atom {} at ({}, {}, {}) m, radius {} m, is not above the plate inside the box{}; \
                 start from a packing settled in this case's cylinder",
                a.id,
                a.x[0],
                a.x[1],
                a.x[2],
                a.radius,
                if case.lift.mode == LiftMode::Speed {
                    format!(
                        " and the cylinder (diameter {} m)",
                        case.geometry.cylinder_diameter
                    )
                } else {
                    String::new()
                }
            )));
        }
    }
    Ok(())
}

/// Refuses contact options LIGGGHTS 3.8 has no equivalent for.
pub fn check_model(case: &Case) -> Result<(), ExportError> {
    if case.numerics.synchronized_verlet {
        return Err(ExportError::Unsupported {
            setting: "numerics.synchronized_verlet".into(),
            message: "LIGGGHTS 3.8 integrates with plain velocity Verlet (fix nve/sphere) and has no \
                      synchronized scheme; set numerics.synchronized_verlet = false (e.g. --set \
                      numerics.synchronized_verlet=false) to export, and run repose the same way to compare"
                .into(),
        });
    }
    if case.contact.rolling == RollingModel::Cdt
        && case.contact.cdt_normalise == CdtNormalise::RollingOnly
    {
        return Err(ExportError::Unsupported {
            setting: "contact.cdt_normalise".into(),
            message: "\"rolling-only\" (the torque direction ωr/|ωr| uses the rolling part of ωᵢ − ωⱼ only) \
                      has no LIGGGHTS equivalent: LIGGGHTS 3.8's cdt divides by the full |ωᵢ − ωⱼ|, twist \
                      included, which weakens the torque on contacts that also twist (on the 4 mm heap: +3.5° \
                      and +12 % grains on the plate). Remove the setting or set contact.cdt_normalise = \"full\" \
                      (the default, e.g. --set contact.cdt_normalise=full) to run LIGGGHTS' cdt in both codes, \
                      or use rolling = \"epsd\""
                .into(),
        });
    }
    if case.rest.stop_on != StopOn::Ke {
        return Err(ExportError::Unsupported {
            setting: "rest.stop_on".into(),
            message: format!(
                "{:?} ends repose's run to rest when the heap's angles settle, which the deck cannot \
                 measure; the deck ends it by kinetic energy only. Set rest.stop_on = \"ke\" (the \
                 default, e.g. --set rest.stop_on=ke) so both codes stop by the same rule",
                case.rest.stop_on
            )
            .to_lowercase(),
        });
    }
    Ok(())
}

/// The `pair_style gran` model words shared by the pair style and the wall fixes.
pub fn model_words(case: &Case) -> String {
    let mut s = String::from("model hertz tangential history");
    match case.contact.rolling {
        RollingModel::None => {}
        RollingModel::Cdt => s.push_str(" rolling_friction cdt"),
        RollingModel::Epsd => s.push_str(" rolling_friction epsd"),
    }
    s
}

/// Trailing model settings (`limitForce on` when the case clamps the normal force).
fn model_settings(case: &Case) -> &'static str {
    if case.contact.limit_force {
        " limitForce on"
    } else {
        ""
    }
}

/// The material commands: per-type moduli, per-type-pair restitution, friction, rolling values.
pub fn material_commands(case: &Case) -> String {
    let m = &case.material;
    let pair = |gg: f64, gw: f64| {
        format!(
            "peratomtypepair 2 {} {} {} {}",
            num(gg),
            num(gw),
            num(gw),
            num(gw)
        )
    };
    let mut s = String::new();
    if m.youngs_modulus < LIGGGHTS_MIN_MODULUS {
        s.push_str("# youngsModulus below 5e6 Pa: LIGGGHTS needs soft_particles yes\nsoft_particles  yes\n");
    }
    let _ = writeln!(
        s,
        "fix m1 all property/global youngsModulus peratomtype {0} {0}",
        num(m.youngs_modulus)
    );
    let _ = writeln!(
        s,
        "fix m2 all property/global poissonsRatio peratomtype {0} {0}",
        num(m.poisson_ratio)
    );
    let _ = writeln!(
        s,
        "fix m3 all property/global coefficientRestitution {}",
        pair(case.contact.restitution, case.wall_restitution())
    );
    let _ = writeln!(
        s,
        "fix m4 all property/global coefficientFriction {}",
        pair(case.friction.mu_s, case.wall_mu_s())
    );
    if case.contact.rolling != RollingModel::None {
        let _ = writeln!(
            s,
            "fix m5 all property/global coefficientRollingFriction {}",
            pair(case.friction.mu_r, case.wall_mu_r())
        );
    }
    if case.contact.rolling == RollingModel::Epsd {
        let _ = writeln!(
            s,
            "fix m6 all property/global coefficientRollingViscousDamping {}",
            pair(case.contact.eta_r, case.contact.eta_r)
        );
    }
    s
}

/// Number of steps of a duration (at least 1 for a positive duration).
fn steps(t: f64, dt: f64) -> u64 {
    let n = (t / dt).round();
    if t > 0.0 {
        n.max(1.0) as u64
    } else {
        0
    }
}

/// The loop of a rest criterion: chunks of `check_interval_s`; the mean translational kinetic energy
/// per grain `ke_var` (a LIGGGHTS equal-style variable: [`KE_ALL`] or [`KE_PLATE`]) held below `ke`.
fn rest_loop(s: &mut String, tag: &str, ke_var: &str, c: &RestCriterion, case: &Case, dt: f64) {
    let ci = steps(case.numerics.check_interval_s, dt);
    let nhold = crate::rest::checks_to_hold(c, case.numerics.check_interval_s);
    let _ = write!(
        s,
        "variable {tag}_s0 equal ${{stepnow}}\n\
         variable {tag}_el equal step-${{{tag}_s0}}\n\
         variable {tag}_held equal 0\n\
         label {tag}_loop\n\
         run {ci}\n\
         if \"${{{ke_var}}} < {ke}\" then \"variable {tag}_held equal ${{{tag}_held}}+1\" else \"variable {tag}_held equal 0\"\n\
         if \"${{{tag}_el}} >= {nmax}\" then \"jump SELF {tag}_done\"\n\
         if \"${{{tag}_el}} >= {nmin} && ${{{tag}_held}} >= {nhold}\" then \"jump SELF {tag}_done\"\n\
         jump SELF {tag}_loop\n\
         label {tag}_done\n\
         print \"REPOSE {tag} t=${{simt}} KE_per_grain=${{{ke_var}}} atoms=${{natoms}} on_plate=${{nplate}}\"\n",
        ke = num(c.ke),
        nmax = steps(c.max_s, dt),
        nmin = steps(c.min_s, dt),
    );
}

/// Deck variable: mean translational kinetic energy per grain over all grains, J (the settle
/// criterion, as repose's [`Scenario::ke_per_particle`] while settling).
pub const KE_ALL: &str = "keall";
/// Deck variable: mean translational kinetic energy per grain over the grains on the plate, J (the
/// run-to-rest criterion, as repose's [`Scenario::ke_per_particle`] after the lift).
pub const KE_PLATE: &str = "keplate";

/// Builds the deck of a resolved case.
pub fn export_deck(case: &Case, opts: &ExportOptions) -> Result<Deck, ExportError> {
    check_model(case)?;
    let plan = plan(case, opts)?;
    let model = format!("{}{}", model_words(case), model_settings(case));
    let r_cyl = 0.5 * case.geometry.cylinder_diameter;
    let r_plate = 0.5 * case.geometry.plate_diameter;
    let dt = plan.dt;
    let b = &plan.sim_box;
    let seed = case.numerics.seed;
    let lift = case.lift.mode == LiftMode::Speed;
    let skin = case.skin();
    let ci = steps(case.numerics.check_interval_s, dt);

    let mut s = String::new();
    let _ = write!(
        s,
        "# LIGGGHTS 3.8 deck written by repose export-liggghts{name}\n\
         # Cylinder-lift heap test (SPEC.md): fill, settle, {removal}, run to rest, dump the heap.\n\
         # Run:  cd THIS_DIR && mpirun -np N liggghts -in in.heap    (output: heap.dump, settled.dump)\n\
         # {n} grains, dt = {dt} s, rolling {rolling:?}, mu_s {mus}, mu_r {mur}\n\n",
        name = if case.name.is_empty() { String::new() } else { format!(": {}", case.name) },
        removal = if lift { format!("lift at {} m/s", case.lift.speed) } else { "instant cylinder removal".into() },
        n = plan.n,
        dt = num(dt),
        rolling = case.contact.rolling,
        mus = case.friction.mu_s,
        mur = case.friction.mu_r,
    );
    let _ = write!(
        s,
        "variable dt index {}\n\n\
         atom_style      granular\n\
         atom_modify     map array\n\
         boundary        f f f\n\
         newton          off\n\
         communicate     single vel yes\n\
         units           si\n\
         processors      * * 1\n",
        num(dt)
    );
    if opts.packing.is_some() {
        s.push_str("read_data       packing.data\n");
    } else {
        let _ = writeln!(
            s,
            "region          domain block {} {} {} {} {} {} units box\ncreate_box      2 domain",
            num(b[0][0]),
            num(b[0][1]),
            num(b[1][0]),
            num(b[1][1]),
            num(b[2][0]),
            num(b[2][1])
        );
    }
    let _ = write!(
        s,
        "neighbor        {} bin\nneigh_modify    delay 0\n\n",
        num(skin)
    );
    s.push_str(&material_commands(case));
    let _ = write!(
        s,
        "\npair_style gran {model}\npair_coeff * *\ntimestep ${{dt}}\n\
         fix gravi all gravity 9.81 vector 0.0 0.0 -1.0\n\n\
         # plate (top face z = 0); the cylinder{tube}\n\
         fix plate all mesh/surface file plate.stl type {WALL_TYPE}\n",
        tube = if lift {
            " is a mesh tube sharing the one mesh wall fix"
        } else {
            " is a primitive wall"
        },
    );
    if lift {
        let _ = write!(
            s,
            "fix cyl all mesh/surface file cylinder.stl type {WALL_TYPE}\n\
             fix walls all wall/gran {} mesh n_meshes 2 meshes plate cyl{}\n",
            model_words(case),
            model_settings(case)
        );
    } else {
        let _ = writeln!(
            s,
            "fix walls all wall/gran {} mesh n_meshes 1 meshes plate{}",
            model_words(case),
            model_settings(case)
        );
        let _ = writeln!(
            s,
            "fix wcyl all wall/gran {} primitive type {WALL_TYPE} zcylinder {} 0. 0.{}",
            model_words(case),
            num(r_cyl),
            model_settings(case)
        );
    }
    let _ = write!(
        s,
        "\ncompute ket all ke\n\
         compute ker all erotate/sphere\n\
         # grain radius from its mass (one density): r = (3m / 4πρ)^(1/3)\n\
         variable rada atom (mass*{k_rad})^(1/3)\n\
         variable ztopa atom z+v_rada\n\
         compute ztop all reduce max v_ztopa\n\
         variable simt equal step*dt\n\
         variable natoms equal atoms\n\
         variable stepnow equal step\n\
         # the rest criterion, as repose: mean translational kinetic energy per grain, of all grains\n\
         # while settling, of the grains on the plate (the heap) in the run to rest\n\
         # on the plate: centre above the plate top, within the plate radius + own radius\n\
         variable onp atom (z>0)&&(sqrt(x*x+y*y)<{r_plate}+v_rada)\n\
         variable kepa atom 0.5*mass*(vx*vx+vy*vy+vz*vz)*v_onp\n\
         compute kep all reduce sum v_kepa\n\
         compute np all reduce sum v_onp\n\
         variable nplate equal c_np\n\
         variable {KE_ALL} equal c_ket/(atoms+(atoms==0))\n\
         variable {KE_PLATE} equal c_kep/(c_np+(c_np==0))\n\
         thermo_style custom step v_simt atoms c_ket c_ker v_{KE_ALL} v_nplate v_{KE_PLATE} c_ztop cpu\n\
         thermo {ci}\n\
         thermo_modify lost ignore norm no\n\
         fix integr all nve/sphere\n\n",
        k_rad = num(3.0 / (4.0 * std::f64::consts::PI * case.material.density)),
        r_plate = num(r_plate),
    );
    let dump_fmt =
        "dump_modify {ID} sort id format \"%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g\"\n";
    if opts.packing.is_none() {
        let _ = write!(
            s,
            "# ---- fill: {n} grains at random (no overlap) in a loose column inside the cylinder\n\
             region fillreg cylinder z 0. 0. {fr} {z0} {z1} units box\n",
            n = plan.n,
            fr = num(r_cyl - 0.5 * plan.d_max),
            z0 = num(0.5 * plan.d_max),
            z1 = num(plan.fill_top),
        );
        let mut dist = String::new();
        for (i, t) in plan.templates.iter().enumerate() {
            let _ = writeln!(
                s,
                "fix pts{} all particletemplate/sphere {} atom_type {GRAIN_TYPE} density constant {} radius constant {}",
                i + 1,
                liggghts_seed(seed, i as u64 + 3),
                num(case.material.density),
                num(0.5 * t.diameter)
            );
            let _ = write!(dist, " pts{} {}", i + 1, num(t.number_fraction));
        }
        let _ = write!(
            s,
            "fix pdd all particledistribution/discrete/numberbased {} {}{dist}\n\
             fix ins all insert/pack seed {} distributiontemplate pdd maxattempt 1000 insert_every once \
             overlapcheck yes all_in yes vel constant 0. 0. 0. region fillreg particles_in_region {} ntry_mc 100000\n\
             run 1\n\
             unfix ins\n\
             print \"REPOSE inserted atoms=${{natoms}} of {}\"\n\n\
             # ---- settle with the cylinder in place\n",
            liggghts_seed(seed, 1),
            plan.templates.len(),
            liggghts_seed(seed, 2),
            plan.n,
            plan.n
        );
        rest_loop(&mut s, "settle", KE_ALL, &case.settle(), case, dt);
        s.push_str("dump settled all custom 1 settled.dump id type x y z vx vy vz radius\n");
        s.push_str(&dump_fmt.replace("{ID}", "settled"));
        s.push_str("run 0\nundump settled\n\n");
    } else {
        s.push_str("# ---- start from the given packing (packing.data): no fill, no settle\n\n");
    }
    if lift {
        let _ = write!(
            s,
            "# ---- lift the tube at {v} m/s until its lower edge is {c} m above the highest grain top\n\
             variable lift_s0 equal ${{stepnow}}\n\
             variable zedge equal (step-${{lift_s0}})*dt*{v}\n\
             variable liftgap equal v_zedge-c_ztop\n\
             fix lift all move/mesh mesh cyl linear 0. 0. {v}\n\
             label lift_loop\n\
             run {ci}\n\
             if \"${{liftgap}} >= {c}\" then \"jump SELF lift_done\"\n\
             if \"${{zedge}} >= {top}\" then \"jump SELF lift_done\"\n\
             jump SELF lift_loop\n\
             label lift_done\n\
             unfix lift\n\
             print \"REPOSE lift t=${{simt}} edge=${{zedge}}\"\n\n",
            v = num(case.lift.speed),
            c = num(case.lift.clearance),
            top = num(plan.column_top + case.lift.clearance),
        );
    } else {
        s.push_str("# ---- remove the cylinder at once\nunfix wcyl\n\n");
    }
    s.push_str("# ---- run to rest\n");
    rest_loop(&mut s, "rest", KE_PLATE, &case.rest(), case, dt);
    let _ = write!(
        s,
        "\n# ---- the heap: grains above the plate top, centre within the plate radius + own radius\n\
         group onplate variable onp\n\
         variable nheap equal count(onplate)\n\
         print \"REPOSE final on_plate=${{nheap}} atoms=${{natoms}}\"\n\
         dump heap onplate custom 1 heap.dump id type x y z vx vy vz radius\n",
    );
    s.push_str(&dump_fmt.replace("{ID}", "heap"));
    s.push_str("run 0\nundump heap\n");

    let mut files = vec![
        DeckFile {
            name: "in.heap".into(),
            contents: s,
        },
        DeckFile {
            name: "plate.stl".into(),
            contents: plate_stl(r_plate, 12),
        },
    ];
    if lift {
        files.push(DeckFile {
            name: "cylinder.stl".into(),
            contents: tube_stl(r_cyl, 0.0, plan.tube_top, 96),
        });
    }
    if let Some(p) = &opts.packing {
        let title = format!("packing from {}", p.source.display());
        files.push(DeckFile {
            name: "packing.data".into(),
            contents: data_file(&p.dump.atoms, case.material.density, b, &title),
        });
    }
    Ok(Deck { files })
}

/// Writes the deck files into `dir` (created if needed). Refuses to overwrite an existing `in.heap`
/// unless `overwrite`, so an earlier deck and its results are not destroyed by accident.
pub fn write_deck(deck: &Deck, dir: &Path, overwrite: bool) -> Result<(), ExportError> {
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let main = dir.join("in.heap");
    if main.exists() && !overwrite {
        return Err(ExportError::Io {
            path: main,
            source: std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "a deck is already there; choose another folder or pass --overwrite",
            ),
        });
    }
    for f in &deck.files {
        let path = dir.join(&f.name);
        std::fs::write(&path, &f.contents).map_err(|source| ExportError::Io { path, source })?;
    }
    Ok(())
}

/// The grains of a dump as repose particles: type k becomes material k − 1 of `materials` (so a
/// LIGGGHTS grain of type 1 is material 0), density from that material, velocities from the dump
/// when it has them (else zero), angular velocities zero, ids kept. The error names the atom.
pub fn particles_from_dump(
    dump: &DumpData,
    materials: &MaterialTable,
) -> Result<Particles, String> {
    let mut p = Particles::default();
    let mut ids = HashSet::new();
    for a in &dump.atoms {
        let m = a
            .kind
            .checked_sub(1)
            .filter(|&m| (m as usize) < materials.materials.len())
            .ok_or_else(|| {
                format!(
                    "atom {} has type {}; types 1..={} are known",
                    a.id,
                    a.kind,
                    materials.materials.len()
                )
            })?;
        if !ids.insert(a.id) {
            return Err(format!("atom id {} appears twice", a.id));
        }
        let v = a.v.unwrap_or([0.0; 3]);
        if !(a.radius.is_finite() && a.radius > 0.0)
            || a.x.iter().chain(v.iter()).any(|c| !c.is_finite())
        {
            return Err(format!(
                "atom {} has a non-finite position or velocity, or a radius ≤ 0",
                a.id
            ));
        }
        let density = materials.materials[m as usize].density;
        p.push(
            a.id,
            m as u16,
            a.radius,
            density,
            DVec3::from_array(a.x),
            DVec3::from_array(v),
            DVec3::ZERO,
        );
    }
    Ok(p)
}

/// A repose scenario that starts from a packing (a dump, e.g. the `settled.dump` of a LIGGGHTS
/// deck or repose's own bed) with the cylinder in place: no fill, no settle. With lift `instant`
/// the cylinder is removed at t = 0 and the run goes to rest; with `speed` it lifts from t = 0. The
/// walls are those of [`Scenario::new`] (plate, cylinder up to the higher of its height and the bed
/// top + d_max). The same packing exported with [`ExportOptions::packing`] gives LIGGGHTS the same
/// initial state.
pub fn scenario_from_packing(case: Case, dump: &DumpData) -> Result<Scenario, String> {
    let mats = scenario::materials(&case);
    let particles = particles_from_dump(dump, &mats)?;
    if particles.is_empty() {
        return Err("the packing has no grains".into());
    }
    let top = (0..particles.len())
        .map(|k| particles.x[k].z + particles.radius[k])
        .fold(0.0, f64::max);
    let d_max = 2.0 * particles.radius.iter().cloned().fold(0.0, f64::max);
    let walls = scenario::apparatus_walls(&case, top + d_max);
    let n = particles.len();
    let mut sim =
        Sim::new(particles, walls, mats, scenario::sim_params(&case)).map_err(|e| e.to_string())?;
    let phase = match case.lift.mode {
        LiftMode::Instant => {
            sim.set_wall_active(scenario::CYLINDER, false);
            Phase::RunToRest
        }
        LiftMode::Speed => {
            sim.set_wall_velocity(scenario::CYLINDER, DVec3::new(0.0, 0.0, case.lift.speed));
            Phase::Lift
        }
    };
    let mut sc = Scenario {
        case,
        sim,
        phase,
        particles_initial: n,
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
        column_top_m: top,
    };
    sc.fill = Some(sc.fill_report());
    Ok(sc)
}

/// What a LIGGGHTS log says: the `REPOSE ...` lines and the run timings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogSummary {
    /// `REPOSE <tag> key=value ...` lines as (tag, key, value).
    pub values: Vec<(String, String, String)>,
    /// Sum of the `Loop time` of every run, s.
    pub loop_seconds: f64,
    /// Sum over runs of steps × atoms (atoms at the end of each run).
    pub particle_steps: f64,
    /// Total steps run.
    pub steps: u64,
    /// MPI ranks (from the `Loop time ... on P procs` lines).
    pub procs: usize,
}

impl LogSummary {
    /// The value of `key` on the last `REPOSE tag` line.
    pub fn get(&self, tag: &str, key: &str) -> Option<&str> {
        self.values
            .iter()
            .rev()
            .find(|(t, k, _)| t == tag && k == key)
            .map(|(_, _, v)| v.as_str())
    }

    /// Particle-steps per second of wall time over all runs.
    pub fn throughput(&self) -> f64 {
        if self.loop_seconds > 0.0 {
            self.particle_steps / self.loop_seconds
        } else {
            0.0
        }
    }
}

/// Parses the screen output / log of a deck run.
pub fn parse_log(text: &str) -> LogSummary {
    let mut out = LogSummary::default();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() >= 2 && w[0] == "REPOSE" {
            for kv in &w[2..] {
                if let Some((k, v)) = kv.split_once('=') {
                    out.values
                        .push((w[1].to_string(), k.to_string(), v.to_string()));
                }
            }
        } else if line.starts_with("Loop time of ") && w.len() >= 11 {
            // Loop time of T on P procs for S steps with A atoms
            let (t, p, st, a) = (
                w[3].parse::<f64>(),
                w[5].parse::<usize>(),
                w[8].parse::<u64>(),
                w[11].parse::<f64>(),
            );
            if let (Ok(t), Ok(p), Ok(st), Ok(a)) = (t, p, st, a) {
                out.loop_seconds += t;
                out.procs = p;
                out.steps += st;
                out.particle_steps += st as f64 * a;
            }
        }
    }
    out
}

/// Whether a `liggghts` executable is on PATH.
pub fn liggghts_available() -> bool {
    std::process::Command::new("liggghts")
        .args(["-log", "none", "-h"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// Runs `in.heap` in `dir` with `np` MPI ranks (`mpirun -np N liggghts -in in.heap`; plain
/// `liggghts` for np = 1), writes its output to `dir/liggghts.out` and returns the parsed log.
pub fn run_deck(dir: &Path, np: usize) -> Result<LogSummary, ExportError> {
    let mut cmd = if np <= 1 {
        std::process::Command::new("liggghts")
    } else {
        let mut c = std::process::Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &np.to_string(),
            "liggghts",
        ]);
        c
    };
    cmd.args(["-in", "in.heap", "-log", "log.liggghts"])
        .current_dir(dir)
        .stdin(std::process::Stdio::null());
    let out = cmd.output().map_err(|e| ExportError::Run {
        dir: dir.to_path_buf(),
        message: format!("cannot start LIGGGHTS ({e}); install it with `apt-get install -y liggghts openmpi-bin`"),
    })?;
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let path = dir.join("liggghts.out");
    std::fs::write(&path, &text).map_err(|source| ExportError::Io { path, source })?;
    let failed = !out.status.success() || text.lines().any(|l| l.starts_with("ERROR"));
    if failed {
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(ExportError::Run {
            dir: dir.to_path_buf(),
            message: format!(
                "exit status {}; last lines:\n{}",
                out.status,
                tail.join("\n")
            ),
        });
    }
    Ok(parse_log(&text))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A case from TOML text, with the default (LIGGGHTS') cdt normalisation.
    fn case(extra: &str) -> Case {
        Case::from_toml_str(extra, "test", &[], false).unwrap()
    }

    #[test]
    fn rolling_only_cdt_is_refused_and_the_default_cdt_is_exported() {
        let spec = Case::from_toml_str(
            "",
            "test",
            &["contact.cdt_normalise=rolling-only".into()],
            false,
        )
        .unwrap();
        let e = export_deck(&spec, &ExportOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("contact.cdt_normalise") && e.contains("full") && e.contains("epsd"),
            "{e}"
        );
        let d = export_deck(&case(""), &ExportOptions::default()).unwrap();
        assert!(d.file("in.heap").unwrap().contains("rolling_friction cdt"));
        let sync = Case::from_toml_str(
            "[numerics]\nsynchronized_verlet = true\n",
            "test",
            &[],
            false,
        )
        .unwrap();
        let e = export_deck(&sync, &ExportOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("numerics.synchronized_verlet"), "{e}");
        // the normalisation does not matter without cdt
        let epsd =
            Case::from_toml_str("[contact]\nrolling = \"epsd\"\n", "test", &[], false).unwrap();
        assert!(export_deck(&epsd, &ExportOptions::default()).is_ok());
    }

    #[test]
    fn seeds_are_primes_above_10000_and_depend_on_the_case_seed() {
        for i in 0..5 {
            let p = liggghts_seed(1, i);
            assert!(p > 10_000 && is_prime(p), "{p}");
        }
        assert_ne!(liggghts_seed(1, 0), liggghts_seed(2, 0));
        assert_ne!(liggghts_seed(1, 0), liggghts_seed(1, 1));
        assert_eq!(liggghts_seed(7, 3), liggghts_seed(7, 3));
    }

    #[test]
    fn plate_stl_covers_the_disc() {
        let stl = plate_stl(0.06, 12);
        let v: Vec<[f64; 3]> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .map(|l| {
                let c: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                [c[0], c[1], c[2]]
            })
            .collect();
        assert_eq!(v.len() % 3, 0);
        // 6·K² triangles for K rings, all counter-clockwise seen from +z
        assert_eq!(v.len() / 3, 6 * 12 * 12);
        let mut area = 0.0;
        for t in v.chunks(3) {
            let a = 0.5
                * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                    - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]));
            assert!(a > 0.0);
            area += a;
            assert!(t
                .iter()
                .all(|p| p[2] == 0.0 && (p[0].hypot(p[1]) <= 0.06 + 1e-12)));
        }
        // the 72-gon inscribed in the circle: area = ½ n r² sin(2π/n)
        let poly = 0.5 * 72.0 * 0.06f64.powi(2) * (std::f64::consts::TAU / 72.0).sin();
        assert!(
            (area - poly).abs() < 1e-12 * poly.max(1.0) + 1e-15,
            "{area} vs {poly}"
        );
    }

    #[test]
    fn tube_faces_are_tangent_to_the_radius() {
        let stl = tube_stl(0.05, 0.0, 0.1, 96);
        let normals: Vec<Vec<f64>> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("facet normal "))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        let verts: Vec<Vec<f64>> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(verts.len(), 3 * normals.len());
        for (n, t) in normals.iter().zip(verts.chunks(3)) {
            // distance of the face plane from the axis = radius (inward normal n: -n·p)
            let d = -(n[0] * t[0][0] + n[1] * t[0][1]);
            assert!((d - 0.05).abs() < 1e-12, "{d}");
            assert!(t.iter().all(|p| (0.0..=0.1 + 1e-12).contains(&p[2])));
        }
    }

    #[test]
    fn continuous_sizes_are_refused_unless_discretised() {
        let c = case("[particles.size]\nkind = \"uniform\"\nd_min = 0.003\nd_max = 0.005\n");
        let e = size_templates(&c.particles.size, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("particles.size") && e.contains("--discretise"),
            "{e}"
        );
        let t = size_templates(&c.particles.size, Some(4)).unwrap();
        assert_eq!(t.len(), 4);
        let mean_cube: f64 = t
            .iter()
            .map(|t| t.number_fraction * t.diameter.powi(3))
            .sum();
        assert!((mean_cube / c.particles.size.mean_cube() - 1.0).abs() < 1e-12);
        assert!(t.windows(2).all(|w| w[1].diameter > w[0].diameter));
        assert!(t.iter().all(|t| (0.003..=0.005).contains(&t.diameter)));
    }

    #[test]
    fn mass_sieve_discretisation_keeps_number_and_volume() {
        let psd = SizeDistribution::Sieve {
            basis: Basis::Mass,
            sizes: vec![0.001, 0.002, 0.004, 0.008],
            fractions: vec![0.2, 0.3, 0.5],
        };
        let t = size_templates(&psd, Some(3)).unwrap();
        assert_eq!(t.len(), 9);
        let total: f64 = t.iter().map(|t| t.number_fraction).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let mean_cube: f64 = t
            .iter()
            .map(|t| t.number_fraction * t.diameter.powi(3))
            .sum();
        assert!(
            (mean_cube / psd.mean_cube() - 1.0).abs() < 1e-9,
            "{mean_cube} vs {}",
            psd.mean_cube()
        );
        // mass fractions of the classes are kept
        let class_mass = |lo: f64, hi: f64| -> f64 {
            t.iter()
                .filter(|t| t.diameter > lo && t.diameter < hi)
                .map(|t| t.number_fraction * t.diameter.powi(3))
                .sum::<f64>()
                / mean_cube
        };
        assert!((class_mass(0.001, 0.002) - 0.2).abs() < 1e-9);
        assert!((class_mass(0.004, 0.008) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn deck_maps_the_contact_model_and_materials() {
        let c = case("[contact]\nrolling = \"epsd\"\neta_r = 0.25\nlimit_force = true\n[walls]\nmu_s = 0.4\n");
        let deck = export_deck(&c, &ExportOptions::default()).unwrap();
        let d = deck.file("in.heap").unwrap();
        assert!(d.contains("pair_style gran model hertz tangential history rolling_friction epsd limitForce on\n"), "{d}");
        assert!(d.contains(
            "coefficientRollingViscousDamping peratomtypepair 2 2.5e-1 2.5e-1 2.5e-1 2.5e-1"
        ));
        assert!(d.contains("coefficientFriction peratomtypepair 2 6e-1 4e-1 4e-1 4e-1"));
        assert!(d.contains("youngsModulus peratomtype 5e6 5e6"));
        assert!(!d.contains("soft_particles"));
        assert!(d.contains("unfix wcyl"));
        assert!(d.contains("dump heap onplate custom 1 heap.dump id type x y z vx vy vz radius"));
        assert!(deck.file("cylinder.stl").is_none());
        let none = case("[contact]\nrolling = \"none\"\n");
        let d = export_deck(&none, &ExportOptions::default()).unwrap().files[0]
            .contents
            .clone();
        assert!(d.contains("pair_style gran model hertz tangential history\n"));
        assert!(!d.contains("coefficientRollingFriction"));
        let soft = case("[material]\nyoungs_modulus = 1e6\n");
        let d = export_deck(&soft, &ExportOptions::default()).unwrap().files[0]
            .contents
            .clone();
        assert!(d.contains("soft_particles  yes"));
    }

    #[test]
    fn lift_at_speed_uses_a_moving_mesh_tube() {
        let c = case("[lift]\nmode = \"speed\"\nspeed = 0.01\n");
        let deck = export_deck(&c, &ExportOptions::default()).unwrap();
        let d = deck.file("in.heap").unwrap();
        assert!(d.contains("fix lift all move/mesh mesh cyl linear 0. 0. 1e-2"));
        assert!(d.contains("meshes plate cyl"));
        assert!(!d.contains("zcylinder"));
        assert!(deck.file("cylinder.stl").is_some());
    }

    #[test]
    fn deck_is_deterministic_and_depends_on_the_seed() {
        let a = export_deck(&case(""), &ExportOptions::default()).unwrap();
        assert_eq!(
            a,
            export_deck(&case(""), &ExportOptions::default()).unwrap()
        );
        let b = export_deck(&case("[numerics]\nseed = 9\n"), &ExportOptions::default()).unwrap();
        assert_ne!(a.files[0], b.files[0]);
    }

    #[test]
    fn packing_outside_the_cylinder_is_refused_with_the_file_name() {
        let atom = |id, x: f64, z: f64| DumpAtom {
            id,
            kind: 1,
            x: [x, 0.0, z],
            v: None,
            radius: 0.002,
        };
        let dump = |atoms| DumpData {
            timestep: 0,
            box_bounds: [[-0.1, 0.1], [-0.1, 0.1], [0.0, 0.2]],
            columns: vec![],
            atoms,
        };
        let opts = |atoms| ExportOptions {
            discretise: None,
            packing: Some(Packing {
                dump: dump(atoms),
                source: "bed.dump".into(),
            }),
        };
        // a lift at speed starts with the cylinder in place: grains must be inside it
        let lift = case("[lift]\nmode = \"speed\"\n");
        let e = export_deck(&lift, &opts(vec![atom(1, 0.0, 0.01), atom(2, 0.049, 0.01)]))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("bed.dump:") && e.contains("atom 2") && e.contains("cylinder"),
            "{e}"
        );
        // instant removal: the cylinder is never there, a heap on the plate is a valid start
        let instant = case("");
        assert!(export_deck(
            &instant,
            &opts(vec![atom(1, 0.0, 0.01), atom(2, 0.055, 0.002)])
        )
        .is_ok());
        let e = export_deck(
            &instant,
            &opts(vec![atom(1, 0.0, 0.01), atom(3, 0.0, -0.001)]),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("atom 3") && e.contains("above the plate"), "{e}");
        // a heavy grain at the bottom of a tall bed sinks a little into the soft plate: 6 % of its
        // radius is a settled state, 30 % is not
        let sunk = |depth: f64| opts(vec![atom(1, 0.0, 0.01), atom(4, 0.01, 0.002 - depth)]);
        assert!(export_deck(&instant, &sunk(0.06 * 0.002)).is_ok());
        let e = export_deck(&instant, &sunk(0.3 * 0.002))
            .unwrap_err()
            .to_string();
        assert!(e.contains("atom 4"), "{e}");
    }

    #[test]
    fn packing_becomes_a_data_file() {
        let c = case("");
        let atoms = vec![
            DumpAtom {
                id: 4,
                kind: 1,
                x: [0.01, -0.02, 0.002],
                v: Some([0.0, 0.0, -0.1]),
                radius: 0.002,
            },
            DumpAtom {
                id: 9,
                kind: 1,
                x: [-0.013, 0.0, 0.006],
                v: None,
                radius: 0.002,
            },
        ];
        let dump = DumpData {
            timestep: 0,
            box_bounds: [[0.0; 2]; 3],
            columns: vec![],
            atoms,
        };
        let opts = ExportOptions {
            discretise: None,
            packing: Some(Packing {
                dump,
                source: "bed.dump".into(),
            }),
        };
        let deck = export_deck(&c, &opts).unwrap();
        let d = deck.file("in.heap").unwrap();
        assert!(d.contains("read_data       packing.data") && !d.contains("insert/pack"));
        let data = deck.file("packing.data").unwrap();
        assert!(data.contains("2 atoms\n2 atom types"));
        assert!(
            data.contains("\n4 1 4e-3 2.12e3 1e-2 -2e-2 2e-3\n"),
            "{data}"
        );
        assert!(
            data.contains("Velocities\n\n4 0e0 0e0 -1e-1 0 0 0\n9 0e0 0e0 0e0 0 0 0\n"),
            "{data}"
        );
    }

    #[test]
    fn log_parsing_reads_values_and_timings() {
        let log = "REPOSE final on_plate=321 atoms=400\n\
                   Loop time of 2.5 on 2 procs for 1000 steps with 400 atoms, finish time x\n\
                   Loop time of 0.5 on 2 procs for 500 steps with 200 atoms\n";
        let s = parse_log(log);
        assert_eq!(s.get("final", "on_plate"), Some("321"));
        assert_eq!(s.steps, 1500);
        assert_eq!(s.procs, 2);
        assert!((s.throughput() - (400_000.0 + 100_000.0) / 3.0).abs() < 1e-9);
    }
}
