//! Batched (SIMD) pair kernel: the Hertz–Mindlin pair forces of `LANES` pairs at a time.
//!
//! Each block of pairs first goes through a cheap scalar pass that settles the separated pairs
//! (zero force, history reset) and lists the overlapping ones; these then run `LANES` at a time.
//! The lane code is plain `[f64; LANES]` arrays in structure-of-arrays form with one loop over the
//! lanes per operation, which LLVM turns into packed instructions (vsqrtpd/vdivpd on ymm or zmm).
//! Branches of the scalar reference [`crate::sim`]'s `Ctx::pair` are evaluated on every lane and
//! merged with bitwise selects (separated pairs, sticking/sliding, the zero cases of
//! `rotate_into_plane`, `limit_force`, cdt below `CDT_OMEGA_MIN`, the epsd cap, μr = 0).
//!
//! **Bit-identical to the scalar code.** Rust never contracts `a*b + c` into an FMA, so each lane
//! performs the same IEEE-754 operations in the same order as `Ctx::pair` (glam's evaluation order
//! of `dot`, `cross`, `length_squared` and scalar products is replicated operation by operation),
//! and sqrt/div are correctly rounded on every ISA. The tests below check force, torques and the
//! whole updated history bit for bit on thousands of random contacts, on every instruction set the
//! machine offers; the simulation tests (determinism, checkpoint resume, physics) therefore hold
//! unchanged by construction.
//!
//! Runtime dispatch: AVX-512F, else AVX2, else the scalar loop (the same batch code compiled for
//! the baseline target, `portable`, is kept and tested but is not faster there; non-x86 targets
//! compile it too). `REPOSE_DEM_KERNEL` = `scalar`, `portable`, `avx2` or `avx512` forces a
//! choice (for benchmarks; an unsupported choice falls back to the best available one).
//! Synchronized Verlet (`Ctx::sync`, the half-step normal for the tangential kinematics) is
//! batched the same way.

use std::sync::OnceLock;

use glam::DVec3;

use crate::contact::ContactHistory;
use crate::material::{CdtNormalise, RollingModel};
use crate::rolling::CDT_OMEGA_MIN;
use crate::sim::{Ctx, PairForce};

/// Pairs per batch (lanes). `PAIR_CHUNK` in `sim` is a multiple of it.
pub const LANES: usize = 8;

type V = [f64; LANES];
/// Lane mask: all ones (true) or all zeros (false).
type M = [u64; LANES];

/// Which copy of the pair kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The scalar reference loop (`Ctx::pair` per pair).
    Scalar,
    /// The batch kernel compiled for the baseline target.
    Portable,
    /// The batch kernel compiled with AVX2.
    Avx2,
    /// The batch kernel compiled with AVX-512F.
    Avx512,
}

