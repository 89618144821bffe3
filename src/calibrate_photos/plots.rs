//! Pictures of a photo calibration: the predicted misfit over the first two parameters with the
//! consistent region outlined and every run marked, and the convergence (best misfit so far
//! against the run number).
use super::output::{Consistent, Surface};
use super::{Cal, Outcome};
use crate::heatmap::save_png;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use repose_vision::plot::{register_font, FONT_FAMILY};
use std::path::Path;

const SIZE: (u32, u32) = (900, 760);

fn e<E: std::fmt::Display>(x: E) -> anyhow::Error {
    anyhow!("{x}")
}

/// Colour of a misfit on a log scale up to `max`: bright (yellow) is good.
fn colour(m: f64, max: f64) -> RGBColor {
    let t = 1.0 - m.ln_1p() / max.ln_1p().max(1e-9);
    let c = ViridisRGB::get_color(t.clamp(0.0, 1.0));
    RGBColor(c.0, c.1, c.2)
}

/// The misfit map (2 or more parameters: over the first two, the others at their values of
/// the evaluated point; 1 parameter: the predicted misfit against it).
pub fn misfit_map(
    cal: &Cal,
    s: &Surface,
    region: &Consistent,
    outcomes: &[Outcome],
    best: usize,
    path: &Path,
) -> Result<()> {
    register_font();
    let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    if cal.params.len() == 1 {
        draw_line(cal, s, region, outcomes, best, &mut buf)?;
    } else {
        draw_map(cal, s, region, outcomes, best, &mut buf)?;
    }
    save_png(buf, SIZE, path)
}

fn draw_map(
    cal: &Cal,
    s: &Surface,
    region: &Consistent,
    outcomes: &[Outcome],
    best: usize,
    buf: &mut [u8],
) -> Result<()> {
    let (px, py) = (&cal.params[0], &cal.params[1]);
    let root = BitMapBackend::with_buffer(buf, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (main, foot) = root.split_vertically(SIZE.1 - 40);
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!(
                "predicted misfit; consistent region (≤ {:.2}) outlined",
                region.threshold
            ),
            (FONT_FAMILY, 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(px.lo..px.hi, py.lo..py.hi)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(px.label())
        .y_desc(py.label())
        .label_style((FONT_FAMILY, 16))
        .disable_mesh()
        .draw()
        .map_err(e)?;
    let max = s.misfit.iter().copied().fold(1.0, f64::max);
    let to_xy = |u: &[f64]| {
        (
            px.lo + u[0] * (px.hi - px.lo),
            py.lo + u[1] * (py.hi - py.lo),
        )
    };
    let inside = |m: f64| m <= region.threshold;
    if s.steps > 0 {
        let n = s.steps;
        let (hx, hy) = (
            0.5 * (px.hi - px.lo) / (n - 1) as f64,
            0.5 * (py.hi - py.lo) / (n - 1) as f64,
        );
        let cells = s.unit.iter().zip(&s.misfit).map(|(u, m)| {
            let (x, y) = to_xy(u);
            Rectangle::new(
                [(x - hx, y - hy), (x + hx, y + hy)],
                colour(*m, max).filled(),
            )
        });
        chart.draw_series(cells).map_err(e)?;
        // The outline: cell edges between a consistent cell and one outside (or the box edge).
        let at = |i: usize, j: usize| inside(s.misfit[i * n + j]);
        let mut edges = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if !at(i, j) {
                    continue;
                }
                let (x, y) = to_xy(&s.unit[i * n + j]);
                if i == 0 || !at(i - 1, j) {
                    edges.push([(x - hx, y - hy), (x - hx, y + hy)]);
                }
                if i + 1 == n || !at(i + 1, j) {
                    edges.push([(x + hx, y - hy), (x + hx, y + hy)]);
                }
                if j == 0 || !at(i, j - 1) {
                    edges.push([(x - hx, y - hy), (x + hx, y - hy)]);
                }
                if j + 1 == n || !at(i, j + 1) {
                    edges.push([(x - hx, y + hy), (x + hx, y + hy)]);
                }
            }
        }
        chart
            .draw_series(
                edges
                    .into_iter()
                    .map(|seg| PathElement::new(seg.to_vec(), WHITE.stroke_width(3))),
            )
            .map_err(e)?;
    } else {
        // Three or more parameters: the sampled points within the region, projected.
        let dots = s
            .unit
            .iter()
            .zip(&s.misfit)
            .filter(|(_, m)| inside(**m))
            .map(|(u, _)| Circle::new(to_xy(u), 2, RGBColor(120, 170, 220).filled()));
        chart.draw_series(dots).map_err(e)?;
    }
    for o in outcomes {
        let (x, y) = (o.proposal.values[0], o.proposal.values[1]);
        let fill = match (&o.result, o.proposal.batch) {
            (Err(_), _) => RGBColor(150, 150, 150),
            (_, 0) => WHITE,
            _ => RGBColor(255, 140, 0),
        };
        chart
            .draw_series([
                Circle::new((x, y), 7, fill.filled()),
                Circle::new((x, y), 7, BLACK.stroke_width(1)),
            ])
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                o.proposal.index.to_string(),
                (x, y),
                (FONT_FAMILY, 13).into_font().color(&BLACK),
            )))
            .map_err(e)?;
        if o.proposal.index == best {
            chart
                .draw_series(std::iter::once(Cross::new((x, y), 12, RED.stroke_width(3))))
                .map_err(e)?;
        }
    }
    foot.draw(&Text::new(
        "runs: white = initial design, orange = optimisation, grey = failed, red cross = best; bright = low misfit",
        (20, 10),
        (FONT_FAMILY, 15),
    ))
    .map_err(e)?;
    root.present().map_err(e)
}

