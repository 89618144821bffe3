//! Case files: defaults, errors naming the file / line / key, overrides, round trip, examples.
use repose_dem::case::{Case, CaseError};
use repose_dem::psd::SizeDistribution;
use repose_dem::rolling::RollingModel;
use std::path::{Path, PathBuf};

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name)
}

fn err(text: &str) -> String {
    Case::from_toml_str(text, "bad.toml", &[], false)
        .unwrap_err()
        .to_string()
}

#[test]
fn malformed_toml_reports_file_line_and_column() {
    let e = err("[friction]\nmu_s = 0.5\nmu_r = = 0.3\n");
    assert!(e.starts_with("bad.toml: line 3, column "), "{e}");
}

#[test]
fn unknown_keys_are_named_with_their_line() {
    let e = err("[friction]\nmu_s = 0.5\nmu_x = 0.3\n");
    assert!(
        e.contains("unknown field `mu_x`") && e.contains("bad.toml: line 3, column 1"),
        "{e}"
    );
    let e = err("[frition]\nmu_s = 0.5\n");
    assert!(e.contains("unknown field `frition`"), "{e}");
    let e = err("[particles.size]\nkind = \"constant\"\nd = 0.004\nd_max = 0.005\n");
    assert!(e.contains("d_max"), "{e}");
}

#[test]
fn negative_diameter_names_the_key_and_range() {
    let e = err("[particles]\nsize = { kind = \"constant\", d = -0.004 }\n");
    assert!(e.contains("`particles.size.d`") && e.contains("> 0"), "{e}");
}

#[test]
fn out_of_range_values_name_the_key_and_the_allowed_range() {
    for (text, key, range) in [
        (
            "[contact]\nrestitution = 1.5",
            "contact.restitution",
            "(0, 1]",
        ),
        (
            "[contact]\nrestitution = 0.0",
            "contact.restitution",
            "(0, 1]",
        ),
        ("[friction]\nmu_s = -0.1", "friction.mu_s", "≥ 0"),
        ("[walls]\nmu_r = -1.0", "walls.mu_r", "≥ 0"),
        (
            "[material]\npoisson_ratio = 0.6",
            "material.poisson_ratio",
            "[0, 0.5)",
        ),
        (
            "[geometry]\nplate_diameter = 0.05",
            "geometry.plate_diameter",
            "≥ geometry.cylinder_diameter",
        ),
        (
            "[numerics]\nrebuild_budget = -0.5",
            "numerics.rebuild_budget",
            "[0, 4]",
        ),
        (
            "[numerics]\nremove_below_z = 0.1",
            "numerics.remove_below_z",
            "< 0",
        ),
        (
            "[particles]\ncount = 10\nfill_height = 0.05",
            "particles.count",
            "give one of them",
        ),
        (
            "[rest]\nmin_s = 2.0\nmax_s = 1.0",
            "rest.max_s",
            "≥ rest.min_s",
        ),
    ] {
        let e = err(text);
        assert!(
            e.contains(&format!("`{key}`")) && e.contains(range),
            "{text}: {e}"
        );
    }
}

#[test]
fn a_time_step_above_half_the_rayleigh_time_needs_force() {
    // d = 4 mm: T_R ≈ 2.3e-4 s, so dt = 2e-4 s is above 0.5 T_R.
    let text = "[numerics]\ndt = 2e-4\n";
    let e = err(text);
    assert!(
        e.contains("`numerics.dt`") && e.contains("0.5 T_R") && e.contains("--force"),
        "{e}"
    );
    let forced = Case::from_toml_str(text, "t", &[], true).unwrap();
    assert_eq!(forced.dt(), 2e-4);
    assert!(Case::from_toml_str("[numerics]\ndt = 2e-4\nforce = true\n", "t", &[], false).is_ok());
    assert!(Case::from_toml_str("[numerics]\ndt = 1e-4\n", "t", &[], false).is_ok());
}

