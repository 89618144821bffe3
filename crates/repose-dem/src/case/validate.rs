//! The range checks of a case, one function per case section, run in the order of the case file;
//! the first value out of range is the error, naming its key and what is allowed.
use super::{Case, CaseError, StopOn, MAX_COUNT, MIN_DT_FRACTION};
use crate::timestep::MAX_DT_FRACTION;

impl Case {
    /// Checks every value against its allowed range; the error names the key.
    pub fn validate(&self, origin: &str) -> Result<(), CaseError> {
        let v = Validator { origin };
        self.validate_material(&v)?;
        self.validate_contact(&v)?;
        self.validate_friction(&v)?;
        self.validate_walls(&v)?;
        self.validate_geometry(&v)?;
        self.validate_particles(&v)?;
        self.validate_numerics(&v)?;
        self.validate_rest_criteria(&v)?;
        self.validate_measure(&v)?;
        self.validate_lift(&v)?;
        self.validate_output(&v)
    }

    /// `[material]`. Upper bounds beyond any solid (osmium 22.6 t/m³, diamond 1.2 TPa): larger
    /// values are typos, and extreme ratios underflow the Rayleigh time to 0.
    fn validate_material(&self, v: &Validator) -> Result<(), CaseError> {
        let m = &self.material;
        v.check(
            "material.density",
            m.density,
            m.density >= 1.0 && m.density <= 1e5,
            "must be in [1, 1e5] kg/m³",
        )?;
        v.check(
            "material.youngs_modulus",
            m.youngs_modulus,
            m.youngs_modulus >= 1.0 && m.youngs_modulus <= 1e13,
            "must be in [1, 1e13] Pa",
        )?;
        v.check(
            "material.poisson_ratio",
            m.poisson_ratio,
            (0.0..0.5).contains(&m.poisson_ratio),
            "must be in [0, 0.5)",
        )
    }

    /// `[contact]`.
    fn validate_contact(&self, v: &Validator) -> Result<(), CaseError> {
        let c = &self.contact;
        v.check(
            "contact.restitution",
            c.restitution,
            c.restitution > 0.0 && c.restitution <= 1.0,
            "must be in (0, 1]",
        )?;
        v.check("contact.eta_r", c.eta_r, c.eta_r >= 0.0, "must be ≥ 0")
    }

    /// `[friction]`.
    fn validate_friction(&self, v: &Validator) -> Result<(), CaseError> {
        v.check(
            "friction.mu_s",
            self.friction.mu_s,
            self.friction.mu_s >= 0.0,
            "must be ≥ 0",
        )?;
        v.check(
            "friction.mu_r",
            self.friction.mu_r,
            self.friction.mu_r >= 0.0,
            "must be ≥ 0",
        )
    }

    /// `[walls]`: only the values given (the others default to the grain values).
    fn validate_walls(&self, v: &Validator) -> Result<(), CaseError> {
        if let Some(x) = self.walls.mu_s {
            v.check("walls.mu_s", x, x >= 0.0, "must be ≥ 0")?;
        }
        if let Some(x) = self.walls.mu_r {
            v.check("walls.mu_r", x, x >= 0.0, "must be ≥ 0")?;
        }
        if let Some(x) = self.walls.restitution {
            v.check(
                "walls.restitution",
                x,
                x > 0.0 && x <= 1.0,
                "must be in (0, 1]",
            )?;
        }
        Ok(())
    }

    /// `[geometry]`.
    fn validate_geometry(&self, v: &Validator) -> Result<(), CaseError> {
        let g = &self.geometry;
        v.check(
            "geometry.cylinder_diameter",
            g.cylinder_diameter,
            g.cylinder_diameter > 0.0,
            "must be > 0 m",
        )?;
        v.check(
            "geometry.cylinder_height",
            g.cylinder_height,
            g.cylinder_height > 0.0,
            "must be > 0 m",
        )?;
        v.check(
            "geometry.plate_diameter",
            g.plate_diameter,
            g.plate_diameter >= g.cylinder_diameter,
            &format!(
                "must be ≥ geometry.cylinder_diameter = {} m",
                g.cylinder_diameter
            ),
        )
    }

