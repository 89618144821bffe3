//! Measurements made up for unit tests: a fitted line and a measured view with chosen angles.
use crate::result::{FlankAngles, Line, ViewMeasurement};

/// A flank line of slope 0.7 over 10 columns.
pub fn line() -> Line {
    Line {
        slope: 0.7,
        intercept: 0.0,
        x_min: 0.0,
        x_max: 10.0,
        n_points: 10,
        rms_px: 0.1,
    }
}

/// View `k` (at k·22.5°) with regression angle `reg` and triangle angle `tri`, °.
pub fn view(k: usize, reg: f64, tri: f64) -> ViewMeasurement {
    ViewMeasurement {
        image: format!("v{k}.png"),
        azimuth_deg: k as f64 * 22.5,
        regression_deg: FlankAngles {
            left: reg - 0.3,
            right: reg + 0.3,
            mean: reg,
        },
        triangle_deg: tri,
        height_mm: 40.0,
        base_mm: 120.0,
        mm_per_px: 0.1,
        base_row: 500.0,
        plate_left: 100.0,
        plate_right: 1300.0,
        area_mm2: 2500.0,
        left_fit: line(),
        right_fit: line(),
        boundary: vec![],
        warnings: vec![],
        camera: None,
        uncertainty: None,
        face: None,
    }
}
