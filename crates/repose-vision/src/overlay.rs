//! Overlay pictures: one view's photo with what was measured drawn on it.
//!
//! Users judge a measurement by looking at it, so the overlay shows every element the
//! angles come from: the boundary points, the base line (plate top), the plate edges, the
//! height band, the two fitted flank lines and the equal-area triangle, plus a legend.
//! Rendering is pure: photo + `ViewMeasurement` in, `RgbImage` out.
use crate::plot::font;
use crate::result::{Line, ViewMeasurement};
use ab_glyph::{Font, PxScale, ScaleFont};
use image::{DynamicImage, Rgb, RgbImage};
use imageproc::drawing::{
    draw_antialiased_line_segment_mut, draw_filled_circle_mut, draw_text_mut,
};
use imageproc::pixelops::interpolate;

/// Colour of the boundary points.
pub const BOUNDARY: Rgb<u8> = Rgb([255, 220, 0]);
/// Colour of the base line and the plate edges.
pub const BASE: Rgb<u8> = Rgb([0, 140, 255]);
/// Colour of the left flank fit.
pub const LEFT_FIT: Rgb<u8> = Rgb([230, 30, 30]);
/// Colour of the right flank fit.
pub const RIGHT_FIT: Rgb<u8> = Rgb([255, 60, 200]);
/// Colour of the equal-area triangle.
pub const TRIANGLE: Rgb<u8> = Rgb([0, 200, 90]);
/// Colour of the band limits.
pub const BAND: Rgb<u8> = Rgb([150, 150, 150]);

/// Draws the measurement `m` on (an RGB copy of) the photo `img` it was measured on.
///
/// Elements whose numbers are not finite are skipped, never drawn at nonsense positions;
/// anything outside the image is clipped.
pub fn draw_overlay(img: &DynamicImage, m: &ViewMeasurement) -> RgbImage {
    let mut out = img.to_rgb8();
    let t = line_thickness(out.width(), out.height());
    draw_band_limits(&mut out, m, t);
    draw_boundary(&mut out, &m.boundary, t);
    draw_base(&mut out, m, t);
    draw_triangle(&mut out, m, t);
    for (fit, colour) in [(&m.left_fit, LEFT_FIT), (&m.right_fit, RIGHT_FIT)] {
        if let Some((a, b)) = fit_segment(fit, m.base_row, 0.15) {
            thick_line(&mut out, a, b, colour, t + 1);
        }
    }
    draw_legend(&mut out, m);
    out
}

/// Line thickness in pixels for an image of this size: 1 px up to ~600 px, then growing.
pub fn line_thickness(width: u32, height: u32) -> u32 {
    (width.min(height) / 600).max(1)
}

/// The end points (x, y) in image coordinates (y down) of a flank fit drawn over the
/// columns it was fitted on, extended by `extend` × its length at both ends.
/// `None` when the fit has no usable numbers.
pub fn fit_segment(fit: &Line, base_row: f64, extend: f64) -> Option<((f64, f64), (f64, f64))> {
    let nums = [fit.slope, fit.intercept, fit.x_min, fit.x_max, base_row];
    if nums.iter().any(|v| !v.is_finite()) || fit.x_max < fit.x_min {
        return None;
    }
    let pad = (fit.x_max - fit.x_min) * extend;
    let (x0, x1) = (fit.x_min - pad, fit.x_max + pad);
    let y = |x: f64| base_row - (fit.slope * x + fit.intercept);
    Some(((x0, y(x0)), (x1, y(x1))))
}

