//! The number types the contact law is written over: scalar `f64` and `f32`, and lanes of them
//! ([`F64s`], [`F32s`]) that LLVM turns into packed SSE/AVX2/AVX-512 instructions.
//!
//! The law ([`crate::law`], [`crate::rolling`]) is written once over [`Real`]; branches are
//! masks and [`Real::select`]. Every operation is one IEEE-754 operation per lane (Rust never
//! contracts `a*b + c` into an FMA, and sqrt and division are correctly rounded on every ISA), so
//! the lanes of [`F64s`] compute exactly what scalar `f64` computes, bit for bit. [`V3`] replicates
//! glam's evaluation order of `dot`, `cross` and the scalar products, so the `f64` instance of
//! the law equals glam `DVec3` code written the natural way.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use glam::DVec3;

/// A number type (scalar or lanes) the contact law can be evaluated in.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Per-lane truth values.
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    /// Number of lanes (1 for scalars).
    const LANES: usize;
    /// `x` (rounded to the type) in every lane.
    fn splat(x: f64) -> Self;
    /// Square root per lane.
    fn sqrt(self) -> Self;
    /// Absolute value per lane.
    fn abs(self) -> Self;
    /// `self < o` per lane.
    fn lt(self, o: Self) -> Self::Mask;
    /// `self > o` per lane.
    fn gt(self, o: Self) -> Self::Mask;
    /// `self >= o` per lane.
    fn ge(self, o: Self) -> Self::Mask;
    /// `self == o` per lane.
    fn eq(self, o: Self) -> Self::Mask;
    /// `m ? a : b` per lane (bit-exact).
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Lanes from the first `LANES` values of `s` (rounded to the type).
    fn from_f64s(s: &[f64]) -> Self;
    /// The lanes into the first `LANES` values of `out` (widened to f64).
    fn to_f64s(self, out: &mut [f64]);
    /// Lane `l` of a mask.
    fn lane_true(m: Self::Mask, l: usize) -> bool;
}

macro_rules! scalar_real {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            const LANES: usize = 1;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn ge(self, o: Self) -> bool {
                self >= o
            }
            #[inline(always)]
            fn eq(self, o: Self) -> bool {
                self == o
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn from_f64s(s: &[f64]) -> Self {
                s[0] as $t
            }
            #[inline(always)]
            fn to_f64s(self, out: &mut [f64]) {
                out[0] = self as f64;
            }
            #[inline(always)]
            fn lane_true(m: bool, _: usize) -> bool {
                m
            }
        }
    };
}

scalar_real!(f64);
scalar_real!(f32);

/// `N` lanes of `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F64s<const N: usize>(pub [f64; N]);

/// `N` lanes of `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F32s<const N: usize>(pub [f32; N]);

/// Mask of `N` lanes of 64 bits: all ones (true) or all zeros (false).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M64<const N: usize>(pub [u64; N]);

/// Mask of `N` lanes of 32 bits: all ones (true) or all zeros (false).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M32<const N: usize>(pub [u32; N]);

macro_rules! lane_binop {
    ($ty:ident, $trait:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $trait for $ty<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for l in 0..N {
                    r[l] = self.0[l] $op o.0[l];
                }
                $ty(r)
            }
        }
    };
}

macro_rules! lane_mask {
    ($m:ident, $u:ty) => {
        lane_binop!($m, BitAnd, bitand, &);
        lane_binop!($m, BitOr, bitor, |);
        impl<const N: usize> Not for $m<N> {
            type Output = Self;
            #[inline(always)]
            fn not(self) -> Self {
                $m(self.0.map(|x| !x))
            }
        }
    };
}

lane_mask!(M64, u64);
lane_mask!(M32, u32);

