//! An instance's state as coordinates of the one-sample map, in the frame of the current model's
//! flux ψ̂_i (docs/method.md §11.1).
//!
//! Every tagged αβ vector ([`crate::model::lin_state`]) is written in the frame whose d axis is
//! ψ̂_i (`cm.psi_r`): its d and q parts. ψ̂_i itself gives its magnitude only — its angle is the
//! frame's, the neutral rotation every rotation-invariant loop has. Scalars are themselves. No
//! stator frequency is needed: the frame moves with the instance.

use crate::model::Instance;
use crate::model::Vec2;
use crate::model::lin_state::{LinFields, LinVisitor};

/// The vector that sets the frame: the flux the drive orients on, the MRAS's current model's or
/// the reduced-order observer's.
pub fn frame_path(inst: &Instance<f64>) -> &'static str {
    match inst.observer {
        crate::params::ObserverKind::Mras => "cm.psi_r",
        crate::params::ObserverKind::ReducedOrder => "ro.psi_rr",
        crate::params::ObserverKind::FullOrderKubota | crate::params::ObserverKind::FullOrderStabilised => "fo.psi_rr",
    }
}

/// One coordinate: its name (`x.i_s.d`, `mras.integral`) and the group it moves with (a vector's
/// two parts share one).
#[derive(Clone, Debug)]
pub struct Coord {
    pub name: String,
    pub group: usize,
}

/// The path stack and what a visit does with each state.
struct Walk<'a> {
    path: Vec<String>,
    mode: Mode<'a>,
    /// The frame's unit phasor.
    u: Vec2<f64>,
    /// The path of the vector that sets the frame.
    frame: &'static str,
    /// Next coordinate.
    at: usize,
    group: usize,
}

enum Mode<'a> {
    List(&'a mut Vec<Coord>),
    Read(&'a mut Vec<f64>),
    Write(&'a [f64]),
}

impl Walk<'_> {
    fn name(&self, field: &str) -> String {
        let mut p = self.path.clone();
        p.push(field.into());
        p.join(".")
    }
    fn take(&mut self) -> f64 {
        let Mode::Write(z) = &self.mode else { unreachable!() };
        self.at += 1;
        z[self.at - 1]
    }
}

impl LinVisitor for Walk<'_> {
    fn scalar(&mut self, name: &str, x: &mut f64) {
        let n = self.name(name);
        match &mut self.mode {
            Mode::List(c) => c.push(Coord { name: n, group: self.group }),
            Mode::Read(z) => z.push(*x),
            Mode::Write(_) => *x = self.take(),
        }
        self.group += 1;
    }
    fn vector(&mut self, name: &str, x: &mut Vec2<f64>) {
        let n = self.name(name);
        let frame = n == self.frame;
        match &mut self.mode {
            Mode::List(c) => {
                c.push(Coord { name: format!("{n}.d"), group: self.group });
                if !frame {
                    c.push(Coord { name: format!("{n}.q"), group: self.group });
                }
            }
            Mode::Read(z) => {
                let v = x.to_frame(self.u);
                z.push(v.a);
                if !frame {
                    z.push(v.b);
                }
            }
            Mode::Write(_) => {
                let d = self.take();
                let q = if frame { 0.0 } else { self.take() };
                *x = Vec2::new(d, q).from_frame(self.u);
            }
        }
        self.group += 1;
    }
    fn enter(&mut self, name: &str) {
        self.path.push(name.into());
    }
    fn leave(&mut self) {
        self.path.pop();
    }
}

/// The coordinates of an instance's loop, in order.
pub fn coords(inst: &Instance<f64>) -> Vec<Coord> {
    let mut list = Vec::new();
    let mut i = inst.clone();
    i.lin_visit(&mut Walk {
        path: vec![],
        mode: Mode::List(&mut list),
        u: Vec2::new(1.0, 0.0),
        frame: frame_path(inst),
        at: 0,
        group: 0,
    });
    list
}

/// The frame's unit phasor: ψ̂_i's direction (α while ψ̂_i is zero).
pub fn frame(inst: &Instance<f64>) -> Vec2<f64> {
    let p = inst.observer_flux();
    let m = p.norm();
    if m > 0.0 { p.scale(1.0 / m) } else { Vec2::new(1.0, 0.0) }
}

/// The coordinates of `inst` (its gauge fixed first) and the frame they are written in.
pub fn read(inst: &mut Instance<f64>) -> (Vec<f64>, Vec2<f64>) {
    inst.lin_gauge();
    let u = frame(inst);
    let mut z = Vec::new();
    inst.lin_visit(&mut Walk { path: vec![], mode: Mode::Read(&mut z), u, frame: frame_path(inst), at: 0, group: 0 });
    (z, u)
}

/// Writes coordinates `z` into `inst` in the frame `u` (the gauge components set to 0).
pub fn write(inst: &mut Instance<f64>, z: &[f64], u: Vec2<f64>) {
    inst.lin_gauge();
    inst.lin_visit(&mut Walk { path: vec![], mode: Mode::Write(z), u, frame: frame_path(inst), at: 0, group: 0 });
}
