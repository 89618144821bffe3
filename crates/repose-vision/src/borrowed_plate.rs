//! The plate lent by the other views. One camera takes all views of a heap, and the plate is
//! round: its image — ends, top, the ellipse of its top face seen from above, the front face's
//! bottom edge — is the same in every view, whatever the heap does. A view where the heap's toe
//! hides the plate top (grains spilt over the rim hide the ellipse's ends) is refused by
//! [`crate::consensus`]; it can still be measured with the plate the agreeing views found, once
//! what this view does show of the plate confirms it: the plate's ends, found here in the rows
//! where the others have its front face, and the face's bottom edge under the heap. A view that
//! does not confirm it (another camera position, a plate that moved) stays refused.
use crate::background::Background;
use crate::binarize::{median, Levels};
use crate::image_io::Luma;
use crate::plate::{edges_in_rows, face_edge_in_column, Plate};
use crate::result::{ViewFailure, ViewMeasurement};
use crate::tilt::PlateEllipse;

/// The plate as the agreeing views found it (medians).
#[derive(Clone, Debug, PartialEq)]
pub struct PlateHint {
    /// row of the plate top (the ellipse's centre row, for a camera above it), px
    pub base_row: f64,
    /// column of the plate's left end, px
    pub left: f64,
    /// column of the plate's right end, px
    pub right: f64,
    /// row of the front face's bottom edge under the heap, px
    pub slab_bottom: f64,
    /// the front face's height there, px
    pub face_px: f64,
    /// the plate top's ellipse, for a camera above the plate top
    pub ellipse: Option<PlateEllipse>,
    /// how many views it was taken from
    pub views: usize,
}

/// Fewest agreeing views a plate is lent from: two that agree with each other (the consensus
/// checked that), as each view that borrows it must confirm it too.
pub const MIN_VIEWS: usize = 2;

/// How far (px) this view's plate ends and face bottom may be from the lent plate's: 2 px, or
/// 0.5 % of the plate's width for large images.
pub fn tolerance_px(width_px: f64) -> f64 {
    (0.005 * width_px).max(2.0)
}

/// The plate of the measured views (those whose face was recorded), or None for fewer than
/// [`MIN_VIEWS`]. The ellipse is lent when most of them saw one.
pub fn hint_from(views: &[&ViewMeasurement]) -> Option<PlateHint> {
    let seen: Vec<(&ViewMeasurement, &crate::result::FaceFound)> = views
        .iter()
        .filter_map(|m| m.face.as_ref().map(|f| (*m, f)))
        .collect();
    if seen.len() < MIN_VIEWS {
        return None;
    }
    let med = |f: &dyn Fn(&(&ViewMeasurement, &crate::result::FaceFound)) -> f64| {
        median(&mut seen.iter().map(f).collect::<Vec<f64>>())
    };
    let ellipses: Vec<&PlateEllipse> = seen.iter().filter_map(|s| s.1.ellipse.as_ref()).collect();
    let ellipse = (2 * ellipses.len() > seen.len()).then(|| {
        let em = |f: &dyn Fn(&PlateEllipse) -> f64| {
            median(&mut ellipses.iter().map(|e| f(e)).collect::<Vec<f64>>())
        };
        PlateEllipse {
            centre_row: em(&|e| e.centre_row),
            sagitta_px: em(&|e| e.sagitta_px),
            centre_col: em(&|e| e.centre_col),
            half_width_px: em(&|e| e.half_width_px),
            rms_px: em(&|e| e.rms_px),
            points: ellipses.iter().map(|e| e.points).min().unwrap_or(0),
            sagitta_se_px: em(&|e| e.sagitta_se_px),
        }
    });
    Some(PlateHint {
        base_row: med(&|s| s.0.base_row),
        left: med(&|s| s.0.plate_left),
        right: med(&|s| s.0.plate_right),
        slab_bottom: med(&|s| s.1.slab_bottom),
        face_px: med(&|s| s.1.height_px),
        ellipse,
        views: seen.len(),
    })
}

