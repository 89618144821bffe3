//! What a camera above the plate top, or close to the heap, does to the two angles — by models
//! measured exactly as a photograph is (the plate's ellipse fitted for the base line, the same
//! flank fits, the same area with the plate top's far rim). Inverting them corrects a measured
//! view; the difference is the camera's effect, reported with the view.
//!
//! Two models, because the two angles respond to the camera differently:
//! - the triangle angle, an area above the base line, is ruled by where the base line and the
//!   plate's far rim are, and by the overall shape: a cone of base angle α filling the plate;
//! - the regression angle, a slope, is ruled by where along the line of sight the flank's
//!   outline lies. For a smooth cone the outline moves back as the camera rises (tan α' =
//!   cos e·√(tan²α − tan²e): −0.8° at 8°), but the outline of a heap of grains is made by the
//!   highest grain along each line of sight, which a few degrees of tilt hardly moves: its
//!   outline stays in the heap's middle plane (tan α' = tan α·cos e: −0.2° at 8°). Measured on a
//!   simulated 4 mm coke heap by rendering it tilted and level (−0.13° at 6°, −0.16° at 8°),
//!   the middle-plane model is the right one: the flanks are modelled as a flat isosceles
//!   triangle standing in that plane.
use crate::boundary::Boundary;
use crate::fit::{apex, area_px, flank_fits, slope_angle_deg, triangle_angle_deg, FitMethod};
use crate::photo::camera::{Camera, Projection};
use crate::pipeline::MeasureOptions;
use crate::result::{CameraReport, ViewMeasurement};
use crate::tilt::{ellipse_from_edges, fit_arc, PlateEllipse, ARC_SPAN, BOTTOM_SPAN};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// From this elevation (degrees) on, a view's warning says that the far side's grains also move
/// a single view's regression.
pub const FAR_SIDE_NOTE_DEG: f64 = 3.0;

/// The camera of a view, as far as the angles care.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewCamera {
    /// how far the line of sight to the plate centre looks down, degrees
    pub elevation_deg: f64,
    /// pinhole distance to the plate centre, mm; None: orthographic (far away)
    pub distance_mm: Option<f64>,
    /// a pinhole's optical axis above that line of sight, degrees (the plate centre drawn below
    /// the image centre: a camera aimed at the heap's middle); the image of a close camera
    /// depends on where it points, not only on where it stands
    pub axis_offset_deg: f64,
}

impl ViewCamera {
    /// Far away, looking down by `elevation_deg`.
    pub fn far(elevation_deg: f64) -> ViewCamera {
        ViewCamera {
            elevation_deg,
            distance_mm: None,
            axis_offset_deg: 0.0,
        }
    }
}

/// The optical axis's angle above the line of sight to the plate centre, degrees, for a pinhole
/// `distance_mm` from the plate centre, whose image at `mm_per_px` shows the plate centre at
/// `row` in an image `height` px high (the principal point at the image centre, as phones and
/// most cameras have it).
pub fn axis_offset_deg(row: f64, height: f64, mm_per_px: f64, distance_mm: f64) -> f64 {
    ((row - 0.5 * height) * mm_per_px / distance_mm)
        .atan()
        .to_degrees()
}

/// Model image scale, px/mm.
const SCALE: f64 = 4.0;