impl Isa {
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
    /// batch copy, 2 lanes per SSE2/NEON register, executes more instructions than the scalar
    /// loop: 2.31 G against 2.20 G Ir for 100 settled steps of the 12,315-grain bench packing).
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

/// Forces of `pairs` into `out` (one slot per pair) advancing `hist`, with the kernel
/// [`selected`]; identical bit for bit to `Ctx::pair` on each pair.
#[inline]
pub(crate) fn pair_forces(
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
) {
    pair_forces_with(selected(), ctx, v, omega, pairs, out, hist)
}

/// [`pair_forces`] with the kernel `isa` (falls back to the portable copy if unsupported).
pub(crate) fn pair_forces_with(
    isa: Isa,
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
) {
    assert!(pairs.len() == out.len() && pairs.len() == hist.len());
    match isa {
        Isa::Scalar => {
            for ((p, o), h) in pairs.iter().zip(out.iter_mut()).zip(hist.iter_mut()) {
                *o = ctx.pair(v, omega, p[0] as usize, p[1] as usize, h);
            }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if isa.supported() => {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { chunk_avx512(ctx, v, omega, pairs, out, hist) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if isa.supported() => {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { chunk_avx2(ctx, v, omega, pairs, out, hist) }
        }
        _ => chunk(ctx, v, omega, pairs, out, hist),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn chunk_avx512(
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
) {
    chunk(ctx, v, omega, pairs, out, hist)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn chunk_avx2(
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
) {
    chunk(ctx, v, omega, pairs, out, hist)
}

/// Pairs per compaction block (indices into it fit a `u16`).
const BLOCK: usize = 256;

/// All pairs of a chunk, a block at a time: a cheap first pass settles the separated pairs (zero
/// force, history reset if it was touching, the same test as `Ctx::pair`) and lists the
/// overlapping ones, which then go through [`batch`] `LANES` at a time, so that no lane is spent
/// on a separated pair. The tail batch is padded with copies of its last pair whose results are
/// not stored.
#[inline(always)]
fn chunk(
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
) {
    // All per-particle slices cut to one length: one bounds check per index covers them all.
    let n = ctx.x.len();
    let ctx = &Ctx {
        x: &ctx.x[..n],
        radius: &ctx.radius[..n],
        mass: &ctx.mass[..n],
        inertia: &ctx.inertia[..n],
        material: &ctx.material[..n],
        ..*ctx
    };
    let (v, omega) = (&v[..n], &omega[..n]);
    for ((p, o), h) in pairs
        .chunks(BLOCK)
        .zip(out.chunks_mut(BLOCK))
        .zip(hist.chunks_mut(BLOCK))
    {
        let (o, h) = (&mut o[..p.len()], &mut h[..p.len()]);
        let mut live = [0u16; BLOCK];
        let mut n_live = 0;
        let mut gone = [0u16; BLOCK];
        let mut n_gone = 0;
        for (k, ((&[i, j], o), h)) in p.iter().zip(o.iter_mut()).zip(h.iter()).enumerate() {
            let (i, j) = (i as usize, j as usize);
            let d = ctx.x[i] - ctx.x[j];
            let rs = ctx.radius[i] + ctx.radius[j];
            let dist2 = d.length_squared();
            // `|`, not `||`, and appends instead of branches: the pattern is random
            let apart = (dist2 >= rs * rs) | (dist2 == 0.0);
            *o = PairForce::default(); // overwritten by `batch` for the overlapping pairs
            live[n_live] = k as u16;
            n_live += usize::from(!apart);
            gone[n_gone] = k as u16;
            n_gone += usize::from(apart & h.touching);
        }
        for &k in &gone[..n_gone] {
            h[k as usize].reset(); // the pair has just separated
        }
        for lanes in live[..n_live].chunks(LANES) {
            batch(ctx, v, omega, p, o, h, lanes);
        }
    }
}

// ---- lane-wise arithmetic (each a loop over the lanes, vectorised by LLVM) ----

#[inline(always)]
fn map2(a: V, b: V, f: impl Fn(f64, f64) -> f64) -> V {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = f(a[l], b[l]);
    }
    r
}

#[inline(always)]
fn add(a: V, b: V) -> V {
    map2(a, b, |x, y| x + y)
}

#[inline(always)]
fn sub(a: V, b: V) -> V {
    map2(a, b, |x, y| x - y)
}

#[inline(always)]
fn mul(a: V, b: V) -> V {
    map2(a, b, |x, y| x * y)
}

#[inline(always)]
fn div(a: V, b: V) -> V {
    map2(a, b, |x, y| x / y)
}

#[inline(always)]
fn neg(a: V) -> V {
    a.map(|x| -x)
}

#[inline(always)]
fn sqrt(a: V) -> V {
    a.map(f64::sqrt)
}

#[inline(always)]
fn abs(a: V) -> V {
    a.map(f64::abs)
}

#[inline(always)]
fn splat(x: f64) -> V {
    [x; LANES]
}

#[inline(always)]
fn cmp(a: V, b: V, f: impl Fn(f64, f64) -> bool) -> M {
    let mut r = [0u64; LANES];
    for l in 0..LANES {
        r[l] = if f(a[l], b[l]) { !0 } else { 0 };
    }
    r
}

#[inline(always)]
fn or(a: M, b: M) -> M {
    let mut r = [0u64; LANES];
    for l in 0..LANES {
        r[l] = a[l] | b[l];
    }
    r
}

#[inline(always)]
fn and(a: M, b: M) -> M {
    let mut r = [0u64; LANES];
    for l in 0..LANES {
        r[l] = a[l] & b[l];
    }
    r
}

/// `m ? a : b` per lane, bit-exact.
#[inline(always)]
fn sel(m: M, a: V, b: V) -> V {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = f64::from_bits((a[l].to_bits() & m[l]) | (b[l].to_bits() & !m[l]));
    }
    r
}

/// A vector per lane (structure of arrays).
#[derive(Clone, Copy)]
struct V3 {
    x: V,
    y: V,
    z: V,
}

impl V3 {
    const ZERO: V3 = V3 {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };

    #[inline(always)]
    fn gather(src: &[DVec3], idx: &[usize; LANES]) -> V3 {
        let mut r = V3::ZERO;
        for l in 0..LANES {
            let p = src[idx[l]];
            r.x[l] = p.x;
            r.y[l] = p.y;
            r.z[l] = p.z;
        }
        r
    }

    #[inline(always)]
    fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x[l], self.y[l], self.z[l])
    }

    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: add(self.x, o.x),
            y: add(self.y, o.y),
            z: add(self.z, o.z),
        }
    }

    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: sub(self.x, o.x),
            y: sub(self.y, o.y),
            z: sub(self.z, o.z),
        }
    }

    /// `self * s` (glam `DVec3 * f64`: component × scalar).
    #[inline(always)]
    fn scale(self, s: V) -> V3 {
        V3 {
            x: mul(self.x, s),
            y: mul(self.y, s),
            z: mul(self.z, s),
        }
    }

    /// `s * self` (glam `f64 * DVec3`: scalar × component).
    #[inline(always)]
    fn lmul(s: V, v: V3) -> V3 {
        V3 {
            x: mul(s, v.x),
            y: mul(s, v.y),
            z: mul(s, v.z),
        }
    }

    /// glam `dot`: (x·x′ + y·y′) + z·z′.
    #[inline(always)]
    fn dot(self, o: V3) -> V {
        add(add(mul(self.x, o.x), mul(self.y, o.y)), mul(self.z, o.z))
    }

    /// glam `cross`.
    #[inline(always)]
    fn cross(self, o: V3) -> V3 {
        V3 {
            x: sub(mul(self.y, o.z), mul(o.y, self.z)),
            y: sub(mul(self.z, o.x), mul(o.z, self.x)),
            z: sub(mul(self.x, o.y), mul(o.x, self.y)),
        }
    }

    /// `w - w.dot(n) * n` (rolling `tangential_part`).
    #[inline(always)]
    fn tangential(self, n: V3) -> V3 {
        self.sub(V3::lmul(self.dot(n), n))
    }

    /// All three components == 0 (glam `== DVec3::ZERO`).
    #[inline(always)]
    fn is_zero(self) -> M {
        let z = splat(0.0);
        and(
            and(cmp(self.x, z, |a, b| a == b), cmp(self.y, z, |a, b| a == b)),
            cmp(self.z, z, |a, b| a == b),
        )
    }

    #[inline(always)]
    fn sel(m: M, a: V3, b: V3) -> V3 {
        V3 {
            x: sel(m, a.x, b.x),
            y: sel(m, a.y, b.y),
            z: sel(m, a.z, b.z),
        }
    }
}

