//! Calibration from a sweep: the parameter values whose (interpolated) angle matches a target
//! angle, and the range consistent with the target's uncertainty (target ± sd).
//!
//! On one axis the angle is interpolated linearly between grid points; on two axes bilinearly
//! (linear along each grid line and, between grid lines, linear across them), which is the
//! least-assuming interpolation of a coarse sweep and never invents extrema.

/// A calibration problem that has no answer; the message says why.
#[derive(thiserror::Error, Debug, PartialEq)]
pub enum CalibrateError {
    /// The target lies outside the angles the sweep produced.
    #[error("target {target:.2}° is outside the swept range {min:.2}°…{max:.2}°: widen the sweep")]
    OutOfRange {
        /// Target angle.
        target: f64,
        /// Smallest angle of the sweep.
        min: f64,
        /// Largest angle of the sweep.
        max: f64,
    },
    /// The sweep does not form a full grid.
    #[error("the sweep is not a full grid: {0}")]
    NotAGrid(String),
}

/// Where a piecewise-linear curve (xs ascending) crosses `level`.
pub fn crossings(xs: &[f64], ys: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 0..xs.len().saturating_sub(1) {
        let (y0, y1) = (ys[k] - level, ys[k + 1] - level);
        if y0 == 0.0 {
            out.push(xs[k]);
        } else if y0 * y1 < 0.0 {
            out.push(xs[k] + (xs[k + 1] - xs[k]) * y0 / (y0 - y1));
        }
    }
    if let (Some(&x), Some(&y)) = (xs.last(), ys.last()) {
        if y == level {
            out.push(x);
        }
    }
    out
}

/// The intervals of x (xs ascending) where the piecewise-linear curve lies within [lo, hi].
pub fn band(xs: &[f64], ys: &[f64], lo: f64, hi: f64) -> Vec<(f64, f64)> {
    // Sample the curve finely (exact for piecewise-linear up to the sampling of the ends).
    let inside = |y: f64| y >= lo && y <= hi;
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    for k in 0..xs.len() {
        let y = ys[k];
        if k > 0 {
            // boundary crossings inside segment k-1..k
            let mut cuts: Vec<f64> = crossings(&xs[k - 1..=k], &ys[k - 1..=k], lo)
                .into_iter()
                .chain(crossings(&xs[k - 1..=k], &ys[k - 1..=k], hi))
                .filter(|&x| x > xs[k - 1] && x < xs[k])
                .collect();
            cuts.sort_by(f64::total_cmp);
            for c in cuts {
                match open.take() {
                    Some(a) => out.push((a, c)),
                    None => open = Some(c),
                }
            }
        }
        if inside(y) && open.is_none() {
            open = Some(xs[k]);
        } else if !inside(y) {
            if let Some(a) = open.take() {
                out.push((a, xs[k - 1].max(a)));
            }
        }
    }
    if let Some(a) = open {
        out.push((a, *xs.last().unwrap()));
    }
    out
}

/// A 2-D grid of angles: `z[[i, j]]` at (`x[i]`, `y[j]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid2 {
    /// First axis values, ascending.
    pub x: Vec<f64>,
    /// Second axis values, ascending.
    pub y: Vec<f64>,
    /// Angles, degrees: `x.len()` × `y.len()`.
    pub z: ndarray::Array2<f64>,
}

impl Grid2 {
    /// Builds the grid from scattered (x, y, z) points that must cover every (x, y) pair once.
    pub fn from_points(points: &[(f64, f64, f64)]) -> Result<Grid2, CalibrateError> {
        let uniq = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let x = uniq(points.iter().map(|p| p.0).collect());
        let y = uniq(points.iter().map(|p| p.1).collect());
        let mut z = ndarray::Array2::from_elem((x.len(), y.len()), f64::NAN);
        for &(px, py, pz) in points {
            let i = x.iter().position(|&v| v == px).unwrap();
            let j = y.iter().position(|&v| v == py).unwrap();
            z[[i, j]] = pz;
        }
        if let Some(((i, j), _)) = z.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(CalibrateError::NotAGrid(format!(
                "no finished point at ({}, {})",
                x[i], y[j]
            )));
        }
        Ok(Grid2 { x, y, z })
    }

    /// Bilinear interpolation at (px, py) inside the grid.
    pub fn at(&self, px: f64, py: f64) -> f64 {
        let (i, tx) = locate(&self.x, px);
        let (j, ty) = locate(&self.y, py);
        let z = |a: usize, b: usize| self.z[[a, b]];
        let (i1, j1) = ((i + 1).min(self.x.len() - 1), (j + 1).min(self.y.len() - 1));
        (1.0 - tx) * ((1.0 - ty) * z(i, j) + ty * z(i, j1))
            + tx * ((1.0 - ty) * z(i1, j) + ty * z(i1, j1))
    }

    /// Smallest and largest angle.
    pub fn range(&self) -> (f64, f64) {
        (
            self.z.iter().copied().fold(f64::INFINITY, f64::min),
            self.z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    }
}

/// Index of the grid cell holding `v` and the fraction within it.
fn locate(axis: &[f64], v: f64) -> (usize, f64) {
    if axis.len() < 2 {
        return (0, 0.0);
    }
    let k = axis
        .windows(2)
        .position(|w| v <= w[1])
        .unwrap_or(axis.len() - 2);
    let t = ((v - axis[k]) / (axis[k + 1] - axis[k])).clamp(0.0, 1.0);
    (k, t)
}

