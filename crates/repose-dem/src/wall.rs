//! Walls: infinite plane, finite horizontal disc (the plate), finite vertical cylinder.
//!
//! A wall is a particle with R → ∞ and m → ∞ (SPEC §2). Geometry here only answers: for a grain
//! centred at x with radius r, is there a contact, with which unit normal n (from the wall to the
//! grain) and overlap δ? The disc and the cylinder are zero-thickness shells: the disc is touched by
//! its top face (normal +z) when the grain centre is within the radius (by its underside, normal −z,
//! for a grain below it), and by its rim circle beyond the radius, so grains past the rim fall by.
//! The cylinder is touched by its inner face (or outer face, for a grain outside) within its z range
//! and by its top and bottom rim circles beyond it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Shape and position of a wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum WallShape {
    /// Infinite plane; grains on the side the normal points to.
    Plane {
        /// A point on the plane.
        point: DVec3,
        /// Normal (normalised by `Sim::new`).
        normal: DVec3,
    },
    /// Horizontal plate, top face at `center.z`, normal +z.
    Disc {
        /// Centre of the top face.
        center: DVec3,
        /// Radius, m.
        radius: f64,
    },
    /// Vertical cylinder, grains inside; the wall spans `z_min..z_max` and moves with the wall.
    Cylinder {
        /// Axis position (x, y).
        center_xy: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Bottom edge, m.
        z_min: f64,
        /// Top edge, m.
        z_max: f64,
    },
}

/// A wall with its material, velocity and on/off state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Geometry.
    pub shape: WallShape,
    /// Material index.
    pub material: u16,
    /// Translational velocity, m/s; the position advances by velocity·dt each step.
    pub velocity: DVec3,
    /// An inactive wall has no contacts.
    pub active: bool,
}

/// Contact of a sphere with the point `p` of a wall: normal from p to the centre and overlap.
#[inline]
fn point_contact(x: DVec3, r: f64, p: DVec3) -> Option<(DVec3, f64)> {
    let q = x - p;
    let d2 = q.length_squared();
    if d2 >= r * r || d2 == 0.0 {
        return None;
    }
    let d = d2.sqrt();
    Some((q * (1.0 / d), r - d))
}

/// Closest point of the horizontal circle (centre `c`, radius `rc`, height `z`) to `x`.
#[inline]
fn circle_point(x: DVec3, c: [f64; 2], rc: f64, z: f64) -> DVec3 {
    let dx = x.x - c[0];
    let dy = x.y - c[1];
    let rho = (dx * dx + dy * dy).sqrt();
    let (ux, uy) = if rho > 0.0 {
        let inv = 1.0 / rho;
        (dx * inv, dy * inv)
    } else {
        (1.0, 0.0)
    };
    DVec3::new(c[0] + rc * ux, c[1] + rc * uy, z)
}

impl WallShape {
    /// Contact of a sphere (centre `x`, radius `r`) with this shape: (n from wall to grain, δ > 0).
    #[inline]
    pub fn contact(&self, x: DVec3, r: f64) -> Option<(DVec3, f64)> {
        match *self {
            WallShape::Plane { point, normal } => {
                let d = (x - point).dot(normal);
                // Grains far behind the plane (more than one radius) are not pulled back.
                if d < r && d > -r {
                    Some((normal, r - d))
                } else {
                    None
                }
            }
            WallShape::Disc { center, radius } => {
                let dx = x.x - center.x;
                let dy = x.y - center.y;
                if dx * dx + dy * dy <= radius * radius {
                    let d = x.z - center.z;
                    if d.abs() < r {
                        let n = if d >= 0.0 { DVec3::Z } else { DVec3::NEG_Z };
                        Some((n, r - d.abs()))
                    } else {
                        None
                    }
                } else {
                    point_contact(
                        x,
                        r,
                        circle_point(x, [center.x, center.y], radius, center.z),
                    )
                }
            }
            WallShape::Cylinder {
                center_xy,
                radius,
                z_min,
                z_max,
            } => {
                let dx = x.x - center_xy[0];
                let dy = x.y - center_xy[1];
                let rho2 = dx * dx + dy * dy;
                if x.z >= z_min && x.z <= z_max {
                    // Quick reject before the square root.
                    let inner = radius - r;
                    let outer = radius + r;
                    if inner > 0.0 && rho2 <= inner * inner || rho2 >= outer * outer {
                        return None;
                    }
                    let rho = rho2.sqrt();
                    if rho == 0.0 {
                        return None;
                    }
                    let inv = 1.0 / rho;
                    let u = DVec3::new(dx * inv, dy * inv, 0.0);
                    let d = rho - radius; // < 0 inside
                    if d.abs() >= r {
                        None
                    } else if d <= 0.0 {
                        Some((-u, r + d))
                    } else {
                        Some((u, r - d))
                    }
                } else {
                    let z = if x.z > z_max { z_max } else { z_min };
                    if (x.z - z).abs() >= r {
                        return None;
                    }
                    point_contact(x, r, circle_point(x, center_xy, radius, z))
                }
            }
        }
    }

