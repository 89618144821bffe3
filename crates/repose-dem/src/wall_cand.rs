//! Per-wall candidate lists for the particle–wall pass.
//!
//! At each neighbour rebuild (and whenever a wall has moved too far since) every particle gets a
//! bit per wall saying whether it may touch that wall before the lists are rebuilt; the force pass
//! skips the contact test for the others. The lists only ever skip pairs that
//! [`WallShape::contact`] would answer `None` for, and inactive walls (which have no contacts), so
//! forces and histories are bit-identical to testing every wall.
//!
//! Why that holds: a particle is a candidate when its distance to the wall surface, at its
//! reference position `x_ref` (the positions of the last neighbour rebuild) and the wall's position
//! when the lists were built, is below `r + m + skin/2` (plus a round-off margin). Between
//! rebuilds a particle stays within m of `x_ref` (the rebuild rule: m = skin/2, or (skin + B)/2
//! with a rebuild budget B, see [`crate::rebuild_rule`]), and the lists are
//! rebuilt as soon as a wall has moved by more than skin/2 (a lifted cylinder) or changed in any
//! other way, so a non-candidate is still farther than `r` from the wall. Particles whose wall
//! history is touching when the lists are built are candidates too (so that the history is reset
//! exactly as the full test would), and so is any particle whose position is not finite.

use glam::DVec3;
use rayon::prelude::*;

use crate::wall::{Wall, WallShape};

/// Euclidean distance from `x` to the surface of `shape` (the set [`WallShape::contact`] tests
/// against: the plane, the filled disc, the finite cylinder shell). For a plane whose normal is
/// not a unit vector it is |(x − p)·n| / max(1, |n|): contact still implies distance < r, and it
/// still changes by no more than x moves.
pub fn shell_distance(shape: &WallShape, x: DVec3) -> f64 {
    match *shape {
        WallShape::Plane { point, normal } => {
            (x - point).dot(normal).abs() / normal.length().max(1.0)
        }
        WallShape::Disc { center, radius } => {
            let rho = ((x.x - center.x).powi(2) + (x.y - center.y).powi(2)).sqrt();
            let dz = x.z - center.z;
            if rho <= radius {
                dz.abs()
            } else {
                (rho - radius).hypot(dz)
            }
        }
        WallShape::Cylinder {
            center_xy,
            radius,
            z_min,
            z_max,
        } => {
            let rho = ((x.x - center_xy[0]).powi(2) + (x.y - center_xy[1]).powi(2)).sqrt();
            let dz = if x.z > z_max {
                x.z - z_max
            } else if x.z < z_min {
                z_min - x.z
            } else {
                0.0
            };
            (rho - radius).hypot(dz)
        }
    }
}

/// How far any point of the surface of `old` may be from `new` (an upper bound), when `new` is
/// `old` translated (the cylinder's ends may move independently); `None` for any other change.
pub fn displacement(old: &WallShape, new: &WallShape) -> Option<f64> {
    match (old, new) {
        (
            WallShape::Plane { point, normal },
            WallShape::Plane {
                point: p2,
                normal: n2,
            },
        ) if normal == n2 => Some((*p2 - *point).length() * normal.length()),
        (
            WallShape::Disc { center, radius },
            WallShape::Disc {
                center: c2,
                radius: r2,
            },
        ) if radius == r2 => Some((*c2 - *center).length()),
        (
            WallShape::Cylinder {
                center_xy,
                radius,
                z_min,
                z_max,
            },
            WallShape::Cylinder {
                center_xy: c2,
                radius: r2,
                z_min: lo2,
                z_max: hi2,
            },
        ) if radius == r2 => {
            let dz = (lo2 - z_min).abs().max((hi2 - z_max).abs());
            Some(DVec3::new(c2[0] - center_xy[0], c2[1] - center_xy[1], dz).length())
        }
        _ => None,
    }
}

/// Walls beyond this index are always tested.
const MAX_WALLS: usize = 64;

/// Candidate bits per particle and the wall positions they were built for.
#[derive(Clone, Debug, Default)]
pub struct WallCandidates {
    mask: Vec<u64>,
    shapes: Vec<WallShape>,
    /// Which walls were active (an inactive wall has no candidates).
    active: Vec<bool>,
    half_skin: f64,
    max_move: f64,
    valid: bool,
}

