//! Photo-realistic views of a simulated heap: what a camera in a lab would record, for testing
//! the measurement on realistic images and for users who want a simulated heap to look like
//! their photographs.
//!
//! A small ray tracer (`scene`): spheres in a grid, the plate on a narrower pedestal on a
//! table, a wall or light panel behind. Surfaces are shaded with Lambert diffuse light plus
//! Blinn–Phong glints, bump relief and colour (`shade`); lights are directional or rectangular
//! area lights whose soft shadows fall on the plate and the backdrop. The camera is the
//! orthographic projection of SPEC.md §5 or a pinhole at a finite distance, level or looking
//! down (`camera`); the sensor adds vignetting, noise and JPEG (`post`). Pixels whose
//! neighbours see another surface are supersampled, so silhouettes are anti-aliased like a
//! lens would. Everything is seeded and computed per pixel: the same image with any number of
//! threads. `outline` draws the same camera's views flat (no light, texture or noise): what its
//! geometry alone shows, to tell a tilted camera's effect from the image processing's.
pub mod camera;
pub mod outline;
pub mod post;
pub mod preset;
pub mod scene;
pub mod shade;

use crate::render::{view_name, Sphere};
use camera::{Camera, Projection};
use glam::DVec3;
use post::{develop, Developed, Sensor};
use rayon::prelude::*;
use scene::{Scene, Stage, Surface};
use shade::{hash64, shade, Look, Rng};

/// Everything about a photographed set-up.
#[derive(Clone, Debug, PartialEq)]
pub struct PhotoOptions {
    /// number of views over 180°
    pub views: usize,
    /// scale at the aim point, px/mm
    pub px_per_mm: f64,
    /// plate diameter, mm
    pub plate_diameter_mm: f64,
    /// thickness of the plate slab below its top (z = 0), mm
    pub plate_thickness_mm: f64,
    /// pedestal diameter as a fraction of the plate's
    pub pedestal_fraction: f64,
    /// from the plate's underside to the table, mm
    pub pedestal_height_mm: f64,
    /// backdrop behind the axis, mm
    pub backdrop_distance_mm: f64,
    /// free space around plate and heap in the image, mm
    pub margin_mm: f64,
    /// fixed image size; None: from the plate, the heap and the camera
    pub image_size: Option<(u32, u32)>,
    /// orthographic, or a pinhole at a finite distance
    pub projection: Projection,
    /// camera elevation above the plate top, degrees (0: level)
    pub elevation_deg: f64,
    /// materials and lights
    pub look: Look,
    /// exposure, vignetting, noise and file format
    pub sensor: Sensor,
    /// sub-samples per axis in pixels on an edge between surfaces
    pub edge_samples: usize,
    /// seed of every random choice (textures, shadow samples, noise): same seed, same images
    pub seed: u64,
}

/// Where the aim point lands and how big the image is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotoLayout {
    /// image width, px
    pub width: u32,
    /// image height, px
    pub height: u32,
    /// image column of the aim point (0, 0, aim_z)
    pub aim_col: f64,
    /// image row of the aim point
    pub aim_row: f64,
    /// height of the aim point above the plate top, mm (0 for an orthographic camera; the
    /// middle of the picture for a pinhole)
    pub aim_z_mm: f64,
}

/// What is wrong with a photo request.
#[derive(thiserror::Error, Debug, PartialEq)]
pub enum PhotoError {
    /// An option is out of range (the message names it).
    #[error("photo options: {0}")]
    Options(String),
    /// A sphere cannot be drawn.
    #[error("sphere {index}: {problem}")]
    Sphere {
        /// its index in the slice given
        index: usize,
        /// what is wrong with it
        problem: String,
    },
}

/// Checks the options and the spheres.
pub fn validate(spheres: &[Sphere], o: &PhotoOptions) -> Result<(), PhotoError> {
    let bad = |m: String| Err(PhotoError::Options(m));
    if o.views == 0 || o.views > 360 {
        return bad(format!("views must be in 1..=360 (got {})", o.views));
    }
    if !(o.px_per_mm.is_finite() && o.px_per_mm > 0.0 && o.px_per_mm <= 50.0) {
        return bad(format!(
            "px_per_mm must be in (0, 50] (got {})",
            o.px_per_mm
        ));
    }
    if !(o.elevation_deg.is_finite() && (0.0..=30.0).contains(&o.elevation_deg)) {
        return bad(format!(
            "the camera elevation must be between 0° and 30° (got {})",
            o.elevation_deg
        ));
    }
    if let Projection::Perspective { distance_mm } = o.projection {
        let need = 1.5 * o.plate_diameter_mm;
        if !(distance_mm.is_finite() && distance_mm >= need) {
            return bad(format!(
                "the camera must be at least {need} mm from the heap (got {distance_mm})"
            ));
        }
    }
    let positive = [
        (o.plate_diameter_mm, "plate_diameter_mm"),
        (o.plate_thickness_mm, "plate_thickness_mm"),
        (o.pedestal_height_mm, "pedestal_height_mm"),
        (o.backdrop_distance_mm, "backdrop_distance_mm"),
    ];
    for (v, name) in positive {
        if !(v.is_finite() && v > 0.0) {
            return bad(format!("{name} must be a positive number"));
        }
    }
    if !(o.pedestal_fraction > 0.0 && o.pedestal_fraction < 1.0) {
        return bad("pedestal_fraction must be between 0 and 1".into());
    }
    if o.backdrop_distance_mm <= o.plate_diameter_mm / 2.0 {
        return bad("the backdrop must stand behind the plate".into());
    }
    if o.edge_samples == 0 || o.edge_samples > 8 {
        return bad("edge_samples must be in 1..=8".into());
    }
    if let Some((w, h)) = o.image_size {
        if w < 32 || h < 32 || (w as u64) * (h as u64) > 100_000_000 {
            return bad("image_size must be at least 32×32 and at most 100 Mpx".into());
        }
    }
    for (index, s) in spheres.iter().enumerate() {
        if !s.center.iter().all(|c| c.is_finite()) || !(s.radius.is_finite() && s.radius > 0.0) {
            return Err(PhotoError::Sphere {
                index,
                problem: "centre not finite or radius not positive".into(),
            });
        }
    }
    let lay = layout(spheres, o);
    if (lay.width as u64) * (lay.height as u64) > 100_000_000 {
        return bad("the image would exceed 100 Mpx; lower px_per_mm".into());
    }
    Ok(())
}

