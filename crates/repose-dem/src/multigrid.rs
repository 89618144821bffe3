//! Multi-level neighbour search for wide size distributions (Ogarko & Luding 2012, "A fast
//! multilevel algorithm for contact detection of arbitrarily polydisperse objects").
//!
//! One grid of cells `d_max + skin` is hopeless at a 13:1 size ratio: a cell then holds
//! thousands of the smallest grains. Here grains are split into levels by size. Level cell sizes
//! double from the finest up to exactly `2 r_max + skin`, and each grain lives in the finest
//! level whose cell is at least its own `2 r + skin`. Every level has its own [`LevelGrid`],
//! fitted on the grains of that level exactly as `neighbor::Grid::fit` fits one (so its cell
//! count is capped at about 4·N_level + 4096, and far-flung grains are clamped into the border
//! cells).
//!
//! **Search.** A grain looks for partners in its own level with higher indices, and a grain of a
//! coarse level also in every finer level (all indices), within the reach
//! `h = r_i + r_max(searched level) + skin`. A same-level pair is thus found once, by its lower
//! index, and a cross-level pair once, by its larger grain (coarse levels hold few grains, so
//! this scans far fewer cell rows than the converse). Only the cells that meet the ball of
//! radius h are scanned: per (y, z) row, the distance to the row bounds the x range. Border
//! cells count as reaching to infinity, because clamped grains live there. The test in cell
//! units carries a slack well above the rounding error, so the search is exact whatever the
//! grid; the cell sizes only decide the speed. (Grid cells of half the level cell scan half the
//! candidates but 2.5× the rows, and measured slower on the coke fill, so a level's grid cell is
//! its level cell.)
//!
//! **Order.** [`MultiGrid::spatial_order`] sorts by (level, cell of that level, id). Each level
//! is then one contiguous run of the particle array, cell-sorted inside, so a cell row is one
//! contiguous slice (as in `neighbor.rs`), and every cross-level pair (small, large) has its
//! small grain first. The cross-level pairs (a small share) are sorted, then each searcher's row
//! is completed from them, so the list comes out sorted by (i, j) without a global sort.
//! With one level the key is the single grid's cell index: the permutation and the pair list are
//! exactly those of `neighbor::{Grid::fit, spatial_order, half_list}`.
//!
//! [`MultiGrid::half_list`] also accepts particles in any other order (it bins them itself), so a
//! stale order costs time, never contacts.

use crate::neighbor::{self, Grid};
use glam::DVec3;
use rayon::prelude::*;

/// At most this many levels (a size ratio of 2³¹ is far beyond any powder).
const MAX_LEVELS: usize = 32;

/// Searchers per parallel work item of [`MultiGrid::half_list`].
const CHUNK: usize = 512;

/// Cell sizes of the levels, finest first: `top` halved while the half still holds a grain of
/// the smallest size (`2 r_min + skin = min_cell`), at most 32 of them.
pub fn level_cells(top: f64, min_cell: f64) -> Vec<f64> {
    let mut levels = 1;
    let mut c = top;
    while levels < MAX_LEVELS && c * 0.5 >= min_cell {
        c *= 0.5;
        levels += 1;
    }
    (0..levels)
        .map(|l| top / (1u64 << (levels - 1 - l)) as f64)
        .collect()
}

/// The finest level of `cells` whose cell holds a grain of radius `r` (`cell ≥ 2 r + skin`);
/// the coarsest one if none does (a grain larger than at fit time, or a NaN radius).
#[inline]
pub fn level_for(cells: &[f64], r: f64, skin: f64) -> usize {
    let need = 2.0 * r + skin;
    cells
        .iter()
        .position(|&c| c >= need)
        .unwrap_or(cells.len() - 1)
}

/// The radius test of a pair (lo, hi), lo < hi, written exactly as `neighbor::half_list` writes
/// it, so both searches agree bit for bit: `|x_hi − x_lo| < (r_lo + skin) + r_hi`.
#[inline]
pub fn within(x_lo: DVec3, r_lo: f64, x_hi: DVec3, r_hi: f64, skin: f64) -> bool {
    let cut = (r_lo + skin) + r_hi;
    (x_hi - x_lo).length_squared() < cut * cut
}

