//! What a photo set-up's camera sees of the heap by geometry alone: its silhouettes.
//!
//! The same camera (projection, elevation, distance, layout) and the same stage as the photos,
//! but drawn flat: grains dark (shaded by how squarely they face the camera, so that the heap
//! has the texture of grains, as in a photo), the plate's top face and its front face two light
//! greys, everything else (pedestal, table, wall) white; no light, shadow, noise or
//! compression. Outlines (a grain against the plate, the stage or the background; see
//! [`super::on_edge`]) are supersampled on a regular grid, so the outlines are exact up to
//! anti-aliasing.
//!
//! A camera above the plate top sees the far rim of the heap over its near flank: its outline is
//! not the heap's level, orthographic outline (SPEC.md §5). Measuring these images with the
//! photo pipeline tells what the camera's geometry does to the angles; measuring the photos of
//! the same camera and comparing tells what the image processing does. The two differences add
//! up to the difference between a photo and the orthographic silhouettes.
use super::scene::Surface;
use super::{
    build_scene, layout, on_edge, validate, view_camera, PhotoError, PhotoLayout, PhotoOptions,
};
use crate::render::Sphere;
use glam::DVec3;
use image::GrayImage;
use rayon::prelude::*;

/// Grey level of a grain where it faces the camera squarely (darker towards its outline).
pub const GRAIN_GREY: u8 = 70;
/// Grey level of the plate's top face.
pub const PLATE_TOP_GREY: u8 = 205;
/// Grey level of the plate's front (cylindrical) face.
pub const PLATE_SIDE_GREY: u8 = 185;
/// Grey level of everything else.
pub const BACKGROUND_GREY: u8 = 255;

/// Sub-samples per axis in a pixel on an edge between surfaces.
const EDGE_SAMPLES: usize = 4;

/// The grey a surface is drawn in, hit at `n` (outward normal) by a ray along `d`: a grain is
/// `GRAIN_GREY` times the cosine between its normal and the way back to the camera.
pub fn grey(s: Surface, n: DVec3, d: DVec3) -> u8 {
    match s {
        Surface::Grain(_) => (GRAIN_GREY as f64 * (-n.dot(d)).clamp(0.0, 1.0)).round() as u8,
        Surface::PlateTop => PLATE_TOP_GREY,
        Surface::PlateSide => PLATE_SIDE_GREY,
        Surface::Pedestal | Surface::Table | Surface::Backdrop | Surface::Sky => BACKGROUND_GREY,
    }
}

