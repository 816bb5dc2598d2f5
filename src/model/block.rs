//! A block: up to N instances that share every discrete choice (mode, integrator, T_r law, sample
//! counts, profile and window timing) run as one instance of [`Lanes`], one per lane.
//!
//! Each lane is built by the ordinary constructor ([`Instance::new`] in the scalar float) and gathered
//! field by field ([`FromLanes`]); a block of fewer than N instances repeats its last one in the spare
//! lanes. Each component's struct is declared with `component!` (`model::component`), which writes
//! its gather and its part of the block key from its fields' types, so a field added to a component
//! needs nothing here; a field added to `Instance` itself is a line in `gather` (and in `block_key`
//! when every lane must share it).

use super::compensation::CompKind;
use super::instance::Instance;
use super::lanes::{LaneMask, Lanes};
use super::real::{Real, Vec2};
use crate::params::{ControlMode, FieldAngle, IntegratorKind, Startup, TrIdMethod};

/// The float of a block of `N` instances of scalar `S`.
pub type Block<S, const N: usize> = Instance<Lanes<S, N>>;

/// What the instances of one block must share; instances with equal keys can be gathered.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct BlockKey(Vec<u64>);

/// The key of a scalar instance, or `None` when it cannot run in a block (replay mode, which reads
/// its own voltage table).
pub fn block_key<S: Real<Mask = bool, Word = u32>>(x: &Instance<S>) -> Option<BlockKey> {
    if x.mode == ControlMode::Replay || !x.replay.is_empty() || x.done {
        return None;
    }
    // the instance's own shared fields (as `gather` takes them), then every component's shared
    // fields, found by their type in the block (a block of one lane: what is shared does not depend
    // on the lane count)
    let mut k = vec![
        x.n_steps as u64,
        x.k as u64,
        x.t_s_s.to_bits(),
        x.substeps as u64,
        x.mode as u64,
        x.field_angle as u64,
        x.inj_phase_inc as u64,
    ];
    macro_rules! part {
        ($($f:ident),*) => {$(
            field_key_part::<Instance<S>, Block<S, 1>, _, _, 1>(x, |b| &b.$f, |s| &s.$f, &mut k);
        )*};
    }
    part!(
        plant, x, x_sample, sensors, inverter, vm, cm, cm_ctl, mras, trid, ctl, start, startup, speed_ref, load,
        metrics
    );
    Some(BlockKey(k))
}

/// A block's value of one field, made from that field of each of its `N` instances (spare lanes
/// repeat the last instance). The type of the block's field decides how: a float becomes one lane
/// per instance ([`Lanes`]), a per-lane word (`T::Word`) an array of words, a mask a [`LaneMask`], and
/// a discrete choice or count that every instance of a block shares (a `u32`, `bool`, `usize` or an
/// enum of the configuration) stays one value, checked equal across the lanes.
pub trait FromLanes<X, const N: usize>: Sized {
    fn from_lanes(xs: [&X; N]) -> Self;

    /// Appends to a block key what of `x` every instance of a block must share: nothing for a value
    /// a block keeps per lane, the value itself for a shared one, each part for a vector, an array or a
    /// component. [`block_key`] is made of these, so it holds exactly what `from_lanes` checks equal.
    fn key_part(_x: &X, _key: &mut Vec<u64>) {}
}

/// The key part of one field of a component: the block's field type (`B`'s, named by `block`) decides
/// whether and how the scalar field (`S`'s, named by `scalar`) is shared.
pub fn field_key_part<S, B, FS, FB: FromLanes<FS, N>, const N: usize>(
    x: &S,
    _block: impl Fn(&B) -> &FB,
    scalar: impl Fn(&S) -> &FS,
    key: &mut Vec<u64>,
) {
    FB::key_part(scalar(x), key)
}

impl<S: Real<Mask = bool, Word = u32>, const N: usize> FromLanes<S, N> for Lanes<S, N> {
    fn from_lanes(xs: [&S; N]) -> Self {
        Lanes(xs.map(|x| *x))
    }
}

impl<X, Y: FromLanes<X, N>, const N: usize> FromLanes<Vec2<X>, N> for Vec2<Y> {
    fn from_lanes(xs: [&Vec2<X>; N]) -> Self {
        Vec2 { a: Y::from_lanes(xs.map(|x| &x.a)), b: Y::from_lanes(xs.map(|x| &x.b)) }
    }
    fn key_part(x: &Vec2<X>, key: &mut Vec<u64>) {
        Y::key_part(&x.a, key);
        Y::key_part(&x.b, key);
    }
}

