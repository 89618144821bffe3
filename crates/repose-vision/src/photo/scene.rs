//! The photographed scene: the grains (spheres) in a uniform 3-D grid, the plate (a cylinder
//! slab whose top is z = 0), the pedestal under it, the table top and the backdrop wall, with
//! the nearest-hit and the any-hit (shadow) ray queries of a small ray tracer.
//!
//! Units: millimetres, z up, plate centred on the axis x = y = 0. The backdrop is a vertical
//! plane behind the heap as seen from the camera; it turns with the view, as the wall of a lab
//! does when the plate is turned in front of a fixed camera.
use glam::DVec3;

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// grain `index`
    Grain(u32),
    /// the plate's upper face
    PlateTop,
    /// the plate's cylindrical side (the "slab" seen from the front)
    PlateSide,
    /// the pedestal under the plate
    Pedestal,
    /// the table top
    Table,
    /// the wall or light panel behind the heap
    Backdrop,
    /// nothing (the ray leaves the scene)
    Sky,
}

impl Surface {
    /// A small class number: pixels whose neighbours differ in class are anti-aliased.
    pub fn class(self) -> u8 {
        match self {
            Surface::Grain(_) => 1,
            Surface::PlateTop => 2,
            Surface::PlateSide => 3,
            Surface::Pedestal => 4,
            Surface::Table => 5,
            Surface::Backdrop => 6,
            Surface::Sky => 7,
        }
    }
}

/// A ray hit: distance along the (unit) ray, point, outward normal, surface.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// distance along the ray, mm
    pub t: f64,
    /// the point hit, mm
    pub p: DVec3,
    /// outward unit normal at `p`
    pub n: DVec3,
    /// what was hit
    pub surface: Surface,
}

/// The fixed parts of the set-up, mm.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// plate radius, mm
    pub plate_radius: f64,
    /// thickness of the plate slab below its top (z = 0), mm
    pub plate_thickness: f64,
    /// pedestal radius (narrower than the plate)
    pub pedestal_radius: f64,
    /// the table top, below the plate slab
    pub table_z: f64,
    /// distance of the backdrop behind the axis, along the viewing direction
    pub backdrop_distance: f64,
}

/// Uniform grid of sphere indices (CSR) over the spheres' bounding box.
struct Grid {
    lo: DVec3,
    hi: DVec3,
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn new(c: &[DVec3], r: &[f64]) -> Grid {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for (p, &ri) in c.iter().zip(r) {
            lo = lo.min(*p - DVec3::splat(ri));
            hi = hi.max(*p + DVec3::splat(ri));
        }
        if c.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ONE;
        }
        let mean_r = r.iter().sum::<f64>() / r.len().max(1) as f64;
        let ext = hi - lo;
        // about two cells per grain diameter, at most ~4 M cells
        let mut cell = (1.0 * mean_r).max(1e-3);
        while (ext.x / cell + 1.0) * (ext.y / cell + 1.0) * (ext.z / cell + 1.0) > 4e6 {
            cell *= 1.5;
        }
        let dims = [
            ((ext.x / cell).ceil() as usize).max(1),
            ((ext.y / cell).ceil() as usize).max(1),
            ((ext.z / cell).ceil() as usize).max(1),
        ];
        let n = dims[0] * dims[1] * dims[2];
        let range = |p: DVec3, ri: f64| {
            let a = ((p - DVec3::splat(ri) - lo) / cell).floor();
            let b = ((p + DVec3::splat(ri) - lo) / cell).floor();
            let cl = |v: f64, d: usize| (v.max(0.0) as usize).min(d - 1);
            (
                [cl(a.x, dims[0]), cl(a.y, dims[1]), cl(a.z, dims[2])],
                [cl(b.x, dims[0]), cl(b.y, dims[1]), cl(b.z, dims[2])],
            )
        };
        let mut count = vec![0u32; n + 1];
        let each = |f: &mut dyn FnMut(usize, usize)| {
            for (i, (p, &ri)) in c.iter().zip(r).enumerate() {
                let (a, b) = range(*p, ri);
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        for x in a[0]..=b[0] {
                            f(i, (z * dims[1] + y) * dims[0] + x);
                        }
                    }
                }
            }
        };
        each(&mut |_, k| count[k + 1] += 1);
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[n] as usize];
        each(&mut |i, k| {
            items[fill[k] as usize] = i as u32;
            fill[k] += 1;
        });
        Grid {
            lo,
            hi,
            cell,
            dims,
            start: count,
            items,
        }
    }
}

/// The scene: grains and stage.
pub struct Scene {
    centers: Vec<DVec3>,
    radii: Vec<f64>,
    grid: Grid,
    /// plate, pedestal, table and backdrop
    pub stage: Stage,
}

const EPS: f64 = 1e-6;

impl Scene {
    /// Grains given as centres and radii in mm.
    pub fn new(centers: Vec<DVec3>, radii: Vec<f64>, stage: Stage) -> Scene {
        let grid = Grid::new(&centers, &radii);
        Scene {
            centers,
            radii,
            grid,
            stage,
        }
    }

