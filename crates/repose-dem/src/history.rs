//! Contact histories (the state a contact keeps from first touch to separation), stored as
//! structure of arrays: whether it touched at the last evaluation, the tangential displacement ξt,
//! and the rolling model's values (as many per contact as the model declares, none for cdt).
//!
//! A pair's history is in the frame of its i (ξt of i relative to j; the rolling values as the
//! model defines them). The spatial re-sort at a rebuild can swap which grain of a pair comes
//! first; [`carry`] then converts the history with the parities the rolling model declares (ξt is
//! always odd).

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::rolling::Parity;

/// Histories of a list of contacts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Histories {
    /// Whether each contact touched at the last force evaluation.
    pub touching: Vec<bool>,
    /// Tangential displacement ξt of each contact, m.
    pub xi: Vec<DVec3>,
    /// The rolling model's values, `roll_stride` per contact.
    pub roll: Vec<f64>,
    /// Rolling values per contact.
    pub roll_stride: usize,
}

impl Histories {
    /// `len` fresh (untouched) histories with `roll_stride` rolling values each.
    pub fn new(len: usize, roll_stride: usize) -> Histories {
        Histories {
            touching: vec![false; len],
            xi: vec![DVec3::ZERO; len],
            roll: vec![0.0; len * roll_stride],
            roll_stride,
        }
    }

    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.touching.len()
    }

    /// No contacts.
    pub fn is_empty(&self) -> bool {
        self.touching.is_empty()
    }

    /// Whether the arrays agree with each other.
    pub fn is_consistent(&self) -> bool {
        self.xi.len() == self.len() && self.roll.len() == self.len() * self.roll_stride
    }

    /// The rolling values of contact `k`.
    pub fn roll_of(&self, k: usize) -> &[f64] {
        &self.roll[k * self.roll_stride..(k + 1) * self.roll_stride]
    }

    /// Forget contact `k`'s history.
    pub fn reset(&mut self, k: usize) {
        self.touching[k] = false;
        self.xi[k] = DVec3::ZERO;
        let s = self.roll_stride;
        self.roll[k * s..(k + 1) * s].fill(0.0);
    }

    /// Number of touching contacts.
    pub fn touching_count(&self) -> usize {
        self.touching.iter().filter(|&&t| t).count()
    }

    /// Blocks of `stride` contacts per particle, reordered so that new block k is old block
    /// `perm[k]` (the particle–wall histories after a particle re-sort).
    pub fn permute_blocks(&self, perm: &[u32], stride: usize) -> Histories {
        let rs = self.roll_stride;
        let gather = |p: &u32| *p as usize * stride;
        Histories {
            touching: perm
                .par_iter()
                .flat_map_iter(|p| self.touching[gather(p)..gather(p) + stride].iter().copied())
                .collect(),
            xi: perm
                .par_iter()
                .flat_map_iter(|p| self.xi[gather(p)..gather(p) + stride].iter().copied())
                .collect(),
            roll: perm
                .par_iter()
                .flat_map_iter(|p| {
                    self.roll[gather(p) * rs..(gather(p) + stride) * rs]
                        .iter()
                        .copied()
                })
                .collect(),
            roll_stride: rs,
        }
    }
}

/// Index of the old pair a new pair continues, with the flip bit in the top bit; `NONE` if none.
const NONE: u32 = u32::MAX;
const FLIP: u32 = 1 << 31;

