//! The pair kernel: the contact law of [`crate::law`] evaluated on many pairs at once, in SIMD
//! lanes.
//!
//! Pairs go through in blocks of [`BLOCK`]: a cheap scalar pass settles the separated pairs (no
//! force, history reset if it was touching) and lists the overlapping ones, which then run
//! `LANES` at a time through the law instantiated on a lane type ([`F64s`]; in the tail batch the
//! columns the law reads for the model are padded with copies of the last pair, whose results are
//! not stored; lanes never mix). Branches of the law are masks, so every lane runs the same
//! instructions.
//!
//! **Bit-identical to the scalar law.** Each lane performs the same IEEE-754 operations in the
//! same order as the `f64` instance of the law (the same source), so the kernel gives the same
//! bits whatever the instruction set; the tests below check force, torques and the whole updated
//! history bit for bit on thousands of random contacts on every instruction set the machine offers
//! (and name the ones it lacks).
//!
//! **Mixed precision** ([`Precision::Mixed`], off by default): the geometry (relative position,
//! overlap, normal, contact-point velocity) is evaluated in `f64` lanes, the law itself in `f32`
//! lanes (twice as many per register); positions, velocities, histories and the force sums stay
//! `f64`.
//!
//! Runtime dispatch: AVX-512F, else AVX2, else the scalar loop (the same batch code compiled for
//! the baseline target, `portable`, is kept and tested but is not faster there; non-x86 targets
//! compile it too). `REPOSE_DEM_KERNEL` = `scalar`, `portable`, `avx2` or `avx512` forces a
//! choice (for benchmarks; an unsupported choice falls back to the best available one).

use std::sync::OnceLock;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::law::{self, Coeffs, Contact};
use crate::material::{ContactModel, PairCoeff};
use crate::real::{F32s, F64s, Real, V3};
use crate::rolling::{RollingLaw, WithRolling, ROLL_MAX};

/// Pairs per block of the scalar separation pass (indices into a block fit a `u16`).
pub const BLOCK: usize = 128;

/// Largest lane count of any kernel.
const MAX_LANES: usize = 16;

/// Which copy of the pair kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The scalar law, one pair at a time.
    Scalar,
    /// The lane kernel compiled for the baseline target.
    Portable,
    /// The lane kernel compiled with AVX2.
    Avx2,
    /// The lane kernel compiled with AVX-512F.
    Avx512,
}

impl Isa {
    /// Every kernel.
    pub const ALL: [Isa; 4] = [Isa::Scalar, Isa::Portable, Isa::Avx2, Isa::Avx512];

    /// Whether this machine can run `self`.
    pub fn supported(self) -> bool {
        match self {
            Isa::Scalar | Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }

    /// The fastest supported kernel: AVX-512F, else AVX2, else the scalar loop (the portable
    /// copy, 2 lanes per SSE2/NEON register, is not faster than the scalar loop).
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|i| i.supported())
            .unwrap_or(Isa::Scalar)
    }

    /// Parse a `REPOSE_DEM_KERNEL` value.
    pub fn parse(s: &str) -> Option<Isa> {
        match s.trim().to_ascii_lowercase().as_str() {
            "scalar" => Some(Isa::Scalar),
            "portable" => Some(Isa::Portable),
            "avx2" => Some(Isa::Avx2),
            "avx512" | "avx512f" => Some(Isa::Avx512),
            _ => None,
        }
    }

    /// Its name, as `REPOSE_DEM_KERNEL` spells it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

/// The kernel the simulation uses: `REPOSE_DEM_KERNEL` if set and supported, else [`Isa::best`].
/// Decided once per process.
pub fn selected() -> Isa {
    static SEL: OnceLock<Isa> = OnceLock::new();
    *SEL.get_or_init(|| {
        std::env::var("REPOSE_DEM_KERNEL")
            .ok()
            .and_then(|s| Isa::parse(&s))
            .filter(|i| i.supported())
            .unwrap_or_else(Isa::best)
    })
}

/// The number type of the pair law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in `f64` (the default; bit-identical on every instruction set).
    #[default]
    Double,
    /// Geometry in `f64`, the contact law in `f32`; positions, velocities, histories and sums `f64`.
    Mixed,
}

/// Force on i and torques on i and j of one pair (j gets −f).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairLoads {
    /// Force on i, N.
    pub f: DVec3,
    /// Torque on i, N·m.
    pub ti: DVec3,
    /// Torque on j, N·m.
    pub tj: DVec3,
}

/// A raw view of an array shared by the members of a team, each touching only the elements the
/// partition gives it (see `crate::step`).
#[derive(Debug)]
pub(crate) struct Ptr<T>(*mut T, usize);

impl<T> Clone for Ptr<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Ptr<T> {}

