//! # graphopt
//!
//! Least-squares optimization on graphs: pose-graph SLAM in 2D and 3D, SLAM with landmarks,
//! bundle adjustment, and any new error function on a sparse graph.
//!
//! This facade re-exports the crates of the workspace:
//! - [`core`] (`graphopt-core`): graph, vertex and edge traits, block-sparse system,
//!   Gauss-Newton / Levenberg-Marquardt / dogleg, linear solvers;
//! - [`types`] (`graphopt-types`): SE2, SE3, landmarks, BA edges, g2o I/O, simulators;
//! - the derive macros (`graphopt-derive`);
//! - [`problem`] (`graphopt-problem`): whole problems, what the `graphopt` command line does
//!   (any file format, gauge, solver policy, guess, robust kernels, marginals, writing).
//!
//! ```
//! use graphopt::types::sim::world2d::{World2d, World2dConfig};
//! use graphopt::core::{Optimizer, Options};
//! let mut world = World2d::simulate(&World2dConfig { poses: 200, ..Default::default() }, 1);
//! let summary = Optimizer::new(Options::default()).optimize(&mut world.graph.graph).unwrap();
//! assert!(summary.final_chi2 < summary.initial_chi2);
//! ```

// The derives name the core as `::graphopt::core` in code that depends on the facade only;
// this makes the same path work inside the facade itself.
extern crate self as graphopt;

pub use graphopt_core as core;
pub use graphopt_types as types;

pub use graphopt_core::{Edge, Graph, Optimizer, Options, Vertex, VertexId};
pub use graphopt_derive::{Edge, Vertex};
pub use graphopt_problem as problem;
