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
        Histories {
            touching: gather_blocks(&self.touching, perm, stride),
            xi: gather_blocks(&self.xi, perm, stride),
            roll: gather_blocks(&self.roll, perm, stride * rs),
            roll_stride: rs,
        }
    }
}

/// Blocks of `w` entries of `src`, in the order of `perm`: block k of the result is block
/// `perm[k]` of `src`. In parallel over chunks of a known size (a plain copy: the result does not
/// depend on the thread count).
pub(crate) fn gather_blocks<T: Copy + Default + Send + Sync>(
    src: &[T],
    perm: &[u32],
    w: usize,
) -> Vec<T> {
    const CHUNK: usize = 2048;
    if w == 0 {
        return Vec::new();
    }
    let mut out = vec![T::default(); perm.len() * w];
    out.par_chunks_mut(CHUNK * w)
        .zip(perm.par_chunks(CHUNK))
        .for_each(|(o, ps)| {
            for (dst, &p) in o.chunks_exact_mut(w).zip(ps) {
                let p = p as usize * w;
                dst.copy_from_slice(&src[p..p + w]);
            }
        });
    out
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
    // the old pair a new pair continues (its index, with the flip bit), if it was touching
    let source = |&[i, j]: &[u32; 2]| -> u32 {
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
    };
    let rs = old.roll_stride;
    debug_assert_eq!(rs, parity.len());
    // the look-up and the three arrays in one parallel pass over chunks
    const CHUNK: usize = 2048;
    let n = pairs.len();
    let mut touching = vec![false; n];
    let mut xi = vec![DVec3::ZERO; n];
    let mut roll = vec![0.0; n * rs];
    let roll_chunks: Vec<&mut [f64]> = if rs == 0 {
        (0..n.div_ceil(CHUNK)).map(|_| &mut [][..]).collect()
    } else {
        roll.chunks_mut(CHUNK * rs).collect()
    };
    touching
        .par_chunks_mut(CHUNK)
        .zip(xi.par_chunks_mut(CHUNK))
        .zip(roll_chunks)
        .zip(pairs.par_chunks(CHUNK))
        .for_each(|(((t, x), r), new)| {
            for (q, pair) in new.iter().enumerate() {
                let s = source(pair);
                if s == NONE {
                    continue;
                }
                let (k, flip) = ((s & !FLIP) as usize, s & FLIP != 0);
                t[q] = true;
                x[q] = if flip { -old.xi[k] } else { old.xi[k] };
                for c in 0..rs {
                    let v = old.roll[k * rs + c];
                    r[q * rs + c] = if flip { parity[c].flip(v) } else { v };
                }
            }
        });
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
