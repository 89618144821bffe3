//! A sweep's table as N-dimensional grids (ndarray `ArrayD`, one axis per `--grid`, in grid
//! order, NaN where a point has not finished), written as `.npy` files for NumPy users, and
//! the pictures: the angles against the parameter (1 axis), a heat map per method over the
//! first two axes (2 axes), one per slice of the further axes (3 axes and more), and the
//! silhouette RMSE against a reference photo set when the table has it.
use crate::grid::calibrate::{calibrate_2d, CalibrationLine, Grid2};
use crate::grid::{Axis, Row};
use crate::heatmap::{heat_map_of, line_plot, Quantity, ANGLE};
use anyhow::Result;
use ndarray::{ArrayD, Axis as NdAxis, IxDyn};
use repose_vision::Method;
use std::path::{Path, PathBuf};

/// How a quantity is taken from a row.
pub type Field = Box<dyn Fn(&Row) -> Option<f64>>;

/// The quantities of the table written as grids, in sweep.csv's column order: (file name part,
/// field): per method its mean and std, then the heap height and the silhouette comparison.
pub fn quantities() -> Vec<(String, Field)> {
    let mut q: Vec<(String, Field)> = Vec::new();
    for m in Method::ALL {
        q.push((m.json_key().into(), Box::new(move |r| Some(r.angles[m].0))));
        q.push((
            format!("{}_std_deg", m.name()),
            Box::new(move |r| Some(r.angles[m].1)),
        ));
    }
    q.push(("height_mm".into(), Box::new(|r| Some(r.height_mm))));
    q.push((SILHOUETTE_RMSE.into(), Box::new(silhouette_rmse)));
    q.push((
        "silhouette_iou".into(),
        Box::new(|r| r.silhouette.map(|s| s.1)),
    ));
    q
}

/// The name of the silhouette RMSE quantity (and of its heat map).
const SILHOUETTE_RMSE: &str = "silhouette_rmse";

fn silhouette_rmse(r: &Row) -> Option<f64> {
    r.silhouette.map(|s| s.0)
}

/// The grid of one quantity: shape = the axes' lengths; element [i0, i1, …] is the point with
/// value `axes[k].values[ik]` on each axis; NaN where no row (or no value) is.
pub fn grid(axes: &[Axis], rows: &[Row], field: impl Fn(&Row) -> Option<f64>) -> ArrayD<f64> {
    let shape: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
    let mut g = ArrayD::from_elem(IxDyn(&shape), f64::NAN);
    let total = g.len();
    let flat = g.as_slice_mut().expect("a new array is contiguous");
    for r in rows.iter().filter(|r| r.index < total) {
        // grid indices are row-major with the last axis fastest: the standard layout
        flat[r.index] = field(r).unwrap_or(f64::NAN);
    }
    g
}

/// Writes `sweep_<quantity>.npy` for every quantity some row has, and `sweep_axis<k>_<label>.npy`
/// with each axis' values. Returns the files.
pub fn write_npy(out: &Path, axes: &[Axis], rows: &[Row]) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (name, field) in quantities() {
        if !rows.iter().any(|r| field(r).is_some()) {
            continue;
        }
        let path = out.join(format!("sweep_{name}.npy"));
        crate::npy::write(&path, &grid(axes, rows, &field))?;
        written.push(path);
    }
    for (k, a) in axes.iter().enumerate() {
        let path = out.join(format!("sweep_axis{k}_{}.npy", a.label()));
        crate::npy::write(&path, &ndarray::Array1::from(a.values.clone()))?;
        written.push(path);
    }
    Ok(written)
}

/// The 2-D slices over the first two axes: for every combination of the further axes, its
/// file-name suffix (`_label=value…`, empty for 2 axes), title part and the slice of `g`.
fn slices(axes: &[Axis], g: &ArrayD<f64>) -> Vec<(String, String, ndarray::Array2<f64>)> {
    let rest: Vec<usize> = axes[2..].iter().map(|a| a.values.len()).collect();
    let combos: usize = rest.iter().product();
    (0..combos)
        .map(|mut c| {
            let mut idx = vec![0; rest.len()];
            for k in (0..rest.len()).rev() {
                idx[k] = c % rest[k];
                c /= rest[k];
            }
            let mut view = g.view();
            for &i in idx.iter().rev() {
                let last = NdAxis(view.ndim() - 1);
                view = view.index_axis_move(last, i);
            }
            let parts: Vec<String> = idx
                .iter()
                .enumerate()
                .map(|(k, &i)| format!("{}={}", axes[2 + k].label(), axes[2 + k].values[i]))
                .collect();
            let suffix: String = parts.iter().map(|p| format!("_{p}")).collect();
            let slice = view
                .into_dimensionality::<ndarray::Ix2>()
                .expect("two axes left")
                .to_owned();
            (suffix, parts.join(", "), slice)
        })
        .collect()
}

/// A complete 2-D slice as a calibration grid (axis values sorted ascending), or None if a
/// point is missing.
fn grid2(x: &Axis, y: &Axis, z: &ndarray::Array2<f64>) -> Option<Grid2> {
    let mut pts = Vec::new();
    for ((i, j), &v) in z.indexed_iter() {
        if !v.is_finite() {
            return None;
        }
        pts.push((x.values[i], y.values[j], v));
    }
    Grid2::from_points(&pts).ok()
}

