//! Initial guesses for pose graphs (2D and 3D, with point landmarks), computed before the
//! nonlinear optimization so that it starts near the optimum instead of from the file's
//! odometry chain (or from the origin, for edges-only files).
//!
//! - [`spanning_tree`] ([`Guess::SpanningTree`], g2o's `-guess`): compose the measurements
//!   along a shortest-path tree (cost `1 / trace(Ω)`) from the fixed poses.
//! - [`global_2d`] and [`global_3d`] ([`Guess::Global`]): rotation-first global initialization.
//!   Orientations alone are estimated first by a linear least-squares problem over every edge
//!   (2D: LAGO, angles with the wrap-around resolved along the tree; 3D: chordal relaxation of
//!   the rotation matrices, projected to SO(3)), then positions given the orientations by a
//!   second linear solve. Both solves use the faer sparse Cholesky through
//!   [`LinearSolver`](graphopt_core::LinearSolver), the gauge being the fixed poses.
//!
//! The types covered are [`VertexSE2`](crate::VertexSE2) with [`EdgeSE2`](crate::EdgeSE2) and
//! [`EdgeSE2PointXY`](crate::EdgeSE2PointXY), and [`VertexSE3`](crate::VertexSE3) with
//! [`EdgeSE3`](crate::EdgeSE3) and [`EdgeSE3PointXYZ`](crate::EdgeSE3PointXYZ). The roots are
//! the fixed poses; a kind of pose with none fixed is rooted at its first pose, which keeps its
//! estimate. Vertices not reached from a root keep their estimate; so do fixed vertices.

mod global2d;
mod global3d;
mod linear;
mod spanning_tree;

use graphopt_core::{Graph, OptimizeError, SolverError};
use thiserror::Error;

pub use global2d::global_2d;
pub use global3d::global_3d;
pub use spanning_tree::spanning_tree;

/// Which initial guess to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Guess {
    /// Compose measurements along a shortest-path spanning tree ([`spanning_tree`]).
    SpanningTree,
    /// Rotation-first global initialization ([`global_2d`], [`global_3d`]).
    Global,
}

impl Guess {
    /// The name the CLI takes: `spanning-tree` or `global`.
    pub fn as_str(self) -> &'static str {
        match self {
            Guess::SpanningTree => "spanning-tree",
            Guess::Global => "global",
        }
    }
}

impl std::fmt::Display for Guess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Guess {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "spanning-tree" | "tree" => Ok(Guess::SpanningTree),
            "global" => Ok(Guess::Global),
            other => Err(format!(
                "unknown initial guess '{other}': expected spanning-tree or global"
            )),
        }
    }
}

/// Why a global initialization failed.
#[derive(Debug, Error)]
pub enum InitError {
    /// A linear system could not be built (too large).
    #[error("initial guess: {0}")]
    Structure(#[from] OptimizeError),
    /// A linear system was singular (an orientation or position not determined by the edges).
    #[error("initial guess: {0}")]
    Solver(#[from] SolverError),
}

/// Computes the initial guess `guess` in place; returns the number of vertices whose
/// estimate was set.
pub fn initialize(graph: &mut Graph, guess: Guess) -> Result<usize, InitError> {
    match guess {
        Guess::SpanningTree => Ok(spanning_tree(graph)),
        Guess::Global => Ok(global_2d(graph)? + global_3d(graph)?),
    }
}
