//! Errors of the core, one enum per layer.

use thiserror::Error;

/// Errors building a graph.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum GraphError {
    /// An edge names a vertex that is not in this graph (or has another type).
    #[error("edge refers to vertex #{index}, which is not in the graph or has another type")]
    UnknownVertex {
        /// Insertion index of the vertex.
        index: usize,
    },
    /// An edge connects a vertex to itself.
    #[error("edge connects vertex #{index} to itself")]
    SelfLoop {
        /// Insertion index of the vertex.
        index: usize,
    },
}

/// Errors of a linear solver.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SolverError {
    /// The matrix is not (numerically) positive definite: a pivot was not positive, or was
    /// tiny relative to the largest diagonal entry (a singular direction).
    #[error(
        "the system matrix is not positive definite (a pivot was zero, negative or negligible)"
    )]
    NotPositiveDefinite {
        /// Column (in the solver's ordering) where the factorization broke down, if known.
        column: Option<usize>,
    },
    /// An iterative solver did not reach its tolerance.
    #[error("the iterative solver did not converge in {iterations} iterations (relative residual {residual:e})")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
    },
    /// The solution contains NaN or infinity.
    #[error("the linear solve produced a non-finite value")]
    NonFinite,
    /// Out of memory or index overflow in the sparse factorization.
    #[error("sparse factorization failed: {0}")]
    Factorization(String),
    /// `solve` was called before a successful `factor`.
    #[error("solve called before a successful factorization")]
    NotFactored,
}

/// Errors of an optimization run.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OptimizeError {
    /// Every vertex is fixed.
    #[error("nothing to optimize: every vertex is fixed")]
    NothingToOptimize,
    /// The graph has no edges.
    #[error("the graph has no edges")]
    NoEdges,
    /// The system is singular or indefinite: usually the gauge is not fixed, or a part of the
    /// graph is under-constrained (not connected to a fixed vertex).
    #[error("the linear system is singular or indefinite ({source}); is every connected component anchored by a fixed vertex, and every vertex constrained in all its dimensions?")]
    Singular {
        /// What the linear solver reported.
        source: SolverError,
    },
    /// A linear solver failed in another way.
    #[error("linear solver failed: {0}")]
    Solver(SolverError),
    /// The initial estimate already gives a non-finite chi2.
    #[error(
        "the initial chi2 is not finite ({0}): check the input estimates and information matrices"
    )]
    NonFiniteInitial(f64),
    /// A connected component has no fixed vertex and no unary edge: its position is free.
    #[error("the component of {size} vertices containing vertex #{vertex} is not anchored: fix one of its vertices or add a prior (gauge freedom)")]
    Unanchored {
        /// Insertion index of a vertex of the component.
        vertex: usize,
        /// Number of vertices in the component.
        size: usize,
    },
    /// The problem is too large for 32-bit slot offsets.
    #[error("the system is too large (more than 4 billion stored entries)")]
    TooLarge,
}