/// Clamped cell of a coordinate in cell units on an axis of `d` cells (NaN and negatives → 0).
#[inline]
fn clamp_axis(v: f64, d: usize) -> usize {
    if v.is_nan() || v <= 0.0 {
        0
    } else {
        (v as usize).min(d - 1)
    }
}

/// Distance, in cell units, from `v` to cell `c` of an axis of `d` cells; the border cells reach
/// to infinity (they hold the clamped grains).
#[inline]
fn gap(v: f64, c: usize, d: usize) -> f64 {
    let lo = if c == 0 { f64::NEG_INFINITY } else { c as f64 };
    let hi = if c + 1 == d {
        f64::INFINITY
    } else {
        (c + 1) as f64
    };
    (lo - v).max(v - hi).max(0.0)
}

/// A uniform grid of cubic cells: `neighbor::Grid` (same fit, hence the same cell of every
/// point), with the geometry the trimmed search needs.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelGrid(Grid);

impl LevelGrid {
    /// Cells of size `cell` over the bounding box of `x` ([`Grid::fit`]).
    pub fn fit(x: &[DVec3], cell: f64) -> LevelGrid {
        LevelGrid(Grid::fit(x, cell))
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Always false: a grid has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Cells per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.0.dims()
    }

    /// Position in cell units from the origin (unclamped).
    #[inline]
    fn local(&self, p: DVec3) -> DVec3 {
        (p - self.0.origin()) * self.0.inv_cell()
    }

    /// Clamped integer cell coordinates of `p` ([`Grid::coords`]).
    #[inline]
    pub fn coords(&self, p: DVec3) -> [usize; 3] {
        self.0.coords(p)
    }

    /// Linear index of cell coordinates (x fastest).
    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        self.0.index(c)
    }

    /// Calls `row(a, b)` with the linear cell range `a..=b` of every (y, z) row of cells that
    /// meets the ball of radius `h` (m) around `p`: a superset of the cells of all points within
    /// `h` of `p`, by a slack far above the rounding error of the cell-unit arithmetic.
    #[inline]
    fn ball_rows(&self, p: DVec3, h: f64, mut row: impl FnMut(usize, usize)) {
        let d = self.dims();
        let q = self.local(p);
        let scale = q.abs().max_element() + self.0.origin().abs().max_element() * self.0.inv_cell();
        let slack = 1e-9 + 64.0 * f64::EPSILON * (scale + d[0].max(d[1]).max(d[2]) as f64);
        let hq = h * self.0.inv_cell() * (1.0 + 1e-9) + slack;
        let hq2 = hq * hq;
        for z in clamp_axis(q.z - hq, d[2])..=clamp_axis(q.z + hq, d[2]) {
            let gz = gap(q.z, z, d[2]);
            let gz2 = gz * gz;
            if gz2 > hq2 {
                continue;
            }
            for y in clamp_axis(q.y - hq, d[1])..=clamp_axis(q.y + hq, d[1]) {
                let gy = gap(q.y, y, d[1]);
                let g2 = gz2 + gy * gy;
                if g2 > hq2 {
                    continue;
                }
                let wx = (hq2 - g2).sqrt();
                let x0 = clamp_axis(q.x - wx, d[0]);
                let x1 = clamp_axis(q.x + wx, d[0]);
                let base = (z * d[1] + y) * d[0];
                row(base + x0, base + x1);
            }
        }
    }
}

/// Levels of cubic cell grids; level 0 finest.
#[derive(Clone, Debug, PartialEq)]
pub struct MultiGrid {
    /// Cell size of each level, m, finest first; each twice the previous, the last
    /// exactly `2 r_max + skin`.
    cells: Vec<f64>,
    /// One grid per level, fitted on the grains of that level at [`MultiGrid::fit`].
    grids: Vec<LevelGrid>,
    /// Skin used to assign grains to levels, m.
    skin: f64,
}