/// (regression, triangle) angles, degrees, that the pipeline would measure through `cam` on a
/// heap of base angle `alpha_deg` on a plate of diameter `plate_mm` (front face
/// `thickness_mm` thick): the regression of a flat triangle in the heap's middle plane, the
/// triangle of a cone filling the plate (see the module notes).
pub fn apparent(
    alpha_deg: f64,
    cam: &ViewCamera,
    plate_mm: f64,
    thickness_mm: f64,
    band: (f64, f64),
    fit: FitMethod,
) -> Option<(f64, f64)> {
    let r = plate_mm / 2.0;
    let c = model_camera(cam);
    let x0 = -1.5 * r * SCALE;
    let n = (3.0 * r * SCALE) as usize;
    let mut cone = vec![f64::INFINITY; n];
    let mut flat = vec![f64::INFINITY; n];
    let tan = alpha_deg.to_radians().tan();
    let (nr, nt) = (240usize, 1440usize);
    let bin = |x: f64| {
        let i = (x - x0).floor();
        (i >= 0.0 && (i as usize) < n).then_some(i as usize)
    };
    for j in 0..nt {
        let (st, ct) = (j as f64 * std::f64::consts::TAU / nt as f64).sin_cos();
        for i in 0..=nr {
            let rho = r * i as f64 / nr as f64;
            let p = DVec3::new(rho * ct, rho * st, (r - rho) * tan);
            let (x, y) = c.project(p)?;
            if let Some(b) = bin(x) {
                cone[b] = cone[b].min(y);
            }
        }
    }
    let nu = 8 * n;
    for i in 0..=nu {
        let u = -r + 2.0 * r * i as f64 / nu as f64;
        for k in 0..=8 {
            let z = (r - u.abs()) * tan * k as f64 / 8.0;
            let (x, y) = c.project(DVec3::new(u, 0.0, z))?;
            if let Some(b) = bin(x) {
                flat[b] = flat[b].min(y);
            }
        }
    }
    // the plate's ends: the front face's sides at half its thickness
    let (mut left, mut right) = (f64::INFINITY, f64::NEG_INFINITY);
    for j in 0..nt {
        let (st, ct) = (j as f64 * std::f64::consts::TAU / nt as f64).sin_cos();
        let (x, _) = c.project(DVec3::new(r * ct, r * st, -0.5 * thickness_mm))?;
        left = left.min(x);
        right = right.max(x);
    }
    let (uc, a) = (0.5 * (left + right), 0.5 * (right - left));
    let base = if cam.elevation_deg.abs() > 1e-9 {
        let (top, bottom) = rim_arcs(&c, r, thickness_mm)?;
        let span = |pts: Vec<(f64, f64)>, k: f64| -> Vec<(f64, f64)> {
            pts.into_iter()
                .filter(|(x, _)| ((x - uc) / a).abs() <= k)
                .collect()
        };
        let rho = sag_ratio(cam, plate_mm, thickness_mm).unwrap_or(1.0);
        ellipse_from_edges(&span(top, ARC_SPAN), &span(bottom, BOTTOM_SPAN), uc, a, rho)?.centre_row
    } else {
        c.project(DVec3::ZERO)?.1
    };
    let cols: Vec<usize> = (0..n)
        .filter(|&b| {
            let x = x0 + b as f64 + 0.5;
            x > left && x < right && cone[b].is_finite()
        })
        .collect();
    let boundary = |top: &[f64]| Boundary {
        x: cols.iter().map(|&b| x0 + b as f64 + 0.5).collect(),
        h: cols
            .iter()
            .map(|&b| {
                if top[b].is_finite() {
                    (base - top[b]).max(0.0)
                } else {
                    0.0
                }
            })
            .collect(),
        valid: vec![true; cols.len()],
    };
    let fb = boundary(&flat);
    let (height, apex_i) = apex(&fb, 2);
    let (lf, rf) = flank_fits(&fb, band, height, apex_i, fit).ok()?;
    let reg = 0.5 * (slope_angle_deg(lf.slope) + slope_angle_deg(rf.slope));
    let mm_per_px = plate_mm / (right - left);
    let tri = triangle_angle_deg(
        area_px(&boundary(&cone), left, right) * mm_per_px * mm_per_px,
        plate_mm,
    );
    Some((reg, tri))
}

