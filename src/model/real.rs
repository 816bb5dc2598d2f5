//! The float type an instance is computed in.
//!
//! The f64 build is the reference; the f32 build is the twin of the WGSL shader (which has only f32);
//! [`Lanes`](super::lanes::Lanes) computes a block of instances at once, one per SIMD lane. Every model
//! type is generic over [`Real`], so all builds run the same source.
//!
//! Because a value may hold several instances, the model never branches on a float: a comparison
//! gives a [`Mask`] (a `bool` for one instance) and [`Real::select`] picks per lane, as WGSL `select`
//! does. Branches on discrete choices (integrator kind, T_r law, sample index) stay `if`s: the
//! instances of a block share them.

use std::fmt::Debug;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Per-instance truth values: `bool` for one instance, one flag per lane for a block.
pub trait Mask:
    Copy + Debug + Send + Sync + 'static + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    fn splat(b: bool) -> Self;
    /// True when every lane is.
    fn all(self) -> bool;
    /// True when some lane is.
    fn any(self) -> bool;
    fn lane(self, i: usize) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _: usize) -> bool {
        self
    }
}

/// A float the instance model can be computed in: `f32`, `f64`, or a block of either in lanes.
#[allow(non_snake_case)] // the constants keep their mathematical names, as `num_traits` spells them
pub trait Real:
    Copy
    + Default
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    type Mask: Mask;
    /// Per-instance 32-bit words (seeds, ids, random words, codes): `u32`, or one per lane.
    type Word: Copy + Debug + PartialEq + Send + Sync + 'static;
    /// Instances held (1 for `f32`/`f64`).
    const LANES: usize;

    /// A constant or parameter from the f64 configuration, the same in every lane.
    fn lit(x: f64) -> Self;
    /// Lane i, widened to f64 (for metrics, traces and reports).
    fn lane(self, i: usize) -> f64;
    /// The value of a one-instance float, widened to f64.
    #[inline(always)]
    fn as_f64(self) -> f64 {
        self.lane(0)
    }
    /// Runs `f`, one part of a step: for one instance simply `f()` (inlined); for a block a function
    /// of its own compiled for the block's instructions ([`Isa::part`](super::lanes::Isa::part)), so
    /// that no function of a block's step grows past what the compiler's optimiser handles quickly.
    /// Call it through [`part!`], which makes `f` an always-inlined closure: a closure the optimiser
    /// declines to inline would be compiled without the block's target features.
    #[inline(always)]
    fn part<R>(f: impl FnOnce() -> R) -> R {
        f()
    }

    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn exp(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    /// The larger; a NaN operand loses (as `f64::max`).
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// `a` where `m`, else `b`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    /// Words lane by lane: lane i holds `f(i)`.
    fn words(f: impl FnMut(usize) -> u32) -> Self::Word;
    fn word_lane(w: Self::Word, i: usize) -> u32;
    /// `f` applied lane by lane to two words.
    fn map_words(a: Self::Word, b: Self::Word, f: impl Fn(u32, u32) -> u32) -> Self::Word;
    /// A float from each lane's word.
    fn from_word(w: Self::Word, f: impl Fn(u32) -> f64) -> Self;
    /// A flag from each lane's word.
    fn word_mask(w: Self::Word, f: impl Fn(u32) -> bool) -> Self::Mask;
    fn select_word(m: Self::Mask, a: Self::Word, b: Self::Word) -> Self::Word;

    #[inline(always)]
    fn zero() -> Self {
        Self::lit(0.0)
    }
    #[inline(always)]
    fn one() -> Self {
        Self::lit(1.0)
    }
    #[inline(always)]
    fn PI() -> Self {
        Self::lit(std::f64::consts::PI)
    }
    #[inline(always)]
    fn FRAC_PI_2() -> Self {
        Self::lit(std::f64::consts::FRAC_PI_2)
    }
    #[inline(always)]
    fn FRAC_1_SQRT_2() -> Self {
        Self::lit(std::f64::consts::FRAC_1_SQRT_2)
    }
    #[inline(always)]
    fn SQRT_2() -> Self {
        Self::lit(std::f64::consts::SQRT_2)
    }
    #[inline(always)]
    fn LN_2() -> Self {
        Self::lit(std::f64::consts::LN_2)
    }
}

/// One part of a step in `$t` ([`Real::part`]): `$body` in an always-inlined closure, so that for a
/// block it is compiled inside the part's function, with the block's target features.
macro_rules! part {
    ($t:ty, $body:expr) => {
        <$t as $crate::model::Real>::part(
            #[inline(always)]
            || $body,
        )
    };
}
pub(crate) use part;

