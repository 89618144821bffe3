//! The deck itself: `in.heap` built section by section (header, setup, materials, walls,
//! diagnostics, fill and settle, cylinder removal or lift, run to rest, final dump), the files it
//! reads, and writing the deck folder.
use super::data_file::data_file;
use super::model::{check_model, material_commands, model_settings, model_words};
use super::plan::{plan, Plan};
use super::stl::{plate_stl, tube_stl};
use super::{num, Deck, DeckFile, ExportError, ExportOptions, GRAIN_TYPE, WALL_TYPE};
use crate::case::{Case, LiftMode, RestCriterion};
use std::fmt::Write as _;
use std::path::Path;

/// Builds the deck of a resolved case.
pub fn export_deck(case: &Case, opts: &ExportOptions) -> Result<Deck, ExportError> {
    check_model(case)?;
    let plan = plan(case, opts)?;
    let lift = case.lift.mode == LiftMode::Speed;
    let from_packing = opts.packing.is_some();
    let mut s = header(case, &plan, lift);
    s.push_str(&setup(case, &plan, from_packing));
    s.push_str(&material_commands(case));
    s.push_str(&contact_and_walls(case, lift));
    s.push_str(&diagnostics(case, plan.dt));
    if from_packing {
        s.push_str("# ---- start from the given packing (packing.data): no fill, no settle\n\n");
    } else {
        s.push_str(&fill_and_settle(case, &plan));
    }
    s.push_str(&removal(case, &plan, lift));
    s.push_str(&run_to_rest_and_dump(case, plan.dt));

    let r_plate = 0.5 * case.geometry.plate_diameter;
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
            contents: tube_stl(
                0.5 * case.geometry.cylinder_diameter,
                0.0,
                plan.tube_top,
                96,
            ),
        });
    }
    if let Some(p) = &opts.packing {
        let title = format!("packing from {}", p.source.display());
        files.push(DeckFile {
            name: "packing.data".into(),
            contents: data_file(&p.dump.atoms, case.material.density, &plan.sim_box, &title),
        });
    }
    Ok(Deck {
        files,
        column_top_m: plan.column_top,
    })
}

/// The comment block at the top of `in.heap`: what the deck does and how to run it.
fn header(case: &Case, plan: &Plan, lift: bool) -> String {
    format!(
        "# LIGGGHTS 3.8 deck written by repose export-liggghts{name}\n\
         # Cylinder-lift heap test (SPEC.md): fill, settle, {removal}, run to rest, dump the heap.\n\
         # Run:  cd THIS_DIR && mpirun -np N liggghts -in in.heap    (output: heap.dump, settled.dump)\n\
         # {n} grains, dt = {dt} s, rolling {rolling:?}, mu_s {mus}, mu_r {mur}\n\n",
        name = if case.name.is_empty() { String::new() } else { format!(": {}", case.name) },
        removal = if lift { format!("lift at {} m/s", case.lift.speed) } else { "instant cylinder removal".into() },
        n = plan.n,
        dt = num(plan.dt),
        rolling = case.contact.rolling,
        mus = case.friction.mu_s,
        mur = case.friction.mu_r,
    )
}

/// Units, atom style, the box (or the packing that defines it) and the neighbour list.
fn setup(case: &Case, plan: &Plan, from_packing: bool) -> String {
    let b = &plan.sim_box;
    let mut s = format!(
        "variable dt index {}\n\n\
         atom_style      granular\n\
         atom_modify     map array\n\
         boundary        f f f\n\
         newton          off\n\
         communicate     single vel yes\n\
         units           si\n\
         processors      * * 1\n",
        num(plan.dt)
    );
    if from_packing {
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
        num(case.skin())
    );
    s
}

