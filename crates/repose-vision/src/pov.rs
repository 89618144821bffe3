//! POV-Ray scenes of the photo set-ups: the same spheres, stage, camera, lights and materials as
//! the photo renderer (`photo`), written as a `.pov` file for an independent renderer, so that
//! the measurement is not graded only on images this project made. Only POV-Ray's image
//! formation differs (its ray tracer, its area-light sampling, its bump and reflection models,
//! its anti-aliasing); its 8-bit output then goes through the same camera back end
//! (`photo::post::develop_rendered`: white balance, vignetting, noise, JPEG).
//!
//! Coordinates: POV-Ray is left-handed with y up; a world point (x, y, z) (z up) is written as
//! <x, z, y>, which keeps the image the right way round (x right, y up, z into the picture).
//! Lengths in mm.
use crate::photo::camera::Projection;
use crate::photo::shade::{hash64, Light, LightShape, Material};
use crate::photo::{view_camera, PhotoLayout, PhotoOptions};
use crate::render::Sphere;
use glam::DVec3;
use std::fmt::Write;

/// A world vector as POV-Ray coordinates.
fn v(p: DVec3) -> String {
    format!("<{:.6}, {:.6}, {:.6}>", p.x, p.z, p.y)
}

fn rgb(c: [f64; 3], k: f64) -> String {
    format!("rgb <{:.6}, {:.6}, {:.6}>", c[0] * k, c[1] * k, c[2] * k)
}

/// How carefully POV-Ray renders: anti-aliasing threshold and depth, area-light grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PovQuality {
    /// `+A` threshold (lower: more anti-aliasing)
    pub antialias: f64,
    /// `+R` depth of the adaptive anti-aliasing
    pub aa_depth: u32,
    /// area lights are sampled on an n × n grid (adaptively)
    pub light_grid: u32,
}

impl Default for PovQuality {
    fn default() -> Self {
        PovQuality {
            antialias: 0.1,
            aa_depth: 3,
            light_grid: 5,
        }
    }
}

/// A finish for a material; `exposure` scales nothing here (lights carry it).
fn finish(m: &Material) -> String {
    let mut f = String::from("finish { ambient 1 diffuse 1");
    if m.specular > 0.0 {
        let _ = write!(
            f,
            " specular {:.4} roughness {:.6}",
            m.specular,
            1.0 / m.shininess.max(1.0)
        );
    }
    if m.fresnel_f0 > 0.0 {
        let _ = write!(
            f,
            " reflection {{ {:.4}, 1 fresnel on }} conserve_energy",
            m.fresnel_f0
        );
    }
    f.push_str(" }");
    f
}

/// The interior a Fresnel reflection needs (its index of refraction).
fn interior(m: &Material) -> &'static str {
    if m.fresnel_f0 > 0.0 {
        "interior { ior 1.5 }"
    } else {
        ""
    }
}

fn normal(m: &Material) -> String {
    if m.relief > 0.0 {
        format!(
            "normal {{ bumps {:.4} scale {:.4} }}",
            m.relief, m.relief_scale_mm
        )
    } else {
        String::new()
    }
}