#[test]
fn set_overrides_apply_before_validation() {
    let sets = [
        "friction.mu_s=0.45".to_string(),
        "contact.rolling=epsd".into(),
        "particles.count=500".into(),
    ];
    let c = Case::from_toml_str("[friction]\nmu_s = 0.6\n", "t", &sets, false).unwrap();
    assert_eq!(c.friction.mu_s, 0.45);
    assert_eq!(c.contact.rolling, RollingModel::Epsd);
    assert_eq!(c.particles.count, Some(500));
    assert_eq!(
        c.walls.mu_s,
        Some(0.45),
        "wall friction follows the grain friction"
    );
    let e = Case::from_toml_str("", "t", &["friction.mu_s=-1".into()], false).unwrap_err();
    assert!(
        matches!(e, CaseError::Invalid { ref key, .. } if key == "friction.mu_s"),
        "{e}"
    );
    let e = Case::from_toml_str("", "t", &["friction.mu_q=1".into()], false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mu_q"), "{e}");
    let e = Case::from_toml_str("", "t", &["friction".into()], false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("key=value"), "{e}");
}

#[test]
fn the_resolved_case_reloads_identically() {
    for name in ["coke-4mm.toml", "coke-psd.toml", "demo.toml"] {
        let c = Case::load(&example(name), &[], false).unwrap();
        let text = c.to_toml();
        let back = Case::from_toml_str(&text, "case.toml", &[], false).unwrap();
        assert_eq!(c, back, "{name}");
        assert_eq!(back.to_toml(), text);
        assert!(text.contains("dt = "), "dt is written out");
    }
}

#[test]
fn missing_file_is_named() {
    let e = Case::load(Path::new("/nonexistent/case.toml"), &[], false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/case.toml"), "{e}");
}

#[test]
fn examples_match_the_source_study() {
    let c = Case::load(&example("coke-4mm.toml"), &[], false).unwrap();
    assert_eq!(c.particles.count, Some(12_315));
    assert_eq!(c.particles.size, SizeDistribution::Constant { d: 0.004 });
    assert_eq!(
        (c.friction.mu_s, c.friction.mu_r, c.contact.rolling),
        (0.6, 0.3, RollingModel::Cdt)
    );
    // SPEC §3: T_R ≈ 2.3e-4 s for d = 4 mm, dt = 0.15 T_R.
    assert!((c.rayleigh_time() - 2.3e-4).abs() < 0.05e-4);

    // The sieve table: a cylinder filled to the rim at solid fraction 0.6 holds ≈ 262,560 grains.
    let p = Case::load(&example("coke-psd.toml"), &[], false).unwrap();
    let g = &p.geometry;
    let volume =
        std::f64::consts::PI * (0.5 * g.cylinder_diameter).powi(2) * g.cylinder_height * 0.6;
    let n = volume / p.particles.size.mean_volume();
    assert!((n / 262_560.0 - 1.0).abs() < 0.01, "{n} grains");
    assert_eq!(p.particles.count, Some(262_560));
    assert_eq!(
        (p.particles.size.d_min(), p.particles.size.d_max()),
        (0.001, 0.013)
    );

    let d = Case::load(&example("demo.toml"), &[], false).unwrap();
    assert!((2000..=3000).contains(&d.particles.count.unwrap()));
    assert_eq!(d.geometry, repose_dem::case::Geometry::default());
}

#[test]
fn the_lift_and_crosscheck_examples_are_what_their_headers_say() {
    // the lab lift: the 4 mm case, only the lift differs
    let base = Case::load(&example("coke-4mm.toml"), &[], false).unwrap();
    let mut lift = Case::load(&example("coke-4mm-lift.toml"), &[], false).unwrap();
    assert_eq!(lift.lift.mode, repose_dem::case::LiftMode::Speed);
    assert_eq!(lift.lift.speed, 0.005);
    lift.lift = base.lift.clone();
    lift.name = base.name.clone();
    assert_eq!(lift, base);

    // the polydisperse cross-check: 1–13 mm, number-mean volume 12.6 mm³, ~80 mm settled bed
    // at solid fraction 0.6 in the Ø 100 mm cylinder, and exportable to LIGGGHTS as it stands
    let p = Case::load(&example("crosscheck-psd.toml"), &[], false).unwrap();
    let v = p.particles.size.mean_volume();
    assert!((v * 1e9 - 12.6).abs() < 0.1, "{} mm³", v * 1e9);
    let n = p.particles.count.unwrap() as f64;
    let bed = n * v / (0.6 * std::f64::consts::PI * 0.05f64.powi(2));
    assert!((0.07..0.09).contains(&bed), "{bed} m");
    assert_eq!(
        (p.particles.size.d_min(), p.particles.size.d_max()),
        (0.001, 0.013)
    );
    repose_dem::liggghts::check_model(&p).unwrap();
    repose_dem::liggghts::check_model(&base).unwrap();
}