/// Elevation (degrees) of a camera at `distance_mm` (None: far away) whose view of the plate
/// top sags by `ratio` = sagitta / half width, as fitted: asin(ratio) far away; close by, the
/// model's own fitted ratio is matched.
pub fn elevation_from_sagitta(
    ratio: f64,
    distance_mm: Option<f64>,
    axis_offset: f64,
    plate_mm: f64,
) -> f64 {
    let far = ratio.clamp(0.0, 1.0).asin().to_degrees();
    let Some(d) = distance_mm else {
        return far;
    };
    let mut e = far;
    for _ in 0..6 {
        let Some(m) = model_ratio(e, d, axis_offset, plate_mm) else {
            return far;
        };
        let step = far - m.clamp(0.0, 1.0).asin().to_degrees();
        e = (e + step).clamp(0.0, 45.0);
        if step.abs() < 1e-3 {
            break;
        }
    }
    e
}

/// The near halves of the plate's top rim (z = 0) and bottom rim (z = −thickness) as image
/// points (x, y), one per 1/4 px column.
fn rim_arcs(c: &Camera, r: f64, thickness_mm: f64) -> Option<(Vec<(f64, f64)>, Vec<(f64, f64)>)> {
    let arc = |z: f64| -> Option<Vec<(f64, f64)>> {
        let nt = 2880;
        (0..nt)
            .filter_map(|j| {
                let (st, ct) = (j as f64 * std::f64::consts::TAU / nt as f64).sin_cos();
                (st < 0.0).then(|| c.project(DVec3::new(r * ct, r * st, z)))
            })
            .collect()
    };
    Some((arc(0.0)?, arc(-thickness_mm)?))
}

/// The model camera of a view: orthographic, or a pinhole on the line of sight to the plate
/// centre at the given distance, its axis turned up by the offset.
fn model_camera(cam: &ViewCamera) -> Camera {
    let e = cam.elevation_deg;
    let Some(d) = cam.distance_mm else {
        return Camera::new(
            Projection::Orthographic,
            0.0,
            e,
            DVec3::ZERO,
            (0.0, 0.0),
            SCALE,
        );
    };
    let (se, ce) = e.to_radians().sin_cos();
    let eye = DVec3::new(0.0, -d * ce, d * se);
    let ea = e - cam.axis_offset_deg;
    let (sa, ca) = ea.to_radians().sin_cos();
    let aim = eye + DVec3::new(0.0, ca, -sa) * d;
    Camera::new(
        Projection::Perspective { distance_mm: d },
        0.0,
        ea,
        aim,
        (0.0, 0.0),
        SCALE,
    )
}

/// Fitted (sagitta / half width) of the top rim over the fitted span, and the bottom rim's sag
/// over the top rim's, for this camera.
fn rim_fit(cam: &ViewCamera, plate_mm: f64, thickness_mm: f64) -> Option<(f64, f64)> {
    let r = plate_mm / 2.0;
    let c = model_camera(cam);
    let (top, bottom) = rim_arcs(&c, r, thickness_mm)?;
    let (l, rt) = top.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (uc, a) = (0.5 * (l + rt), 0.5 * (rt - l));
    let within = |pts: &[(f64, f64)], k: f64| -> Vec<(f64, f64)> {
        pts.iter()
            .copied()
            .filter(|(x, _)| ((x - uc) / a).abs() <= k)
            .collect()
    };
    let t = fit_arc(&within(&top, BOTTOM_SPAN), uc, a)?;
    let b = fit_arc(&within(&bottom, BOTTOM_SPAN), uc, a)?;
    Some((
        t.sagitta_px / t.half_width_px,
        b.sagitta_px / t.sagitta_px.max(1e-9),
    ))
}

/// How much more the bottom rim sags than the top rim for this camera (1 far away).
pub fn sag_ratio(cam: &ViewCamera, plate_mm: f64, thickness_mm: f64) -> Option<f64> {
    if cam.distance_mm.is_none() || cam.elevation_deg <= 1e-6 {
        return Some(1.0);
    }
    rim_fit(cam, plate_mm, thickness_mm).map(|f| f.1)
}

/// The sagitta / half width a pinhole at `d` mm, elevation `e` and axis offset `offset`
/// gives, fitted as in photos.
fn model_ratio(e: f64, d: f64, offset: f64, plate_mm: f64) -> Option<f64> {
    let cam = ViewCamera {
        elevation_deg: e,
        distance_mm: Some(d),
        axis_offset_deg: offset,
    };
    rim_fit(&cam, plate_mm, 8.0).map(|f| f.0)
}

