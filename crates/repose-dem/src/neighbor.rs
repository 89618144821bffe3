//! Neighbour search: a uniform cell grid, spatial sort and half Verlet list.
//!
//! The grid covers the bounding box of the particles; coordinates outside it are clamped into the
//! border cells. Clamping is monotone and non-expansive per axis, so two particles closer than a
//! cell size still land in the same or adjacent cells: far-flung grains cost time, never contacts.

use glam::DVec3;
use rayon::prelude::*;

/// A uniform grid of cubic cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    origin: DVec3,
    inv_cell: f64,
    dims: [usize; 3],
}

impl Grid {
    /// A grid of cells of size `cell` over the bounding box of `x`, with at most about 4·N + 4096
    /// cells (a longer axis is shortened around the mean position; outliers are clamped).
    pub fn fit(x: &[DVec3], cell: f64) -> Grid {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        let mut mean = DVec3::ZERO;
        for p in x {
            lo = lo.min(*p);
            hi = hi.max(*p);
            mean += *p;
        }
        if x.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        } else {
            mean /= x.len() as f64;
        }
        let ext = hi - lo;
        let mut dims = [0usize; 3];
        let mut origin = lo.to_array();
        for a in 0..3 {
            dims[a] = ((ext[a] / cell).floor() as usize)
                .saturating_add(1)
                .min(1 << 20);
        }
        let limit = 4 * x.len() + 4096;
        while dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]) > limit {
            let a = (0..3).max_by_key(|&a| dims[a]).unwrap_or(0);
            dims[a] = (dims[a] / 2).max(1);
            origin[a] = mean[a] - 0.5 * dims[a] as f64 * cell;
        }
        Grid {
            origin: DVec3::from_array(origin),
            inv_cell: 1.0 / cell,
            dims,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Always false: a grid has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Cells per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Corner of cell (0, 0, 0), m.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// 1 / cell size, 1/m.
    pub fn inv_cell(&self) -> f64 {
        self.inv_cell
    }

    /// Clamped integer cell coordinates of `p`.
    #[inline]
    pub fn coords(&self, p: DVec3) -> [usize; 3] {
        let q = (p - self.origin) * self.inv_cell;
        let c = |v: f64, d: usize| -> usize {
            if v.is_nan() || v <= 0.0 {
                0
            } else {
                (v as usize).min(d - 1)
            }
        };
        [
            c(q.x, self.dims[0]),
            c(q.y, self.dims[1]),
            c(q.z, self.dims[2]),
        ]
    }

    /// Linear index of cell coordinates (x fastest).
    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
}

/// Permutation sorting particles by (cell index, id): new position k holds old index `perm[k]`.
pub fn spatial_order(x: &[DVec3], id: &[u64], grid: &Grid) -> Vec<u32> {
    let mut keys: Vec<(u64, u64, u32)> = x
        .par_iter()
        .zip(id)
        .enumerate()
        .map(|(k, (p, &i))| (grid.index(grid.coords(*p)) as u64, i, k as u32))
        .collect();
    keys.par_sort_unstable();
    keys.into_iter().map(|(_, _, k)| k).collect()
}

/// Start offsets of each cell in a cell-sorted particle array (`len = cells + 1`).
pub fn cell_starts(x: &[DVec3], grid: &Grid) -> Vec<u32> {
    let cells = x.iter().map(|p| grid.index(grid.coords(*p)));
    starts_of_cells(cells, grid.len())
}

/// Start offsets of each of `n_cells` cells (`len = n_cells + 1`) from the particles' cell
/// indices, in the particles' (cell-sorted) order.
pub fn starts_of_cells(cells: impl Iterator<Item = usize>, n_cells: usize) -> Vec<u32> {
    let mut start = vec![0u32; n_cells + 1];
    for c in cells {
        start[c + 1] += 1;
    }
    for c in 0..n_cells {
        start[c + 1] += start[c];
    }
    start
}

/// Half neighbour list of cell-sorted particles: all pairs (i, j), i < j, with
/// |xᵢ − xⱼ| < rᵢ + rⱼ + skin, sorted by (i, j). The cell size of `grid` must be at least
/// max diameter + skin.
pub fn half_list(x: &[DVec3], r: &[f64], skin: f64, grid: &Grid, starts: &[u32]) -> Vec<[u32; 2]> {
    const CHUNK: usize = 512;
    let n = x.len();
    let d = grid.dims();
    let chunks: Vec<Vec<[u32; 2]>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::with_capacity(8 * CHUNK);
            // candidates are appended without a branch (the hit pattern is random) and the
            // hits flushed to `out` when a row could overflow the buffer
            let mut buf = [0u32; 128];
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let mut m = 0;
                let xi = x[i];
                let ri = r[i] + skin;
                let ci = grid.coords(xi);
                // rows in increasing (z, y) are increasing, disjoint index ranges of the
                // cell-sorted array, so each particle's partners come out in ascending order;
                // the rows before i's own, (z, y) < (ci_z, ci_y), hold only indices below i's
                // cell, hence no partner j > i: they are not scanned
                for z in ci[2]..=(ci[2] + 1).min(d[2] - 1) {
                    let y0 = if z == ci[2] {
                        ci[1]
                    } else {
                        ci[1].saturating_sub(1)
                    };
                    for y in y0..=(ci[1] + 1).min(d[1] - 1) {
                        let x0 = ci[0].saturating_sub(1);
                        let x1 = (ci[0] + 1).min(d[0] - 1);
                        // Cells x0..=x1 of one row are contiguous in the sorted array.
                        let a = starts[grid.index([x0, y, z])] as usize;
                        let b = starts[grid.index([x1, y, z]) + 1] as usize;
                        let lo = a.max(i + 1);
                        if lo < b {
                            if m + (b - lo) > buf.len() {
                                out.extend(buf[..m].iter().map(|&j| [i as u32, j]));
                                m = 0;
                            }
                            for (j, (xj, rj)) in (lo..).zip(x[lo..b].iter().zip(&r[lo..b])) {
                                let cut = ri + rj;
                                let hit = (*xj - xi).length_squared() < cut * cut;
                                if m < buf.len() {
                                    buf[m] = j as u32;
                                    m += usize::from(hit);
                                } else if hit {
                                    // a row longer than the buffer (grains clamped together)
                                    out.extend(buf[..m].iter().map(|&j| [i as u32, j]));
                                    buf[0] = j as u32;
                                    m = 1;
                                }
                            }
                        }
                    }
                }
                out.extend(buf[..m].iter().map(|&j| [i as u32, j]));
            }
            out
        })
        .collect();
    chunks.concat()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn half_list_equals_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 600;
        let mut x: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.05)
            .collect();
        // one far outlier exercises clamping
        x[7] = DVec3::new(40.0, -3.0, 0.01);
        let r: Vec<f64> = (0..n).map(|_| rng.gen_range(0.001..0.003)).collect();
        let skin = 0.0005;
        let cell = 2.0 * 0.003 + skin;
        let id: Vec<u64> = (0..n as u64).collect();
        let grid = Grid::fit(&x, cell);
        let perm = spatial_order(&x, &id, &grid);
        let xs: Vec<DVec3> = perm.iter().map(|&k| x[k as usize]).collect();
        let rs: Vec<f64> = perm.iter().map(|&k| r[k as usize]).collect();
        let starts = cell_starts(&xs, &grid);
        let pairs = half_list(&xs, &rs, skin, &grid, &starts);
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let c = rs[i] + rs[j] + skin;
                if (xs[i] - xs[j]).length_squared() < c * c {
                    brute.push([i as u32, j as u32]);
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(pairs, brute);
    }
}