/// The image rows (y down) of the lower and upper limits of the height band used by the
/// fits, read back from the fitted segments (mean over both flanks). `None` if neither
/// fit is usable.
pub fn band_rows(m: &ViewMeasurement) -> Option<(f64, f64)> {
    let segs: Vec<_> = [&m.left_fit, &m.right_fit]
        .into_iter()
        .filter_map(|f| fit_segment(f, m.base_row, 0.0))
        .collect();
    if segs.is_empty() {
        return None;
    }
    let n = segs.len() as f64;
    let low = segs.iter().map(|(a, b)| a.1.max(b.1)).sum::<f64>() / n;
    let high = segs.iter().map(|(a, b)| a.1.min(b.1)).sum::<f64>() / n;
    Some((low, high))
}

/// The three corners (x, y) of the equal-area isosceles triangle: base on the base line
/// between the plate edges, apex above the plate centre at the triangle angle.
pub fn triangle_corners(m: &ViewMeasurement) -> Option<[(f64, f64); 3]> {
    let nums = [m.plate_left, m.plate_right, m.base_row, m.triangle_deg];
    if nums.iter().any(|v| !v.is_finite()) || m.plate_right <= m.plate_left {
        return None;
    }
    let half = 0.5 * (m.plate_right - m.plate_left);
    let centre = 0.5 * (m.plate_right + m.plate_left);
    let apex_y = m.base_row - half * m.triangle_deg.to_radians().tan();
    Some([
        (m.plate_left, m.base_row),
        (centre, apex_y),
        (m.plate_right, m.base_row),
    ])
}

pub(crate) fn draw_boundary(img: &mut RgbImage, pts: &[[f64; 2]], t: u32) {
    let r = t as i32;
    for p in pts.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
        let c = (p[0].round() as i32, p[1].round() as i32);
        if r <= 1 {
            put(img, c.0, c.1, BOUNDARY);
        } else {
            draw_filled_circle_mut(img, c, r / 2, BOUNDARY);
        }
    }
}

fn draw_base(img: &mut RgbImage, m: &ViewMeasurement, t: u32) {
    draw_plate(img, m.base_row, m.plate_left, m.plate_right, t);
}

/// The base line (plate top) between the plate's ends, extended a little, with ticks at the
/// ends.
pub(crate) fn draw_plate(img: &mut RgbImage, base_row: f64, left: f64, right: f64, t: u32) {
    if !(base_row.is_finite() && left.is_finite() && right.is_finite()) {
        return;
    }
    let width = (right - left).abs();
    let pad = 0.06 * width;
    let y = base_row;
    thick_line(img, (left - pad, y), (right + pad, y), BASE, t);
    let tick = 0.06 * width;
    for x in [left, right] {
        thick_line(img, (x, y - tick), (x, y + tick), BASE, t);
    }
}

fn draw_band_limits(img: &mut RgbImage, m: &ViewMeasurement, t: u32) {
    let Some((low, high)) = band_rows(m) else {
        return;
    };
    if !(m.plate_left.is_finite() && m.plate_right.is_finite()) {
        return;
    }
    let dash = (8 * t) as f64;
    for y in [low, high] {
        dashed_line(img, (m.plate_left, y), (m.plate_right, y), dash, BAND, t);
    }
}

fn draw_triangle(img: &mut RgbImage, m: &ViewMeasurement, t: u32) {
    if let Some([a, b, c]) = triangle_corners(m) {
        let dash = (10 * t) as f64;
        dashed_line(img, a, b, dash, TRIANGLE, t);
        dashed_line(img, b, c, dash, TRIANGLE, t);
    }
}

/// The legend lines: what each colour is and the numbers.
pub fn legend_lines(m: &ViewMeasurement) -> Vec<(String, Rgb<u8>)> {
    let white = Rgb([255, 255, 255]);
    vec![
        (
            format!("{}  (azimuth {:.1}°)", short_name(&m.image), m.azimuth_deg),
            white,
        ),
        (
            format!("left flank {:.2}°", m.regression_deg.left),
            LEFT_FIT,
        ),
        (
            format!("right flank {:.2}°", m.regression_deg.right),
            RIGHT_FIT,
        ),
        (
            format!("regression mean {:.2}°", m.regression_deg.mean),
            white,
        ),
        (
            format!("equal-area triangle {:.2}°", m.triangle_deg),
            TRIANGLE,
        ),
        (
            format!("height {:.1} mm, {:.4} mm/px", m.height_mm, m.mm_per_px),
            white,
        ),
        ("base line, plate edges".to_string(), BASE),
        ("boundary".to_string(), BOUNDARY),
    ]
}

