//! Seeded designs over the unit box [0, 1]^d: a Latin hypercube (the initial space-filling
//! design of a calibration: every parameter's range is cut into n equal strata and each stratum
//! holds exactly one point) and uniform candidate sets (where the acquisition is maximised).
//!
//! Each use draws from its own ChaCha stream of the seed, so the initial design and every
//! batch's candidates are reproducible independently of each other.
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The random stream `stream` of `seed`.
fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// A Latin hypercube of `n` points in `d` dimensions: the best of a few seeded draws by the
/// smallest pairwise distance (maximin), so that the strata are also spread in the plane.
pub fn latin_hypercube(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut r = rng(seed, 0);
    let mut best: Option<(f64, Vec<Vec<f64>>)> = None;
    for _ in 0..50 {
        let mut pts = vec![vec![0.0; d]; n];
        for dim in 0..d {
            let mut strata: Vec<usize> = (0..n).collect();
            strata.shuffle(&mut r);
            for (p, s) in pts.iter_mut().zip(strata) {
                p[dim] = (s as f64 + r.gen::<f64>()) / n as f64;
            }
        }
        let spread = min_distance(&pts);
        if best.as_ref().is_none_or(|(b, _)| spread > *b) {
            best = Some((spread, pts));
        }
    }
    best.map(|(_, p)| p).unwrap_or_default()
}

/// The smallest distance between two of the points (infinity for fewer than two).
fn min_distance(pts: &[Vec<f64>]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..pts.len() {
        for j in 0..i {
            let d: f64 = pts[i]
                .iter()
                .zip(&pts[j])
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            m = m.min(d.sqrt());
        }
    }
    m
}

/// `n` uniform points in `d` dimensions from stream `stream` of `seed`.
pub fn uniform(n: usize, d: usize, seed: u64, stream: u64) -> Vec<Vec<f64>> {
    let mut r = rng(seed, stream);
    (0..n)
        .map(|_| (0..d).map(|_| r.gen::<f64>()).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stratum_of_every_axis_holds_one_point() {
        for (n, d) in [(6, 2), (10, 3), (1, 1)] {
            let pts = latin_hypercube(n, d, 7);
            assert_eq!(pts.len(), n);
            for dim in 0..d {
                let mut strata: Vec<usize> = pts
                    .iter()
                    .map(|p| {
                        assert!((0.0..1.0).contains(&p[dim]));
                        (p[dim] * n as f64) as usize
                    })
                    .collect();
                strata.sort();
                assert_eq!(strata, (0..n).collect::<Vec<_>>(), "axis {dim}");
            }
        }
    }

    #[test]
    fn designs_repeat_with_the_seed_and_change_with_it() {
        assert_eq!(latin_hypercube(6, 2, 1), latin_hypercube(6, 2, 1));
        assert_ne!(latin_hypercube(6, 2, 1), latin_hypercube(6, 2, 2));
        assert_eq!(uniform(5, 2, 1, 3), uniform(5, 2, 1, 3));
        assert_ne!(uniform(5, 2, 1, 3), uniform(5, 2, 1, 4));
    }

    #[test]
    fn the_maximin_choice_spreads_the_points() {
        // Six points in the unit square: a single random hypercube often puts two within 0.1;
        // the best of 50 keeps them well apart.
        let pts = latin_hypercube(6, 2, 3);
        assert!(min_distance(&pts) > 0.2, "{}", min_distance(&pts));
    }
}
