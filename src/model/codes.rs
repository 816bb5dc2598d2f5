//! The numeric code of each discrete choice, declared once: the Rust function that encodes it (an
//! exhaustive `match`: a new variant without a code does not compile) and the WGSL constant the
//! shader compares against ([`CODES`]). The components' GPU twins (`model::twin`) store these codes,
//! and a block ([`super::block`]) shares each choice, keyed by its code.

use super::classify::Stop;
use super::compensation::CompKind;
use crate::params::{ControlMode, FieldAngle, IntegratorKind, ObserverKind, Startup, TrIdMethod};

/// Declares the numeric code of each discrete choice once: the Rust function that encodes it (an
/// exhaustive `match`: a new variant without a code does not compile) and the WGSL constant the
/// shader compares against ([`CODES`]).
macro_rules! codes {
    ($($(#[$m:meta])* fn $fname:ident($ty:ident) { $($v:ident => $c:ident = $code:expr,)* })*) => {
        $($(#[$m])* pub fn $fname(v: $ty) -> u32 {
            match v { $($ty::$v => $code,)* }
        }
        impl super::component::ToGpu<u32> for $ty {
            fn to_gpu(&self) -> u32 {
                $fname(*self)
            }
        }
        impl Coded for $ty {
            const ALL: &'static [(Self, &'static str)] = &[$(($ty::$v, stringify!($c)),)*];
        }
        /// A discrete choice every instance of a block shares: one value, checked; its code in the key.
        impl<const N: usize> super::block::FromLanes<$ty, N> for $ty {
            fn from_lanes(xs: [&$ty; N]) -> Self {
                assert!(xs.iter().all(|x| **x == *xs[0]), "instances of different block keys gathered into one block");
                *xs[0]
            }
            fn key_part(x: &$ty, key: &mut Vec<u64>) {
                key.push($fname(*x) as u64);
            }
        })*
        /// (WGSL constant, code) of every discrete choice.
        pub const CODES: &[(&str, u32)] = &[$($((stringify!($c), $code),)*)*];
    };
}

/// A discrete choice with codes: every variant with its WGSL constant's name.
pub trait Coded: Copy + 'static {
    const ALL: &'static [(Self, &'static str)];
}

/// A WGSL predicate `fn name() -> bool` on the choice the accessor `accessor()` returns, true for
/// the variants `pred` takes: the shader asks the same question as the Rust model, from its answer.
pub fn wgsl_predicate<E: Coded>(name: &str, accessor: &str, pred: fn(E) -> bool) -> String {
    let cases: Vec<String> = E::ALL.iter().filter(|(v, _)| pred(*v)).map(|(_, c)| format!("c == {c}")).collect();
    let cond = if cases.is_empty() { "false".to_string() } else { cases.join(" || ") };
    format!("fn {name}() -> bool {{\n    let c = {accessor}();\n    return {cond};\n}}\n")
}

codes! {
    /// `observer.kind`
    fn observer_code(ObserverKind) {
        Mras => OBSERVER_MRAS = 0,
        ReducedOrder => OBSERVER_REDUCED_ORDER = 1,
        FullOrderKubota => OBSERVER_FULL_ORDER_KUBOTA = 2,
        FullOrderStabilised => OBSERVER_FULL_ORDER_STABILISED = 3,
    }
    /// `observer.integrator`
    fn integrator_code(IntegratorKind) {
        Pure => INTEGRATOR_PURE = 0,
        Lpf => INTEGRATOR_LPF = 1,
        Neuron => INTEGRATOR_NEURON = 2,
    }
    /// `trid.method`
    fn trid_code(TrIdMethod) {
        Off => TRID_OFF = 0,
        Paper => TRID_PAPER = 1,
        PaperLiteral => TRID_PAPER_LITERAL = 2,
        Coupled => TRID_COUPLED = 3,
        Correlation => TRID_CORRELATION = 4,
    }
    /// `controller.startup`
    fn startup_code(Startup) {
        None => STARTUP_NONE = 0,
        Sensored => STARTUP_SENSORED = 1,
        If => STARTUP_IF = 2,
    }
    /// `controller.mode`
    fn mode_code(ControlMode) {
        Sensorless => MODE_SENSORLESS = 0,
        ObserverOnly => MODE_OBSERVER_ONLY = 1,
        Vhz => MODE_VHZ = 2,
        Replay => MODE_REPLAY = 3,
    }
    /// `controller.field_angle`
    fn field_angle_code(FieldAngle) {
        CurrentModel => FIELD_CURRENT_MODEL = 0,
        VoltageModel => FIELD_VOLTAGE_MODEL = 1,
    }
    /// The compensation of the integrator (the model's own discriminants)
    fn comp_code(CompKind) {
        Off => COMP_OFF = CompKind::Off as u32,
        Exact => COMP_EXACT = CompKind::Exact as u32,
        Continuous => COMP_CONTINUOUS = CompKind::Continuous as u32,
    }
    /// Why an instance stopped (the model's own discriminants)
    fn stop_code(Stop) {
        None => STOP_NONE = Stop::None as u32,
        NonFinite => STOP_NON_FINITE = Stop::NonFinite as u32,
        Speed => STOP_SPEED = Stop::Speed as u32,
        Flux => STOP_FLUX = Stop::Flux as u32,
        Current => STOP_CURRENT = Stop::Current as u32,
        OverCurrent => STOP_OVER_CURRENT = Stop::OverCurrent as u32,
        OverFlux => STOP_OVER_FLUX = Stop::OverFlux as u32,
        NoHandover => STOP_NO_HANDOVER = Stop::NoHandover as u32,
        StartFailed => STOP_START_FAILED = Stop::StartFailed as u32,
    }
}
