//! Measuring a simulated heap with the unchanged photo pipeline: the grains on the
//! plate are rendered into the views of SPEC.md §5 and those images go through
//! `repose_vision::measure_views`, exactly as photos do. Used at intervals during the run to rest
//! (angle versus time, [`HistoryEntry`], and the angle stop rule [`angles_settled`]) and once at
//! the end ([`write_final`]: views/, overlays/, measurement.json).
use crate::measure::{overlay_names, SUMMARY_NAME};
use anyhow::{Context, Result};
use image::DynamicImage;
use repose_dem::case::Case;
use repose_dem::scenario::Scenario;
use repose_vision::overlay::draw_overlay;
use repose_vision::plot::summary_plot;
use repose_vision::render::{try_render_images, Sphere};
use repose_vision::result::{HeapMeasurement, MeanStd};
use repose_vision::{measure_views, MeasureOptions, Method, Stored};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Folder of the final views in a run folder.
pub const VIEWS_DIR: &str = "views";
/// Folder of the overlays (one per view, and summary.png) in a run folder.
pub const OVERLAYS_DIR: &str = "overlays";
/// The final measurement (the JSON of `repose measure --json`).
pub const MEASUREMENT_JSON: &str = "measurement.json";

/// The grains on the plate as spheres (metres), in particle order.
pub fn heap_spheres(s: &Scenario) -> Vec<Sphere> {
    s.heap_spheres()
        .into_iter()
        .map(|(c, r)| Sphere {
            center: c.to_array(),
            radius: r,
        })
        .collect()
}

/// Dump atoms as spheres, coordinates and radii times `metres_per_unit` (1 for SI dumps).
pub fn atom_spheres(atoms: &[repose_dem::dump::DumpAtom], metres_per_unit: f64) -> Vec<Sphere> {
    let k = metres_per_unit;
    atoms
        .iter()
        .map(|a| Sphere {
            center: [a.x[0] * k, a.x[1] * k, a.x[2] * k],
            radius: a.radius * k,
        })
        .collect()
}

/// The pipeline options for a simulated heap: the defaults of `repose measure`, with the
/// case's plate diameter.
pub fn measure_options(plate_diameter_mm: f64, keep_boundary: bool) -> MeasureOptions {
    MeasureOptions {
        plate_diameter_mm,
        keep_boundary,
        ..MeasureOptions::default()
    }
}

/// Renders the spheres into `views` views at `px_per_mm` (the options of `repose render`).
pub fn render(
    spheres: &[Sphere],
    views: usize,
    px_per_mm: f64,
    plate_diameter_mm: f64,
) -> Result<Vec<(String, DynamicImage)>> {
    let opts = crate::render::options(views, px_per_mm, plate_diameter_mm, false);
    let (_, imgs) = try_render_images(spheres, &opts).context("cannot render the heap")?;
    Ok(imgs)
}

/// Renders the heap of `s` at `px_per_mm` and measures the views; returns the views too.
pub fn shoot(
    s: &Scenario,
    px_per_mm: f64,
    keep_boundary: bool,
) -> Result<(Vec<(String, DynamicImage)>, HeapMeasurement)> {
    let plate_mm = s.case.geometry.plate_diameter * 1e3;
    let views = render(&heap_spheres(s), s.case.measure.views, px_per_mm, plate_mm)?;
    let m = measure_views(&views, &measure_options(plate_mm, keep_boundary));
    Ok((views, m))
}

/// One point of the angle-versus-time history (run.json `angle_history`). The angles are the
/// means over the measured views; all `None` when no view could be measured (a gap).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, schemars::JsonSchema)]
pub struct HistoryEntry {
    /// Simulated time, s.
    pub t_s: f64,
    /// Time since the run to rest began (the cylinder was removed), s.
    pub t_after_lift_s: f64,
    /// Regression angle, mean over the views, °.
    pub regression_deg: Option<f64>,
    /// Its sample standard deviation over the views, °.
    pub regression_std_deg: Option<f64>,
    /// Triangle angle, mean over the views, °.
    pub triangle_deg: Option<f64>,
    /// Its sample standard deviation over the views, °.
    pub triangle_std_deg: Option<f64>,
    /// Heap height, mean over the views, mm.
    pub height_mm: Option<f64>,
    /// Grains on the plate.
    pub particles_on_plate: usize,
    /// Views measured / rendered.
    pub views_measured: usize,
    pub views_total: usize,
    /// Scale of the views measured, px/mm.
    pub px_per_mm: f64,
    /// Why views could not be measured (first failure), if any did not.
    pub error: Option<String>,
}

impl HistoryEntry {
    /// The method's angle: mean and sample std over the views, °; None for a method run.json
    /// has no fields for.
    pub fn angle(&self, m: Method) -> (Option<f64>, Option<f64>) {
        match m.stored() {
            Some(Stored::Regression) => (self.regression_deg, self.regression_std_deg),
            Some(Stored::Triangle) => (self.triangle_deg, self.triangle_std_deg),
            None => (None, None),
        }
    }