    /// Centre and radius of grain `i`.
    pub fn grain(&self, i: u32) -> (DVec3, f64) {
        (self.centers[i as usize], self.radii[i as usize])
    }

    /// Number of grains.
    pub fn grains(&self) -> usize {
        self.centers.len()
    }

    /// Nearest hit along the ray `o + t d` (d unit) for t in (0, t_max), seen from a camera
    /// looking along `forward` (which sets the backdrop plane).
    pub fn intersect(&self, o: DVec3, d: DVec3, forward: DVec3, t_max: f64) -> Hit {
        let mut best = Hit {
            t: t_max,
            p: o + d * t_max,
            n: -d,
            surface: Surface::Sky,
        };
        if let Some((t, i)) = self.grains_hit(o, d, best.t, false) {
            let p = o + d * t;
            best = Hit {
                t,
                p,
                n: (p - self.centers[i as usize]) / self.radii[i as usize],
                surface: Surface::Grain(i),
            };
        }
        self.stage_hit(o, d, forward, &mut best);
        best
    }

    /// Whether anything blocks the ray `o + t d` for t in (0, t_max) (backdrop excluded: it is
    /// behind everything a light can shine on).
    pub fn occluded(&self, o: DVec3, d: DVec3, t_max: f64) -> bool {
        if self.grains_hit(o, d, t_max, true).is_some() {
            return true;
        }
        let mut h = Hit {
            t: t_max,
            p: o,
            n: d,
            surface: Surface::Sky,
        };
        // a forward direction that puts the backdrop at infinity
        self.solids_hit(o, d, &mut h);
        h.surface != Surface::Sky
    }

    /// Grain hit by 3-D DDA through the grid (`any`: stop at the first hit).
    fn grains_hit(&self, o: DVec3, d: DVec3, t_max: f64, any: bool) -> Option<(f64, u32)> {
        let g = &self.grid;
        if self.centers.is_empty() {
            return None;
        }
        // clip to the grid's box
        let inv = DVec3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let t0 = (g.lo - o) * inv;
        let t1 = (g.hi - o) * inv;
        let tmin = t0.min(t1);
        let tmaxv = t0.max(t1);
        let t_enter = tmin.x.max(tmin.y).max(tmin.z).max(0.0);
        let t_exit = tmaxv.x.min(tmaxv.y).min(tmaxv.z).min(t_max);
        if !(t_enter <= t_exit) {
            return None;
        }
        let p = o + d * t_enter;
        let mut idx = [0i64; 3];
        let mut step = [0i64; 3];
        let mut t_next = [f64::INFINITY; 3];
        let mut t_delta = [f64::INFINITY; 3];
        let (pa, da, la) = (p.to_array(), d.to_array(), g.lo.to_array());
        for a in 0..3 {
            let c = ((pa[a] - la[a]) / g.cell).floor() as i64;
            idx[a] = c.clamp(0, g.dims[a] as i64 - 1);
            if da[a] > 0.0 {
                step[a] = 1;
                t_next[a] = t_enter + ((la[a] + (idx[a] + 1) as f64 * g.cell) - pa[a]) / da[a];
                t_delta[a] = g.cell / da[a];
            } else if da[a] < 0.0 {
                step[a] = -1;
                t_next[a] = t_enter + ((la[a] + idx[a] as f64 * g.cell) - pa[a]) / da[a];
                t_delta[a] = -g.cell / da[a];
            }
        }
        let mut best: Option<(f64, u32)> = None;
        let mut best_t = t_max;
        loop {
            let k = ((idx[2] as usize * g.dims[1]) + idx[1] as usize) * g.dims[0] + idx[0] as usize;
            for &i in &g.items[g.start[k] as usize..g.start[k + 1] as usize] {
                if let Some(t) = ray_sphere(o, d, self.centers[i as usize], self.radii[i as usize])
                {
                    if t < best_t {
                        best_t = t;
                        best = Some((t, i));
                        if any {
                            return best;
                        }
                    }
                }
            }
            let a = if t_next[0] < t_next[1] {
                if t_next[0] < t_next[2] {
                    0
                } else {
                    2
                }
            } else if t_next[1] < t_next[2] {
                1
            } else {
                2
            };
            // a hit inside the cells visited so far is the nearest
            if best_t <= t_next[a] || t_next[a] > t_exit {
                return best;
            }
            idx[a] += step[a];
            if idx[a] < 0 || idx[a] >= g.dims[a] as i64 {
                return best;
            }
            t_next[a] += t_delta[a];
        }
    }

    /// Plate, pedestal and table (no backdrop).
    fn solids_hit(&self, o: DVec3, d: DVec3, best: &mut Hit) {
        let s = &self.stage;
        // plate top disc
        if let Some(t) = plane_z(o, d, 0.0) {
            let p = o + d * t;
            if t < best.t && p.x * p.x + p.y * p.y <= s.plate_radius * s.plate_radius {
                *best = Hit {
                    t,
                    p,
                    n: DVec3::Z,
                    surface: Surface::PlateTop,
                };
            }
        }
        cylinder_side(
            o,
            d,
            s.plate_radius,
            -s.plate_thickness,
            0.0,
            Surface::PlateSide,
            best,
        );
        cylinder_side(
            o,
            d,
            s.pedestal_radius,
            s.table_z,
            -s.plate_thickness,
            Surface::Pedestal,
            best,
        );
        if let Some(t) = plane_z(o, d, s.table_z) {
            if t < best.t {
                *best = Hit {
                    t,
                    p: o + d * t,
                    n: DVec3::Z,
                    surface: Surface::Table,
                };
            }
        }
    }