/// Particles binned per level and cell, in (level, cell, index) order, with copies of their
/// positions and radii so a cell row is one contiguous slice.
struct Binned {
    /// Original index of each binned slot.
    idx: Vec<u32>,
    /// Position and radius of each slot.
    xr: Vec<(DVec3, f64)>,
    /// Per level: slot where each cell starts (absolute into `idx`), `cells + 1` entries.
    starts: Vec<Vec<u32>>,
    /// Per level: number of grains.
    count: Vec<usize>,
    /// Per level: largest radius (−∞ when empty).
    r_max: Vec<f64>,
    /// Level of each particle (by original index).
    level: Vec<u8>,
    /// True when slot k holds particle k for all k (the input was in `spatial_order`).
    identity: bool,
}

impl MultiGrid {
    /// Decide levels from the radii: cell sizes doubling from about `2 r_min + skin` up to
    /// exactly `2 r_max + skin`, each grain in the finest level whose cell is ≥ its `2 r + skin`;
    /// each level's grid is fitted on its own grains. With one level (monodisperse, or a size
    /// ratio below 2 once the skin is added) the grid is `neighbor::Grid::fit(x, 2 r_max + skin)`.
    pub fn fit(x: &[DVec3], r: &[f64], skin: f64) -> MultiGrid {
        let r_max = r.iter().fold(0.0f64, |a, &b| a.max(b));
        let r_min = r.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let cells = level_cells(2.0 * r_max + skin, 2.0 * r_min + skin);
        if cells.len() == 1 {
            // one level: fitted on the positions themselves, without a copy
            let grids = vec![LevelGrid::fit(x, cells[0])];
            return MultiGrid { cells, grids, skin };
        }
        let mut per: Vec<Vec<DVec3>> = vec![Vec::new(); cells.len()];
        for (p, &ri) in x.iter().zip(r) {
            per[level_for(&cells, ri, skin)].push(*p);
        }
        let grids = per
            .par_iter()
            .zip(&cells)
            .map(|(xs, &c)| LevelGrid::fit(xs, c))
            .collect();
        MultiGrid { cells, grids, skin }
    }

    /// Number of levels (1 for a narrow size distribution).
    pub fn levels(&self) -> usize {
        self.cells.len()
    }

    /// Cell size of each level, m, finest first.
    pub fn cell_sizes(&self) -> &[f64] {
        &self.cells
    }

    /// The grid of level `l` (panics if `l >= levels()`).
    pub fn grid(&self, l: usize) -> &LevelGrid {
        &self.grids[l]
    }

    /// Level of a grain of radius `r`.
    #[inline]
    pub fn level_of(&self, r: f64) -> usize {
        level_for(&self.cells, r, self.skin)
    }

    /// Level and cell (in that level's grid) of a particle.
    #[inline]
    fn locate(&self, p: DVec3, r: f64) -> (usize, usize) {
        let l = self.level_of(r);
        let g = &self.grids[l];
        (l, g.index(g.coords(p)))
    }

    /// Permutation for the spatial re-sort: new position k holds old index `perm[k]`. Sorted by
    /// (level, cell of the particle's own level, id, old index): every level becomes one
    /// contiguous, cell-sorted run, which [`MultiGrid::half_list`] then scans without
    /// indirection. Deterministic (unique keys). With one level, identical to
    /// `neighbor::spatial_order`.
    pub fn spatial_order(&self, x: &[DVec3], r: &[f64], id: &[u64]) -> Vec<u32> {
        // a counting sort by (level, cell), then by (id, index) inside each cell (a cell holds a
        // few grains): the order of a comparison sort on that key, in linear time
        let mut base = Vec::with_capacity(self.grids.len() + 1);
        base.push(0usize);
        for g in &self.grids {
            base.push(base[base.len() - 1] + g.len());
        }
        let bucket: Vec<u32> = x
            .par_iter()
            .zip(r)
            .with_min_len(4096)
            .map(|(p, &rk)| {
                let (l, c) = self.locate(*p, rk);
                (base[l] + c) as u32
            })
            .collect();
        let mut start = vec![0u32; base[base.len() - 1] + 1];
        for &b in &bucket {
            start[b as usize + 1] += 1;
        }
        for c in 0..start.len() - 1 {
            start[c + 1] += start[c];
        }
        let mut perm = vec![0u32; x.len()];
        for (k, &b) in bucket.iter().enumerate() {
            let f = &mut start[b as usize];
            perm[*f as usize] = k as u32;
            *f += 1;
        }
        // `start[c]` is now the end of bucket c; each bucket is in index order
        let mut lo = 0usize;
        for &hi in &start[..start.len() - 1] {
            let hi = hi as usize;
            if hi > lo + 1 {
                perm[lo..hi].sort_unstable_by_key(|&k| (id[k as usize], k));
            }
            lo = hi.max(lo);
        }
        perm
    }

