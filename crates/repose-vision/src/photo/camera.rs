//! The camera of a photographed view: orthographic (the projection of SPEC.md §5) or a pinhole
//! at a finite distance, level or looking down by up to a few degrees.
//!
//! View k at azimuth φ has its image's horizontal axis along right = (cos φ, sin φ, 0), as the
//! silhouette renderer; the camera looks along forward = (−sin φ, cos φ, 0) turned down by the
//! elevation e: dir = forward·cos e − z·sin e, with the image's up axis up = z·cos e + forward·sin e.
//! The aim point T = (0, 0, aim_z) is drawn at image position (aim_col, aim_row); at T's depth
//! the scale is `px_per_mm` for both kinds, so a level orthographic view is the silhouette
//! renderer's layout exactly.
use glam::DVec3;

/// Projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// parallel rays along the viewing direction (the projection of SPEC.md §5)
    Orthographic,
    /// pinhole at this distance (mm) from the aim point
    Perspective {
        /// distance of the pinhole from the aim point, mm
        distance_mm: f64,
    },
}

/// One view's camera, in pixels and millimetres.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// orthographic or pinhole
    pub projection: Projection,
    /// the image's horizontal axis (unit; columns grow along it)
    pub right: DVec3,
    /// the image's up axis (unit; rows grow against it)
    pub up: DVec3,
    /// viewing direction (unit): `forward` turned down by the elevation
    pub dir: DVec3,
    /// horizontal direction towards the backdrop
    pub forward: DVec3,
    /// the aim point, mm
    pub aim: DVec3,
    /// image column where the aim point is drawn
    pub aim_col: f64,
    /// image row where the aim point is drawn
    pub aim_row: f64,
    /// scale at the aim point's depth, px/mm
    pub px_per_mm: f64,
}

impl Camera {
    /// The camera of a view at `azimuth_deg` looking down by `elevation_deg` (both degrees),
    /// aimed at `aim` (mm), which is drawn at image position `aim_px` (column, row).
    pub fn new(
        projection: Projection,
        azimuth_deg: f64,
        elevation_deg: f64,
        aim: DVec3,
        aim_px: (f64, f64),
        px_per_mm: f64,
    ) -> Camera {
        let (sp, cp) = azimuth_deg.to_radians().sin_cos();
        let (se, ce) = elevation_deg.to_radians().sin_cos();
        let right = DVec3::new(cp, sp, 0.0);
        let forward = DVec3::new(-sp, cp, 0.0);
        let dir = forward * ce - DVec3::Z * se;
        let up = DVec3::Z * ce + forward * se;
        Camera {
            projection,
            right,
            up,
            dir,
            forward,
            aim,
            aim_col: aim_px.0,
            aim_row: aim_px.1,
            px_per_mm,
        }
    }

    /// The pinhole (perspective) or None (orthographic).
    pub fn eye(&self) -> Option<DVec3> {
        match self.projection {
            Projection::Orthographic => None,
            Projection::Perspective { distance_mm } => Some(self.aim - self.dir * distance_mm),
        }
    }

    /// Focal length in pixels (perspective) — the scale at the aim point's depth.
    pub fn focal_px(&self) -> Option<f64> {
        match self.projection {
            Projection::Orthographic => None,
            Projection::Perspective { distance_mm } => Some(distance_mm * self.px_per_mm),
        }
    }

    /// The ray through image position (x, y) (pixel-edge coordinates, y down): origin, unit
    /// direction. Orthographic rays start 10 m in front of the image plane.
    pub fn ray(&self, x: f64, y: f64) -> (DVec3, DVec3) {
        let du = (x - self.aim_col) / self.px_per_mm;
        let dv = (self.aim_row - y) / self.px_per_mm;
        match self.eye() {
            None => {
                let p = self.aim + self.right * du + self.up * dv;
                (p - self.dir * 1e4, self.dir)
            }
            Some(eye) => {
                let d = self.aim + self.right * du + self.up * dv - eye;
                (eye, d.normalize())
            }
        }
    }

    /// Image position (x, y) of a world point (None behind a pinhole camera).
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        let q = p - self.aim;
        let (u, v) = (q.dot(self.right), q.dot(self.up));
        let k = match self.projection {
            Projection::Orthographic => 1.0,
            Projection::Perspective { distance_mm } => {
                let depth = distance_mm + q.dot(self.dir);
                if depth <= 1e-9 {
                    return None;
                }
                distance_mm / depth
            }
        };
        Some((
            self.aim_col + u * k * self.px_per_mm,
            self.aim_row - v * k * self.px_per_mm,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_and_projection_agree() {
        for proj in [
            Projection::Orthographic,
            Projection::Perspective { distance_mm: 400.0 },
        ] {
            let c = Camera::new(
                proj,
                33.0,
                7.0,
                DVec3::new(0.0, 0.0, 15.0),
                (700.0, 300.0),
                10.0,
            );
            for &(x, y) in &[(10.0, 20.0), (700.0, 300.0), (1234.5, 678.9)] {
                let (o, d) = c.ray(x, y);
                // a point along the ray projects back to the pixel
                let p = o + d * if c.eye().is_some() { 350.0 } else { 1e4 + 37.0 };
                let (px, py) = c.project(p).unwrap();
                assert!((px - x).abs() < 1e-6 && (py - y).abs() < 1e-6, "{proj:?}");
            }
            // the aim point is drawn where it is asked to be, at the given scale
            let (ax, ay) = c.project(c.aim).unwrap();
            assert!((ax - 700.0).abs() < 1e-9 && (ay - 300.0).abs() < 1e-9);
            let (bx, _) = c.project(c.aim + c.right * 10.0).unwrap();
            assert!((bx - 800.0).abs() < 1e-9);
        }
    }

    #[test]
    fn level_orthographic_view_maps_like_the_silhouette_renderer() {
        // column = centre + (p·e)·s, row = base − z·s
        let c = Camera::new(
            Projection::Orthographic,
            22.5,
            0.0,
            DVec3::ZERO,
            (700.0, 500.0),
            10.0,
        );
        let p = DVec3::new(12.0, -7.0, 25.0);
        let (sn, cs) = 22.5f64.to_radians().sin_cos();
        let (x, y) = c.project(p).unwrap();
        assert!((x - (700.0 + (12.0 * cs - 7.0 * sn) * 10.0)).abs() < 1e-9);
        assert!((y - (500.0 - 250.0)).abs() < 1e-9);
    }
}
