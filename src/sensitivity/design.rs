//! Saltelli's design (Saltelli 2002; Saltelli et al. 2010): two independent sample matrices A and B
//! (n rows, k factors) and, for each factor i, the matrix A_B^(i) — A with column i taken from B.
//! n·(k + 2) model runs give first-order and total indices of all k factors.
//!
//! The rows of A and B are the points of one Owen-scrambled Sobol' sequence (`sobol_burley`, Burley
//! 2020): A takes its dimensions 0…k−1, B its dimensions k…2k−1, and the study seed picks the
//! scrambling. A point is a pure function of (seed, design index), so sharding and resuming need no
//! state. Points are ordered as SALib orders them, row by row: A_j, A_B^(1)_j … A_B^(k)_j, B_j — so a
//! results column in id order is what SALib's `sobol.analyze(…, calc_second_order=False)` reads.

use crate::sample::sobol_jitter;

/// The most base samples: `sobol_burley` supports 2^16 points per sequence.
pub const MAX_N: u32 = 1 << 16;
/// The most factors: A and B take k of the sequence's 256 dimensions each.
pub const MAX_FACTORS: u32 = sobol_burley::NUM_DIMENSIONS / 2;

/// The sequence's f32 resolution: its points are multiples of 2^-23.
const CELL: f64 = 1.0 / (1u64 << 23) as f64;

/// A Saltelli design of `n` base samples (a power of two) over `k` factors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Saltelli {
    pub n: u32,
    pub k: u32,
    pub seed: u32,
}

/// The matrix a design point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Matrix {
    A,
    B,
    /// A with column i from B.
    AB(u32),
}

impl Saltelli {
    /// Model runs the design needs: n·(k + 2).
    pub fn points(&self) -> u64 {
        self.n as u64 * (self.k as u64 + 2)
    }

    /// Design point `s` → (row, matrix), in SALib's order.
    pub fn position(&self, s: u64) -> (u32, Matrix) {
        let step = self.k as u64 + 2;
        let (row, c) = ((s / step) as u32, (s % step) as u32);
        let m = if c == 0 {
            Matrix::A
        } else if c == self.k + 1 {
            Matrix::B
        } else {
            Matrix::AB(c - 1)
        };
        (row, m)
    }

    /// Whether factor `j` of design point `s` takes B's value.
    pub fn from_b(&self, s: u64, j: u32) -> bool {
        match self.position(s).1 {
            Matrix::A => false,
            Matrix::B => true,
            Matrix::AB(i) => i == j,
        }
    }

    /// Factor `j`'s coordinate in (0, 1) at design point `s`: the Sobol' coordinate plus a jitter
    /// inside its 2^-23 cell (which keeps the stratification and keeps quantiles finite).
    pub fn unit(&self, s: u64, j: u32) -> f64 {
        let row = self.position(s).0;
        let dim = if self.from_b(s, j) { self.k + j } else { j };
        sobol_burley::sample(row, dim, self.seed) as f64 + sobol_jitter(self.seed, row as u64, dim) * CELL
    }

    /// For a factor that is a random sequence rather than a number (the sensors' noise): which of
    /// 2n independent realisations point `s` uses — row j of A uses j, row j of B uses n + j.
    pub fn realisation(&self, s: u64, j: u32) -> u32 {
        self.position(s).0 + if self.from_b(s, j) { self.n } else { 0 }
    }
}
