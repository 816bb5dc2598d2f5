//! One operating point: the closed loop's one-sample map G in the flux frame, its fixed point by
//! Newton, its Jacobian by central differences, the eigenvalues and the dominant mode
//! (docs/method.md §11).

use super::coords::{Coord, coords, read, write};
use crate::model::metrics::MetricAcc;
use crate::model::{Instance, Vec2};
use crate::params::Config;
use nalgebra::{Complex, DMatrix, DVector};

/// The relative step of the central differences (of each coordinate's scale).
pub const REL_STEP: f64 = 1e-6;
/// The Newton iteration stops when every residual is below this fraction of its coordinate's scale.
pub const NEWTON_TOL: f64 = 1e-12;
/// The smallest scale a coordinate is given (its units': A, Wb, V, rad/s).
const SCALE_FLOOR: f64 = 1e-3;

/// Why Newton found no fixed point from a start (written into linear.csv's `lin_why`).
#[derive(Debug, thiserror::Error)]
pub enum NewtonError {
    #[error("the map stops the run at the start")]
    StopsAtStart,
    #[error("the map stops the run")]
    Stops,
    #[error("singular Newton matrix")]
    Singular,
    #[error("Newton stalled at residual {0:.2e}")]
    Stalled(f64),
    #[error("Newton did not converge (residual {0:.2e})")]
    NotConverged(f64),
    /// Direct Newton failed (`direct`), and the homotopy folded at `t`.
    #[error("{direct}; the homotopy folds at t = {t:.3}")]
    Folds { direct: Box<NewtonError>, t: f64 },
}

/// The loop of one instance about the state it ends in: the one-sample map on the live coordinates.
pub struct Loop {
    base: Instance<f64>,
    u0: Vec2<f64>,
    pub coords: Vec<Coord>,
    /// The base's coordinates (every one; the held ones keep these values).
    pub z0: Vec<f64>,
    /// Coordinates the map acts on (others are held: [`Loop::prune`]).
    pub live: Vec<usize>,
    /// Each coordinate's scale (its vector's magnitude, or |value|, at least [`SCALE_FLOOR`]).
    pub scale: Vec<f64>,
    pub t_s: f64,
}

/// Each coordinate's scale: its vector's magnitude (d and q together), or |value|, at least
/// [`SCALE_FLOOR`].
fn scales(coords: &[Coord], z: &[f64]) -> Vec<f64> {
    coords
        .iter()
        .map(|c| {
            let m: f64 =
                coords.iter().zip(z).filter(|(d, _)| d.group == c.group).map(|(_, z)| z * z).sum::<f64>().sqrt();
            m.max(SCALE_FLOOR)
        })
        .collect()
}

impl Loop {
    /// The loop about `end` (an instance after its run), at the operating point of its last sample:
    /// the run's stop and its metrics are lifted so the map can step on.
    pub fn about(mut end: Instance<f64>, cfg: &Config) -> Self {
        end.k = end.n_steps.saturating_sub(1);
        end.n_steps = u32::MAX;
        end.done = false;
        end.metrics = MetricAcc::new(cfg);
        let coords = coords(&end);
        let (z0, u0) = read(&mut end);
        let scale = scales(&coords, &z0);
        let live = (0..z0.len()).collect();
        Self { base: end, u0, coords, z0, live, scale, t_s: cfg.sim.t_s_s }
    }

    /// Each coordinate's scale at the point `z` (all coordinates), as [`Loop::scale`] is at the base.
    pub fn scales_at(&self, z: &[f64]) -> Vec<f64> {
        scales(&self.coords, z)
    }

    /// The instance at the live coordinates `z` (the held ones at the base's values), in frame `u`.
    pub fn instance_at(&self, z: &[f64], u: Vec2<f64>) -> Instance<f64> {
        let mut i = self.base.clone();
        write(&mut i, &self.expand(z), u);
        i
    }

    /// The instance at the live coordinates `z`, in the base's frame.
    pub fn instance_at_point(&self, z: &[f64]) -> Instance<f64> {
        self.instance_at(z, self.u0)
    }

    /// Every coordinate from the live ones.
    pub fn expand(&self, z: &[f64]) -> Vec<f64> {
        let mut full = self.z0.clone();
        for (k, &j) in self.live.iter().enumerate() {
            full[j] = z[k];
        }
        full
    }

    /// The live coordinates of a full set.
    pub fn restrict(&self, full: &[f64]) -> Vec<f64> {
        self.live.iter().map(|&j| full[j]).collect()
    }

    /// G on the live coordinates, the state written in frame `u` (NaN where the step stops the run).
    pub fn map_in(&self, z: &[f64], u: Vec2<f64>) -> Vec<f64> {
        let mut i = self.instance_at(z, u);
        if !i.step() {
            return vec![f64::NAN; z.len()];
        }
        self.restrict(&read(&mut i).0)
    }

