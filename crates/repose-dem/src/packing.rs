//! A reproducible dense packing of 4 mm coke grains in the standard cylinder, the common
//! starting state of the step bench (`benches/step.rs`) and the fixed-work runner
//! (`examples/steps.rs`, used by `benches/vs_liggghts.sh`).
use crate::error::SimError;
use crate::material::{CdtNormalise, Material, MaterialTable, PairProps, RollingModel};
use crate::particles::Particles;
use crate::sim::{Sim, SimParams};
use crate::timestep::{rayleigh_time, DEFAULT_DT_FRACTION};
use crate::wall::{Wall, WallShape};
use glam::DVec3;
use rand::{Rng, SeedableRng};

/// Grains on a jittered lattice in the 100 mm cylinder, settled under gravity for `settle_s`.
pub fn settled_packing(n: usize, settle_s: f64) -> Result<Sim, SimError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (r, rc) = (0.002, 0.05);
    let step = 2.2 * r;
    let mut p = Particles::default();
    let mut k = 0u64;
    'fill: for l in 0.. {
        for i in -12i32..=12 {
            for j in -12i32..=12 {
                let x = DVec3::new(i as f64 * step, j as f64 * step, r + l as f64 * step);
                if (x.x * x.x + x.y * x.y).sqrt() + r + 0.1 * r > rc {
                    continue;
                }
                let jitter = DVec3::new(rng.gen(), rng.gen(), 0.0) * (0.1 * r);
                p.push(k, 0, r, 2120.0, x + jitter, DVec3::ZERO, DVec3::ZERO);
                k += 1;
                if k as usize == n {
                    break 'fill;
                }
            }
        }
    }
    let mat = Material {
        density: 2120.0,
        youngs_modulus: 5e6,
        poisson_ratio: 0.3,
    };
    let t = MaterialTable::single(
        mat,
        PairProps {
            restitution: 0.1,
            friction: 0.6,
            rolling_friction: 0.3,
            rolling_damping: 0.3,
        },
    );
    let wall = |shape| Wall {
        shape,
        material: 0,
        velocity: DVec3::ZERO,
        active: true,
    };
    let walls = vec![
        wall(WallShape::Disc {
            center: DVec3::ZERO,
            radius: 0.06,
        }),
        wall(WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: rc,
            z_min: 0.0,
            z_max: 0.3,
        }),
    ];
    let dt = DEFAULT_DT_FRACTION * rayleigh_time(r, 2120.0, 5e6, 0.3);
    let mut params = SimParams::new(dt, 0.2 * r);
    params.contact.rolling = RollingModel::Cdt;
    // LIGGGHTS' cdt, so that benches/vs_liggghts.sh runs the same model in both codes
    params.contact.cdt_normalise = CdtNormalise::Full;
    let mut sim = Sim::new(p, walls, t, params)?;
    sim.run((settle_s / dt) as u64)?;
    Ok(sim)
}
