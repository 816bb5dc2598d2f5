//! What the observer and controller measure (docs/method.md §2).
//!
//! Voltage measurement = (1 + gain error)·applied voltage + DC offset (αβ and per-phase) + noise;
//! current measurement likewise, after per-phase sensors with their own offsets and gains
//! (`m_x = g_x·i_x + o_x`, then the Clarke transform of the three). Noise comes from a counter-based generator keyed by
//! (seed, instance id, step, stream): only 32-bit integer arithmetic, so the WGSL twin draws the same
//! integers.

use super::component::component;
use super::real::{Mask, Real, Vec2};
use crate::params::{Sensors as SensorConfig, VoltageSource};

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
    let h = noise_key(seed, instance_id, pcg_hash(step ^ pcg_hash(stream)));
    (pcg_hash(h), pcg_hash(h ^ 0x9E37_79B9))
}

/// The hash both words of [`noise_words`] derive from; `step_key = pcg_hash(step ^ pcg_hash(stream))`
/// is the part every instance shares.
#[inline(always)]
pub fn noise_key(seed: u32, instance_id: u32, step_key: u32) -> u32 {
    pcg_hash(seed ^ pcg_hash(instance_id ^ step_key))
}

/// `ln u` of the uniform `u = ((w >> 8) + 1)·2^-24` in (0, 1], from the float's exponent and an
/// atanh series of its mantissa (error < 1e-7; no library `ln`, so the WGSL twin computes the same).
#[inline(always)]
pub fn ln_uniform<T: Real>(w: T::Word) -> T {
    // m = 1 ..= 2^24, exact in f32 (converted as a signed integer: the same value, and a vector instruction)
    let bits = |w: u32| ((((w >> 8) + 1) as i32) as f32).to_bits();
    let e: T = T::from_word(w, |w| ((bits(w) >> 23) as i32 - 151) as f64); // exponent of m·2^-24
    let f: T = T::from_word(w, |w| f32::from_bits((bits(w) & 0x007F_FFFF) | 0x3F80_0000) as f64); // mantissa in [1, 2)
    let fold = f.gt(T::SQRT_2());
    let f = T::select(fold, f * T::lit(0.5), f);
    let e = T::select(fold, e + T::one(), e);
    // ln f = 2·atanh(s), s = (f − 1)/(f + 1), |s| < 0.172
    let s = (f - T::one()) / (f + T::one());
    let s2 = s * s;
    let series = T::one() + s2 * (T::lit(1.0 / 3.0) + s2 * (T::lit(0.2) + s2 * T::lit(1.0 / 7.0)));
    e * T::LN_2() + T::lit(2.0) * s * series
}

/// `(cos θ, sin θ)` of the uniform angle `θ = 2π·w/2^32` (to 2^-24 of a quarter turn): the top two bits
/// pick the quarter, Taylor polynomials on ±π/4 give the rest (error < 1e-7; no library sin/cos).
#[inline(always)]
pub fn unit_phasor<T: Real>(w: T::Word) -> Vec2<T> {
    let fraction: T = T::from_word(w, |w| (((w >> 6) & 0x00FF_FFFF) as i32) as f64);
    let phi = (fraction * T::lit(1.0 / 16777216.0) - T::lit(0.5)) * T::FRAC_PI_2();
    let p2 = phi * phi;
    let c = T::one()
        + p2 * (T::lit(-0.5) + p2 * (T::lit(1.0 / 24.0) + p2 * (T::lit(-1.0 / 720.0) + p2 * T::lit(1.0 / 40320.0))));
    let s = phi
        * (T::one()
            + p2 * (T::lit(-1.0 / 6.0)
                + p2 * (T::lit(1.0 / 120.0) + p2 * (T::lit(-1.0 / 5040.0) + p2 * T::lit(1.0 / 362880.0)))));
    // θ = quarter·π/2 + π/4 + φ
    let h = T::FRAC_1_SQRT_2();
    let v = Vec2::new((c - s) * h, (c + s) * h);
    let v = Vec2::select(T::word_mask(w, |w| w & 0x4000_0000 != 0), v.j(), v);
    Vec2::select(T::word_mask(w, |w| w & 0x8000_0000 != 0), v.scale(-T::one()), v)
}

