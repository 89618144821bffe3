//! How many neighbour rebuilds another rebuild rule would need, on the engine's own trajectory.
//!
//! `cargo run --release -p repose-dem --example rebuild_criteria -- --load pack4mm.bin
//! [--steps K] [--collapse] [--budgets 0.001,0.002,...]`
//!
//! Runs the saved packing (see `steps.rs --save`) one step at a time and, beside the engine's own
//! rule (rebuild when a grain has moved more than skin/2 since the last rebuild), follows shadow
//! rules on the same trajectory, each with its own reference positions reset whenever it fires:
//!
//! - `global`: the engine's rule, replayed (its count checks the replay: it must equal the
//!   engine's rebuilds);
//! - `local B`: a grid of cells of size 2 r_max + skin + B over the reference positions; rebuild
//!   when a grain has moved more than (skin + B)/2, or when, in the 3×3×3 cells around any cell,
//!   the displacements since the reference spread by skin or more (the Euclidean norm of their
//!   per-axis ranges). Both are safe: a pair not in a list built with the skin at the reference
//!   can touch only after its two grains' displacements differ by the skin; grains in cells that
//!   are not neighbours were at least 2 r_max + skin + B apart, and the first test bounds their
//!   difference by skin + B. Grains moving together (a falling stream, a sliding layer) thus
//!   need no new list however far they go, up to (skin + B)/2.
//!
//! Prints one line per rule: its rebuilds in the K steps. The wall lists would need the same
//! budget (their candidates taken within r + (skin + B)/2 + skin/2): that costs wall tests, not
//! rebuilds, and is not counted here.

use glam::DVec3;
use repose_dem::sim::Sim;

fn arg<T: std::str::FromStr>(args: &[String], flag: &str) -> Option<T> {
    let k = args.iter().position(|a| a == flag)?;
    args.get(k + 1)?.parse().ok()
}

/// One shadow rule's state: reference positions by grain id, check cells by id.
struct Shadow {
    budget: Option<f64>,
    x_ref: Vec<DVec3>,
    cell: Vec<u32>,
    dims: [usize; 3],
    fired: u64,
}

impl Shadow {
    fn new(budget: Option<f64>, sim: &Sim) -> Shadow {
        let mut s = Shadow {
            budget,
            x_ref: Vec::new(),
            cell: Vec::new(),
            dims: [1; 3],
            fired: 0,
        };
        s.reset(sim);
        s
    }

    fn reset(&mut self, sim: &Sim) {
        let p = &sim.particles;
        let n_id = p.id.iter().max().map_or(0, |&m| m as usize + 1);
        self.x_ref.resize(n_id.max(self.x_ref.len()), DVec3::ZERO);
        self.cell.resize(self.x_ref.len(), 0);
        for (k, &id) in p.id.iter().enumerate() {
            self.x_ref[id as usize] = p.x[k];
        }
        let Some(b) = self.budget else { return };
        let r_max = p.radius.iter().fold(0.0f64, |a, &r| a.max(r));
        let size = 2.0 * r_max + sim.params.skin + b;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for x in &p.x {
            lo = lo.min(*x);
            hi = hi.max(*x);
        }
        let dims = ((hi - lo) / size).floor().as_uvec3();
        self.dims = [
            dims.x as usize + 1,
            dims.y as usize + 1,
            dims.z as usize + 1,
        ];
        for (k, &id) in p.id.iter().enumerate() {
            let c = ((p.x[k] - lo) / size).floor().as_uvec3();
            self.cell[id as usize] =
                ((c.z as usize * self.dims[1] + c.y as usize) * self.dims[0] + c.x as usize) as u32;
        }
    }

    /// Whether the rule asks for a rebuild now.
    fn fires(&self, sim: &Sim) -> bool {
        let p = &sim.particles;
        let skin = sim.params.skin;
        let d = |k: usize| p.x[k] - self.x_ref[p.id[k] as usize];
        let d_max = (0..p.len()).map(|k| d(k).length()).fold(0.0, f64::max);
        let Some(b) = self.budget else {
            return d_max > 0.5 * skin;
        };
        if d_max > 0.5 * (skin + b) {
            return true;
        }
        // per-cell bounding boxes of the displacements, then over each cell's 27 neighbours
        let mut boxes: std::collections::HashMap<u32, (DVec3, DVec3)> = Default::default();
        for k in 0..p.len() {
            let e = boxes
                .entry(self.cell[p.id[k] as usize])
                .or_insert((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)));
            e.0 = e.0.min(d(k));
            e.1 = e.1.max(d(k));
        }
        let [nx, ny, nz] = self.dims;
        boxes.keys().any(|&c| {
            let c = c as usize;
            let (x, y, z) = (c % nx, (c / nx) % ny, c / (nx * ny));
            let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for zz in z.saturating_sub(1)..(z + 2).min(nz) {
                for yy in y.saturating_sub(1)..(y + 2).min(ny) {
                    for xx in x.saturating_sub(1)..(x + 2).min(nx) {
                        if let Some(b) = boxes.get(&(((zz * ny + yy) * nx + xx) as u32)) {
                            lo = lo.min(b.0);
                            hi = hi.max(b.1);
                        }
                    }
                }
            }
            (hi - lo).length() >= skin
        })
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let f: String = arg(&args, "--load").expect("--load FILE (a packing saved by steps --save)");
    let bytes = std::fs::read(&f).expect("cannot read the packing");
    let mut sim: Sim = bincode::deserialize(&bytes).expect("not a saved packing");
    sim.resync().expect("resync");
    if args.iter().any(|a| a == "--collapse") {
        sim.set_wall_active(1, false);
    }
    let steps: u64 = arg(&args, "--steps").unwrap_or(2000);
    let budgets: Vec<f64> = arg::<String>(&args, "--budgets")
        .unwrap_or_else(|| "0.001,0.002,0.004,0.008".into())
        .split(',')
        .map(|v| v.parse().expect("--budgets: metres, comma-separated"))
        .collect();
    let mut rules: Vec<Shadow> = std::iter::once(None)
        .chain(budgets.iter().map(|&b| Some(b)))
        .map(|b| Shadow::new(b, &sim))
        .collect();
    let r0 = sim.rebuild_count();
    for _ in 0..steps {
        sim.run(1).expect("step");
        for r in rules.iter_mut() {
            if r.fires(&sim) {
                r.fired += 1;
                r.reset(&sim);
            }
        }
    }
    println!(
        "steps {steps} grains {} skin {} m: engine {} rebuilds",
        sim.particles.len(),
        sim.params.skin,
        sim.rebuild_count() - r0
    );
    for r in &rules {
        match r.budget {
            None => println!("global (replayed): {} rebuilds", r.fired),
            Some(b) => println!("local, budget {:.1} mm: {} rebuilds", b * 1e3, r.fired),
        }
    }
}
