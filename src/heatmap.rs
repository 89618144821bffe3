//! Pictures of a sweep: a heat map of an angle over a 2-D grid (with the target's iso-line and
//! the band consistent with target ± sd), or the angle against the parameter for a 1-D sweep.
use crate::grid::calibrate::{CalibrationLine, Grid2};
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use repose_vision::plot::{register_font, FONT_FAMILY};
use std::path::Path;

/// Viridis-like colour for t in [0, 1].
fn colour(t: f64) -> RGBColor {
    let c = ViridisRGB::get_color(t.clamp(0.0, 1.0));
    RGBColor(c.0, c.1, c.2)
}

/// The calibration drawn on a heat map: the lines of the interpolated grid (hits and the
/// intervals within target ± sd) and, optionally, those of the fitted response surface (its
/// target iso-line and 95 % band).
#[derive(Clone, Copy, Debug)]
pub struct Contours<'a> {
    pub interpolated: &'a [CalibrationLine],
    pub surface: &'a [CalibrationLine],
    pub target: f64,
}

/// What a heat map shows: the colour bar's label and the decimals written in the cells.
#[derive(Clone, Copy, Debug)]
pub struct Quantity<'a> {
    pub label: &'a str,
    pub decimals: usize,
}

/// An angle in degrees, one decimal.
pub const ANGLE: Quantity<'static> = Quantity {
    label: "angle (°)",
    decimals: 1,
};

/// Heat map of an angle over `grid` (title names the method), with the calibration lines drawn
/// when given.
pub fn heat_map(
    grid: &Grid2,
    labels: (&str, &str),
    title: &str,
    calib: Option<Contours>,
    path: &Path,
) -> Result<()> {
    heat_map_of(grid, labels, title, calib, ANGLE, path)
}

/// Heat map of any quantity over `grid`.
pub fn heat_map_of(
    grid: &Grid2,
    labels: (&str, &str),
    title: &str,
    calib: Option<Contours>,
    quantity: Quantity,
    path: &Path,
) -> Result<()> {
    register_font();
    let size = (900, 730);
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    draw_heat_map(grid, labels, title, calib, quantity, &mut buf, size)?;
    save_png(buf, size, path)
}

