//! The contact model and materials of a case as LIGGGHTS commands, and the options LIGGGHTS 3.8
//! has no equivalent for (refused, naming the setting).
use super::{num, ExportError, LIGGGHTS_MIN_MODULUS};
use crate::case::{Case, StopOn};
use crate::material::CdtNormalise;
use crate::rolling::RollingModel;
use std::fmt::Write as _;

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
pub(super) fn model_settings(case: &Case) -> &'static str {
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

#[cfg(test)]
mod tests {
    use super::super::tests::case;
    use super::super::{export_deck, ExportOptions};
    use crate::case::Case;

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
}
