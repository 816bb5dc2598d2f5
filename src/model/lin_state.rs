//! What each state is to the linearised closed loop (docs/method.md §11), declared with the field
//! in its component ([`super::component::component!`]: `=> state G as vector`, `as scalar`,
//! `as nested`, `as gauge(x)`).
//!
//! The linearisation reads and writes an instance's state through [`LinFields::lin_visit`]: every
//! tagged state, by its path (`x.i_s`, `ctl.speed_pi.integral`), as an αβ vector or a scalar. A
//! state without a tag is held (not part of the loop: the metrics' accumulators, the start's
//! counters). Before either, [`LinFields::lin_gauge`] removes the neuron chain's redundant
//! combination: the integral x and the second neuron's y act only through `x − y`, so y is absorbed
//! into x and set to 0 — else the map has an exactly neutral mode no input can reach.

use super::real::Vec2;

/// Receives an instance's tagged states, in declaration order (`enter`/`leave` bracket a nested
/// component's).
pub trait LinVisitor {
    fn scalar(&mut self, name: &str, x: &mut f64);
    fn vector(&mut self, name: &str, x: &mut Vec2<f64>);
    fn enter(&mut self, name: &str);
    fn leave(&mut self);
}

/// A component's (or the instance's) tagged states.
pub trait LinFields {
    /// Every tagged state, to `v`.
    fn lin_visit(&mut self, v: &mut dyn LinVisitor);
    /// Absorbs every `gauge` component into its vector (recursively).
    fn lin_gauge(&mut self);
}

/// What the component macro calls for a tagged field, by its tag, while visiting.
pub mod visit {
    use super::{LinFields, LinVisitor, Vec2};
    pub fn vector(v: &mut dyn LinVisitor, name: &str, x: &mut Vec2<f64>) {
        v.vector(name, x);
    }
    pub fn scalar(v: &mut dyn LinVisitor, name: &str, x: &mut f64) {
        v.scalar(name, x);
    }
    pub fn nested<C: LinFields>(v: &mut dyn LinVisitor, name: &str, c: &mut C) {
        v.enter(name);
        c.lin_visit(v);
        v.leave();
    }
    /// A gauge component has no coordinates of its own.
    pub fn gauge<C: LinFields>(_: &mut dyn LinVisitor, _: &str, _: &mut C, _: &Vec2<f64>) {}
    /// A vector that is a state only where its feature is on.
    pub fn vector_if(v: &mut dyn LinVisitor, name: &str, x: &mut Vec2<f64>, on: &bool) {
        if *on {
            v.vector(name, x);
        }
    }
}

/// What the component macro calls for a tagged field, by its tag, while fixing the gauge.
pub mod gauge {
    use super::{LinFields, LinVisitor, Vec2};
    pub fn vector(_: &mut Vec2<f64>) {}
    pub fn vector_if(_: &mut Vec2<f64>, _: &mut bool) {}
    pub fn scalar(_: &mut f64) {}
    pub fn nested<C: LinFields>(c: &mut C) {
        c.lin_gauge();
    }
    /// `x ← x − y`, `y ← 0` for each vector y of `c` (which has no scalars).
    pub fn gauge<C: LinFields>(c: &mut C, x: &mut Vec2<f64>) {
        struct Absorb<'a>(&'a mut Vec2<f64>);
        impl LinVisitor for Absorb<'_> {
            fn scalar(&mut self, name: &str, _: &mut f64) {
                panic!("a gauge component has vectors only, not the scalar {name}");
            }
            fn vector(&mut self, _: &str, y: &mut Vec2<f64>) {
                *self.0 = self.0.sub(*y);
                *y = Vec2::zero();
            }
            fn enter(&mut self, _: &str) {}
            fn leave(&mut self) {}
        }
        c.lin_gauge();
        c.lin_visit(&mut Absorb(x));
    }
}
