//! # graphopt-core
//!
//! Least-squares optimization on graphs, in the lineage of g2o:
//!
//! ```text
//! x* = argmin_x  Σ_k e_k(x)ᵀ Ω_k e_k(x)
//! ```
//!
//! Vertices ([`Vertex`]) are state variables on manifolds, updated by `x ⊞ δ`. Edges ([`Edge`])
//! are error functions of one or more vertices, with an information matrix `Ω`. Each iteration
//! linearizes every edge (`J = [… A_ij … B_ij …]`), accumulates `H += Jᵀ Ω J` and
//! `b += Jᵀ Ω e` into a block-sparse system whose pattern is the graph's adjacency
//! ([`structure`]), solves `H Δx = −b` ([`solver`]) and applies `x ← x ⊞ Δx`, under a step
//! policy ([`algorithm`]): Gauss-Newton, Levenberg-Marquardt or Powell's dogleg.
//!
//! Three seams, each a trait: [`Algorithm`] (step policy) talks to a [`System`] (build, damp,
//! solve), which talks to a [`LinearSolver`] (analyze once, factor, solve).

extern crate self as graphopt_core;

pub mod algorithm;
pub mod autodiff;
pub mod dual;
pub mod edge;
pub mod error;
pub mod family;
pub mod gauge;
pub mod gnc;
pub mod graph;
pub mod incremental;
pub mod marginals;
pub mod optimizer;
pub mod robust;
pub mod solver;
pub mod structure;
pub mod system;
pub mod vertex;

pub use algorithm::{Algorithm, AlgorithmKind, LmSchedule};
pub use autodiff::{AutoDiffVertex, Lift, Measured, Real};
pub use dual::Jet;
pub use edge::{numeric_jacobian, numeric_jacobian_with, Edge, NUMERIC_STEP};
pub use error::{GraphError, OptimizeError, SolverError};
pub use gauge::Gauge;
pub use gnc::{GncLoss, GncOptions, GncSummary};
pub use graph::{Graph, Snapshot, VertexStores};
pub use incremental::{Incremental, IncrementalError, IncrementalOptions, UpdateStats};
pub use optimizer::{IterationStats, Optimizer, Options, StopReason, Summary};
pub use robust::RobustKernel;
pub use solver::{DenseCholesky, LinearSolver, Pcg, Schur, SchurInner, SolverKind, SparseCholesky};
pub use structure::{BlockPattern, Structure};
pub use system::{PhaseTimes, System};
pub use vertex::{AnyVertexId, Vertex, VertexId, VertexSet};

/// Re-export of nalgebra, so that derive-generated code and users name the same version.
pub use nalgebra;
