//! When the neighbour list must be rebuilt: the classic rule, and the relative-displacement rule
//! of `numerics.rebuild_budget`.
//!
//! The list holds every pair closer than r_i + r_j + skin at the reference positions `x_ref` (the
//! positions of the last rebuild); d_i = x_i − x_ref,i is a grain's displacement since. A pair
//! left out can only touch once |d_i − d_j| ≥ skin. So the list stays valid as long as every pair
//! left out has |d_i − d_j| < skin.
//!
//! **Classic rule** (budget 0; LAMMPS' and LIGGGHTS' `neigh_modify check yes`): rebuild when any
//! grain has moved more than skin/2. Then |d_i − d_j| ≤ skin for every pair.
//!
//! **Relative rule** (budget B > 0): grains that moved together need no new list. Let cells of size
//! 2 r_max + skin + B be laid over the reference positions. Rebuild when
//! 1. a grain has moved more than (skin + B)/2, or
//! 2. a *mover* (a grain that moved more than skin/2) has |d_i − d_j| ≥ skin with a grain j in
//!    its own or an adjacent cell (the 3×3×3 block around its reference cell), or
//! 3. there are more than `n / MOVER_SHARE` movers (at least 64; checking them would cost more than
//!    a rebuild).
//!
//! Why it is safe, for a pair (i, j) left out of the list: if neither grain is a mover,
//! |d_i − d_j| ≤ skin/2 + skin/2 (the classic argument). If j is in a cell adjacent to i's, test 2
//! checked the pair. Otherwise their reference cells are not adjacent, so they were at least
//! 2 r_max + skin + B apart, and by test 1 each moved at most (skin + B)/2: they are still at least
//! 2 r_max ≥ r_i + r_j apart. Cell indices are clamped to the grid's range, which only ever merges
//! cells (clamping is monotone), so it can make the test stricter, never looser.
//!
//! A falling stream, a sliding layer or a heap slumping as a block thus runs up to (skin + B)/2
//! between rebuilds instead of skin/2; the wall candidate lists are built with that reach
//! ([`crate::wall_cand`]). The rule changes when lists are rebuilt, hence the order of the force
//! sums: heaps differ in the last bits from the classic rule's (as from another thread count in a
//! code that is not deterministic), and are again bit-identical across thread counts and
//! checkpoint/resume, since every decision depends only on the positions.

use std::collections::HashMap;
use std::sync::Mutex;

use glam::DVec3;

/// Above `n / MOVER_SHARE` movers (and at least [`MIN_MOVER_CAP`]) a rebuild is cheaper than
/// checking them (test 3).
pub const MOVER_SHARE: usize = 16;
/// The fewest movers checked before test 3 gives up.
pub const MIN_MOVER_CAP: usize = 64;

/// Most movers checked for `n` grains (test 3).
pub fn mover_cap(n: usize) -> usize {
    (n / MOVER_SHARE).max(MIN_MOVER_CAP)
}

/// The rule's two lengths.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RebuildRule {
    /// Verlet skin, m.
    pub skin: f64,
    /// Extra displacement allowed to grains moving with their neighbours, m (0: the classic rule).
    pub budget: f64,
}

impl RebuildRule {
    /// A grain may move this far from its reference position before a rebuild (test 1), m.
    pub fn max_move(&self) -> f64 {
        0.5 * (self.skin + self.budget)
    }

    /// A grain that moved farther than this is a mover, m.
    pub fn mover_move(&self) -> f64 {
        0.5 * self.skin
    }
}

/// The memo of the movers' neighbours is dropped beyond this many entries per grain.
const NEAR_PER_GRAIN: usize = 64;

/// Bits per axis of a cell key.
const BITS: u32 = 21;
const MAX_CELL: i64 = (1 << BITS) - 1;

/// The cells of the relative rule over the reference positions: grains sorted by cell.
#[derive(Debug, Default)]
pub struct CheckCells {
    /// The rule the cells were made for.
    pub rule: RebuildRule,
    size: f64,
    lo: DVec3,
    /// (cell key, grain index), sorted.
    keys: Vec<(u64, u32)>,
    /// Cell of each grain, by index.
    cell: Vec<[i64; 3]>,
    /// The grains around each mover met so far (a falling grain stays a mover step after step).
    near: Mutex<Near>,
}