pub(crate) fn short_name(image: &str) -> &str {
    std::path::Path::new(image)
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or(image)
}

/// Text on a dark box in the top-left corner, sized to the image.
fn draw_legend(img: &mut RgbImage, m: &ViewMeasurement) {
    draw_text_box(img, &legend_lines(m));
}

/// Lines of coloured text on a dark box in the top-left corner, sized to the image.
pub(crate) fn draw_text_box(img: &mut RgbImage, lines: &[(String, Rgb<u8>)]) {
    let font = font();
    let px = (img.height() as f32 / 38.0).clamp(11.0, 40.0);
    let scale = PxScale::from(px);
    let scaled = font.as_scaled(scale);
    let line_h = (scaled.height() + scaled.line_gap()).ceil() as i32;
    let text_w = lines
        .iter()
        .map(|(s, _)| imageproc::drawing::text_size(scale, &font, s).0)
        .max()
        .unwrap_or(0) as i32;
    let margin = (px * 0.4) as i32;
    let box_w = (text_w + 2 * margin).min(img.width() as i32).max(1) as u32;
    let box_h = (line_h * lines.len() as i32 + 2 * margin)
        .min(img.height() as i32)
        .max(1) as u32;
    darken(img, box_w, box_h);
    for (i, (s, colour)) in lines.iter().enumerate() {
        let y = margin + i as i32 * line_h;
        draw_text_mut(img, *colour, margin, y, scale, &font, s);
    }
}

/// Darkens the top-left `w` × `h` corner to 35 % so text is readable on any photo.
fn darken(img: &mut RgbImage, w: u32, h: u32) {
    let (w, h) = (w.min(img.width()), h.min(img.height()));
    for y in 0..h {
        for x in 0..w {
            let p = img.get_pixel_mut(x, y);
            for c in p.0.iter_mut() {
                *c = (*c as u32 * 35 / 100) as u8;
            }
        }
    }
}

