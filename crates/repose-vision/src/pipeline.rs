//! The measurement pipeline of SPEC.md §5, view by view and per heap.
use crate::binarize::detect_levels;
pub use crate::binarize::Polarity;
use crate::borrowed_plate::PlateHint;
use crate::boundary::extract_masked;
pub use crate::error::MeasureError;
pub use crate::fit::FitMethod;
use crate::fit::{apex, area_px, flank_fits, slope_angle_deg, triangle_angle_deg};
pub use crate::image_io::load_image;
use crate::image_io::{to_luma8, Luma};
use crate::method::Method;
use crate::plate::{find_plate, Plate};
use crate::result::{
    FaceFound, FlankAngles, HeapMeasurement, Summary, ViewFailure, ViewMeasurement,
};
use crate::segment::segment;
use crate::tilt::{self, PlateEllipse};
use image::{DynamicImage, GenericImageView, GrayImage};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How to measure.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct MeasureOptions {
    /// plate (support) diameter, mm
    pub plate_diameter_mm: f64,
    /// overrides the scale from the plate
    pub mm_per_px: Option<f64>,
    /// height band of the flank fit, fractions of the heap height
    pub band: (f64, f64),
    /// whether the heap is darker or lighter than the background (default: detected)
    pub polarity: Polarity,
    /// fixed threshold on the 8-bit grey level instead of Otsu's (also used for the sub-pixel edge)
    pub threshold: Option<u8>,
    /// user-given base line (image row, y down)
    pub base_row: Option<f64>,
    /// fill `ViewMeasurement::boundary`
    pub keep_boundary: bool,
    /// how the flank lines are fitted (SPEC §5: two passes; or the first, by height, alone)
    pub fit: FitMethod,
    /// the camera's distance from the plate centre, mm, for a camera close to the heap (a phone
    /// at arm's length); None: far away (orthographic)
    pub camera_distance_mm: Option<f64>,
    /// correct the angles for a camera above the plate top (found from the plate's ellipse) or
    /// close to the heap; false: measure as seen and only report the camera's effect
    pub camera_correction: bool,
}

impl Default for MeasureOptions {
    fn default() -> Self {
        MeasureOptions {
            plate_diameter_mm: 120.0,
            mm_per_px: None,
            band: (0.2, 0.8),
            polarity: Polarity::Auto,
            threshold: None,
            base_row: None,
            keep_boundary: true,
            fit: FitMethod::TwoPass,
            camera_distance_mm: None,
            camera_correction: true,
        }
    }
}

/// Smallest image the pipeline accepts (per side, px).
pub const MIN_SIZE: u32 = 32;

fn check_options(o: &MeasureOptions, height: u32) -> Result<(), MeasureError> {
    if !(o.plate_diameter_mm.is_finite() && o.plate_diameter_mm > 0.0) {
        return Err(MeasureError::BadOption(format!(
            "plate diameter must be > 0 mm (got {})",
            o.plate_diameter_mm
        )));
    }
    if let Some(s) = o.mm_per_px {
        if !(s.is_finite() && s > 0.0) {
            return Err(MeasureError::BadOption(format!(
                "mm per pixel must be > 0 (got {s})"
            )));
        }
    }
    let (lo, hi) = o.band;
    if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
        return Err(MeasureError::BadOption(format!(
            "the height band must satisfy 0 <= low < high <= 1 (got {lo},{hi})"
        )));
    }
    if let Some(d) = o.camera_distance_mm {
        if !(d.is_finite() && d > o.plate_diameter_mm) {
            return Err(MeasureError::BadOption(format!(
                "the camera distance must be more than the plate diameter, {} mm (got {d})",
                o.plate_diameter_mm
            )));
        }
    }
    if let Some(b) = o.base_row {
        if !(b.is_finite() && b > 0.0 && b < height as f64) {
            return Err(MeasureError::BadOption(format!(
                "base row {b} is outside the image (0..{height})"
            )));
        }
    }
    Ok(())
}

