//! The plate: its top (the base line) and its left and right edges, at sub-pixel precision.
//!
//! The plate slab is neither heap nor background. Under the middle of the heap, the mean grey
//! level of each row (over many columns, so the grain texture averages out) is the heap level
//! down to the plate top and then jumps to the slab level: the base line is the first lasting
//! step of that row profile below the heap's upper half, located where the profile crosses the
//! mid-level of the step. The slab's bottom is the next step. In the rows of the slab, the
//! plate edges are where each row leaves the slab level towards the background on either side.
use crate::background::Background;
use crate::binarize::{crossing, median, Levels};
use crate::error::MeasureError;
use crate::image_io::Luma;

/// Rows the level below the plate top must hold for (px).
const BASE_PERSIST: usize = 8;

/// What was found of the plate and the heap's position.
#[derive(Clone, Debug, PartialEq)]
pub struct Plate {
    /// sub-pixel row of the plate top (y down)
    pub base_row: f64,
    /// sub-pixel column of the plate's left edge
    pub left: f64,
    /// sub-pixel column of the plate's right edge
    pub right: f64,
    /// sub-pixel row of the slab's bottom (the image height if it runs off)
    pub slab_bottom: f64,
    /// the column of the heap's apex (coarse)
    pub apex_col: usize,
    /// the row of the heap's apex (coarse)
    pub apex_row: usize,
    /// the plate was not visible: its edges are the heap toe's, just above the given base row
    pub edges_from_heap: bool,
}

/// For every column, the first row (below the top rows) that starts a run of heap-side pixels
/// (w.r.t. `t`) at least 1/25 of the image height long, so that specks and stray grains in
/// the air are passed over; `height` when there is none. Row-major pass.
pub fn first_heap_rows(v: &Luma, lv: &Levels, t: f64) -> Vec<usize> {
    let (w, h) = (v.width, v.height);
    let mut first = vec![h; w];
    let mut run = vec![0usize; w];
    let mut open = w;
    let top = (h / 50).max(2);
    let need = (h / 25).max(3);
    let lut = lv.heap_lut(t);
    for y in top..h {
        let row = v.row(y);
        for x in 0..w {
            if first[x] < h {
                continue;
            }
            if lut[row[x] as usize] {
                run[x] += 1;
                if run[x] == need {
                    first[x] = y + 1 - need;
                    open -= 1;
                }
            } else {
                run[x] = 0;
            }
        }
        if open == 0 {
            break;
        }
    }
    first
}

/// Running median of `v` over a window of `2k+1` (shrunk at the ends).
pub fn running_median(v: &[f64], k: usize) -> Vec<f64> {
    let n = v.len();
    let mut buf = Vec::with_capacity(2 * k + 1);
    (0..n)
        .map(|i| {
            buf.clear();
            buf.extend_from_slice(&v[i.saturating_sub(k)..(i + k + 1).min(n)]);
            median(&mut buf)
        })
        .collect()
}

/// A step in a 1-D profile: sub-pixel position (profile coordinates) and the levels either side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// sub-pixel position of the edge, profile index
    pub pos: f64,
    /// mean level just before the edge
    pub before: f64,
    /// mean level just after the edge
    pub after: f64,
}

/// The first lasting step of `p` at or after index `from`: a departure of more than `delta`
/// from the local level (mean of the 6 samples ending 4 before) that lasts 3 samples, to a new
/// level that then holds (within a quarter of the step) for `persist` samples — a plate's
/// front face is a plateau, a band of glints across a heap is not.
pub fn first_step(p: &[f64], from: usize, delta: f64, persist: usize) -> Option<Step> {
    let n = p.len();
    let start = from.max(10);
    let mean = |a: usize, b: usize| p[a..b].iter().sum::<f64>() / (b - a) as f64;
    for i in start..n.saturating_sub(3) {
        let r = mean(i - 10, i - 4);
        let s = (p[i] - r).signum();
        if !(0..3).all(|k| s * (p[i + k] - r) > delta) {
            continue;
        }
        // the edge: where the derivative (in the step's direction) is large
        let d = |j: usize| s * (p[j + 1] - p[j]);
        let (lo_s, hi_s) = (i.saturating_sub(6), (i + 10).min(n - 2));
        let peak_j = (lo_s..=hi_s).max_by(|&a, &b| d(a).total_cmp(&d(b)))?;
        let peak = d(peak_j);
        if peak <= 0.0 {
            continue;
        }
        let mut lo = peak_j;
        while lo > 0 && peak_j - lo < 14 && d(lo - 1) > 0.1 * peak {
            lo -= 1;
        }
        let mut hi = peak_j;
        while hi + 2 < n && hi - peak_j < 14 && d(hi + 1) > 0.1 * peak {
            hi += 1;
        }
        // levels: just outside the edge window
        let b0 = lo.saturating_sub(5);
        let before = if lo > b0 { mean(b0, lo + 1) } else { p[lo] };
        let a1 = (hi + 7).min(n);
        let after = if a1 > hi + 2 {
            mean(hi + 2, a1)
        } else {
            p[(hi + 1).min(n - 1)]
        };
        if s * (after - r) <= delta {
            continue;
        }
        let tol = 0.25 * (after - before).abs();
        if p[(hi + 2).min(n)..(hi + 2 + persist).min(n)]
            .iter()
            .any(|&q| (q - after).abs() > tol)
        {
            continue;
        }
        let mid = 0.5 * (before + after);
        let pos = crossing(p, mid, peak_j, (hi - lo) + 2)?;
        return Some(Step { pos, before, after });
    }
    None
}

