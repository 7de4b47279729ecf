//! 3D SLAM, as g2o's `types_slam3d` and the pose part of `types_six_dof_expmap`:
//!
//! - [`VertexSE3`] (`VERTEX_SE3:QUAT`, right update in g2o's minimal quaternion chart) with
//!   [`EdgeSE3`] (`EDGE_SE3:QUAT`) and [`EdgeSE3Prior`] (`EDGE_SE3_PRIOR`);
//! - [`VertexPointXYZ`] (`VERTEX_TRACKXYZ`) with [`EdgeSE3PointXYZ`] (`EDGE_SE3_TRACKXYZ`,
//!   through a `PARAMS_SE3OFFSET` sensor offset) and [`EdgePointXYZ`] (`EDGE_POINTXYZ`);
//! - [`VertexSE3Expmap`] (`VERTEX_SE3:EXPMAP`, left update `exp([ω; υ]) · T` of a
//!   world-to-camera pose) with [`EdgeSE3Expmap`] (`EDGE_SE3:EXPMAP`).
//!
//! Every edge has an analytic Jacobian, checked against central differences in the tests.

mod edges;
mod expmap;
mod g2o;
mod vertices;

pub use edges::{EdgePointXYZ, EdgeSE3, EdgeSE3PointXYZ, EdgeSE3Prior};
pub use expmap::{EdgeSE3Expmap, VertexSE3Expmap};
pub(crate) use g2o::register_params;
pub use g2o::{set_se3_offset, QUATERNION_NORM_TOLERANCE, SE3_OFFSET_TAG};
pub use vertices::{VertexPointXYZ, VertexSE3};
