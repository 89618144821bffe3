//! The angle-versus-time picture of a simulated collapse (DIR/angle_history.png): both methods'
//! mean angle over the views against the time since the cylinder was removed, with ±1 std
//! bands, gaps (unmeasurable moments) left open, and the stop time marked.
use crate::sim_measure::HistoryEntry;
use anyhow::{anyhow, bail, Context, Result};
use image::RgbImage;
use plotters::prelude::*;
use repose_vision::plot::{angle_range, colour, register_font, FONT_FAMILY};
use repose_vision::Method;
use std::path::Path;

/// Width and height of the picture, pixels.
pub const SIZE: (u32, u32) = (1000, 600);

/// Runs of consecutive entries that have a value (`pick`), as (t, value, std) points: a gap
/// breaks the line.
pub fn segments(
    history: &[HistoryEntry],
    pick: impl Fn(&HistoryEntry) -> Option<(f64, f64)>,
) -> Vec<Vec<(f64, f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    let mut open = false;
    for e in history {
        match pick(e) {
            Some((v, s)) if v.is_finite() => {
                if !open {
                    out.push(Vec::new());
                    open = true;
                }
                out.last_mut().expect("a segment was just opened").push((
                    e.t_after_lift_s,
                    v,
                    if s.is_finite() { s } else { 0.0 },
                ));
            }
            _ => open = false,
        }
    }
    out
}

/// The method's (mean, std) of an entry (std 0 when missing); None in a gap.
fn angle(m: Method) -> impl Fn(&HistoryEntry) -> Option<(f64, f64)> {
    move |e| {
        let (mean, std) = e.angle(m);
        Some((mean?, std.unwrap_or(0.0)))
    }
}

/// Draws the history into an image; `stopped_by` goes into the title.
pub fn history_image(history: &[HistoryEntry], stopped_by: &str) -> Result<RgbImage> {
    let segs: Vec<Vec<_>> = Method::ALL
        .iter()
        .map(|&m| segments(history, angle(m)))
        .collect();
    if segs.iter().all(Vec::is_empty) {
        bail!("no moment of the collapse could be measured, nothing to plot");
    }
    register_font();
    let (w, h) = SIZE;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    draw(history, &segs, stopped_by, &mut buf)
        .map_err(|e| anyhow!("drawing the angle history failed: {e}"))?;
    RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow!("angle history: buffer size"))
}