// SAFETY: a `Ptr` is only dereferenced at indices the partition assigns to one member at a time.
unsafe impl<T: Send> Send for Ptr<T> {}
// SAFETY: as above.
unsafe impl<T: Send> Sync for Ptr<T> {}

impl<T> Ptr<T> {
    /// A view of `v` (which must outlive every use).
    pub(crate) fn new(v: &mut [T]) -> Self {
        Ptr(v.as_mut_ptr(), v.len())
    }

    /// The first element's address.
    pub(crate) fn as_ptr(self) -> *mut T {
        self.0
    }

    /// Length.
    pub(crate) fn len(self) -> usize {
        self.1
    }
}

impl<T: Copy> Ptr<T> {
    /// Element `k`.
    ///
    /// # Safety
    /// `k` < length, and no other member writes element `k` now.
    #[inline(always)]
    pub(crate) unsafe fn get(self, k: usize) -> T {
        debug_assert!(k < self.1);
        *self.0.add(k)
    }

    /// Write element `k`.
    ///
    /// # Safety
    /// `k` < length, and no other member reads or writes element `k` now.
    #[inline(always)]
    pub(crate) unsafe fn set(self, k: usize, v: T) {
        debug_assert!(k < self.1);
        *self.0.add(k) = v;
    }
}

/// What the kernel reads and writes: particle state, the pair list and its histories.
pub(crate) struct View<'a> {
    /// Positions (read by the kernel, written by the owner's drift).
    pub x: Ptr<DVec3>,
    /// Velocities.
    pub v: Ptr<DVec3>,
    /// Spins.
    pub omega: Ptr<DVec3>,
    /// Radii.
    pub radius: &'a [f64],
    /// Masses.
    pub mass: &'a [f64],
    /// Moments of inertia.
    pub inertia: &'a [f64],
    /// Material indices.
    pub material: &'a [u16],
    /// The half list, sorted by (i, j).
    pub pairs: &'a [[u32; 2]],
    /// Pair history: touching at the last evaluation.
    pub touching: Ptr<bool>,
    /// Pair history: tangential displacement.
    pub xi: Ptr<DVec3>,
    /// Pair history: the rolling model's values, `roll_stride` per pair.
    pub roll: Ptr<f64>,
    /// Rolling history values per pair.
    pub roll_stride: usize,
    /// Coefficients per material pair (row-major `n_mat`²).
    pub coeffs: &'a [PairCoeff],
    /// γt/γn per material pair.
    pub gt_ratio: &'a [f64],
    /// Number of materials.
    pub n_mat: usize,
    /// Model options.
    pub model: ContactModel,
    /// Synchronized Verlet kinematics.
    pub sync: bool,
    /// Time step (0: evaluate without advancing histories).
    pub dt: f64,
    /// Number type of the law.
    pub precision: Precision,
    /// Kernel.
    pub isa: Isa,
}

/// Narrowing from the geometry's lanes to the law's lanes.
pub(crate) trait Narrow<L: Real>: Real {
    /// Each lane converted.
    fn narrow(self) -> L;
}

impl Narrow<f64> for f64 {
    #[inline(always)]
    fn narrow(self) -> f64 {
        self
    }
}

impl Narrow<f32> for f64 {
    #[inline(always)]
    fn narrow(self) -> f32 {
        self as f32
    }
}

impl<const N: usize> Narrow<F64s<N>> for F64s<N> {
    #[inline(always)]
    fn narrow(self) -> F64s<N> {
        self
    }
}

impl<const N: usize> Narrow<F32s<N>> for F64s<N> {
    #[inline(always)]
    fn narrow(self) -> F32s<N> {
        F32s(self.0.map(|x| x as f32))
    }
}

#[inline(always)]
fn narrow3<G: Narrow<L>, L: Real>(v: V3<G>) -> V3<L> {
    V3::new(v.x.narrow(), v.y.narrow(), v.z.narrow())
}

/// Capacity of a block's staging columns: a block plus one batch of padding.
const CAP: usize = BLOCK + MAX_LANES;

/// One staged value per overlapping pair of a block.
type Col = [f64; CAP];

/// The overlapping pairs of a block in structure of arrays: the law's inputs, gathered once per
/// block (so that each batch reads whole vectors), then its outputs.
pub(crate) struct Block {
    /// Overlapping pairs staged.
    n: usize,
    k: [u32; CAP],
    i: [u32; CAP],
    j: [u32; CAP],
    at: [u16; CAP],
    d: [Col; 3],
    dv: [Col; 3],
    wi: [Col; 3],
    wj: [Col; 3],
    xi: [Col; 3],
    roll: [Col; ROLL_MAX],
    ri: Col,
    rj: Col,
    mi: Col,
    mj: Col,
    ir: Col,
    coef: [Col; 7],
    f: [Col; 3],
    ti: [Col; 3],
    tj: [Col; 3],
}

