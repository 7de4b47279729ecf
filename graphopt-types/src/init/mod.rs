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

use std::sync::Arc;

use graphopt_core::solver::BlockSymbolic;
use graphopt_core::{Graph, OptimizeError, SolverError};
use thiserror::Error;

pub use global2d::global_2d;
pub use global3d::{global_3d, global_3d_robust, RobustStart};
pub use spanning_tree::spanning_tree;

/// Which initial guess to compute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Guess {
    /// Compose measurements along a shortest-path spanning tree ([`spanning_tree`]).
    SpanningTree,
    /// Rotation-first global initialization ([`global_2d`], [`global_3d`]).
    Global,
    /// The default: compute the global initialization and start from whichever of it and the
    /// given estimate has the lower chi2 ([`start`]). A graph without SE2/SE3 poses keeps its
    /// estimate, and so does one whose global initialization fails.
    #[default]
    Auto,
    /// Keep the given estimate.
    None,
}

impl Guess {
    /// The name the CLI takes: `spanning-tree`, `global`, `auto` or `none`.
    pub fn as_str(self) -> &'static str {
        match self {
            Guess::SpanningTree => "spanning-tree",
            Guess::Global => "global",
            Guess::Auto => "auto",
            Guess::None => "none",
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
            "auto" => Ok(Guess::Auto),
            "none" | "file" => Ok(Guess::None),
            other => Err(format!(
                "unknown initial guess '{other}': expected auto, none, spanning-tree or global"
            )),
        }
    }
}

/// Which estimate an optimization started from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// The estimate given (the file's).
    File,
    /// The global initialization.
    Global,
    /// The spanning-tree guess.
    SpanningTree,
    /// The global initialization made robust to false loop closures ([`start_gnc`]).
    GlobalRobust,
}

impl Start {
    /// A stable name (the stats JSON's `start`): `file`, `global`, `spanning-tree` or
    /// `global-robust`.
    pub fn as_str(self) -> &'static str {
        match self {
            Start::File => "file",
            Start::Global => "global",
            Start::SpanningTree => "spanning-tree",
            Start::GlobalRobust => "global-robust",
        }
    }
}