/// Corrects (or only reports, by `opts.camera_correction`) a measured view for its camera: the
/// plate's ellipse, when one was found, gives the elevation; `opts.camera_distance_mm` a close
/// camera's distance. Adds the camera's effect to the view's report and warnings.
pub fn apply(
    m: &mut ViewMeasurement,
    ellipse: Option<&PlateEllipse>,
    thickness_mm: f64,
    image_height: f64,
    opts: &MeasureOptions,
) {
    if ellipse.is_none() && opts.camera_distance_mm.is_none() {
        return;
    }
    let plate = opts.plate_diameter_mm;
    let offset = opts.camera_distance_mm.map_or(0.0, |d| {
        axis_offset_deg(m.base_row, image_height, m.mm_per_px, d)
    });
    let elevation_deg = ellipse.map_or(0.0, |e| {
        elevation_from_sagitta(
            e.sagitta_px / e.half_width_px,
            opts.camera_distance_mm,
            offset,
            plate,
        )
    });
    let cam = ViewCamera {
        elevation_deg,
        distance_mm: opts.camera_distance_mm,
        axis_offset_deg: offset,
    };
    let model = |a: f64| apparent(a, &cam, plate, thickness_mm, opts.band, opts.fit);
    let flank = |seen: f64| invert(seen, |a| model(a).map(|x| x.0));
    let (Some(l), Some(r), Some(t)) = (
        flank(m.regression_deg.left),
        flank(m.regression_deg.right),
        invert(m.triangle_deg, |a| model(a).map(|x| x.1)),
    ) else {
        m.warnings.push(format!(
            "the camera looks down on the plate by {elevation_deg:.1}° but its effect on the \
             angles could not be modelled; the angles are as seen"
        ));
        return;
    };
    let (reg_fx, tri_fx) = (m.regression_deg.mean - 0.5 * (l + r), m.triangle_deg - t);
    let corrected = opts.camera_correction;
    let distance = match opts.camera_distance_mm {
        Some(d) => format!(", {d:.0} mm from the plate centre (as given)"),
        None => String::new(),
    };
    let seen = if ellipse.is_some() {
        format!(
            "the camera looks down on the plate top by {elevation_deg:.1}° (its top face shows as \
             an ellipse){distance}"
        )
    } else {
        format!("the camera is close to the heap{distance}")
    };
    // What no model undoes: from above, the outline of a flank is made partly by grains behind
    // the middle plane. `benches/photo_matrix.sh` measures each camera's own silhouettes
    // (`repose render --style camera-silhouette`) against the level orthographic ones: at 6–8°
    // a view's regression moves by about its fit's own standard error (rms 0.4–1.6 of it), up to
    // 1.8° at 7.5° on the roughest heap, while the means over 8 views stay within 0.5°.
    let far_side = if elevation_deg >= FAR_SIDE_NOTE_DEG {
        " (the correction is for the heap's shape; grains of the far side that show over the \
         flanks from above also move a single view's regression, by about its fit's own \
         uncertainty, up to 1.8° at 7.5° in repose's tests: rely on the mean over the views)"
    } else {
        ""
    };
    m.warnings.push(if corrected {
        format!(
            "{seen}: the angles are corrected for it, regression by {:+.2}°, triangle by {:+.2}° \
             (as seen: {:.2}°, {:.2}°){far_side}; a camera level with the plate top needs no \
             correction",
            -reg_fx, -tri_fx, m.regression_deg.mean, m.triangle_deg
        )
    } else {
        format!(
            "{seen}: the angles are as seen; the camera moves them by about {reg_fx:+.2}° \
             (regression) and {tri_fx:+.2}° (triangle){far_side}"
        )
    });
    if corrected {
        m.regression_deg.left = l;
        m.regression_deg.right = r;
        m.regression_deg.mean = 0.5 * (l + r);
        m.triangle_deg = t;
        // the interval was found on the angles as seen: it moves with them
        if let Some(ci) = m
            .uncertainty
            .as_mut()
            .and_then(|u| u.regression_ci95_deg.as_mut())
        {
            ci.iter_mut().for_each(|c| *c -= reg_fx);
        }
    }
    m.camera = Some(CameraReport {
        elevation_deg,
        distance_mm: opts.camera_distance_mm,
        corrected,
        regression_effect_deg: reg_fx,
        triangle_effect_deg: tri_fx,
    });
}

