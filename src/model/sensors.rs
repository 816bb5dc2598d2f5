//! What the observer and controller measure (METHOD.md §2).
//!
//! Voltage measurement = (1 + gain error)·applied voltage + DC offset (αβ and per-phase) + noise;
//! current measurement likewise. Noise comes from a counter-based generator keyed by
//! (seed, instance id, step, stream): only 32-bit integer arithmetic, so the WGSL twin draws the same
//! integers.

use super::real::{Real, Vec2};
use crate::params::Sensors as SensorConfig;

/// Stream numbers of the noise generator.
pub const STREAM_VOLTAGE: u32 = 0;
pub const STREAM_CURRENT: u32 = 1;

/// PCG-RXS-M-XS 32-bit output permutation of one LCG step (O'Neill 2014), used as a hash.
#[inline(always)]
pub fn pcg_hash(x: u32) -> u32 {
    let state = x.wrapping_mul(747796405).wrapping_add(2891336453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277803737);
    (word >> 22) ^ word
}

/// Two independent 32-bit random words for (seed, instance, step, stream).
#[inline(always)]
pub fn noise_words(seed: u32, instance_id: u32, step: u32, stream: u32) -> (u32, u32) {
    let h = pcg_hash(seed ^ pcg_hash(instance_id ^ pcg_hash(step ^ pcg_hash(stream))));
    (pcg_hash(h), pcg_hash(h ^ 0x9E37_79B9))
}

/// A pair of independent standard normal numbers (Box–Muller on 24-bit uniforms in (0, 1]).
#[inline(always)]
pub fn gauss_pair<T: Real>(seed: u32, instance_id: u32, step: u32, stream: u32) -> Vec2<T> {
    let (w1, w2) = noise_words(seed, instance_id, step, stream);
    let scale = T::lit(1.0 / 16777216.0);
    let u1 = T::lit(((w1 >> 8) + 1) as f64) * scale;
    let u2 = T::lit((w2 >> 8) as f64) * scale;
    let r = (T::lit(-2.0) * u1.ln()).sqrt();
    // angle in [−π, π): WGSL sin/cos are accurate there
    let angle = (u2 + u2 - T::one()) * T::PI();
    Vec2::new(r * angle.cos(), r * angle.sin())
}

/// Amplitude-invariant Clarke transform of a three-phase quantity.
#[inline(always)]
pub fn clarke<T: Real>(a: T, b: T, c: T) -> Vec2<T> {
    Vec2::new(T::lit(2.0 / 3.0) * (a - T::lit(0.5) * (b + c)), (b - c) / T::lit(3f64.sqrt()))
}

/// Sensor constants of one instance.
#[derive(Clone, Copy, Debug)]
pub struct Sensors<T> {
    pub u_gain: T,
    /// αβ offset plus the Clarke transform of the per-phase offsets.
    pub u_offset_v: Vec2<T>,
    pub u_noise_std_v: T,
    pub i_gain: T,
    pub i_offset_a: Vec2<T>,
    pub i_noise_std_a: T,
    pub seed: u32,
    pub instance_id: u32,
}

impl<T: Real> Sensors<T> {
    pub fn new(s: &SensorConfig, seed: u32, instance_id: u32) -> Self {
        let abc = clarke(s.u_offset_a_v, s.u_offset_b_v, s.u_offset_c_v);
        Self {
            u_gain: T::lit(1.0 + s.u_gain_error),
            u_offset_v: Vec2::new(T::lit(s.u_offset_alpha_v + abc.a), T::lit(s.u_offset_beta_v + abc.b)),
            u_noise_std_v: T::lit(s.u_noise_std_v),
            i_gain: T::lit(1.0 + s.i_gain_error),
            i_offset_a: Vec2::new(T::lit(s.i_offset_alpha_a), T::lit(s.i_offset_beta_a)),
            i_noise_std_a: T::lit(s.i_noise_std_a),
            seed,
            instance_id,
        }
    }

    /// The measured voltage of sample `step` (the vector applied over that sample).
    #[inline(always)]
    pub fn measure_voltage(&self, u_applied: Vec2<T>, step: u32) -> Vec2<T> {
        let mut u = u_applied.scale(self.u_gain).add(self.u_offset_v);
        if self.u_noise_std_v > T::zero() {
            u = u.add(gauss_pair::<T>(self.seed, self.instance_id, step, STREAM_VOLTAGE).scale(self.u_noise_std_v));
        }
        u
    }

    /// The measured current at sample `step`.
    #[inline(always)]
    pub fn measure_current(&self, i_true: Vec2<T>, step: u32) -> Vec2<T> {
        let mut i = i_true.scale(self.i_gain).add(self.i_offset_a);
        if self.i_noise_std_a > T::zero() {
            i = i.add(gauss_pair::<T>(self.seed, self.instance_id, step, STREAM_CURRENT).scale(self.i_noise_std_a));
        }
        i
    }
}