/// What the pipeline found in a view, also when it could not measure it: for the overlay of a
/// failed view and for `--debug-masks`.
#[derive(Clone, Debug, Default)]
pub struct ViewDiagnostics {
    /// the heap mask (255: what the air cannot reach — heap, plate, pedestal; 0: air)
    pub mask: Option<GrayImage>,
    /// the plate, when it was found
    pub plate: Option<Plate>,
    /// the boundary points (column, row), when they were found
    pub boundary: Vec<[f64; 2]>,
    /// the plate top's ellipse, when the camera looks down on it
    pub ellipse: Option<PlateEllipse>,
}

/// Measure one view. `name` goes into the result; `azimuth_deg` is the view's azimuth.
pub fn measure_view(
    img: &DynamicImage,
    name: &str,
    azimuth_deg: f64,
    opts: &MeasureOptions,
) -> Result<ViewMeasurement, MeasureError> {
    measure_view_diagnosed(img, name, azimuth_deg, opts).0
}

/// [`measure_view`], also returning what was found on the way.
pub fn measure_view_diagnosed(
    img: &DynamicImage,
    name: &str,
    azimuth_deg: f64,
    opts: &MeasureOptions,
) -> (Result<ViewMeasurement, MeasureError>, ViewDiagnostics) {
    let mut diag = ViewDiagnostics::default();
    let r = measure_into(img, name, azimuth_deg, opts, None, &mut diag);
    (r, diag)
}

/// [`measure_view_diagnosed`] with the plate lent by the other views of the same camera
/// ([`crate::borrowed_plate`]), for a view whose plate top the heap's toe hides: measured only
/// if what the view shows of the plate confirms it.
pub fn measure_view_with_plate(
    img: &DynamicImage,
    name: &str,
    azimuth_deg: f64,
    opts: &MeasureOptions,
    hint: &PlateHint,
) -> (Result<ViewMeasurement, MeasureError>, ViewDiagnostics) {
    let mut diag = ViewDiagnostics::default();
    let r = measure_into(img, name, azimuth_deg, opts, Some(hint), &mut diag);
    (r, diag)
}

/// For every column, the first row of the mask (255), or the image height.
fn mask_tops(mask: &GrayImage) -> Vec<usize> {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let raw = mask.as_raw();
    let mut first = vec![h; w];
    let mut open = w;
    for y in 0..h {
        for (x, f) in first.iter_mut().enumerate() {
            if *f == h && raw[y * w + x] != 0 {
                *f = y;
                open -= 1;
            }
        }
        if open == 0 {
            break;
        }
    }
    first
}

/// The plate seen from above (its top face an ellipse), or as found if the camera is level. A
/// close camera (distance given) sees the bottom rim sag more than the top one: the ratio comes
/// from the camera model at the elevation of a first estimate.
fn tilted_plate(
    v: &Luma,
    lv: &crate::binarize::Levels,
    bg: &crate::background::Background,
    plate: Plate,
    opts: &MeasureOptions,
) -> Result<(Plate, Option<PlateEllipse>), MeasureError> {
    let Some((p, e)) = tilt::detect(v, lv, bg, &plate, 1.0)? else {
        return Ok((plate, None));
    };
    let Some(d) = opts.camera_distance_mm else {
        return Ok((p, Some(e)));
    };
    let mm_per_px = opts.plate_diameter_mm / (p.right - p.left);
    let offset = crate::camera_effect::axis_offset_deg(e.centre_row, v.height as f64, mm_per_px, d);
    let cam = crate::camera_effect::ViewCamera {
        elevation_deg: crate::camera_effect::elevation_from_sagitta(
            e.sagitta_px / e.half_width_px,
            Some(d),
            offset,
            opts.plate_diameter_mm,
        ),
        distance_mm: Some(d),
        axis_offset_deg: offset,
    };
    let thickness_mm =
        (plate.slab_bottom - plate.base_row) * opts.plate_diameter_mm / (2.0 * e.half_width_px);
    let rho =
        crate::camera_effect::sag_ratio(&cam, opts.plate_diameter_mm, thickness_mm).unwrap_or(1.0);
    Ok(match tilt::detect(v, lv, bg, &plate, rho)? {
        Some((p, e)) => (p, Some(e)),
        None => (plate, None),
    })
}