/// The lent plate as if this view had found it, for a view whose own search found none: its
/// apex the highest column of the heap mask (`first`: each column's first mask row) over the
/// plate.
pub fn as_found(h: &PlateHint, first: &[usize]) -> Plate {
    let (x0, x1) = (
        h.left.max(0.0) as usize,
        (h.right as usize).min(first.len()),
    );
    let (apex_col, apex_row) = (x0..x1)
        .map(|x| (x, first[x]))
        .min_by_key(|&(x, y)| (y, x))
        .unwrap_or((first.len() / 2, 0));
    Plate {
        base_row: h.base_row,
        left: h.left,
        right: h.right,
        slab_bottom: h.slab_bottom,
        apex_col,
        apex_row,
        edges_from_heap: false,
    }
}

/// The rows of the lent plate's front face in which its ends are looked for: for a camera above
/// the plate top, from a fifth to four fifths of the face's height under the ellipse's centre
/// row (where the face meets the ends); for a level camera, the face under the plate top.
fn face_rows(h: &PlateHint, image_height: usize) -> Option<(usize, usize)> {
    let (a, b) = match &h.ellipse {
        Some(e) => (
            e.centre_row + 0.2 * h.face_px,
            e.centre_row + 0.8 * h.face_px,
        ),
        None => {
            let m = (h.face_px / 4.0).clamp(1.0, 6.0);
            (
                h.base_row + m,
                (h.slab_bottom - m).min(h.base_row + m + 40.0),
            )
        }
    };
    let (ya, yb) = (
        a.ceil() as usize,
        (b.floor() as usize).min(image_height - 1),
    );
    (yb > ya).then_some((ya, yb))
}

/// The bottom edge of the front face in this view, under the plate's middle eighth (where a
/// bottom rim seen from above is flat to a fraction of a pixel), searched near the lent
/// plate's: the median of the columns' edges, if at least half of them show one.
fn face_bottom(v: &Luma, lv: &Levels, hint: &PlateHint) -> Option<f64> {
    let tol = (5.0 * lv.noise).max(0.04 * lv.contrast()).max(3.0);
    let (uc, a) = (
        0.5 * (hint.left + hint.right),
        0.5 * (hint.right - hint.left),
    );
    let (x0, x1) = (
        (uc - a / 8.0).max(0.0) as usize,
        ((uc + a / 8.0) as usize).min(v.width),
    );
    let c = hint.slab_bottom.round().max(0.0) as usize;
    let mut rows: Vec<f64> = (x0..x1)
        .filter_map(|x| face_edge_in_column(v, x, c, tol, 1))
        .collect();
    (x1 > x0 && rows.len() * 2 >= x1 - x0).then(|| median(&mut rows))
}

/// The lent plate for this view, if what the view shows of its plate confirms it: the face's
/// bottom edge under the heap and at least one of the plate's ends, found in the rows where the lent plate has
/// its front face, each within [`tolerance_px`]; the other end there or hidden inside the lent
/// plate, never outside it. `found`: the plate this view's own search found (its top hidden or
/// misread), for the apex. The plate keeps this view's own face bottom, apex and the ends it
/// shows; the top, the ellipse's shape and a hidden end are lent. Err: why not, in words for the
/// failure message.
pub fn confirm(
    v: &Luma,
    lv: &Levels,
    bg: &Background,
    hint: &PlateHint,
    found: &Plate,
) -> Result<(Plate, Option<PlateEllipse>), String> {
    let tol = tolerance_px(hint.right - hint.left);
    let (ya, yb) = face_rows(hint, v.height)
        .ok_or_else(|| "the other views' plate face is not inside this image".to_string())?;
    let (l, r) = edges_in_rows(v, lv, bg, ya, yb, found.apex_col).map_err(|_| {
        format!(
            "the plate's ends are not found here in rows {ya}..{yb}, where the other views have \
             its front face"
        )
    })?;
    // each end is where the lent plate has it, or hidden inside it (grains spilt over the rim,
    // their shadows on a dim end of the face); never outside it, and not both hidden
    let (left_ok, right_ok) = ((l - hint.left).abs() <= tol, (r - hint.right).abs() <= tol);
    let outside = l < hint.left - tol || r > hint.right + tol;
    if outside || !(left_ok || right_ok) {
        return Err(format!(
            "the plate's ends here (columns {l:.1} and {r:.1}) are not where the other views \
             have them ({:.1} and {:.1})",
            hint.left, hint.right
        ));
    }
    let (l, r) = (
        if left_ok { l } else { hint.left },
        if right_ok { r } else { hint.right },
    );
    let slab_bottom = face_bottom(v, lv, hint).ok_or_else(|| {
        format!(
            "the bottom edge of the plate's front face is not found here near row {:.1}, where \
             the other views have it",
            hint.slab_bottom
        )
    })?;
    if (slab_bottom - hint.slab_bottom).abs() > tol {
        return Err(format!(
            "the plate's front face ends at row {slab_bottom:.1} here, at row {:.1} in the other \
             views",
            hint.slab_bottom
        ));
    }
    let ellipse = hint.ellipse.as_ref().map(|e| PlateEllipse {
        centre_col: 0.5 * (l + r),
        half_width_px: 0.5 * (r - l),
        ..e.clone()
    });
    Ok((
        Plate {
            base_row: hint.base_row,
            left: l,
            right: r,
            slab_bottom,
            edges_from_heap: false,
            ..found.clone()
        },
        ellipse,
    ))
}