/// Per-lane material-pair coefficients.
struct Coef {
    e_star: V,
    g_star: V,
    damping: V,
    mu_s: V,
    mu_r: V,
    eta_r: V,
    gt_ratio: V,
}

impl Coef {
    #[inline(always)]
    fn gather(ctx: &Ctx, ii: &[usize; LANES], jj: &[usize; LANES]) -> Coef {
        let mut c = Coef {
            e_star: [0.0; LANES],
            g_star: [0.0; LANES],
            damping: [0.0; LANES],
            mu_s: [0.0; LANES],
            mu_r: [0.0; LANES],
            eta_r: [0.0; LANES],
            gt_ratio: [0.0; LANES],
        };
        if ctx.n_mat == 1 {
            // one material: the same coefficients in every lane, no gather
            let p = &ctx.coeffs[0];
            return Coef {
                e_star: splat(p.e_star),
                g_star: splat(p.g_star),
                damping: splat(p.damping),
                mu_s: splat(p.mu_s),
                mu_r: splat(p.mu_r),
                eta_r: splat(p.eta_r),
                gt_ratio: splat(ctx.gt_ratio[0]),
            };
        }
        for l in 0..LANES {
            let k = ctx.material[ii[l]] as usize * ctx.n_mat + ctx.material[jj[l]] as usize;
            let p = &ctx.coeffs[k];
            c.e_star[l] = p.e_star;
            c.g_star[l] = p.g_star;
            c.damping[l] = p.damping;
            c.mu_s[l] = p.mu_s;
            c.mu_r[l] = p.mu_r;
            c.eta_r[l] = p.eta_r;
            c.gt_ratio[l] = ctx.gt_ratio[k];
        }
        c
    }
}

