//! How the surfaces look: materials (diffuse colour, Blinn–Phong glints, relief, Fresnel
//! reflection of a light panel), lights (directional with an angular size, or rectangular area
//! lights, both casting soft shadows by sampling), ambient light, and the shading of one hit.
//!
//! Radiometry is kept simple and linear: a light of intensity E gives E·max(0, n·l) of
//! irradiance on a surface facing it (no fall-off with distance, as POV-Ray's default lights, so
//! that the two renderers light the scene alike); reflected radiance is albedo × irradiance
//! plus the specular lobe. The camera's response and the sensor come later (`post`).
use super::camera::Camera;
use super::scene::{Hit, Scene, Surface};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A surface's appearance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// diffuse reflectance, linear RGB 0…1
    pub albedo: [f64; 3],
    /// relative spread of the albedo (per grain for grains, a spatial texture elsewhere)
    pub albedo_variation: f64,
    /// weight of the Blinn–Phong lobe
    pub specular: f64,
    /// Blinn–Phong exponent (higher: smaller, sharper glints)
    pub shininess: f64,
    /// amplitude of the bump relief (tilt of the normal, ~0…0.6)
    pub relief: f64,
    /// wavelength of the relief and texture, mm
    pub relief_scale_mm: f64,
    /// reflectance at normal incidence (Schlick) for the mirror reflection of a light panel
    pub fresnel_f0: f64,
}

impl Material {
    /// A plain matte surface.
    pub fn matte(albedo: [f64; 3]) -> Material {
        Material {
            albedo,
            albedo_variation: 0.0,
            specular: 0.0,
            shininess: 1.0,
            relief: 0.0,
            relief_scale_mm: 1.0,
            fresnel_f0: 0.0,
        }
    }
}

/// The shape of a light.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum LightShape {
    /// parallel light from a source of this angular diameter (the sun: 0.5°)
    Directional {
        /// angular diameter of the source, degrees (0: a point, hard shadows)
        angular_diameter_deg: f64,
    },
    /// a rectangle (softbox, lamp panel) of this size, at `distance_mm` from the aim point,
    /// facing it
    Area {
        /// horizontal side of the rectangle, mm
        width_mm: f64,
        /// the other side, mm
        height_mm: f64,
        /// distance of its centre from the aim point, mm
        distance_mm: f64,
    },
}

/// A light, placed relative to the camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// horizontal angle from the camera's direction, degrees; positive: from the camera's left
    pub azimuth_deg: f64,
    /// angle above the horizontal, degrees
    pub elevation_deg: f64,
    /// directional or a rectangle
    pub shape: LightShape,
    /// irradiance on a surface facing the light, linear RGB
    pub intensity: [f64; 3],
    /// shadow samples per shading point (area and sized directional lights); 1: hard shadows
    pub samples: usize,
}

impl Light {
    /// Unit vector from the aim point towards the light's centre, in the view of `cam`.
    pub fn toward(&self, cam: &Camera) -> DVec3 {
        let (sa, ca) = self.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = self.elevation_deg.to_radians().sin_cos();
        ((-cam.forward * ca - cam.right * sa) * ce + DVec3::Z * se).normalize()
    }

    /// The two half-axes of an area light's rectangle (horizontal, then "up" across it).
    pub fn axes(&self, cam: &Camera) -> (DVec3, DVec3) {
        let l = self.toward(cam);
        let h = DVec3::Z.cross(l).normalize();
        let w = l.cross(h);
        match self.shape {
            LightShape::Area {
                width_mm,
                height_mm,
                ..
            } => (h * 0.5 * width_mm, w * 0.5 * height_mm),
            LightShape::Directional { .. } => (h, w),
        }
    }
}

/// The backdrop: a wall or a light panel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Backdrop {
    /// the wall's (or panel's) surface
    pub material: Material,
    /// relative change of the wall's brightness per 100 mm upwards (a gradient on the wall)
    pub gradient_per_100mm: f64,
    /// emitted radiance (a light panel), linear RGB; zero for a wall
    pub emission: [f64; 3],
}

