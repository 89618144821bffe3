//! The heap/air boundary above the base line, one sub-pixel height per image column.
//!
//! Coarse: in each column over the plate, the heap is the run of heap-side pixels going up from
//! the base line (gaps of up to 2 px bridged); its top is the coarse edge. Stray grains above
//! the surface are separate runs and so are never reached; bumps that differ from the running
//! median of the tops are dropped. Fine: the grey level along the column crosses the mid-level
//! between the local air level (above the edge) and the local heap level (below), both smoothed
//! along the boundary; the crossing is interpolated linearly between pixel centres.
use crate::binarize::{crossing, median, Levels};
use crate::error::MeasureError;
use crate::image_io::Luma;
use crate::plate::{running_median, Plate};

/// Heights above the base line per column (x = column centre, px).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Boundary {
    /// column centres, px
    pub x: Vec<f64>,
    /// height above the base line, px (positive up)
    pub h: Vec<f64>,
    /// false where the column could not be measured (then `h` is interpolated)
    pub valid: Vec<bool>,
}

const GAP: usize = 2;
const BASE_MARGIN: usize = 3;
const REACH: usize = 8;
const WIN: usize = 8;

/// The columns over the plate and the row just above the blur of the plate top where the
/// boundary search starts.
fn plate_columns(w: usize, plate: &Plate) -> Result<(usize, usize, usize), MeasureError> {
    let c0 = ((plate.left - 0.5).ceil().max(0.0)) as usize;
    let c1 = (((plate.right - 0.5).floor()) as usize).min(w - 1);
    if c1 <= c0 + 4 {
        return Err(MeasureError::NoPlate(
            "the plate is only a few pixels wide".into(),
        ));
    }
    // start 5 px above the plate top: the blur mixes the slab's grey into the rows just above
    let ys = (plate.base_row.ceil() as usize).saturating_sub(2 + BASE_MARGIN);
    Ok((c0, c1, ys))
}

/// Extract the boundary over the plate, the heap in each column being the run of pixels on the
/// heap side of the grey level `t` going up from the plate top (gaps of up to 2 px bridged).
pub fn extract(
    v: &Luma,
    lv: &Levels,
    t: f64,
    fixed_threshold: Option<f64>,
    plate: &Plate,
) -> Result<Boundary, MeasureError> {
    let (c0, c1, ys) = plate_columns(v.width, plate)?;
    let lut = lv.heap_lut(t);
    let top = column_tops(c0, c1, ys, |x, y| lut[v.get(x, y) as usize])?;
    refine(v, lv, fixed_threshold, plate, c0, ys, top)
}

/// Extract the boundary over the plate from a heap mask (255: what the air cannot reach, see
/// `segment`): in each column the first mask pixel from the top, which the grey levels then
/// locate to sub-pixel precision.
pub fn extract_masked(
    v: &Luma,
    lv: &Levels,
    mask: &image::GrayImage,
    fixed_threshold: Option<f64>,
    plate: &Plate,
) -> Result<Boundary, MeasureError> {
    let (c0, c1, ys) = plate_columns(v.width, plate)?;
    let (w, raw) = (v.width, mask.as_raw());
    // the air comes from above: the heap's top is the first mask pixel from the image top
    // (gaps lower down, between the grains on the plate, do not matter)
    let top: Vec<usize> = (c0..=c1)
        .map(|x| (0..=ys).find(|&y| raw[y * w + x] != 0).unwrap_or(ys + 1))
        .collect();
    if top.iter().any(|&t| t == 0) {
        return Err(MeasureError::OffImage(
            "the heap reaches the top edge of the image: leave some background above the \
             heap's top"
                .into(),
        ));
    }
    refine(v, lv, fixed_threshold, plate, c0, ys, top)
}

/// For columns c0..=c1, the top row of the run of `is_heap` pixels going up from row `ys`
/// (gaps of up to `GAP` px bridged); `ys + 1` where the column is not heap at `ys`.
fn column_tops(
    c0: usize,
    c1: usize,
    ys: usize,
    is_heap: impl Fn(usize, usize) -> bool,
) -> Result<Vec<usize>, MeasureError> {
    let n = c1 - c0 + 1;
    let mut top = vec![ys + 1; n];
    let mut active: Vec<bool> = (c0..=c1).map(|x| is_heap(x, ys)).collect();
    let mut gap = vec![0usize; n];
    let mut open = active.iter().filter(|a| **a).count();
    let mut y = ys;
    loop {
        for i in 0..n {
            if !active[i] {
                continue;
            }
            if is_heap(c0 + i, y) {
                top[i] = y;
                gap[i] = 0;
            } else {
                gap[i] += 1;
                if gap[i] > GAP {
                    active[i] = false;
                    open -= 1;
                }
            }
        }
        if open == 0 || y == 0 {
            break;
        }
        y -= 1;
    }
    if open > 0 && active.iter().zip(&top).any(|(a, &tp)| *a && tp == 0) {
        return Err(MeasureError::OffImage(
            "the heap reaches the top edge of the image: leave some background above the \
             heap's top"
                .into(),
        ));
    }
    Ok(top)
}