/// One line of the 2-D calibration: at first-axis value `x`, the second-axis values that hit the
/// target and the intervals consistent with target ± sd.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationLine {
    /// First-axis value.
    pub x: f64,
    /// Second-axis values where the interpolated angle equals the target.
    pub hits: Vec<f64>,
    /// Second-axis intervals where it lies within target ± sd.
    pub consistent: Vec<(f64, f64)>,
}

/// Calibrates on a 2-D grid: lines at `refine` sub-steps between first-axis grid values.
pub fn calibrate_2d(
    grid: &Grid2,
    target: f64,
    sd: f64,
    refine: usize,
) -> Result<Vec<CalibrationLine>, CalibrateError> {
    let (min, max) = grid.range();
    if target < min || target > max {
        return Err(CalibrateError::OutOfRange { target, min, max });
    }
    let ys = fine(&grid.y, refine);
    Ok(fine(&grid.x, refine)
        .into_iter()
        .map(|x| {
            let zs: Vec<f64> = ys.iter().map(|&y| grid.at(x, y)).collect();
            CalibrationLine {
                x,
                hits: crossings(&ys, &zs, target),
                consistent: band(&ys, &zs, target - sd, target + sd),
            }
        })
        .collect())
}

/// A 1-D calibration: the values hitting the target and the intervals within target ± sd.
pub type Calibration1d = (Vec<f64>, Vec<(f64, f64)>);

/// Calibrates on one axis: the values hitting the target and the intervals within target ± sd.
pub fn calibrate_1d(
    xs: &[f64],
    angles: &[f64],
    target: f64,
    sd: f64,
) -> Result<Calibration1d, CalibrateError> {
    let min = angles.iter().copied().fold(f64::INFINITY, f64::min);
    let max = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(min..=max).contains(&target) {
        return Err(CalibrateError::OutOfRange { target, min, max });
    }
    Ok((
        crossings(xs, angles, target),
        band(xs, angles, target - sd, target + sd),
    ))
}

/// The axis values with `refine` equal sub-steps in each interval.
fn fine(axis: &[f64], refine: usize) -> Vec<f64> {
    let r = refine.max(1);
    let mut out = Vec::new();
    for w in axis.windows(2) {
        for k in 0..r {
            out.push(w[0] + (w[1] - w[0]) * k as f64 / r as f64);
        }
    }
    out.extend(axis.last());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossings_of_a_line() {
        let xs = [0.0, 1.0, 2.0];
        let ys = [10.0, 20.0, 30.0];
        assert_eq!(crossings(&xs, &ys, 25.0), vec![1.5]);
        assert_eq!(crossings(&xs, &ys, 10.0), vec![0.0]);
        assert!(crossings(&xs, &ys, 35.0).is_empty());
    }

    #[test]
    fn band_of_a_peak() {
        let xs = [0.0, 1.0, 2.0];
        let ys = [0.0, 10.0, 0.0];
        let b = band(&xs, &ys, 4.0, 6.0);
        assert_eq!(b.len(), 2);
        assert!((b[0].0 - 0.4).abs() < 1e-12 && (b[0].1 - 0.6).abs() < 1e-12);
        assert!((b[1].0 - 1.4).abs() < 1e-12 && (b[1].1 - 1.6).abs() < 1e-12);
        let all = band(&xs, &ys, -1.0, 11.0);
        assert_eq!(all, vec![(0.0, 2.0)]);
    }

    #[test]
    fn plane_grid_recovers_the_iso_line() {
        // angle = 20 + 10 mu_s + 20 mu_r: the target 38 is hit at mu_r = (18 - 10 mu_s)/20.
        let mut pts = Vec::new();
        for i in 0..=5 {
            for j in 0..=5 {
                let (x, y) = (0.2 * i as f64, 0.2 * j as f64);
                pts.push((x, y, 20.0 + 10.0 * x + 20.0 * y));
            }
        }
        let g = Grid2::from_points(&pts).unwrap();
        let lines = calibrate_2d(&g, 38.0, 1.0, 4).unwrap();
        for l in &lines {
            let want = (18.0 - 10.0 * l.x) / 20.0;
            if (0.0..=1.0).contains(&want) {
                assert_eq!(l.hits.len(), 1);
                assert!((l.hits[0] - want).abs() < 1e-9, "{l:?}");
                let (a, b) = l.consistent[0];
                assert!(
                    (a - (want - 0.05).max(0.0)).abs() < 1e-9
                        && (b - (want + 0.05).min(1.0)).abs() < 1e-9
                );
            }
        }
        assert!(matches!(
            calibrate_2d(&g, 60.0, 1.0, 4),
            Err(CalibrateError::OutOfRange { .. })
        ));
        assert!(Grid2::from_points(&pts[1..]).is_err());
    }

    #[test]
    fn one_axis() {
        let (hits, band) = calibrate_1d(&[0.3, 0.4, 0.5], &[30.0, 35.0, 40.0], 38.0, 1.0).unwrap();
        assert!((hits[0] - 0.46).abs() < 1e-12);
        assert!((band[0].0 - 0.44).abs() < 1e-12 && (band[0].1 - 0.48).abs() < 1e-12);
        assert!(calibrate_1d(&[0.3, 0.4], &[30.0, 35.0], 20.0, 1.0).is_err());
    }
}