/// Mean grey level per row over the columns `x0..x1`, for rows `y0..y1`.
fn row_profile(v: &Luma, x0: usize, x1: usize, y0: usize, y1: usize) -> Vec<f64> {
    (y0..y1)
        .map(|y| {
            let r = &v.row(y)[x0..x1];
            r.iter().map(|&g| g as u32).sum::<u32>() as f64 / r.len() as f64
        })
        .collect()
}

/// Find the plate: base line (unless `base_row` is given), slab bottom and edges. `first`: for
/// every column, the first row of the heap (or of anything else standing on the plate's side
/// of the heap/air decision), e.g. [`first_heap_rows`]; `bg`: the backdrop's level.
pub fn find_plate(
    v: &Luma,
    lv: &Levels,
    t: f64,
    base_row: Option<f64>,
    first: &[usize],
    bg: &Background,
) -> Result<Plate, MeasureError> {
    let (w, h) = (v.width, v.height);
    let firstf: Vec<f64> = first.iter().map(|&y| y as f64).collect();
    let smooth = running_median(&firstf, (w / 200).max(4));
    let (apex_col, apex_rowf) = smooth
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, &y)| (i, y))
        .ok_or_else(|| MeasureError::NoHeap("empty image".into()))?;
    if apex_rowf >= h as f64 - 1.0 {
        return Err(MeasureError::NoHeap(
            "no region on the heap side of the threshold".into(),
        ));
    }
    let apex_row = apex_rowf as usize;
    let delta = (0.12 * lv.contrast()).max(4.0 * lv.noise).max(2.0);
    let base = match base_row {
        Some(b) => b,
        None => {
            // first pass: a narrow band around the apex
            let half = (w / 20).max(3);
            let (x0, x1) = (apex_col.saturating_sub(half), (apex_col + half + 1).min(w));
            let b1 = base_in_band(v, lv, &firstf, x0, x1, delta)?;
            // second pass: the columns of the heap's upper half, contiguous around the apex
            let limit = apex_rowf + 0.5 * (b1 - apex_rowf);
            let mut x0 = apex_col;
            while x0 > 0 && smooth[x0 - 1] <= limit {
                x0 -= 1;
            }
            let mut x1 = apex_col + 1;
            while x1 < w && smooth[x1] <= limit {
                x1 += 1;
            }
            if x1 - x0 > 2 * half {
                base_in_band(v, lv, &firstf, x0, x1, delta)?
            } else {
                b1
            }
        }
    };
    if !(base > apex_row as f64 && base < h as f64 - 2.0) {
        return Err(MeasureError::NoPlate(format!(
            "the base line (row {base:.1}) is not below the heap's top (row {apex_row})"
        )));
    }
    // slab bottom: the next step below the plate top, under the apex
    let half = (w / 20).max(3);
    let (x0, x1) = (apex_col.saturating_sub(half), (apex_col + half + 1).min(w));
    let y_from = (base.ceil() as usize + 3).min(h);
    let prof = row_profile(v, x0, x1, y_from, h);
    let slab_delta = (0.04 * lv.contrast()).max(2.0);
    let slab_bottom = slab_bottom_step(&prof, slab_delta, w / 2)
        .map(|p| p + y_from as f64)
        .unwrap_or(h as f64);
    let (left, right, edges_from_heap) = match plate_edges(v, lv, bg, base, slab_bottom, apex_col) {
        Ok((l, r)) => (l, r, false),
        // with the base row given, a plate that cannot be seen is replaced by the heap's toe
        Err(MeasureError::NoPlate(_)) if base_row.is_some() => {
            let (l, r) = heap_toe_edges(v, lv, t, base, apex_col)?;
            (l, r, true)
        }
        Err(e) => return Err(e),
    };
    Ok(Plate {
        base_row: base,
        left,
        right,
        slab_bottom,
        apex_col,
        apex_row,
        edges_from_heap,
    })
}

/// The bottom of the plate's front face in the row profile below its top: the first lasting
/// step out of the face's level that is at least half as big as the biggest within `range`
/// rows (the face → pedestal or → backdrop step; not the end of a shadow of grains on the
/// face's upper rows, which is a step into the face's level; not a pedestal → table step
/// further down).
fn slab_bottom_step(prof: &[f64], delta: f64, range: usize) -> Option<f64> {
    let mut steps = Vec::new();
    let mut from = 10;
    while steps.len() < 12 {
        let Some(s) = first_step(prof, from, delta, 3) else {
            break;
        };
        if s.pos > range as f64 {
            break;
        }
        // past this step and the 10 samples its local level looks back over
        from = (s.pos.ceil() as usize + 10).max(from + 1);
        steps.push(s);
    }
    let big = steps.iter().max_by(|a, b| {
        (a.after - a.before)
            .abs()
            .total_cmp(&(b.after - b.before).abs())
    })?;
    let size = (big.after - big.before).abs();
    // the face's own level: most of the rows down to the biggest step
    let mut face: Vec<f64> = prof[..(big.pos as usize).clamp(1, prof.len())].to_vec();
    let face = median(&mut face);
    steps
        .iter()
        .find(|s| {
            (s.after - s.before).abs() >= 0.5 * size
                && (s.before - face).abs() < (s.after - face).abs()
        })
        .map(|s| s.pos)
}