/// Grains in the 3×3×3 cells around a grain, for the movers met so far.
#[derive(Debug, Default)]
struct Near {
    range: HashMap<u32, (usize, usize)>,
    flat: Vec<u32>,
}

fn pack(c: [i64; 3]) -> u64 {
    ((c[0] as u64) << (2 * BITS)) | ((c[1] as u64) << BITS) | c[2] as u64
}

impl CheckCells {
    /// Cells of size 2 r_max + skin + budget over `x_ref`.
    pub fn build(x_ref: &[DVec3], radius: &[f64], rule: RebuildRule) -> CheckCells {
        let r_max = radius.iter().fold(0.0f64, |a, &r| a.max(r));
        // a relative margin far above the round-off of the cell index (larger cells are safe)
        let size = (2.0 * r_max + rule.skin + rule.budget) * (1.0 + 1e-9);
        let lo = x_ref
            .iter()
            .filter(|x| x.is_finite())
            .fold(DVec3::splat(f64::INFINITY), |a, &x| a.min(x));
        let lo = if lo.is_finite() { lo } else { DVec3::ZERO };
        let mut cc = CheckCells {
            rule,
            size,
            lo,
            keys: Vec::with_capacity(x_ref.len()),
            cell: Vec::with_capacity(x_ref.len()),
            near: Mutex::default(),
        };
        for (k, &x) in x_ref.iter().enumerate() {
            let c = cc.cell_of(x);
            cc.cell.push(c);
            cc.keys.push((pack(c), k as u32));
        }
        cc.keys.sort_unstable();
        cc
    }

    /// The (clamped) cell of a position: saturating, so ±∞ go to the grid's ends; NaN to 0.
    fn cell_of(&self, x: DVec3) -> [i64; 3] {
        let q = (x - self.lo) / self.size;
        let c = |v: f64| (v.floor() as i64).clamp(0, MAX_CELL);
        [c(q.x), c(q.y), c(q.z)]
    }

    /// Number of grains the cells were built for.
    pub fn len(&self) -> usize {
        self.cell.len()
    }

    /// Whether built for no grains.
    pub fn is_empty(&self) -> bool {
        self.cell.is_empty()
    }

    /// Test 2 for mover `i`: whether every grain in its own and the adjacent cells has a
    /// displacement differing from i's by less than `skin`. `d(k)` is grain k's displacement.
    pub fn mover_holds(&self, i: usize, skin: f64, d: impl Fn(usize) -> DVec3) -> bool {
        self.movers_hold(std::iter::once(i), skin, d)
    }

    /// Test 2 for all `movers`, as [`CheckCells::mover_holds`], keeping each mover's neighbours
    /// for the next steps (until the next rebuild makes new cells).
    pub fn movers_hold(
        &self,
        movers: impl Iterator<Item = usize>,
        skin: f64,
        d: impl Fn(usize) -> DVec3,
    ) -> bool {
        let s2 = skin * skin;
        let mut near = self.near.lock().unwrap_or_else(|e| e.into_inner());
        if near.flat.len() > NEAR_PER_GRAIN * self.cell.len().max(1) {
            // wide blocks of small grains (a wide size range): start the memo afresh
            *near = Near::default();
        }
        let Near { range, flat } = &mut *near;
        for i in movers {
            let (a, b) = *range.entry(i as u32).or_insert_with(|| {
                let a = flat.len();
                self.around(i, |j| flat.push(j as u32));
                (a, flat.len())
            });
            let di = d(i);
            if flat[a..b]
                .iter()
                .any(|&j| (di - d(j as usize)).length_squared() >= s2)
            {
                return false;
            }
        }
        true
    }