/// The warning of a view measured with the lent plate.
pub fn lent_warning(hint: &PlateHint) -> String {
    let what = match &hint.ellipse {
        Some(e) => format!(
            "the ellipse of the plate's top face (a camera {:.1}° above the plate top)",
            e.elevation_deg()
        ),
        None => "the plate top".to_string(),
    };
    format!(
        "the heap's toe hides the plate top in this view: {what} was taken from the other {} \
         views (one camera, a round plate), after the plate's ends and the bottom of its front \
         face found here agreed with theirs",
        hint.views
    )
}

/// The views to measure again with the lent plate, in view order: those the consensus refused
/// (`refused`) and those of the usual size (`comparable`) in which no plate was found
/// (`plate_not_found`).
pub fn views_to_retry(
    refused: impl IntoIterator<Item = usize>,
    plate_not_found: &[bool],
    comparable: &[bool],
) -> Vec<usize> {
    let mut k: Vec<usize> = refused
        .into_iter()
        .chain((0..plate_not_found.len()).filter(|&k| plate_not_found[k] && comparable[k]))
        .collect();
    k.sort_unstable();
    k.dedup();
    k
}

/// Measures the views `refused` (indices into `results`, refused by [`crate::consensus`]) again
/// with the plate of the views that were kept, by `measure(k, hint)` (None: the view's image is
/// no longer at hand). A view that confirms the plate replaces its refusal; one that does not
/// keeps it, with the reason added. Returns the indices of the views measured again.
pub fn retry_refused(
    results: &mut [Result<ViewMeasurement, ViewFailure>],
    comparable: &[bool],
    refused: &[usize],
    mut measure: impl FnMut(usize, &PlateHint) -> Option<Result<ViewMeasurement, String>>,
) -> Vec<usize> {
    let kept: Vec<&ViewMeasurement> = results
        .iter()
        .enumerate()
        .filter(|(k, r)| {
            !refused.contains(k) && comparable.get(*k).copied().unwrap_or(false) && r.is_ok()
        })
        .filter_map(|(_, r)| r.as_ref().ok())
        .collect();
    let Some(hint) = hint_from(&kept) else {
        return Vec::new();
    };
    let mut done = Vec::new();
    for &k in refused {
        let Some(again) = measure(k, &hint) else {
            continue;
        };
        done.push(k);
        match again {
            Ok(m) => results[k] = Ok(m),
            Err(e) => {
                if let Err(f) = &mut results[k] {
                    f.error = format!(
                        "{}; the other views' plate was tried and is not confirmed here: {e}",
                        f.error
                    );
                }
            }
        }
    }
    done
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::result::FaceFound;
    use crate::test_views::view;

    fn seen(k: usize, base_row: f64, slab_bottom: f64, ellipse: Option<f64>) -> ViewMeasurement {
        ViewMeasurement {
            base_row,
            face: Some(FaceFound {
                slab_bottom,
                height_px: slab_bottom - base_row - 30.0,
                ellipse: ellipse.map(|sag| PlateEllipse {
                    centre_row: base_row,
                    sagitta_px: sag,
                    centre_col: 700.0,
                    half_width_px: 600.0,
                    rms_px: 0.5,
                    points: 300,
                    sagitta_se_px: 0.1,
                }),
            }),
            ..view(k, 35.0, 38.0)
        }
    }

    #[test]
    fn the_lent_plate_is_the_median_of_the_views_and_their_ellipse_when_most_saw_one() {
        let v = [
            seen(0, 500.0, 570.0, Some(80.0)),
            seen(1, 501.0, 571.0, Some(82.0)),
            seen(2, 499.0, 569.0, Some(81.0)),
            seen(3, 520.0, 560.0, None),
        ];
        let h = hint_from(&v.iter().collect::<Vec<_>>()).expect("four views");
        assert_eq!((h.base_row, h.slab_bottom, h.views), (500.5, 569.5, 4));
        assert_eq!((h.left, h.right), (100.0, 1300.0));
        assert_eq!(h.ellipse.as_ref().map(|e| e.sagitta_px), Some(81.0));
        // two ellipses of four: not most
        let w = [&v[0], &v[1], &v[3], &v[3]];
        assert!(hint_from(&w).unwrap().ellipse.is_none());
        // two agreeing views lend their plate, one does not; nor do views without a face
        assert_eq!(hint_from(&[&v[0], &v[1]]).map(|h| h.views), Some(2));
        assert!(hint_from(&[&v[0]]).is_none());
        let bare = [
            view(0, 35.0, 38.0),
            view(1, 35.0, 38.0),
            view(2, 35.0, 38.0),
        ];
        assert!(hint_from(&bare.iter().collect::<Vec<_>>()).is_none());
        assert_eq!(tolerance_px(300.0), 2.0);
        assert_eq!(tolerance_px(1200.0), 6.0);
    }

    #[test]
    fn a_refused_view_is_replaced_when_confirmed_and_keeps_its_reason_when_not() {
        let refusal = |k: usize| {
            Err(ViewFailure {
                image: format!("v{k}.png"),
                error: "refused".into(),
            })
        };
        let mut results: Vec<Result<ViewMeasurement, ViewFailure>> = vec![
            refusal(0),
            Ok(seen(1, 500.0, 570.0, Some(80.0))),
            Ok(seen(2, 500.0, 570.0, Some(80.0))),
            refusal(3),
            Ok(seen(4, 500.0, 570.0, Some(80.0))),
            refusal(5),
        ];
        let comparable = [true; 6];
        let mut asked = Vec::new();
        let done = retry_refused(&mut results, &comparable, &[0, 3, 5], |k, h| {
            asked.push(k);
            assert_eq!(h.views, 3);
            match k {
                0 => Some(Ok(view(0, 34.0, 37.0))),
                3 => Some(Err("the ends disagree".into())),
                _ => None, // the image is no longer at hand
            }
        });
        assert_eq!(asked, [0, 3, 5]);
        assert_eq!(done, [0, 3]);
        assert_eq!(results[0].as_ref().unwrap().regression_deg.mean, 34.0);
        let e = &results[3].as_ref().unwrap_err().error;
        assert!(
            e.starts_with("refused; ") && e.ends_with("the ends disagree"),
            "{e}"
        );
        assert_eq!(results[5].as_ref().unwrap_err().error, "refused");
        // with too few views kept, nothing is lent and nothing measured again
        let mut few = vec![refusal(0), Ok(seen(1, 500.0, 570.0, None)), refusal(2)];
        let none = retry_refused(&mut few, &[true; 3], &[0, 2], |_, _| {
            panic!("measured again without a plate to lend")
        });
        assert!(none.is_empty());
    }

    #[test]
    fn a_view_that_found_no_plate_takes_the_lent_one_with_its_own_apex() {
        let v = [seen(0, 500.0, 570.0, None), seen(1, 500.0, 570.0, None)];
        let h = hint_from(&v.iter().collect::<Vec<_>>()).unwrap();
        // the heap mask's first rows: highest at column 700 over the plate, higher still at
        // column 50, outside the plate (a stray grain in the air is not the apex)
        let mut first = vec![900usize; 1400];
        first[50] = 10;
        first[650..750].iter_mut().for_each(|y| *y = 300);
        first[700] = 200;
        let p = as_found(&h, &first);
        assert_eq!((p.apex_col, p.apex_row), (700, 200));
        assert_eq!(
            (p.base_row, p.left, p.right, p.slab_bottom),
            (500.0, 100.0, 1300.0, 570.0)
        );
        assert!(!p.edges_from_heap);
    }

    #[test]
    fn the_refused_and_the_plateless_views_of_the_usual_size_are_retried_once_each() {
        let no_plate = [false, true, false, true, true];
        let usual = [true, true, true, true, false];
        assert_eq!(views_to_retry([3, 0, 3], &no_plate, &usual), [0, 1, 3]);
    }
}