/// The base line from the row profile of columns `x0..x1` (rows from below their heap tops):
/// the first lasting step of the mean grey level to a plateau that is smooth along the rows
/// (the plate's front face), not to another band of grains (rows of glints or of gaps between
/// grains make steps in the mean too, but the rows after them are as rough as before).
fn base_in_band(
    v: &Luma,
    lv: &Levels,
    tops: &[f64],
    x0: usize,
    x1: usize,
    delta: f64,
) -> Result<f64, MeasureError> {
    let h = v.height;
    let low_top = tops[x0..x1].iter().cloned().fold(0.0, f64::max);
    let y0 = (low_top as usize + 4).min(h);
    if y0 + 16 >= h {
        return Err(MeasureError::NoPlate(
            "the heap reaches the bottom of the image: there is no plate below it in the picture"
                .into(),
        ));
    }
    let prof = row_profile(v, x0, x1, y0, h);
    let rough: Vec<f64> = (y0..h).map(|y| row_roughness(v, x0, x1, y)).collect();
    let floor = (2.5 * 1.13 * lv.noise).max(1.5);
    let mean = |p: &[f64], a: f64, b: f64| {
        let (a, b) = (a.max(0.0) as usize, (b.max(0.0) as usize).min(p.len()));
        let b = b.max(a + 1).min(p.len());
        p[a.min(b - 1)..b].iter().sum::<f64>() / (b - a.min(b - 1)) as f64
    };
    // a textured heap ends where the rows turn smooth (or, past a smooth band of the bottom
    // grains' lower halves, at the face's edge below)
    let textured = |e: f64, thr: f64| {
        let e = past_grain_bottoms(&prof, &rough, e, thr, delta).map_or(e, |s| s.pos);
        let step = (mean(&prof, e + 2.0, e + 8.0) - mean(&prof, e - 8.0, e - 2.0)).abs();
        (e + y0 as f64, (0.25 * step).max(4.0 * lv.noise).max(2.0))
    };
    let (coarse, tol) = match texture_edge(&rough, floor) {
        Some((e, thr)) => textured(e, thr),
        None => {
            let mut from = 10;
            let step = loop {
                let Some(step) = first_step(&prof, from, delta, BASE_PERSIST) else {
                    return Err(MeasureError::NoPlate(
                        "no horizontal edge (the plate top) below the heap: the plate's front \
                         face does not show as a band under the heap; give the plate top's row \
                         with --base-row"
                            .into(),
                    ));
                };
                let (before, after) = (
                    mean(&rough, step.pos - 8.0, step.pos - 2.0),
                    mean(&rough, step.pos + 2.0, step.pos + 8.0),
                );
                if after <= floor.max(0.6 * before) {
                    break Edge::Step(step);
                }
                // a flat (untextured) heap seen from above: its bottom grains stand on the
                // plate's top face, and the rows of their outlines are rough; the heap ends
                // where the rows turn smooth for good, within a grain bottom's height, as a
                // textured heap does
                if mean(&rough, 0.0, 6.0) <= floor {
                    if let Some(e) = smooth_from(&rough, step.pos.ceil() as usize, |r| r <= floor)
                        .filter(|&e| e - step.pos <= GRAIN_BOTTOM_BAND as f64)
                    {
                        break Edge::Texture(e);
                    }
                }
                from = (step.pos.ceil() as usize + 2).max(from + 1);
            };
            match step {
                Edge::Step(step) => {
                    // a step into the smooth lower halves of the bottom grains: the face is
                    // below them
                    let smooth = floor.max(0.6 * mean(&rough, step.pos - 8.0, step.pos - 2.0));
                    let step =
                        past_grain_bottoms(&prof, &rough, step.pos, smooth, delta).unwrap_or(step);
                    (
                        step.pos + y0 as f64,
                        (0.25 * (step.after - step.before).abs()).max(2.0),
                    )
                }
                Edge::Texture(e) => textured(e, floor),
            }
        }
    };
    let once = base_by_columns(v, x0, x1, coarse, tol).unwrap_or(coarse);
    Ok(base_by_columns(v, x0, x1, once, tol).unwrap_or(once))
}

/// Where the heap ends in `base_in_band`'s smooth-heap search: a grey step to the plate, or a
/// texture edge (the row where a flat heap's rough bottom rows turn smooth).
enum Edge {
    Step(Step),
    Texture(f64),
}

/// The first index at or after `from` from which `rough` stays `smooth` for `BASE_PERSIST`
/// rows.
fn smooth_from(rough: &[f64], from: usize, smooth: impl Fn(f64) -> bool) -> Option<f64> {
    (from..rough.len().saturating_sub(BASE_PERSIST))
        .find(|&i| rough[i..i + BASE_PERSIST].iter().all(|&r| smooth(r)))
        .map(|i| i as f64)
}

/// Where a textured heap's rows (roughness well above the smooth rows') give way to smooth rows
/// that stay smooth for `BASE_PERSIST` rows: index into `rough` of the first smooth row, and the
/// roughness below which a row is smooth. None when the heap itself is smooth (then the grey
/// levels must tell).
fn texture_edge(rough: &[f64], floor: f64) -> Option<(f64, f64)> {
    if rough.len() < 16 {
        return None;
    }
    let mut top: Vec<f64> = rough[..6].to_vec();
    let heap = median(&mut top);
    let mut all = rough.to_vec();
    all.sort_by(|a, b| a.total_cmp(b));
    let smooth = all[all.len() / 5].max(0.5 * floor);
    if heap < 2.0 * smooth.max(floor) {
        return None;
    }
    let thr = smooth + 0.3 * (heap - smooth);
    smooth_from(rough, 4, |r| r < thr).map(|i| (i, thr))
}

