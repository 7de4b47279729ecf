//! The gauge: what holds a graph in place.
//!
//! Relative measurements (odometry, loop closures, reprojections) leave the whole graph free to
//! move: `H` is singular in those directions. A connected component is *anchored* when one of
//! its vertices is fixed or a unary edge (a prior) constrains it. [`Gauge`] says what to do
//! with a graph that nothing anchors; [`gauge_vertex`] is the one rule for which vertex to fix.

use crate::graph::Graph;
use crate::AnyVertexId;

/// What to do when nothing anchors the graph.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Gauge {
    /// When no vertex is fixed and no prior anchors the graph, fix the vertex chosen by
    /// [`gauge_vertex`] (as g2o's command-line tool does) and report it; every connected
    /// component must then be anchored.
    #[default]
    FixOne,
    /// Every connected component must already be anchored; an unanchored one is an error.
    Anchored,
    /// Accept unanchored components: their gauge directions are left to Levenberg-Marquardt's
    /// damping (as Ceres and GTSAM do for bundle adjustment). Gauss-Newton then reports a
    /// singular system.
    Free,
}

impl Gauge {
    /// The name the command line and the Python package take: `fix-one`, `anchored`, `free`.
    pub fn as_str(self) -> &'static str {
        match self {
            Gauge::FixOne => "fix-one",
            Gauge::Anchored => "anchored",
            Gauge::Free => "free",
        }
    }
}

impl std::fmt::Display for Gauge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Gauge {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().replace('_', "-").as_str() {
            "fix-one" | "fix" => Ok(Gauge::FixOne),
            "anchored" => Ok(Gauge::Anchored),
            "free" => Ok(Gauge::Free),
            other => Err(format!(
                "unknown gauge '{other}': expected fix-one, anchored or free"
            )),
        }
    }
}

/// Whether any vertex is fixed or any unary edge (a prior) constrains one.
pub fn is_anchored(graph: &Graph) -> bool {
    graph.num_fixed() > 0 || graph.edge_vertex_lists().any(|vs| vs.len() == 1)
}

/// The vertex to fix when nothing anchors the graph: among the vertices of the largest
/// dimension (a pose, not a landmark), the one with the smallest `key`. Readers pass the file
/// id (g2o's rule: the pose with the smallest id), a graph built in code its insertion index.
pub fn gauge_vertex(graph: &Graph, key: impl Fn(AnyVertexId) -> i64) -> Option<AnyVertexId> {
    let ids = (0..graph.num_vertices()).map(|v| AnyVertexId(v as u32));
    let max_dim = ids.clone().map(|v| graph.vertex_dim(v)).max()?;
    ids.filter(|&v| graph.vertex_dim(v) == max_dim)
        .min_by_key(|&v| (key(v), v.index()))
}