impl<X, Y: FromLanes<X, N>, const M: usize, const N: usize> FromLanes<[X; M], N> for [Y; M] {
    fn from_lanes(xs: [&[X; M]; N]) -> Self {
        std::array::from_fn(|j| Y::from_lanes(xs.map(|x| &x[j])))
    }
    fn key_part(x: &[X; M], key: &mut Vec<u64>) {
        for v in x {
            Y::key_part(v, key);
        }
    }
}

/// A per-lane word (`T::Word`: a step index, a seed).
impl<const N: usize> FromLanes<u32, N> for [u32; N] {
    fn from_lanes(xs: [&u32; N]) -> Self {
        xs.map(|x| *x)
    }
}

/// A per-lane flag (`T::Mask`).
impl<const N: usize> FromLanes<bool, N> for LaneMask<N> {
    fn from_lanes(xs: [&bool; N]) -> Self {
        LaneMask(xs.map(|x| *x))
    }
}

/// What every instance of a block shares (its key says so): one value, checked.
macro_rules! shared {
    ($($t:ty),*) => {$(
        impl<const N: usize> FromLanes<$t, N> for $t {
            fn from_lanes(xs: [&$t; N]) -> Self {
                assert!(xs.iter().all(|x| *x == xs[0]), "instances of different block keys gathered into one block");
                *xs[0]
            }
            fn key_part(x: &$t, key: &mut Vec<u64>) {
                key.push(*x as u64);
            }
        }
    )*};
}
shared!(u32, bool, usize, CompKind, ControlMode, FieldAngle, IntegratorKind, Startup, TrIdMethod);

/// Gathers 1 ..= N scalar instances of equal [`block_key`] into one block.
pub fn gather<S: Real<Mask = bool, Word = u32>, const N: usize>(xs: &[&Instance<S>]) -> Block<S, N> {
    assert!(!xs.is_empty() && xs.len() <= N, "a block holds 1 ..= {N} instances");
    assert!(xs.iter().all(|x| block_key(x).is_some()), "replay-mode instances cannot run in a block");
    let lanes: [&Instance<S>; N] = std::array::from_fn(|i| xs[i.min(xs.len() - 1)]);
    macro_rules! each {
        ($f:ident) => {
            FromLanes::from_lanes(lanes.map(|x| &x.$f))
        };
    }
    let same_f64 = |g: fn(&Instance<S>) -> f64| {
        let v = g(xs[0]);
        assert!(
            xs.iter().all(|x| g(x).to_bits() == v.to_bits()),
            "instances of different block keys gathered into one block"
        );
        v
    };
    Instance {
        n_steps: each!(n_steps),
        k: each!(k),
        t_s: each!(t_s),
        t_s_s: same_f64(|x| x.t_s_s),
        h_plant: each!(h_plant),
        substeps: each!(substeps),
        mode: each!(mode),
        field_angle: each!(field_angle),
        plant: each!(plant),
        x: each!(x),
        x_sample: each!(x_sample),
        sensors: each!(sensors),
        inverter: each!(inverter),
        vm: each!(vm),
        cm: each!(cm),
        cm_ctl: each!(cm_ctl),
        mras: each!(mras),
        trid: each!(trid),
        ctl: each!(ctl),
        start: each!(start),
        startup: each!(startup),
        speed_ref: each!(speed_ref),
        load: each!(load),
        metrics: each!(metrics),
        inj_phase_inc: each!(inj_phase_inc),
        t_r_hat0_s: each!(t_r_hat0_s),
        // per lane in the callers' configurations; the block keeps lane 0's for its snapshot
        t_r_actual_s: xs[0].t_r_actual_s,
        // each lane is judged by its own (the callers pass them to `lane_outcome`)
        levels: xs[0].levels,
        psi_ref_wb: xs[0].psi_ref_wb,
        u_applied: each!(u_applied),
        u_meas_prev: each!(u_meas_prev),
        i_meas_prev: each!(i_meas_prev),
        i_meas: each!(i_meas),
        t_load_nm: each!(t_load_nm),
        w_ref: each!(w_ref),
        replay: Vec::new(),
        replay_idx: 0,
        done: false,
    }
}