/// From the coarse column tops to sub-pixel heights above the base line.
fn refine(
    v: &Luma,
    lv: &Levels,
    fixed_threshold: Option<f64>,
    plate: &Plate,
    c0: usize,
    ys: usize,
    top: Vec<usize>,
) -> Result<Boundary, MeasureError> {
    let (w, n) = (v.width, top.len());
    let topf: Vec<f64> = top.iter().map(|&t| t as f64).collect();
    let med = running_median(&topf, (w / 200).max(4));
    let heap_px = (plate.base_row - plate.apex_row as f64).max(1.0);
    let tol = (0.03 * heap_px).max(6.0);
    let mut valid: Vec<bool> = topf
        .iter()
        .zip(&med)
        .map(|(a, m)| (a - m).abs() <= tol)
        .collect();
    // local air and heap levels per column
    let mut air = vec![f64::NAN; n];
    let mut heap = vec![f64::NAN; n];
    for i in 0..n {
        let (x, tp) = (c0 + i, top[i]);
        if tp > ys {
            continue;
        }
        if tp >= REACH + WIN {
            air[i] = mean_col(v, x, tp - REACH - WIN, tp - REACH);
        }
        if tp + REACH + WIN <= ys {
            heap[i] = mean_col(v, x, tp + REACH + 1, tp + REACH + WIN + 1);
        }
    }
    let air = smooth_levels(&air, 15, lv.background);
    let heap = smooth_levels(&heap, 15, lv.heap);
    let mut hs = vec![0.0; n];
    let mut prof = Vec::with_capacity(2 * (REACH + WIN) + 2);
    for i in 0..n {
        let (x, tp) = (c0 + i, top[i]);
        if tp > ys {
            hs[i] = 0.0; // the heap does not reach 5 px above the plate here
            continue;
        }
        let level = fixed_threshold.unwrap_or(0.5 * (air[i] + heap[i]));
        let ya = tp.saturating_sub(REACH + 2);
        let yb = (tp + REACH + 2).min(ys + 1);
        prof.clear();
        prof.extend((ya..=yb).map(|y| v.get(x, y) as f64));
        match crossing(&prof, level, (tp - ya).saturating_sub(1), REACH) {
            Some(c) => hs[i] = plate.base_row - (ya as f64 + c),
            None => valid[i] = false,
        }
    }
    interpolate_invalid(&mut hs, &valid);
    let x = (c0..c0 + n).map(|c| c as f64 + 0.5).collect();
    Ok(Boundary {
        x,
        h: hs,
        valid: std::mem::take(&mut valid),
    })
}

/// Mean grey level of column x over rows y0..y1.
fn mean_col(v: &Luma, x: usize, y0: usize, y1: usize) -> f64 {
    (y0..y1).map(|y| v.get(x, y) as f64).sum::<f64>() / (y1 - y0).max(1) as f64
}

/// Running median of the finite values within ±k; `fallback` where there are none.
fn smooth_levels(v: &[f64], k: usize, fallback: f64) -> Vec<f64> {
    let n = v.len();
    let mut buf = Vec::with_capacity(2 * k + 1);
    (0..n)
        .map(|i| {
            buf.clear();
            buf.extend(
                v[i.saturating_sub(k)..(i + k + 1).min(n)]
                    .iter()
                    .filter(|x| x.is_finite()),
            );
            if buf.is_empty() {
                fallback
            } else {
                median(&mut buf)
            }
        })
        .collect()
}

/// Replace invalid samples by linear interpolation between the nearest valid ones.
fn interpolate_invalid(h: &mut [f64], valid: &[bool]) {
    let idx: Vec<usize> = (0..h.len()).filter(|&i| valid[i]).collect();
    if idx.is_empty() {
        return;
    }
    for i in 0..h.len() {
        if valid[i] {
            continue;
        }
        let p = idx.partition_point(|&j| j < i);
        h[i] = match (p.checked_sub(1).map(|q| idx[q]), idx.get(p)) {
            (Some(a), Some(&b)) => h[a] + (h[b] - h[a]) * (i - a) as f64 / (b - a) as f64,
            (Some(a), None) => h[a],
            (None, Some(&b)) => h[b],
            (None, None) => 0.0,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_fills_gaps_linearly() {
        let mut h = vec![0.0, 99.0, 99.0, 3.0, 4.0];
        interpolate_invalid(&mut h, &[true, false, false, true, true]);
        assert_eq!(h, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
    }
}