    fn stage_hit(&self, o: DVec3, d: DVec3, forward: DVec3, best: &mut Hit) {
        self.solids_hit(o, d, best);
        // backdrop: the plane p·forward = backdrop_distance, facing the camera
        let dn = d.dot(forward);
        if dn > EPS {
            let t = (self.stage.backdrop_distance - o.dot(forward)) / dn;
            if t > EPS && t < best.t {
                let p = o + d * t;
                if p.z >= self.stage.table_z {
                    *best = Hit {
                        t,
                        p,
                        n: -forward,
                        surface: Surface::Backdrop,
                    };
                }
            }
        }
    }
}

/// Nearest positive hit of a ray with a sphere.
#[inline]
fn ray_sphere(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<f64> {
    let oc = o - c;
    let b = oc.dot(d);
    let cc = oc.length_squared() - r * r;
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t = -b - s;
    if t > EPS {
        return Some(t);
    }
    let t = -b + s;
    (t > EPS && cc > 0.0).then_some(t)
}

fn plane_z(o: DVec3, d: DVec3, z: f64) -> Option<f64> {
    if d.z.abs() < 1e-12 {
        return None;
    }
    let t = (z - o.z) / d.z;
    (t > EPS).then_some(t)
}

/// The outside of a vertical cylinder of radius r about the z axis between z0 and z1.
fn cylinder_side(o: DVec3, d: DVec3, r: f64, z0: f64, z1: f64, surface: Surface, best: &mut Hit) {
    let a = d.x * d.x + d.y * d.y;
    if a < 1e-14 {
        return;
    }
    let b = o.x * d.x + o.y * d.y;
    let c = o.x * o.x + o.y * o.y - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return;
    }
    let t = (-b - disc.sqrt()) / a;
    if t > EPS && t < best.t {
        let p = o + d * t;
        if p.z >= z0 && p.z <= z1 {
            *best = Hit {
                t,
                p,
                n: DVec3::new(p.x / r, p.y / r, 0.0),
                surface,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage() -> Stage {
        Stage {
            plate_radius: 60.0,
            plate_thickness: 8.0,
            pedestal_radius: 30.0,
            table_z: -50.0,
            backdrop_distance: 150.0,
        }
    }

    #[test]
    fn grid_finds_the_nearest_of_many_spheres_as_brute_force_does() {
        let mut c = Vec::new();
        let mut r = Vec::new();
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..800 {
            c.push(DVec3::new(
                rnd() * 80.0 - 40.0,
                rnd() * 80.0 - 40.0,
                rnd() * 30.0,
            ));
            r.push(1.0 + 2.0 * rnd());
        }
        let scene = Scene::new(c.clone(), r.clone(), stage());
        for k in 0..400 {
            let o = DVec3::new(rnd() * 100.0 - 50.0, -200.0, rnd() * 40.0 - 5.0);
            let d = (DVec3::new(rnd() * 60.0 - 30.0, 200.0, rnd() * 20.0 - 10.0)).normalize();
            let brute = c
                .iter()
                .zip(&r)
                .enumerate()
                .filter_map(|(i, (cc, rr))| ray_sphere(o, d, *cc, *rr).map(|t| (t, i as u32)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = scene.grains_hit(o, d, 1e9, false);
            assert_eq!(got.map(|g| g.1), brute.map(|b| b.1), "ray {k}");
            assert_eq!(scene.grains_hit(o, d, 1e9, true).is_some(), brute.is_some());
        }
    }

    #[test]
    fn stage_surfaces_are_where_they_should_be() {
        let scene = Scene::new(vec![], vec![], stage());
        let f = DVec3::Y;
        // level ray at z = -4 hits the plate side at y = -60
        let h = scene.intersect(DVec3::new(0.0, -500.0, -4.0), f, f, 1e9);
        assert_eq!(h.surface, Surface::PlateSide);
        assert!((h.p.y + 60.0).abs() < 1e-9);
        // above the plate: the backdrop at y = 150
        let h = scene.intersect(DVec3::new(0.0, -500.0, 10.0), f, f, 1e9);
        assert_eq!(h.surface, Surface::Backdrop);
        assert!((h.p.y - 150.0).abs() < 1e-9);
        // looking down onto the plate centre: the top face
        let d = DVec3::new(0.0, 1.0, -1.0).normalize();
        let h = scene.intersect(DVec3::new(0.0, -100.0, 100.0), d, f, 1e9);
        assert_eq!(h.surface, Surface::PlateTop);
        // under the plate, beside the pedestal: the table
        let h = scene.intersect(DVec3::new(62.0, -100.0, 60.0), d, f, 1e9);
        assert_eq!(h.surface, Surface::Table);
    }
}