impl Block {
    /// A boxed block (it is large: keep it off the stack).
    pub(crate) fn boxed() -> Box<Block> {
        let z = [0.0; CAP];
        Box::new(Block {
            n: 0,
            k: [0; CAP],
            i: [0; CAP],
            j: [0; CAP],
            at: [0; CAP],
            d: [z; 3],
            dv: [z; 3],
            wi: [z; 3],
            wj: [z; 3],
            xi: [z; 3],
            roll: [z; ROLL_MAX],
            ri: z,
            rj: z,
            mi: z,
            mj: z,
            ir: z,
            coef: [z; 7],
            f: [z; 3],
            ti: [z; 3],
            tj: [z; 3],
        })
    }

    /// Number of overlapping pairs of the last [`Block::eval`].
    #[inline(always)]
    pub(crate) fn live(&self) -> usize {
        self.n
    }

    /// Overlapping pair `m`: (i, j, its position in the evaluated list).
    #[inline(always)]
    pub(crate) fn pair(&self, m: usize) -> (usize, usize, usize) {
        (self.i[m] as usize, self.j[m] as usize, self.at[m] as usize)
    }

    /// Loads of overlapping pair `m`.
    #[inline(always)]
    pub(crate) fn loads(&self, m: usize) -> PairLoads {
        let v = |c: &[Col; 3]| DVec3::new(c[0][m], c[1][m], c[2][m]);
        PairLoads {
            f: v(&self.f),
            ti: v(&self.ti),
            tj: v(&self.tj),
        }
    }

    /// Evaluate pairs `ks` (at most [`BLOCK`] pair indices) with the view's kernel: separated
    /// pairs get their history reset (if it was touching) and are left out; the overlapping
    /// ones, in the order of `ks`, are then [`Block::pair`] and [`Block::loads`] `0..live()`,
    /// with their histories advanced.
    ///
    /// # Safety
    /// Indices valid; no other member touches these pairs' histories or writes their particles.
    pub(crate) unsafe fn eval(&mut self, v: &View, ks: &[u32]) {
        debug_assert!(ks.len() <= BLOCK);
        self.separate(v, ks);
        if self.n > 0 {
            v.model.rolling.with(Eval { v, block: self });
        }
    }

    /// Separation pass: stage the overlapping pairs' geometry, reset the separated ones.
    #[inline(always)]
    unsafe fn separate(&mut self, v: &View, ks: &[u32]) {
        let mut n = 0;
        for (q, &k) in ks.iter().enumerate() {
            let [i, j] = *v.pairs.get_unchecked(k as usize);
            let (iu, ju) = (i as usize, j as usize);
            let d = v.x.get(iu) - v.x.get(ju);
            let (ri, rj) = (*v.radius.get_unchecked(iu), *v.radius.get_unchecked(ju));
            let rs = ri + rj;
            let dist2 = d.length_squared();
            // the law's test; `|`, not `||`, and an append instead of a branch: the pattern is
            // random
            let gone = (dist2 >= rs * rs) | (dist2 == 0.0);
            self.k[n] = k;
            self.i[n] = i;
            self.j[n] = j;
            self.at[n] = q as u16;
            self.d[0][n] = d.x;
            self.d[1][n] = d.y;
            self.d[2][n] = d.z;
            self.ri[n] = ri;
            self.rj[n] = rj;
            if gone & v.touching.get(k as usize) {
                reset(v, k as usize); // the pair has just separated
            }
            n += usize::from(!gone);
        }
        self.n = n;
    }

