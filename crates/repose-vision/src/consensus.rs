//! The views of one heap are taken by one camera of one plate: the plate's width in the image and
//! the row of its top are the same in every view (to a fraction of a pixel in a fixed set-up).
//! A view whose plate disagrees with the majority's had its plate ends or top hidden or
//! misread — grains over the rim, the top face of a plate seen from above covered by the heap's
//! toe — and its angles with it (the scale, the triangle's base and the base line all come from
//! the plate). So is the camera's elevation above the plate top. Such a view is refused, saying
//! why, rather than averaged in; [`crate::borrowed_plate`] then measures it again with the
//! other views' plate if what it shows of the plate confirms that one.
use crate::binarize::median;
use crate::result::{ViewFailure, ViewMeasurement};

/// Relative disagreement of a view's plate width (and of its top row, as a fraction of the
/// width) with the views' median beyond which the view is refused.
pub const TOLERANCE: f64 = 0.015;

/// The plate as found in one view: its ends' columns and its top's row, px, and the camera's
/// elevation above the plate top found from its elliptical top face (0: level, none seen).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateSeen {
    /// column of the plate's left end, px
    pub left: f64,
    /// column of the plate's right end, px
    pub right: f64,
    /// row of the plate top, px (y down)
    pub base_row: f64,
    /// camera elevation above the plate top, degrees
    pub elevation_deg: f64,
}

/// A camera elevation from which the plate's top face is found as an ellipse, degrees.
pub const TILTED_DEG: f64 = 2.0;
/// Disagreement of a view's camera elevation with the other views' beyond which it is refused.
pub const ELEVATION_TOLERANCE_DEG: f64 = 1.5;

/// For the views of one heap (same image size), the indices of those whose plate disagrees
/// with the others', each with the reason, in view order. First the camera: if the plate's top
/// face shows as an ellipse in at least a third of the views, the camera is above the plate top
/// and a view where it was not found (or at another elevation) is refused; if in fewer, those
/// few are the odd ones. Then the plate's width and top row, against the median of the rest
/// when a majority agrees with it; when none does, against the widest plate that at least two
/// views (and a third of them) agree on, top row included, since grains and shadows over its
/// ends only narrow a plate; otherwise no view can be told to be the odd one.
pub fn disagreeing_plates(views: &[PlateSeen]) -> Vec<(usize, String)> {
    let n = views.len();
    if n < 3 {
        return Vec::new();
    }
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut tilted: Vec<f64> = views
        .iter()
        .map(|v| v.elevation_deg)
        .filter(|&e| e >= TILTED_DEG)
        .collect();
    if tilted.len() * 3 >= n {
        let e0 = median(&mut tilted);
        for (i, v) in views.iter().enumerate() {
            if (v.elevation_deg - e0).abs() > ELEVATION_TOLERANCE_DEG {
                let seen = if v.elevation_deg < TILTED_DEG {
                    "was not found in this view".to_string()
                } else {
                    format!("gives {:.1}° in this view", v.elevation_deg)
                };
                out.push((
                    i,
                    format!(
                        "the other views see the plate's top face as an ellipse (a camera \
                         {e0:.1}° above the plate top), but it {seen}: grains of the heap's toe \
                         hide the face here, so the base line and the camera correction would \
                         be wrong; left out"
                    ),
                ));
            }
        }
    } else if !tilted.is_empty() {
        for (i, v) in views.iter().enumerate() {
            if v.elevation_deg >= TILTED_DEG {
                out.push((
                    i,
                    format!(
                        "only in this view and few others does the plate's top face look like an \
                         ellipse (a camera {:.1}° above the plate top): the other views of the \
                         same camera see it level, so what was found here is not the plate's \
                         face; left out",
                        v.elevation_deg
                    ),
                ));
            }
        }
    }
    let rest: Vec<usize> = (0..n).filter(|i| !out.iter().any(|o| o.0 == *i)).collect();
    if rest.len() >= 3 {
        let width = |v: &PlateSeen| v.right - v.left;
        // the reference: the median plate, if most views agree with it; if not, the widest
        // plate that at least two views and a third of them agree on (grains and shadows over
        // its ends only make a plate look narrower)
        let reference = |of: &[usize]| {
            (
                median(&mut of.iter().map(|&i| width(&views[i])).collect::<Vec<_>>()),
                median(&mut of.iter().map(|&i| views[i].base_row).collect::<Vec<_>>()),
            )
        };
        let odd_of = |(w0, r0): (f64, f64)| -> Vec<usize> {
            rest.iter()
                .copied()
                .filter(|&i| {
                    let v = &views[i];
                    (width(v) / w0 - 1.0).abs() > TOLERANCE
                        || (v.base_row - r0).abs() > TOLERANCE * w0
                })
                .collect()
        };
        let (mut w0, mut r0) = reference(&rest);
        let mut odd = odd_of((w0, r0));
        if 2 * odd.len() >= rest.len() {
            let w_max = rest.iter().map(|&i| width(&views[i])).fold(0.0, f64::max);
            let widest: Vec<usize> = rest
                .iter()
                .copied()
                .filter(|&i| (width(&views[i]) / w_max - 1.0).abs() <= TOLERANCE)
                .collect();
            odd = Vec::new();
            if widest.len() >= 2 && 3 * widest.len() >= rest.len() {
                (w0, r0) = reference(&widest);
                odd = odd_of((w0, r0));
                // the widest plates must agree among themselves, top rows too
                if odd.iter().any(|i| widest.contains(i)) {
                    odd.clear();
                }
            }
        }
        {
            for i in odd {
                let v = &views[i];
                out.push((
                    i,
                    format!(
                        "the plate found in this view ({:.1} px wide, its top at row {:.1}) \
                         disagrees with the other views' ({w0:.1} px, row {r0:.1}), though one \
                         camera took them all: grains or shadows hide the plate's ends or its \
                         top here, and the scale, base line and angles would be wrong; left out \
                         (with --base-row and --mm-per-px from the other views it can be \
                         measured)",
                        width(v),
                        v.base_row
                    ),
                ));
            }
        }
    }
    out.sort_by_key(|o| o.0);
    out
}

