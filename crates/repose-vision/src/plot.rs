//! The summary picture of one heap: angle per view (azimuth on x) for both methods, with
//! the means as horizontal lines and ±1 std bands. Also owns the embedded font.
use crate::method::{mean_std, Marker, Method};
use crate::result::{HeapMeasurement, MeanStd};
use ab_glyph::FontRef;
use image::RgbImage;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// DejaVu Sans, embedded so pictures look the same on every machine.
pub static DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// The family name under which the embedded font is registered with plotters.
pub const FONT_FAMILY: &str = "sans-serif";

/// Colour of the regression angle in every plot (summary, angle history).
pub const REGRESSION_COLOUR: RGBColor = colour(Method::Regression);
/// Colour of the equal-area triangle angle in every plot.
pub const TRIANGLE_COLOUR: RGBColor = colour(Method::Triangle);

/// Colour of a method in every plot.
pub const fn colour(m: Method) -> RGBColor {
    let (r, g, b) = m.rgb();
    RGBColor(r, g, b)
}

/// Width and height of the summary picture, pixels.
pub const SUMMARY_SIZE: (u32, u32) = (1000, 600);

/// Errors of the plotting functions.
#[derive(thiserror::Error, Debug)]
pub enum PlotError {
    /// The heap has no measured view.
    #[error("no view was measured, nothing to plot")]
    NoViews,
    /// The plotting library failed (its message).
    #[error("drawing the plot failed: {0}")]
    Draw(String),
    /// The picture could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Save {
        /// The file being written.
        path: PathBuf,
        /// The encoder's or the file system's error.
        source: image::ImageError,
    },
}

/// The embedded font for imageproc text drawing.
pub fn font() -> FontRef<'static> {
    FontRef::try_from_slice(DEJAVU_SANS).expect("the embedded DejaVu Sans is a valid font")
}

/// Registers the embedded font with plotters (once per process; later calls are free).
pub fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // the bytes are a valid font (tested), so registration cannot fail
            let _ = plotters::style::register_font(FONT_FAMILY, style, DEJAVU_SANS);
        }
    });
}

/// Renders the summary plot of `m` and writes it as a PNG to `path`.
pub fn summary_plot(m: &HeapMeasurement, path: &Path) -> Result<(), PlotError> {
    let img = summary_image(m)?;
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|source| PlotError::Save {
            path: path.to_path_buf(),
            source,
        })
}

/// The x range of the plot: 0..180° when all azimuths lie there (the usual 8-view set),
/// otherwise the data range with a margin.
pub fn azimuth_range(azimuths: &[f64]) -> (f64, f64) {
    let lo = azimuths.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = azimuths.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 180.0);
    }
    if lo >= 0.0 && hi < 180.0 {
        (0.0, 180.0)
    } else {
        let pad = ((hi - lo) * 0.05).max(5.0);
        (lo - pad, hi + pad)
    }
}

/// The y range of the plot: every plotted value (finite ones) with a margin, at least 2° tall.
pub fn angle_range(values: &[f64]) -> (f64, f64) {
    let finite = values.iter().cloned().filter(|v| v.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 90.0);
    }
    let mid = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo) * 1.25).max(1.0);
    (mid - half, mid + half)
}