    /// Stage the rest of the law's inputs of the overlapping pairs, padded to a whole batch.
    #[inline(always)]
    unsafe fn gather<R: RollingLaw>(&mut self, v: &View, lanes: usize) {
        let nh = R::HISTORY.len();
        for m in 0..self.n {
            let (i, j, k) = (self.i[m] as usize, self.j[m] as usize, self.k[m] as usize);
            let put = |c: &mut [Col; 3], x: DVec3| {
                c[0][m] = x.x;
                c[1][m] = x.y;
                c[2][m] = x.z;
            };
            put(&mut self.dv, v.v.get(i) - v.v.get(j));
            put(&mut self.wi, v.omega.get(i));
            put(&mut self.wj, v.omega.get(j));
            put(&mut self.xi, v.xi.get(k));
            for h in 0..nh {
                self.roll[h][m] = v.roll.get(k * v.roll_stride + h);
            }
            let (mi, mj) = (*v.mass.get_unchecked(i), *v.mass.get_unchecked(j));
            self.mi[m] = mi;
            self.mj[m] = mj;
            if R::NEEDS_INERTIA {
                let (ri, rj) = (self.ri[m], self.rj[m]);
                let a = *v.inertia.get_unchecked(i) + mi * ri * ri;
                let b = *v.inertia.get_unchecked(j) + mj * rj * rj;
                self.ir[m] = a * b / (a + b);
            }
            if v.n_mat > 1 {
                let q = *v.material.get_unchecked(i) as usize * v.n_mat
                    + *v.material.get_unchecked(j) as usize;
                let c = v.coeffs.get_unchecked(q);
                let row = [
                    c.e_star,
                    c.g_star,
                    c.damping,
                    c.mu_s,
                    c.mu_r,
                    c.eta_r,
                    *v.gt_ratio.get_unchecked(q),
                ];
                for (col, x) in self.coef.iter_mut().zip(row) {
                    col[m] = x;
                }
            }
        }
        // pad the last batch with copies of the last pair (results not used): the columns the
        // law reads for this model (lanes are independent, so the others' padding is never seen)
        let (n, end) = (self.n, self.n.next_multiple_of(lanes));
        if end > n {
            let pad = |c: &mut Col| {
                let x = c[n - 1];
                c[n..end].fill(x);
            };
            for c in [
                &mut self.d,
                &mut self.dv,
                &mut self.wi,
                &mut self.wj,
                &mut self.xi,
            ] {
                c.iter_mut().for_each(pad);
            }
            self.roll[..nh].iter_mut().for_each(pad);
            if v.n_mat > 1 {
                self.coef.iter_mut().for_each(pad);
            }
            for c in [&mut self.ri, &mut self.rj, &mut self.mi, &mut self.mj] {
                pad(c);
            }
            if R::NEEDS_INERTIA {
                pad(&mut self.ir);
            }
        }
    }

    /// Write the advanced histories back.
    #[inline(always)]
    unsafe fn scatter_history<R: RollingLaw>(&self, v: &View) {
        for m in 0..self.n {
            let k = self.k[m] as usize;
            v.xi.set(k, DVec3::new(self.xi[0][m], self.xi[1][m], self.xi[2][m]));
            for h in 0..R::HISTORY.len() {
                v.roll.set(k * v.roll_stride + h, self.roll[h][m]);
            }
            v.touching.set(k, true);
        }
    }

    /// The law on staged pairs `s..s + L::LANES`: geometry in `G`, the law in `L` (the same type
    /// unless mixed precision); outputs and histories written back into the columns.
    #[inline(always)]
    fn batch<G: Narrow<L>, L: Real, R: RollingLaw>(&mut self, v: &View, s: usize) {
        let ld = |c: &Col| G::from_f64s(&c[s..]);
        let ld3 = |c: &[Col; 3]| V3::new(ld(&c[0]), ld(&c[1]), ld(&c[2]));
        let (cg, (ci, cj), _) = law::pair_contact::<G>(
            ld3(&self.d),
            (ld(&self.ri), ld(&self.rj)),
            ld3(&self.dv),
            (ld3(&self.wi), ld3(&self.wj)),
            (ld(&self.mi), ld(&self.mj)),
            ld(&self.ir),
            v.sync,
            G::splat(v.dt),
        );
        let c = Contact::<L> {
            n: narrow3(cg.n),
            n_kin: narrow3(cg.n_kin),
            delta: cg.delta.narrow(),
            v_rel: narrow3(cg.v_rel),
            omega_rel: narrow3(cg.omega_rel),
            r_eff: cg.r_eff.narrow(),
            m_eff: cg.m_eff.narrow(),
            i_r: cg.i_r.narrow(),
        };
        let ll = |c: &Col| L::from_f64s(&c[s..]);
        let k = if v.n_mat == 1 {
            Coeffs::splat(&v.coeffs[0], v.gt_ratio[0])
        } else {
            let c = &self.coef;
            Coeffs {
                e_star: ll(&c[0]),
                g_star: ll(&c[1]),
                damping: ll(&c[2]),
                mu_s: ll(&c[3]),
                mu_r: ll(&c[4]),
                eta_r: ll(&c[5]),
                gt_ratio: ll(&c[6]),
            }
        };
        let mut xi = V3::new(ll(&self.xi[0]), ll(&self.xi[1]), ll(&self.xi[2]));
        let mut roll: [L; ROLL_MAX] = std::array::from_fn(|h| ll(&self.roll[h]));
        let f =
            law::contact_law::<L, R>(&c, &k, &v.model, v.sync, L::splat(v.dt), &mut xi, &mut roll);
        let [lf, lti, ltj] = law::pair_loads(&f, c.n, (ci.narrow(), cj.narrow()));
        let st = |x: V3<L>, c: &mut [Col; 3]| {
            x.x.to_f64s(&mut c[0][s..]);
            x.y.to_f64s(&mut c[1][s..]);
            x.z.to_f64s(&mut c[2][s..]);
        };
        st(lf, &mut self.f);
        st(lti, &mut self.ti);
        st(ltj, &mut self.tj);
        st(xi, &mut self.xi);
        for h in 0..R::HISTORY.len() {
            roll[h].to_f64s(&mut self.roll[h][s..]);
        }
    }