fn measure_into(
    img: &DynamicImage,
    name: &str,
    azimuth_deg: f64,
    opts: &MeasureOptions,
    hint: Option<&PlateHint>,
    diag: &mut ViewDiagnostics,
) -> Result<ViewMeasurement, MeasureError> {
    let (iw, ih) = img.dimensions();
    if iw < MIN_SIZE || ih < MIN_SIZE {
        return Err(MeasureError::TooSmall {
            width: iw,
            height: ih,
            min: MIN_SIZE,
        });
    }
    check_options(opts, ih)?;
    let luma = to_luma8(img);
    let v = Luma::new(&luma);
    let lv = detect_levels(&v, opts.polarity)?;
    let fixed = opts.threshold.map(|t| t as f64);
    let t_init = fixed.unwrap_or(0.5 * (lv.background + lv.heap));
    let seg = segment(&v, &lv, fixed);
    let first = mask_tops(&seg.mask);
    diag.mask = Some(seg.mask);
    let mask = diag.mask.as_ref().expect("just set");
    let plate = match (
        find_plate(&v, &lv, t_init, opts.base_row, &first, &seg.background),
        hint,
    ) {
        (Ok(p), _) => p,
        // not found here at all: the lent plate, if this view confirms it (below)
        (Err(_), Some(h)) if opts.base_row.is_none() => crate::borrowed_plate::as_found(h, &first),
        (Err(e), _) => return Err(e),
    };
    diag.plate = Some(plate.clone());
    let found = plate.clone();
    let (mut plate, ellipse) = match (opts.base_row, hint) {
        (Some(_), _) => (plate, None),
        (None, Some(h)) => crate::borrowed_plate::confirm(&v, &lv, &seg.background, h, &plate)
            .map_err(|e| {
                MeasureError::NoPlate(format!("the other views' plate is not confirmed: {e}"))
            })?,
        (None, None) => tilted_plate(&v, &lv, &seg.background, plate, opts)?,
    };
    diag.plate = Some(plate.clone());
    diag.ellipse = ellipse.clone();
    if let (None, Some(_)) = (opts.base_row, hint) {
        crate::plate::check_face_rows(mask, &plate)?;
    } else if opts.base_row.is_none() {
        if let Err(e) = crate::plate::check_face_rows(mask, &plate) {
            // the face's bottom edge may have been taken for the plate top: its top above it
            let retry = crate::plate::face_top_above(&v, &lv, &plate)
                .and_then(|b| find_plate(&v, &lv, t_init, Some(b), &first, &seg.background).ok())
                .filter(|p| !p.edges_from_heap && crate::plate::check_face_rows(mask, p).is_ok());
            match retry {
                Some(p) => plate = p,
                None => return Err(e),
            }
            diag.plate = Some(plate.clone());
        }
    }
    let b = extract_masked(&v, &lv, mask, fixed, &plate)?;
    diag.boundary =
        b.x.iter()
            .zip(&b.h)
            .zip(&b.valid)
            .filter(|(_, ok)| **ok)
            .map(|((x, h), _)| [*x, plate.base_row - h])
            .collect();
    let (height_px, apex_i) = apex(&b, (b.h.len() / 200).max(2));
    if height_px.is_nan() || height_px < 5.0 {
        return Err(MeasureError::NoHeap(format!(
            "the heap is only {height_px:.1} px high above the plate top (row {:.1}); is the \
             heap in the picture, above the plate?",
            plate.base_row
        )));
    }
    // seen from above, the plate top's far half shows behind the heap's toe: it is not flank
    let (fit_b, area_b) = match &ellipse {
        None => (b.clone(), b.clone()),
        Some(e) => {
            let mut f = b.clone();
            let mut a = b.clone();
            for i in 0..b.h.len() {
                let rim = e.far_rim(b.x[i]);
                f.valid[i] &= b.h[i] > rim + 2.0;
                a.h[i] = b.h[i].max(rim);
            }
            (f, a)
        }
    };
    let (lf, rf) = flank_fits(&fit_b, opts.band, height_px, apex_i, opts.fit)?;
    let uncertainty = crate::flank_uncertainty::view_uncertainty(&fit_b, apex_i, &lf, &rf);
    let plate_px = plate.right - plate.left;
    let mm_per_px = opts.mm_per_px.unwrap_or(opts.plate_diameter_mm / plate_px);
    let mut warnings = Vec::new();
    if let Some(h) = hint {
        warnings.push(crate::borrowed_plate::lent_warning(h));
    }
    if plate.edges_from_heap {
        warnings.push(
            "the plate's edges are not visible: the heap's toe above the given base row was used"
                .to_string(),
        );
    }
    if let Some(s) = opts.mm_per_px {
        let from_plate = opts.plate_diameter_mm / plate_px;
        if (s / from_plate - 1.0).abs() > 0.03 {
            warnings.push(format!(
                "the given scale {s:.4} mm/px differs from the plate's {from_plate:.4} mm/px by more than 3 %"
            ));
        }
    }
    let invalid = b.valid.iter().filter(|v| !**v).count();
    if invalid * 20 > b.valid.len() {
        warnings.push(format!(
            "{invalid} of {} boundary columns were unreadable and interpolated",
            b.valid.len()
        ));
    }
    let area_mm2 = area_px(&area_b, plate.left, plate.right) * mm_per_px * mm_per_px;
    let triangle_deg = triangle_angle_deg(area_mm2, opts.plate_diameter_mm);
    let (left, right) = (slope_angle_deg(lf.slope), slope_angle_deg(rf.slope));
    let boundary = if opts.keep_boundary {
        diag.boundary.clone()
    } else {
        Vec::new()
    };
    let mut m = ViewMeasurement {
        image: name.to_string(),
        azimuth_deg,
        regression_deg: FlankAngles {
            left,
            right,
            mean: 0.5 * (left + right),
        },
        triangle_deg,
        height_mm: height_px * mm_per_px,
        base_mm: plate_px * mm_per_px,
        mm_per_px,
        base_row: plate.base_row,
        plate_left: plate.left,
        plate_right: plate.right,
        area_mm2,
        left_fit: lf,
        right_fit: rf,
        boundary,
        warnings,
        camera: None,
        uncertainty: Some(uncertainty),
        face: Some(FaceFound {
            slab_bottom: plate.slab_bottom,
            height_px: match (hint, &ellipse) {
                (Some(h), _) => h.face_px,
                // seen from above: from the near rim, as first found, under the middle
                (None, Some(_)) => found.slab_bottom - found.base_row,
                (None, None) => plate.slab_bottom - plate.base_row,
            },
            ellipse: ellipse.clone(),
        }),
    };
    let thickness_mm = (plate.slab_bottom - plate.base_row).max(1.0) * mm_per_px;
    crate::camera_effect::apply(&mut m, ellipse.as_ref(), thickness_mm, ih as f64, opts);
    let mut nums: Vec<f64> = Method::ALL.iter().map(|k| k.of_view(&m)).collect();
    nums.extend([m.height_mm, m.mm_per_px, m.base_row]);
    if nums.iter().any(|x| !x.is_finite()) {
        return Err(MeasureError::Fit("a result is not a finite number".into()));
    }
    Ok(m)
}

