//! # graphopt-types
//!
//! Vertex and edge types for [`graphopt_core`], grouped as g2o groups them, and file I/O:
//!
//! - [`se2`], [`slam2d`]: 2D poses and point landmarks (`VERTEX_SE2`, `EDGE_SE2`, …);
//! - [`io`]: the g2o text format;
//! - [`sim`]: simulated worlds with ground truth, so the project carries no datasets.
//!
//! Conventions (left or right update, tangent order) are documented on each type.

pub mod io;
pub mod se2;
pub mod sim;
pub mod slam2d;

pub use io::g2o::{G2oGraph, Tags};
pub use se2::SE2;
pub use slam2d::{EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexSE2};

/// Registers every g2o tag this crate ships in `tags`.
pub fn register_g2o_tags(tags: &mut Tags) {
    tags.vertex::<VertexSE2>()
        .vertex::<VertexPointXY>()
        .edge::<EdgeSE2, 3, 6>()
        .edge::<EdgeSE2PointXY, 2, 5>()
        .edge::<EdgeSE2Prior, 3, 3>();
}