/// The histories of the new list `pairs` (sorted by (i, j), i < j) carried over from the old list
/// `old_pairs` (sorted the same way) with histories `old`: a new pair (i, j) continues the old
/// pair of the particles `old_of[i]`, `old_of[j]` (their indices before the rebuild) if that pair
/// was touching, converted into the frame of the new i with `parity`; every other pair starts
/// fresh. Each new pair looks its old pair up among the old pairs of the smaller old index (a
/// short run of the sorted list), in parallel.
pub fn carry(
    old_pairs: &[[u32; 2]],
    old: &Histories,
    old_of: &[u32],
    pairs: &[[u32; 2]],
    parity: &[Parity],
) -> Histories {
    let n_old = old_pairs
        .iter()
        .map(|p| p[0].max(p[1]) as usize + 1)
        .max()
        .unwrap_or(0)
        .max(old_of.iter().map(|&o| o as usize + 1).max().unwrap_or(0));
    let mut start = vec![0u32; n_old + 1];
    for p in old_pairs {
        start[p[0] as usize + 1] += 1;
    }
    for a in 0..n_old {
        start[a + 1] += start[a];
    }
    let source: Vec<u32> = pairs
        .par_iter()
        .with_min_len(1024)
        .map(|&[i, j]| {
            let (oi, oj) = (old_of[i as usize], old_of[j as usize]);
            let (a, b, flip) = if oi < oj { (oi, oj, 0) } else { (oj, oi, FLIP) };
            let run = start[a as usize] as usize..start[a as usize + 1] as usize;
            for k in run {
                let q = old_pairs[k][1];
                if q >= b {
                    return if q == b && old.touching[k] {
                        k as u32 | flip
                    } else {
                        NONE
                    };
                }
            }
            NONE
        })
        .collect();
    let rs = old.roll_stride;
    debug_assert_eq!(rs, parity.len());
    let orient = |s: u32| -> Option<(usize, bool)> {
        (s != NONE).then_some(((s & !FLIP) as usize, s & FLIP != 0))
    };
    let touching = source.par_iter().map(|&s| s != NONE).collect();
    let xi = source
        .par_iter()
        .map(|&s| match orient(s) {
            Some((k, true)) => -old.xi[k],
            Some((k, false)) => old.xi[k],
            None => DVec3::ZERO,
        })
        .collect();
    let roll = if rs == 0 {
        Vec::new()
    } else {
        source
            .par_iter()
            .flat_map_iter(|&s| {
                (0..rs).map(move |c| match orient(s) {
                    Some((k, flip)) => {
                        let v = old.roll[k * rs + c];
                        if flip {
                            parity[c].flip(v)
                        } else {
                            v
                        }
                    }
                    None => 0.0,
                })
            })
            .collect()
    };
    Histories {
        touching,
        xi,
        roll,
        roll_stride: rs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn carry_follows_particles_flips_odd_values_and_drops_untouched_pairs() {
        // 40 particles on a ring: pairs (k, k+1) and (k, k+3); a random-looking re-sort
        let n = 40u32;
        let mut old_pairs: Vec<[u32; 2]> = (0..n)
            .flat_map(|k| [[k, (k + 1) % n], [k, (k + 3) % n]])
            .map(|[a, b]| [a.min(b), a.max(b)])
            .collect();
        old_pairs.sort_unstable();
        let mut old = Histories::new(old_pairs.len(), 2);
        for (k, p) in old_pairs.iter().enumerate() {
            old.touching[k] = k % 5 != 0;
            old.xi[k] = DVec3::new(p[0] as f64, p[1] as f64, 1.0);
            old.roll[2 * k] = p[0] as f64 + 0.5;
            old.roll[2 * k + 1] = p[1] as f64 + 0.25;
        }
        // new index k holds old particle old_of[k]
        let old_of: Vec<u32> = (0..n).map(|k| (k * 17 + 5) % n).collect();
        let mut new_of = vec![0u32; n as usize];
        for (k, &o) in old_of.iter().enumerate() {
            new_of[o as usize] = k as u32;
        }
        let mut pairs: Vec<[u32; 2]> = old_pairs
            .iter()
            .map(|p| {
                let (a, b) = (new_of[p[0] as usize], new_of[p[1] as usize]);
                [a.min(b), a.max(b)]
            })
            .collect();
        pairs.push([0, 39]); // a pair that did not exist before (unless it did)
        pairs.sort_unstable();
        pairs.dedup();
        let parity = [Parity::Odd, Parity::Even];
        let got = carry(&old_pairs, &old, &old_of, &pairs, &parity);
        assert!(got.is_consistent() && got.len() == pairs.len());
        let by_old: BTreeMap<[u32; 2], usize> =
            old_pairs.iter().enumerate().map(|(k, p)| (*p, k)).collect();
        let mut carried = 0;
        for (k, &[i, j]) in pairs.iter().enumerate() {
            let (oi, oj) = (old_of[i as usize], old_of[j as usize]);
            let key = [oi.min(oj), oi.max(oj)];
            match by_old.get(&key).filter(|&&q| old.touching[q]) {
                Some(&q) => {
                    let s = if oi < oj { 1.0 } else { -1.0 };
                    assert!(got.touching[k]);
                    assert_eq!(got.xi[k], s * old.xi[q]);
                    assert_eq!(got.roll_of(k), &[s * old.roll[2 * q], old.roll[2 * q + 1]]);
                    carried += 1;
                }
                None => {
                    assert!(!got.touching[k] && got.xi[k] == DVec3::ZERO);
                    assert_eq!(got.roll_of(k), &[0.0, 0.0]);
                }
            }
        }
        assert!(carried > 50, "{carried}");
    }
}