    /// Gather, batches of `L::LANES`, history write-back.
    #[inline(always)]
    unsafe fn run<G: Narrow<L>, L: Real, R: RollingLaw>(&mut self, v: &View) {
        self.gather::<R>(v, L::LANES);
        let mut s = 0;
        while s < self.n {
            self.batch::<G, L, R>(v, s);
            s += L::LANES;
        }
        self.scatter_history::<R>(v);
    }
}

/// Forget the history of pair `k` (it has just separated).
///
/// # Safety
/// As [`Block::eval`].
#[inline(always)]
unsafe fn reset(v: &View, k: usize) {
    v.touching.set(k, false);
    v.xi.set(k, DVec3::ZERO);
    for h in 0..v.roll_stride {
        v.roll.set(k * v.roll_stride + h, 0.0);
    }
}

struct Eval<'b, 'v, 'a> {
    v: &'v View<'a>,
    block: &'b mut Block,
}

impl WithRolling for Eval<'_, '_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<R: RollingLaw>(self) {
        // SAFETY: the caller of `Block::eval` upholds its contract.
        unsafe { dispatch::<R>(self.v, self.block) }
    }
}

/// [`Block::run`] with the lane types of the view's kernel and precision.
#[inline(always)]
unsafe fn dispatch<R: RollingLaw>(v: &View, b: &mut Block) {
    match (v.isa, v.precision) {
        (Isa::Scalar, Precision::Double) => b.run::<f64, f64, R>(v),
        (Isa::Scalar, Precision::Mixed) => b.run::<f64, f32, R>(v),
        #[cfg(target_arch = "x86_64")]
        (Isa::Avx512, p) if Isa::Avx512.supported() => avx512::<R>(v, b, p),
        #[cfg(target_arch = "x86_64")]
        (Isa::Avx2, p) if Isa::Avx2.supported() => avx2::<R>(v, b, p),
        (_, Precision::Double) => b.run::<F64s<8>, F64s<8>, R>(v),
        (_, Precision::Mixed) => b.run::<F64s<8>, F32s<8>, R>(v),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R: RollingLaw>(v: &View, b: &mut Block, p: Precision) {
    match p {
        Precision::Double => b.run::<F64s<8>, F64s<8>, R>(v),
        Precision::Mixed => b.run::<F64s<16>, F32s<16>, R>(v),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R: RollingLaw>(v: &View, b: &mut Block, p: Precision) {
    match p {
        Precision::Double => b.run::<F64s<8>, F64s<8>, R>(v),
        Precision::Mixed => b.run::<F64s<8>, F32s<8>, R>(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{CdtNormalise, Material, MaterialTable, PairProps};
    use crate::rolling::RollingModel;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random particles (3 materials) and a pair list mixing touching, separated, coincident
    /// and grazing pairs, with random histories.
    #[derive(Clone)]
    struct World {
        x: Vec<DVec3>,
        v: Vec<DVec3>,
        omega: Vec<DVec3>,
        radius: Vec<f64>,
        mass: Vec<f64>,
        inertia: Vec<f64>,
        material: Vec<u16>,
        coeffs: Vec<PairCoeff>,
        gt_ratio: Vec<f64>,
        n_mat: usize,
        pairs: Vec<[u32; 2]>,
        touching: Vec<bool>,
        xi: Vec<DVec3>,
        roll: Vec<f64>,
    }

    fn materials() -> MaterialTable {
        let m = |e: f64, nu: f64| Material {
            density: 1500.0,
            youngs_modulus: e,
            poisson_ratio: nu,
        };
        let p = |e: f64, mu: f64, mur: f64| PairProps {
            restitution: e,
            friction: mu,
            rolling_friction: mur,
            rolling_damping: 0.3,
        };
        let mats = vec![m(5e6, 0.25), m(7e7, 0.3), m(2e5, 0.45)];
        let pp = [
            [p(0.5, 0.5, 0.3), p(0.3, 0.8, 0.0), p(0.9, 0.2, 0.1)],
            [p(0.3, 0.8, 0.0), p(0.1, 0.0, 0.5), p(0.6, 1.0, 0.05)],
            [p(0.9, 0.2, 0.1), p(0.6, 1.0, 0.05), p(1.0, 0.4, 0.2)],
        ];
        MaterialTable {
            materials: mats,
            pairs: pp.iter().flatten().copied().collect(),
        }
    }

    fn rand3(r: &mut ChaCha8Rng, s: f64) -> DVec3 {
        DVec3::new(r.gen_range(-s..s), r.gen_range(-s..s), r.gen_range(-s..s))
    }

    /// `n_mat` = 1 (the splatted-coefficient path) or 3 materials; rolling histories of 3 values.
    fn world(seed: u64, n_pairs: usize, n_mat: usize) -> World {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let mut table = materials();
        if n_mat == 1 {
            table = MaterialTable::single(table.materials[0].clone(), table.pairs[0]);
        }
        let coeffs = table.coefficients();
        let gt_ratio = coeffs
            .iter()
            .map(|c| law::tangential_damping_ratio(c.e_star, c.g_star))
            .collect();
        let mut w = World {
            x: vec![],
            v: vec![],
            omega: vec![],
            radius: vec![],
            mass: vec![],
            inertia: vec![],
            material: vec![],
            coeffs,
            gt_ratio,
            n_mat,
            pairs: vec![],
            touching: vec![],
            xi: vec![],
            roll: vec![],
        };
        let push = |w: &mut World, x: DVec3, r: &mut ChaCha8Rng| {
            let rad = r.gen_range(0.5e-3..3e-3);
            let mass = 1500.0 * 4.0 / 3.0 * std::f64::consts::PI * rad * rad * rad;
            w.x.push(x);
            w.radius.push(rad);
            w.mass.push(mass);
            w.inertia.push(0.4 * mass * rad * rad);
            w.material.push(r.gen_range(0..n_mat as u16));
            let spin = match r.gen_range(0..6) {
                0 => DVec3::ZERO,
                1 => rand3(r, 1e-13), // below CDT_OMEGA_MIN
                _ => rand3(r, 200.0),
            };
            w.omega.push(spin);
            w.v.push(if r.gen_bool(0.1) {
                DVec3::ZERO
            } else {
                rand3(r, 0.5)
            });
            (w.x.len() - 1) as u32
        };
        for _ in 0..n_pairs {
            let a = rand3(&mut r, 0.05);
            let i = push(&mut w, a, &mut r);
            let j = push(&mut w, DVec3::ZERO, &mut r);
            let rs = w.radius[i as usize] + w.radius[j as usize];
            let dir = rand3(&mut r, 1.0).normalize();
            let gap = match r.gen_range(0..10) {
                0 => 0.0,                                 // coincident centres
                1 => rs * r.gen_range(1.0..1.2),          // separated
                2 => rs,                                  // exactly touching
                3 => rs * (1.0 - r.gen_range(0.0..1e-9)), // grazing
                _ => rs * (1.0 - r.gen_range(0.0..0.05)), // overlapping
            };
            w.x[j as usize] = a + dir * gap;
            if r.gen_bool(0.05) {
                // twist only: ω_rel along n
                w.omega[i as usize] = dir * 30.0;
                w.omega[j as usize] = DVec3::ZERO;
            }
            w.pairs.push(if r.gen_bool(0.5) { [i, j] } else { [j, i] });
            w.touching.push(r.gen_bool(0.7));
            w.xi.push(match r.gen_range(0..6) {
                0 => DVec3::ZERO,
                1 => dir * 1e-5,            // entirely along n: rotates to zero
                2 => rand3(&mut r, 1e-170), // |ξ|² underflows to 0
                3 => rand3(&mut r, 1e-3),   // far beyond the Coulomb limit
                _ => rand3(&mut r, 1e-6),
            });
            let mk = match r.gen_range(0..4) {
                0 => DVec3::ZERO,
                1 => rand3(&mut r, 1e-3),
                _ => rand3(&mut r, 1e-7),
            };
            w.roll.extend([mk.x, mk.y, mk.z]);
        }
        w
    }

    /// Evaluates every pair of `w` with kernel `isa`, a block at a time; the loads of each pair
    /// (zero when separated), histories advanced in `w`.
    fn evaluate(
        w: &mut World,
        model: ContactModel,
        dt: f64,
        sync: bool,
        isa: Isa,
        precision: Precision,
    ) -> Vec<PairLoads> {
        let roll_stride = if model.rolling.history().is_empty() {
            0
        } else {
            3
        };
        if roll_stride == 0 {
            w.roll.clear();
        }
        let v = View {
            x: Ptr::new(&mut w.x),
            v: Ptr::new(&mut w.v),
            omega: Ptr::new(&mut w.omega),
            radius: &w.radius,
            mass: &w.mass,
            inertia: &w.inertia,
            material: &w.material,
            pairs: &w.pairs,
            touching: Ptr::new(&mut w.touching),
            xi: Ptr::new(&mut w.xi),
            roll: Ptr::new(&mut w.roll),
            roll_stride,
            coeffs: &w.coeffs,
            gt_ratio: &w.gt_ratio,
            n_mat: w.n_mat,
            model,
            sync,
            dt,
            precision,
            isa,
        };
        let mut out = vec![PairLoads::default(); w.pairs.len()];
        let mut block = Block::boxed();
        let ks: Vec<u32> = (0..w.pairs.len() as u32).collect();
        for (c, chunk) in ks.chunks(BLOCK).enumerate() {
            // SAFETY: one thread, valid indices
            unsafe { block.eval(&v, chunk) };
            for m in 0..block.live() {
                let (_, _, q) = block.pair(m);
                out[c * BLOCK + q] = block.loads(m);
            }
        }
        out
    }

    fn bits(v: DVec3) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    fn models() -> Vec<ContactModel> {
        let mut out = vec![];
        for &rolling in RollingModel::ALL {
            for cdt_normalise in [CdtNormalise::RollingOnly, CdtNormalise::Full] {
                for limit_force in [false, true] {
                    out.push(ContactModel {
                        rolling,
                        cdt_normalise,
                        limit_force,
                    });
                }
            }
        }
        out
    }

    /// The kernels this CPU can run; says which it cannot, visibly (a passing test's output
    /// is hidden), so that a run on a CPU without AVX-512 does not pass off as having tested it.
    fn isas() -> Vec<Isa> {
        let (run, lacking): (Vec<Isa>, Vec<Isa>) = [Isa::Portable, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .partition(|i| i.supported());
        repose_testkit::note(&format!(
            "kernels compared bit for bit with the scalar one: {run:?}{}",
            if lacking.is_empty() {
                String::new()
            } else {
                format!("; SKIPPED {lacking:?}: this CPU lacks them")
            }
        ));
        run
    }

    /// Runs `steps` evaluations on one world with the scalar law and with `isa` (and the same
    /// `precision`), moving the particles a little between them (so contacts last, slide and
    /// cap), and asserts equality bit for bit after each. Returns (sliding, capped, touching)
    /// counts seen.
    fn compare(
        seed: u64,
        n_mat: usize,
        model: ContactModel,
        sync: bool,
        isa: Isa,
        precision: Precision,
        steps: usize,
    ) -> [usize; 3] {
        let mut a = world(seed, 1001, n_mat); // not a multiple of BLOCK or of the lanes
        let mut b = a.clone();
        let mut seen = [0usize; 3];
        let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        for step in 0..steps {
            let dt = if step == 0 { 0.0 } else { 2e-6 };
            let o_ref = evaluate(&mut a, model, dt, sync, Isa::Scalar, precision);
            let o_new = evaluate(&mut b, model, dt, sync, isa, precision);
            for k in 0..a.pairs.len() {
                let (x, y) = (&o_ref[k], &o_new[k]);
                let msg = || {
                    format!("seed {seed} {model:?} sync {sync} {isa:?} {precision:?} step {step} pair {k}")
                };
                assert_eq!(bits(x.f), bits(y.f), "force, {}", msg());
                assert_eq!(bits(x.ti), bits(y.ti), "torque i, {}", msg());
                assert_eq!(bits(x.tj), bits(y.tj), "torque j, {}", msg());
                assert_eq!(bits(a.xi[k]), bits(b.xi[k]), "xi, {}", msg());
                assert_eq!(a.touching[k], b.touching[k], "touching, {}", msg());
                let rs = a.roll.len() / a.pairs.len().max(1);
                for h in 0..rs {
                    let (p, q) = (a.roll[k * rs + h], b.roll[k * rs + h]);
                    assert_eq!(p.to_bits(), q.to_bits(), "roll {h}, {}", msg());
                }
                let [i, j] = a.pairs[k];
                let (i, j) = (i as usize, j as usize);
                let n = (a.x[i] - a.x[j]).normalize_or_zero();
                let fn_ = x.f.dot(n);
                let ft = (x.f - fn_ * n).length();
                if a.touching[k] {
                    seen[2] += 1;
                    let c = &a.coeffs[a.material[i] as usize * n_mat + a.material[j] as usize];
                    if ft > 0.0 && (ft - c.mu_s * fn_.abs()).abs() <= 1e-5 * ft {
                        seen[0] += 1;
                    }
                    let cap = c.mu_r
                        * (a.radius[i] * a.radius[j] / (a.radius[i] + a.radius[j]))
                        * fn_.abs();
                    let mk = if rs == 3 {
                        DVec3::new(a.roll[3 * k], a.roll[3 * k + 1], a.roll[3 * k + 2])
                    } else {
                        DVec3::ZERO
                    };
                    if cap > 0.0 && (mk.length() - cap).abs() <= 1e-5 * cap {
                        seen[1] += 1;
                    }
                }
            }
            // move: small random displacements and spin changes; contacts persist or part
            for p in 0..a.x.len() {
                let d = rand3(&mut r, 2e-6);
                a.x[p] += d;
                b.x[p] += d;
                if r.gen_bool(0.02) {
                    a.omega[p] = -a.omega[p];
                    b.omega[p] = -b.omega[p];
                }
            }
        }
        seen
    }

    #[test]
    fn lane_kernels_are_bit_identical_to_the_scalar_law() {
        let isas = isas();
        assert!(isas.contains(&Isa::Portable));
        let cases = models().into_iter().flat_map(|m| [(m, false), (m, true)]);
        for (s, (model, sync)) in cases.enumerate() {
            for (&isa, n_mat) in isas.iter().flat_map(|i| [(i, 1), (i, 3)]) {
                let seen = compare(
                    100 + s as u64,
                    n_mat,
                    model,
                    sync,
                    isa,
                    Precision::Double,
                    12,
                );
                assert!(
                    seen[2] > 5000,
                    "{model:?} {n_mat} materials: too few touching contacts {seen:?}"
                );
                assert!(
                    seen[0] > 100,
                    "{model:?} {n_mat} materials: too few sliding contacts {seen:?}"
                );
                if model.rolling == RollingModel::Epsd {
                    assert!(
                        seen[1] > 100,
                        "{model:?} {n_mat} materials: too few capped epsd springs {seen:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn mixed_precision_lanes_equal_scalar_f32_and_stay_close_to_double() {
        let isas = isas();
        let model = ContactModel {
            rolling: RollingModel::Epsd,
            ..ContactModel::default()
        };
        for (&isa, sync) in isas.iter().flat_map(|i| [(i, false), (i, true)]) {
            compare(7, 3, model, sync, isa, Precision::Mixed, 6);
        }
        // mixed against double on the same contacts: the law's relative error is that of f32
        // (leaving out the ill-conditioned ξ almost along n, whose rotation is arbitrary in both;
        // a contact at the Coulomb limit may stick in one and slide in the other: compare sums)
        let mut a = world(9, 1001, 3);
        let mut b = a.clone();
        let d = evaluate(&mut a, model, 2e-6, false, Isa::best(), Precision::Double);
        let m = evaluate(&mut b, model, 2e-6, false, Isa::best(), Precision::Mixed);
        let (mut diff, mut total, mut n) = (0.0, 0.0, 0);
        for (k, (x, y)) in d.iter().zip(&m).enumerate() {
            let [i, j] = a.pairs[k];
            let nrm = (a.x[i as usize] - a.x[j as usize]).normalize_or_zero();
            let xi0 = world(9, 1001, 3).xi[k];
            if xi0.dot(nrm).abs() <= 0.5 * xi0.length() && x.f != DVec3::ZERO {
                diff += (x.f - y.f).length();
                total += x.f.length();
                n += 1;
            }
        }
        assert!(n > 300, "{n} contacts compared");
        assert!(
            diff > 0.0 && diff < 1e-5 * total,
            "relative force difference {}",
            diff / total
        );
    }

    #[test]
    fn dispatch_selects_a_supported_kernel() {
        assert!(selected().supported());
        assert!(Isa::best().supported());
        assert_eq!(Isa::parse(" AVX512 "), Some(Isa::Avx512));
        assert_eq!(Isa::parse("scalar"), Some(Isa::Scalar));
        assert_eq!(Isa::parse("sse9"), None);
        for isa in Isa::ALL {
            assert_eq!(Isa::parse(isa.name()), Some(isa));
        }
    }

    #[test]
    fn empty_and_single_pair_blocks() {
        for isa in [Isa::Scalar, Isa::Portable, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.supported())
        {
            for sync in [false, true] {
                let mut w = world(7, 3, 3);
                w.pairs.truncate(1);
                let mut w2 = w.clone();
                let a = evaluate(
                    &mut w,
                    ContactModel::default(),
                    1e-6,
                    sync,
                    Isa::Scalar,
                    Precision::Double,
                );
                let b = evaluate(
                    &mut w2,
                    ContactModel::default(),
                    1e-6,
                    sync,
                    isa,
                    Precision::Double,
                );
                assert_eq!(bits(a[0].f), bits(b[0].f));
                assert_eq!((&w.touching, &w.xi), (&w2.touching, &w2.xi));
                w.pairs.clear();
                assert!(evaluate(
                    &mut w,
                    ContactModel::default(),
                    1e-6,
                    sync,
                    isa,
                    Precision::Double
                )
                .is_empty());
            }
        }
    }
}