impl WallCandidates {
    /// Forget the lists (after a neighbour rebuild: new order, new reference positions).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Whether the lists still hold for `n` particles, `walls`, this skin and this largest particle
    /// move: each wall only translated, by at most skin/2, since they were built, and none
    /// switched on or off.
    pub fn is_current(&self, walls: &[Wall], n: usize, half_skin: f64, max_move: f64) -> bool {
        self.valid
            && self.mask.len() == n
            && self.shapes.len() == walls.len()
            && self.active.iter().zip(walls).all(|(&a, w)| a == w.active)
            && self.half_skin == half_skin
            && self.max_move == max_move
            && self
                .shapes
                .iter()
                .zip(walls)
                .all(|(s, w)| displacement(s, &w.shape).is_some_and(|d| d <= half_skin))
    }

    /// Build the lists from the reference positions `x_ref` (within `max_move` of the particles
    /// until the next neighbour rebuild: skin/2 under the classic rule, see
    /// [`crate::rebuild_rule`]); `touching(p, k)`: particle p's history with wall k is touching.
    pub fn build(
        &mut self,
        walls: &[Wall],
        x_ref: &[DVec3],
        radius: &[f64],
        touching: impl Fn(usize, usize) -> bool + Sync,
        half_skin: f64,
        max_move: f64,
    ) {
        // in parallel (an indexed collect: the same bits whatever the thread count)
        self.mask = x_ref
            .par_iter()
            .zip(radius)
            .enumerate()
            .with_min_len(2048)
            .map(|(p, (&x, &r))| {
                // round-off margin, far above the error of either distance computation
                let tol = 1e-3 * half_skin + 1e-9 * (1.0 + x.abs().max_element());
                let reach = r + max_move + half_skin + tol;
                let mut m = 0u64;
                for (k, w) in walls.iter().enumerate().take(MAX_WALLS) {
                    let d = shell_distance(&w.shape, x);
                    let near = d < reach || d.is_nan(); // a NaN distance keeps the particle
                    if w.active && (near || touching(p, k) || !x.is_finite()) {
                        m |= 1 << k;
                    }
                }
                m
            })
            .collect();
        self.shapes = walls.iter().map(|w| w.shape.clone()).collect();
        self.active = walls.iter().map(|w| w.active).collect();
        self.half_skin = half_skin;
        self.max_move = max_move;
        self.valid = true;
    }

    /// Whether particle `p` may touch wall `k` (always true for walls beyond the 64th).
    #[inline]
    pub fn may_touch(&self, p: usize, k: usize) -> bool {
        #[cfg(test)]
        if TEST_ALL_WALLS.load(std::sync::atomic::Ordering::Relaxed) {
            return true;
        }
        self.listed(p, k)
    }

    /// Whether particle `p` may touch any wall (a wall beyond the 64th always may).
    #[inline]
    pub fn may_touch_any(&self, p: usize) -> bool {
        #[cfg(test)]
        if TEST_ALL_WALLS.load(std::sync::atomic::Ordering::Relaxed) {
            return true;
        }
        self.mask[p] != 0 || self.shapes.len() > MAX_WALLS
    }

    /// Number of the active `walls` particle `p` may touch.
    pub fn count(&self, p: usize, walls: &[Wall]) -> u32 {
        // only active walls have candidate bits; walls beyond the 64th are always tested
        let beyond = walls.iter().skip(MAX_WALLS).filter(|w| w.active).count();
        self.mask[p].count_ones() + beyond as u32
    }

    /// Whether particle `p` is on wall `k`'s list (what [`WallCandidates::may_touch`] answers
    /// outside the tests that switch the lists off).
    #[inline]
    fn listed(&self, p: usize, k: usize) -> bool {
        k >= MAX_WALLS || (self.mask[p] >> k) & 1 != 0
    }
}