/// Writes the picture (via a temporary file and a rename).
pub fn write_history_plot(history: &[HistoryEntry], stopped_by: &str, path: &Path) -> Result<()> {
    let img = history_image(history, stopped_by)?;
    let tmp = path.with_extension("png.partial");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// Each method's segments, in `Method::ALL` order.
type Segs = [Vec<Vec<(f64, f64, f64)>>];

fn draw(
    history: &[HistoryEntry],
    segs: &Segs,
    stopped_by: &str,
    buf: &mut [u8],
) -> Result<(), Box<dyn std::error::Error>> {
    let all: Vec<f64> = segs
        .iter()
        .flatten()
        .flatten()
        .flat_map(|&(_, v, s)| [v - s, v + s])
        .collect();
    let (y0, y1) = angle_range(&all);
    let y1 = y1 + 0.25 * (y1 - y0); // room for the legend
    let t_end = history.iter().map(|e| e.t_after_lift_s).fold(0.0, f64::max);
    let (x0, x1) = (0.0, (t_end * 1.03).max(0.01));
    let gaps = history
        .iter()
        .filter(|e| e.angle(Method::ALL[0]).0.is_none())
        .count();
    let root = BitMapBackend::with_buffer(buf, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let gap_note = if gaps > 0 {
        format!(", {gaps} unmeasured")
    } else {
        String::new()
    };
    let title = format!(
        "Angle of repose during the collapse ({} measurements{gap_note}; stopped by {stopped_by})",
        history.len()
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT_FAMILY, 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time since the cylinder was removed (s)")
        .y_desc("angle, mean over the views (°)")
        .axis_desc_style((FONT_FAMILY, 18))
        .label_style((FONT_FAMILY, 15))
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| format!("{y:.1}"))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for (segs, &m) in segs.iter().zip(&Method::ALL) {
        let (colour, name) = (colour(m), m.label());
        let last = segs.last().and_then(|s| s.last()).map(|p| p.1);
        for (k, seg) in segs.iter().enumerate() {
            let band: Vec<(f64, f64)> = seg
                .iter()
                .map(|p| (p.0, p.1 + p.2))
                .chain(seg.iter().rev().map(|p| (p.0, p.1 - p.2)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.15).filled(),
            )))?;
            let line = chart.draw_series(LineSeries::new(
                seg.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))?;
            if k == 0 {
                let label = match last {
                    Some(v) => format!("{name} (± 1 std over the views), last {v:.2}°"),
                    None => name.to_string(),
                };
                line.label(label).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            }
        }
    }
    // Markers: filled where every view was measured, hollow where only some were.
    for m in Method::ALL {
        let (pick, colour) = (angle(m), colour(m));
        chart.draw_series(history.iter().filter_map(|e| {
            let (v, _) = pick(e)?;
            let style = if e.complete() {
                colour.filled()
            } else {
                colour.stroke_width(1)
            };
            Some(Circle::new((e.t_after_lift_s, v), 4, style))
        }))?;
    }
    if history
        .iter()
        .any(|e| e.angle(Method::ALL[0]).0.is_some() && !e.complete())
    {
        chart
            .draw_series(std::iter::once(Circle::new((x0, y0), 0, BLACK.mix(0.0))))?
            .label("hollow marker: not every view could be measured")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.stroke_width(1)));
    }
    chart.draw_series(std::iter::once(PathElement::new(
        [(t_end, y0), (t_end, y1)],
        BLACK.mix(0.4).stroke_width(1),
    )))?;
    chart
        .configure_series_labels()
        .label_font((FONT_FAMILY, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(t: f64, reg: Option<f64>) -> HistoryEntry {
        HistoryEntry {
            t_s: t + 1.0,
            t_after_lift_s: t,
            regression_deg: reg,
            regression_std_deg: reg.map(|_| 1.0),
            triangle_deg: reg.map(|r| r + 5.0),
            triangle_std_deg: reg.map(|_| 0.5),
            height_mm: reg.map(|_| 30.0),
            particles_on_plate: 500,
            views_measured: if reg.is_some() { 8 } else { 0 },
            views_total: 8,
            px_per_mm: 5.0,
            error: None,
        }
    }

    #[test]
    fn gaps_split_the_lines() {
        let h = [
            entry(0.0, None),
            entry(0.05, Some(40.0)),
            entry(0.1, Some(38.0)),
            entry(0.15, None),
            entry(0.2, Some(36.0)),
        ];
        let s = segments(&h, angle(Method::Regression));
        assert_eq!(s.len(), 2);
        assert_eq!(s[0], vec![(0.05, 40.0, 1.0), (0.1, 38.0, 1.0)]);
        assert_eq!(s[1], vec![(0.2, 36.0, 1.0)]);
    }

    #[test]
    fn the_picture_is_drawn_and_an_all_gap_history_is_refused() {
        let h: Vec<HistoryEntry> = (0..10)
            .map(|k| entry(0.05 * k as f64, (k != 4).then(|| 45.0 - k as f64)))
            .collect();
        let img = history_image(&h, "angles").unwrap();
        assert_eq!(img.dimensions(), SIZE);
        // Something besides the white background was drawn: the blue line.
        assert!(img.pixels().any(|p| p.0 == [31, 100, 200]));
        let err = history_image(&[entry(0.0, None)], "ke").unwrap_err();
        assert!(err.to_string().contains("nothing to plot"));
    }
}
