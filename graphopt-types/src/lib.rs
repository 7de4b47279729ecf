//! # graphopt-types
//!
//! Vertex and edge types for [`graphopt_core`], grouped as g2o groups them, and file I/O:
//!
//! - [`se2`], [`slam2d`]: 2D poses and point landmarks (`VERTEX_SE2`, `EDGE_SE2`, …);
//! - [`se3`], [`slam3d`]: 3D poses (quaternion and exponential charts) and points
//!   (`VERTEX_SE3:QUAT`, `EDGE_SE3:QUAT`, `VERTEX_TRACKXYZ`, `VERTEX_SE3:EXPMAP`, …);
//! - [`manifold`]: `⊟`, the inverse of each vertex's `⊞`; [`testing`]: property suites;
//! - [`sim3`]: similarity transforms (`VERTEX_SIM3:EXPMAP`, `EDGE_SIM3:EXPMAP`), written once
//!   over the scalar with autodiff Jacobians: the model for adding a type;
//! - [`sba`]: bundle adjustment (`EDGE_PROJECT_XYZ2UV:EXPMAP`, `EDGE_PROJECT_XYZ2UVU:EXPMAP`,
//!   `PARAMS_CAMERAPARAMETERS`, and the BAL camera model);
//! - [`io`]: the g2o text format and BAL files ([`io::bal`]);
//! - [`sim`]: simulated worlds with ground truth, so the project carries no datasets.
//!
//! Conventions (left or right update, tangent order) are documented on each type.

pub mod init;
pub mod io;
pub mod manifold;
pub mod sba;
pub mod se2;
pub mod se3;
pub mod sim;
pub mod sim3;
pub mod slam2d;
pub mod slam3d;
pub mod testing;

pub use io::bal::{looks_like_bal, BalProblem};
pub use io::g2o::{G2oGraph, Tags};
pub use manifold::Manifold;
pub use sba::{
    CameraParameters, EdgeBalProjection, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU, VertexBalCamera,
};
pub use se2::SE2;
pub use se3::SE3;
pub use sim3::{EdgeSim3, Sim3, VertexSim3Expmap};
pub use slam2d::{EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexSE2};
pub use slam3d::{
    EdgePointXYZ, EdgeSE3, EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior, VertexPointXYZ, VertexSE3,
    VertexSE3Expmap,
};

/// Registers every g2o tag this crate ships in `tags`.
pub fn register_g2o_tags(tags: &mut Tags) {
    tags.vertex::<VertexSE2>()
        .vertex::<VertexPointXY>()
        .edge::<EdgeSE2, 3, 6>()
        .edge::<EdgeSE2PointXY, 2, 5>()
        .edge::<EdgeSE2Prior, 3, 3>()
        .vertex::<VertexSE3>()
        .vertex::<VertexPointXYZ>()
        .vertex::<VertexSE3Expmap>()
        .edge::<EdgeSE3, 6, 12>()
        .edge::<EdgeSE3Prior, 6, 6>()
        .edge::<EdgeSE3PointXYZ, 3, 9>()
        .edge::<EdgePointXYZ, 3, 6>()
        .edge::<EdgeSE3Expmap, 6, 12>()
        .edge::<EdgeProjectXYZ2UV, 2, 9>()
        .edge::<EdgeProjectXYZ2UVU, 3, 9>()
        .vertex::<VertexSim3Expmap>()
        .edge::<EdgeSim3, 7, 14>();
    slam3d::register_params(tags);
    sba::register_params(tags);
}
