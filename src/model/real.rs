//! The float type an instance is computed in.
//!
//! The f64 build is the reference; the f32 build is the twin of the WGSL shader (which has only f32).
//! Every model type is generic over [`Real`], so both builds run the same source.

use std::fmt::Debug;

/// A float the instance model can be computed in (implemented for `f32` and `f64`).
pub trait Real: num_traits::Float + num_traits::FloatConst + Default + Debug + Send + Sync + 'static {
    /// Converts a constant or parameter from the f64 configuration.
    fn lit(x: f64) -> Self;
    /// Widens to f64 for metrics, traces and reports.
    fn as_f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn as_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn as_f64(self) -> f64 {
        self as f64
    }
}

/// A two-component αβ (or MT) quantity: the space vector of a three-phase machine.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
    pub fn is_finite(self) -> bool {
        self.a.is_finite() && self.b.is_finite()
    }
}

/// Wraps an angle into [−π, π] (WGSL `sin`/`cos` are accurate only there).
#[inline(always)]
pub fn wrap_angle<T: Real>(x: T) -> T {
    let two_pi = T::PI() + T::PI();
    let mut y = x;
    if y > T::PI() {
        y = y - two_pi;
    }
    if y < -T::PI() {
        y = y + two_pi;
    }
    y
}