/// Draws the heat map into an RGB buffer of `size`.
fn draw_heat_map(
    grid: &Grid2,
    labels: (&str, &str),
    title: &str,
    calib: Option<Contours>,
    quantity: Quantity,
    buf: &mut [u8],
    size: (u32, u32),
) -> Result<()> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    // The legend goes into a strip below the chart, where it hides no cell.
    let (main, foot) = root.split_vertically(690);
    let (zmin, zmax) = grid.range();
    let span = (zmax - zmin).max(1e-9);
    let half = |axis: &[f64], k: usize| -> (f64, f64) {
        let lo = if k == 0 {
            axis[0] - (axis.get(1).unwrap_or(&(axis[0] + 1.0)) - axis[0]) / 2.0
        } else {
            (axis[k - 1] + axis[k]) / 2.0
        };
        let hi = if k + 1 == axis.len() {
            axis[k] + (axis[k] - axis[k.saturating_sub(1)]).max(1e-9) / 2.0
        } else {
            (axis[k] + axis[k + 1]) / 2.0
        };
        if axis.len() == 1 {
            (axis[0] - 0.05, axis[0] + 0.05)
        } else {
            (lo, hi)
        }
    };
    let (x0, x1) = (half(&grid.x, 0).0, half(&grid.x, grid.x.len() - 1).1);
    let (y0, y1) = (half(&grid.y, 0).0, half(&grid.y, grid.y.len() - 1).1);
    let (plot_area, bar_area) = main.split_horizontally(780);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, (FONT_FAMILY, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .label_style((FONT_FAMILY, 16))
        .disable_mesh()
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    for (i, _) in grid.x.iter().enumerate() {
        for (j, _) in grid.y.iter().enumerate() {
            let (a, b) = half(&grid.x, i);
            let (c, d) = half(&grid.y, j);
            let z = grid.z[[i, j]];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, c), (b, d)],
                    colour((z - zmin) / span).filled(),
                )))
                .map_err(|e| anyhow!("{e}"))?;
            let text_colour = if (z - zmin) / span > 0.6 {
                BLACK
            } else {
                WHITE
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{z:.*}", quantity.decimals),
                    (
                        (a + b) / 2.0 - (b - a) * 0.22,
                        (c + d) / 2.0 + (d - c) * 0.12,
                    ),
                    (FONT_FAMILY, 13).into_font().color(&text_colour),
                )))
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    if let Some(Contours {
        interpolated: lines,
        surface,
        target,
    }) = calib
    {
        // The response surface: its 95 % band as thin dark bars, its iso-line as a black line.
        chart
            .draw_series(surface.iter().flat_map(|l| {
                l.consistent.iter().map(move |&(a, b)| {
                    PathElement::new([(l.x, a), (l.x, b)], RGBColor(40, 40, 40).stroke_width(1))
                })
            }))
            .map_err(|e| anyhow!("{e}"))?;
        let iso: Vec<(f64, f64)> = surface
            .iter()
            .filter_map(|l| l.hits.first().map(|&y| (l.x, y)))
            .collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                iso,
                BLACK.stroke_width(2),
            )))
            .map_err(|e| anyhow!("{e}"))?;
        if !surface.is_empty() {
            foot.draw(&Text::new(
                "black: quadratic response surface at the target, thin bars its 95 % band",
                (80, 24),
                (FONT_FAMILY, 14),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        }
        // The band consistent with target ± sd: a white bar along each calibration line.
        let band: Vec<(f64, f64, f64)> = lines
            .iter()
            .flat_map(|l| l.consistent.iter().map(move |&(a, b)| (l.x, a, b)))
            .collect();
        chart
            .draw_series(band.iter().map(|&(x, a, b)| {
                PathElement::new([(x, a), (x, b)], WHITE.mix(0.7).stroke_width(3))
            }))
            .map_err(|e| anyhow!("{e}"))?;
        let hits: Vec<(f64, f64)> = lines
            .iter()
            .flat_map(|l| l.hits.iter().map(move |&y| (l.x, y)))
            .collect();
        chart
            .draw_series(hits.iter().map(|&p| Circle::new(p, 3, RED.filled())))
            .map_err(|e| anyhow!("{e}"))?;
        foot.draw(&Circle::new((80, 12), 4, RED.filled()))
            .map_err(|e| anyhow!("{e}"))?;
        foot.draw(&Text::new(
            format!("{} at {target:.2}° (interpolated)", labels.1),
            (90, 4),
            (FONT_FAMILY, 15),
        ))
        .map_err(|e| anyhow!("{e}"))?;
        foot.draw(&PathElement::new(
            [(430, 5), (430, 19)],
            RGBColor(150, 150, 150).stroke_width(3),
        ))
        .map_err(|e| anyhow!("{e}"))?;
        foot.draw(&Text::new(
            "(white bars) within target ± sd",
            (440, 4),
            (FONT_FAMILY, 15),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    }
    // colour bar
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, zmin..zmax.max(zmin + 1e-9))
        .map_err(|e| anyhow!("{e}"))?;
    bar.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .y_desc(quantity.label)
        .label_style((FONT_FAMILY, 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let n = 100;
    bar.draw_series((0..n).map(|k| {
        let (a, b) = (
            zmin + span * k as f64 / n as f64,
            zmin + span * (k + 1) as f64 / n as f64,
        );
        Rectangle::new([(0.0, a), (1.0, b)], colour(k as f64 / n as f64).filled())
    }))
    .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Writes an RGB buffer as a PNG file (through a temporary sibling and a rename).
pub fn save_png(buf: Vec<u8>, size: (u32, u32), path: &Path) -> Result<()> {
    let img = image::RgbImage::from_raw(size.0, size.1, buf)
        .ok_or_else(|| anyhow!("{}: picture buffer of the wrong size", path.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// Colours of the plotted series (the target is red).
const SERIES_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The calibration drawn on a 1-D plot: parameter values hitting the target and the intervals
/// within target ± sd.
pub type LineCalibration<'a> = (&'a [f64], &'a [(f64, f64)]);

/// Angle (mean ± std) against the parameter of a 1-D sweep, one line per method, with the target
/// band (target, sd) and, when given, the calibration (hits as vertical lines, intervals shaded).
pub fn line_plot(
    xs: &[f64],
    series: &[(&str, Vec<(f64, f64)>)],
    xlabel: &str,
    target: Option<(f64, f64)>,
    calib: Option<LineCalibration>,
    path: &Path,
) -> Result<()> {
    if xs.is_empty() {
        return Err(anyhow!("{}: nothing to plot (no points)", path.display()));
    }
    register_font();
    let size = (900, 600);
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    draw_line_plot(xs, series, xlabel, target, calib, &mut buf, size)?;
    save_png(buf, size, path)
}

/// Draws the line plot into an RGB buffer of `size`.
fn draw_line_plot(
    xs: &[f64],
    series: &[(&str, Vec<(f64, f64)>)],
    xlabel: &str,
    target: Option<(f64, f64)>,
    calib: Option<LineCalibration>,
    buf: &mut [u8],
    size: (u32, u32),
) -> Result<()> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let all: Vec<f64> = series
        .iter()
        .flat_map(|(_, v)| v.iter().flat_map(|&(m, s)| [m - s, m + s]))
        .chain(target.map(|(t, s)| [t - s, t + s]).into_iter().flatten())
        .collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min) - 1.0;
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max) + 1.0;
    let (x0, x1) = (xs[0], *xs.last().unwrap());
    let pad = ((x1 - x0) * 0.05).max(0.01);
    let mut chart = ChartBuilder::on(&root)
        .caption("angle of repose over the sweep", (FONT_FAMILY, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(x0 - pad..x1 + pad, lo..hi)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc("angle (°)")
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    if let Some((t, s)) = target {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x0 - pad, t - s), (x1 + pad, t + s)],
                RGBColor(255, 200, 200).mix(0.5).filled(),
            )))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .draw_series(LineSeries::new(
                [(x0 - pad, t), (x1 + pad, t)],
                RED.stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("target {t:.1} ± {s:.1}°"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
    }
    if let Some((hits, consistent)) = calib {
        chart
            .draw_series(consistent.iter().map(|&(a, b)| {
                Rectangle::new(
                    [(a, lo), (b, hi)],
                    RGBColor(120, 120, 120).mix(0.2).filled(),
                )
            }))
            .map_err(|e| anyhow!("{e}"))?;
        for (k, &h) in hits.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new([(h, lo), (h, hi)], BLACK.stroke_width(1)))
                .map_err(|e| anyhow!("{e}"))?;
            if k == 0 {
                s.label("parameter at target (grey: within ± sd)")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
            }
        }
    }
    for (k, (name, pts)) in series.iter().enumerate() {
        let c = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        let line: Vec<(f64, f64)> = xs.iter().zip(pts).map(|(&x, &(m, _))| (x, m)).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
        chart
            .draw_series(
                xs.iter()
                    .zip(pts)
                    .map(|(&x, &(m, s))| ErrorBar::new_vertical(x, m - s, m, m + s, c.filled(), 8)),
            )
            .map_err(|e| anyhow!("{e}"))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}