    pub fn map(&self, z: &[f64]) -> Vec<f64> {
        self.map_in(z, self.u0)
    }

    /// The base's live coordinates.
    pub fn start(&self) -> Vec<f64> {
        self.restrict(&self.z0)
    }

    /// ∂G/∂z by central differences, each coordinate stepped by `rel` of its scale.
    pub fn jacobian(&self, z: &[f64], rel: f64) -> DMatrix<f64> {
        let steps: Vec<f64> = self.live.iter().map(|&j| rel * self.scale[j]).collect();
        central_differences(&|z| self.map(z), z, &steps)
    }

    /// The largest residual as a fraction of its coordinate's scale.
    pub fn scaled_norm(&self, r: &[f64]) -> f64 {
        r.iter()
            .zip(&self.live)
            .map(|(x, &j)| (x / self.scale[j]).abs())
            .fold(0.0, |a, b| if b.is_nan() { f64::NAN } else { a.max(b) })
    }

    /// Drops the coordinates that are not part of this configuration's loop, and returns their names:
    /// `dead` ones (no other coordinate depends on them: the first neuron of a pure integrator, the
    /// controller's own current model after the hand-over) and `frozen` scalars (each sample keeps
    /// them exactly: T̂_r with the law off). Either would add an eigenvalue no input reaches — on the
    /// unit circle for the frozen ones.
    /// It looks at the state `full` (every coordinate), which the held ones then keep.
    pub fn prune_at(&mut self, full: &[f64]) -> (Vec<String>, Vec<String>) {
        self.z0 = full.to_vec();
        self.live = (0..self.z0.len()).collect();
        let z = self.start();
        let j = self.jacobian(&z, REL_STEP);
        let n = z.len();
        let groups_of: Vec<usize> = self.coords.iter().map(|c| c.group).collect();
        let group = |k: usize| groups_of[k];
        let in_group = |g: usize| (0..n).filter(|&k| groups_of[k] == g).collect::<Vec<_>>();
        let mut keep = vec![true; n];
        let mut frozen = Vec::new();
        for k in 0..n {
            let single = in_group(group(k)).len() == 1;
            let row_is_unit = (0..n).all(|c| if c == k { (j[(k, k)] - 1.0).abs() < 1e-9 } else { j[(k, c)] == 0.0 });
            if single && row_is_unit {
                keep[k] = false;
                frozen.push(self.coords[k].name.clone());
            }
        }
        let mut dead = Vec::new();
        loop {
            let mut changed = false;
            let groups: Vec<usize> = (0..n).filter(|&k| keep[k]).map(group).collect();
            for g in groups {
                let members = in_group(g);
                if !members.iter().all(|&k| keep[k]) {
                    continue;
                }
                let reaches =
                    (0..n).filter(|&i| keep[i] && group(i) != g).any(|i| members.iter().any(|&c| j[(i, c)] != 0.0));
                if !reaches {
                    for &k in &members {
                        keep[k] = false;
                    }
                    dead.push(self.coords[members[0]].name.trim_end_matches(".d").to_string());
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        self.live = (0..n).filter(|&k| keep[k]).collect();
        (dead, frozen)
    }

    /// The residual `G(z) − z`.
    pub fn residual(&self, z: &[f64]) -> Vec<f64> {
        self.map(z).iter().zip(z).map(|(g, x)| g - x).collect()
    }

    /// The fixed point `G(z) = z` by damped Newton from `start`, then, where that fails, by the
    /// Newton homotopy `G(z) − z = (1 − t)·(G(z₀) − z₀)` followed from t = 0 (where z₀ solves it)
    /// to 1 in adaptive steps. Returns the point and the iterations, or why not (a fold in t: no
    /// equilibrium reachable from this start).
    pub fn newton(&self, start: &[f64]) -> Result<(Vec<f64>, u32), NewtonError> {
        let r0 = self.residual(start);
        if self.scaled_norm(&r0).is_nan() {
            return Err(NewtonError::StopsAtStart);
        }
        let zero = vec![0.0; start.len()];
        let direct = match self.newton_shifted(start, &zero, 60) {
            Ok(ok) => return Ok(ok),
            Err(e) => e,
        };
        let (mut z, mut t, mut dt, mut iters) = (start.to_vec(), 0.0f64, 0.05f64, 0u32);
        while t < 1.0 {
            let t1 = (t + dt).min(1.0);
            let shift: Vec<f64> = r0.iter().map(|r| (1.0 - t1) * r).collect();
            match self.newton_shifted(&z, &shift, 12) {
                Ok((zt, it)) => {
                    (z, t, iters) = (zt, t1, iters + it);
                    dt = (dt * 1.5).min(0.25);
                }
                Err(_) => {
                    dt *= 0.5;
                    if dt < 1e-3 {
                        return Err(NewtonError::Folds { direct: Box::new(direct), t });
                    }
                }
            }
        }
        Ok((z, iters))
    }

    /// Damped Newton on `G(z) − z = shift` from `start`, at most `max_iter` iterations.
    fn newton_shifted(&self, start: &[f64], shift: &[f64], max_iter: u32) -> Result<(Vec<f64>, u32), NewtonError> {
        let mut z = start.to_vec();
        let residual = |z: &[f64]| -> Vec<f64> { self.residual(z).iter().zip(shift).map(|(r, s)| r - s).collect() };
        // the merit: the scaled residual's 2-norm (Newton's step descends on it)
        let merit = |r: &[f64]| -> f64 {
            r.iter().zip(&self.live).map(|(x, &j)| (x / self.scale[j]).powi(2)).sum::<f64>().sqrt()
        };
        let mut r = residual(&z);
        let mut nr = self.scaled_norm(&r);
        let mut mr = merit(&r);
        if nr.is_nan() {
            return Err(NewtonError::Stops);
        }
        for it in 0..max_iter {
            if nr < NEWTON_TOL {
                return Ok((z, it));
            }
            let mut a = self.jacobian(&z, REL_STEP);
            for k in 0..z.len() {
                a[(k, k)] -= 1.0;
            }
            let rhs = -DVector::from_vec(r.clone());
            let Some(d) = a.lu().solve(&rhs) else { return Err(NewtonError::Singular) };
            let mut lam = 1.0;
            loop {
                let zt: Vec<f64> = z.iter().zip(d.iter()).map(|(x, dx)| x + lam * dx).collect();
                let rt = residual(&zt);
                let mt = merit(&rt);
                if mt < mr {
                    nr = self.scaled_norm(&rt);
                    (z, r, mr) = (zt, rt, mt);
                    break;
                }
                lam *= 0.5;
                if lam < 1e-6 {
                    // no decrease at the rounding floor counts as converged
                    return if nr < 1e-9 { Ok((z, it)) } else { Err(NewtonError::Stalled(nr)) };
                }
            }
        }
        if nr < 1e-9 { Ok((z, max_iter)) } else { Err(NewtonError::NotConverged(nr)) }
    }

    /// Whether the loop is invariant under rotation at `z`: the map in the base frame and in one
    /// turned by 1 rad agree (a sensor offset, the inverter's dead time or an injection break it).
    pub fn rotation_defect(&self, z: &[f64]) -> f64 {
        let turned = self.u0.cmul(Vec2::new(1f64.cos(), 1f64.sin()));
        let a = self.map_in(z, self.u0);
        let b = self.map_in(z, turned);
        let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
        self.scaled_norm(&d)
    }

    /// Runs the full nonlinear instance `steps` samples from the live coordinates `z`, returning the
    /// live coordinates after each.
    pub fn trajectory(&self, z: &[f64], steps: usize) -> Vec<Vec<f64>> {
        let mut i = self.instance_at(z, self.u0);
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            if !i.step() {
                break;
            }
            out.push(self.restrict(&read(&mut i).0));
        }
        out
    }
}

/// The Jacobian of `map` at `z` by central differences, coordinate k stepped by `steps[k]`.
pub fn central_differences(map: &dyn Fn(&[f64]) -> Vec<f64>, z: &[f64], steps: &[f64]) -> DMatrix<f64> {
    let n = z.len();
    let mut cols: Vec<(Vec<f64>, Vec<f64>)> = Vec::with_capacity(n);
    for (k, &h) in steps.iter().enumerate() {
        let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
        zp[k] += h;
        zm[k] -= h;
        cols.push((map(&zp), map(&zm)));
    }
    let m = cols.first().map_or(0, |c| c.0.len());
    DMatrix::from_fn(m, n, |i, k| (cols[k].0[i] - cols[k].1[i]) / (2.0 * steps[k]))
}

/// Eigenvalues of a real square matrix.
pub fn eigenvalues(j: &DMatrix<f64>) -> Vec<Complex<f64>> {
    j.clone().complex_eigenvalues().iter().copied().collect()
}

/// The eigenvector of `j` for its eigenvalue `lambda`, by inverse iteration.
pub fn eigenvector(j: &DMatrix<f64>, lambda: Complex<f64>) -> DVector<Complex<f64>> {
    let n = j.nrows();
    let shift = lambda * Complex::new(1.0 + 1e-10, 1e-10);
    let m = DMatrix::from_fn(n, n, |r, c| {
        Complex::new(j[(r, c)], 0.0) - if r == c { shift } else { Complex::new(0.0, 0.0) }
    });
    let lu = m.lu();
    let mut v = DVector::from_element(n, Complex::new(1.0, 0.3));
    for _ in 0..3 {
        let Some(w) = lu.solve(&v) else { break };
        let norm = w.norm();
        v = w / Complex::new(norm, 0.0);
    }
    v
}
