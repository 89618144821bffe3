//! The overlay of a view that could not be measured: what the pipeline did find, drawn on the
//! photo, and why it stopped, in words — so that the user sees at a glance whether the heap
//! mask, the plate or the outline went wrong.
use crate::overlay::{
    draw_boundary, draw_plate, draw_text_box, line_thickness, put, short_name, BASE, BOUNDARY,
};
use crate::pipeline::ViewDiagnostics;
use image::{DynamicImage, GrayImage, Rgb, RgbImage};

/// Colour of the heap mask's outline.
pub const MASK: Rgb<u8> = Rgb([0, 230, 230]);

/// Draws the outline of the mask (255 regions) where it meets the air.
pub fn draw_mask_outline(img: &mut RgbImage, mask: &GrayImage, t: u32) {
    if mask.dimensions() != img.dimensions() {
        return;
    }
    let (w, h) = (mask.width() as i32, mask.height() as i32);
    let raw = mask.as_raw();
    let at = |x: i32, y: i32| raw[(y * w + x) as usize] != 0;
    let r = (t as i32 - 1) / 2;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            if at(x, y) && !(at(x - 1, y) && at(x + 1, y) && at(x, y - 1) && at(x, y + 1)) {
                for dy in -r..=r {
                    for dx in -r..=r {
                        put(img, x + dx, y + dy, MASK);
                    }
                }
            }
        }
    }
}

/// Splits `text` into lines of at most `width` characters, at spaces.
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in text.split_whitespace() {
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// The overlay of a failed view: the mask outline, the plate (base line and ends) and the
/// boundary points, as far as they were found, and the reason in the corner.
pub fn draw_failure_overlay(
    img: &DynamicImage,
    name: &str,
    azimuth_deg: f64,
    diag: &ViewDiagnostics,
    error: &str,
) -> RgbImage {
    let mut out = img.to_rgb8();
    let t = line_thickness(out.width(), out.height());
    if let Some(mask) = &diag.mask {
        draw_mask_outline(&mut out, mask, t);
    }
    draw_boundary(&mut out, &diag.boundary, t);
    if let Some(p) = &diag.plate {
        draw_plate(&mut out, p.base_row, p.left, p.right, t);
    }
    let white = Rgb([255, 255, 255]);
    let red = Rgb([255, 90, 90]);
    let width = ((out.width() as f32 / (out.height() as f32 / 38.0).clamp(11.0, 40.0)) * 1.6)
        .clamp(30.0, 90.0) as usize;
    let mut lines = vec![(
        format!(
            "{}  (azimuth {azimuth_deg:.1}°): NOT MEASURED",
            short_name(name)
        ),
        red,
    )];
    lines.extend(wrap(error, width).into_iter().map(|l| (l, white)));
    lines.push(("heap mask (what the air cannot reach)".into(), MASK));
    lines.push((
        if diag.plate.is_some() {
            "base line, plate ends".into()
        } else {
            "no plate found".into()
        },
        BASE,
    ));
    lines.push((
        if diag.boundary.is_empty() {
            "no boundary".into()
        } else {
            "boundary".into()
        },
        BOUNDARY,
    ));
    draw_text_box(&mut out, &lines);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn long_reasons_wrap_at_spaces() {
        let l = wrap(
            "the plate runs off the left edge of the image: leave some room",
            20,
        );
        assert!(l.iter().all(|s| s.chars().count() <= 20), "{l:?}");
        assert_eq!(
            l.join(" "),
            "the plate runs off the left edge of the image: leave some room"
        );
    }

    #[test]
    fn the_mask_outline_is_drawn_on_the_mask_edge_only() {
        let photo = DynamicImage::ImageLuma8(GrayImage::from_pixel(600, 400, Luma([200])));
        let mask = GrayImage::from_fn(600, 400, |x, y| {
            Luma([if (200..400).contains(&x) && y >= 300 {
                255
            } else {
                0
            }])
        });
        let diag = ViewDiagnostics {
            mask: Some(mask),
            ..Default::default()
        };
        let o = draw_failure_overlay(&photo, "v.png", 0.0, &diag, "no plate found");
        // on the mask's top edge (outside the text box) and not inside or outside it
        assert_eq!(*o.get_pixel(300, 300), MASK);
        assert_eq!(*o.get_pixel(200, 350), MASK);
        assert_ne!(*o.get_pixel(300, 350), MASK);
        assert_ne!(*o.get_pixel(500, 350), MASK);
    }
}
