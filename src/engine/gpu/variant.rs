//! Kernel variants: the discrete choices of an instance (controller mode, field angle, integrator,
//! T_r law, normalisation, which sensors are noisy, how many profile changes, tracing) are WGSL
//! pipeline-overridable constants. Instances that share them run on one pipeline, compiled once per
//! engine; the compiler removes the code of every choice not taken.
//!
//! Why: a CPU adapter such as lavapipe executes both sides of any branch it cannot prove uniform, so
//! with the choices as runtime data every instance paid for every integrator, law and controller mode
//! (and a GPU pays for divergence and register pressure). The constants' names are those of
//! `shaders/instance.wgsl`.

use super::layout::GpuParams;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Variant {
    pub tracing: bool,
    pub mode: u32,
    pub field_angle: u32,
    pub integrator_kind: u32,
    pub tr_method: u32,
    pub mras_normalise: bool,
    pub u_noise: bool,
    pub i_noise: bool,
    /// The most changes either profile has (the profile loop's bound).
    pub profile_changes: u32,
}

impl Variant {
    /// The variant that runs `p`.
    pub fn of(p: &GpuParams, tracing: bool) -> Self {
        Self {
            tracing,
            mode: p.mode,
            field_angle: p.field_angle,
            integrator_kind: p.integrator_kind,
            tr_method: p.tr_method,
            mras_normalise: p.mras_normalise != 0,
            u_noise: p.u_noise_std_v > 0.0,
            i_noise: p.i_noise_std_a > 0.0,
            profile_changes: p.speed_ref.count.max(p.load.count),
        }
    }

    /// The pipeline constants, by their WGSL names.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        vec![
            ("TRACING", b(self.tracing)),
            ("MODE", self.mode as f64),
            ("FIELD_ANGLE", self.field_angle as f64),
            ("INTEGRATOR_KIND", self.integrator_kind as f64),
            ("TR_METHOD", self.tr_method as f64),
            ("MRAS_NORMALISE", b(self.mras_normalise)),
            ("U_NOISE", b(self.u_noise)),
            ("I_NOISE", b(self.i_noise)),
            ("PROFILE_CHANGES", self.profile_changes as f64),
        ]
    }
}
