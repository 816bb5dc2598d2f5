//! The GPU mirror of a model component, declared once next to the component's model code.
//!
//! A component's constants and state reach the shader as `#[repr(C)]` Pod structs of 4-byte scalars
//! ([`gpu_struct!`]): each declaration is at once the Rust type the host fills, the WGSL struct the
//! shader reads (`P.trid.corr.inv_tau`, `S.trid.corr.m`), its field table for the layout test, and, for a state,
//! its *working* twin: the struct the shader keeps in private memory between samples, with every αβ
//! pair ([`Vec2<f32>`], stored as `array<f32, 2>`) as a `vec2<f32>`. `load_state`/`store_state`
//! follow from the same declaration ([`WgslType::wgsl_copy`]).
//!
//! [`Twin`] is how a component's f32 model hands over its constants and state, and takes its state
//! back after a dispatch.

use super::real::Vec2;
use bytemuck::{Pod, Zeroable};

/// A type's WGSL spelling in storage (and, where it differs, in the shader's working state), and
/// the statements that copy it between the two.
pub trait WgslType {
    /// The storage type (the host's layout).
    fn wgsl() -> String;
    /// The working type: `vec2<f32>` for an αβ pair, the working struct for a state.
    fn wgsl_live() -> String {
        Self::wgsl()
    }
    /// WGSL statements copying `from` into `to`, storage → working (`load`) or back.
    fn wgsl_copy(to: &str, from: &str, _load: bool) -> String {
        format!("    {to} = {from};\n")
    }
    /// The shared structs this type is made of, nested ones first, each once (a component's twin
    /// nested in `Params` or `State` is declared to the shader without being listed anywhere).
    fn structs(_out: &mut Vec<StructInfo>) {}
}

impl WgslType for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
}

impl WgslType for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {N}>", T::wgsl())
    }
    fn wgsl_live() -> String {
        format!("array<{}, {N}>", T::wgsl_live())
    }
    /// Whole, or element by element where the element's working type differs (αβ pairs).
    fn wgsl_copy(to: &str, from: &str, load: bool) -> String {
        if T::wgsl_live() == T::wgsl() {
            return format!("    {to} = {from};\n");
        }
        (0..N).map(|i| T::wgsl_copy(&format!("{to}[{i}]"), &format!("{from}[{i}]"), load)).collect()
    }
    fn structs(out: &mut Vec<StructInfo>) {
        T::structs(out)
    }
}

/// An αβ pair: two f32 in storage (4-byte alignment, as Rust's), a `vec2<f32>` in the working state.
impl WgslType for Vec2<f32> {
    fn wgsl() -> String {
        "array<f32, 2>".into()
    }
    fn wgsl_live() -> String {
        "vec2<f32>".into()
    }
    fn wgsl_copy(to: &str, from: &str, load: bool) -> String {
        if load {
            format!("    {to} = vec2<f32>({from}[0], {from}[1]);\n")
        } else {
            format!("    {to} = array<f32, 2>({from}.x, {from}.y);\n")
        }
    }
}

// SAFETY: `Vec2` is `#[repr(C)]` of two `f32`: no padding, every bit pattern valid.
unsafe impl bytemuck::Zeroable for Vec2<f32> {}
unsafe impl Pod for Vec2<f32> {}

/// One shared struct, as the layout test and the prelude see it.
#[derive(Clone, Copy, Debug)]
pub struct StructInfo {
    /// The WGSL name of the storage struct.
    pub name: &'static str,
    /// (field, byte offset) in declaration order.
    pub fields: &'static [(&'static str, usize)],
    pub size: usize,
    /// The storage declaration, and the working one where the struct has one.
    pub decl: fn() -> String,
    pub live_decl: Option<fn() -> String>,
}

/// Declares a `#[repr(C)]` Pod mirror and its WGSL declaration(s). `as "Name"` is the storage struct;
/// `live "Name"` adds the shader's working struct (αβ pairs as `vec2<f32>`, nested states as their
/// working structs) and makes `load_state`/`store_state` copy field by field.
macro_rules! gpu_struct {
    ($(#[$m:meta])* pub struct $name:ident as $wgsl:literal $(live $live:literal)? { $($(#[$fm:meta])* pub $f:ident : $t:ty,)* }) => {
        $(#[$m])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $($(#[$fm])* pub $f: $t,)* }
        impl $name {
            /// (field name, byte offset), in declaration order.
            pub const FIELDS: &'static [(&'static str, usize)] = &[$((stringify!($f), std::mem::offset_of!($name, $f)),)*];
            pub const INFO: $crate::model::twin::StructInfo = $crate::model::twin::StructInfo {
                name: $wgsl,
                fields: Self::FIELDS,
                size: std::mem::size_of::<$name>(),
                decl: Self::wgsl_struct,
                live_decl: $crate::model::twin::gpu_struct!(@live_fn $($live)?),
            };
            /// The WGSL struct declaration (storage).
            pub fn wgsl_struct() -> String {
                let mut s = format!("struct {} {{\n", $wgsl);
                $(s += &format!("    {}: {},\n", stringify!($f), <$t as $crate::model::twin::WgslType>::wgsl());)*
                s + "}\n"
            }
            /// The working struct's declaration (every field in its working type).
            #[allow(dead_code)]
            fn wgsl_live_struct() -> String {
                let mut s = format!("struct {} {{\n", <Self as $crate::model::twin::WgslType>::wgsl_live());
                $(s += &format!("    {}: {},\n", stringify!($f), <$t as $crate::model::twin::WgslType>::wgsl_live());)*
                s + "}\n"
            }
        }
        impl $crate::model::twin::WgslType for $name {
            fn wgsl() -> String {
                $wgsl.into()
            }
            fn wgsl_live() -> String {
                $crate::model::twin::gpu_struct!(@live_name $wgsl $($live)?).into()
            }
            fn wgsl_copy(to: &str, from: &str, load: bool) -> String {
                if <Self as $crate::model::twin::WgslType>::wgsl_live() == $wgsl {
                    return format!("    {to} = {from};\n");
                }
                let mut s = String::new();
                $(s += &<$t as $crate::model::twin::WgslType>::wgsl_copy(
                    &format!("{to}.{}", stringify!($f)), &format!("{from}.{}", stringify!($f)), load);)*
                s
            }
            fn structs(out: &mut Vec<$crate::model::twin::StructInfo>) {
                $(<$t as $crate::model::twin::WgslType>::structs(out);)*
                if !out.iter().any(|st| st.name == $wgsl) {
                    out.push(Self::INFO);
                }
            }
        }
    };
    (@live_fn) => { None };
    (@live_fn $live:literal) => { Some(Self::wgsl_live_struct) };
    (@live_name $wgsl:literal) => { $wgsl };
    (@live_name $wgsl:literal $live:literal) => { $live };
}
pub(crate) use gpu_struct;

/// A component's f32 model, as the GPU engine sees it: its constants ([`Twin::params`]), its state
/// before a dispatch ([`Twin::state`]) and its state taken back after one ([`Twin::set_state`]). A
/// component without a state between samples (the voltage model, the sensors) has `State = ()`, one
/// without constants `Params = ()`.
pub trait Twin {
    type Params: Pod;
    type State: Pod;
    fn params(&self) -> Self::Params;
    fn state(&self) -> Self::State {
        Self::State::zeroed()
    }
    fn set_state(&mut self, _s: &Self::State) {}
}