/// The top of the plate's front face when its bottom edge (face → pedestal or backdrop) was taken
/// for the plate top (`plate.base_row`), for a heap whose lowest grains are shaded down to nearly
/// the face's level so that no step stood out from above (light sand on a grey face). Column by
/// column under the apex, going up from just above that edge, where the grey level first leaves
/// the column's face level for good; grains touching the face cast contact shadows on its top
/// rows, which only ever move that point down, so the face top is a high quantile of the columns'
/// points (the highest quarter; a few columns where a grain's bottom matches the face's level
/// reach higher), accepted when a quarter of the columns agree with it within 1.5 px
/// (a straight edge) and the face below it is at least `2 × BASE_PERSIST` rows high.
pub fn face_top_above(v: &Luma, lv: &Levels, plate: &Plate) -> Option<f64> {
    let w = v.width;
    let half = (w / 20).max(3);
    let (x0, x1) = (
        plate.apex_col.saturating_sub(half),
        (plate.apex_col + half + 1).min(w),
    );
    let bottom = (plate.base_row.floor() as usize).checked_sub(3)?;
    let top = plate.apex_row.max(bottom.saturating_sub(400));
    if bottom < top + 3 * BASE_PERSIST {
        return None;
    }
    let tol = (4.0 * lv.noise).max(4.0);
    let mut rows: Vec<f64> = (x0..x1)
        .filter_map(|x| {
            let g = |y: usize| v.get(x, y) as f64;
            let mut face: Vec<f64> = (bottom - 8..bottom).map(g).collect();
            let f = median(&mut face);
            let mut y = bottom - 8;
            while y > top + 2 {
                if (g(y - 1) - f).abs() > tol && (g(y - 2) - f).abs() > tol {
                    // the edge between row y (face) and y − 1 (beyond), at the mid-level
                    let mid = 0.5 * (f + g(y - 2));
                    let (a, b) = (g(y - 1), g(y));
                    let t = if (b - a).abs() > 1e-9 {
                        (mid - a) / (b - a)
                    } else {
                        0.5
                    };
                    return Some(y as f64 - 1.0 + t.clamp(0.0, 1.0));
                }
                y -= 1;
            }
            None
        })
        .collect();
    if rows.len() * 2 < x1 - x0 {
        return None;
    }
    rows.sort_by(|a, b| a.total_cmp(b));
    let edge = rows[rows.len() / 4];
    let agree = rows.iter().filter(|&&r| (r - edge).abs() <= 1.5).count();
    let face_rows = plate.base_row - edge;
    (agree * 4 >= rows.len() && face_rows >= (2 * BASE_PERSIST) as f64).then_some(edge)
}

/// Longest smooth band of the bottom grains' lower halves that is taken for heap, rows.
const GRAIN_BOTTOM_BAND: usize = 4 * BASE_PERSIST;

/// The smooth rows where a textured heap ends (`e`, from [`texture_edge`]) need not be the
/// plate's face: under a back light the lower halves of the bottom grains are dark and free of
/// glints, a smooth band at the heap's own level, and the face starts at the step below it.
/// Returns that step (at an index into `prof`) when the rows from `e` are such a band: no longer
/// than [`GRAIN_BOTTOM_BAND`]; nearer the level of the heap rows above it than half its step to
/// the rows after it, which are smooth for `BASE_PERSIST` rows (roughness below `thr`); and that
/// step goes back the other way (darker grain bottoms, then a brighter face, or the reverse).
/// None otherwise: then `e` is the face's top. A face between the heap's level and what lies
/// below it (light sand, a grey face, a dark backdrop) is never taken for grain bottoms.
fn past_grain_bottoms(prof: &[f64], rough: &[f64], e: f64, thr: f64, delta: f64) -> Option<Step> {
    let i = e as usize;
    if i < 8 || i + 6 > prof.len() {
        return None;
    }
    let mean = |a: usize, b: usize| prof[a..b].iter().sum::<f64>() / (b - a) as f64;
    let (heap, band) = (mean(i - 8, i - 2), mean(i + 1, i + 6));
    // the next step below the band (not the heap → band step itself, which a search from inside
    // the band still sees through its look-back window)
    let mut from = i + 1;
    let step = loop {
        let s = first_step(prof, from, delta, BASE_PERSIST)?;
        if s.pos > e + 3.0 {
            break s;
        }
        from = (s.pos.ceil() as usize + 1).max(from + 1);
    };
    let at = step.pos.ceil() as usize;
    let face_rows = rough.get(at + 2..at + 2 + BASE_PERSIST)?;
    let is_band = step.pos - e <= GRAIN_BOTTOM_BAND as f64
        && face_rows.iter().all(|&r| r < thr)
        && (band - heap).abs() <= 0.5 * (step.after - band).abs()
        && (step.after - band).signum() != (band - heap).signum();
    is_band.then_some(step)
}

/// Mean absolute difference of neighbouring pixels along row y over columns x0..x1.
fn row_roughness(v: &Luma, x0: usize, x1: usize, y: usize) -> f64 {
    let r = &v.row(y)[x0..x1];
    if r.len() < 2 {
        return 0.0;
    }
    r.windows(2)
        .map(|p| (p[1] as i32 - p[0] as i32).unsigned_abs())
        .sum::<u32>() as f64
        / (r.len() - 1) as f64
}