/// The scene of view k of these spheres (metres), for an image laid out as `lay`.
pub fn scene(
    spheres: &[Sphere],
    o: &PhotoOptions,
    k: usize,
    lay: &PhotoLayout,
    q: &PovQuality,
) -> String {
    let cam = view_camera(k, o, lay);
    let look = &o.look;
    let ex = o.sensor.exposure;
    let (w, h) = (lay.width as f64, lay.height as f64);
    let mut s = String::with_capacity(200 + spheres.len() * 120);
    let _ = writeln!(
        s,
        "// repose photo set-up, view {k} (azimuth {:.3}°), elevation {}°, {} px/mm",
        crate::render::azimuth_deg(k, o.views),
        o.elevation_deg,
        o.px_per_mm
    );
    let _ = writeln!(
        s,
        "global_settings {{ assumed_gamma 1.0 max_trace_level 6 ambient_light {} }}",
        rgb(look.ambient, ex)
    );
    let _ = writeln!(s, "background {{ rgb 0 }}");
    // camera
    let px = 1.0 / o.px_per_mm;
    match o.projection {
        Projection::Orthographic => {
            let centre = cam.aim
                + cam.right * ((w / 2.0 - cam.aim_col) * px)
                + cam.up * ((cam.aim_row - h / 2.0) * px);
            let _ = writeln!(
                s,
                "camera {{ orthographic location {} direction {} right {} up {} }}",
                v(centre - cam.dir * 2000.0),
                v(cam.dir),
                v(cam.right * (w * px)),
                v(cam.up * (h * px))
            );
        }
        Projection::Perspective { .. } => {
            // the principal point is the image centre, where the aim point is drawn
            let eye = cam.eye().expect("a pinhole camera has an eye");
            let f = cam.focal_px().expect("focal length");
            let _ = writeln!(
                s,
                "camera {{ perspective location {} direction {} right {} up {} }}",
                v(eye),
                v(cam.dir * f),
                v(cam.right * w),
                v(cam.up * h)
            );
        }
    }
    // lights
    for l in &look.lights {
        write_light(&mut s, l, &cam, ex, q);
    }
    let panel = look.backdrop.emission;
    if panel.iter().any(|&c| c > 0.0) {
        // the light panel's broad light from behind, unshadowed (as the photo renderer has it)
        let _ = writeln!(
            s,
            "light_source {{ {} color {} parallel point_at {} shadowless }}",
            v(cam.forward * 1e5),
            rgb(panel, 0.5 * ex),
            v(DVec3::ZERO)
        );
    }
    // stage
    let st = &o.look;
    let r = o.plate_diameter_mm / 2.0;
    let t = o.plate_thickness_mm;
    let table_z = -t - o.pedestal_height_mm;
    let _ = writeln!(
        s,
        "cylinder {{ {} {} {:.4} pigment {{ {} }} {} {} }}",
        v(DVec3::new(0.0, 0.0, -t)),
        v(DVec3::ZERO),
        r,
        rgb(st.plate.albedo, 1.0),
        finish(&st.plate),
        normal(&st.plate)
    );
    let _ = writeln!(
        s,
        "cylinder {{ {} {} {:.4} pigment {{ {} }} {} }}",
        v(DVec3::new(0.0, 0.0, table_z)),
        v(DVec3::new(0.0, 0.0, -t)),
        o.pedestal_fraction * r,
        rgb(st.pedestal.albedo, 1.0),
        finish(&st.pedestal)
    );
    let _ = writeln!(
        s,
        "plane {{ y, {:.4} pigment {{ {} }} {} }}",
        table_z,
        rgb(st.table.albedo, 1.0),
        finish(&st.table)
    );
    // backdrop: a plane facing the camera, its albedo ramping with height
    let b = &st.backdrop;
    let g = b.gradient_per_100mm;
    let span = 1000.0;
    let at = |z: f64| (1.0 + g * z / 100.0).max(0.0);
    let _ = writeln!(
        s,
        "plane {{ {}, {:.4} pigment {{ gradient y color_map {{ [0 {}] [1 {}] }} scale {span} translate <0, {:.1}, 0> }} finish {{ ambient 1 diffuse 1 emission {} }} }}",
        v(cam.forward),
        o.backdrop_distance_mm,
        rgb(b.material.albedo, at(-span / 2.0)),
        rgb(b.material.albedo, at(span / 2.0)),
        -span / 2.0,
        rgb(panel, ex)
    );
    // grains: one texture per grain colour (the per-grain albedo spread of the photo renderer)
    let gm = &st.grain;
    let _ = writeln!(
        s,
        "#declare GrainFinish = {};\n#declare GrainNormal = {};",
        finish(gm),
        if gm.relief > 0.0 {
            normal(gm)
        } else {
            "normal { bumps 0 }".into()
        }
    );
    for (i, sp) in spheres.iter().enumerate() {
        let k = if gm.albedo_variation > 0.0 {
            let u = (hash64(i as u64 + 1) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            (1.0 + gm.albedo_variation * u).max(0.0)
        } else {
            1.0
        };
        let c = DVec3::from_array(sp.center) * 1e3;
        let _ = writeln!(
            s,
            "sphere {{ {} {:.5} pigment {{ {} }} finish {{ GrainFinish }} normal {{ GrainNormal translate <{:.2}, {:.2}, {:.2}> }} {} }}",
            v(c),
            sp.radius * 1e3,
            rgb(gm.albedo, k),
            // each grain its own relief: the bumps pattern moved by a grain-dependent amount
            ((hash64(i as u64 ^ 0x11) >> 40) % 1000) as f64,
            ((hash64(i as u64 ^ 0x22) >> 40) % 1000) as f64,
            ((hash64(i as u64 ^ 0x33) >> 40) % 1000) as f64,
            interior(gm),
        );
    }
    s
}

fn write_light(
    s: &mut String,
    l: &Light,
    cam: &crate::photo::camera::Camera,
    ex: f64,
    q: &PovQuality,
) {
    let dir = l.toward(cam);
    match l.shape {
        LightShape::Area { distance_mm, .. } => {
            let (a1, a2) = l.axes(cam);
            let n = if l.samples <= 1 {
                1
            } else {
                q.light_grid.max(2)
            };
            let _ = writeln!(
                s,
                "light_source {{ {} color {} area_light {}, {}, {n}, {n} adaptive 1 jitter }}",
                v(cam.aim + dir * distance_mm),
                rgb(l.intensity, ex),
                v(a1 * 2.0),
                v(a2 * 2.0)
            );
        }
        LightShape::Directional {
            angular_diameter_deg,
        } => {
            let far = 1e5;
            let (a1, a2) = l.axes(cam);
            let size = far * angular_diameter_deg.to_radians();
            let n = if l.samples <= 1 || angular_diameter_deg <= 0.0 {
                1
            } else {
                q.light_grid.max(2)
            };
            let area = if n > 1 {
                format!(
                    " area_light {}, {}, {n}, {n} adaptive 1 jitter",
                    v(a1.normalize() * size),
                    v(a2.normalize() * size)
                )
            } else {
                String::new()
            };
            let _ = writeln!(
                s,
                "light_source {{ {} color {} parallel point_at {}{area} }}",
                v(cam.aim + dir * far),
                rgb(l.intensity, ex),
                v(cam.aim)
            );
        }
    }
}

/// The POV-Ray command-line arguments that render `scene` into the PNG `output` at the size of
/// `lay` (no display window, sRGB output).
pub fn povray_args(
    lay: &PhotoLayout,
    scene: &std::path::Path,
    output: &std::path::Path,
    q: &PovQuality,
) -> Vec<String> {
    vec![
        format!("+I{}", scene.display()),
        format!("+O{}", output.display()),
        format!("+W{}", lay.width),
        format!("+H{}", lay.height),
        format!("+A{}", q.antialias),
        "+AM2".into(),
        format!("+R{}", q.aa_depth),
        "+FN".into(),
        "-D".into(),
        "-P".into(),
        "-V".into(),
        "-GA".into(),
        "File_Gamma=sRGB".into(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::photo::{layout, preset::preset};

    #[test]
    fn a_scene_has_every_part_and_one_sphere_per_grain() {
        let spheres: Vec<Sphere> = (0..5)
            .map(|i| Sphere {
                center: [0.01 * i as f64, 0.0, 0.002],
                radius: 0.002,
            })
            .collect();
        for name in ["coke-front", "backlit", "sand-dark", "phone"] {
            let o = preset(name).unwrap();
            let lay = layout(&spheres, &o);
            let s = scene(&spheres, &o, 3, &lay, &PovQuality::default());
            assert_eq!(s.matches("\nsphere {").count(), 5, "{name}");
            assert_eq!(s.matches("cylinder {").count(), 2);
            assert!(s.contains("camera {") && s.contains("light_source {"));
            assert_eq!(s.contains("orthographic"), name != "phone", "{name}");
            assert_eq!(
                s.contains("emission rgb <0.000000, 0.000000, 0.000000>"),
                name != "backlit"
            );
        }
    }

    #[test]
    fn world_z_is_written_as_pov_y() {
        assert_eq!(
            v(DVec3::new(1.0, 2.0, 3.0)),
            "<1.000000, 3.000000, 2.000000>"
        );
    }
}