fn draw_line(
    cal: &Cal,
    s: &Surface,
    region: &Consistent,
    outcomes: &[Outcome],
    best: usize,
    buf: &mut [u8],
) -> Result<()> {
    let p = &cal.params[0];
    let root = BitMapBackend::with_buffer(buf, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let observed = outcomes
        .iter()
        .filter_map(|o| o.result.as_ref().ok().map(|r| r.2));
    let top = s
        .misfit
        .iter()
        .copied()
        .chain(observed)
        .fold(region.threshold, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "predicted misfit (line), runs (dots), threshold (dashed)",
            (FONT_FAMILY, 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(p.lo..p.hi, 0.0..(1.05 * top).ln_1p())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(p.label())
        .y_desc("ln(1 + misfit)")
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(e)?;
    let xs = |u: f64| p.lo + u * (p.hi - p.lo);
    chart
        .draw_series(LineSeries::new(
            s.unit
                .iter()
                .zip(&s.misfit)
                .map(|(u, m)| (xs(u[0]), m.ln_1p())),
            BLUE.stroke_width(2),
        ))
        .map_err(e)?;
    chart
        .draw_series(DashedLineSeries::new(
            [
                (p.lo, region.threshold.ln_1p()),
                (p.hi, region.threshold.ln_1p()),
            ],
            8,
            5,
            BLACK.into(),
        ))
        .map_err(e)?;
    for o in outcomes {
        if let Ok((_, _, m)) = &o.result {
            let c = if o.proposal.index == best { RED } else { BLACK };
            chart
                .draw_series(std::iter::once(Circle::new(
                    (o.proposal.values[0], m.ln_1p()),
                    5,
                    c.filled(),
                )))
                .map_err(e)?;
        }
    }
    root.present().map_err(e)
}

/// Best misfit so far against the run number (log scale), each run's own misfit as a dot.
pub fn convergence(outcomes: &[Outcome], threshold: f64, path: &Path) -> Result<()> {
    register_font();
    let size = (800, 500);
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let pts: Vec<(usize, f64)> = outcomes
            .iter()
            .filter_map(|o| {
                o.result
                    .as_ref()
                    .ok()
                    .map(|r| (o.proposal.index, r.2.max(1e-3)))
            })
            .collect();
        let mut best = f64::INFINITY;
        let running: Vec<(f64, f64)> = pts
            .iter()
            .map(|(i, m)| {
                best = best.min(*m);
                (*i as f64 + 1.0, best)
            })
            .collect();
        let lo = pts.iter().map(|p| p.1).fold(threshold, f64::min) * 0.8;
        let hi = pts.iter().map(|p| p.1).fold(threshold, f64::max) * 1.25;
        let n = outcomes.len().max(2) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption("convergence: best misfit so far", (FONT_FAMILY, 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.5..n + 0.5, (lo..hi).log_scale())
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("run")
            .y_desc("misfit")
            .x_label_formatter(&|x| format!("{}", x.round() as i64))
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(running, BLUE.stroke_width(2)))
            .map_err(e)?;
        chart
            .draw_series(
                pts.iter()
                    .map(|(i, m)| Circle::new((*i as f64 + 1.0, *m), 4, BLACK.filled())),
            )
            .map_err(e)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(0.5, threshold), (n + 0.5, threshold)],
                8,
                5,
                RED.into(),
            ))
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    save_png(buf, size, path)
}