    /// Move by `d`.
    pub fn translate(&mut self, d: DVec3) {
        match self {
            WallShape::Plane { point, .. } => *point += d,
            WallShape::Disc { center, .. } => *center += d,
            WallShape::Cylinder {
                center_xy,
                z_min,
                z_max,
                ..
            } => {
                center_xy[0] += d.x;
                center_xy[1] += d.y;
                *z_min += d.z;
                *z_max += d.z;
            }
        }
    }

    /// Checks finiteness and sizes; normalises a plane's normal.
    pub fn validate(&mut self) -> Result<(), String> {
        match self {
            WallShape::Plane { point, normal } => {
                if !point.is_finite() || !normal.is_finite() || normal.length_squared() == 0.0 {
                    return Err("plane needs a finite point and a non-zero finite normal".into());
                }
                *normal = normal.normalize();
            }
            WallShape::Disc { center, radius } => {
                if !(center.is_finite() && radius.is_finite() && *radius > 0.0) {
                    return Err(format!(
                        "disc needs a finite centre and radius > 0, got {radius}"
                    ));
                }
            }
            WallShape::Cylinder {
                center_xy,
                radius,
                z_min,
                z_max,
            } => {
                if !(center_xy[0].is_finite() && center_xy[1].is_finite()) {
                    return Err("cylinder centre must be finite".into());
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(format!("cylinder radius must be > 0, got {radius}"));
                }
                if !(z_min.is_finite() && z_max.is_finite() && z_max > z_min) {
                    return Err(format!(
                        "cylinder needs z_min < z_max, got {z_min}..{z_max}"
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_face_and_rim() {
        let d = WallShape::Disc {
            center: DVec3::ZERO,
            radius: 0.06,
        };
        let (n, delta) = d.contact(DVec3::new(0.01, 0.0, 0.0019), 0.002).unwrap();
        assert_eq!(n, DVec3::Z);
        assert!((delta - 1e-4).abs() < 1e-15);
        // Beyond the rim, touching the edge from outside and slightly below.
        let x = DVec3::new(0.0615, 0.0, -0.001);
        let (n, delta) = d.contact(x, 0.002).unwrap();
        let q = DVec3::new(0.0015, 0.0, -0.001);
        assert!((n - q.normalize()).length() < 1e-12);
        assert!((delta - (0.002 - q.length())).abs() < 1e-15);
        assert!(d.contact(DVec3::new(0.065, 0.0, 0.0), 0.002).is_none());
    }

    #[test]
    fn cylinder_inner_face_and_bottom_rim() {
        let c = WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: 0.05,
            z_min: 0.0,
            z_max: 0.1,
        };
        let (n, delta) = c.contact(DVec3::new(0.0485, 0.0, 0.05), 0.002).unwrap();
        assert!((n - DVec3::NEG_X).length() < 1e-15);
        assert!((delta - 0.0005).abs() < 1e-12);
        assert!(c.contact(DVec3::new(0.02, 0.0, 0.05), 0.002).is_none());
        // Below the bottom edge, under the rim.
        let (n, _) = c.contact(DVec3::new(0.05, 0.0, -0.001), 0.002).unwrap();
        assert!((n - DVec3::NEG_Z).length() < 1e-12);
    }

    #[test]
    fn plane_any_orientation() {
        let mut p = WallShape::Plane {
            point: DVec3::ZERO,
            normal: DVec3::new(0.0, 0.0, 2.0),
        };
        p.validate().unwrap();
        let (n, delta) = p.contact(DVec3::new(5.0, 5.0, 0.0015), 0.002).unwrap();
        assert_eq!(n, DVec3::Z);
        assert!((delta - 0.0005).abs() < 1e-15);
    }
}