/// The angles of the cone that this camera would show as `measured` (by the model, solved by
/// fixed-point iteration: the apparent angle moves almost one for one with the true one).
fn invert(measured: f64, f: impl Fn(f64) -> Option<f64>) -> Option<f64> {
    let mut alpha = measured;
    for _ in 0..8 {
        let step = measured - f(alpha)?;
        alpha = (alpha + step).clamp(1.0, 80.0);
        if step.abs() < 1e-3 {
            break;
        }
    }
    Some(alpha)
}

/// Corrected (regression, triangle) for a view measured as (`reg`, `tri`) through `cam`.
pub fn correct(
    reg: f64,
    tri: f64,
    cam: &ViewCamera,
    plate_mm: f64,
    thickness_mm: f64,
    band: (f64, f64),
    fit: FitMethod,
) -> Option<(f64, f64)> {
    let model = |a: f64| apparent(a, cam, plate_mm, thickness_mm, band, fit);
    Some((
        invert(reg, |a| model(a).map(|m| m.0))?,
        invert(tri, |a| model(a).map(|m| m.1))?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ortho(e: f64) -> ViewCamera {
        ViewCamera::far(e)
    }

    #[test]
    fn a_level_orthographic_camera_sees_the_cone_as_it_is() {
        let (reg, tri) = apparent(
            35.0,
            &ortho(0.0),
            120.0,
            8.0,
            (0.2, 0.8),
            FitMethod::TwoPass,
        )
        .unwrap();
        assert!((reg - 35.0).abs() < 0.05, "{reg}");
        assert!((tri - 35.0).abs() < 0.1, "{tri}");
    }

    #[test]
    fn a_camera_looking_down_flattens_the_flank_as_the_closed_form_says() {
        for e in [4.0f64, 8.0] {
            let (reg, _) =
                apparent(35.0, &ortho(e), 120.0, 8.0, (0.2, 0.8), FitMethod::TwoPass).unwrap();
            // the middle plane seen from e above: heights × cos e
            let want = (e.to_radians().cos() * 35f64.to_radians().tan())
                .atan()
                .to_degrees();
            assert!((reg - want).abs() < 0.05, "e {e}: {reg} vs {want}");
            let (r, t) = correct(
                reg,
                35.0,
                &ortho(e),
                120.0,
                8.0,
                (0.2, 0.8),
                FitMethod::TwoPass,
            )
            .unwrap();
            assert!((r - 35.0).abs() < 0.01, "{r}");
            assert!(
                t < 35.0,
                "the far rim adds area: corrected below the measured {t}"
            );
        }
    }

    #[test]
    fn a_close_level_pinhole_keeps_the_flank_and_lowers_the_triangle() {
        let cam = ViewCamera {
            elevation_deg: 0.0,
            distance_mm: Some(300.0),
            axis_offset_deg: 0.0,
        };
        let (reg, tri) = apparent(35.0, &cam, 120.0, 8.0, (0.2, 0.8), FitMethod::TwoPass).unwrap();
        // the middle plane faces the lens: its outline keeps its slope
        assert!((reg - 35.0).abs() < 0.05, "{reg}");
        // the plate's ends are nearer than the heap's middle: the scale from the plate width
        // makes the heap smaller, by √(1 − (R/d)²) in height
        let want = ((1.0 - 0.04f64).sqrt() * 35f64.to_radians().tan())
            .atan()
            .to_degrees();
        assert!(
            tri < 34.9 && (tri - want).abs() < 0.6,
            "{tri} vs about {want}"
        );
    }
}
