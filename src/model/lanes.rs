//! A block of instances in SIMD lanes: [`Lanes`] is a [`Real`] holding one value per instance.
//!
//! Every operation is the scalar operation lane by lane (IEEE add, multiply, divide and square root
//! round the same in a vector register), so a lane computes bit for bit what the scalar instance
//! computes; the compiler turns the fixed-length loops into vector instructions.
//!
//! A block's float also names the instructions its code is compiled for ([`Isa`]), and the step of a
//! block is cut into parts ([`Real::part`]), each its own function compiled for them: inlined into one
//! function, the step of a block of 32 lanes was a function so large that LLVM's passes over it
//! (mem2reg, the loop passes) took the release build beyond an hour on 2 cores.

use super::real::{Mask, Real};
use std::fmt::Debug;
use std::marker::PhantomData;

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

/// The instructions a block's parts are compiled for (each part of its step a function of its own
/// with these target features: [`Real::part`]).
pub trait Isa: Copy + Default + Debug + PartialEq + Send + Sync + 'static {
    /// Runs `f` as a function of its own compiled for these instructions. Panics where the processor
    /// lacks them (the engine builds blocks only for a level it has: `engine::cpu::Simd::available`).
    fn part<R>(f: impl FnOnce() -> R) -> R;
}

/// The target's own instructions (on x86-64 the baseline SSE2): the tests' blocks, other targets.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Portable;

impl Isa for Portable {
    #[inline(never)]
    fn part<R>(f: impl FnOnce() -> R) -> R {
        f()
    }
}

/// An x86-64 instruction level: its marker type, and its `part` a function of its own compiled with
/// the target feature (`#[inline(never)]`, so each part stays its own function), run only after
/// checking that the processor has it. Elsewhere no block of the level exists.
macro_rules! x86_isa {
    ($(#[$doc:meta])* $name:ident, $feature:tt, $part_fn:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $name;

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline(never)]
        unsafe fn $part_fn<R>(f: impl FnOnce() -> R) -> R {
            f()
        }

        impl Isa for $name {
            #[inline(always)]
            fn part<R>(f: impl FnOnce() -> R) -> R {
                #[cfg(target_arch = "x86_64")]
                {
                    assert!(
                        is_x86_feature_detected!($feature),
                        concat!("a block compiled for ", $feature, " on a processor without it")
                    );
                    // SAFETY: the processor has the feature (checked above).
                    unsafe { $part_fn(f) }
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    let _ = f;
                    unreachable!(concat!(stringify!($name), " blocks exist on x86-64 only"))
                }
            }
        }
    };
}

x86_isa!(
    /// AVX2 (FMA stays off: the compiler fuses nothing the scalar code rounds twice either way).
    Avx2, "avx2", part_avx2
);
x86_isa!(
    /// AVX-512 (foundation).
    Avx512, "avx512f", part_avx512
);

/// `N` values of the scalar float `S`, one per instance of a block, computed with `I`'s instructions.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<S, const N: usize, I = Portable>(pub [S; N], PhantomData<I>);

impl<S, const N: usize, I> Lanes<S, N, I> {
    #[inline(always)]
    pub fn new(v: [S; N]) -> Self {
        Self(v, PhantomData)
    }
}

impl<S: Real, const N: usize, I: Isa> Default for Lanes<S, N, I> {
    fn default() -> Self {
        Self::new([S::default(); N])
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<S: Real, const N: usize, I: Isa> $trait for Lanes<S, N, I> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Self::new(from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}

lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<S: Real, const N: usize, I: Isa> Neg for Lanes<S, N, I> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(from_fn(|i| -self.0[i]))
    }
}

impl<S: Real<Mask = bool, Word = u32>, const N: usize, I: Isa> Lanes<S, N, I> {
    #[inline(always)]
    fn map(self, f: impl Fn(S) -> S) -> Self {
        Self::new(from_fn(|i| f(self.0[i])))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(S, S) -> S) -> Self {
        Self::new(from_fn(|i| f(self.0[i], o.0[i])))
    }
    #[inline(always)]
    fn test(self, o: Self, f: impl Fn(S, S) -> bool) -> LaneMask<N> {
        LaneMask(from_fn(|i| f(self.0[i], o.0[i])))
    }
}

impl<S: Real<Mask = bool, Word = u32>, const N: usize, I: Isa> Real for Lanes<S, N, I> {
    type Mask = LaneMask<N>;
    type Word = [u32; N];
    const LANES: usize = N;

    #[inline(always)]
    fn lit(x: f64) -> Self {
        Self::new([S::lit(x); N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i].as_f64()
    }
    #[inline(always)]
    fn part<R>(f: impl FnOnce() -> R) -> R {
        I::part(f)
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
        Self::new(from_fn(|i| if m.0[i] { a.0[i] } else { b.0[i] }))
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
        Self::new(from_fn(|i| S::lit(f(w[i]))))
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