/// The pair style, gravity and the walls: the plate mesh, and the cylinder as a primitive wall
/// (instant removal) or as a second mesh sharing the one mesh wall fix (a lift at speed).
fn contact_and_walls(case: &Case, lift: bool) -> String {
    let model = format!("{}{}", model_words(case), model_settings(case));
    let mut s = format!(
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
            num(0.5 * case.geometry.cylinder_diameter),
            model_settings(case)
        );
    }
    s
}

/// The quantities the rest criteria and the `REPOSE` lines read ([`KE_ALL`], [`KE_PLATE`], the
/// grains on the plate, the highest grain top), the thermo output and the integrator.
fn diagnostics(case: &Case, dt: f64) -> String {
    format!(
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
        r_plate = num(0.5 * case.geometry.plate_diameter),
        ci = steps(case.numerics.check_interval_s, dt),
    )
}

/// The `dump_modify` line of dump `id`: sorted by id, every float with 17 significant digits (so
/// repose reads the positions back exactly).
fn dump_format(id: &str) -> String {
    format!("dump_modify {id} sort id format \"%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g\"\n")
}

/// LIGGGHTS' own fill (one template per size, inserted at random without overlap in a loose
/// column inside the cylinder), the settle loop and the `settled.dump` of the bed.
fn fill_and_settle(case: &Case, plan: &Plan) -> String {
    let seed = case.numerics.seed;
    let r_cyl = 0.5 * case.geometry.cylinder_diameter;
    let mut s = format!(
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
         print \"REPOSE inserted atoms=${{natoms}} of {} column_top={}\"\n\n\
         # ---- settle with the cylinder in place\n",
        liggghts_seed(seed, 1),
        plan.templates.len(),
        liggghts_seed(seed, 2),
        plan.n,
        plan.n,
        num(plan.column_top)
    );
    rest_loop(&mut s, "settle", KE_ALL, &case.settle(), case, plan.dt);
    s.push_str("dump settled all custom 1 settled.dump id type x y z vx vy vz radius\n");
    s.push_str(&dump_format("settled"));
    s.push_str("run 0\nundump settled\n\n");
    s
}

/// The end of the cylinder: a lift of the mesh tube at `lift.speed` until its lower edge clears
/// the highest grain top by `lift.clearance` (or passes the column top), or its instant removal.
fn removal(case: &Case, plan: &Plan, lift: bool) -> String {
    if !lift {
        return "# ---- remove the cylinder at once\nunfix wcyl\n\n".into();
    }
    format!(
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
        ci = steps(case.numerics.check_interval_s, plan.dt),
    )
}

/// The run to rest and the final `heap.dump` of the grains on the plate.
fn run_to_rest_and_dump(case: &Case, dt: f64) -> String {
    let mut s = String::from("# ---- run to rest\n");
    rest_loop(&mut s, "rest", KE_PLATE, &case.rest(), case, dt);
    s.push_str(
        "\n# ---- the heap: grains above the plate top, centre within the plate radius + own radius\n\
         group onplate variable onp\n\
         variable nheap equal count(onplate)\n\
         print \"REPOSE final on_plate=${nheap} atoms=${natoms}\"\n\
         dump heap onplate custom 1 heap.dump id type x y z vx vy vz radius\n",
    );
    s.push_str(&dump_format("heap"));
    s.push_str("run 0\nundump heap\n");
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
/// criterion, as repose's [`Scenario::ke_per_particle`](crate::scenario::Scenario::ke_per_particle) while settling).
pub const KE_ALL: &str = "keall";
/// Deck variable: mean translational kinetic energy per grain over the grains on the plate, J (the
/// run-to-rest criterion, as repose's [`Scenario::ke_per_particle`](crate::scenario::Scenario::ke_per_particle) after the lift).
pub const KE_PLATE: &str = "keplate";

/// Whether `n` is prime (trial division; n is small).
fn is_prime(n: u64) -> bool {
    if n < 2 {
        return false;
    }
    let mut k = 2;
    while k * k <= n {
        if n.is_multiple_of(k) {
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

#[cfg(test)]
mod tests {
    use super::super::tests::case;
    use super::*;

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
}