#[inline(always)]
fn gather(src: &[f64], idx: &[usize; LANES]) -> V {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = src[idx[l]];
    }
    r
}

/// `contact::rotate_into_plane` lane-wise: ξ turned into the plane normal to `n`, its length kept.
#[inline(always)]
fn rotate_into_plane(xi: V3, n: V3) -> V3 {
    let len2 = xi.dot(xi);
    let t = xi.sub(V3::lmul(xi.dot(n), n));
    let t2 = t.dot(t);
    let rotated = t.scale(sqrt(div(len2, t2)));
    let r = V3::sel(cmp(t2, splat(0.0), |a, b| a == b), V3::ZERO, rotated);
    V3::sel(cmp(len2, splat(0.0), |a, b| a == b), xi, r)
}

/// `Ctx::pair` on the pairs `lanes` (1 to `LANES` indices into `pairs`, `out`, `hist`),
/// operation for operation, with the branches as selects.
#[inline(always)]
fn batch(
    ctx: &Ctx,
    v: &[DVec3],
    omega: &[DVec3],
    pairs: &[[u32; 2]],
    out: &mut [PairForce],
    hist: &mut [ContactHistory],
    lanes: &[u16],
) {
    let n_live = lanes.len();
    let mut kk = [0usize; LANES];
    for l in 0..LANES {
        kk[l] = lanes[l.min(n_live - 1)] as usize;
    }
    let mut ii = [0usize; LANES];
    let mut jj = [0usize; LANES];
    for l in 0..LANES {
        let p = pairs[kk[l]];
        ii[l] = p[0] as usize;
        jj[l] = p[1] as usize;
    }
    let mut h_xi = V3::ZERO;
    let mut h_mk = V3::ZERO;
    let mut h_touch = [0u64; LANES];
    for l in 0..LANES {
        let h = &hist[kk[l]];
        (h_xi.x[l], h_xi.y[l], h_xi.z[l]) = (h.xi.x, h.xi.y, h.xi.z);
        (h_mk.x[l], h_mk.y[l], h_mk.z[l]) = (h.mk.x, h.mk.y, h.mk.z);
        h_touch[l] = if h.touching { !0 } else { 0 };
    }

    // geometry
    let d = V3::gather(ctx.x, &ii).sub(V3::gather(ctx.x, &jj));
    let ri = gather(ctx.radius, &ii);
    let rj = gather(ctx.radius, &jj);
    let rs = add(ri, rj);
    let dist2 = d.dot(d);
    let apart = or(
        cmp(dist2, mul(rs, rs), |a, b| a >= b),
        cmp(dist2, splat(0.0), |a, b| a == b),
    );
    let dist = sqrt(dist2);
    let inv_dist = div(splat(1.0), dist);
    let n = d.scale(inv_dist);
    let delta = sub(rs, dist);
    let wi = V3::gather(omega, &ii);
    let wj = V3::gather(omega, &jj);
    let half_delta = mul(splat(0.5), delta);
    let ci = sub(ri, half_delta);
    let cj = sub(rj, half_delta);
    let dv = V3::gather(v, &ii).sub(V3::gather(v, &jj));
    // synchronized Verlet: the tangential kinematics use the half-step normal
    // (`contact::half_step_normal`, glam's `normalize_or_zero` as its fallback)
    let n_kin = if ctx.sync {
        let m = d.sub(V3::lmul(splat(0.5 * ctx.dt), dv));
        let l2 = m.dot(m);
        let unit = m.scale(div(splat(1.0), sqrt(l2)));
        let ok = cmp(inv_dist, splat(f64::INFINITY), |a, b| a < b);
        let fallback = V3::sel(ok, n, V3::ZERO);
        V3::sel(cmp(l2, splat(0.0), |a, b| a > b), unit, fallback)
    } else {
        n
    };
    let v_rel = dv.sub(V3::lmul(ci, wi).add(V3::lmul(cj, wj)).cross(n_kin));
    let c = Coef::gather(ctx, &ii, &jj);
    let mi = gather(ctx.mass, &ii);
    let mj = gather(ctx.mass, &jj);
    let r_eff = div(mul(ri, rj), rs);
    let m_eff = div(mul(mi, mj), add(mi, mj));

    // hertz_mindlin_with
    let s = sqrt(mul(r_eff, delta));
    let sn = mul(mul(splat(2.0), c.e_star), s);
    let kt = mul(mul(splat(8.0), c.g_star), s);
    let kn = mul(mul(splat(4.0 / 3.0), c.e_star), s);
    let gamma_n = mul(c.damping, sqrt(mul(sn, m_eff)));
    let gamma_t = mul(gamma_n, c.gt_ratio);
    let vn = v_rel.dot(n_kin);
    let vt_kin = v_rel.sub(V3::lmul(vn, n_kin));
    let mut fn_scalar = sub(mul(kn, delta), mul(gamma_n, vn));
    if ctx.model.limit_force {
        let neg_fn = cmp(fn_scalar, splat(0.0), |a, b| a < b);
        fn_scalar = sel(neg_fn, splat(0.0), fn_scalar);
    }
    let fn_mag = abs(fn_scalar);
    let (xi, vt) = if ctx.sync {
        let xi = rotate_into_plane(h_xi, n_kin).add(vt_kin.scale(splat(ctx.dt)));
        (rotate_into_plane(xi, n), rotate_into_plane(vt_kin, n))
    } else {
        let xi = rotate_into_plane(h_xi, n).add(vt_kin.scale(splat(ctx.dt)));
        (xi, vt_kin)
    };
    let fs = V3::lmul(neg(kt), xi);
    let limit = mul(c.mu_s, fn_mag);
    let fs2 = fs.dot(fs);
    let sliding = cmp(fs2, mul(limit, limit), |a, b| a > b);
    let scale = div(limit, sqrt(fs2));
    let f_t = V3::sel(sliding, fs.scale(scale), fs.sub(V3::lmul(gamma_t, vt)));
    let xi = V3::sel(sliding, xi.scale(scale), xi);
    let f_n = V3::lmul(fn_scalar, n);

    // rolling resistance (μr = 0 ⇒ none, per lane)
    let no_roll = cmp(c.mu_r, splat(0.0), |a, b| a == b);
    let (m, mk) = match ctx.model.rolling {
        RollingModel::None => (V3::ZERO, h_mk),
        RollingModel::Cdt => {
            let orel = wi.sub(wj);
            let wr = orel.tangential(n);
            let mag = match ctx.model.cdt_normalise {
                CdtNormalise::RollingOnly => sqrt(wr.dot(wr)),
                CdtNormalise::Full => sqrt(orel.dot(orel)),
            };
            let k = div(mul(mul(mul(neg(c.mu_r), kn), delta), r_eff), mag);
            let off = or(
                no_roll,
                or(cmp(mag, splat(CDT_OMEGA_MIN), |a, b| a < b), wr.is_zero()),
            );
            (V3::sel(off, V3::ZERO, wr.scale(k)), h_mk)
        }
        RollingModel::Epsd => {
            let inertia_i = gather(ctx.inertia, &ii);
            let inertia_j = gather(ctx.inertia, &jj);
            let a = add(inertia_i, mul(mul(mi, ri), ri));
            let b = add(inertia_j, mul(mul(mj, rj), rj));
            let i_r = div(mul(a, b), add(a, b));
            let wr = wi.sub(wj).tangential(n);
            let kr = mul(
                mul(mul(mul(mul(splat(2.25), kn), c.mu_r), c.mu_r), r_eff),
                r_eff,
            );
            let mk_new = h_mk.sub(V3::lmul(mul(kr, splat(ctx.dt)), wr));
            let cap = mul(mul(c.mu_r, r_eff), fn_mag);
            let m2 = mk_new.dot(mk_new);
            let capped = cmp(m2, mul(cap, cap), |a, b| a > b);
            let mk_capped = mk_new.scale(div(cap, sqrt(m2)));
            let mk_new = V3::sel(capped, mk_capped, mk_new);
            let cr = mul(mul(c.eta_r, splat(2.0)), sqrt(mul(i_r, kr)));
            let m = V3::sel(capped, mk_new, mk_new.sub(V3::lmul(cr, wr)));
            (
                V3::sel(no_roll, V3::ZERO, m),
                V3::sel(no_roll, h_mk, mk_new),
            )
        }
    };

    // friction torques (−c n) × Ft, plus/minus the rolling torque
    let ti = V3::lmul(neg(ci), n).cross(f_t).add(m);
    let tj = V3::lmul(neg(cj), n).cross(f_t).sub(m);
    let f = f_n.add(f_t);

    // separated pairs: no force; history reset if it was touching, else left as it was
    let reset = and(apart, h_touch);
    let f = V3::sel(apart, V3::ZERO, f);
    let ti = V3::sel(apart, V3::ZERO, ti);
    let tj = V3::sel(apart, V3::ZERO, tj);
    let xi = V3::sel(apart, V3::sel(reset, V3::ZERO, h_xi), xi);
    let mk = V3::sel(apart, V3::sel(reset, V3::ZERO, h_mk), mk);
    for l in 0..n_live {
        out[kk[l]] = PairForce {
            f: f.lane(l),
            ti: ti.lane(l),
            tj: tj.lane(l),
        };
        hist[kk[l]] = ContactHistory {
            xi: xi.lane(l),
            mk: mk.lane(l),
            touching: apart[l] == 0,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::tangential_damping_ratio;
    use crate::material::{ContactModel, Material, MaterialTable, PairCoeff, PairProps};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random particles (3 materials) and a pair list mixing touching, separated, coincident
    /// and i == j-like degenerate cases.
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
        hist: Vec<ContactHistory>,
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

    /// `n_mat` = 1 (the splatted-coefficient path) or 3 materials.
    fn world(seed: u64, n_pairs: usize, n_mat: usize) -> World {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let mut table = materials();
        if n_mat == 1 {
            table = MaterialTable::single(table.materials[0].clone(), table.pairs[0]);
        }
        let coeffs = table.coefficients();
        let gt_ratio = coeffs
            .iter()
            .map(|c| tangential_damping_ratio(c.e_star, c.g_star))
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
            hist: vec![],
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
            let touching = r.gen_bool(0.7);
            let xi = match r.gen_range(0..6) {
                0 => DVec3::ZERO,
                1 => dir * 1e-5,            // entirely along n: rotates to zero
                2 => rand3(&mut r, 1e-170), // |ξ|² underflows to 0
                3 => rand3(&mut r, 1e-3),   // far beyond the Coulomb limit
                _ => rand3(&mut r, 1e-6),
            };
            let mk = match r.gen_range(0..4) {
                0 => DVec3::ZERO,
                1 => rand3(&mut r, 1e-3),
                _ => rand3(&mut r, 1e-7),
            };
            w.hist.push(ContactHistory { xi, mk, touching });
        }
        w
    }

    fn ctx<'a>(w: &'a World, model: ContactModel, dt: f64, sync: bool) -> Ctx<'a> {
        Ctx {
            x: &w.x,
            radius: &w.radius,
            mass: &w.mass,
            inertia: &w.inertia,
            material: &w.material,
            coeffs: &w.coeffs,
            gt_ratio: &w.gt_ratio,
            n_mat: w.n_mat,
            model,
            dt,
            sync,
        }
    }

    fn bits(v: DVec3) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    fn models() -> Vec<ContactModel> {
        let mut out = vec![];
        for rolling in [RollingModel::None, RollingModel::Cdt, RollingModel::Epsd] {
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

    fn isas() -> Vec<Isa> {
        [Isa::Portable, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.supported())
            .collect()
    }

    /// Runs `steps` evaluations on the same world with the scalar reference and with `isa`,
    /// moving the particles a little between them (so contacts last, slide and cap), and
    /// asserts equality bit for bit after each. Returns (sliding, capped, touching) counts seen.
    fn compare(
        seed: u64,
        n_mat: usize,
        model: ContactModel,
        sync: bool,
        isa: Isa,
        steps: usize,
    ) -> [usize; 3] {
        let mut w = world(seed, 1001, n_mat); // not a multiple of LANES: a padded tail batch
        let mut h_ref = w.hist.clone();
        let mut h_new = w.hist.clone();
        let mut seen = [0usize; 3];
        let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        for step in 0..steps {
            let dt = if step == 0 { 0.0 } else { 2e-6 };
            let c = ctx(&w, model, dt, sync);
            let mut o_ref = vec![PairForce::default(); w.pairs.len()];
            let mut o_new = vec![PairForce::default(); w.pairs.len()];
            pair_forces_with(
                Isa::Scalar,
                &c,
                &w.v,
                &w.omega,
                &w.pairs,
                &mut o_ref,
                &mut h_ref,
            );
            // split like the simulation does (chunks of a multiple of LANES, then a tail)
            for ((p, o), h) in w
                .pairs
                .chunks(8 * LANES)
                .zip(o_new.chunks_mut(8 * LANES))
                .zip(h_new.chunks_mut(8 * LANES))
            {
                pair_forces_with(isa, &c, &w.v, &w.omega, p, o, h);
            }
            for k in 0..w.pairs.len() {
                let (a, b) = (&o_ref[k], &o_new[k]);
                let ctx_msg =
                    || format!("seed {seed} {model:?} sync {sync} {isa:?} step {step} pair {k}");
                assert_eq!(bits(a.f), bits(b.f), "force, {}", ctx_msg());
                assert_eq!(bits(a.ti), bits(b.ti), "torque i, {}", ctx_msg());
                assert_eq!(bits(a.tj), bits(b.tj), "torque j, {}", ctx_msg());
                assert_eq!(bits(h_ref[k].xi), bits(h_new[k].xi), "xi, {}", ctx_msg());
                assert_eq!(bits(h_ref[k].mk), bits(h_new[k].mk), "mk, {}", ctx_msg());
                assert_eq!(
                    h_ref[k].touching,
                    h_new[k].touching,
                    "touching, {}",
                    ctx_msg()
                );
                let [i, j] = w.pairs[k];
                let d = w.x[i as usize] - w.x[j as usize];
                let fn_ = a.f.dot(d.normalize_or_zero());
                let ft = (a.f - fn_ * d.normalize_or_zero()).length();
                if h_ref[k].touching {
                    seen[2] += 1;
                    let c = &w.coeffs
                        [w.material[i as usize] as usize * n_mat + w.material[j as usize] as usize];
                    if ft > 0.0 && (ft - c.mu_s * fn_.abs()).abs() <= 1e-6 * ft {
                        seen[0] += 1;
                    }
                    let cap = c.mu_r
                        * (w.radius[i as usize] * w.radius[j as usize]
                            / (w.radius[i as usize] + w.radius[j as usize]))
                        * fn_.abs();
                    if cap > 0.0 && (h_ref[k].mk.length() - cap).abs() <= 1e-6 * cap {
                        seen[1] += 1;
                    }
                }
            }
            // move: small random displacements and spin changes; contacts persist or part
            for p in 0..w.x.len() {
                w.x[p] += rand3(&mut r, 2e-6);
                if r.gen_bool(0.02) {
                    w.omega[p] = -w.omega[p];
                }
            }
        }
        seen
    }

    #[test]
    fn batch_kernel_is_bit_identical_to_scalar_pair() {
        let isas = isas();
        assert!(isas.contains(&Isa::Portable));
        let cases = models().into_iter().flat_map(|m| [(m, false), (m, true)]);
        for (s, (model, sync)) in cases.enumerate() {
            for (&isa, n_mat) in isas.iter().flat_map(|i| [(i, 1), (i, 3)]) {
                let seen = compare(100 + s as u64, n_mat, model, sync, isa, 12);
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
    fn dispatch_selects_a_supported_kernel() {
        assert!(selected().supported());
        assert!(Isa::best().supported());
        assert_eq!(Isa::parse(" AVX512 "), Some(Isa::Avx512));
        assert_eq!(Isa::parse("scalar"), Some(Isa::Scalar));
        assert_eq!(Isa::parse("sse9"), None);
    }

    #[test]
    fn empty_and_single_pair_chunks() {
        let w = world(7, 3, 3);
        for (isa, sync) in isas().into_iter().flat_map(|i| [(i, false), (i, true)]) {
            let c = ctx(&w, ContactModel::default(), 1e-6, sync);
            pair_forces_with(isa, &c, &w.v, &w.omega, &[], &mut [], &mut []);
            let mut h_ref = w.hist[..1].to_vec();
            let mut h_new = w.hist[..1].to_vec();
            let mut o_ref = [PairForce::default()];
            let mut o_new = [PairForce::default()];
            let p = &w.pairs[..1];
            pair_forces_with(Isa::Scalar, &c, &w.v, &w.omega, p, &mut o_ref, &mut h_ref);
            pair_forces_with(isa, &c, &w.v, &w.omega, p, &mut o_new, &mut h_new);
            assert_eq!(bits(o_ref[0].f), bits(o_new[0].f));
            assert_eq!(h_ref, h_new);
        }
    }
}