    /// Sets the method's angle (mean and std over the views); a method run.json has no fields
    /// for is not recorded.
    pub fn set_angle(&mut self, m: Method, a: &MeanStd) {
        let (mean, std) = match m.stored() {
            Some(Stored::Regression) => (&mut self.regression_deg, &mut self.regression_std_deg),
            Some(Stored::Triangle) => (&mut self.triangle_deg, &mut self.triangle_std_deg),
            None => return,
        };
        (*mean, *std) = (Some(a.mean), Some(a.std));
    }

    /// Whether every view was measured (the entry counts for the angle stop rule).
    pub fn complete(&self) -> bool {
        self.views_total > 0
            && self.views_measured == self.views_total
            && self.regression_deg.is_some()
    }
}

/// Measures the heap of `s` now into a history entry; a failure to render or measure becomes
/// an entry without angles (a gap), never an error.
pub fn history_entry(s: &Scenario, px_per_mm: f64) -> HistoryEntry {
    let views_total = s.case.measure.views;
    let mut e = HistoryEntry {
        t_s: s.sim.time,
        t_after_lift_s: s.time_in_run_to_rest().unwrap_or(0.0),
        regression_deg: None,
        regression_std_deg: None,
        triangle_deg: None,
        triangle_std_deg: None,
        height_mm: None,
        particles_on_plate: s.heap_spheres().len(),
        views_measured: 0,
        views_total,
        px_per_mm,
        error: None,
    };
    match shoot(s, px_per_mm, false) {
        Err(err) => e.error = Some(format!("{err:#}")),
        Ok((_, m)) => fill_entry(&mut e, &m),
    }
    e
}

/// Copies the summary of a measurement into a history entry.
pub fn fill_entry(e: &mut HistoryEntry, m: &HeapMeasurement) {
    e.views_measured = m.views.len();
    e.views_total = m.views.len() + m.failures.len();
    if let (Some(s), Some(angles)) = (&m.summary, m.all_stats()) {
        for (k, a) in angles.iter() {
            e.set_angle(k, a);
        }
        e.height_mm = Some(s.height_mm.mean);
    }
    e.error = m.failures.first().map(|f| {
        format!(
            "{} of {} views not measured; {}: {}",
            m.failures.len(),
            e.views_total,
            f.image,
            f.error
        )
    });
}