    /// Counting sort of the particles into (level, cell), stable in the index.
    fn bin(&self, x: &[DVec3], r: &[f64]) -> Binned {
        let n = x.len();
        let nl = self.cells.len();
        let lc: Vec<(u8, u32)> = x
            .par_iter()
            .zip(r)
            .map(|(p, &rk)| {
                let (l, c) = self.locate(*p, rk);
                (l as u8, c as u32)
            })
            .collect();
        let mut count = vec![0usize; nl];
        let mut r_max = vec![f64::NEG_INFINITY; nl];
        let mut starts: Vec<Vec<u32>> =
            self.grids.iter().map(|g| vec![0u32; g.len() + 1]).collect();
        for (&(l, c), &rk) in lc.iter().zip(r) {
            let l = l as usize;
            count[l] += 1;
            r_max[l] = r_max[l].max(rk);
            starts[l][c as usize + 1] += 1;
        }
        let mut base = 0u32;
        for s in starts.iter_mut() {
            s[0] = base;
            for c in 0..s.len() - 1 {
                s[c + 1] += s[c];
            }
            base = s[s.len() - 1];
        }
        let mut fill: Vec<Vec<u32>> = starts.clone();
        let mut idx = vec![0u32; n];
        for (k, &(l, c)) in lc.iter().enumerate() {
            let f = &mut fill[l as usize][c as usize];
            idx[*f as usize] = k as u32;
            *f += 1;
        }
        let identity = idx.iter().enumerate().all(|(k, &i)| i as usize == k);
        let xr = idx
            .iter()
            .map(|&i| (x[i as usize], r[i as usize]))
            .collect();
        Binned {
            idx,
            xr,
            starts,
            count,
            r_max,
            level: lc.iter().map(|&(l, _)| l).collect(),
            identity,
        }
    }