pub(crate) fn put(img: &mut RgbImage, x: i32, y: i32, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// Clamps a coordinate so that converting it to i32 and drawing stays cheap and exact.
fn clamp_coord(v: f64, size: u32) -> i32 {
    let lim = 4.0 * size as f64 + 16.0;
    v.clamp(-lim, lim).round() as i32
}

/// Clips the segment a–b to the rectangle [−1, w] × [−1, h] (Liang–Barsky); `None` if
/// nothing of it is inside.
fn clip(a: (f64, f64), b: (f64, f64), w: u32, h: u32) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let (xmin, xmax, ymin, ymax) = (-1.0, w as f64, -1.0, h as f64);
    for (p, q) in [
        (-dx, a.0 - xmin),
        (dx, xmax - a.0),
        (-dy, a.1 - ymin),
        (dy, ymax - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// An anti-aliased line `t` px thick (parallel anti-aliased strokes).
fn thick_line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>, t: u32) {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return;
    }
    let Some((a, b)) = clip(a, b, img.width(), img.height()) else {
        return;
    };
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let (nx, ny) = if len > 0.0 {
        (-(b.1 - a.1) / len, (b.0 - a.0) / len)
    } else {
        (0.0, 0.0)
    };
    let (w, h) = (img.width(), img.height());
    for k in 0..t.max(1) {
        let off = k as f64 - (t.max(1) - 1) as f64 / 2.0;
        let p = (
            clamp_coord(a.0 + off * nx, w),
            clamp_coord(a.1 + off * ny, h),
        );
        let q = (
            clamp_coord(b.0 + off * nx, w),
            clamp_coord(b.1 + off * ny, h),
        );
        draw_antialiased_line_segment_mut(img, p, q, c, interpolate);
    }
}

/// A dashed line: dashes and gaps of `dash` px.
fn dashed_line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), dash: f64, c: Rgb<u8>, t: u32) {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return;
    }
    let Some((a, b)) = clip(a, b, img.width(), img.height()) else {
        return;
    };
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let n = (len / dash).ceil().min(100_000.0) as usize;
    for i in (0..n).step_by(2) {
        let s = i as f64 * dash / len;
        let e = ((i + 1) as f64 * dash / len).min(1.0);
        let p = (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1));
        let q = (a.0 + e * (b.0 - a.0), a.1 + e * (b.1 - a.1));
        thick_line(img, p, q, c, t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::result::FlankAngles;
    use image::Luma;

    /// A hand-built measurement of a symmetric 35° heap on a 400 px plate in a 600×400 image.
    fn sample() -> ViewMeasurement {
        let base_row = 300.0;
        let (pl, pr) = (100.0, 500.0);
        let slope = 35f64.to_radians().tan();
        // left flank: h = slope (x - 100); right flank: h = -slope (x - 500)
        let left_fit = Line {
            slope,
            intercept: -slope * 100.0,
            x_min: 128.0,
            x_max: 212.0,
            n_points: 85,
            rms_px: 0.3,
        };
        let right_fit = Line {
            slope: -slope,
            intercept: slope * 500.0,
            x_min: 388.0,
            x_max: 472.0,
            n_points: 85,
            rms_px: 0.3,
        };
        let boundary = (100..=500)
            .map(|x| {
                let x = x as f64;
                let h = (slope * (x - pl)).min(slope * (pr - x)).min(120.0);
                [x, base_row - h]
            })
            .collect();
        ViewMeasurement {
            image: "views/heap_00.png".into(),
            azimuth_deg: 22.5,
            regression_deg: FlankAngles {
                left: 35.0,
                right: 35.0,
                mean: 35.0,
            },
            triangle_deg: 33.0,
            height_mm: 36.0,
            base_mm: 120.0,
            mm_per_px: 0.3,
            base_row,
            plate_left: pl,
            plate_right: pr,
            area_mm2: 2000.0,
            left_fit,
            right_fit,
            boundary,
            warnings: vec![],
            camera: None,
            uncertainty: None,
            face: None,
        }
    }

    /// Within 40 grey levels of `c` in every channel (anti-aliased lines blend at their edges).
    fn close(p: Rgb<u8>, c: Rgb<u8>) -> bool {
        p.0.iter()
            .zip(c.0)
            .all(|(&a, b)| (a as i32 - b as i32).abs() <= 40)
    }

    #[test]
    #[ignore = "writes /tmp/overlay_sample.png to look at"]
    fn write_sample_overlay() {
        draw_overlay(&grey_photo(), &sample())
            .save("/tmp/overlay_sample.png")
            .unwrap();
    }

    fn grey_photo() -> DynamicImage {
        DynamicImage::ImageLuma8(image::GrayImage::from_pixel(600, 400, Luma([128])))
    }

    #[test]
    fn overlay_keeps_size_and_draws_each_element_where_it_belongs() {
        let m = sample();
        let out = draw_overlay(&grey_photo(), &m);
        assert_eq!(out.dimensions(), (600, 400));
        // base line at row 300, between the plate edges (outside the legend box)
        assert_eq!(*out.get_pixel(300, 300), BASE);
        // left fit passes through x = 170, h = slope * 70 -> y = 300 - 49.0
        let y = (300.0 - 35f64.to_radians().tan() * 70.0).round() as u32;
        let near = (y - 2..=y + 2).any(|yy| close(*out.get_pixel(170, yy), LEFT_FIT));
        assert!(near, "left fit not drawn at (170, {y})");
        // a point far from everything keeps the photo's grey
        assert_eq!(*out.get_pixel(580, 380), Rgb([128, 128, 128]));
        // the legend box darkens the corner
        assert!(out.get_pixel(2, 2).0[0] < 60);
    }

    #[test]
    fn overlay_differs_from_photo_only_in_a_bounded_fraction() {
        let out = draw_overlay(&grey_photo(), &sample());
        let changed = out.pixels().filter(|p| p.0 != [128, 128, 128]).count();
        let total = (600 * 400) as usize;
        assert!(changed > 1000, "too little drawn: {changed}");
        assert!(changed < total / 3, "too much drawn: {changed}");
    }

    #[test]
    fn fit_segment_follows_the_line_and_extends_it() {
        let m = sample();
        let ((x0, y0), (x1, y1)) = fit_segment(&m.left_fit, m.base_row, 0.1).unwrap();
        assert!((x0 - (128.0 - 8.4)).abs() < 1e-9 && (x1 - (212.0 + 8.4)).abs() < 1e-9);
        let s = 35f64.to_radians().tan();
        assert!((y0 - (300.0 - s * (x0 - 100.0))).abs() < 1e-9);
        assert!((y1 - (300.0 - s * (x1 - 100.0))).abs() < 1e-9);
    }

    #[test]
    fn band_rows_are_the_fit_height_range() {
        let m = sample();
        let s = 35f64.to_radians().tan();
        let (low, high) = band_rows(&m).unwrap();
        assert!((low - (300.0 - s * 28.0)).abs() < 1e-9);
        assert!((high - (300.0 - s * 112.0)).abs() < 1e-9);
    }

    #[test]
    fn triangle_apex_is_at_the_triangle_angle() {
        let m = sample();
        let [a, b, c] = triangle_corners(&m).unwrap();
        assert_eq!(a, (100.0, 300.0));
        assert_eq!(c, (500.0, 300.0));
        assert_eq!(b.0, 300.0);
        let angle = ((a.1 - b.1) / (b.0 - a.0)).atan().to_degrees();
        assert!((angle - 33.0).abs() < 1e-9);
    }

    #[test]
    fn non_finite_numbers_and_far_away_geometry_do_not_panic() {
        let mut m = sample();
        m.base_row = f64::NAN;
        m.triangle_deg = f64::INFINITY;
        m.boundary.push([f64::NAN, 3.0]);
        m.boundary.push([1e12, -1e12]);
        let out = draw_overlay(&grey_photo(), &m);
        assert_eq!(out.dimensions(), (600, 400));
        let mut m = sample();
        m.left_fit.slope = 1e9;
        m.plate_left = -1e15;
        let _ = draw_overlay(&grey_photo(), &m);
        // a tiny image
        let tiny = DynamicImage::ImageRgb8(RgbImage::new(3, 2));
        assert_eq!(draw_overlay(&tiny, &sample()).dimensions(), (3, 2));
    }

    #[test]
    fn sixteen_bit_photos_are_converted() {
        let img =
            DynamicImage::ImageLuma16(image::ImageBuffer::from_pixel(600, 400, Luma([65535u16])));
        let out = draw_overlay(&img, &sample());
        assert_eq!(*out.get_pixel(590, 390), Rgb([255, 255, 255]));
    }

    #[test]
    fn clip_keeps_inside_segments_and_drops_outside_ones() {
        assert_eq!(
            clip((1.0, 1.0), (5.0, 5.0), 10, 10),
            Some(((1.0, 1.0), (5.0, 5.0)))
        );
        assert_eq!(clip((20.0, 20.0), (30.0, 30.0), 10, 10), None);
        let (a, b) = clip((-100.0, 5.0), (100.0, 5.0), 10, 10).unwrap();
        assert!((a.0 + 1.0).abs() < 1e-9 && (b.0 - 10.0).abs() < 1e-9);
    }
}