/// Unit tests only: test every wall (the reference the lists are compared with). Other tests
/// running meanwhile are unaffected, since the lists do not change any result.
#[cfg(test)]
static TEST_ALL_WALLS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn shapes() -> Vec<WallShape> {
        vec![
            WallShape::Plane {
                point: DVec3::new(0.0, 0.0, -0.01),
                normal: DVec3::new(0.1, -0.2, 1.0).normalize(),
            },
            WallShape::Disc {
                center: DVec3::new(0.001, -0.002, 0.0),
                radius: 0.03,
            },
            WallShape::Cylinder {
                center_xy: [0.0005, 0.0],
                radius: 0.02,
                z_min: 0.001,
                z_max: 0.05,
            },
        ]
    }

    fn rand3(r: &mut ChaCha8Rng, s: f64) -> DVec3 {
        DVec3::new(r.gen_range(-s..s), r.gen_range(-s..s), r.gen_range(-s..s))
    }

    /// A random vector of length ≤ `s`.
    fn within(r: &mut ChaCha8Rng, s: f64) -> DVec3 {
        let v = rand3(r, 1.0);
        v.normalize_or_zero() * r.gen_range(0.0..=s)
    }

    #[test]
    fn distance_matches_contact() {
        // contact ⇔ distance < r, away from round-off at the boundary
        let mut r = ChaCha8Rng::seed_from_u64(1);
        for s in shapes() {
            let mut hits = 0;
            for _ in 0..20_000 {
                let x = rand3(&mut r, 0.06);
                let rad = r.gen_range(0.5e-3..5e-3);
                let d = shell_distance(&s, x);
                if (d - rad).abs() < 1e-12 {
                    continue;
                }
                let c = s.contact(x, rad);
                assert_eq!(c.is_some(), d < rad, "{s:?} at {x}: d = {d}, r = {rad}");
                hits += usize::from(c.is_some());
            }
            assert!(hits > 100, "{s:?}: only {hits} contacts sampled");
        }
    }

    #[test]
    fn non_candidates_never_touch_after_allowed_motion() {
        // particles move ≤ skin/2 from x_ref (the classic rule) or ≤ (skin + B)/2 (a rebuild
        // budget B = 1 mm), walls translate ≤ skin/2: a particle left out is never in contact
        for max_move in [2e-4, 7e-4] {
            non_candidates_never_touch(max_move);
        }
    }

    fn non_candidates_never_touch(max_move: f64) {
        let mut r = ChaCha8Rng::seed_from_u64(2);
        let half_skin = 2e-4;
        let walls: Vec<Wall> = shapes()
            .into_iter()
            .map(|shape| Wall {
                shape,
                material: 0,
                velocity: DVec3::ZERO,
                active: true,
            })
            .collect();
        let n = 20_000;
        let x_ref: Vec<DVec3> = (0..n).map(|_| rand3(&mut r, 0.06)).collect();
        let radius: Vec<f64> = (0..n).map(|_| r.gen_range(0.5e-3..3e-3)).collect();
        let mut c = WallCandidates::default();
        c.build(&walls, &x_ref, &radius, |_, _| false, half_skin, max_move);
        assert!(c.is_current(&walls, n, half_skin, max_move));
        assert!(!c.is_current(&walls, n, half_skin, 2.0 * max_move));
        let mut skipped = 0;
        for trial in 0..20 {
            let mut moved = walls.clone();
            for w in &mut moved {
                // (just inside the limit: the lists expire beyond it, up to round-off)
                let d = if trial % 2 == 0 {
                    within(&mut r, 0.999 * half_skin)
                } else {
                    DVec3::new(0.0, 0.0, 0.999 * half_skin) // a lifted cylinder
                };
                w.shape.translate(d);
            }
            assert!(c.is_current(&moved, n, half_skin, max_move));
            for p in 0..n {
                let x = x_ref[p] + within(&mut r, max_move);
                for (k, w) in moved.iter().enumerate() {
                    // (`listed`: another test may switch `may_touch` to every wall meanwhile)
                    if !c.listed(p, k) {
                        skipped += 1;
                        assert!(w.shape.contact(x, radius[p]).is_none(), "p {p} wall {k}");
                    }
                }
            }
        }
        assert!(skipped > 100_000, "the lists prune little: {skipped}");
    }

    #[test]
    fn simulation_with_lists_is_bit_identical_to_testing_every_wall() {
        // an unsettled packing with random velocities (grains fly into the plate and the
        // cylinder, frequent rebuilds) and the cylinder lifted fast, so that the lists also
        // expire by wall motion (every ~0.2 mm); grains flow out under the rim
        let mut base = crate::packing::settled_packing(600, 0.0).expect("packing");
        let mut r = ChaCha8Rng::seed_from_u64(3);
        for v in &mut base.particles.v {
            *v = rand3(&mut r, 0.5);
        }
        let run = |all: bool| {
            TEST_ALL_WALLS.store(all, std::sync::atomic::Ordering::Relaxed);
            let mut sim = base.clone();
            sim.set_wall_velocity(1, DVec3::new(0.0, 0.0, 0.1));
            sim.run(1500).expect("run");
            TEST_ALL_WALLS.store(false, std::sync::atomic::Ordering::Relaxed);
            sim
        };
        let (a, b) = (run(true), run(false));
        let bits = |v: &[DVec3]| -> Vec<[u64; 3]> {
            v.iter()
                .map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                .collect()
        };
        let (pa, pb) = (&a.particles, &b.particles);
        assert_eq!(pa.id, pb.id);
        assert_eq!(bits(&pa.x), bits(&pb.x));
        assert_eq!(bits(&pa.v), bits(&pb.v));
        assert_eq!(bits(&pa.omega), bits(&pb.omega));
        assert_eq!(bits(&pa.force), bits(&pb.force));
        assert_eq!(bits(&pa.torque), bits(&pb.torque));
        assert_eq!(a.contact_count(), b.contact_count());
        let lifted = match a.walls[1].shape {
            WallShape::Cylinder { z_min, .. } => z_min,
            _ => unreachable!(),
        };
        assert!(lifted > 2e-3, "the cylinder was lifted by {lifted} m only");
    }

    #[test]
    fn lists_expire_on_large_motion_or_other_changes() {
        let half_skin = 2e-4;
        let walls: Vec<Wall> = shapes()
            .into_iter()
            .map(|shape| Wall {
                shape,
                material: 0,
                velocity: DVec3::ZERO,
                active: true,
            })
            .collect();
        let x = vec![DVec3::new(0.0, 0.0, 0.02), DVec3::new(0.5, 0.5, 0.5)];
        let rad = vec![1e-3, 1e-3];
        let mut c = WallCandidates::default();
        assert!(!c.is_current(&walls, 2, half_skin, half_skin));
        // the far particle is kept for wall 1 because its history says touching
        let build = |c: &mut WallCandidates, w: &[Wall]| {
            c.build(w, &x, &rad, |p, k| p == 1 && k == 1, half_skin, half_skin)
        };
        build(&mut c, &walls);
        // `listed`, not `may_touch`: another test may switch the lists off meanwhile
        assert!(c.listed(1, 1) && !c.listed(1, 0) && !c.listed(1, 2));
        assert_eq!(c.count(1, &walls), 1);
        assert!(c.is_current(&walls, 2, half_skin, half_skin));
        assert!(
            !c.is_current(&walls, 3, half_skin, half_skin),
            "particle count"
        );
        assert!(
            !c.is_current(&walls, 2, 2.0 * half_skin, 2.0 * half_skin),
            "skin"
        );
        let mut w = walls.clone();
        w[2].shape.translate(DVec3::new(0.0, 0.0, 1.01 * half_skin));
        assert!(!c.is_current(&w, 2, half_skin, half_skin), "moved too far");
        let mut w = walls.clone();
        if let WallShape::Cylinder { radius, .. } = &mut w[2].shape {
            *radius += 1e-9;
        }
        assert!(!c.is_current(&w, 2, half_skin, half_skin), "resized");
        assert!(
            !c.is_current(&walls[..2], 2, half_skin, half_skin),
            "wall removed"
        );
        // an inactive wall has no candidates, and switching a wall on or off expires the lists
        let mut w = walls.clone();
        w[1].active = false;
        assert!(!c.is_current(&w, 2, half_skin, half_skin), "switched off");
        build(&mut c, &w);
        assert!(
            !c.listed(1, 1) && c.mask[1] == 0 && c.count(1, &w) == 0,
            "an inactive wall's candidate"
        );
        assert!(c.is_current(&w, 2, half_skin, half_skin));
        assert!(
            !c.is_current(&walls, 2, half_skin, half_skin),
            "switched on"
        );
        build(&mut c, &walls);
        assert!(c.is_current(&walls, 2, half_skin, half_skin));
        c.invalidate();
        assert!(!c.is_current(&walls, 2, half_skin, half_skin));
        // a non-finite position is always a candidate
        let x = vec![DVec3::new(f64::NAN, 0.0, 0.0)];
        c.build(&walls, &x, &rad[..1], |_, _| false, half_skin, half_skin);
        assert!((0..3).all(|k| c.may_touch(0, k)));
    }
}