/// Materials and lights of a set-up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Look {
    /// the grains
    pub grain: Material,
    /// the plate (top and side)
    pub plate: Material,
    /// the pedestal under the plate
    pub pedestal: Material,
    /// the table top
    pub table: Material,
    /// the wall or light panel behind
    pub backdrop: Backdrop,
    /// the lights, each placed relative to the camera
    pub lights: Vec<Light>,
    /// uniform ambient irradiance, linear RGB (room light, bounce)
    pub ambient: [f64; 3],
}

/// A tiny deterministic generator (SplitMix64), one per pixel.
pub struct Rng(u64);

impl Rng {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        hash64(self.0)
    }
    /// Uniform in [0, 1).
    #[inline]
    pub fn f(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// SplitMix64's finaliser.
#[inline]
pub fn hash64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[inline]
fn lattice(x: i64, y: i64, z: i64, seed: u64) -> f64 {
    let h = hash64(
        (x as u64).wrapping_mul(0x8CB9_2BA7_2F3D_8DD7)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
            ^ seed,
    );
    (h >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Smooth 3-D value noise in [-1, 1] (quintic interpolation of a hashed lattice).
pub fn value_noise(p: DVec3, seed: u64) -> f64 {
    let f = p.floor();
    let (ix, iy, iz) = (f.x as i64, f.y as i64, f.z as i64);
    let t = p - f;
    let s = |u: f64| u * u * u * (u * (u * 6.0 - 15.0) + 10.0);
    let (u, v, w) = (s(t.x), s(t.y), s(t.z));
    let mut acc = 0.0;
    for (dz, wz) in [(0, 1.0 - w), (1, w)] {
        for (dy, wy) in [(0, 1.0 - v), (1, v)] {
            for (dx, wx) in [(0, 1.0 - u), (1, u)] {
                acc += wx * wy * wz * lattice(ix + dx, iy + dy, iz + dz, seed);
            }
        }
    }
    acc
}

/// Two octaves of value noise and its gradient (central differences), per unit of `p`.
fn relief_gradient(p: DVec3, seed: u64) -> DVec3 {
    let n = |q: DVec3| value_noise(q, seed) + 0.5 * value_noise(q * 2.03, seed ^ 0x55);
    let e = 0.05;
    DVec3::new(
        n(p + DVec3::X * e) - n(p - DVec3::X * e),
        n(p + DVec3::Y * e) - n(p - DVec3::Y * e),
        n(p + DVec3::Z * e) - n(p - DVec3::Z * e),
    ) / (2.0 * e)
}

/// Schlick's approximation of the Fresnel reflectance.
#[inline]
fn schlick(f0: f64, cos: f64) -> f64 {
    f0 + (1.0 - f0) * (1.0 - cos.clamp(0.0, 1.0)).powi(5)
}

fn rgb(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// Direct light from one light: a k × k jittered grid of points (or directions) on the light;
/// adaptive like POV-Ray's area lights: the four corners first, and the full grid, four times
/// finer than `samples` asks, only where they disagree (in a penumbra), so that soft shadows are
/// smooth without tracing many rays where the light is wholly seen or wholly hidden.
#[allow(clippy::too_many_arguments)]
fn light_contribution(
    scene: &Scene,
    cam: &Camera,
    light: &Light,
    mat: &Material,
    albedo: DVec3,
    n: DVec3,
    geometric_n: DVec3,
    origin: DVec3,
    view: DVec3,
    rng: &mut Rng,
) -> DVec3 {
    let (a1, a2) = light.axes(cam);
    let centre = light.toward(cam);
    let sample = |su: f64, sv: f64| -> (DVec3, f64) {
        match light.shape {
            LightShape::Area { distance_mm, .. } => {
                let q = cam.aim + centre * distance_mm + a1 * su + a2 * sv;
                let d = q - origin;
                let len = d.length();
                (d / len, len)
            }
            LightShape::Directional {
                angular_diameter_deg,
            } => {
                let r = 0.5 * angular_diameter_deg.to_radians();
                ((centre + (a1 * su + a2 * sv) * r).normalize(), 1e7)
            }
        }
    };
    // one grid pass (k = 0: the light's four corners): (radiance, visible samples)
    let pass = |k: usize, rng: &mut Rng| -> (DVec3, usize) {
        let mut acc = DVec3::ZERO;
        let mut seen = 0;
        let kk = k.max(2);
        for s in 0..kk * kk {
            let (su, sv) = if k == 0 {
                ((s % 2) as f64 * 2.0 - 1.0, (s / 2) as f64 * 2.0 - 1.0)
            } else {
                (
                    ((s % k) as f64 + rng.f()) / k as f64 * 2.0 - 1.0,
                    ((s / k) as f64 + rng.f()) / k as f64 * 2.0 - 1.0,
                )
            };
            let (l, dist) = sample(su, sv);
            let nl = n.dot(l);
            if nl <= 0.0 || geometric_n.dot(l) <= 0.0 || scene.occluded(origin, l, dist) {
                continue;
            }
            seen += 1;
            acc += albedo * nl;
            if mat.specular > 0.0 {
                let h = (l + view).normalize();
                acc += DVec3::splat(mat.specular * n.dot(h).max(0.0).powf(mat.shininess));
            }
        }
        (acc / (kk * kk) as f64, seen)
    };
    let e = rgb(light.intensity);
    if light.samples <= 1 {
        return e * pass(1, rng).0;
    }
    let (first, seen) = pass(0, rng);
    if seen == 0 || seen == 4 {
        return e * first;
    }
    let k = ((4 * light.samples) as f64).sqrt().ceil() as usize;
    e * pass(k, rng).0
}

/// Radiance (linear RGB) leaving `hit` towards the camera (`view`: unit vector from the point
/// to the eye).
pub fn shade(
    scene: &Scene,
    cam: &Camera,
    look: &Look,
    hit: &Hit,
    view: DVec3,
    rng: &mut Rng,
) -> DVec3 {
    let (mat, seed, local) = match hit.surface {
        Surface::Sky => return DVec3::ZERO,
        Surface::Grain(i) => {
            let (c, _) = scene.grain(i);
            (&look.grain, hash64(i as u64 + 1), hit.p - c)
        }
        Surface::PlateTop | Surface::PlateSide => (&look.plate, 11, hit.p),
        Surface::Pedestal => (&look.pedestal, 12, hit.p),
        Surface::Table => (&look.table, 13, hit.p),
        Surface::Backdrop => (&look.backdrop.material, 14, hit.p),
    };
    let mut n = hit.n;
    if mat.relief > 0.0 {
        let g = relief_gradient(local / mat.relief_scale_mm, seed);
        let tangential = g - n * g.dot(n);
        n = (n - tangential * mat.relief).normalize();
        if n.dot(view) < 0.0 {
            n = hit.n;
        }
    }
    let mut albedo = rgb(mat.albedo);
    if mat.albedo_variation > 0.0 {
        let k = match hit.surface {
            Surface::Grain(_) => (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0,
            _ => value_noise(local / mat.relief_scale_mm, seed ^ 0xA1),
        };
        albedo *= (1.0 + mat.albedo_variation * k).max(0.0);
    }
    let mut out = DVec3::ZERO;
    if hit.surface == Surface::Backdrop {
        albedo *= (1.0 + look.backdrop.gradient_per_100mm * hit.p.z / 100.0).max(0.0);
        out += rgb(look.backdrop.emission);
    }
    out += albedo * rgb(look.ambient);
    let origin = hit.p + hit.n * 1e-4;
    for light in &look.lights {
        out += light_contribution(scene, cam, light, mat, albedo, n, hit.n, origin, view, rng);
    }
    let panel = rgb(look.backdrop.emission);
    if panel.max_element() > 0.0 && hit.surface != Surface::Backdrop {
        // the light panel behind: a broad unshadowed light from behind, and its mirror image
        out += albedo * panel * (0.5 * n.dot(cam.forward).max(0.0));
        if mat.fresnel_f0 > 0.0 {
            let r = n * (2.0 * n.dot(view)) - view;
            if r.dot(cam.forward) > 0.0 {
                out += panel * schlick(mat.fresnel_f0, n.dot(view));
            }
        }
    }
    out
}