/// Top of the heap above the plate, mm (spheres over the plate), at least 20 mm.
fn heap_top_mm(spheres: &[Sphere], plate_radius_mm: f64) -> f64 {
    spheres
        .iter()
        .filter(|s| s.center[0].hypot(s.center[1]) * 1e3 < plate_radius_mm + 5.0)
        .map(|s| (s.center[2] + s.radius) * 1e3)
        .fold(20.0f64, f64::max)
        .min(3.0 * plate_radius_mm)
}

/// The image layout: the plate and the heap with margins, for the camera's elevation and
/// distance. A level orthographic view has the silhouette renderer's layout (plate centre at
/// the middle column, plate top `margin + top` mm below the image top); a pinhole camera is
/// aimed at the middle of the heap, which is drawn at the image centre (a phone's lens axis).
pub fn layout(spheres: &[Sphere], o: &PhotoOptions) -> PhotoLayout {
    let s = o.px_per_mm;
    let r = o.plate_diameter_mm / 2.0;
    let top = heap_top_mm(spheres, r);
    let (se, ce) = o.elevation_deg.to_radians().sin_cos();
    // magnification of the nearest parts in a pinhole camera
    let mag = match o.projection {
        Projection::Orthographic => 1.0,
        Projection::Perspective { distance_mm } => distance_mm / (distance_mm - 1.2 * r),
    };
    let above = (top * ce + r * se) * mag + o.margin_mm;
    let below = (o.plate_thickness_mm * ce + r * se) * mag + o.margin_mm;
    let half_w = r * mag + o.margin_mm;
    let (aim_z, above, below) = match o.projection {
        Projection::Orthographic => (0.0, above, below),
        Projection::Perspective { .. } => {
            let mid = 0.5 * (above - below);
            let m = 0.5 * (above + below);
            (mid / ce, m, m)
        }
    };
    let (w, h) = o.image_size.unwrap_or((
        (2.0 * half_w * s).ceil() as u32,
        ((above + below) * s).ceil() as u32,
    ));
    let aim_row = match (o.image_size, o.projection) {
        (None, Projection::Orthographic) => (above * s).ceil(),
        (Some(_), Projection::Orthographic) => h as f64 - below * s,
        (_, Projection::Perspective { .. }) => h as f64 / 2.0,
    };
    PhotoLayout {
        width: w,
        height: h,
        aim_col: w as f64 / 2.0,
        aim_row,
        aim_z_mm: aim_z,
    }
}

/// The camera of view k.
pub fn view_camera(k: usize, o: &PhotoOptions, lay: &PhotoLayout) -> Camera {
    Camera::new(
        o.projection,
        crate::render::azimuth_deg(k, o.views),
        o.elevation_deg,
        DVec3::new(0.0, 0.0, lay.aim_z_mm),
        (lay.aim_col, lay.aim_row),
        o.px_per_mm,
    )
}

/// The scene of these spheres (metres) on the stage of `o`.
pub fn build_scene(spheres: &[Sphere], o: &PhotoOptions) -> Scene {
    let r = o.plate_diameter_mm / 2.0;
    let centers = spheres
        .iter()
        .map(|s| DVec3::from_array(s.center) * 1e3)
        .collect();
    let radii = spheres.iter().map(|s| s.radius * 1e3).collect();
    Scene::new(
        centers,
        radii,
        Stage {
            plate_radius: r,
            plate_thickness: o.plate_thickness_mm,
            pedestal_radius: o.pedestal_fraction * r,
            table_z: -o.plate_thickness_mm - o.pedestal_height_mm,
            backdrop_distance: o.backdrop_distance_mm,
        },
    )
}