/// Turns the measured views (in view order) whose plate disagrees with the majority's into
/// failures saying why; `comparable[k]`: view k has the usual image size (others are not
/// judged). Returns the (index, image, reason) of each view refused.
pub fn refuse_disagreeing(
    results: &mut [Result<ViewMeasurement, ViewFailure>],
    comparable: &[bool],
) -> Vec<(usize, String, String)> {
    let judged: Vec<usize> = (0..results.len())
        .filter(|&k| comparable.get(k).copied().unwrap_or(false) && results[k].is_ok())
        .collect();
    let seen: Vec<PlateSeen> = judged
        .iter()
        .filter_map(|&k| results[k].as_ref().ok())
        .map(|m| PlateSeen {
            left: m.plate_left,
            right: m.plate_right,
            base_row: m.base_row,
            elevation_deg: m.camera.as_ref().map_or(0.0, |c| c.elevation_deg),
        })
        .collect();
    let mut refused = Vec::new();
    for (i, reason) in disagreeing_plates(&seen) {
        let k = judged[i];
        let image = results[k]
            .as_ref()
            .map(|m| m.image.clone())
            .unwrap_or_default();
        refused.push((k, image.clone(), reason.clone()));
        results[k] = Err(ViewFailure {
            image,
            error: reason,
        });
    }
    refused
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(left: f64, right: f64, base_row: f64) -> PlateSeen {
        PlateSeen {
            left,
            right,
            base_row,
            elevation_deg: 0.0,
        }
    }

    fn tilted(elevation_deg: f64) -> PlateSeen {
        PlateSeen {
            elevation_deg,
            ..view(100.0, 1300.0, 546.0)
        }
    }

    #[test]
    fn one_camera_has_one_elevation() {
        // half the views found the ellipse at 8°: the level-looking ones and the 5° one are out
        let views = [8.0, 0.0, 7.9, 0.0, 5.0, 8.1, 0.0, 7.3].map(tilted);
        let odd: Vec<usize> = disagreeing_plates(&views).iter().map(|o| o.0).collect();
        assert_eq!(odd, vec![1, 3, 4, 6]);
        // an ellipse in one view of eight, the rest level: that one is out
        let views = [0.0, 0.0, 0.0, 6.0, 0.0, 0.0, 0.0, 0.0].map(tilted);
        let odd = disagreeing_plates(&views);
        assert_eq!(odd.len(), 1);
        assert_eq!(odd[0].0, 3);
        assert!(odd[0].1.contains("6.0°"), "{}", odd[0].1);
        // all level, or all at 8°: nothing
        assert!(disagreeing_plates(&[0.0; 8].map(tilted)).is_empty());
        assert!(disagreeing_plates(&[8.0; 8].map(tilted)).is_empty());
    }

    #[test]
    fn the_odd_plate_out_is_named_and_a_split_vote_names_the_narrower_plates() {
        let views = [
            view(100.0, 1300.0, 546.0),
            view(100.2, 1300.1, 545.8),
            view(160.0, 1277.0, 564.6), // ends hidden: 1117 px
            view(99.9, 1300.0, 546.1),
            view(100.0, 1299.8, 572.0), // top misread by 26 px
        ];
        let odd = disagreeing_plates(&views);
        assert_eq!(odd.iter().map(|o| o.0).collect::<Vec<_>>(), vec![2, 4]);
        assert!(odd[0].1.contains("1117.0 px wide"), "{}", odd[0].1);
        // two against two: the narrower plates are the misread ones (grains and shadows over
        // the ends only narrow a plate), if the wider ones agree among themselves
        let even = [views[0], views[2], views[1], views[2]];
        let odd = disagreeing_plates(&even);
        assert_eq!(odd.iter().map(|o| o.0).collect::<Vec<_>>(), vec![1, 3]);
        // two against two on the top row alone: nobody can tell
        let rows = [
            views[0],
            views[1],
            view(100.0, 1300.0, 600.0),
            view(100.1, 1300.0, 600.2),
        ];
        assert!(disagreeing_plates(&rows).is_empty());
        // the widest two disagree on their top: nobody can tell either
        let split = [views[0], views[2], view(100.0, 1300.0, 600.0), views[2]];
        assert!(disagreeing_plates(&split).is_empty());
        // equal plates: nothing
        assert!(disagreeing_plates(&[views[0], views[1], views[3]]).is_empty());
    }
}
