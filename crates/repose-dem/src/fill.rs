//! Random non-overlapping fill of the cylinder (SPEC §4 step 1), like LIGGGHTS `insert/pack`:
//! grains are poured as a loose random column inside the cylinder, above the plate, and then
//! settle under gravity (the settling itself is a phase of [`crate::scenario`]).
//!
//! Placement is random sequential addition with a cell grid for the overlap test, largest grains
//! first; the column grows upward whenever a grain finds no free spot, so any count fits.
use crate::psd::SizeDistribution;
use glam::DVec3;
use rand::Rng;

/// How many grains to draw: a count, or enough grains to fill a volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Amount {
    /// Exactly this many grains.
    Count(usize),
    /// Grains are drawn until their total volume reaches this (m³).
    SolidVolume(f64),
}

/// Draws grain diameters (m) from `psd`, in drawing order.
pub fn draw_diameters<R: Rng + ?Sized>(
    psd: &SizeDistribution,
    amount: Amount,
    rng: &mut R,
) -> Vec<f64> {
    match amount {
        Amount::Count(n) => (0..n).map(|_| psd.sample(rng)).collect(),
        Amount::SolidVolume(v) => {
            let mut out = Vec::new();
            let mut total = 0.0;
            while total < v {
                let d = psd.sample(rng);
                total += std::f64::consts::PI / 6.0 * d * d * d;
                out.push(d);
            }
            out
        }
    }
}

/// Grain volume that fills a cylinder of `radius` to `height` at `solid_fraction` (m³).
pub fn solid_volume(radius: f64, height: f64, solid_fraction: f64) -> f64 {
    std::f64::consts::PI * radius * radius * height * solid_fraction
}

/// Parameters of the poured column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Column {
    /// Inner radius of the cylinder, m (axis at x = y = 0).
    pub radius: f64,
    /// Bottom of the column (the plate top), m.
    pub z0: f64,
    /// Solid fraction of the loose column (e.g. 0.3); sets its starting height.
    pub solid_fraction: f64,
    /// Gap kept between grains and to the wall, as a fraction of the grain radius (e.g. 0.01).
    pub gap: f64,
}

/// A placed grain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// Centre, m.
    pub x: DVec3,
    /// Radius, m.
    pub r: f64,
}

