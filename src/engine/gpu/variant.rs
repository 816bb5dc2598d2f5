//! Kernel variants: the discrete choices of an instance (controller mode, field angle, integrator,
//! its compensation, T_r law, normalisation, start-up aid, which sensors are noisy, how many profile
//! changes, tracing) are WGSL
//! pipeline-overridable constants. Instances that share them run on one pipeline, compiled once per
//! engine; the compiler removes the code of every choice not taken. Groups with too little work to
//! repay a compilation share one generic pipeline that reads the choices per instance.
//!
//! Why: a CPU adapter such as lavapipe executes both sides of any branch it cannot prove uniform, so
//! with the choices as runtime data every instance paid for every integrator, law and controller mode
//! (and a GPU pays for divergence and register pressure). The constants' names are those of
//! `shaders/instance.wgsl`.

use super::layout::{DYNAMIC, GpuParams};

/// Below this much work (instance-samples) a group runs on the generic pipeline: a compilation costs
/// ≈ 1 s on lavapipe, which specialisation (≈ 1.7× there) wins back only above ≈ 5e7 samples.
pub const SPECIALISE_MIN_STEPS: u64 = 50_000_000;

/// The pipeline constants of one kernel; every field but `tracing` may be [`DYNAMIC`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Variant {
    pub tracing: bool,
    pub mode: u32,
    pub field_angle: u32,
    pub integrator_kind: u32,
    pub tr_method: u32,
    /// 0 or 1
    pub mras_normalise: u32,
    pub u_noise: u32,
    pub i_noise: u32,
    /// The most changes either profile has (the profile loop's bound).
    pub profile_changes: u32,
    pub startup: u32,
    pub comp_kind: u32,
}

impl Variant {
    /// The specialised variant that runs `p`.
    pub fn of(p: &GpuParams, tracing: bool) -> Self {
        Self {
            tracing,
            mode: p.mode,
            field_angle: p.field_angle,
            integrator_kind: p.integ.kind,
            tr_method: p.trid.method,
            mras_normalise: (p.mras.normalise != 0) as u32,
            u_noise: (p.sensors.u_noise_std_v > 0.0) as u32,
            i_noise: (p.sensors.i_noise_std_a > 0.0) as u32,
            profile_changes: p.speed_ref.count.max(p.load.count),
            startup: p.startup.kind,
            comp_kind: p.comp.kind,
        }
    }

    /// The generic variant: every choice read per instance.
    pub fn generic(tracing: bool) -> Self {
        Self {
            tracing,
            mode: DYNAMIC,
            field_angle: DYNAMIC,
            integrator_kind: DYNAMIC,
            tr_method: DYNAMIC,
            mras_normalise: DYNAMIC,
            u_noise: DYNAMIC,
            i_noise: DYNAMIC,
            profile_changes: DYNAMIC,
            startup: DYNAMIC,
            comp_kind: DYNAMIC,
        }
    }

    /// The pipeline constants, by their WGSL names.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("TRACING", if self.tracing { 1.0 } else { 0.0 }),
            ("MODE", self.mode as f64),
            ("FIELD_ANGLE", self.field_angle as f64),
            ("INTEGRATOR_KIND", self.integrator_kind as f64),
            ("TR_METHOD", self.tr_method as f64),
            ("MRAS_NORMALISE", self.mras_normalise as f64),
            ("U_NOISE", self.u_noise as f64),
            ("I_NOISE", self.i_noise as f64),
            ("PROFILE_CHANGES", self.profile_changes as f64),
            ("STARTUP", self.startup as f64),
            ("COMP_KIND", self.comp_kind as f64),
        ]
    }
}
