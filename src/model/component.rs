//! How a model component is declared: once, as its struct. [`component!`] takes the struct (generic
//! over its float `T`) with, after a field's type, what the GPU engine keeps of it —
//!
//! - `=> param G`: a constant, `G` its GPU type (`f32`, `u32` for a count, a flag or a coded choice,
//!   `Vec2<f32>`, an array of them, or a nested component's params twin);
//! - `=> state G`: state kept between samples (the same types, or a nested component's state twin);
//! - `=> split [P, S]`: a nested component with both;
//! - nothing: host-only (derived for the host, or kept by the shader as a sample's local);
//!
//! and, after a state's GPU type, what the state is to the linearised loop
//! ([`super::lin_state`]): `as vector` (an αβ vector, rotated into the flux frame), `as scalar`,
//! `as nested` (a nested component's own tagged states), `as gauge(x)` (a nested component whose
//! vectors act only through their difference from the vector `x`: absorbed into `x`, no coordinate of
//! their own), `as vector_if(flag)` (an αβ vector that is a state only where the bool field `flag`
//! is set: the pending command of a computation delay). A state without a tag is not part of the loop (a metric's accumulator, a counter of
//! the start sequence): the linearisation holds it.
//!
//! and writes from it: the struct as declared; its lane-by-lane gather for a block
//! ([`super::block::FromLanes`]); and, where the header names them (`params Name as "Wgsl"`,
//! `state Name as "Wgsl" live "WgslLive"`), its GPU twins ([`super::twin::gpu_struct!`]: the Pod
//! structs, their WGSL declarations and the layout test's tables) with [`Twin`](super::twin::Twin):
//! `params()`, `state()` and `set_state()`. `model::instance::Instance` is declared the same way
//! (its twins are the shader's `Params` and `State`, nested as the model nests its components:
//! `P.vm.integrator`, `S.trid.corr`). A field added to a component or to the instance therefore
//! touches its model file and the shader that reads it, nothing else.

/// A model value as its GPU twin stores it (f32 stays f32; a flag, count or coded choice becomes
/// `u32`; a nested component becomes its twin).
pub trait ToGpu<G> {
    fn to_gpu(&self) -> G;
}

/// A state value taken back from its GPU twin.
pub trait FromGpu<G> {
    fn take_gpu(&mut self, g: &G);
}

macro_rules! same_type {
    ($($t:ty),*) => {$(
        impl ToGpu<$t> for $t {
            fn to_gpu(&self) -> $t {
                *self
            }
        }
        impl FromGpu<$t> for $t {
            fn take_gpu(&mut self, g: &$t) {
                *self = *g;
            }
        }
    )*};
}
same_type!(f32, u32, super::real::Vec2<f32>);

impl ToGpu<u32> for bool {
    fn to_gpu(&self) -> u32 {
        *self as u32
    }
}

impl ToGpu<u32> for usize {
    fn to_gpu(&self) -> u32 {
        *self as u32
    }
}

impl FromGpu<u32> for bool {
    fn take_gpu(&mut self, g: &u32) {
        *self = *g != 0;
    }
}

impl FromGpu<u32> for usize {
    fn take_gpu(&mut self, g: &u32) {
        *self = *g as usize;
    }
}

impl<X: ToGpu<G>, G, const N: usize> ToGpu<[G; N]> for [X; N] {
    fn to_gpu(&self) -> [G; N] {
        std::array::from_fn(|i| self[i].to_gpu())
    }
}

impl<X: FromGpu<G>, G, const N: usize> FromGpu<[G; N]> for [X; N] {
    fn take_gpu(&mut self, g: &[G; N]) {
        for (x, g) in self.iter_mut().zip(g) {
            x.take_gpu(g);
        }
    }
}

