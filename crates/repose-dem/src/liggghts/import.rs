//! LIGGGHTS output back into repose: the grains of a dump as particles, and a scenario that
//! starts from such a packing (the other half of a cross-check).
use crate::case::{Case, LiftMode};
use crate::dump::DumpData;
use crate::material::MaterialTable;
use crate::particles::Particles;
use crate::scenario::{self, Phase, Scenario};
use glam::DVec3;
use std::collections::HashSet;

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
/// top + d_max). The same packing exported with [`super::ExportOptions::packing`] gives LIGGGHTS the same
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
    let phase = match case.lift.mode {
        LiftMode::Instant => Phase::RunToRest,
        LiftMode::Speed => Phase::Lift,
    };
    let lift_speed = case.lift.speed;
    let mut sc = Scenario::from_particles(case, particles, top, top + d_max, phase)
        .map_err(|e| e.to_string())?;
    match phase {
        Phase::Lift => sc
            .sim
            .set_wall_velocity(scenario::CYLINDER, DVec3::new(0.0, 0.0, lift_speed)),
        _ => sc.sim.set_wall_active(scenario::CYLINDER, false),
    }
    sc.fill = Some(sc.fill_report());
    Ok(sc)
}