/// The plate top, column by column, near the row `coarse`: in each column, where the grey level
/// leaves the slab's own level (within `tol`) going up, located at the mid-level between the
/// slab and what lies 2–4 px above; the median over the columns. Column by column, because the
/// heap's lowest layer is not one level: dark grains, bright gaps between them (the light panel
/// seen through), glints, each meeting the plate top at the same row. None if few columns tell.
fn base_by_columns(v: &Luma, x0: usize, x1: usize, coarse: f64, tol: f64) -> Option<f64> {
    let c = coarse.round() as usize;
    let mut found: Vec<f64> = (x0..x1)
        .filter_map(|x| face_top_in_column(v, x, c, tol))
        .collect();
    (found.len() * 2 >= x1 - x0).then(|| median(&mut found))
}

/// The top of the plate's front face in column x near row `c` (within −10…+4 px): where the
/// grey level, going up from the face's own level (the median of rows c+5…c+10), first leaves
/// it by more than `tol`, located at the mid-level between the face and what lies beyond.
pub fn face_top_in_column(v: &Luma, x: usize, c: usize, tol: f64) -> Option<f64> {
    face_edge_in_column(v, x, c, tol, -1)
}

/// The top (`dir` = −1) or bottom (`dir` = +1) edge of the plate's front face in column x near
/// row `c`: see [`face_top_in_column`]; for the bottom, the face's level is taken above the
/// edge and the search goes down.
pub fn face_edge_in_column(v: &Luma, x: usize, c: usize, tol: f64, dir: isize) -> Option<f64> {
    let h = v.height as isize;
    let c = c as isize;
    if c < 12 || c + 12 > h {
        return None;
    }
    let g = |y: isize| v.get(x, y as usize) as f64;
    // inside the face: 5…10 px from the edge, away from the search direction
    let mut slab: Vec<f64> = (5..11).map(|k| g(c - dir * k)).collect();
    let s = median(&mut slab);
    let yn = (-4..=10)
        .map(|k| c + dir * k)
        .find(|&y| (g(y) - s).abs() > tol)?;
    // the level beyond the edge: follow the profile on while it keeps moving away from the
    // face's level (the rest of a blurred edge), at most 4 px
    let away = (g(yn) - s).signum();
    let mut far = yn;
    while (far + dir) >= 0
        && (far + dir) < h
        && (far - yn).abs() < 4
        && away * (g(far + dir) - g(far)) > 0.0
    {
        far += dir;
    }
    // the profile from the face into the beyond, in image order
    let (lo, hi) = if dir < 0 {
        (far, (yn + 2).min(h - 1))
    } else {
        ((yn - 2).max(0), far)
    };
    let prof: Vec<f64> = (lo..=hi).map(g).collect();
    let near = if dir < 0 { yn - lo } else { yn - 1 - lo };
    crossing(
        &prof,
        0.5 * (g(far) + s),
        near.max(0) as usize,
        1 + (far - yn).unsigned_abs(),
    )
    .map(|p| p + lo as f64)
}

/// Sub-pixel plate edges from the rows of the slab: in each row, where the slab's level gives
/// way to the backdrop's (from the model, so that vignetting does not count as slab).
pub fn plate_edges(
    v: &Luma,
    lv: &Levels,
    bg: &Background,
    base: f64,
    slab_bottom: f64,
    apex_col: usize,
) -> Result<(f64, f64), MeasureError> {
    let h = v.height;
    let band = slab_bottom - base;
    let m = (band / 4.0).clamp(1.0, 6.0);
    let (ya, yb) = (
        (base + m).ceil() as usize,
        ((slab_bottom - m).floor() as usize).min(h - 1),
    );
    if yb < ya {
        return Err(MeasureError::NoPlate(format!(
            "the plate's front face is too thin ({band:.1} px) to find its edges"
        )));
    }
    edges_in_rows(v, lv, bg, ya, yb.min(ya + 40), apex_col)
}

/// The plate edges from rows `ya..=yb` of the slab (see [`plate_edges`]).
pub fn edges_in_rows(
    v: &Luma,
    lv: &Levels,
    bg: &Background,
    ya: usize,
    yb: usize,
    apex_col: usize,
) -> Result<(f64, f64), MeasureError> {
    let w = v.width;
    let sep = (0.06 * lv.contrast()).max(3.0 * lv.noise);
    let min_step = (4.0 * lv.noise).max(0.03 * lv.contrast()).max(3.0);
    let (mut ls, mut rs) = (Vec::new(), Vec::new());
    let (mut off_left, mut off_right) = (0usize, 0usize);
    let half = (w / 20).max(3);
    for y in ya..=yb {
        let row: Vec<f64> = v.row(y).iter().map(|&g| g as f64).collect();
        let mut mid: Vec<f64> =
            row[apex_col.saturating_sub(half)..(apex_col + half + 1).min(w)].to_vec();
        let slab = median(&mut mid);
        // a slab that reaches the border: the border pixels look like slab, not backdrop
        let runs_off = |x0: usize, x1: usize| {
            let border = row[x0..x1].iter().sum::<f64>() / (x1 - x0) as f64;
            let b = bg.at(0.5 * (x0 + x1) as f64, y as f64 + 0.5);
            (slab - b).abs() > sep && (border - slab).abs() < (border - b).abs()
        };
        let l = edge_in_row(&row, apex_col, -1, min_step);
        let r = edge_in_row(&row, apex_col, 1, min_step);
        off_left += (l.is_none() && runs_off(0, 6.min(w))) as usize;
        off_right += (r.is_none() && runs_off(w.saturating_sub(6), w)) as usize;
        let (Some(l), Some(r)) = (l, r) else {
            continue;
        };
        ls.push(l);
        rs.push(r);
    }
    // the edges most rows agree on (within 1 px); rows with shadows, or below a slab whose
    // bottom was not seen (pedestal, table), disagree
    let robust = |v: &mut Vec<f64>| -> Option<f64> {
        // most agreeing rows; among equals, the upper rows
        let best = v
            .iter()
            .enumerate()
            .map(|(i, &c)| (v.iter().filter(|&&x| (x - c).abs() <= 1.0).count(), i, c))
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))?;
        let inl: Vec<f64> = v
            .iter()
            .cloned()
            .filter(|x| (x - best.2).abs() <= 1.0)
            .collect();
        Some(inl.iter().sum::<f64>() / inl.len() as f64)
    };
    if ls.is_empty() && (off_left > 0 || off_right > 0) {
        let side = if off_left >= off_right {
            "left"
        } else {
            "right"
        };
        return Err(MeasureError::OffImage(format!(
            "the plate runs off the {side} edge of the image: its front face reaches the border \
             (leave some background beside the plate in every view)"
        )));
    }
    let (l, r) = (robust(&mut ls), robust(&mut rs));
    match (l, r) {
        (Some(l), Some(r)) if l > 1.0 && r < w as f64 - 1.0 => Ok((l, r)),
        _ => Err(MeasureError::NoPlate(
            "cannot find the plate's left and right ends: under the heap there is no band \
             (the plate's front face) that differs from the backdrop beside it; light the \
             plate's front face or use a plate that contrasts with the backdrop, or give the \
             scale with --mm-per-px and the plate top with --base-row"
                .into(),
        )),
    }
}