/// A pair of independent standard normal numbers: Box–Muller, `√(−2 ln u₁)·(cos θ, sin θ)`.
#[inline(always)]
pub fn gauss_pair<T: Real>(seed: T::Word, instance_id: T::Word, step: u32, stream: u32) -> Vec2<T> {
    let step_key = pcg_hash(step ^ pcg_hash(stream));
    let h = T::map_words(seed, instance_id, |s, i| noise_key(s, i, step_key));
    let w1 = T::map_words(h, h, |h, _| pcg_hash(h));
    let w2 = T::map_words(h, h, |h, _| pcg_hash(h ^ 0x9E37_79B9));
    let r = (T::lit(-2.0) * ln_uniform::<T>(w1)).sqrt();
    unit_phasor::<T>(w2).scale(r)
}

/// The inverse amplitude-invariant Clarke transform: the phase values (a, b, c) of an αβ vector with
/// no zero sequence.
#[inline(always)]
pub fn phases<T: Real>(v: Vec2<T>) -> [T; 3] {
    let h = T::lit(3f64.sqrt() / 2.0) * v.b;
    let m = T::lit(-0.5) * v.a;
    [v.a, m + h, m - h]
}

/// Amplitude-invariant Clarke transform of a three-phase quantity.
#[inline(always)]
pub fn clarke<T: Real>(a: T, b: T, c: T) -> Vec2<T> {
    Vec2::new(T::lit(2.0 / 3.0) * (a - T::lit(0.5) * (b + c)), (b - c) / T::lit(3f64.sqrt()))
}

component! {
/// Sensor constants of one instance.
#[derive(Clone, Copy, Debug)]
pub struct Sensors<T: Real> params SensorParams as "SensorParams" {
    pub u_gain: T => param f32,
    /// αβ offset plus the Clarke transform of the per-phase offsets.
    pub u_offset_v: Vec2<T> => param Vec2<f32>,
    pub u_noise_std_v: T => param f32,
    pub i_gain: T => param f32,
    pub i_offset_a: Vec2<T> => param Vec2<f32>,
    pub i_noise_std_a: T => param f32,
    /// Per-phase current sensors: whether any is off (gain ≠ 1 or an offset), their gains and offsets.
    pub phase_errors: T::Mask => param u32,
    pub i_gain_abc: [T; 3] => param [f32; 3],
    pub i_offset_abc_a: [T; 3] => param [f32; 3],
    /// `sensors.voltage = reconstructed`: the observer's voltage comes from the inverter's reference.
    pub reconstructed: T::Mask => param u32,
    pub seed: T::Word => param u32,
    pub instance_id: T::Word => param u32,
}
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
            phase_errors: T::Mask::splat(
                [s.i_gain_a, s.i_gain_b, s.i_gain_c] != [1.0; 3]
                    || [s.i_offset_a_a, s.i_offset_b_a, s.i_offset_c_a] != [0.0; 3],
            ),
            i_gain_abc: [s.i_gain_a, s.i_gain_b, s.i_gain_c].map(T::lit),
            i_offset_abc_a: [s.i_offset_a_a, s.i_offset_b_a, s.i_offset_c_a].map(T::lit),
            reconstructed: T::Mask::splat(s.voltage == VoltageSource::Reconstructed),
            seed: T::words(|_| seed),
            instance_id: T::words(|_| instance_id),
        }
    }

    /// The measured voltage of sample `step` (the vector applied over that sample).
    #[inline(always)]
    pub fn measure_voltage(&self, u_applied: Vec2<T>, step: u32) -> Vec2<T> {
        let mut u = u_applied.scale(self.u_gain).add(self.u_offset_v);
        // (in a block, lanes without noise add zero)
        if self.u_noise_std_v.gt(T::zero()).any() {
            u = u.add(gauss_pair::<T>(self.seed, self.instance_id, step, STREAM_VOLTAGE).scale(self.u_noise_std_v));
        }
        u
    }

    /// The measured current at sample `step`.
    #[inline(always)]
    pub fn measure_current(&self, i_true: Vec2<T>, step: u32) -> Vec2<T> {
        let mut i = i_true;
        if self.phase_errors.any() {
            let [a, b, c] = phases(i_true);
            let (g, o) = (self.i_gain_abc, self.i_offset_abc_a);
            let m = clarke(g[0] * a + o[0], g[1] * b + o[1], g[2] * c + o[2]);
            i = Vec2::select(self.phase_errors, m, i_true);
        }
        i = i.scale(self.i_gain).add(self.i_offset_a);
        if self.i_noise_std_a.gt(T::zero()).any() {
            i = i.add(gauss_pair::<T>(self.seed, self.instance_id, step, STREAM_CURRENT).scale(self.i_noise_std_a));
        }
        i
    }
}
