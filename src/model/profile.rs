//! Piecewise speed and load profiles: an initial value and changes (steps or linear ramps), each
//! located by its sample index so the CPU and the GPU switch at the same sample. Change times are
//! scenario times, offset by the start sequence's t0.

use super::component::component;
use super::real::Real;
use crate::params::Change;
use crate::params::validate::MAX_CHANGES;

component! {
#[derive(Clone, Copy, Debug)]
pub struct Profile<T> params ProfileParams as "Profile" {
    pub initial: T => param f32,
    pub count: usize => param u32,
    pub start_step: [u32; MAX_CHANGES] => param [u32; MAX_CHANGES],
    pub ramp_steps: [u32; MAX_CHANGES] => param [u32; MAX_CHANGES],
    pub from_value: [T; MAX_CHANGES] => param [f32; MAX_CHANGES],
    pub to_value: [T; MAX_CHANGES] => param [f32; MAX_CHANGES],
}
}

impl<T: Real> Profile<T> {
    pub fn new(initial: f64, changes: &[Change], t0_s: f64, t_s_s: f64) -> Self {
        let mut p = Self {
            initial: T::lit(initial),
            count: changes.len().min(MAX_CHANGES),
            start_step: [0; MAX_CHANGES],
            ramp_steps: [0; MAX_CHANGES],
            from_value: [T::zero(); MAX_CHANGES],
            to_value: [T::zero(); MAX_CHANGES],
        };
        let mut prev = initial;
        for (n, c) in changes.iter().take(MAX_CHANGES).enumerate() {
            p.start_step[n] = ((t0_s + c.at_s) / t_s_s).round() as u32;
            p.ramp_steps[n] = (c.ramp_s / t_s_s).round() as u32;
            p.from_value[n] = T::lit(prev);
            p.to_value[n] = T::lit(c.to);
            prev = c.to;
        }
        p
    }

    /// The profile's value at sample `k`.
    #[inline(always)]
    pub fn profile_value(&self, k: u32) -> T {
        let mut v = self.initial;
        for n in 0..self.count {
            if k >= self.start_step[n] {
                let into = k - self.start_step[n];
                v = if into < self.ramp_steps[n] {
                    let f = T::lit(into as f64) / T::lit(self.ramp_steps[n] as f64);
                    self.from_value[n] + (self.to_value[n] - self.from_value[n]) * f
                } else {
                    self.to_value[n]
                };
            }
        }
        v
    }
}
