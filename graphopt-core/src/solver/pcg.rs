//! Preconditioned conjugate gradients with a block-Jacobi preconditioner.
//!
//! `M⁻¹ = blockdiag(H_ii)⁻¹`: each vertex's own diagonal block, inverted once per `factor`.
//! The matrix is applied in its stored upper-triangle form (no copy to a full matrix).

use super::{invert_spd, LinearSolver};
use crate::error::SolverError;
use crate::structure::BlockPattern;

/// Block-Jacobi preconditioned conjugate gradients.
pub struct Pcg {
    /// Stop when `‖r‖ ≤ tolerance · ‖b‖`.
    pub tolerance: f64,
    /// Upper bound on iterations (default: `max(100, dimension)` when `None`).
    pub max_iterations: Option<usize>,
    pattern: BlockPattern,
    values: Vec<f64>,
    /// Inverse diagonal blocks, column-major, concatenated.
    precond: Vec<f64>,
    precond_start: Vec<usize>,
    /// Iterations used by the last solve.
    pub last_iterations: usize,
    factored: bool,
}

impl Default for Pcg {
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: None,
            pattern: BlockPattern::default(),
            values: Vec::new(),
            precond: Vec::new(),
            precond_start: Vec::new(),
            last_iterations: 0,
            factored: false,
        }
    }
}

impl Pcg {
    fn apply_precond(&self, r: &[f64], z: &mut [f64]) {
        let p = &self.pattern;
        for b in 0..p.num_blocks() {
            let (s, d) = (p.block_start[b], p.block_dim[b]);
            let inv = &self.precond[self.precond_start[b]..self.precond_start[b] + d * d];
            for i in 0..d {
                let mut acc = 0.0;
                for j in 0..d {
                    acc += inv[j * d + i] * r[s + j];
                }
                z[s + i] = acc;
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl LinearSolver for Pcg {
    fn name(&self) -> &str {
        "pcg"
    }
    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError> {
        self.pattern = pattern.clone();
        self.precond_start.clear();
        let mut off = 0;
        for &d in &pattern.block_dim {
            self.precond_start.push(off);
            off += d * d;
        }
        self.precond = vec![0.0; off];
        self.factored = false;
        Ok(())
    }
    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        self.values.clear();
        self.values.extend_from_slice(values);
        for b in 0..pattern.num_blocks() {
            let (s, d) = (pattern.block_start[b], pattern.block_dim[b]);
            let base = pattern.block_base(b, b).expect("diagonal block");
            let mut block = vec![0.0; d * d];
            for c in 0..d {
                let start = pattern.col_ptr[s + c] + base;
                for r in 0..=c {
                    block[c * d + r] = values[start + r];
                    block[r * d + c] = values[start + r];
                }
            }
            let inv = invert_spd(&block, d)
                .ok_or(SolverError::NotPositiveDefinite { column: Some(s) })?;
            self.precond[self.precond_start[b]..self.precond_start[b] + d * d]
                .copy_from_slice(&inv);
        }
        self.factored = true;
        Ok(())
    }
    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError::NotFactored);
        }
        let n = rhs.len();
        let bnorm = dot(rhs, rhs).sqrt();
        let mut x = vec![0.0; n];
        if bnorm == 0.0 {
            rhs.copy_from_slice(&x);
            return Ok(());
        }
        let mut r = rhs.to_vec();
        let mut z = vec![0.0; n];
        self.apply_precond(&r, &mut z);
        let mut p = z.clone();
        let mut q = vec![0.0; n];
        let mut rz = dot(&r, &z);
        let max_it = self.max_iterations.unwrap_or(n.max(100));
        let mut it = 0;
        let mut rnorm = bnorm;
        while it < max_it {
            self.pattern.sym_matvec(&self.values, &p, &mut q);
            let pq = dot(&p, &q);
            if pq.is_nan() || pq <= 0.0 {
                return Err(SolverError::NotPositiveDefinite { column: None });
            }
            let alpha = rz / pq;
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
            }
            it += 1;
            rnorm = dot(&r, &r).sqrt();
            if rnorm <= self.tolerance * bnorm {
                break;
            }
            self.apply_precond(&r, &mut z);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        self.last_iterations = it;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(SolverError::NonFinite);
        }
        rhs.copy_from_slice(&x);
        if rnorm > self.tolerance * bnorm && rnorm > 1e-3 * bnorm {
            // Far from converged: report it rather than return a poor step silently.
            return Err(SolverError::NotConverged {
                iterations: it,
                residual: rnorm / bnorm,
            });
        }
        Ok(())
    }
}