    /// `[particles]`: the size distribution, one of count and fill height, the solid fraction,
    /// and grains that fit into the cylinder.
    fn validate_particles(&self, v: &Validator) -> Result<(), CaseError> {
        let p = &self.particles;
        if let Err(e) = p.size.validate() {
            return Err(v.invalid(format!("particles.size.{}", e.key), e.message));
        }
        match (p.count, p.fill_height) {
            (Some(_), Some(_)) => {
                return Err(v.invalid(
                    "particles.count".into(),
                    "and `particles.fill_height` are both given; give one of them".into(),
                ))
            }
            (Some(n), None) => v.check(
                "particles.count",
                n as f64,
                (1..=MAX_COUNT).contains(&n),
                &format!("must be in 1..={MAX_COUNT} (contact pairs are indexed with 32 bits)"),
            )?,
            (None, Some(h)) => v.check("particles.fill_height", h, h > 0.0, "must be > 0 m")?,
            (None, None) => {}
        }
        v.check(
            "particles.solid_fraction",
            p.solid_fraction,
            p.solid_fraction > 0.0 && p.solid_fraction <= 0.74,
            "must be in (0, 0.74]",
        )?;
        let d_max = p.size.d_max();
        let cylinder = self.geometry.cylinder_diameter;
        if d_max >= cylinder {
            return Err(v.invalid(
                "particles.size".into(),
                format!(
                    "has grains of {d_max} m that do not fit into the cylinder of diameter {cylinder} m"
                ),
            ));
        }
        Ok(())
    }

    /// `[numerics]`: the time step against the Rayleigh time, the skin, the blow-up bound, the
    /// removal height, the check interval and the seed.
    fn validate_numerics(&self, v: &Validator) -> Result<(), CaseError> {
        let n = &self.numerics;
        v.check(
            "numerics.dt_fraction",
            n.dt_fraction,
            n.dt_fraction > 0.0 && (n.dt_fraction <= MAX_DT_FRACTION || n.force),
            "must be in (0, 0.5] (or set numerics.force = true)",
        )?;
        let t_r = self.rayleigh_time();
        if let Some(dt) = n.dt {
            v.check("numerics.dt", dt, dt > 0.0, "must be > 0 s")?;
            let max = MAX_DT_FRACTION * t_r;
            if dt > max && !n.force {
                return Err(v.invalid(
                    "numerics.dt".into(),
                    format!(
                        "= {dt} s is above 0.5 T_R = {max:.4e} s (Rayleigh time {t_r:.4e} s of the smallest grain); allowed (0, {max:.4e}] s — use --force or numerics.force = true to run anyway",
                    ),
                ));
            }
        }
        v.check(
            "numerics.skin",
            n.skin,
            n.skin > 0.0 && n.skin <= 1.0,
            "must be in (0, 1] (fraction of the smallest diameter)",
        )?;
        v.check(
            "numerics.rebuild_budget",
            n.rebuild_budget,
            (0.0..=4.0).contains(&n.rebuild_budget),
            "must be in [0, 4] (fraction of the smallest diameter; 0: the classic rule)",
        )?;
        v.check(
            "numerics.max_speed",
            n.max_speed,
            n.max_speed > 0.0,
            "must be > 0 m/s",
        )?;
        v.check(
            "numerics.remove_below_z",
            n.remove_below_z,
            n.remove_below_z < 0.0,
            "must be < 0 m (below the plate top)",
        )?;
        let dt = self.dt();
        // A step so small that the run would never end (or one that underflows to 0).
        let (dt_key, dt_value) = match n.dt {
            Some(dt) => ("numerics.dt", dt),
            None => ("numerics.dt_fraction", n.dt_fraction),
        };
        v.check(
            dt_key,
            dt_value,
            dt > 0.0 && dt >= MIN_DT_FRACTION * t_r,
            &format!(
                "the time step must be ≥ {MIN_DT_FRACTION:e} T_R = {:.4e} s (a smaller one would take forever)",
                MIN_DT_FRACTION * t_r
            ),
        )?;
        v.check(
            "numerics.check_interval_s",
            n.check_interval_s,
            n.check_interval_s >= dt,
            &format!("must be ≥ dt = {dt:.4e} s"),
        )?;
        if n.seed > i64::MAX as u64 {
            return Err(v.invalid(
                "numerics.seed".into(),
                format!("= {} must be ≤ {}", n.seed, i64::MAX),
            ));
        }
        Ok(())
    }