    /// Call `f` with every grain in the 3×3×3 cells around grain `i`'s cell (i included).
    fn around(&self, i: usize, mut f: impl FnMut(usize)) {
        let [cx, cy, cz] = self.cell[i];
        for ax in -1..=1 {
            for ay in -1..=1 {
                let (x, y) = (cx + ax, cy + ay);
                if !(0..=MAX_CELL).contains(&x) || !(0..=MAX_CELL).contains(&y) {
                    continue;
                }
                // cells (x, y, cz − 1 ..= cz + 1) are consecutive keys
                let from = pack([x, y, (cz - 1).max(0)]);
                let to = pack([x, y, (cz + 1).min(MAX_CELL)]);
                let a = self.keys.partition_point(|&(key, _)| key < from);
                for &(key, j) in &self.keys[a..] {
                    if key > to {
                        break;
                    }
                    f(j as usize);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multigrid::MultiGrid;
    use rand::{Rng, SeedableRng};

    const RULE: RebuildRule = RebuildRule {
        skin: 4e-4,
        budget: 1e-3,
    };

    /// Tests 1 and 2 on displacements `d` (test 3 only ever adds rebuilds).
    fn rule_holds(cc: &CheckCells, d: &[DVec3], rule: RebuildRule) -> bool {
        d.iter().all(|v| v.length() <= rule.max_move())
            && (0..d.len())
                .filter(|&k| d[k].length() > rule.mover_move())
                .all(|i| cc.mover_holds(i, rule.skin, |k| d[k]))
    }

    #[test]
    fn a_block_moving_together_holds_and_one_grain_moving_against_it_does_not() {
        // a row of touching 4 mm grains
        let r = vec![2e-3; 10];
        let x: Vec<DVec3> = (0..10)
            .map(|k| DVec3::new(4e-3 * k as f64, 0.0, 0.0))
            .collect();
        let cc = CheckCells::build(&x, &r, RULE);
        // all moved 0.6 mm down: beyond skin/2, within (skin + B)/2, no relative motion
        let d = vec![DVec3::new(0.0, 0.0, -6e-4); 10];
        assert!((0..10).all(|i| cc.mover_holds(i, RULE.skin, |k| d[k])));
        assert!(cc.movers_hold(0..10, RULE.skin, |k| d[k]));
        // grain 5 moved 0.6 mm, the others stayed: relative 0.6 mm ≥ skin
        let mut d = vec![DVec3::ZERO; 10];
        d[5] = DVec3::new(0.0, 0.0, -6e-4);
        assert!(!cc.mover_holds(5, RULE.skin, |k| d[k]));
        // the same through the kept neighbours of the first call
        assert!(!cc.movers_hold(5..6, RULE.skin, |k| d[k]));
        // cells of 5.4 mm: grains 0, 1 in cell 0, grain 2 in 1, grains 3, 4 in 2, grain 5 in 3
        let mut d = vec![DVec3::ZERO; 10];
        d[0] = DVec3::new(0.0, 0.0, -6e-4);
        d[1] = d[0];
        assert!(!cc.movers_hold(0..2, RULE.skin, |k| d[k]), "grain 2 stayed");
        for k in 0..10 {
            d[k] = if k < 5 {
                DVec3::new(0.0, 0.0, -6e-4)
            } else {
                DVec3::ZERO
            };
        }
        assert!(
            cc.movers_hold(0..1, RULE.skin, |k| d[k]),
            "grain 0's block holds grains 0-2 only"
        );
        assert!(
            !cc.movers_hold(0..5, RULE.skin, |k| d[k]),
            "grain 4's block holds grain 5"
        );
        // far grains do not count: a grain at 40 mm is 7 cells from grain 0 (cells of 5.4 mm)
        let x2 = vec![x[0], DVec3::new(0.04, 0.0, 0.0)];
        let cc2 = CheckCells::build(&x2, &r[..2], RULE);
        let d2 = [DVec3::new(6e-4, 0.0, 0.0), DVec3::ZERO];
        assert!(cc2.mover_holds(0, RULE.skin, |k| d2[k]));
    }

    #[test]
    fn clamped_and_non_finite_positions_do_not_panic() {
        let x = vec![
            DVec3::ZERO,
            DVec3::new(1e9, 0.0, 0.0),
            DVec3::new(f64::NAN, 0.0, 0.0),
        ];
        let cc = CheckCells::build(&x, &[1e-3; 3], RULE);
        assert_eq!(cc.len(), 3);
        let d = [DVec3::ZERO; 3];
        assert!((0..3).all(|i| cc.mover_holds(i, RULE.skin, |k| d[k])));
    }

    /// The cell argument at its limit: two grains of the largest size closing on each other by
    /// (skin + B)/2 each, the lower one just below the top of its cell, at distances around the
    /// cell size. Wherever the rule lets them be (their cells not adjacent), they must still be
    /// apart; with cells of 2 r_max + skin (no B) this fails.
    #[test]
    fn grains_in_cells_that_are_not_adjacent_cannot_meet_within_the_budget() {
        let rule = RULE;
        let r = 2e-3;
        let m = 0.999_999 * rule.max_move();
        let size = 2.0 * r + rule.skin + rule.budget;
        let (mut held, mut refused) = (0, 0);
        for below in [1e-7, 1e-6, 1e-5, 1e-4, 1e-3] {
            // the grid starts at the third grain, z = 0; the lower grain at the top of cell 2
            let z0 = 3.0 * size - below;
            for k in 0..200 {
                let dist = size * (0.95 + 0.1 * k as f64 / 200.0);
                let x = [
                    DVec3::new(0.0, 0.0, z0),
                    DVec3::new(0.0, 0.0, z0 + dist),
                    DVec3::new(0.1, 0.0, 0.0),
                ];
                let cc = CheckCells::build(&x, &[r; 3], rule);
                let d = [
                    DVec3::new(0.0, 0.0, m),
                    DVec3::new(0.0, 0.0, -m),
                    DVec3::ZERO,
                ];
                if rule_holds(&cc, &d, rule) {
                    held += 1;
                    let gap = (x[1] + d[1] - x[0] - d[0]).length() - 2.0 * r;
                    assert!(
                        gap > 0.0,
                        "distance {dist}, {below} below the edge: gap {gap}"
                    );
                } else {
                    refused += 1;
                }
            }
        }
        assert!(
            held > 100 && refused > 100,
            "held {held}, refused {refused}"
        );
    }

    /// The safety claim: whenever the rule holds, no pair the list left out touches. Two groups
    /// of grains, a gap between them, moving towards each other by up to (skin + B)/2 each, with
    /// a little noise: the pairs across the gap are the ones the cells must get right.
    #[test]
    fn when_the_rule_holds_no_pair_left_out_of_the_list_touches() {
        let rule = RULE;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut held_with_movers, mut refused) = (0, 0);
        for _ in 0..400 {
            let n = rng.gen_range(20..150);
            let gap = rng.gen_range(0.0..0.012);
            let r: Vec<f64> = (0..n).map(|_| rng.gen_range(5e-4..2e-3)).collect();
            let x: Vec<DVec3> = (0..n)
                .map(|_| {
                    let z = rng.gen_range(0.0..0.03);
                    let z = if z < 0.015 { z } else { z + gap };
                    DVec3::new(rng.gen_range(0.0..0.02), rng.gen_range(0.0..0.02), z)
                })
                .collect();
            let listed = MultiGrid::fit(&x, &r, rule.skin).half_list(&x, &r, rule.skin);
            let cc = CheckCells::build(&x, &r, rule);
            let up = rng.gen_range(0.0..1.05) * rule.max_move();
            let down = rng.gen_range(0.0..1.05) * rule.max_move();
            let noise = rng.gen_range(0.0..0.3) * rule.skin;
            let d: Vec<DVec3> = (0..n)
                .map(|k| {
                    let e = DVec3::new(
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                    );
                    let base = if x[k].z < 0.015 { up } else { -down };
                    DVec3::new(0.0, 0.0, base) + noise / 3f64.sqrt() * e
                })
                .collect();
            if !rule_holds(&cc, &d, rule) {
                refused += 1;
                continue;
            }
            if d.iter().any(|v| v.length() > rule.mover_move()) {
                held_with_movers += 1;
            }
            for i in 0..n {
                for j in i + 1..n {
                    if listed.binary_search(&[i as u32, j as u32]).is_ok() {
                        continue;
                    }
                    let gap = ((x[i] + d[i]) - (x[j] + d[j])).length() - r[i] - r[j];
                    assert!(gap > 0.0, "pair {i},{j} left out touches: gap {gap}");
                }
            }
        }
        // the draws reach both sides of the rule
        assert!(held_with_movers > 40, "held with movers {held_with_movers}");
        assert!(refused > 40, "refused {refused}");
    }
}
