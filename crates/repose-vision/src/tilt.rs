//! A camera a little above the plate top sees the plate's top face as an ellipse: the top edge of
//! the plate's front face is then the near half of that ellipse, an arc that sags below the
//! ellipse's centre row by b = a·sin(elevation) in the middle (a: half the plate's width in the
//! image) and meets it at the plate's ends. This module finds that arc column by column, fits
//! it, and gives the base line (the centre row, where the plate top's diameter across the view
//! lies), the plate ends at the height of the front face's middle there, and the elevation.
use crate::background::Background;
use crate::binarize::{median, Levels};
use crate::error::MeasureError;
use crate::image_io::Luma;
use crate::plate::{edges_in_rows, face_edge_in_column, Plate};
use serde::{Deserialize, Serialize};

/// The plate top's ellipse as fitted to the front face's top edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlateEllipse {
    /// image row of the ellipse's centre: the base line of a tilted view
    pub centre_row: f64,
    /// how far the near rim sags below the centre row in the middle, px
    pub sagitta_px: f64,
    /// centre column of the ellipse, px
    pub centre_col: f64,
    /// half width of the ellipse (the plate's ends are at centre_col ± half_width_px), px
    pub half_width_px: f64,
    /// RMS distance of the edge points from the fitted arc, px
    pub rms_px: f64,
    /// edge points the fit used
    pub points: usize,
    /// standard error of the sagitta, px
    pub sagitta_se_px: f64,
}

impl PlateEllipse {
    /// sqrt(1 − ((x − centre)/half width)²), 0 beyond the ends.
    fn s(&self, x: f64) -> f64 {
        let u = (x - self.centre_col) / self.half_width_px;
        (1.0 - u * u).max(0.0).sqrt()
    }
    /// Height of the far rim above the centre row at column x, px.
    pub fn far_rim(&self, x: f64) -> f64 {
        self.sagitta_px * self.s(x)
    }
    /// Elevation of an orthographic camera that sees this ellipse, degrees.
    pub fn elevation_deg(&self) -> f64 {
        (self.sagitta_px / self.half_width_px)
            .clamp(-1.0, 1.0)
            .asin()
            .to_degrees()
    }
}

/// Least squares of y = y_c + b·s(x) over the points, refitted without outliers (the top face's
/// own edge with the heap, grains on the rim).
pub fn fit_arc(points: &[(f64, f64)], centre_col: f64, half_width: f64) -> Option<PlateEllipse> {
    let mut e = PlateEllipse {
        centre_row: 0.0,
        sagitta_px: 0.0,
        centre_col,
        half_width_px: half_width,
        rms_px: 0.0,
        points: 0,
        sagitta_se_px: f64::INFINITY,
    };
    let mut keep = vec![true; points.len()];
    for _ in 0..4 {
        let (mut n, mut ss, mut sy, mut sss, mut ssy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&(x, y), _) in points.iter().zip(&keep).filter(|(_, k)| **k) {
            let s = e.s(x);
            n += 1.0;
            ss += s;
            sy += y;
            sss += s * s;
            ssy += s * y;
        }
        let det = n * sss - ss * ss;
        if n < 10.0 || det.abs() < 1e-9 * n * n {
            return None;
        }
        e.sagitta_px = (n * ssy - ss * sy) / det;
        e.centre_row = (sy - e.sagitta_px * ss) / n;
        let res: Vec<f64> = points
            .iter()
            .map(|&(x, y)| y - e.centre_row - e.sagitta_px * e.s(x))
            .collect();
        let mut used: Vec<f64> = res
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r.abs())
            .collect();
        let cut = (3.0 * 1.4826 * median(&mut used)).max(1.5);
        for (k, r) in keep.iter_mut().zip(&res) {
            *k = r.abs() <= cut;
        }
        let inl: Vec<f64> = res
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r * r)
            .collect();
        e.points = inl.len();
        e.rms_px = (inl.iter().sum::<f64>() / inl.len().max(1) as f64).sqrt();
        let s_mean = ss / n;
        let sxx: f64 = points
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(&(x, _), _)| (e.s(x) - s_mean).powi(2))
            .sum();
        e.sagitta_se_px = e.rms_px / sxx.max(1e-12).sqrt();
    }
    Some(e)
}

