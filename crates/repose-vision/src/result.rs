//! The measurement results shared by the pipeline, the CLI (`--json`), overlays and `compare`.
//! The JSON form of `HeapMeasurement` is the contract of `repose measure --json`.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Angle of the two flanks of one view, by linear regression over the height band.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct FlankAngles {
    pub left: f64,
    pub right: f64,
    pub mean: f64,
}

/// A fitted straight line h = slope * x + intercept in image pixel coordinates
/// (x: column, h: height above the base line in pixels, positive up).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct Line {
    pub slope: f64,
    pub intercept: f64,
    /// x range (pixel columns) of the points used in the fit
    pub x_min: f64,
    pub x_max: f64,
    pub n_points: usize,
    /// RMS residual of the fit, pixels
    pub rms_px: f64,
}

/// Everything measured on one view; enough to draw the overlay.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct ViewMeasurement {
    pub image: String,
    pub azimuth_deg: f64,
    pub regression_deg: FlankAngles,
    pub triangle_deg: f64,
    pub height_mm: f64,
    pub base_mm: f64,
    pub mm_per_px: f64,
    /// sub-pixel image row of the plate top (base line), y down
    pub base_row: f64,
    /// sub-pixel columns of the plate's left and right edges
    pub plate_left: f64,
    pub plate_right: f64,
    /// projected heap area above the base line within the plate width, mm²
    pub area_mm2: f64,
    pub left_fit: Line,
    pub right_fit: Line,
    /// boundary points (column, row) in image coordinates, sub-pixel, y down
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<[f64; 2]>,
    /// anything the user should know (e.g. "plate edge found on one side only")
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// a camera above the plate top or close to the heap, and what it did to the angles
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraReport>,
    /// standard errors and R² of the flank fits, 95 % interval of the regression angle
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<crate::flank_uncertainty::ViewUncertainty>,
}

/// The camera of a view as far as it moves the angles: found from the plate's top face (seen as
/// an ellipse from above) and, for a close camera, its distance as given.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct CameraReport {
    /// how far the camera looks down on the plate top, degrees
    pub elevation_deg: f64,
    /// the camera's distance from the plate centre (given), mm; None: far away
    pub distance_mm: Option<f64>,
    /// whether `regression_deg` and `triangle_deg` are corrected for the camera
    pub corrected: bool,
    /// the angles as seen minus the corrected ones: the camera's effect, degrees
    pub regression_effect_deg: f64,
    pub triangle_effect_deg: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct MeanStd {
    pub mean: f64,
    /// sample standard deviation (n − 1); 0 for one view
    pub std: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct Summary {
    pub views: usize,
    pub regression_deg: MeanStd,
    pub triangle_deg: MeanStd,
    pub height_mm: MeanStd,
    /// 95 % intervals of the mean angles over the views
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intervals: Option<crate::flank_uncertainty::HeapIntervals>,
}

/// A view that could not be measured.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct ViewFailure {
    pub image: String,
    pub error: String,
}

/// The whole heap: what `repose measure --json` prints and `measurement.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct HeapMeasurement {
    pub views: Vec<ViewMeasurement>,
    #[serde(default)]
    pub failures: Vec<ViewFailure>,
    /// None when no view could be measured
    pub summary: Option<Summary>,
}
