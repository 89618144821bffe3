//! The layout of a deck, derived from the case once: particle templates, grain count, the fill
//! column, the cylinder's height and the simulation box; and the checks of a packing to start from.
use super::data_file::SimBox;
use super::sizes::{size_templates, SizeTemplate};
use super::{ExportError, ExportOptions, Packing, FILL_SOLID_FRACTION, GRAIN_TYPE};
use crate::case::{Case, LiftMode};
use std::collections::HashSet;

/// Everything the deck text needs, derived from the case once.
pub(super) struct Plan {
    /// The particle templates (one per discrete size).
    pub templates: Vec<SizeTemplate>,
    /// Grains in the deck.
    pub n: usize,
    /// Largest template diameter, m.
    pub d_max: f64,
    /// Time step, s.
    pub dt: f64,
    /// Top of the insertion column (LIGGGHTS fill) or of the packing's highest grain, m.
    pub column_top: f64,
    /// Top of the insertion region (LIGGGHTS fill) or the packing's top + d_max, m.
    pub fill_top: f64,
    /// Height of the cylinder tube: the higher of the fill top and the cylinder height, m.
    pub tube_top: f64,
    /// The simulation box.
    pub sim_box: SimBox,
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
pub(super) fn plan(case: &Case, opts: &ExportOptions) -> Result<Plan, ExportError> {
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

#[cfg(test)]
mod tests {
    use super::super::tests::case;
    use super::super::{export_deck, ExportOptions, Packing};
    use crate::dump::{DumpAtom, DumpData};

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
}
