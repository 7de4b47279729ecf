//! 2D SLAM: poses (`VertexSE2`), point landmarks (`VertexPointXY`) and their edges, as g2o's
//! `types_slam2d`.

mod edges;
mod g2o;
mod vertices;

pub use edges::{EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior};
pub use vertices::{VertexPointXY, VertexSE2};