/// See the module documentation.
macro_rules! component {
    // entry: the header goes along as one group; every field is sorted into
    // [all fields] [params] [state] [linearisation tags]
    (
        $(#[$m:meta])*
        pub struct $name:ident<$t:ident $(: $b:ident)?>
        $(params $pn:ident as $pw:literal)? $(state $sn:ident as $sw:literal live $sl:literal)?
        { $($body:tt)* }
    ) => {
        $crate::model::component::component!(@munch
            [($(#[$m])*) $name $t ($($b)?) ($($pn $pw)?) ($($sn $sw $sl)?)]
            [] [] [] [] $($body)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] $lin:tt
        $(#[$fm:meta])* pub $f:ident : $ft:ty => param $g:ty, $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)* {$f $g}] [$($sta)*] $lin $($rest)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] [$($lin:tt)*]
        $(#[$fm:meta])* pub $f:ident : $ft:ty => state $g:ty as $lt:ident $(($la:ident))?, $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)*] [$($sta)* {$f $g}] [$($lin)* {$f $lt ($($la)?)}] $($rest)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] $lin:tt
        $(#[$fm:meta])* pub $f:ident : $ft:ty => state $g:ty, $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)*] [$($sta)* {$f $g}] $lin $($rest)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] [$($lin:tt)*]
        $(#[$fm:meta])* pub $f:ident : $ft:ty => split [$gp:ty, $gs:ty] as $lt:ident $(($la:ident))?, $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)* {$f $gp}] [$($sta)* {$f $gs}] [$($lin)* {$f $lt ($($la)?)}] $($rest)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] $lin:tt
        $(#[$fm:meta])* pub $f:ident : $ft:ty => split [$gp:ty, $gs:ty], $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)* {$f $gp}] [$($sta)* {$f $gs}] $lin $($rest)*);
    };
    (@munch $h:tt [$($all:tt)*] [$($par:tt)*] [$($sta:tt)*] $lin:tt
        $(#[$fm:meta])* pub $f:ident : $ft:ty, $($rest:tt)*) => {
        $crate::model::component::component!(@munch $h [$($all)* {($(#[$fm])*) $f $ft}] [$($par)*] [$($sta)*] $lin $($rest)*);
    };
    // every field sorted: write it all out
    (@munch [($($m:tt)*) $name:ident $t:ident ($($b:ident)?) $pt:tt $st:tt] [$({($($fm:tt)*) $f:ident $ft:ty})*] $par:tt $sta:tt
        [$({$lf:ident $lt:ident ($($la:ident)?)})*]) => {
        $($m)*
        pub struct $name<$t $(: $b)?> { $($($fm)* pub $f: $ft,)* }

        impl<S: $crate::model::Real<Mask = bool, Word = u32>, const N: usize, I: $crate::model::lanes::Isa>
            $crate::model::block::FromLanes<$name<S>, N> for $name<$crate::model::lanes::Lanes<S, N, I>>
        {
            fn from_lanes(xs: [&$name<S>; N]) -> Self {
                Self { $($f: $crate::model::block::FromLanes::from_lanes(xs.map(|x| &x.$f)),)* }
            }
            #[allow(unused_variables)]
            fn key_part(x: &$name<S>, key: &mut Vec<u64>) {
                $($crate::model::block::field_key_part::<$name<S>, Self, _, _, N>(x, |b| &b.$f, |s| &s.$f, key);)*
            }
        }

        impl $crate::model::lin_state::LinFields for $name<f64> {
            #[allow(unused_variables)]
            fn lin_visit(&mut self, v: &mut dyn $crate::model::lin_state::LinVisitor) {
                $($crate::model::lin_state::visit::$lt(v, stringify!($lf), &mut self.$lf $(, &self.$la)?);)*
            }
            fn lin_gauge(&mut self) {
                $($crate::model::lin_state::gauge::$lt(&mut self.$lf $(, &mut self.$la)?);)*
            }
        }

        $crate::model::component::component!(@twin $name $pt $st $par $sta);
    };
    // the GPU twins, where the header names them
    (@twin $name:ident () () [] []) => {};
    (@twin $name:ident ($pn:ident $pw:literal) () [$({$pf:ident $pg:ty})*] []) => {
        $crate::model::twin::gpu_struct! { pub struct $pn as $pw { $(pub $pf: $pg,)* } }
        impl $crate::model::twin::Twin for $name<f32> {
            type Params = $pn;
            type State = ();
            fn params(&self) -> $pn {
                $pn { $($pf: $crate::model::component::ToGpu::to_gpu(&self.$pf),)* }
            }
        }
        $crate::model::component::component!(@nested_params $name $pn);
    };
    (@twin $name:ident () ($sn:ident $sw:literal $sl:literal) [] [$({$sf:ident $sg:ty})*]) => {
        $crate::model::twin::gpu_struct! { pub struct $sn as $sw live $sl { $(pub $sf: $sg,)* } }
        impl $crate::model::twin::Twin for $name<f32> {
            type Params = ();
            type State = $sn;
            fn params(&self) {}
            fn state(&self) -> $sn {
                $sn { $($sf: $crate::model::component::ToGpu::to_gpu(&self.$sf),)* }
            }
            fn set_state(&mut self, s: &$sn) {
                $($crate::model::component::FromGpu::take_gpu(&mut self.$sf, &s.$sf);)*
            }
        }
        $crate::model::component::component!(@nested_state $name $sn);
    };
    (@twin $name:ident ($pn:ident $pw:literal) ($sn:ident $sw:literal $sl:literal)
        [$({$pf:ident $pg:ty})*] [$({$sf:ident $sg:ty})*]) => {
        $crate::model::twin::gpu_struct! { pub struct $pn as $pw { $(pub $pf: $pg,)* } }
        $crate::model::twin::gpu_struct! { pub struct $sn as $sw live $sl { $(pub $sf: $sg,)* } }
        impl $crate::model::twin::Twin for $name<f32> {
            type Params = $pn;
            type State = $sn;
            fn params(&self) -> $pn {
                $pn { $($pf: $crate::model::component::ToGpu::to_gpu(&self.$pf),)* }
            }
            fn state(&self) -> $sn {
                $sn { $($sf: $crate::model::component::ToGpu::to_gpu(&self.$sf),)* }
            }
            fn set_state(&mut self, s: &$sn) {
                $($crate::model::component::FromGpu::take_gpu(&mut self.$sf, &s.$sf);)*
            }
        }
        $crate::model::component::component!(@nested_params $name $pn);
        $crate::model::component::component!(@nested_state $name $sn);
    };
    // a component nested in another (`=> param`, `state` or `split` of its parent)
    (@nested_params $name:ident $g:ident) => {
        impl $crate::model::component::ToGpu<$g> for $name<f32> {
            fn to_gpu(&self) -> $g {
                $crate::model::twin::Twin::params(self)
            }
        }
    };
    (@nested_state $name:ident $g:ident) => {
        impl $crate::model::component::ToGpu<$g> for $name<f32> {
            fn to_gpu(&self) -> $g {
                $crate::model::twin::Twin::state(self)
            }
        }
        impl $crate::model::component::FromGpu<$g> for $name<f32> {
            fn take_gpu(&mut self, g: &$g) {
                $crate::model::twin::Twin::set_state(self, g)
            }
        }
    };
}
pub(crate) use component;