/// The heap's extent 3 px above the base line: where that row leaves the heap on both sides
/// of the apex column (sub-pixel crossing of `t`).
fn heap_toe_edges(
    v: &Luma,
    lv: &Levels,
    t: f64,
    base: f64,
    apex_col: usize,
) -> Result<(f64, f64), MeasureError> {
    let y = (base.floor() as usize).saturating_sub(3);
    let row: Vec<f64> = v.row(y).iter().map(|&g| g as f64).collect();
    let w = row.len();
    let walk = |dir: isize| -> Result<f64, MeasureError> {
        let mut x = apex_col as isize;
        while x > 0 && x < w as isize - 1 && lv.heap_side(row[x as usize], t) {
            x += dir;
        }
        if x <= 0 || x >= w as isize - 1 {
            return Err(MeasureError::OffImage(format!(
                "the heap's toe reaches the {} edge of the image",
                if dir < 0 { "left" } else { "right" }
            )));
        }
        let near = if dir < 0 {
            x as usize
        } else {
            (x - 1) as usize
        };
        crossing(&row, t, near, 2).ok_or_else(|| {
            MeasureError::NoPlate("cannot locate the heap's toe on the base row".into())
        })
    };
    let (l, r) = (walk(-1)?, walk(1)?);
    if r - l < 10.0 {
        return Err(MeasureError::NoPlate(format!(
            "the heap is only {:.1} px wide at the given base row",
            r - l
        )));
    }
    Ok((l, r))
}