    /// All pairs (i, j), i < j, with |xᵢ − xⱼ| < rᵢ + rⱼ + skin (the test of [`within`]), sorted
    /// by (i, j). Exact for particles in any order; fastest (no index checks) for particles in
    /// the order of [`MultiGrid::spatial_order`]. Parallel over chunks of searchers; the output
    /// does not depend on the thread count. If `x` and `r` differ in length, the extra entries of
    /// the longer one are ignored.
    pub fn half_list(&self, x: &[DVec3], r: &[f64], skin: f64) -> Vec<[u32; 2]> {
        let n = x.len().min(r.len());
        if n == 0 {
            return Vec::new();
        }
        let (x, r) = (&x[..n], &r[..n]);
        if let Some(pairs) = self.single_grid_list(x, r, skin) {
            return pairs;
        }
        let b = self.bin(x, r);
        let cross = self.cross_pairs(&b, skin);
        let chunks: Vec<Vec<[u32; 2]>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::new();
                let mut row: Vec<[u32; 2]> = Vec::new();
                let mut p = cross.partition_point(|q| (q[0] as usize) < c * CHUNK);
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    row.clear();
                    if b.identity {
                        self.same_level_sorted(&b, x[i], r[i], i, skin, &mut row);
                    } else {
                        self.same_level_any(&b, x[i], r[i], i as u32, skin, &mut row);
                    }
                    while p < cross.len() && cross[p][0] as usize == i {
                        row.push(cross[p]);
                        p += 1;
                    }
                    row.sort_unstable();
                    out.extend_from_slice(&row);
                }
                out
            })
            .collect();
        chunks.concat()
    }

    /// With one level, particles in its cell order (as [`MultiGrid::spatial_order`] leaves them)
    /// and radii within the fitted cell, the list of `neighbor::half_list` on that grid: the same
    /// pairs, without binning or ball trimming. `None` otherwise.
    fn single_grid_list(&self, x: &[DVec3], r: &[f64], skin: f64) -> Option<Vec<[u32; 2]>> {
        if self.levels() != 1 {
            return None;
        }
        let g = &self.grids[0].0;
        let r_max = r.iter().fold(0.0f64, |a, &b| a.max(b));
        if 2.0 * r_max + skin > self.cells[0] {
            return None;
        }
        // each particle's cell once, in parallel; sorted, and counted into the cell starts
        let cell: Vec<u32> = x
            .par_iter()
            .with_min_len(4096)
            .map(|&p| g.index(g.coords(p)) as u32)
            .collect();
        if !cell.windows(2).all(|w| w[0] <= w[1]) {
            return None;
        }
        let starts = neighbor::starts_of_cells(cell.iter().map(|&c| c as usize), g.len());
        Some(neighbor::half_list(x, r, skin, g, &starts))
    }

    /// Same-level pairs of searcher `i` when slot k holds particle k: its partners are the slots
    /// after its own, each candidate slot k in the scanned rows giving (i, k).
    fn same_level_sorted(
        &self,
        b: &Binned,
        xi: DVec3,
        ri: f64,
        i: usize,
        skin: f64,
        row: &mut Vec<[u32; 2]>,
    ) {
        let l = b.level[i] as usize;
        let s = &b.starts[l];
        self.grids[l].ball_rows(xi, ri + b.r_max[l] + skin, |ca, cb| {
            let a = (s[ca] as usize).max(i + 1);
            let e = s[cb + 1] as usize;
            if a < e {
                for (k, &(xj, rj)) in (a..).zip(&b.xr[a..e]) {
                    if within(xi, ri, xj, rj, skin) {
                        row.push([i as u32, k as u32]);
                    }
                }
            }
        });
    }

    /// Same-level pairs (i, j), j > i, of searcher `i` for particles in any order.
    fn same_level_any(
        &self,
        b: &Binned,
        xi: DVec3,
        ri: f64,
        i: u32,
        skin: f64,
        row: &mut Vec<[u32; 2]>,
    ) {
        let l = b.level[i as usize] as usize;
        let s = &b.starts[l];
        self.grids[l].ball_rows(xi, ri + b.r_max[l] + skin, |ca, cb| {
            for k in s[ca] as usize..s[cb + 1] as usize {
                let j = b.idx[k];
                let (xj, rj) = b.xr[k];
                if j > i && within(xi, ri, xj, rj, skin) {
                    row.push([i, j]);
                }
            }
        });
    }

    /// All cross-level pairs as (min, max), sorted: each grain of a coarse level searches every
    /// finer level. Coarse levels hold few grains, so this scans far fewer cell rows than the
    /// many small grains searching the coarse grids would.
    fn cross_pairs(&self, b: &Binned, skin: f64) -> Vec<[u32; 2]> {
        if self.cells.len() < 2 {
            return Vec::new();
        }
        let first = b.starts[1][0] as usize;
        let n = b.idx.len();
        let chunks: Vec<Vec<[u32; 2]>> = (0..(n - first).div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::new();
                for k in first + c * CHUNK..(first + (c + 1) * CHUNK).min(n) {
                    let t = b.idx[k];
                    let (xt, rt) = b.xr[k];
                    for l in 0..b.level[t as usize] as usize {
                        if b.count[l] == 0 {
                            continue;
                        }
                        let s = &b.starts[l];
                        self.grids[l].ball_rows(xt, rt + b.r_max[l] + skin, |ca, cb| {
                            for m in s[ca] as usize..s[cb + 1] as usize {
                                let j = b.idx[m];
                                let (xj, rj) = b.xr[m];
                                if j < t {
                                    if within(xj, rj, xt, rt, skin) {
                                        out.push([j, t]);
                                    }
                                } else if within(xt, rt, xj, rj, skin) {
                                    out.push([t, j]);
                                }
                            }
                        });
                    }
                }
                out
            })
            .collect();
        let mut cross: Vec<[u32; 2]> = chunks.concat();
        // pairs are unique, so the unstable sort is deterministic
        cross.par_sort_unstable();
        cross
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_double_up_to_exactly_the_largest_grain() {
        let (r_min, r_max, skin) = (0.0005, 0.0065, 0.0001);
        let c = level_cells(2.0 * r_max + skin, 2.0 * r_min + skin);
        assert_eq!(c.len(), 4, "{c:?}");
        assert_eq!(*c.last().unwrap(), 2.0 * r_max + skin);
        assert!(c.windows(2).all(|w| w[1] == 2.0 * w[0]));
        assert!(c[0] >= 2.0 * r_min + skin && c[0] * 0.5 < 2.0 * r_min + skin);
    }

    #[test]
    fn narrow_distribution_gives_one_level() {
        assert_eq!(level_cells(0.0041, 0.0041).len(), 1);
        // ratio just below 2 once the skin is added
        assert_eq!(
            level_cells(2.0 * 0.00199 + 0.0001, 2.0 * 0.001 + 0.0001).len(),
            1
        );
        assert_eq!(
            level_cells(2.0 * 0.0021 + 0.0001, 2.0 * 0.001 + 0.0001).len(),
            2
        );
    }

    #[test]
    fn each_grain_in_the_finest_level_that_holds_it() {
        let skin = 0.0002;
        let r: Vec<f64> = (0..200).map(|k| 0.0005 + 0.00003 * k as f64).collect();
        let x: Vec<DVec3> = (0..200).map(|k| DVec3::splat(k as f64 * 0.001)).collect();
        let g = MultiGrid::fit(&x, &r, skin);
        assert!(g.levels() > 2);
        for &rk in &r {
            let l = g.level_of(rk);
            let c = g.cell_sizes();
            assert!(c[l] >= 2.0 * rk + skin);
            assert!(l == 0 || c[l - 1] < 2.0 * rk + skin);
        }
        // NaN radius: coarsest level, no panic
        assert_eq!(g.level_of(f64::NAN), g.levels() - 1);
    }

    #[test]
    fn far_outlier_does_not_blow_the_cell_count() {
        let mut x: Vec<DVec3> = (0..1000)
            .map(|k| DVec3::new((k % 10) as f64, (k / 10 % 10) as f64, (k / 100) as f64) * 0.001)
            .collect();
        let mut r = vec![0.0005; 1000];
        for k in 0..10 {
            r[k * 100] = 0.006;
        }
        x[500] = DVec3::new(1e6, -1e6, 3e5);
        x[0] = DVec3::new(-1e5, 0.0, 0.0); // a coarse grain far away
        let g = MultiGrid::fit(&x, &r, 0.0001);
        assert!(g.levels() >= 3);
        for l in 0..g.levels() {
            let n_l = r.iter().filter(|&&rk| g.level_of(rk) == l).count();
            assert!(
                g.grid(l).len() <= 4 * n_l + 4096,
                "level {l}: {} cells",
                g.grid(l).len()
            );
        }
        let pairs = g.half_list(&x, &r, 0.0001);
        assert!(pairs
            .iter()
            .all(|p| p[0] != 500 && p[1] != 500 && p[0] != 0));
        assert!(!pairs.is_empty());
    }

    #[test]
    fn nan_positions_pair_with_nothing_and_do_not_panic() {
        let x = vec![
            DVec3::ZERO,
            DVec3::new(0.001, 0.0, 0.0),
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::new(0.0, 0.004, 0.0),
        ];
        let r = vec![0.0006, 0.0006, 0.005, 0.005];
        let g = MultiGrid::fit(&x, &r, 0.0001);
        assert_eq!(g.levels(), 3);
        let pairs = g.half_list(&x, &r, 0.0001);
        assert_eq!(pairs, vec![[0, 1], [0, 3], [1, 3]]);
    }

    #[test]
    fn empty_input() {
        let g = MultiGrid::fit(&[], &[], 0.001);
        assert_eq!(g.levels(), 1);
        assert!(g.half_list(&[], &[], 0.001).is_empty());
        assert!(g.spatial_order(&[], &[], &[]).is_empty());
    }
}
