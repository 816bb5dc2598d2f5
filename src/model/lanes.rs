//! A block of instances in SIMD lanes: [`Lanes`] is a [`Real`] holding one value per instance.
//!
//! Every operation is the scalar operation lane by lane (IEEE add, multiply, divide and square root
//! round the same in a vector register), so a lane computes bit for bit what the scalar instance
//! computes; the compiler turns the fixed-length loops into vector instructions.

use super::real::{Mask, Real};

/// `[f(0), …, f(N−1)]` by a plain loop (always inlined, unlike `std::array::from_fn`, so the
/// compiler sees whole vector operations).
#[inline(always)]
fn from_fn<U: Copy + Default, const N: usize>(f: impl Fn(usize) -> U) -> [U; N] {
    let mut out = [U::default(); N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// One flag per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneMask<const N: usize>(pub [bool; N]);

impl<const N: usize> BitAnd for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        Self(from_fn(|i| self.0[i] & o.0[i]))
    }
}

impl<const N: usize> BitOr for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        Self(from_fn(|i| self.0[i] | o.0[i]))
    }
}

impl<const N: usize> Not for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(from_fn(|i| !self.0[i]))
    }
}

impl<const N: usize> Mask for LaneMask<N> {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        Self([b; N])
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(true, |a, &b| a & b)
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i]
    }
}

/// `N` values of the scalar float `S`, one per instance of a block.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<S, const N: usize>(pub [S; N]);

impl<S: Real, const N: usize> Default for Lanes<S, N> {
    fn default() -> Self {
        Self([S::default(); N])
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<S: Real, const N: usize> $trait for Lanes<S, N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Self(from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}

lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<S: Real, const N: usize> Neg for Lanes<S, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(from_fn(|i| -self.0[i]))
    }
}

impl<S: Real<Mask = bool, Word = u32>, const N: usize> Lanes<S, N> {
    #[inline(always)]
    fn map(self, f: impl Fn(S) -> S) -> Self {
        Self(from_fn(|i| f(self.0[i])))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(S, S) -> S) -> Self {
        Self(from_fn(|i| f(self.0[i], o.0[i])))
    }
    #[inline(always)]
    fn test(self, o: Self, f: impl Fn(S, S) -> bool) -> LaneMask<N> {
        LaneMask(from_fn(|i| f(self.0[i], o.0[i])))
    }
}

impl<S: Real<Mask = bool, Word = u32>, const N: usize> Real for Lanes<S, N> {
    type Mask = LaneMask<N>;
    type Word = [u32; N];
    const LANES: usize = N;

    #[inline(always)]
    fn lit(x: f64) -> Self {
        Self([S::lit(x); N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i].as_f64()
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(S::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(S::abs)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        self.map(S::exp)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.map(S::sin)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.map(S::cos)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, S::max)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.zip(o, S::min)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> LaneMask<N> {
        self.test(o, S::gt)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> LaneMask<N> {
        self.test(o, S::ge)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> LaneMask<N> {
        self.test(o, S::lt)
    }
    #[inline(always)]
    fn is_finite(self) -> LaneMask<N> {
        LaneMask(from_fn(|i| self.0[i].is_finite()))
    }
    #[inline(always)]
    fn select(m: LaneMask<N>, a: Self, b: Self) -> Self {
        Self(from_fn(|i| if m.0[i] { a.0[i] } else { b.0[i] }))
    }
    #[inline(always)]
    fn words(mut f: impl FnMut(usize) -> u32) -> [u32; N] {
        let mut out = [0; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = f(i);
        }
        out
    }
    #[inline(always)]
    fn word_lane(w: [u32; N], i: usize) -> u32 {
        w[i]
    }
    #[inline(always)]
    fn map_words(a: [u32; N], b: [u32; N], f: impl Fn(u32, u32) -> u32) -> [u32; N] {
        from_fn(|i| f(a[i], b[i]))
    }
    #[inline(always)]
    fn from_word(w: [u32; N], f: impl Fn(u32) -> f64) -> Self {
        Self(from_fn(|i| S::lit(f(w[i]))))
    }
    #[inline(always)]
    fn word_mask(w: [u32; N], f: impl Fn(u32) -> bool) -> LaneMask<N> {
        LaneMask(from_fn(|i| f(w[i])))
    }
    #[inline(always)]
    fn select_word(m: LaneMask<N>, a: [u32; N], b: [u32; N]) -> [u32; N] {
        from_fn(|i| if m.0[i] { a[i] } else { b[i] })
    }
}
