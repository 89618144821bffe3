//! Named set-ups of the photo renderer: the lab situations the measurement has to cope with.
//!
//! - `coke-front`: front-lit glossy black coke on a light wall: a softbox low on the left casts
//!   a soft shadow of the heap on the wall beside its right flank; glints and relief on every
//!   grain, an aluminium plate on a dark pedestal, a vertical gradient on the wall, vignetting.
//! - `backlit`: the same coke in front of a light panel, with a weak front fill: a dark
//!   silhouette with Fresnel rim reflections, the slab a grey band.
//! - `sand-dark`: light matte sand on black velvet, a mid-grey painted plate, light from the
//!   upper right.
//! - `phone`: a phone photograph of the front-lit coke: a pinhole camera (a phone's 3× lens)
//!   600 mm away looking down by 6° at the heap's middle (7.5° to the plate centre), light from a window or ceiling
//!   panel in front and above, warm white balance, strong vignetting and noise, JPEG at
//!   quality 82.
use super::camera::Projection;
use super::post::Sensor;
use super::shade::{Backdrop, Light, LightShape, Look, Material};
use super::PhotoOptions;

/// The preset names, in the order `--help` lists them, with a one-line description.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "coke-front",
        "front-lit glossy black coke on a light wall, soft shadow on the wall",
    ),
    ("backlit", "glossy coke in front of a light panel"),
    (
        "sand-dark",
        "light matte sand on a dark backdrop, mid-grey plate",
    ),
    (
        "phone",
        "phone-like: pinhole 600 mm away looking down by 6°, JPEG 82",
    ),
];

fn coke() -> Material {
    Material {
        albedo: [0.045, 0.043, 0.040],
        albedo_variation: 0.3,
        specular: 0.9,
        shininess: 60.0,
        relief: 0.45,
        relief_scale_mm: 1.1,
        fresnel_f0: 0.04,
    }
}

fn aluminium() -> Material {
    Material {
        albedo: [0.52, 0.53, 0.55],
        albedo_variation: 0.04,
        specular: 0.25,
        shininess: 12.0,
        relief: 0.02,
        relief_scale_mm: 3.0,
        fresnel_f0: 0.0,
    }
}

fn wall() -> Backdrop {
    Backdrop {
        material: Material {
            albedo_variation: 0.03,
            relief_scale_mm: 25.0,
            ..Material::matte([0.80, 0.78, 0.73])
        },
        gradient_per_100mm: -0.25,
        emission: [0.0; 3],
    }
}

fn softbox(azimuth_deg: f64, elevation_deg: f64, size: f64, distance: f64, e: f64) -> Light {
    Light {
        azimuth_deg,
        elevation_deg,
        shape: LightShape::Area {
            width_mm: size,
            height_mm: size,
            distance_mm: distance,
        },
        intensity: [e, e, e],
        samples: 9,
    }
}

/// The stage and camera every preset shares (level orthographic camera, 10 px/mm, 8 views).
fn base(look: Look, sensor: Sensor) -> PhotoOptions {
    PhotoOptions {
        views: 8,
        px_per_mm: 10.0,
        plate_diameter_mm: 120.0,
        plate_thickness_mm: 8.0,
        pedestal_fraction: 0.55,
        pedestal_height_mm: 40.0,
        backdrop_distance_mm: 120.0,
        margin_mm: 10.0,
        image_size: None,
        projection: Projection::Orthographic,
        elevation_deg: 0.0,
        look,
        sensor,
        edge_samples: 4,
        seed: 1,
    }
}

/// The options of a named preset; None for an unknown name.
pub fn preset(name: &str) -> Option<PhotoOptions> {
    let coke_front = || Look {
        grain: coke(),
        plate: aluminium(),
        pedestal: Material::matte([0.12, 0.12, 0.13]),
        table: Material::matte([0.30, 0.28, 0.25]),
        backdrop: wall(),
        lights: vec![softbox(35.0, 8.0, 220.0, 900.0, 1.0)],
        ambient: [0.32, 0.32, 0.32],
    };
    let sensor = Sensor {
        exposure: 0.85,
        vignetting: 0.25,
        shot_noise: 4.0,
        read_noise: 1.0,
        ..Sensor::default()
    };
    Some(match name {
        "coke-front" => base(coke_front(), sensor),
        "backlit" => base(
            Look {
                grain: coke(),
                plate: aluminium(),
                pedestal: Material::matte([0.12, 0.12, 0.13]),
                table: Material::matte([0.30, 0.28, 0.25]),
                backdrop: Backdrop {
                    material: Material::matte([0.5, 0.5, 0.5]),
                    gradient_per_100mm: 0.0,
                    emission: [1.0, 1.0, 1.0],
                },
                lights: vec![softbox(0.0, 15.0, 300.0, 1000.0, 0.3)],
                ambient: [0.05, 0.05, 0.05],
            },
            Sensor {
                exposure: 0.92,
                vignetting: 0.3,
                shot_noise: 3.0,
                read_noise: 1.0,
                ..Sensor::default()
            },
        ),
        "sand-dark" => base(
            Look {
                grain: Material {
                    albedo: [0.72, 0.62, 0.45],
                    albedo_variation: 0.15,
                    specular: 0.03,
                    shininess: 8.0,
                    relief: 0.3,
                    relief_scale_mm: 1.5,
                    fresnel_f0: 0.0,
                },
                plate: Material {
                    specular: 0.05,
                    shininess: 6.0,
                    ..Material::matte([0.20, 0.20, 0.20])
                },
                pedestal: Material::matte([0.08, 0.08, 0.08]),
                table: Material::matte([0.04, 0.04, 0.045]),
                backdrop: Backdrop {
                    material: Material {
                        albedo_variation: 0.15,
                        relief_scale_mm: 4.0,
                        ..Material::matte([0.03, 0.03, 0.035])
                    },
                    gradient_per_100mm: 0.0,
                    emission: [0.0; 3],
                },
                lights: vec![softbox(-25.0, 30.0, 300.0, 800.0, 0.85)],
                ambient: [0.25, 0.25, 0.25],
            },
            Sensor {
                exposure: 0.9,
                vignetting: 0.2,
                shot_noise: 3.0,
                read_noise: 1.5,
                ..Sensor::default()
            },
        ),
        "phone" => {
            let mut look = coke_front();
            // a window or ceiling panel in front and above, and the room
            look.lights = vec![
                softbox(20.0, 25.0, 700.0, 1500.0, 0.8),
                softbox(35.0, 8.0, 220.0, 900.0, 0.3),
            ];
            look.ambient = [0.35, 0.35, 0.35];
            PhotoOptions {
                projection: Projection::Perspective { distance_mm: 600.0 },
                elevation_deg: 6.0,
                ..base(
                    look,
                    Sensor {
                        exposure: 0.8,
                        white_balance: [1.06, 1.0, 0.9],
                        vignetting: 0.4,
                        shot_noise: 6.0,
                        read_noise: 2.0,
                        jpeg_quality: Some(82),
                        grey: false,
                    },
                )
            }
        }
        _ => return None,
    })
}

/// The names of the presets, comma-separated (for messages).
pub fn preset_names() -> String {
    PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
}