/// The front face's top (`dir` −1) or bottom (+1) edge, column by column, followed outward from
/// the apex column, where it starts at row `start`, over the middle `span` of the plate.
pub fn face_edge_points(
    v: &Luma,
    lv: &Levels,
    plate: &Plate,
    start: f64,
    dir: isize,
    span: f64,
) -> Vec<(f64, f64)> {
    let tol = (5.0 * lv.noise).max(0.04 * lv.contrast()).max(3.0);
    let (uc, a) = (
        0.5 * (plate.left + plate.right),
        0.5 * (plate.right - plate.left),
    );
    let mut out = Vec::new();
    for side in [-1isize, 1] {
        let mut prev = start;
        let mut misses = 0;
        let mut x = plate.apex_col as isize;
        loop {
            x += side;
            if x < 0 || x >= v.width as isize || ((x as f64 + 0.5 - uc) / a).abs() > span {
                break;
            }
            match face_edge_in_column(v, x as usize, prev.round() as usize, tol, dir) {
                Some(t) if (t - prev).abs() < 4.0 => {
                    prev = t;
                    misses = 0;
                    out.push((x as f64 + 0.5, t));
                }
                _ => {
                    misses += 1;
                    if misses > 25 {
                        break;
                    }
                }
            }
        }
    }
    out
}

/// The front face's top edge found from below, in the columns of the bottom edge's points over
/// the middle `ARC_SPAN`: going up from the face's level just above its bottom edge, the first
/// row that leaves it.
fn face_tops_from_below(
    v: &Luma,
    lv: &Levels,
    plate: &Plate,
    bottom: &[(f64, f64)],
    uc: f64,
    a: f64,
) -> Vec<(f64, f64)> {
    let tol = (5.0 * lv.noise).max(0.04 * lv.contrast()).max(3.0);
    let highest = (plate.base_row - 0.5 * a).max(12.0);
    bottom
        .iter()
        .filter(|(x, _)| ((x - uc) / a).abs() <= ARC_SPAN)
        .filter_map(|&(x, yb)| {
            let col = x as usize;
            let g = |y: f64| v.get(col, y as usize) as f64;
            let mut face: Vec<f64> = (4..=10).map(|k| g(yb - k as f64)).collect();
            let s = median(&mut face);
            let mut y = yb - 5.0;
            while y > highest && (g(y) - s).abs() <= tol {
                y -= 1.0;
            }
            (y > highest)
                .then(|| face_edge_in_column(v, col, y as usize, tol, -1))
                .flatten()
                .map(|t| (x, t))
        })
        .collect()
}

/// The part of the plate's width (from the middle) whose front-face top edge is fitted: where
/// the heap sits on the near rim, so that the edge is the heap's against the face (a strong
/// edge), not the plate's top face against its front face (two faces of one metal, often alike).
pub const ARC_SPAN: f64 = 0.6;

/// The part of the plate's width (from the middle) whose front-face bottom edge is fitted.
pub const BOTTOM_SPAN: f64 = 0.92;

/// The ellipse's centre row and the top rim's sagitta from the front face's two edges: the
/// bottom edge (the bottom rim, seen against the pedestal and beside it) gives the sag, as it
/// is long and usually contrasted; the top edge under the heap gives the level. `rho`: how much
/// more the bottom rim sags than the top rim (1 far away; a close camera looks down more
/// steeply at the lower rim). Falls back on the top edge alone.
pub fn ellipse_from_edges(
    top: &[(f64, f64)],
    bottom: &[(f64, f64)],
    centre_col: f64,
    half_width: f64,
    rho: f64,
) -> Option<PlateEllipse> {
    // a rim is an arc to within a pixel or two; edges that wander (onto the pedestal, the
    // table, the heap's toe) are not
    let good = |e: &PlateEllipse, n: usize| {
        e.points * 3 >= n * 2 && e.points >= 40 && e.rms_px <= (0.004 * half_width).max(1.5)
    };
    let by_top = fit_arc(top, centre_col, half_width);
    let by_bottom = fit_arc(bottom, centre_col, half_width).filter(|e| good(e, bottom.len()));
    match (by_top, by_bottom) {
        (Some(t), Some(b)) if top.len() >= 20 => {
            let sag = b.sagitta_px / rho;
            // the level: the top edge's points less the sag. Where the heap leaves a sliver of
            // the top face in front of its lowest grains, that sliver may look like the front
            // face and the edge found is the grains' higher up; where grains shade the face's
            // top, it is found lower. The rim itself is where the points agree: the mode
            let c: Vec<f64> = top.iter().map(|&(x, y)| y - sag * t.s(x)).collect();
            Some(PlateEllipse {
                centre_row: mode(&c, 0.5),
                sagitta_px: sag,
                sagitta_se_px: b.sagitta_se_px / rho,
                rms_px: b.rms_px,
                points: b.points,
                ..t
            })
        }
        (Some(t), None) if good(&t, top.len()) => Some(t),
        _ => None,
    }
}

