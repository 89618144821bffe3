//! The measurement results shared by the pipeline, the CLI (`--json`), overlays and `compare`.
//! The JSON form of `HeapMeasurement` is the contract of `repose measure --json`.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Angle of the two flanks of one view, by linear regression over the height band.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct FlankAngles {
    /// left flank's angle above the horizontal, degrees
    pub left: f64,
    /// right flank's angle above the horizontal, degrees
    pub right: f64,
    /// (left + right) / 2, degrees: the view's regression angle
    pub mean: f64,
}

/// A fitted straight line h = slope * x + intercept in image pixel coordinates
/// (x: column, h: height above the base line in pixels, positive up).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct Line {
    /// dh/dx, px/px (positive on the left flank, negative on the right)
    pub slope: f64,
    /// h at x = 0, px
    pub intercept: f64,
    /// smallest x (pixel column) of the points used in the fit
    pub x_min: f64,
    /// largest x (pixel column) of the points used in the fit
    pub x_max: f64,
    /// number of points fitted
    pub n_points: usize,
    /// RMS residual of the fit, pixels
    pub rms_px: f64,
}

/// Everything measured on one view; enough to draw the overlay.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct ViewMeasurement {
    /// the view's name as given (its file name)
    pub image: String,
    /// azimuth of the view, degrees (view k of n at k·180°/n)
    pub azimuth_deg: f64,
    /// angles of the straight lines fitted to the flanks, degrees
    pub regression_deg: FlankAngles,
    /// angle of the triangle with the heap's projected area A on the plate diameter D,
    /// atan(4A/D²), degrees
    pub triangle_deg: f64,
    /// heap height above the plate top, mm
    pub height_mm: f64,
    /// the plate's width in the view (the triangle's base), mm
    pub base_mm: f64,
    /// scale, mm/px: the given one, or the plate diameter over its width in pixels
    pub mm_per_px: f64,
    /// sub-pixel image row of the plate top (base line), y down
    pub base_row: f64,
    /// sub-pixel column of the plate's left edge
    pub plate_left: f64,
    /// sub-pixel column of the plate's right edge
    pub plate_right: f64,
    /// projected heap area above the base line within the plate width, mm²
    pub area_mm2: f64,
    /// the line fitted to the left flank
    pub left_fit: Line,
    /// the line fitted to the right flank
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
    /// the plate's front face as found (for comparing the views of one camera; not in the JSON)
    #[serde(skip)]
    #[schemars(skip)]
    pub face: Option<FaceFound>,
}

/// The plate's front face as the pipeline found it in one view: what the other views of the
/// same camera can lend a view whose plate top is hidden ([`crate::borrowed_plate`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FaceFound {
    /// row of the face's bottom edge under the heap's middle, px
    pub slab_bottom: f64,
    /// the face's height there (from its top edge to its bottom edge), px
    pub height_px: f64,
    /// the plate top's ellipse, for a camera above the plate top
    pub ellipse: Option<crate::tilt::PlateEllipse>,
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
    /// the same for the triangle angle, degrees
    pub triangle_effect_deg: f64,
}

/// Mean and spread of one quantity over the measured views.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct MeanStd {
    /// mean over the views
    pub mean: f64,
    /// sample standard deviation (n − 1); 0 for one view
    pub std: f64,
}

/// The heap's result: each quantity over its measured views.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct Summary {
    /// number of measured views
    pub views: usize,
    /// the views' regression angles (`FlankAngles::mean`), degrees
    pub regression_deg: MeanStd,
    /// the views' triangle angles, degrees
    pub triangle_deg: MeanStd,
    /// the views' heap heights, mm
    pub height_mm: MeanStd,
    /// 95 % intervals of the mean angles over the views
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intervals: Option<crate::flank_uncertainty::HeapIntervals>,
}

/// A view that could not be measured.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct ViewFailure {
    /// the view's name as given (its file name)
    pub image: String,
    /// why it failed
    pub error: String,
}

/// The whole heap: what `repose measure --json` prints and `measurement.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, JsonSchema)]
pub struct HeapMeasurement {
    /// the measured views, in input order
    pub views: Vec<ViewMeasurement>,
    /// the views that could not be measured, in input order
    #[serde(default)]
    pub failures: Vec<ViewFailure>,
    /// None when no view could be measured
    pub summary: Option<Summary>,
}
