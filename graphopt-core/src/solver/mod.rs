//! Linear solvers for `H Δx = −b`, behind one trait.
//!
//! The [`System`](crate::System) owns `H` as the upper triangle of a symmetric matrix in
//! compressed sparse columns with a fixed pattern ([`BlockPattern`]). A solver sees the pattern
//! once ([`LinearSolver::analyze`]: ordering, symbolic factorization), then the values each
//! iteration ([`LinearSolver::factor`]), then right-hand sides ([`LinearSolver::solve`]).
//! Only slices and index arrays cross this seam.

mod block_cholesky;
pub use block_cholesky::{BlockSymbolic, BlockSystem};
mod cholesky;
mod dense;
pub mod ordering;
mod pcg;
mod schur;

pub use cholesky::{
    Precision, SparseCholesky, SupernodalChoice, BLOCK_FACTOR_BLOCKS_PER_COLUMN, MAX_REFINEMENTS,
    PIVOT_TOLERANCE, REFINEMENT_TOLERANCE, SINGLE_PIVOT_TOLERANCE, SUPERNODAL_FILL_PER_COLUMN,
};
pub use dense::DenseCholesky;
pub use pcg::Pcg;
pub use schur::{Schur, SchurInner};

use crate::error::SolverError;
use crate::structure::BlockPattern;

/// A solver for symmetric positive-definite systems with a fixed block pattern.
///
/// Implement it to plug in your own solver; pass it to
/// [`Optimizer::with_solver`](crate::Optimizer::with_solver).
pub trait LinearSolver: Send {
    /// Short name for reports ("cholesky", "pcg", …).
    fn name(&self) -> &str;
    /// Called once per pattern: ordering, symbolic analysis, buffers.
    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError>;
    /// Called for every new set of values of the matrix (upper triangle, in pattern order).
    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError>;
    /// A one-line description of what the solver chose (ordering, factorization kind, fill),
    /// for reports; empty by default.
    fn details(&self) -> String {
        String::new()
    }
    /// Overwrites `rhs` with the solution of `H x = rhs` for the last factored values.
    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError>;
    /// As [`solve`](Self::solve), where the solver refines iteratively (the mixed-precision
    /// Cholesky) only until the relative residual `‖H x − rhs‖∞ ≤ tolerance · ‖rhs‖∞`: for
    /// estimates that need a few digits, such as the decrease the stopping rule predicts
    /// ([`System::predicted_decrease`](crate::System::predicted_decrease)), whose full
    /// refinement is several solves with a factor of hundreds of millions of entries on a
    /// million-pose graph. By default, and with a tolerance below the solver's own, the full
    /// solve.
    fn solve_to(&mut self, rhs: &mut [f64], tolerance: f64) -> Result<(), SolverError> {
        let _ = tolerance;
        self.solve(rhs)
    }
    /// The block symbolic factor the solver analyzed, for systems over the same block graph
    /// to share ([`SparseCholesky::analyze_sharing`]); `None` by default.
    fn block_symbolic(&self) -> Option<std::sync::Arc<BlockSymbolic>> {
        None
    }
    /// Whether [`analyze`](Self::analyze) and [`factor`](Self::factor) read the pattern's
    /// scalar row indices ([`BlockPattern::row_idx`]); a solver that reads only its block level
    /// and column pointers returns `false`, and the system then builds no row indices (one
    /// `usize` per entry of `H`). `true` by default.
    fn reads_scalar_rows(&self) -> bool {
        true
    }
}

/// The built-in solvers, by name (what the CLI's `--solver` takes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    /// Sparse Cholesky (faer), supernodal or simplicial chosen per pattern.
    Cholesky,
    /// Dense Cholesky of the whole system: for small problems.
    Dense,
    /// Conjugate gradients with a block-Jacobi preconditioner.
    Pcg,
    /// Schur complement on the marginalized vertices, then sparse Cholesky of the reduced
    /// system.
    Schur,
}

impl SolverKind {
    /// A new solver of this kind with default settings.
    pub fn build(self) -> Box<dyn LinearSolver> {
        self.build_with(Precision::default())
    }

    /// A new solver of this kind whose sparse Cholesky computes its supernodal factor in
    /// `precision`: the Cholesky solver itself, and the Schur complement's inner Cholesky
    /// (dense and PCG do not use it).
    pub fn build_with(self, precision: Precision) -> Box<dyn LinearSolver> {
        match self {
            SolverKind::Cholesky => {
                let mut s = SparseCholesky::default();
                s.precision = precision;
                Box::new(s)
            }
            SolverKind::Dense => Box::new(DenseCholesky::default()),
            SolverKind::Pcg => Box::new(Pcg::default()),
            SolverKind::Schur => Box::new(Schur::with_precision(SchurInner::Cholesky, precision)),
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "mixed" => Ok(Self::Mixed),
            "double" => Ok(Self::Double),
            other => Err(format!(
                "unknown precision '{other}': expected mixed or double"
            )),
        }
    }
}

impl std::str::FromStr for SolverKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "cholesky" => Ok(Self::Cholesky),
            "dense" => Ok(Self::Dense),
            "pcg" => Ok(Self::Pcg),
            "schur" => Ok(Self::Schur),
            other => Err(format!(
                "unknown solver '{other}': expected cholesky, dense, pcg or schur"
            )),
        }
    }
}

/// Dense inverse of a small symmetric positive-definite block (stored column-major), via
/// Cholesky; `None` if not positive definite.
pub(crate) fn invert_spd(block: &[f64], d: usize) -> Option<Vec<f64>> {
    let m = nalgebra::DMatrix::from_column_slice(d, d, block);
    let chol = nalgebra::Cholesky::new(m)?;
    Some(chol.inverse().as_slice().to_vec())
}