/// Draws the sweep's pictures into `out`; returns the pictures written and notes on what could
/// not be drawn.
pub fn pictures(
    out: &Path,
    axes: &[Axis],
    rows: &[Row],
    target: Option<(f64, f64)>,
) -> Result<(Vec<PathBuf>, Vec<String>)> {
    let (mut written, mut notes) = (Vec::new(), Vec::new());
    if rows.is_empty() {
        notes.push("no finished point: no picture".into());
        return Ok((written, notes));
    }
    if axes.len() == 1 {
        let mut sorted: Vec<&Row> = rows.iter().collect();
        sorted.sort_by(|a, b| a.values[0].total_cmp(&b.values[0]));
        let xs: Vec<f64> = sorted.iter().map(|r| r.values[0]).collect();
        let series: Vec<(&str, Vec<(f64, f64)>)> = Method::ALL
            .iter()
            .map(|&m| (m.name(), sorted.iter().map(|r| r.angles[m]).collect()))
            .collect();
        let path = out.join("sweep.png");
        line_plot(&xs, &series, &axes[0].label(), target, None, &path)?;
        written.push(path);
        return Ok((written, notes));
    }
    let (x, y) = (&axes[0], &axes[1]);
    let labels = (x.label(), y.label());
    let with_rmse = rows.iter().any(|r| r.silhouette.is_some());
    let drawn = Method::ALL
        .iter()
        .map(|&m| {
            let f: Field = Box::new(move |r| Some(r.angles[m].0));
            (m.name(), f, true)
        })
        .chain(with_rmse.then(|| {
            let f: Field = Box::new(silhouette_rmse);
            (SILHOUETTE_RMSE, f, false)
        }));
    for (name, field, is_angle) in drawn {
        let g = grid(axes, rows, field);
        for (suffix, where_, slice) in slices(axes, &g) {
            let Some(g2) = grid2(x, y, &slice) else {
                let done = slice.iter().filter(|v| v.is_finite()).count();
                notes.push(format!(
                    "heatmap_{name}{suffix}: waits for the whole grid ({done} of {} points finished)",
                    slice.len()
                ));
                continue;
            };
            let at = if where_.is_empty() {
                String::new()
            } else {
                format!(" at {where_}")
            };
            let calib: Option<(Vec<CalibrationLine>, f64)> = match (target, is_angle) {
                (Some((t, sd)), true) => match calibrate_2d(&g2, t, sd, 4) {
                    Ok(lines) => Some((lines, t)),
                    Err(e) => {
                        notes.push(format!("{name}{at}: {e}"));
                        None
                    }
                },
                _ => None,
            };
            let (title, quantity) = if is_angle {
                (format!("angle of repose, {name} method (°){at}"), ANGLE)
            } else {
                (
                    format!("silhouette RMSE against the reference{at}"),
                    Quantity {
                        label: "RMSE (0–1)",
                        decimals: 3,
                    },
                )
            };
            let path = out.join(format!("heatmap_{name}{suffix}.png"));
            heat_map_of(
                &g2,
                (&labels.0, &labels.1),
                &title,
                calib.as_ref().map(|(l, t)| crate::heatmap::Contours {
                    interpolated: l,
                    surface: &[],
                    target: *t,
                }),
                quantity,
                &path,
            )?;
            written.push(path);
        }
    }
    Ok((written, notes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{parse_axis, points};
    use repose_vision::ByMethod;

    fn rows(axes: &[Axis], f: impl Fn(&[f64]) -> f64) -> Vec<Row> {
        points(axes)
            .into_iter()
            .map(|p| Row {
                index: p.index,
                angles: ByMethod::from_fn(|m| (f(&p.values) + 5.0 * m.index() as f64, 0.5)),
                values: p.values,
                height_mm: 30.0,
                particles_on_plate: 100,
                wall_s: 1.0,
                silhouette: None,
            })
            .collect()
    }

    #[test]
    fn the_grid_puts_each_point_at_its_axis_values() {
        let axes: Vec<Axis> = ["mu_s=0.3,0.5", "mu_r=0.1,0.2,0.3", "e=0.5,0.9"]
            .iter()
            .map(|a| parse_axis(a).unwrap())
            .collect();
        let f = |v: &[f64]| 100.0 * v[0] + 10.0 * v[1] + v[2];
        let mut all = rows(&axes, f);
        let g = grid(&axes, &all, |r| Some(r.angles[Method::Regression].0));
        assert_eq!(g.shape(), [2, 3, 2]);
        for ((i, j, k), axv) in [((1, 2, 0), 0.5), ((0, 1, 1), 0.9)] {
            let want = f(&[axes[0].values[i], axes[1].values[j], axv]);
            assert_eq!(g[[i, j, k]], want);
        }
        // one slice per value of the third axis, each the 2-D grid at that value
        let s = slices(&axes, &g);
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].0, "_restitution=0.9");
        assert_eq!(s[1].2[[1, 0]], f(&[0.5, 0.1, 0.9]));
        // a missing point is NaN and its slice is not a complete grid
        all.retain(|r| r.index != 3);
        let g = grid(&axes, &all, |r| Some(r.angles[Method::Regression].0));
        assert!(g[[0, 1, 1]].is_nan());
        let s = slices(&axes, &g);
        assert!(grid2(&axes[0], &axes[1], &s[1].2).is_none());
        assert!(grid2(&axes[0], &axes[1], &s[0].2).is_some());
    }
}