/// Measure the views of one heap in parallel; view k is at azimuth k·180°/n. Failures are
/// listed, the summary is over the successes; views whose size differs from the first view's
/// get a warning; a view whose plate disagrees with the other views' is a failure
/// ([`crate::consensus`]).
///
/// A rendered cone of spheres measures its angle:
///
/// ```
/// use image::DynamicImage;
/// use repose_vision::render::{cone_of_spheres, render_views, RenderOptions};
/// use repose_vision::{measure_views, MeasureOptions};
///
/// let spheres = cone_of_spheres(35.0, 60.0, (0.001, 0.001), 2000, 1);
/// let render = RenderOptions {
///     views: 4,
///     px_per_mm: 5.0,
///     plate_diameter_mm: 60.0,
///     ..RenderOptions::default()
/// };
/// let views: Vec<(String, DynamicImage)> = render_views(&spheres, &render)
///     .into_iter()
///     .map(|(name, img)| (name, DynamicImage::ImageLuma8(img)))
///     .collect();
/// let opts = MeasureOptions {
///     plate_diameter_mm: 60.0,
///     ..MeasureOptions::default()
/// };
/// let m = measure_views(&views, &opts);
/// assert!(m.failures.is_empty(), "{:?}", m.failures);
/// assert_eq!(m.views[1].azimuth_deg, 45.0);
/// // the plate (60 mm wide at 5 px/mm) gives the scale
/// assert!((m.views[0].mm_per_px - 0.2).abs() < 1e-3);
/// let s = m.summary.expect("views were measured");
/// assert_eq!(s.views, 4);
/// // within a degree of the cone (the gaps between the outermost grains lower it a little)
/// assert!((s.regression_deg.mean - 35.0).abs() < 1.0, "{}", s.regression_deg.mean);
/// ```
pub fn measure_views(views: &[(String, DynamicImage)], opts: &MeasureOptions) -> HeapMeasurement {
    let n = views.len().max(1);
    let first_dims = views.first().map(|v| v.1.dimensions());
    let (mut results, plate_not_found): (Vec<Result<ViewMeasurement, ViewFailure>>, Vec<bool>) =
        views
            .par_iter()
            .enumerate()
            .map(|(k, (name, img))| {
                let az = k as f64 * 180.0 / n as f64;
                let r = measure_view(img, name, az, opts);
                let plate_not_found = matches!(r, Err(MeasureError::NoPlate(_)));
                let r = r
                    .map(|mut m| {
                        if let Some((w0, h0)) = first_dims {
                            let (w, h) = img.dimensions();
                            if (w, h) != (w0, h0) {
                                m.warnings.push(format!(
                                    "this view is {w}×{h} px but the first view is {w0}×{h0} px"
                                ));
                            }
                        }
                        m
                    })
                    .map_err(|e| ViewFailure {
                        image: name.clone(),
                        error: e.to_string(),
                    });
                (r, plate_not_found)
            })
            .unzip();
    let comparable: Vec<bool> = views
        .iter()
        .map(|(_, img)| Some(img.dimensions()) == first_dims)
        .collect();
    // the views refused for their plate, and those whose plate was not found: measured again
    // with the plate of the others
    let refused = crate::consensus::refuse_disagreeing(&mut results, &comparable);
    let retry = crate::borrowed_plate::views_to_retry(
        refused.into_iter().map(|r| r.0),
        &plate_not_found,
        &comparable,
    );
    crate::borrowed_plate::retry_refused(&mut results, &comparable, &retry, |k, hint| {
        let az = k as f64 * 180.0 / n as f64;
        let (name, img) = &views[k];
        Some(
            measure_view_with_plate(img, name, az, opts, hint)
                .0
                .map_err(|e| e.to_string()),
        )
    });
    let mut out = HeapMeasurement {
        views: Vec::new(),
        failures: Vec::new(),
        summary: None,
    };
    for r in results {
        match r {
            Ok(m) => out.views.push(m),
            Err(f) => out.failures.push(f),
        }
    }
    out.summary = summarize(&out.views);
    out
}

/// Mean and sample standard deviation (n − 1) over the views; None for no views.
pub fn summarize(views: &[ViewMeasurement]) -> Option<Summary> {
    if views.is_empty() {
        return None;
    }
    let hgt: Vec<f64> = views.iter().map(|v| v.height_mm).collect();
    let angle = |m| crate::method::stats_of_views(views, m).expect("views were measured");
    Some(Summary {
        views: views.len(),
        regression_deg: angle(Method::Regression),
        triangle_deg: angle(Method::Triangle),
        height_mm: crate::method::mean_std(&hgt),
        intervals: Some(crate::flank_uncertainty::heap_intervals(views)),
    })
}
