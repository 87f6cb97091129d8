//! One bond's block written through a [`MatrixSink`]: PETSc's Mat for the
//! in-place fracture updates, the tests' in-memory [`TripletMatrix`].

use super::*;

/// Where assembled bond blocks go.
pub trait MatrixSink {
    /// The error of a failed insertion.
    type Error;
    /// Adds the square block `values` (row-major) at global dofs `dofs`.
    fn add_block(&mut self, dofs: &[i32], values: &[f64]) -> Result<(), Self::Error>;
}

/// Adds `sign` times one bond's stiffness to `sink` (sign -1 removes it).
pub fn add_kernel<S: MatrixSink>(
    k: &BondKernel,
    map: &DofMap,
    springs: Springs,
    sign: f64,
    sink: &mut S,
) -> Result<(), S::Error> {
    let mut dofs = [0i32; 8];
    let mut vals = [0.0f64; 64];
    let m = 2 * k.len;
    for (a, &p) in k.nodes[..k.len].iter().enumerate() {
        let new = map.new_of_old[p as usize] as i32;
        dofs[2 * a] = 2 * new;
        dofs[2 * a + 1] = 2 * new + 1;
    }
    let ke = bond_stiffness(&k.op, springs);
    for r in 0..m {
        for c in 0..m {
            vals[r * m + c] = sign * ke[(r, c)];
        }
    }
    sink.add_block(&dofs[..m], &vals[..m * m])
}

/// An in-memory sparse matrix (sorted triplets), for tests and small checks.
#[derive(Debug, Clone, Default)]
pub struct TripletMatrix {
    /// `(row, col, value)` entries, possibly repeated.
    pub entries: Vec<(i32, i32, f64)>,
}

impl MatrixSink for TripletMatrix {
    type Error = std::convert::Infallible;
    fn add_block(&mut self, dofs: &[i32], values: &[f64]) -> Result<(), Self::Error> {
        let m = dofs.len();
        for r in 0..m {
            for c in 0..m {
                self.entries.push((dofs[r], dofs[c], values[r * m + c]));
            }
        }
        Ok(())
    }
}

impl TripletMatrix {
    /// Sums duplicates and sorts by (row, col).
    pub fn compress(&mut self) {
        self.entries.sort_by_key(|e| (e.0, e.1));
        let mut out: Vec<(i32, i32, f64)> = Vec::with_capacity(self.entries.len());
        for &(r, c, v) in &self.entries {
            match out.last_mut() {
                Some(l) if l.0 == r && l.1 == c => l.2 += v,
                _ => out.push((r, c, v)),
            }
        }
        self.entries = out;
    }

    /// `y = A x`.
    pub fn mult(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for &(r, c, v) in &self.entries {
            y[r as usize] += v * x[c as usize];
        }
        y
    }
}