impl std::fmt::Display for Start {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What [`start`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct StartReport {
    /// The estimate the graph now holds.
    pub start: Start,
    /// chi2 of the given estimate.
    pub file_chi2: f64,
    /// chi2 of the estimate the graph now holds.
    pub start_chi2: f64,
    /// chi2 of the computed guess, when one was computed (also when it was not kept).
    pub guess_chi2: Option<f64>,
    /// Vertices whose estimate the kept guess set (0 for [`Start::File`]).
    pub vertices_set: usize,
    /// Wall time, in seconds (guess and chi2 evaluations).
    pub seconds: f64,
    /// Why [`Guess::Auto`] kept the given estimate although a guess was tried, if it failed.
    pub failure: Option<String>,
}

/// Chooses the starting estimate as `guess` says (the default is [`Guess::Auto`]) and leaves
/// it in `graph`. Explicit [`Guess::Global`] and [`Guess::SpanningTree`] always keep their
/// result (and report a failure as an error); [`Guess::Auto`] keeps the global initialization
/// only when its chi2 is lower than the given estimate's, so that starting from it never
/// starts worse than the file (a lower start has, on every dataset measured in the README,
/// also ended at a chi2 no higher).
pub fn start(graph: &mut Graph, guess: Guess) -> Result<StartReport, InitError> {
    start_ordered(graph, guess, None)
}

/// [`start`], the global initialization's linear solves ordered and analyzed as `analysis`
/// says (see [`initialize_ordered`]).
pub fn start_ordered(
    graph: &mut Graph,
    guess: Guess,
    analysis: Option<&Analysis<'_>>,
) -> Result<StartReport, InitError> {
    let t = std::time::Instant::now();
    let poses = !graph.vertex_ids_of::<crate::VertexSE2>().is_empty()
        || !graph.vertex_ids_of::<crate::VertexSE3>().is_empty();
    if guess == Guess::Auto && poses {
        return Ok(keep_if_lower(
            graph,
            t,
            Start::Global,
            |g| initialize_ordered(g, Guess::Global, analysis),
            |g| {
                let chi2 = g.chi2();
                (chi2, chi2)
            },
        ));
    }
    let file_chi2 = graph.chi2();
    let report = reporter(t, file_chi2);
    match guess {
        Guess::None | Guess::Auto => Ok(report(Start::File, file_chi2, None, 0, None)),
        Guess::SpanningTree | Guess::Global => {
            let set = initialize_ordered(graph, guess, analysis)?;
            let chi2 = graph.chi2();
            let start = if guess == Guess::Global {
                Start::Global
            } else {
                Start::SpanningTree
            };
            Ok(report(start, chi2, Some(chi2), set, None))
        }
    }
}

/// A report of a start begun at `t` from an estimate of chi2 `file_chi2`: called with the start
/// kept, its chi2, the guess's chi2, the vertices set and why a guess failed.
fn reporter(
    t: std::time::Instant,
    file_chi2: f64,
) -> impl Fn(Start, f64, Option<f64>, usize, Option<String>) -> StartReport {
    move |start, start_chi2, guess_chi2, vertices_set, failure| StartReport {
        start,
        file_chi2,
        start_chi2,
        guess_chi2,
        vertices_set,
        seconds: t.elapsed().as_secs_f64(),
        failure,
    }
}

/// Computes a guess with `guess` and keeps it only when its `score` (lower is better; the pair
/// is `(score, chi2)`) is below the given estimate's; otherwise, or if it fails, restores the
/// given estimate. `t` is when the caller started (the report's time).
fn keep_if_lower(
    graph: &mut Graph,
    t: std::time::Instant,
    start: Start,
    guess: impl FnOnce(&mut Graph) -> Result<usize, InitError>,
    score: impl Fn(&Graph) -> (f64, f64),
) -> StartReport {
    let (before, file_chi2) = score(graph);
    let report = reporter(t, file_chi2);
    let saved = graph.snapshot();
    match guess(graph) {
        Ok(set) => {
            let (after, chi2) = score(graph);
            if after.is_finite() && after < before {
                report(start, chi2, Some(chi2), set, None)
            } else {
                graph.restore(&saved);
                report(Start::File, file_chi2, Some(chi2), 0, None)
            }
        }
        Err(e) => {
            graph.restore(&saved);
            report(Start::File, file_chi2, None, 0, Some(e.to_string()))
        }
    }
}

/// The start of graduated non-convexity when the guess is [`Guess::Auto`]: a 3D pose graph
/// gets the robust global initialization ([`global_3d_robust`]: GNC on the rotations, then the
/// positions without the edges it rejected), kept when its truncated-least-squares cost
/// `Σ_known s + Σ_other min(s, c̄²)` (the cost GNC minimizes, `c̄²` the χ² quantile of the edge's
/// dimension at `inlier_probability`) is lower than the given estimate's; otherwise, and for 2D
/// graphs, the given estimate stays (on the README's 2D worlds GNC from the odometry already
/// ends at the outlier-free optimum, and LAGO's angle unwrapping along a spanning tree would
/// follow false closures). `known_inlier` holds one flag per edge, in the order of
/// [`Graph::edge_vertex_lists`].
///
/// # Panics
/// If `known_inlier` does not hold one entry per edge.
pub fn start_gnc(
    graph: &mut Graph,
    known_inlier: &[bool],
    inlier_probability: f64,
) -> Result<StartReport, InitError> {
    let t = std::time::Instant::now();
    if graph.vertex_ids_of::<crate::VertexSE3>().is_empty() {
        return start(graph, Guess::None);
    }
    let thresholds: Vec<f64> = graph
        .edge_error_dims()
        .into_iter()
        .map(|d| graphopt_core::gnc::chi2_quantile(inlier_probability, d))
        .collect();
    Ok(keep_if_lower(
        graph,
        t,
        Start::GlobalRobust,
        |g| global_3d_robust(g, known_inlier, inlier_probability).map(|r| r.vertices_set),
        |g| {
            let mut s = Vec::new();
            g.edge_squared_errors(&mut s);
            let cost = graphopt_core::gnc::tls_cost(&s, &thresholds, known_inlier);
            (cost, g.chi2())
        },
    ))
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

/// Computes the initial guess `guess` in place, unconditionally ([`Guess::Auto`] is
/// [`Guess::Global`] here, [`Guess::None`] does nothing; [`start`] chooses); returns the number
/// of vertices whose estimate was set.
pub fn initialize(graph: &mut Graph, guess: Guess) -> Result<usize, InitError> {
    initialize_ordered(graph, guess, None)
}

/// What the optimizer's analysis of the same graph lends the global initialization's linear
/// solves ([`initialize_ordered`]): an elimination order and the block symbolic factor.
#[derive(Clone, Copy, Debug)]
pub struct Analysis<'a> {
    /// `rank[v]`: the position of vertex `v` (by insertion index) in a fill-reducing order,
    /// `u32::MAX` for vertices outside it; the optimizer's is
    /// [`Structure::block_of`](graphopt_core::Structure::block_of). The solves number their
    /// unknowns by it when it ranks them all, sparing an AMD run of their own and factoring
    /// with its lower fill (the optimizer compares several AMD runs); when some unknown has no
    /// rank (a rank from another graph, or one whose landmarks a Schur complement eliminates)
    /// they order themselves.
    pub rank: &'a [u32],
    /// The block symbolic factor of the optimizer's system
    /// ([`LinearSolver::block_symbolic`](graphopt_core::LinearSolver::block_symbolic)): a
    /// solve whose unknowns and pairs are the optimizer's, in its order, only lays out its
    /// panels on it ([`SparseCholesky::analyze_sharing`](graphopt_core::SparseCholesky::analyze_sharing)).
    pub block_symbolic: Option<&'a Arc<BlockSymbolic>>,
}

/// [`initialize`] with the optimizer's analysis of the same graph ([`Analysis`]) for the
/// global initialization's linear solves; `None` is [`initialize`].
pub fn initialize_ordered(
    graph: &mut Graph,
    guess: Guess,
    analysis: Option<&Analysis<'_>>,
) -> Result<usize, InitError> {
    match guess {
        Guess::SpanningTree => Ok(spanning_tree(graph)),
        Guess::Global | Guess::Auto => Ok(global2d::global_2d_ordered(graph, analysis)?
            + global3d::global_3d_ordered(graph, analysis)?),
        Guess::None => Ok(0),
    }
}