    /// `[settle]` and `[rest]`: the kinetic-energy criteria.
    fn validate_rest_criteria(&self, v: &Validator) -> Result<(), CaseError> {
        for (sec, c) in [("settle", self.settle()), ("rest", self.rest())] {
            v.check(&format!("{sec}.ke"), c.ke, c.ke > 0.0, "must be > 0 J")?;
            v.check(
                &format!("{sec}.min_s"),
                c.min_s,
                c.min_s >= 0.0,
                "must be ≥ 0 s",
            )?;
            v.check(
                &format!("{sec}.max_s"),
                c.max_s,
                c.max_s >= c.min_s,
                &format!("must be ≥ {sec}.min_s = {} s", c.min_s),
            )?;
            v.check(
                &format!("{sec}.hold_s"),
                c.hold_s,
                c.hold_s >= 0.0,
                "must be ≥ 0 s",
            )?;
        }
        Ok(())
    }

    /// `[measure]`, and `rest.stop_on = "angles"`, which needs the heap measured during the run.
    fn validate_measure(&self, v: &Validator) -> Result<(), CaseError> {
        let ms = &self.measure;
        v.check(
            "measure.views",
            ms.views as f64,
            (1..=360).contains(&ms.views),
            "must be in 1..=360",
        )?;
        for (key, x) in [
            ("measure.px_per_mm", ms.px_per_mm),
            ("measure.history_px_per_mm", ms.history_px_per_mm),
        ] {
            v.check(key, x, x > 0.0 && x <= 200.0, "must be in (0, 200] px/mm")?;
        }
        v.check(
            "measure.interval_s",
            ms.interval_s,
            ms.interval_s >= 0.0,
            "must be ≥ 0 s (0 = off)",
        )?;
        v.check(
            "measure.settle_tol_deg",
            ms.settle_tol_deg,
            ms.settle_tol_deg > 0.0,
            "must be > 0°",
        )?;
        v.check(
            "measure.settle_window_s",
            ms.settle_window_s,
            ms.settle_window_s > 0.0 && ms.settle_window_s >= ms.interval_s,
            &format!(
                "must be > 0 s and ≥ measure.interval_s = {} s",
                ms.interval_s
            ),
        )?;
        if self.rest.stop_on == StopOn::Angles && ms.interval_s == 0.0 {
            return Err(v.invalid(
                "rest.stop_on".into(),
                "= \"angles\" needs the heap measured during the run: set measure.interval_s > 0"
                    .into(),
            ));
        }
        Ok(())
    }

    /// `[lift]`.
    fn validate_lift(&self, v: &Validator) -> Result<(), CaseError> {
        let l = &self.lift;
        v.check("lift.speed", l.speed, l.speed > 0.0, "must be > 0 m/s")?;
        v.check(
            "lift.clearance",
            l.clearance,
            l.clearance >= 0.0,
            "must be ≥ 0 m",
        )
    }

    /// `[output]`.
    fn validate_output(&self, v: &Validator) -> Result<(), CaseError> {
        let o = &self.output;
        v.check(
            "output.vtk_interval_s",
            o.vtk_interval_s,
            o.vtk_interval_s >= 0.0,
            "must be ≥ 0 s (0 = off)",
        )?;
        v.check(
            "output.checkpoint_interval_s",
            o.checkpoint_interval_s,
            o.checkpoint_interval_s >= 0.0,
            "must be ≥ 0 s (0 = off)",
        )?;
        v.check(
            "output.progress_interval_s",
            o.progress_interval_s,
            o.progress_interval_s >= 0.0,
            "must be ≥ 0 s",
        )
    }
}

/// Range checks that name the key.
struct Validator<'a> {
    origin: &'a str,
}

impl Validator<'_> {
    /// `Ok` when `ok` holds and `value` is finite, else the error naming `key` and `allowed`.
    fn check(&self, key: &str, value: f64, ok: bool, allowed: &str) -> Result<(), CaseError> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(key.into(), format!("= {value} is out of range: {allowed}")))
        }
    }

    /// The error for `key` with `message`.
    fn invalid(&self, key: String, message: String) -> CaseError {
        CaseError::Invalid {
            origin: self.origin.into(),
            key,
            message,
        }
    }
}