/// Sub-pixel column of the plate's end in one row of its front face: the steepest step of the
/// row (3-px means either side) from `from` towards the border in direction `dir` (-1 left,
/// +1 right), located where the row crosses the mid-level of the plateaus either side. The
/// steepest step, not a level: a cylinder's front face is shaded, brighter in the middle and
/// darker at the ends, and may be near the backdrop's level there. None: no step of `min_step`.
fn edge_in_row(row: &[f64], from: usize, dir: isize, min_step: f64) -> Option<f64> {
    let w = row.len() as isize;
    let mean3 = |a: isize| (row[a as usize] + row[(a + 1) as usize] + row[(a + 2) as usize]) / 3.0;
    let mut steps: Vec<(f64, isize)> = Vec::new();
    let mut x = from as isize + 3 * dir;
    while x >= 4 && x < w - 4 {
        // means of the 3 px before x (towards the slab) and the 3 px from x on
        let (inner, outer) = if dir > 0 {
            (mean3(x - 3), mean3(x))
        } else {
            (mean3(x + 1), mean3(x - 2))
        };
        steps.push(((outer - inner).abs(), x));
        x += dir;
    }
    let d_max = steps.iter().map(|s| s.0).fold(0.0, f64::max);
    // a step stands out from the row's own ripple (noise, JPEG, shading)
    let mut ds: Vec<f64> = steps.iter().map(|s| s.0).collect();
    let ripple = 8.0 * median(&mut ds);
    let thr = min_step.max(ripple);
    if d_max < thr {
        return None;
    }
    let side = |c: isize, a: isize, b: isize| -> Option<Vec<f64>> {
        let (a, b) = (c + dir * a, c + dir * b);
        let (lo, hi) = (a.min(b), a.max(b));
        (lo >= 0 && hi < w).then(|| row[lo as usize..=hi as usize].to_vec())
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // the outermost clear step: shadows on the face (of grains over the rim) and, seen from
    // above, the heap's toe on the plate are inside it, and may be stronger; a clear step
    // separates two levels that differ by more than the noise beyond it (a shadow sampled
    // with few rays, a textured backdrop)
    let mut k = steps.len();
    let (c, bg_l, slab_l) = loop {
        k = steps[..k].iter().rposition(|s| s.0 >= thr)?;
        // the peak of that step
        while k > 0 && steps[k - 1].0 >= steps[k].0 {
            k -= 1;
        }
        let c = steps[k].1;
        if let (Some(near), Some(mut far), Some(inner)) =
            (side(c, 4, 10), side(c, 4, 14), side(c, -10, -4))
        {
            let (o, i) = (mean(&near), mean(&inner));
            let m = median(&mut far);
            let mut dev: Vec<f64> = far.iter().map(|x| (x - m).abs()).collect();
            let noise = 1.4826 * median(&mut dev);
            if (o - i).abs() >= thr.max(4.0 * noise) {
                break (c as usize, o, i);
            }
        }
        if k == 0 {
            return None;
        }
    };
    crossing(row, 0.5 * (bg_l + slab_l), c.saturating_sub(1), 5)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row profile and roughness of: textured heap rows (level 45, rough 7) to row 40, then a
    /// smooth band of `band_rows` at level `band`, then a smooth face at `face` to row 120, then
    /// rows at `below`.
    fn rows(band_rows: usize, band: f64, face: f64, below: f64) -> (Vec<f64>, Vec<f64>) {
        let (mut prof, mut rough) = (Vec::new(), Vec::new());
        for y in 0..160 {
            let (p, r) = if y < 40 {
                (45.0 + if y % 2 == 0 { 3.0 } else { -3.0 }, 7.0)
            } else if y < 40 + band_rows {
                (band, 1.8)
            } else if y < 120 {
                (face, 1.7)
            } else {
                (below, 1.5)
            };
            prof.push(p);
            rough.push(r);
        }
        (prof, rough)
    }

    #[test]
    fn the_smooth_lower_halves_of_the_bottom_grains_are_passed_over_to_the_face() {
        // backlit: dark grain bottoms (28) under dark grains (45), a bright face (128)
        let (prof, rough) = rows(17, 28.0, 128.0, 35.0);
        let s = past_grain_bottoms(&prof, &rough, 40.0, 4.0, 15.0).expect("the face below");
        assert!((s.pos - 56.5).abs() < 1.0, "face top at {}", s.pos);
        assert!((s.after - 128.0).abs() < 1.0);
        // no band: the smooth rows from the heap's end are the face itself (its next step, the
        // face's bottom, goes on the same way as heap → face: light sand on a grey face over
        // a dark pedestal)
        let (prof, rough) = rows(0, 0.0, 118.0, 35.0);
        let mut prof = prof;
        prof[..40].iter_mut().for_each(|p| *p += 135.0);
        assert_eq!(past_grain_bottoms(&prof, &rough, 40.0, 4.0, 15.0), None);
        // ... even when that face is thin and near the heap's level: a step that goes on the
        // same way is the face's bottom, not its top
        let (mut prof, rough) = rows(17, 150.0, 35.0, 35.0);
        prof[..40].iter_mut().for_each(|p| *p += 135.0);
        assert_eq!(past_grain_bottoms(&prof, &rough, 40.0, 4.0, 15.0), None);
        // a band longer than a grain's lower half is not one
        let (prof, rough) = rows(GRAIN_BOTTOM_BAND + 8, 28.0, 128.0, 35.0);
        assert_eq!(past_grain_bottoms(&prof, &rough, 40.0, 4.0, 15.0), None);
        // a band at a level of its own (nearer the face's than the heap's) is the face
        let (prof, rough) = rows(17, 100.0, 128.0, 35.0);
        assert_eq!(past_grain_bottoms(&prof, &rough, 40.0, 4.0, 15.0), None);
    }

    /// A triangle heap whose toe (row 150) is as wide as the 240 px plate face (rows 150-190),
    /// grains hanging 10 px over each rim, on a 120 px pedestal (rows 190-220): the real face
    /// passes; a band half-way up the heap fails, and so does the face's bottom edge taken for
    /// the plate top with the pedestal's edges (a face not told from the backdrop).
    /// Light sand shaded down to 104 over rows 80-99, on a 118 face (rows 100-179) with contact
    /// shadows (90) on its top 6 rows in the columns where a grain touches it, over a 35
    /// pedestal; the face's bottom edge (row 180) was taken for the plate top.
    fn sand_on_grey(shadowed: impl Fn(u32) -> bool) -> (image::GrayImage, Plate) {
        let img = image::GrayImage::from_fn(400, 240, |x, y| {
            let g = match y {
                0..=79 => 170.0 + if (x / 7 + y / 5) % 2 == 0 { 6.0 } else { -6.0 },
                80..=99 => 170.0 - 66.0 * (y - 80) as f64 / 19.0,
                100..=105 if shadowed(x) => 90.0,
                100..=179 => 118.0,
                _ => 35.0,
            };
            image::Luma([g as u8])
        });
        let plate = Plate {
            base_row: 180.0,
            left: 140.0,
            right: 260.0,
            slab_bottom: 240.0,
            apex_col: 200,
            apex_row: 10,
            edges_from_heap: false,
        };
        (img, plate)
    }

    #[test]
    fn the_face_top_above_a_bottom_edge_taken_for_it_is_found_through_contact_shadows() {
        let lv = Levels {
            background: 40.0,
            heap: 170.0,
            dark_heap: false,
            noise: 1.0,
        };
        // grains touch the face in 60 % of the columns: their shadows end at row 106
        let (img, plate) = sand_on_grey(|x| (x / 10) % 5 < 3);
        let top = face_top_above(&Luma::new(&img), &lv, &plate).expect("the face's top");
        assert!((top - 100.0).abs() < 1.0, "face top at {top}");
        // (the median column, shadowed, would put it at the shadows' end, row 106)
        // a face too thin below the found edge is no face
        let (img, mut plate) = sand_on_grey(|x| (x / 10) % 5 < 3);
        plate.base_row = 110.0;
        assert_eq!(face_top_above(&Luma::new(&img), &lv, &plate), None);
    }

    #[test]
    fn a_band_inside_the_heap_or_an_edge_below_the_face_is_not_taken_for_the_plate() {
        let (w, h) = (400u32, 240u32);
        let mask = image::GrayImage::from_fn(w, h, |x, y| {
            let (x, y) = (x as f64, y as f64);
            let heap = y < 150.0 && (x - 200.0).abs() < 120.0 * (y - 30.0) / 120.0;
            let face = (150.0..190.0).contains(&y) && (x - 200.0).abs() < 120.0;
            let hang = (140.0..160.0).contains(&y) && (x - 200.0).abs() < 130.0;
            let pedestal = (190.0..220.0).contains(&y) && (x - 200.0).abs() < 60.0;
            image::Luma([if heap || face || hang || pedestal {
                255
            } else {
                0
            }])
        });
        let plate = |base_row: f64, half: f64, slab_bottom: f64| Plate {
            base_row,
            left: 200.0 - half,
            right: 200.0 + half,
            slab_bottom,
            apex_col: 200,
            apex_row: 30,
            edges_from_heap: false,
        };
        assert!(check_face_rows(&mask, &plate(150.0, 120.0, 190.0)).is_ok());
        // the band at row 90 is 60 px wide each side there; below it the heap widens
        let err = check_face_rows(&mask, &plate(90.0, 60.0, 150.0)).unwrap_err();
        assert!(err.to_string().contains("inside the heap"), "{err}");
        // the face's bottom edge with the pedestal's ends: the face is beside it just above
        let err = check_face_rows(&mask, &plate(190.0, 60.0, 220.0)).unwrap_err();
        assert!(
            err.to_string().contains("much wider than the plate"),
            "{err}"
        );
    }

    #[test]
    fn step_of_a_blurred_edge_is_found_at_the_edge() {
        // a step at 40.3 blurred with sigma 1.5: erf profile
        let p: Vec<f64> = (0..80)
            .map(|i| {
                let x = (i as f64 + 0.5 - 40.3) / (1.5 * std::f64::consts::SQRT_2);
                100.0 + 60.0 * 0.5 * (1.0 + erf(x))
            })
            .collect();
        let s = first_step(&p, 10, 10.0, 8).unwrap();
        assert!((s.pos - 40.3).abs() < 0.02, "{}", s.pos);
        assert!((s.before - 100.0).abs() < 0.5 && (s.after - 160.0).abs() < 0.5);
    }

    /// Abramowitz–Stegun 7.1.26 (|error| < 1.5e-7).
    fn erf(x: f64) -> f64 {
        let t = 1.0 / (1.0 + 0.3275911 * x.abs());
        let y = 1.0
            - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t
                + 0.254829592)
                * t
                * (-x * x).exp();
        y.copysign(x)
    }
}