/// The densest value of `v`: the peak of a histogram of `bin`-wide bins smoothed over three
/// bins, refined to the mean of the values within one bin of it.
fn mode(v: &[f64], bin: f64) -> f64 {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let n = (((hi - lo) / bin) as usize + 1).min(100_000);
    let mut h = vec![0usize; n + 2];
    for &x in v {
        h[(((x - lo) / bin) as usize).min(n - 1) + 1] += 1;
    }
    let peak = (1..=n)
        .max_by_key(|&i| (h[i - 1] + 2 * h[i] + h[i + 1], std::cmp::Reverse(i)))
        .unwrap_or(1);
    let centre = lo + (peak as f64 - 0.5) * bin;
    let near: Vec<f64> = v
        .iter()
        .copied()
        .filter(|x| (x - centre).abs() <= bin)
        .collect();
    if near.is_empty() {
        centre
    } else {
        near.iter().sum::<f64>() / near.len() as f64
    }
}

/// Smallest sag (px) taken as a tilted camera: 2 px or 0.4 % of the plate's half width, and
/// three standard errors of the fit.
fn is_tilted(e: &PlateEllipse) -> bool {
    e.sagitta_px
        >= (0.004 * e.half_width_px)
            .max(2.0)
            .max(3.0 * e.sagitta_se_px)
}

/// Detects a camera above the plate top. None: the front face's edges are straight (a level
/// camera), the plate is kept as found. Otherwise the plate with the ellipse's centre row as
/// its base line and its ends re-measured where the front face is at its full height there.
/// `rho`: see [`ellipse_from_edges`].
pub fn detect(
    v: &Luma,
    lv: &Levels,
    bg: &Background,
    plate: &Plate,
    rho: f64,
) -> Result<Option<(Plate, PlateEllipse)>, MeasureError> {
    let top = face_edge_points(v, lv, plate, plate.base_row, -1, ARC_SPAN);
    let bottom = if plate.slab_bottom < v.height as f64 - 12.0 {
        face_edge_points(v, lv, plate, plate.slab_bottom, 1, BOTTOM_SPAN)
    } else {
        Vec::new()
    };
    let (uc, a) = (
        0.5 * (plate.left + plate.right),
        0.5 * (plate.right - plate.left),
    );
    // the face's top seen from its bottom up: the rim even where the first edge under the heap
    // is the heap's toe on the plate's top face
    let from_below = face_tops_from_below(v, lv, plate, &bottom, uc, a);
    let top = if from_below.len() * 2 >= top.len() {
        from_below
    } else {
        top
    };
    let Some(e) = ellipse_from_edges(&top, &bottom, uc, a, rho) else {
        return Ok(None);
    };
    if !is_tilted(&e) {
        return Ok(None);
    }
    // the plate's ends: in the rows of the front face just under the ellipse's centre row
    let t = (plate.slab_bottom - plate.base_row).min(v.height as f64 - e.centre_row);
    let (ya, yb) = (
        (e.centre_row + 0.2 * t).ceil() as usize,
        ((e.centre_row + 0.8 * t).floor() as usize).min(v.height - 1),
    );
    let (left, right) = if yb > ya {
        edges_in_rows(v, lv, bg, ya, yb, plate.apex_col).unwrap_or((plate.left, plate.right))
    } else {
        (plate.left, plate.right)
    };
    let e = ellipse_from_edges(
        &top,
        &bottom,
        0.5 * (left + right),
        0.5 * (right - left),
        rho,
    )
    .unwrap_or(e);
    if !is_tilted(&e) {
        return Ok(None);
    }
    let tilted = Plate {
        base_row: e.centre_row,
        left,
        right,
        ..plate.clone()
    };
    Ok(Some((tilted, e)))
}