/// The `o.views` silhouettes of a heap of spheres (metres) through the camera of `o`, view k at
/// k·180°/n, with the photos' layout (the same image size and aim point). `o.look` and
/// `o.sensor` are not used.
pub fn camera_silhouettes(
    spheres: &[Sphere],
    o: &PhotoOptions,
) -> Result<(PhotoLayout, Vec<GrayImage>), PhotoError> {
    validate(spheres, o)?;
    let lay = layout(spheres, o);
    let scene = build_scene(spheres, o);
    let (w, h) = (lay.width as usize, lay.height as usize);
    let views = (0..o.views)
        .map(|k| {
            let cam = view_camera(k, o, &lay);
            // (grey, surface class) of a ray
            let at = |x: f64, y: f64| {
                let (p, d) = cam.ray(x, y);
                let hit = scene.intersect(p, d, cam.forward, 1e9);
                (grey(hit.surface, hit.n, d), hit.surface.class())
            };
            let centre: Vec<(u8, u8)> = (0..h * w)
                .into_par_iter()
                .map(|i| at((i % w) as f64 + 0.5, (i / w) as f64 + 0.5))
                .collect();
            let class = |x: usize, y: usize| centre[y * w + x].1;
            let n = EDGE_SAMPLES;
            let px: Vec<u8> = (0..h * w)
                .into_par_iter()
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    if !on_edge(&class, x, y, w, h) {
                        return centre[i].0;
                    }
                    let mut sum = 0u32;
                    for j in 0..n {
                        for i in 0..n {
                            let sx = x as f64 + (i as f64 + 0.5) / n as f64;
                            let sy = y as f64 + (j as f64 + 0.5) / n as f64;
                            sum += at(sx, sy).0 as u32;
                        }
                    }
                    ((sum as f64 / (n * n) as f64).round()) as u8
                })
                .collect();
            GrayImage::from_raw(lay.width, lay.height, px).expect("w·h pixels")
        })
        .collect();
    Ok((lay, views))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::photo::camera::Projection;
    use crate::photo::preset::preset;

    fn ball(x: f64, y: f64, z: f64, r: f64) -> Sphere {
        Sphere {
            center: [x, y, z],
            radius: r,
        }
    }

    /// Row of the topmost pixel darker than half the plate's grey in column `x` (a grain).
    fn top_dark(img: &GrayImage, x: u32) -> Option<u32> {
        (0..img.height()).find(|&y| img.get_pixel(x, y)[0] < PLATE_SIDE_GREY / 2)
    }

    #[test]
    fn a_level_orthographic_camera_sees_a_ball_as_a_disc_of_its_radius_on_the_plate_line() {
        let mut o = preset("coke-front").unwrap();
        o.views = 1;
        o.px_per_mm = 4.0;
        o.projection = Projection::Orthographic;
        o.elevation_deg = 0.0;
        // one 10 mm ball resting on the plate centre
        let s = [ball(0.0, 0.0, 0.010, 0.010)];
        let (lay, v) = camera_silhouettes(&s, &o).unwrap();
        let img = &v[0];
        let col = lay.aim_col as u32;
        let top = top_dark(img, col).unwrap() as f64;
        // the plate top is at the aim row; the ball's top 20 mm above it
        assert!(
            (lay.aim_row - top - 80.0).abs() <= 1.0,
            "top row {top}, plate row {}",
            lay.aim_row
        );
        // the disc is 20 mm wide at its equator (10 mm above the plate)
        let row = (lay.aim_row - 40.0) as u32;
        let dark = (0..img.width())
            .filter(|&x| img.get_pixel(x, row)[0] < PLATE_SIDE_GREY / 2)
            .count();
        assert!((dark as f64 - 80.0).abs() <= 2.0, "{dark} dark px");
        // under the plate top: the front face's grey, across the plate's 120 mm
        let face = (0..img.width())
            .filter(|&x| img.get_pixel(x, lay.aim_row as u32 + 8)[0] == PLATE_SIDE_GREY)
            .count();
        assert!((face as f64 - 480.0).abs() <= 2.0, "{face} face px");
    }

    #[test]
    fn a_camera_above_the_plate_sees_its_top_face_and_a_far_ball_over_a_near_one() {
        let mut o = preset("phone").unwrap();
        o.views = 1;
        o.px_per_mm = 3.0;
        // view 0 looks along +y (azimuth 0): a ball far behind the axis (y > 0) and an equal one
        // in front (y < 0), both on the plate
        let far = [ball(0.0, 0.04, 0.005, 0.005)];
        let near = [ball(0.0, -0.04, 0.005, 0.005)];
        let (lay, v_far) = camera_silhouettes(&far, &o).unwrap();
        let (_, v_near) = camera_silhouettes(&near, &o).unwrap();
        let col = lay.aim_col as u32;
        let (t_far, t_near) = (top_dark(&v_far[0], col), top_dark(&v_near[0], col));
        let (Some(t_far), Some(t_near)) = (t_far, t_near) else {
            panic!("a ball not seen: far {t_far:?}, near {t_near:?}")
        };
        // from above, the far ball's top is higher in the picture (a smaller row); 80 mm apart
        // in depth at 6-7.5° down: about 80·sin(7°) ≈ 10 mm, less the perspective shrink
        let d = (t_near as f64 - t_far as f64) / o.px_per_mm;
        assert!(d > 6.0 && d < 13.0, "far ball {d} mm higher");
        // the plate's top face is seen (an ellipse) in the column of the axis
        let tops = (0..v_far[0].height())
            .filter(|&y| v_far[0].get_pixel(col, y)[0] == PLATE_TOP_GREY)
            .count();
        assert!(
            tops as f64 > 5.0 * o.px_per_mm,
            "{tops} px of the plate top"
        );
    }
}