/// Renders the summary plot of `m` into an RGB image of `SUMMARY_SIZE`.
pub fn summary_image(m: &HeapMeasurement) -> Result<RgbImage, PlotError> {
    if m.views.is_empty() {
        return Err(PlotError::NoViews);
    }
    register_font();
    let (w, h) = SUMMARY_SIZE;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    draw_summary(m, &mut buf, (w, h)).map_err(|e| PlotError::Draw(e.to_string()))?;
    RgbImage::from_raw(w, h, buf).ok_or_else(|| PlotError::Draw("buffer size".into()))
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_summary(m: &HeapMeasurement, buf: &mut [u8], size: (u32, u32)) -> DrawResult {
    let views = &m.views;
    let az: Vec<f64> = views.iter().map(|v| v.azimuth_deg).collect();
    let per: Vec<(Method, Vec<f64>)> = Method::ALL.map(|k| (k, m.per_view(k))).into();
    // the summary's mean ± std (computed from the views when the summary is missing)
    let stats: Vec<MeanStd> = per
        .iter()
        .map(|(k, v)| m.stats(*k).unwrap_or_else(|| mean_std(v)))
        .collect();
    let mut all: Vec<f64> = per.iter().flat_map(|(_, v)| v.iter().cloned()).collect();
    all.extend(
        views
            .iter()
            .flat_map(|v| [v.regression_deg.left, v.regression_deg.right]),
    );
    all.extend(stats.iter().flat_map(|s| [s.mean - s.std, s.mean + s.std]));
    let (x0, x1) = azimuth_range(&az);
    let (y0, y1) = angle_range(&all);
    let y1 = y1 + 0.3 * (y1 - y0); // headroom for the legend

    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE)?;
    let failed = if m.failures.is_empty() {
        String::new()
    } else {
        format!(", {} failed", m.failures.len())
    };
    let title = format!(
        "Angle of repose per view ({} measured{failed})",
        views.len()
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT_FAMILY, 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("azimuth (°)")
        .y_desc("angle (°)")
        .axis_desc_style((FONT_FAMILY, 18))
        .label_style((FONT_FAMILY, 15))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.1}"))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;

    let blue = REGRESSION_COLOUR;
    for (s, &k) in stats.iter().zip(&Method::ALL) {
        let c = colour(k);
        let band = [(x0, s.mean - s.std), (x1, s.mean + s.std)];
        chart.draw_series(std::iter::once(Rectangle::new(band, c.mix(0.15).filled())))?;
        chart.draw_series(LineSeries::new(
            [(x0, s.mean), (x1, s.mean)],
            c.stroke_width(1),
        ))?;
    }
    let flank = |pick: fn(&crate::result::FlankAngles) -> f64| {
        views
            .iter()
            .map(move |v| Circle::new((v.azimuth_deg, pick(&v.regression_deg)), 3, blue.mix(0.5)))
    };
    chart
        .draw_series(flank(|f| f.left))?
        .label("left / right flank")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, blue.mix(0.5)));
    chart.draw_series(flank(|f| f.right))?;
    for ((k, vals), s) in per.iter().zip(&stats) {
        let c = colour(*k);
        chart
            .draw_series(LineSeries::new(
                az.iter().cloned().zip(vals.iter().cloned()),
                c.stroke_width(2),
            ))?
            .label(format!(
                "{}: {:.2}° ± {:.2}°",
                k.plot_label(),
                s.mean,
                s.std
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
        let points = az.iter().cloned().zip(vals.iter().cloned());
        match k.marker() {
            Marker::Circle => {
                chart.draw_series(points.map(|(x, y)| Circle::new((x, y), 5, c.filled())))?
            }
            Marker::Triangle => chart
                .draw_series(points.map(|(x, y)| TriangleMarker::new((x, y), 6, c.filled())))?,
        };
    }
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
    use crate::result::{Summary, ViewFailure};
    use crate::test_views::view;

    fn heap() -> HeapMeasurement {
        let views: Vec<_> = (0..8)
            .map(|k| {
                view(
                    k,
                    35.0 + (k as f64 * 0.7).sin(),
                    33.0 + (k as f64).cos() * 0.5,
                )
            })
            .collect();
        let reg: Vec<f64> = views.iter().map(|v| v.regression_deg.mean).collect();
        let tri: Vec<f64> = views.iter().map(|v| v.triangle_deg).collect();
        let summary = Summary {
            views: 8,
            regression_deg: mean_std(&reg),
            triangle_deg: mean_std(&tri),
            height_mm: MeanStd {
                mean: 40.0,
                std: 0.0,
            },
            intervals: None,
        };
        HeapMeasurement {
            views,
            failures: vec![ViewFailure {
                image: "bad.png".into(),
                error: "truncated".into(),
            }],
            summary: Some(summary),
        }
    }

    #[test]
    #[ignore = "writes /tmp/summary_sample.png to look at"]
    fn write_sample_summary() {
        summary_plot(&heap(), Path::new("/tmp/summary_sample.png")).unwrap();
    }

    #[test]
    fn embedded_font_is_valid() {
        assert!(FontRef::try_from_slice(DEJAVU_SANS).is_ok());
    }

    #[test]
    fn summary_image_has_the_size_and_shows_both_series() {
        let img = summary_image(&heap()).unwrap();
        assert_eq!(img.dimensions(), SUMMARY_SIZE);
        let has = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        assert!(has([31, 100, 200]) > 200, "regression series missing");
        assert!(has([230, 120, 20]) > 200, "triangle series missing");
        // text was drawn: dark pixels outside the plotted series (title, labels)
        let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
        assert!(dark > 500, "no text/axes drawn: {dark}");
    }

    #[test]
    fn summary_plot_writes_a_png_and_names_a_bad_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("summary.png");
        summary_plot(&heap(), &p).unwrap();
        let back = image::open(&p).unwrap();
        assert_eq!((back.width(), back.height()), SUMMARY_SIZE);
        let bad = dir.path().join("no/such/dir/summary.png");
        let err = summary_plot(&heap(), &bad).unwrap_err().to_string();
        assert!(err.contains("no/such/dir/summary.png"), "{err}");
    }

    #[test]
    fn no_views_is_an_error_not_a_panic() {
        let m = HeapMeasurement {
            views: vec![],
            failures: vec![],
            summary: None,
        };
        assert!(matches!(summary_image(&m), Err(PlotError::NoViews)));
    }

    #[test]
    fn one_view_and_non_finite_values_still_plot() {
        let mut m = heap();
        m.views.truncate(1);
        m.summary = None;
        m.views[0].triangle_deg = f64::NAN;
        assert!(summary_image(&m).is_ok());
    }

    #[test]
    fn ranges() {
        assert_eq!(azimuth_range(&[0.0, 22.5, 157.5]), (0.0, 180.0));
        let (a, b) = azimuth_range(&[0.0, 90.0, 270.0]);
        assert!(a < 0.0 && b > 270.0);
        let (lo, hi) = angle_range(&[34.0, 36.0, f64::NAN]);
        assert!(lo < 34.0 && hi > 36.0 && hi - lo >= 2.0);
        let (lo, hi) = angle_range(&[35.0]);
        assert!((hi - lo - 2.0).abs() < 1e-12);
    }
}