macro_rules! scalar_real {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            type Word = u32;
            const LANES: usize = 1;
            #[inline(always)]
            fn lit(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn lane(self, _: usize) -> f64 {
                self as f64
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
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <$t>::cos(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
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
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m { a } else { b }
            }
            #[inline(always)]
            fn words(mut f: impl FnMut(usize) -> u32) -> u32 {
                f(0)
            }
            #[inline(always)]
            fn word_lane(w: u32, _: usize) -> u32 {
                w
            }
            #[inline(always)]
            fn map_words(a: u32, b: u32, f: impl Fn(u32, u32) -> u32) -> u32 {
                f(a, b)
            }
            #[inline(always)]
            fn from_word(w: u32, f: impl Fn(u32) -> f64) -> Self {
                f(w) as $t
            }
            #[inline(always)]
            fn word_mask(w: u32, f: impl Fn(u32) -> bool) -> bool {
                f(w)
            }
            #[inline(always)]
            fn select_word(m: bool, a: u32, b: u32) -> u32 {
                if m { a } else { b }
            }
        }
    };
}

scalar_real!(f64);
scalar_real!(f32);

/// A two-component αβ (or MT) quantity: the space vector of a three-phase machine.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Vec2<T> {
    pub a: T,
    pub b: T,
}

// Named methods rather than operator traits: each maps to one WGSL expression of the twin.
#[allow(clippy::should_implement_trait)]
impl<T: Real> Vec2<T> {
    #[inline(always)]
    pub fn new(a: T, b: T) -> Self {
        Self { a, b }
    }
    #[inline(always)]
    pub fn zero() -> Self {
        Self::new(T::zero(), T::zero())
    }
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        Self::new(self.a + o.a, self.b + o.b)
    }
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        Self::new(self.a - o.a, self.b - o.b)
    }
    #[inline(always)]
    pub fn scale(self, k: T) -> Self {
        Self::new(self.a * k, self.b * k)
    }
    /// `J·x = (−x_β, x_α)`: rotation by +90°.
    #[inline(always)]
    pub fn j(self) -> Self {
        Self::new(-self.b, self.a)
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.a * o.a + self.b * o.b
    }
    /// `self × o = self_α o_β − self_β o_α` (positive when `o` leads `self`).
    #[inline(always)]
    pub fn cross(self, o: Self) -> T {
        self.a * o.b - self.b * o.a
    }
    #[inline(always)]
    pub fn norm2(self) -> T {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(self) -> T {
        self.norm2().sqrt()
    }
    /// Complex product, `self` and `o` read as `a + j·b`.
    #[inline(always)]
    pub fn cmul(self, o: Self) -> Self {
        Self::new(self.a * o.a - self.b * o.b, self.a * o.b + self.b * o.a)
    }
    /// Expresses a stationary-frame vector in the frame whose unit phasor is `u` (αβ → MT).
    #[inline(always)]
    pub fn to_frame(self, u: Self) -> Self {
        Self::new(self.a * u.a + self.b * u.b, self.b * u.a - self.a * u.b)
    }
    /// Inverse of [`Vec2::to_frame`] (MT → αβ).
    #[inline(always)]
    pub fn from_frame(self, u: Self) -> Self {
        Self::new(self.a * u.a - self.b * u.b, self.a * u.b + self.b * u.a)
    }
    #[inline(always)]
    pub fn is_finite(self) -> T::Mask {
        self.a.is_finite() & self.b.is_finite()
    }
    /// `a` where `m`, else `b`, lane by lane.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        Self::new(T::select(m, a.a, b.a), T::select(m, a.b, b.b))
    }
}

/// Wraps an angle into [−π, π] (WGSL `sin`/`cos` are accurate only there).
#[inline(always)]
pub fn wrap_angle<T: Real>(x: T) -> T {
    let two_pi = T::PI() + T::PI();
    let y = T::select(x.gt(T::PI()), x - two_pi, x);
    T::select(y.lt(-T::PI()), y + two_pi, y)
}

/// The unit phasor of `v`, or the α axis while `v` is (nearly) zero — before any flux exists.
#[inline(always)]
pub fn unit_or_alpha<T: Real>(v: Vec2<T>) -> Vec2<T> {
    let m = v.norm();
    Vec2::select(m.gt(T::lit(1e-6)), v.scale(T::one() / m), Vec2::new(T::one(), T::zero()))
}

/// `eˣ` for the small `x = −T_s/T̂_r` of eq (8): `1 + x·(1 + x/2! + … + x⁷/8!)`, exact to rounding in
/// f64 for |x| < 1/32 (truncation below 3e-18); the library exponential beyond (T̂_r < 32·T_s).
#[inline(always)]
pub fn exp_small<T: Real>(x: T) -> T {
    let small = x.abs().lt(T::lit(1.0 / 32.0));
    // Horner form written out term by term, as `current_model::phi1`'s (a loop over n stays one in
    // the block engine)
    #[inline(always)]
    fn term<T: Real>(phi: T, x: T, n: f64) -> T {
        T::one() + phi * x * (T::one() / T::lit(n))
    }
    let mut phi = T::one();
    phi = term(phi, x, 8.0);
    phi = term(phi, x, 7.0);
    phi = term(phi, x, 6.0);
    phi = term(phi, x, 5.0);
    phi = term(phi, x, 4.0);
    phi = term(phi, x, 3.0);
    phi = term(phi, x, 2.0);
    let e = T::one() + x * phi;
    if small.all() {
        return e;
    }
    T::select(small, e, x.exp())
}
