//! Kernel variants: the discrete choices of an instance (controller mode, field angle, observer,
//! integrator, its compensation, T_r law, normalisation, start-up aid, which sensors are noisy, how
//! many profile changes, the saturated plant, the averaged inverter and its ripple band, tracing)
//! are WGSL
//! pipeline-overridable constants. Instances that share them run on one pipeline, compiled once per
//! engine; the compiler removes the code of every choice not taken. Groups with too little work to
//! repay a compilation share one generic pipeline that reads the choices per instance.
//!
//! Why: a CPU adapter such as lavapipe executes both sides of any branch it cannot prove uniform, so
//! with the choices as runtime data every instance paid for every integrator, law and controller mode
//! (and a GPU pays for divergence and register pressure). The shader's `override`s and accessors
//! are generated from [`choices!`]'s table (with the prelude: `shader::shader_source`).

use super::layout::{DYNAMIC, GpuParams};

/// Below this much work (instance-samples) a group runs on the generic pipeline: a compilation costs
/// ≈ 1 s on lavapipe, which specialisation (≈ 1.7× there) wins back only above ≈ 5e7 samples.
pub const SPECIALISE_MIN_STEPS: u64 = 50_000_000;

/// Declares each discrete choice a kernel may be specialised on, once: the `Variant` field (named as
/// the shader's accessor), its pipeline-overridable constant, the accessor's type (a code, or a
/// flag for which the constant is 0 or 1), what the accessor returns per instance when the kernel is
/// generic (a WGSL expression over `P` and the accessor's arguments), and the value an instance's
/// Params give it. The struct, [`Variant::of`], [`Variant::generic`], [`Variant::constants`] and the
/// shader's `override` declarations and accessors ([`wgsl_overrides`]) follow from it.
macro_rules! choices {
    ($($(#[$m:meta])* $field:ident($($args:literal)?): $name:literal, $kind:ident = $per_instance:literal, $of:expr;)*) => {
        /// The pipeline constants of one kernel; every field but `tracing` may be [`DYNAMIC`].
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct Variant {
            pub tracing: bool,
            $($(#[$m])* pub $field: u32,)*
        }

        impl Variant {
            /// The specialised variant that runs `p`.
            pub fn of(p: &GpuParams, tracing: bool) -> Self {
                Self { tracing, $($field: ($of)(p),)* }
            }

            /// The generic variant: every choice read per instance.
            pub fn generic(tracing: bool) -> Self {
                Self { tracing, $($field: DYNAMIC,)* }
            }

            /// The pipeline constants, by their WGSL names.
            pub fn constants(&self) -> Vec<(&'static str, f64)> {
                vec![("TRACING", if self.tracing { 1.0 } else { 0.0 }), $(($name, self.$field as f64),)*]
            }
        }

        /// The shader's `override` declarations and their accessors: the constant where the kernel is
        /// specialised on it, else the instance's own value.
        pub fn wgsl_overrides() -> String {
            let mut s = String::from("override TRACING: bool = false;\n");
            $(s += &choice_wgsl(stringify!($field), $name, stringify!($kind), choices!(@args $($args)?), $per_instance);)*
            // the Rust model's predicates on a choice, asked of the shader's accessor
            s += &crate::model::codes::wgsl_predicate("trid_injects", "tr_method", crate::params::TrIdMethod::injects);
            s
        }
    };
    (@args) => { "" };
    (@args $a:literal) => { $a };
}

/// One choice's WGSL: `override NAME: u32 = DYNAMIC;` and `fn field(args) -> type`.
fn choice_wgsl(field: &str, name: &str, kind: &str, args: &str, per_instance: &str) -> String {
    let (ty, fixed) = match kind {
        "flag" => ("bool", format!("{name} != 0u")),
        _ => ("u32", name.to_string()),
    };
    format!(
        "override {name}: u32 = DYNAMIC;\nfn {field}({args}) -> {ty} {{\n    return select({fixed}, {per_instance}, {name} == DYNAMIC);\n}}\n"
    )
}

choices! {
    /// `controller.mode`
    mode(): "MODE", code = "P.mode", |p: &GpuParams| p.mode;
    /// `controller.field_angle`
    field_angle(): "FIELD_ANGLE", code = "P.field_angle", |p: &GpuParams| p.field_angle;
    /// `observer.integrator`
    integrator_kind(): "INTEGRATOR_KIND", code = "P.vm.integrator.kind", |p: &GpuParams| p.vm.integrator.kind;
    /// `trid.method`
    tr_method(): "TR_METHOD", code = "P.trid.method", |p: &GpuParams| p.trid.method;
    /// `observer.normalise`
    mras_normalise(): "MRAS_NORMALISE", flag = "P.mras.normalise != 0u", |p: &GpuParams| (p.mras.normalise != 0) as u32;
    /// whether the voltage sensor is noisy
    u_noise(): "U_NOISE", flag = "P.sensors.u_noise_std_v > 0.0", |p: &GpuParams| (p.sensors.u_noise_std_v > 0.0) as u32;
    /// whether the current sensor is noisy
    i_noise(): "I_NOISE", flag = "P.sensors.i_noise_std_a > 0.0", |p: &GpuParams| (p.sensors.i_noise_std_a > 0.0) as u32;
    /// The most changes either profile has (the profile loop's constant bound).
    profile_changes("count: u32"): "PROFILE_CHANGES", code = "count", |p: &GpuParams| p.speed_ref.count.max(p.load.count);
    /// `controller.startup`
    startup_kind(): "STARTUP", code = "P.startup.kind", |p: &GpuParams| p.startup.kind;
    /// the integrator's compensation
    comp_kind(): "COMP_KIND", code = "P.vm.comp.kind", |p: &GpuParams| p.vm.comp.kind;
    /// `observer.kind` (a one-flux observer's code is a fifth of the shader: as runtime data every
    /// instance paid for all four observers on lavapipe)
    observer_kind(): "OBSERVER_KIND", code = "P.observer", |p: &GpuParams| p.observer;
    /// `machine.saturation` (the saturated plant is a second RK4 step: as runtime data lavapipe ran
    /// both plants for every instance, 6.4e7 → 4.3e7 instance-steps/s at the commit that added it)
    plant_saturated(): "PLANT_SATURATED", flag = "P.plant.saturated != 0u", |p: &GpuParams| (p.plant.saturated != 0) as u32;
    /// `inverter.model = averaged`
    inverter_averaged(): "INVERTER_AVERAGED", flag = "P.inverter.averaged != 0u", |p: &GpuParams| (p.inverter.averaged != 0) as u32;
    /// `inverter.ripple_band`
    inverter_ripple(): "INVERTER_RIPPLE", flag = "P.inverter.ripple != 0u", |p: &GpuParams| (p.inverter.ripple != 0) as u32;
}
