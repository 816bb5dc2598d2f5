//! A block: up to N instances that share every discrete choice (mode, integrator, T_r law, sample
//! counts, profile and window timing) run as one instance of [`Lanes`], one per lane.
//!
//! Each lane is built by the ordinary constructor ([`Instance::new`] in the scalar float) and gathered
//! field by field ([`FromLanes`]); a block of fewer than N instances repeats its last one in the spare
//! lanes. `Instance` and each of its components are declared with `component!`
//! (`model::component`), which writes the gather and the block key from the fields' types: a
//! field whose block type is a float or a per-lane word is kept per lane, one whose block type is a
//! count, a flag or a discrete choice is shared (in the key, checked equal when gathered). A field
//! added anywhere in the instance needs nothing here unless its type is new to [`FromLanes`].

use super::instance::{Instance, Replay};
use super::lanes::{Isa, LaneMask, Lanes};
use super::metrics::Judging;
use super::real::{Real, Vec2};
use crate::params::ControlMode;

/// The float of a block of `N` instances of scalar `S`, computed with `I`'s instructions.
pub type Block<S, const N: usize, I> = Instance<Lanes<S, N, I>>;

/// What the instances of one block must share; instances with equal keys can be gathered.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct BlockKey(Vec<u64>);

/// The key of a scalar instance, or `None` when it cannot run in a block (replay mode, which reads
/// its own voltage table, or an instance that has ended). The key is what `Instance`'s declaration
/// marks shared, field by field ([`FromLanes::key_part`], written by `component!`; a block of one
/// lane: what is shared does not depend on the lane count).
pub fn block_key<S: Real<Mask = bool, Word = u32>>(x: &Instance<S>) -> Option<BlockKey> {
    if x.mode == ControlMode::Replay || !x.replay.is_empty() || x.done {
        return None;
    }
    let mut k = Vec::new();
    <Block<S, 1, super::lanes::Portable> as FromLanes<Instance<S>, 1>>::key_part(x, &mut k);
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

impl<S: Real<Mask = bool, Word = u32>, const N: usize, I: Isa> FromLanes<S, N> for Lanes<S, N, I> {
    fn from_lanes(xs: [&S; N]) -> Self {
        Lanes::new(xs.map(|x| *x))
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
shared!(u32, bool, usize);
// (every discrete choice with a code is shared too: `codes!` writes its impl)

/// A value every instance of a block shares exactly (T_s in f64): one value, checked by its bits.
impl<const N: usize> FromLanes<f64, N> for f64 {
    fn from_lanes(xs: [&f64; N]) -> Self {
        assert!(
            xs.iter().all(|x| x.to_bits() == xs[0].to_bits()),
            "instances of different block keys gathered into one block"
        );
        *xs[0]
    }
    fn key_part(x: &f64, key: &mut Vec<u64>) {
        key.push(x.to_bits());
    }
}

/// What an outcome is judged against: per lane in the callers' configurations (they pass each lane's
/// to `lane_outcome`); the block keeps lane 0's for its snapshot.
impl<const N: usize> FromLanes<Judging, N> for Judging {
    fn from_lanes(xs: [&Judging; N]) -> Self {
        *xs[0]
    }
}

/// A replay table: a block holds none ([`block_key`] refuses an instance with one).
impl<const N: usize> FromLanes<Replay, N> for Replay {
    fn from_lanes(xs: [&Replay; N]) -> Self {
        assert!(xs.iter().all(|x| x.is_empty()), "replay-mode instances cannot run in a block");
        Vec::new()
    }
}

/// Gathers 1 ..= N scalar instances of equal [`block_key`] into one block computed with `I`'s
/// instructions.
pub fn gather<S: Real<Mask = bool, Word = u32>, const N: usize, I: Isa>(xs: &[&Instance<S>]) -> Block<S, N, I> {
    assert!(!xs.is_empty() && xs.len() <= N, "a block holds 1 ..= {N} instances");
    assert!(xs.iter().all(|x| block_key(x).is_some()), "replay-mode instances cannot run in a block");
    FromLanes::from_lanes(std::array::from_fn(|i| xs[i.min(xs.len() - 1)]))
}