/// The angle stop rule: true when the history covers at least the last `window_s` (an entry at
/// or before `t_last − window_s`, within `slack_s`), every entry from there on is complete, and
/// over them both methods' angles vary (max − min) by less than `tol_deg`.
pub fn angles_settled(history: &[HistoryEntry], tol_deg: f64, window_s: f64, slack_s: f64) -> bool {
    let Some(last) = history.last() else {
        return false;
    };
    let start = match history
        .iter()
        .rposition(|e| e.t_s <= last.t_s - window_s + slack_s)
    {
        Some(k) if history.len() - k >= 2 => k,
        _ => return false,
    };
    let win = &history[start..];
    if !win.iter().all(HistoryEntry::complete) {
        return false;
    }
    let spread = |pick: &dyn Fn(&HistoryEntry) -> Option<f64>| {
        let v: Vec<f64> = win.iter().filter_map(pick).collect();
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    Method::ALL
        .iter()
        .all(|&m| spread(&|e| e.angle(m).0) < tol_deg)
}

/// The final measurement into `work`: the views into views/, an overlay per view and
/// summary.png into overlays/, and measurement.json (the serde JSON of the
/// [`HeapMeasurement`], as `repose measure --json` prints it: boundaries left out). Returns the
/// measurement. A heap that cannot be measured still gives measurement.json, listing the
/// failures.
pub fn write_final(work: &Path, s: &Scenario) -> Result<HeapMeasurement> {
    write_final_spheres(work, &heap_spheres(s), &s.case)
}

/// [`write_final`] for a heap given as spheres (metres) on the plate of `case`, rendered and
/// measured with the case's `[measure]` settings (a heap another engine made).
pub fn write_final_spheres(
    work: &Path,
    spheres: &[Sphere],
    case: &Case,
) -> Result<HeapMeasurement> {
    let plate_mm = case.geometry.plate_diameter * 1e3;
    let views = render(
        spheres,
        case.measure.views,
        case.measure.px_per_mm,
        plate_mm,
    )?;
    let mut m = measure_views(&views, &measure_options(plate_mm, true));
    crate::render::write_views(&work.join(VIEWS_DIR), &views)?;
    let dir = work.join(OVERLAYS_DIR);
    if dir.exists() {
        std::fs::remove_dir_all(&dir)
            .with_context(|| format!("{}: cannot clear", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let names: Vec<String> = views.iter().map(|(n, _)| n.clone()).collect();
    for (vm, file) in m.views.iter().zip(overlay_names(&names)) {
        let Some((_, img)) = views.iter().find(|(n, _)| *n == vm.image) else {
            continue;
        };
        let path = dir.join(file);
        draw_overlay(img, vm)
            .save_with_format(&path, image::ImageFormat::Png)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if !m.views.is_empty() {
        summary_plot(&m, &dir.join(SUMMARY_NAME))?;
    }
    for v in &mut m.views {
        v.boundary.clear();
    }
    let json = serde_json::to_string_pretty(&m)?;
    crate::run_dir::write_atomic(&work.join(MEASUREMENT_JSON), format!("{json}\n").as_bytes())?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(t: f64, reg: f64, tri: f64) -> HistoryEntry {
        HistoryEntry {
            t_s: t,
            t_after_lift_s: t,
            regression_deg: Some(reg),
            regression_std_deg: Some(0.0),
            triangle_deg: Some(tri),
            triangle_std_deg: Some(0.0),
            height_mm: Some(30.0),
            particles_on_plate: 100,
            views_measured: 8,
            views_total: 8,
            px_per_mm: 5.0,
            error: None,
        }
    }

    #[test]
    fn settled_needs_a_full_window_of_steady_angles() {
        let h: Vec<HistoryEntry> = (0..5)
            .map(|k| entry(0.05 * k as f64, 30.0 + 0.01 * k as f64, 40.0))
            .collect();
        assert!(angles_settled(&h, 0.1, 0.1, 0.005));
        // Too short a history: the window is not covered.
        assert!(!angles_settled(&h[..2], 0.1, 0.1, 0.005));
        assert!(!angles_settled(&[], 0.1, 0.1, 0.005));
        // One method still moving.
        let mut moving = h.clone();
        moving[3].triangle_deg = Some(40.2);
        assert!(!angles_settled(&moving, 0.1, 0.1, 0.005));
        // ... but only the last window counts.
        moving[1].triangle_deg = Some(45.0);
        moving[3].triangle_deg = Some(40.0);
        assert!(angles_settled(&moving, 0.1, 0.1, 0.005));
    }

    #[test]
    fn a_gap_in_the_window_blocks_the_rule() {
        let mut h: Vec<HistoryEntry> = (0..4).map(|k| entry(0.05 * k as f64, 30.0, 40.0)).collect();
        h[3].regression_deg = None;
        h[3].views_measured = 0;
        assert!(!angles_settled(&h, 0.1, 0.1, 0.005));
        let mut h: Vec<HistoryEntry> = (0..4).map(|k| entry(0.05 * k as f64, 30.0, 40.0)).collect();
        h[2].views_measured = 7;
        assert!(!angles_settled(&h, 0.1, 0.1, 0.005));
    }

    #[test]
    fn a_heap_that_cannot_be_measured_is_a_gap_not_an_error() {
        let text = "[geometry]\nplate_diameter = 0.05\ncylinder_diameter = 0.04\n[particles]\ncount = 30\nsize = { kind = \"constant\", d = 0.005 }\n";
        let case = repose_dem::case::Case::from_toml_str(text, "t", &[], false).unwrap();
        let mut s = Scenario::new(case).unwrap();
        for x in &mut s.sim.particles.x {
            x.z = -0.01; // every grain below the plate: nothing to see
        }
        let e = history_entry(&s, 5.0);
        assert_eq!(e.particles_on_plate, 0);
        assert_eq!(
            (e.regression_deg, e.triangle_deg, e.height_mm),
            (None, None, None)
        );
        assert!(!e.complete());
        assert!(
            e.error
                .as_deref()
                .is_some_and(|m| m.contains("8 of 8 views")),
            "{:?}",
            e.error
        );
        let mut h: Vec<HistoryEntry> = (0..3).map(|k| entry(0.05 * k as f64, 30.0, 40.0)).collect();
        assert!(angles_settled(&h, 0.1, 0.1, 0.005));
        h.push(HistoryEntry { t_s: 0.15, ..e });
        assert!(!angles_settled(&h, 0.1, 0.1, 0.005));
    }

    #[test]
    fn a_rendered_cone_is_measured_into_an_entry() {
        let spheres =
            repose_vision::render::cone_of_spheres(35.0, 120.0, (0.0015, 0.0015), 6000, 3);
        let views = render(&spheres, 4, 5.0, 120.0).unwrap();
        assert_eq!(views.len(), 4);
        let m = measure_views(&views, &measure_options(120.0, false));
        let mut e = entry(0.0, 0.0, 0.0);
        fill_entry(&mut e, &m);
        assert_eq!(e.views_measured, 4);
        assert!(e.complete(), "{:?}", e.error);
        let reg = e.regression_deg.unwrap();
        assert!((reg - 35.0).abs() < 1.5, "regression {reg}");
        // the triangle angle the spheres' exact silhouettes give (computed without pixels)
        let exact: Vec<([f64; 3], f64)> = spheres.iter().map(|s| (s.center, s.radius)).collect();
        let want = repose_testkit::silhouette::triangle_angle_deg(&exact, 0.120, 4);
        let tri = e.triangle_deg.unwrap();
        assert!((tri - want).abs() < 0.1, "triangle {tri}°, exact {want}°");
        assert!(e.height_mm.unwrap() > 30.0);
    }
}
