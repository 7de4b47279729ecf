//! Sim(3): similarity transforms (rotation, translation, scale), g2o's `types/sim3`, as
//! ORB-SLAM's loop closing uses them to correct scale drift of monocular maps.
//!
//! - [`group`]: the group, its `exp`/`log` (tangent `[ω; υ; σ]`), generic over the scalar;
//! - [`VertexSim3Expmap`] (`VERTEX_SIM3:EXPMAP`): one vertex struct generic over the scalar,
//!   `#[derive(Vertex)]` making it an autodiff vertex;
//! - [`EdgeSim3`] (`EDGE_SIM3:EXPMAP`): one error function `log(Sⱼᵢ Sᵢ Sⱼ⁻¹)` generic over
//!   the scalar, `#[derive(Edge)]` giving its Jacobian by forward-mode autodiff;
//! - [`g2o`](self::g2o): the two tags, files exchanged with g2o unchanged.
//!
//! This is the model for adding a type: write the geometry once over `T: Real`, derive the
//! vertex on a struct generic over its scalar and the edge on its error, give both a tag, and
//! test the manifold laws, the Jacobian against central differences and a problem with a
//! known answer ([`crate::sim::sim3`]).

pub mod g2o;
pub mod group;
mod types;

pub use group::Sim3;
pub use types::{EdgeSim3, VertexSim3Expmap};