/// One rendered view: its file name and the developed photograph.
#[derive(Clone, Debug, PartialEq)]
pub struct PhotoView {
    /// file name, `view_kk.png` or `view_kk.jpg`
    pub name: String,
    /// the image (and the JPEG bytes when the sensor saves JPEG)
    pub photo: Developed,
}

/// Radiance and surface class of the ray through image position (x, y).
fn trace(
    scene: &Scene,
    cam: &Camera,
    look: &Look,
    x: f64,
    y: f64,
    rng: &mut Rng,
) -> ([f32; 3], u8) {
    let (o, d) = cam.ray(x, y);
    let hit = scene.intersect(o, d, cam.forward, 1e9);
    let c = shade(scene, cam, look, &hit, -d, rng);
    ([c.x as f32, c.y as f32, c.z as f32], hit.surface.class())
}

/// Linear radiance of one view (row-major RGB).
pub fn radiance_view(
    scene: &Scene,
    k: usize,
    o: &PhotoOptions,
    lay: &PhotoLayout,
) -> Vec<[f32; 3]> {
    let cam = view_camera(k, o, lay);
    let (w, h) = (lay.width as usize, lay.height as usize);
    let seed = hash64(o.seed ^ hash64(k as u64 + 0x51));
    let px_rng =
        |x: usize, y: usize, pass: u64| Rng::new(hash64(seed ^ ((y * w + x) as u64) << 2 ^ pass));
    let first: Vec<([f32; 3], u8)> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let cam = &cam;
            (0..w).map(move |x| {
                let mut rng = px_rng(x, y, 0);
                trace(
                    scene,
                    cam,
                    &o.look,
                    x as f64 + 0.5,
                    y as f64 + 0.5,
                    &mut rng,
                )
            })
        })
        .collect();
    // supersample where a neighbour sees another surface
    let n = o.edge_samples;
    if n <= 1 {
        return first.into_iter().map(|p| p.0).collect();
    }
    let mut fine_look = o.look.clone();
    for l in &mut fine_look.lights {
        l.samples = (l.samples / 4).max(1);
    }
    let class = |x: usize, y: usize| first[y * w + x].1;
    (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let (cam, first, fine_look, class) = (&cam, &first, &fine_look, &class);
            (0..w).map(move |x| {
                if !on_edge(class, x, y, w, h) {
                    return first[y * w + x].0;
                }
                let mut rng = px_rng(x, y, 1);
                let mut acc = [0f32; 3];
                for j in 0..n {
                    for i in 0..n {
                        let sx = x as f64 + (i as f64 + rng.f()) / n as f64;
                        let sy = y as f64 + (j as f64 + rng.f()) / n as f64;
                        let (c, _) = trace(scene, cam, fine_look, sx, sy, &mut rng);
                        for q in 0..3 {
                            acc[q] += c[q];
                        }
                    }
                }
                acc.map(|v| v / (n * n) as f32)
            })
        })
        .collect()
}

/// Whether pixel (x, y) of a `w`×`h` image has a neighbour (of its 3×3 block) whose centre ray
/// hits another kind of surface (`class`, e.g. `Surface::class`): the pixels to
/// supersample. Grains are one class, so only outlines against the plate, the stage or the
/// background count, not the texture inside the heap.
pub fn on_edge(
    class: &impl Fn(usize, usize) -> u8,
    x: usize,
    y: usize,
    w: usize,
    h: usize,
) -> bool {
    let c = class(x, y);
    (y.saturating_sub(1)..(y + 2).min(h))
        .any(|yy| (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| class(xx, yy) != c))
}

/// File name of view k: `view_00.png`, or `.jpg` when the sensor saves JPEG.
pub fn photo_name(k: usize, sensor: &Sensor) -> String {
    let png = view_name(k);
    if sensor.jpeg_quality.is_some() {
        png.replace(".png", ".jpg")
    } else {
        png
    }
}

/// Renders the `o.views` photographs of a heap of spheres (metres), view k at k·180°/n.
pub fn render_photos(
    spheres: &[Sphere],
    o: &PhotoOptions,
) -> Result<(PhotoLayout, Vec<PhotoView>), PhotoError> {
    validate(spheres, o)?;
    let lay = layout(spheres, o);
    let scene = build_scene(spheres, o);
    let views = (0..o.views)
        .map(|k| {
            let lin = radiance_view(&scene, k, o, &lay);
            let photo = develop(
                &lin,
                lay.width as usize,
                lay.height as usize,
                &o.sensor,
                hash64(o.seed ^ 0xC0FFEE ^ k as u64),
            );
            PhotoView {
                name: photo_name(k, &o.sensor),
                photo,
            }
        })
        .collect();
    Ok((lay, views))
}

/// Which surface each pixel centre of view k sees (for tests: where the grains are).
pub fn surface_map(scene: &Scene, k: usize, o: &PhotoOptions, lay: &PhotoLayout) -> Vec<Surface> {
    let cam = view_camera(k, o, lay);
    let w = lay.width as usize;
    (0..lay.height as usize * w)
        .into_par_iter()
        .map(|i| {
            let (o, d) = cam.ray((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            scene.intersect(o, d, cam.forward, 1e9).surface
        })
        .collect()
}
