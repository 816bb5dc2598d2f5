//! The voltage model's integrator, pluggable (docs/method.md §3).
//!
//! - `pure`: `x_{k+1} = x_k + T_s·e_k`; with a DC offset `U_0` in `e` the output ramps by `U_0·t`.
//! - `lpf`: `1/(s + ω_c)` discretised exactly for an input held over the sample.
//! - `neuron` (the paper's, eq (22)–(28)): neuron 1 removes the DC of the input, the pure integrator
//!   integrates, neuron 2 removes the drift of its output. One neuron: `y_{k+1} = y_k + 2·t1·(d_k − y_k)`,
//!   output `z_k = d_k − y_k` — a first-order DC blocker with pole `1 − 2·t1`.

use super::component::component;
use super::real::{Real, Vec2};
use crate::params::{Config, IntegratorKind, LpfComp, NeuronComp, Observer};

/// The neuron learning rate t1 of an observer configuration (from t1, or from the corner frequency:
/// `t1 = (1 − e^{−ω_c T_s})/2`).
pub fn neuron_t1(o: &Observer, t_s_s: f64) -> f64 {
    if o.neuron_corner_hz > 0.0 {
        (1.0 - (-2.0 * std::f64::consts::PI * o.neuron_corner_hz * t_s_s).exp()) / 2.0
    } else {
        o.neuron_t1
    }
}

/// The corner `ω_c = −ln(1 − 2·t1)/T_s` (rad/s) of a neuron with learning rate t1.
pub fn neuron_corner_rad_s(t1: f64, t_s_s: f64) -> f64 {
    -(1.0 - 2.0 * t1).ln() / t_s_s
}

/// The LPF integrator `x ← d·x + g·e` of `1/(s + ω_c)`, exact for an input held over T_s:
/// (ω_c in rad/s, d = e^{−ω_c T_s}, g = (1 − d)/ω_c).
pub fn lpf_coefficients(o: &Observer, t_s_s: f64) -> (f64, f64, f64) {
    let w_c = 2.0 * std::f64::consts::PI * o.lpf_corner_hz;
    (w_c, (-w_c * t_s_s).exp(), -(-w_c * t_s_s).exp_m1() / w_c)
}

/// The corner ω_c (rad/s, electrical) of a configuration's voltage-model integrator, the frequency
/// below which it blocks DC: the neuron chain's, the LPF's; `None` for the pure integrator. The one
/// place each integrator's corner is computed (the hand-over threshold, the injection window and
/// the four-quadrant maps all read it).
pub fn corner_rad_s(cfg: &Config) -> Option<f64> {
    let o = &cfg.observer;
    let t_s = cfg.sim.t_s_s;
    if o.kind != crate::params::ObserverKind::Mras {
        // another observer has no voltage-model integrator
        return None;
    }
    match o.integrator {
        IntegratorKind::Pure => None,
        IntegratorKind::Lpf => Some(lpf_coefficients(o, t_s).0),
        IntegratorKind::Neuron => Some(neuron_corner_rad_s(neuron_t1(o, t_s), t_s)),
    }
}

/// The integrator's DC-blocking chain as the correlation T_r law models it (`trid.corr_match`):
/// `stages` first-order stages `y ← y + rate·(x − y)`, then `gain` — none for the pure integrator,
/// the neuron chain's two, the LPF's one.
pub fn blocking_chain(o: &Observer, t_s_s: f64) -> (u32, f64, f64) {
    match o.integrator {
        IntegratorKind::Pure => (0, 0.0, 1.0),
        IntegratorKind::Neuron => (2, 2.0 * neuron_t1(o, t_s_s), 1.0),
        IntegratorKind::Lpf => {
            let (_, d, g) = lpf_coefficients(o, t_s_s);
            (1, 1.0 - d, g / t_s_s)
        }
    }
}

/// The compensated first-order stages `n` and their corner ω_c (rad/s) of a configuration, or `None`
/// when nothing is compensated. The neuron chain has two, the LPF one.
pub fn compensated_stages(cfg: &Config) -> Option<(u32, f64)> {
    let o = &cfg.observer;
    match o.integrator {
        IntegratorKind::Neuron if o.neuron_comp != NeuronComp::Off => corner_rad_s(cfg).map(|w_c| (2, w_c)),
        IntegratorKind::Lpf if o.lpf_comp != LpfComp::Off => corner_rad_s(cfg).map(|w_c| (1, w_c)),
        _ => None,
    }
}

component! {
/// One single-neuron adaptive filter, eq (28), on an αβ signal.
#[derive(Clone, Copy, Debug, Default)]
pub struct Neuron<T> params NeuronParams as "NeuronParams" state NeuronState as "NeuronState" live "NeuronLive" {
    /// The neuron's output y (its estimate of the DC part).
    pub y: Vec2<T> => state Vec2<f32> as vector,
    /// `2·t1`.
    pub rate: T => param f32,
}
}

impl<T: Real> Neuron<T> {
    pub fn new(t1: f64) -> Self {
        Self { y: Vec2::zero(), rate: T::lit(2.0 * t1) }
    }
    /// Filters one sample: returns `z_k = d_k − y_k`, then learns `y_{k+1} = y_k + 2·t1·(d_k − y_k)`.
    #[inline(always)]
    pub fn neuron_step(&mut self, d: Vec2<T>) -> Vec2<T> {
        let z = d.sub(self.y);
        self.y = self.y.add(z.scale(self.rate));
        z
    }
}

component! {
/// The integrator state and constants (one struct for every kind, as the WGSL twin has it).
#[derive(Clone, Copy, Debug)]
pub struct Integrator<T> params IntegParams as "IntegParams" state IntegState as "IntegState" live "IntegLive" {
    pub kind: IntegratorKind => param u32,
    /// The integrator's state (the stator flux for `pure` and `lpf`, the raw integral for `neuron`).
    pub x: Vec2<T> => state Vec2<f32> as vector,
    /// `lpf`: `x_{k+1} = lpf_decay·x_k + lpf_gain·e_k`.
    pub lpf_decay: T => param f32,
    pub lpf_gain: T => param f32,
    pub n1: Neuron<T> => split [NeuronParams, NeuronState] as nested,
    /// (acts only through `x − n2.y`: its linearisation gauge)
    pub n2: Neuron<T> => split [NeuronParams, NeuronState] as gauge(x),
    pub t_s: T,
}
}

impl<T: Real> Integrator<T> {
    pub fn new(o: &Observer, t_s_s: f64) -> Self {
        let (_, decay, gain) = lpf_coefficients(o, t_s_s);
        let t1 = neuron_t1(o, t_s_s);
        Self {
            kind: o.integrator,
            x: Vec2::zero(),
            lpf_decay: T::lit(decay),
            lpf_gain: T::lit(gain),
            n1: Neuron::new(t1),
            n2: Neuron::new(t1),
            t_s: T::lit(t_s_s),
        }
    }

    /// Integrates the sample-average emf `e` over one sample; returns the stator-flux estimate ψ_s.
    #[inline(always)]
    pub fn integrate(&mut self, e: Vec2<T>) -> Vec2<T> {
        match self.kind {
            IntegratorKind::Pure => {
                self.x = self.x.add(e.scale(self.t_s));
                self.x
            }
            IntegratorKind::Lpf => {
                self.x = self.x.scale(self.lpf_decay).add(e.scale(self.lpf_gain));
                self.x
            }
            IntegratorKind::Neuron => {
                let z1 = self.n1.neuron_step(e);
                self.x = self.x.add(z1.scale(self.t_s));
                self.n2.neuron_step(self.x)
            }
        }
    }
}