macro_rules! lane_real {
    ($ty:ident, $f:ty, $m:ident, $u:ty) => {
        lane_binop!($ty, Add, add, +);
        lane_binop!($ty, Sub, sub, -);
        lane_binop!($ty, Mul, mul, *);
        lane_binop!($ty, Div, div, /);
        impl<const N: usize> Neg for $ty<N> {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                $ty(self.0.map(|x| -x))
            }
        }
        impl<const N: usize> $ty<N> {
            #[inline(always)]
            fn cmp(self, o: Self, f: impl Fn($f, $f) -> bool) -> $m<N> {
                let mut r = [0; N];
                for l in 0..N {
                    r[l] = if f(self.0[l], o.0[l]) { !0 } else { 0 };
                }
                $m(r)
            }
        }
        impl<const N: usize> Real for $ty<N> {
            type Mask = $m<N>;
            const LANES: usize = N;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                $ty([x as $f; N])
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $ty(self.0.map(<$f>::sqrt))
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $ty(self.0.map(<$f>::abs))
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $m<N> {
                self.cmp(o, |a, b| a < b)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $m<N> {
                self.cmp(o, |a, b| a > b)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> $m<N> {
                self.cmp(o, |a, b| a >= b)
            }
            #[inline(always)]
            fn eq(self, o: Self) -> $m<N> {
                self.cmp(o, |a, b| a == b)
            }
            #[inline(always)]
            fn select(m: $m<N>, a: Self, b: Self) -> Self {
                let mut r = a.0;
                for l in 0..N {
                    r[l] = <$f>::from_bits((a.0[l].to_bits() & m.0[l]) | (b.0[l].to_bits() & !m.0[l]));
                }
                $ty(r)
            }
            #[inline(always)]
            fn from_f64s(s: &[f64]) -> Self {
                let s = &s[..N];
                let mut r = [0.0; N];
                for l in 0..N {
                    r[l] = s[l] as $f;
                }
                $ty(r)
            }
            #[inline(always)]
            fn to_f64s(self, out: &mut [f64]) {
                let out = &mut out[..N];
                for l in 0..N {
                    out[l] = self.0[l] as f64;
                }
            }
            #[inline(always)]
            fn lane_true(m: $m<N>, l: usize) -> bool {
                m.0[l] != 0
            }
        }
    };
}

lane_real!(F64s, f64, M64, u64);
lane_real!(F32s, f32, M32, u32);

/// A 3-vector of [`Real`]s (for lanes: structure of arrays, one lane per contact).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Real> V3<T> {
    /// (x, y, z).
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        V3 { x, y, z }
    }

    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = T::splat(0.0);
        V3 { x: z, y: z, z }
    }

    /// `self + o`.
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }

    /// `self - o`.
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }

    /// `self * s` (glam `DVec3 * f64`: component × scalar).
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        V3::new(self.x * s, self.y * s, self.z * s)
    }

    /// `s * v` (glam `f64 * DVec3`: scalar × component).
    #[inline(always)]
    pub fn lmul(s: T, v: Self) -> Self {
        V3::new(s * v.x, s * v.y, s * v.z)
    }

    /// glam `dot`: (x·x′ + y·y′) + z·z′.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// glam `cross`.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }

    /// `self - self.dot(n) * n`: the part perpendicular to the unit vector `n`.
    #[inline(always)]
    pub fn tangential(self, n: Self) -> Self {
        self.sub(V3::lmul(self.dot(n), n))
    }

    /// All three components == 0 (glam `== DVec3::ZERO`).
    #[inline(always)]
    pub fn is_zero(self) -> T::Mask {
        let z = T::splat(0.0);
        self.x.eq(z) & self.y.eq(z) & self.z.eq(z)
    }

    /// `m ? a : b` per lane.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        V3::new(
            T::select(m, a.x, b.x),
            T::select(m, a.y, b.y),
            T::select(m, a.z, b.z),
        )
    }
}

impl V3<f64> {
    /// From glam.
    #[inline(always)]
    pub fn from_dvec3(v: DVec3) -> Self {
        V3::new(v.x, v.y, v.z)
    }

    /// To glam.
    #[inline(always)]
    pub fn to_dvec3(self) -> DVec3 {
        DVec3::new(self.x, self.y, self.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v3_f64_matches_glam_bit_for_bit() {
        let a = DVec3::new(0.1, -2.3e-3, 7.7);
        let b = DVec3::new(-1.9, 4.1e5, 3.3e-7);
        let (va, vb) = (V3::from_dvec3(a), V3::from_dvec3(b));
        assert_eq!(va.dot(vb).to_bits(), a.dot(b).to_bits());
        assert_eq!(va.cross(vb).to_dvec3(), a.cross(b));
        assert_eq!(V3::lmul(0.3, va).to_dvec3(), 0.3 * a);
        assert_eq!(va.scale(0.3).to_dvec3(), a * 0.3);
        assert_eq!(va.tangential(vb).to_dvec3(), a - a.dot(b) * b);
    }

    #[test]
    fn lanes_equal_scalar_per_lane() {
        let xs = [1.5, -0.25, 3.0, 1e-300, 0.0, -7.0, 2.0, 9.5];
        // no 0/0: the sign bit of a NaN is not specified (constant folding and SIMD differ)
        let ys = [2.0, 4.0, -1.0, 1e-10, 0.5, 3.0, 2.0, 0.1];
        let (a, b) = (F64s::<8>(xs), F64s::<8>(ys));
        let q = (a * b + a) / b - a.sqrt();
        let m = a.gt(b);
        let s = F64s::select(m, a, b);
        for l in 0..8 {
            let e = (xs[l] * ys[l] + xs[l]) / ys[l] - xs[l].sqrt();
            assert_eq!(q.0[l].to_bits(), e.to_bits(), "lane {l}");
            assert_eq!(F64s::lane_true(m, l), xs[l] > ys[l]);
            assert_eq!(s.0[l], if xs[l] > ys[l] { xs[l] } else { ys[l] });
        }
        let mut out = [0.0; 8];
        F32s::<8>::from_f64s(&xs).to_f64s(&mut out);
        assert_eq!(out[0], 1.5);
    }
}