/// Uniform cell grid over the column cross-section, growing upward. Every grain is registered in
/// all the cells its bounding box touches, so small cells work with wide size distributions.
struct Grid {
    cell: f64,
    origin: [f64; 2],
    z0: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl Grid {
    fn new(radius: f64, z0: f64, cell: f64) -> Grid {
        let n = ((2.0 * radius) / cell).ceil().max(1.0) as usize;
        Grid {
            cell,
            origin: [-radius, -radius],
            z0,
            nx: n,
            ny: n,
            cells: Vec::new(),
        }
    }

    /// Index range (inclusive) of the cells covering [lo, hi] along one axis.
    fn span(&self, lo: f64, hi: f64, origin: f64, n: usize) -> (usize, usize) {
        let a = ((lo - origin) / self.cell).floor().max(0.0) as usize;
        let b = ((hi - origin) / self.cell).floor().max(0.0) as usize;
        (a.min(n - 1), b.min(n - 1))
    }

    /// The (x, y, z) cell ranges touched by the box of half-width `h` around `x`.
    fn boxed(&self, x: DVec3, h: f64) -> [(usize, usize); 3] {
        let layers = usize::MAX / 2;
        [
            self.span(x.x - h, x.x + h, self.origin[0], self.nx),
            self.span(x.y - h, x.y + h, self.origin[1], self.ny),
            self.span(x.z - h, x.z + h, self.z0, layers),
        ]
    }

    fn insert(&mut self, x: DVec3, r: f64, k: u32) {
        let [(x0, x1), (y0, y1), (z0, z1)] = self.boxed(x, r);
        let need = (z1 + 1) * self.nx * self.ny;
        if self.cells.len() < need {
            self.cells.resize_with(need, Vec::new);
        }
        for z in z0..=z1 {
            for y in y0..=y1 {
                for xx in x0..=x1 {
                    self.cells[(z * self.ny + y) * self.nx + xx].push(k);
                }
            }
        }
    }

    /// True when a sphere (x, r) keeps `gap` from every placed grain.
    fn is_free(&self, x: DVec3, r: f64, gap: f64, placed: &[Placed]) -> bool {
        let [(x0, x1), (y0, y1), (z0, z1)] = self.boxed(x, r + gap);
        let layers = self.cells.len() / (self.nx * self.ny);
        for z in z0..=z1.min(layers.saturating_sub(1)) {
            if z >= layers {
                break;
            }
            for y in y0..=y1 {
                for xx in x0..=x1 {
                    for &k in &self.cells[(z * self.ny + y) * self.nx + xx] {
                        let p = &placed[k as usize];
                        let min = p.r + r + gap;
                        if (p.x - x).length_squared() < min * min {
                            return false;
                        }
                    }
                }
            }
        }
        true
    }
}

/// Places spheres of the given diameters at random, without overlap, inside the column.
/// Returns them in placement order (largest first). Deterministic for a given `rng` state.
pub fn place<R: Rng + ?Sized>(diameters: &[f64], column: &Column, rng: &mut R) -> Vec<Placed> {
    if diameters.is_empty() {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..diameters.len()).collect();
    order.sort_by(|&a, &b| diameters[b].total_cmp(&diameters[a]));
    let r_max = 0.5 * diameters[order[0]];
    let r_min = 0.5 * diameters[order[order.len() - 1]];
    let volume: f64 = diameters
        .iter()
        .map(|d| std::f64::consts::PI / 6.0 * d * d * d)
        .sum();
    let area = std::f64::consts::PI * column.radius * column.radius;
    let mut height = (volume / (column.solid_fraction * area)).max(2.0 * r_max);
    let mut grid = Grid::new(column.radius, column.z0, (4.0 * r_min).max(0.5 * r_max));
    let mut placed: Vec<Placed> = Vec::with_capacity(diameters.len());
    const ATTEMPTS: usize = 200;
    for &i in &order {
        let r = 0.5 * diameters[i];
        let gap = column.gap * r;
        let reach = column.radius - r - gap;
        loop {
            let mut found = None;
            for _ in 0..ATTEMPTS {
                let x = random_point_in_disc(reach.max(0.0), rng);
                let z =
                    column.z0 + r + gap + (height - 2.0 * (r + gap)).max(0.0) * rng.gen::<f64>();
                let c = DVec3::new(x[0], x[1], z);
                if grid.is_free(c, r, gap, &placed) {
                    found = Some(c);
                    break;
                }
            }
            match found {
                Some(c) => {
                    grid.insert(c, r, placed.len() as u32);
                    placed.push(Placed { x: c, r });
                    break;
                }
                None => height *= 1.05,
            }
        }
    }
    placed
}

/// A uniform random point in the disc of radius `rho` around the axis.
fn random_point_in_disc<R: Rng + ?Sized>(rho: f64, rng: &mut R) -> [f64; 2] {
    loop {
        let x = (2.0 * rng.gen::<f64>() - 1.0) * rho;
        let y = (2.0 * rng.gen::<f64>() - 1.0) * rho;
        if x * x + y * y <= rho * rho {
            return [x, y];
        }
    }
}

/// Height of a settled bed: the `q`-quantile (0..=1) of the grain tops z + r (m); `None` if empty.
/// q = 1 gives the highest grain top; 0.99 is robust against a few grains resting on top.
pub fn bed_height(tops: &[f64], q: f64) -> Option<f64> {
    if tops.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = tops.to_vec();
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    Some(v[k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn column() -> Column {
        Column {
            radius: 0.02,
            z0: 0.0,
            solid_fraction: 0.3,
            gap: 0.01,
        }
    }

    fn assert_no_overlap_and_inside(p: &[Placed], col: &Column) {
        for (i, a) in p.iter().enumerate() {
            let rho = (a.x.x * a.x.x + a.x.y * a.x.y).sqrt();
            assert!(
                rho + a.r <= col.radius,
                "grain {i} sticks out of the cylinder"
            );
            assert!(a.x.z - a.r >= col.z0, "grain {i} is below the plate");
            for b in &p[i + 1..] {
                assert!((a.x - b.x).length() >= a.r + b.r, "overlap");
            }
        }
    }

    #[test]
    fn placement_is_non_overlapping_and_inside_for_mixed_sizes() {
        let psd = SizeDistribution::Uniform {
            d_min: 0.001,
            d_max: 0.005,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let d = draw_diameters(&psd, Amount::Count(1500), &mut rng);
        let p = place(&d, &column(), &mut rng);
        assert_eq!(p.len(), 1500);
        assert_no_overlap_and_inside(&p, &column());
    }

    #[test]
    fn wide_size_ratio_sieve_placement_is_non_overlapping() {
        let psd = SizeDistribution::Sieve {
            basis: crate::psd::Basis::Number,
            sizes: vec![0.001, 0.002, 0.008, 0.013],
            fractions: vec![0.8, 0.15, 0.05],
        };
        let col = Column {
            radius: 0.05,
            ..column()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let d = draw_diameters(&psd, Amount::Count(3000), &mut rng);
        let p = place(&d, &col, &mut rng);
        assert_eq!(p.len(), 3000);
        assert_no_overlap_and_inside(&p, &col);
    }

    #[test]
    fn dense_request_grows_the_column_instead_of_failing() {
        let col = Column {
            solid_fraction: 0.55,
            ..column()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let d = vec![0.004; 400];
        let p = place(&d, &col, &mut rng);
        assert_eq!(p.len(), 400);
        assert_no_overlap_and_inside(&p, &col);
    }

    #[test]
    fn placement_is_deterministic_for_a_seed() {
        let d = vec![0.003; 300];
        let a = place(&d, &column(), &mut ChaCha8Rng::seed_from_u64(1));
        let b = place(&d, &column(), &mut ChaCha8Rng::seed_from_u64(1));
        let c = place(&d, &column(), &mut ChaCha8Rng::seed_from_u64(2));
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn volume_amount_reaches_the_target_volume() {
        let psd = SizeDistribution::Constant { d: 0.002 };
        let v1 = std::f64::consts::PI / 6.0 * 8e-9;
        let d = draw_diameters(
            &psd,
            Amount::SolidVolume(100.5 * v1),
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(d.len(), 101);
    }

    #[test]
    fn bed_height_quantiles() {
        let tops: Vec<f64> = (0..101).map(|i| i as f64).collect();
        assert_eq!(bed_height(&tops, 1.0), Some(100.0));
        assert_eq!(bed_height(&tops, 0.99), Some(99.0));
        assert_eq!(bed_height(&[], 0.5), None);
    }
}