/// A plate found in the wrong place has heap beside it: a band of grains inside a heap of big
/// grains taken for the plate's front face has heap beside it in the rows of its face; an edge
/// below the face (face → pedestal) taken for the plate top has the face and the toe beside it in
/// the rows just above. In a band taken for the face: the heap goes on below the
/// "plate top", wider than the "plate". In the rows of a real face, nothing the air cannot
/// reach lies further out than grains hanging over the rim (8 % of the plate width), in more
/// than a few rows. An error naming what was found, so that such a view fails instead of being misread.
pub fn check_face_rows(mask: &image::GrayImage, plate: &Plate) -> Result<(), MeasureError> {
    let (w, h) = (mask.width() as usize, mask.height() as i64);
    let width = plate.right - plate.left;
    let margin = 0.08 * width;
    let (lo, hi) = (plate.left - margin, plate.right + margin);
    let raw = mask.as_raw();
    // rows in y0..y1 where more than 5 % of the plate width of mask lies beyond the margin
    let wide = |y0: i64, y1: i64| {
        (y0.max(0)..y1.min(h))
            .filter(|&y| {
                let row = &raw[y as usize * w..(y as usize + 1) * w];
                let outside = row
                    .iter()
                    .enumerate()
                    .filter(|&(x, &m)| m != 0 && ((x as f64) < lo || (x as f64) > hi))
                    .count();
                outside as f64 > 0.05 * width
            })
            .count() as i64
    };
    let y0 = plate.base_row.ceil() as i64 + 2;
    let y1 = ((plate.slab_bottom.floor() as i64) - 2).min(h);
    if y1 > y0 && wide(y0, y1) >= 4.max((y1 - y0) / 4) {
        return Err(MeasureError::NoPlate(format!(
            "what looks like the plate (top at row {:.1}, edges at columns {:.0} and {:.0}) has \
             heap beside it below its top: it is a band inside the heap, not the plate; give the \
             plate top's row with --base-row",
            plate.base_row, plate.left, plate.right
        )));
    }
    // just above a real plate top the heap's toe is no wider than the plate (a grain standing
    // on the rim hangs over it by less than its radius)
    let top = plate.base_row.floor() as i64;
    if wide(top - 10, top - 1) >= 6 {
        return Err(MeasureError::NoPlate(format!(
            "the heap just above what looks like the plate top (row {:.1}) is much wider than the \
             plate found there (columns {:.0} to {:.0}): the plate's front face was not told \
             from the background (a face as dark or as light as the backdrop), and a lower edge \
             was taken for it; give the plate top's row with --base-row",
            plate.base_row, plate.left, plate.right
        )));
    }
    Ok(())
}
