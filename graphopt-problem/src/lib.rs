//! # graphopt-problem
//!
//! Whole problems: what the `graphopt` command line does, as a library (the CLI and the Python
//! package are thin layers over it). A [`Problem`] is a graph with its file ids and its format;
//! it opens any supported file ([`format`]: g2o, TORO, BAL, by content, plain or
//! gzip-compressed), and [`Problem::optimize`] applies the domain policy in one place, with the
//! command line's defaults ([`Settings::default`]):
//!
//! - **gauge** ([`Gauge`]): a graph that nothing anchors gets its pose with the smallest file id
//!   fixed ([`graphopt_core::gauge::gauge_vertex`]), except bundle adjustment in BAL files,
//!   whose scene floats (as in Ceres and GTSAM) and LM's damping handles the 7 free directions;
//! - **starting estimate** ([`graphopt_types::init::start`], by default the global
//!   initialization when its chi2 is lower than the file's) after the gauge, so the fixed pose
//!   keeps its estimate;
//! - **robust kernels** on every edge, or only on non-sequential ones (g2o's `-nonSequential`);
//! - **solver**: bundle adjustment (projection edges) is solved by the Schur complement with
//!   the points eliminated, everything else by sparse Cholesky; the precision reaches the
//!   factorization either way.
//!
//! ```
//! use graphopt_problem::{Problem, Settings};
//! let text = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0.9 0.1 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n";
//! let mut p = Problem::parse(text.as_bytes(), None, "doc.g2o").unwrap();
//! let outcome = p.optimize(&Settings::default(), |_| {}).unwrap();
//! assert_eq!(outcome.gauge_fixed, Some(0));
//! assert!(outcome.summary.final_chi2 < 1e-20);
//! ```

pub mod format;
pub mod replay;

use std::path::Path;
use std::sync::{Arc, Mutex};

use graphopt_core::gauge::{gauge_vertex, is_anchored};
use graphopt_core::marginals::MarginalsError;
use graphopt_core::solver::Precision;
use graphopt_core::{
    AnyVertexId, Graph, IterationStats, OptimizeError, Optimizer, Options, System,
};
use graphopt_types::init::{Analysis, InitError};
use graphopt_types::io::bal::BalProblem;
use graphopt_types::io::g2o::{ReadOptions as G2oReadOptions, Tags};
use graphopt_types::io::{toro, ReadError, WriteError};
use nalgebra::DMatrix;
use thiserror::Error;

pub use format::Format;
pub use graphopt_core::incremental::{IncrementalOptions, UpdateStats};
/// What the settings and the outcome are made of, so that a front end (the CLI, the Python
/// package) needs nothing below this crate.
pub use graphopt_core::{
    gnc::{GncLoss, GncOptions, GncSummary},
    robust::parse_kernel,
    solver::Precision as SolverPrecision,
    AlgorithmKind, Gauge, IterationStats as Iteration, LmSchedule, RobustKernel, SolverKind,
    StopReason, Summary,
};
/// The shipped types, readers and simulators, for layers above the problem API (the CLI's
/// `simulate` and `plot`) that need no other crate.
pub use graphopt_types as types;
pub use graphopt_types::init::{Guess, Start, StartReport};
pub use graphopt_types::io::g2o::G2oGraph;
pub use graphopt_types::io::write_atomic;
pub use replay::ReplayReport;

/// What went wrong, by the stage that failed (the command line maps these to exit codes).
#[derive(Debug, Error)]
pub enum ProblemError {
    /// The input could not be read or parsed (file, line, column, token).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// An id given by the caller names no vertex.
    #[error("{what} {id}: no {kind} with this id in {name}")]
    UnknownId {
        /// What the id was given for (`--fix`, `--marginals`, …).
        what: String,
        /// The id.
        id: i64,
        /// `vertex`, or `camera` in BAL problems.
        kind: &'static str,
        /// The problem's name.
        name: String,
    },
    /// The optimization failed (singular system, unanchored graph, …).
    #[error("{name}: {source}")]
    Optimize {
        /// The problem's name.
        name: String,
        /// Why.
        source: OptimizeError,
    },
    /// The initial guess failed.
    #[error("{name}: {source}")]
    Guess {
        /// The problem's name.
        name: String,
        /// Why.
        source: InitError,
    },
    /// Marginal covariances could not be computed.
    #[error("{name}: marginals: {source}")]
    Marginals {
        /// The problem's name.
        name: String,
        /// Why.
        source: MarginalsError,
    },
    /// This problem cannot do what was asked (a guess on a BAL problem, TORO output of a graph
    /// with landmarks, …).
    #[error("{0}")]
    Unsupported(String),
    /// An output could not be written; any existing file at that path is untouched.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// The stage an error comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorStage {
    /// Reading the input, or an id or option that does not fit it.
    Input,
    /// Optimizing (guess, optimization, marginals).
    Optimize,
    /// Writing an output.
    Output,
}

impl ProblemError {
    /// The stage that failed.
    pub fn stage(&self) -> ErrorStage {
        match self {
            Self::Read(_) | Self::UnknownId { .. } | Self::Unsupported(_) => ErrorStage::Input,
            Self::Optimize { .. } | Self::Guess { .. } | Self::Marginals { .. } => {
                ErrorStage::Optimize
            }
            Self::Write(_) => ErrorStage::Output,
        }
    }

    /// The read error's position, when the input could not be parsed: `(file, line, column)`.
    pub fn position(&self) -> Option<(String, usize, usize)> {
        match self {
            Self::Read(ReadError::Parse { path, error }) => {
                Some((path.display().to_string(), error.line, error.column.max(1)))
            }
            _ => None,
        }
    }
}

/// How to read a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// The format; detected from the content when `None`.
    pub format: Option<Format>,
    /// g2o: create the vertices that edges refer to but no line defines, at the origin (for
    /// edges-only files, to be followed by an initial guess).
    pub create_missing_vertices: bool,
    /// g2o and TORO: replace each information matrix that is not positive definite by the
    /// nearest positive-definite one instead of failing (the lines are listed by
    /// [`Problem::repaired_information`]).
    pub repair_information: bool,
}

impl ReadOptions {
    /// The options a run with this guess reads with: the explicit guesses place every vertex,
    /// so they read edges-only files (creating the vertices no line defines); `auto` and `none`
    /// read strictly.
    pub fn for_guess(format: Option<Format>, guess: Guess) -> Self {
        Self {
            format,
            create_missing_vertices: matches!(guess, Guess::Global | Guess::SpanningTree),
            repair_information: false,
        }
    }
}

/// What a problem holds.
pub enum Model {
    /// A graph with file ids (g2o and TORO files, graphs built in code).
    Graph(G2oGraph),
    /// A BAL bundle-adjustment problem (cameras, points, observations).
    Bal(BalProblem),
}

/// A graph, its file ids and its format: what a file holds, ready to optimize and write.
pub struct Problem {
    model: Model,
    format: Format,
    name: String,
    /// The last optimization's system (structure, solver, symbolic analysis): marginals reuse
    /// it while the topology is unchanged. In a mutex only so that a problem is `Sync` (a
    /// solver need only be `Send`): it is reached through `&mut self`, never locked.
    system: Option<Mutex<System>>,
}

/// Robust kernels, and on which edges.
#[derive(Clone)]
pub struct Robust {
    /// The kernel (see [`graphopt_core::robust::parse_kernel`]).
    pub kernel: Arc<dyn RobustKernel>,
    /// Only edges between non-consecutive ids, `|i − j| ≠ 1` (loop closures, landmarks), as
    /// g2o's `-nonSequential`; otherwise every edge.
    pub non_sequential: bool,
}

impl std::fmt::Debug for Robust {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robust")
            .field("kernel", &self.kernel.name())
            .field("non_sequential", &self.non_sequential)
            .finish()
    }
}

/// Settings of [`Problem::optimize`]; the defaults are the command line's.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Step policy (default Levenberg-Marquardt).
    pub algorithm: AlgorithmKind,
    /// Linear solver; `None`: the policy ([`Problem::default_solver`]).
    pub solver: Option<SolverKind>,
    /// Precision of the sparse Cholesky's supernodal factor (also inside the Schur complement).
    pub precision: Precision,
    /// Levenberg-Marquardt's damping schedule.
    pub lm_schedule: LmSchedule,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Function tolerance: stop when an accepted step changes the objective by less than this
    /// fraction ([`Options::relative_tolerance`]).
    pub relative_tolerance: f64,
    /// Gradient tolerance ([`Options::gradient_tolerance`]).
    pub gradient_tolerance: f64,
    /// Parameter tolerance ([`Options::step_tolerance`]).
    pub step_tolerance: f64,
    /// The function tolerance one step ahead ([`Options::predicted_stop`]).
    pub predicted_stop: bool,
    /// What to do when nothing anchors the graph; `None`: the policy
    /// ([`Problem::default_gauge`]).
    pub gauge: Option<Gauge>,
    /// The starting estimate ([`graphopt_types::init::start`]): by default [`Guess::Auto`],
    /// the global initialization when its chi2 is lower than the file's (pose graphs; BAL
    /// problems keep theirs).
    pub guess: Guess,
    /// Robust kernels to set first.
    pub robust: Option<Robust>,
    /// Reject outliers by graduated non-convexity instead of a plain optimization
    /// ([`Optimizer::optimize_gnc`]): no width to tune; odometry (edges between consecutive
    /// file ids) and priors are the known inliers. g2o and TORO graphs only; excludes
    /// [`robust`](Self::robust). Under [`Guess::Auto`] a 3D pose graph starts from the robust
    /// global initialization ([`graphopt_types::init::start_gnc`]) when its truncated cost is
    /// lower than the file's, and GNC then skips its first unweighted solve; 2D graphs keep the
    /// file's estimate (the plain global initialization has no outlier model, so false closures
    /// would bend it).
    pub gnc: Option<GncOptions>,
}

impl Default for Settings {
    fn default() -> Self {
        let o = Options::default();
        Self {
            algorithm: o.algorithm,
            solver: None,
            precision: o.precision,
            lm_schedule: o.lm_schedule,
            max_iterations: o.max_iterations,
            relative_tolerance: o.relative_tolerance,
            gradient_tolerance: o.gradient_tolerance,
            step_tolerance: o.step_tolerance,
            predicted_stop: o.predicted_stop,
            gauge: None,
            guess: Guess::default(),
            robust: None,
            gnc: None,
        }
    }
}

/// A step of [`Problem::optimize`], as it happens (for progress output).
#[derive(Clone, Debug)]
pub enum Event {
    /// Nothing anchored the graph: this vertex (file id) was fixed.
    GaugeFixed(i64),
    /// The starting estimate was chosen (see [`Settings::guess`]).
    Start(StartReport),
    /// A robust kernel was set on `edges` of `total` edges.
    Robust {
        /// The kernel's name.
        kernel: String,
        /// Edges that got it.
        edges: usize,
        /// All edges.
        total: usize,
    },
    /// An iteration ended.
    Iteration(IterationStats),
}

/// What [`Problem::optimize`] did.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The optimizer's summary.
    pub summary: Summary,
    /// The vertex (file id) fixed for the gauge, if any.
    pub gauge_fixed: Option<i64>,
    /// How the starting estimate was chosen (`None` for BAL problems, which keep theirs).
    /// `summary.seconds` includes its time.
    pub start: Option<StartReport>,
    /// Edges that got the robust kernel.
    pub robust_edges: usize,
    /// What graduated non-convexity did ([`Settings::gnc`]): the final weight of every edge,
    /// the rejected ones ([`Problem::edge_file_ids`] names them), the stages.
    pub gnc: Option<GncSummary>,
}

/// A description of a problem (what `graphopt info` prints).
#[derive(Clone, Debug, PartialEq)]
pub struct Description {
    /// The format.
    pub format: Format,
    /// Vertex counts by type name.
    pub vertex_counts: Vec<(&'static str, usize)>,
    /// Edge counts by type name.
    pub edge_counts: Vec<(&'static str, usize)>,
    /// Unknown tags skipped while reading, with counts.
    pub skipped: Vec<(String, usize)>,
    /// Connected components.
    pub components: usize,
    /// File ids of the fixed vertices.
    pub fixed: Vec<i64>,
    /// Whether a fixed vertex or a prior anchors the graph.
    pub anchored: bool,
    /// What optimizing does about the gauge when nothing anchors the graph.
    pub default_gauge: Gauge,
    /// The solver optimizing uses by default.
    pub default_solver: SolverKind,
    /// chi2 at the current estimate.
    pub chi2: f64,
    /// BAL: observations whose point is behind its camera.
    pub behind: Option<usize>,
}

impl Problem {
    /// Opens a file in any supported format (by content; plain or gzip-compressed).
    pub fn read(path: &Path) -> Result<Self, ProblemError> {
        Self::read_with(path, &ReadOptions::default(), &mut |_, _| {})
    }

    /// [`read`](Self::read) with options, calling `progress(bytes_parsed, bytes_total)` about
    /// every 1 % of a g2o or TORO file.
    pub fn read_with(
        path: &Path,
        options: &ReadOptions,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ProblemError> {
        let (bytes, format) = format::load(path, options.format)?;
        let parse_error = |error| ReadError::Parse {
            path: path.to_path_buf(),
            error,
        };
        let model = Self::parse_model(&bytes, format, options, progress).map_err(parse_error)?;
        Ok(Self {
            model,
            format,
            name: path.display().to_string(),
            system: None,
        })
    }

    fn parse_model(
        bytes: &[u8],
        format: Format,
        options: &ReadOptions,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Model, graphopt_types::io::ParseError> {
        let graph = |tags: &Tags, progress: &mut dyn FnMut(u64, u64)| {
            let o = G2oReadOptions {
                create_missing_vertices: options.create_missing_vertices,
                repair_information: options.repair_information,
            };
            G2oGraph::parse_bytes_with_options_and_progress(bytes, tags, o, progress)
        };
        Ok(match format {
            Format::Bal => Model::Bal(BalProblem::parse_bytes(bytes)?),
            Format::Toro => Model::Graph(graph(&toro::tags(), progress)?),
            Format::G2o => Model::Graph(graph(&Tags::standard(), progress)?),
        })
    }

    /// Parses in-memory text (`format` detected when `None`); `name` names it in messages.
    pub fn parse(bytes: &[u8], format: Option<Format>, name: &str) -> Result<Self, ProblemError> {
        let format = format.unwrap_or_else(|| Format::detect(bytes));
        let model = Self::parse_model(bytes, format, &ReadOptions::default(), &mut |_, _| {})
            .map_err(|error| ReadError::Parse {
                path: name.into(),
                error,
            })?;
        Ok(Self {
            model,
            format,
            name: name.to_string(),
            system: None,
        })
    }

    /// A problem from a graph built in code (written as g2o).
    pub fn from_graph(graph: G2oGraph, name: &str) -> Self {
        Self {
            model: Model::Graph(graph),
            format: Format::G2o,
            name: name.to_string(),
            system: None,
        }
    }

    /// The built-in simulated world that `graphopt optimize` optimizes when no file is given:
    /// a 2D Manhattan world ([`World2dConfig::default`](graphopt_types::sim::world2d::World2dConfig),
    /// 1,000 poses, seed 42), with a one-line description of it.
    pub fn simulated() -> (Self, String) {
        use graphopt_types::sim::world2d::{World2d, World2dConfig};
        const SEED: u64 = 42;
        let world = World2d::simulate(&World2dConfig::default(), SEED);
        let about = format!(
            "a simulated 2D world ({} poses, {} odometry edges, {} loop closures; seed {SEED})",
            world.graph.graph.num_vertices(),
            world.odometry_edges,
            world.loop_closures
        );
        (Self::from_graph(world.graph, "simulated-2d"), about)
    }

    /// A problem from a BAL problem built in code.
    pub fn from_bal(bal: BalProblem, name: &str) -> Self {
        Self {
            model: Model::Bal(bal),
            format: Format::Bal,
            name: name.to_string(),
            system: None,
        }
    }

    /// The format it was read in (and is written in).
    pub fn format(&self) -> Format {
        self.format
    }

    /// Writes in `format` from now on (g2o and TORO share their graphs; BAL stays BAL).
    pub fn set_format(&mut self, format: Format) -> Result<(), ProblemError> {
        match (&self.model, format) {
            (Model::Graph(_), Format::G2o | Format::Toro) | (Model::Bal(_), Format::Bal) => {
                self.format = format;
                Ok(())
            }
            _ => Err(ProblemError::Unsupported(format!(
                "{}: a {} problem cannot be written as {format}",
                self.name, self.format
            ))),
        }
    }

    /// The name used in messages (the path it was read from).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What it holds.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// What it holds, mutably.
    pub fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// What it holds, by value.
    pub fn into_model(self) -> Model {
        self.model
    }

    /// The graph.
    pub fn graph(&self) -> &Graph {
        graph_of(&self.model)
    }

    /// The graph, mutably.
    pub fn graph_mut(&mut self) -> &mut Graph {
        match &mut self.model {
            Model::Graph(g) => &mut g.graph,
            Model::Bal(p) => &mut p.graph,
        }
    }

    /// The id of a vertex: its file id, or in BAL problems the camera or point index.
    pub fn id_of(&self, v: AnyVertexId) -> i64 {
        match &self.model {
            Model::Graph(g) => g.file_ids[v.index()],
            Model::Bal(p) => bal_index(p, v) as i64,
        }
    }

    /// The vertex an id names: a file id, or in BAL problems a camera index.
    pub fn vertex_of(&self, id: i64) -> Option<AnyVertexId> {
        match &self.model {
            Model::Graph(g) => g.by_id.get(&id).copied(),
            Model::Bal(p) => usize::try_from(id)
                .ok()
                .and_then(|i| p.cameras.get(i))
                .map(|c| c.untyped()),
        }
    }

    fn vertices_of(&self, ids: &[i64], what: &str) -> Result<Vec<AnyVertexId>, ProblemError> {
        ids.iter()
            .map(|&id| {
                self.vertex_of(id).ok_or_else(|| ProblemError::UnknownId {
                    what: what.to_string(),
                    id,
                    kind: self.id_kind(),
                    name: self.name.clone(),
                })
            })
            .collect()
    }

    fn id_kind(&self) -> &'static str {
        match self.model {
            Model::Graph(_) => "vertex",
            Model::Bal(_) => "camera",
        }
    }

    /// Holds the vertices with these ids fixed (`what` names the request in errors, e.g.
    /// `--fix`).
    pub fn fix(&mut self, ids: &[i64], what: &str) -> Result<(), ProblemError> {
        for v in self.vertices_of(ids, what)? {
            self.graph_mut().set_fixed(v, true);
        }
        Ok(())
    }

    /// Whether this is bundle adjustment: a BAL problem, or projection edges in a g2o graph.
    pub fn is_bundle_adjustment(&self) -> bool {
        use graphopt_types::{EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU};
        match &self.model {
            Model::Bal(_) => true,
            Model::Graph(g) => {
                !g.graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>().is_empty()
                    || !g.graph.edges_of::<EdgeProjectXYZ2UVU, 3, 9>().is_empty()
            }
        }
    }

    /// The solver policy: the Schur complement for bundle adjustment, sparse Cholesky
    /// otherwise.
    pub fn default_solver(&self) -> SolverKind {
        if self.is_bundle_adjustment() {
            SolverKind::Schur
        } else {
            SolverKind::Cholesky
        }
    }

    /// The gauge policy: BAL scenes float ([`Gauge::Free`]), as in Ceres and GTSAM; every
    /// other graph gets one pose fixed when nothing anchors it ([`Gauge::FixOne`]).
    pub fn default_gauge(&self) -> Gauge {
        match self.model {
            Model::Bal(_) => Gauge::Free,
            Model::Graph(_) => Gauge::FixOne,
        }
    }

    /// Marks the vertices the Schur complement eliminates: the points of bundle adjustment
    /// and the landmarks of g2o graphs (BAL points are marked when read).
    fn mark_eliminated(&mut self) {
        use graphopt_types::{VertexPointXY, VertexPointXYZ};
        if let Model::Graph(g) = &mut self.model {
            for id in g.graph.vertex_ids_of::<VertexPointXYZ>() {
                g.graph.set_marginalized(id, true);
            }
            for id in g.graph.vertex_ids_of::<VertexPointXY>() {
                g.graph.set_marginalized(id, true);
            }
        }
    }

    /// Applies a gauge rule: with [`Gauge::FixOne`] and nothing anchoring the graph, fixes the
    /// pose with the smallest id ([`gauge_vertex`]) and returns its id.
    pub fn apply_gauge(&mut self, gauge: Gauge) -> Option<i64> {
        if gauge != Gauge::FixOne || is_anchored(self.graph()) {
            return None;
        }
        let v = gauge_vertex(self.graph(), |v| self.id_of(v))?;
        self.graph_mut().set_fixed(v, true);
        Some(self.id_of(v))
    }

    /// Chooses the starting estimate (g2o and TORO graphs; see [`graphopt_types::init::start`]).
    /// BAL problems keep theirs (`Ok(None)`) under [`Guess::Auto`] and [`Guess::None`]; an
    /// explicit guess on one is an error.
    pub fn start(&mut self, guess: Guess) -> Result<Option<StartReport>, ProblemError> {
        self.start_ordered(guess, None)
    }

    /// [`start`](Self::start), the global initialization's solves ordered and analyzed as
    /// `analysis` says (see [`graphopt_types::init::initialize_ordered`]).
    fn start_ordered(
        &mut self,
        guess: Guess,
        analysis: Option<&Analysis<'_>>,
    ) -> Result<Option<StartReport>, ProblemError> {
        let Model::Graph(g) = &mut self.model else {
            return match guess {
                Guess::Auto | Guess::None => Ok(None),
                _ => Err(ProblemError::Unsupported(format!(
                    "{}: the initial guess ({guess}) is for pose graphs, not BAL problems",
                    self.name
                ))),
            };
        };
        graphopt_types::init::start_ordered(&mut g.graph, guess, analysis)
            .map(Some)
            .map_err(|source| ProblemError::Guess {
                name: self.name.clone(),
                source,
            })
    }

    /// Sets a robust kernel on every edge, or only on non-sequential ones; returns how many
    /// edges got it.
    pub fn set_robust(&mut self, robust: &Robust) -> usize {
        let non_seq = robust.non_sequential;
        let ids: Vec<i64> = if non_seq {
            (0..self.graph().num_vertices())
                .map(|v| self.id_of(self.graph().any_vertex(v).expect("in range")))
                .collect()
        } else {
            Vec::new()
        };
        self.graph_mut()
            .set_robust_kernel_where(Some(robust.kernel.clone()), |vs| {
                !non_seq || (vs.len() >= 2 && (ids[vs[0].index()] - ids[vs[1].index()]).abs() != 1)
            })
    }

    /// The core optimizer's options for these settings (solver and gauge by the policy when
    /// not given).
    pub fn options(&self, settings: &Settings) -> Options {
        Options {
            algorithm: settings.algorithm,
            solver: settings.solver.unwrap_or_else(|| self.default_solver()),
            precision: settings.precision,
            lm_schedule: settings.lm_schedule,
            max_iterations: settings.max_iterations,
            relative_tolerance: settings.relative_tolerance,
            gradient_tolerance: settings.gradient_tolerance,
            step_tolerance: settings.step_tolerance,
            gauge: settings.gauge.unwrap_or_else(|| self.default_gauge()),
            predicted_stop: settings.predicted_stop,
        }
    }

    /// Optimizes in place: gauge, initial guess, robust kernels, solver (see the crate docs),
    /// then the optimizer; `observer` sees each step as it happens.
    pub fn optimize(
        &mut self,
        settings: &Settings,
        observer: impl FnMut(&Event) + Send + 'static,
    ) -> Result<Outcome, ProblemError> {
        let observer = Arc::new(Mutex::new(observer));
        let notify = |e: Event| {
            if let Ok(mut f) = observer.lock() {
                f(&e);
            }
        };
        if settings.gnc.is_some() {
            if !matches!(self.model, Model::Graph(_)) {
                return Err(ProblemError::Unsupported(format!(
                    "{}: graduated non-convexity works on g2o and TORO graphs, not on BAL problems",
                    self.name
                )));
            }
            if settings.robust.is_some() {
                return Err(ProblemError::Unsupported(
                    "graduated non-convexity sets every edge's weight itself: it takes no robust kernel"
                        .into(),
                ));
            }
        }
        let options = self.options(settings);
        let gauge_fixed = self.apply_gauge(options.gauge);
        if let Some(id) = gauge_fixed {
            notify(Event::GaugeFixed(id));
        }
        // With GNC, `auto` is the robust global start (3D pose graphs), whose estimate already
        // leaves the false closures out: GNC then decides from its residuals, with no first
        // unweighted solve (which would pull the estimate back towards the false closures).
        let mut gnc_settings = settings.gnc.clone();
        // Which vertices the Schur complement eliminates is part of the structure, built
        // before the start below.
        if options.solver == SolverKind::Schur {
            self.mark_eliminated();
        }
        let forward = observer.clone();
        let mut optimizer = Optimizer::new(options).on_iteration(move |s| {
            if let Ok(mut f) = forward.lock() {
                f(&Event::Iteration(*s));
            }
        });
        let mut prepared_system = None;
        let mut prepare_seconds = 0.0;
        let start = match (settings.guess, &mut gnc_settings, &mut self.model) {
            (Guess::Auto, Some(gnc), Model::Graph(g)) => {
                let ids = &g.file_ids;
                let known_inlier = graphopt_core::gnc::sequential_inliers(ids);
                let known: Vec<bool> = g
                    .graph
                    .edge_vertex_lists()
                    .map(|vs| known_inlier(&vs))
                    .collect();
                let p = gnc.inlier_probability;
                let r =
                    graphopt_types::init::start_gnc(&mut g.graph, &known, p).map_err(|source| {
                        ProblemError::Guess {
                            name: self.name.clone(),
                            source,
                        }
                    })?;
                if r.start == Start::GlobalRobust && gnc.initial_iterations.is_none() {
                    gnc.initial_iterations = Some(0);
                }
                Some(r)
            }
            (guess, None, _) => {
                // The system first: the start's linear solves then number their unknowns by
                // the optimizer's block ordering (no AMD of their own, and the lower fill of
                // the ordering the optimizer chose among several) and share its block
                // symbolic factor. Its structure does not depend on the estimate, so building
                // it before the start changes nothing else. With a Schur complement, the
                // landmarks come last in that order, which suits the reduced system, not the
                // start: it orders itself then.
                let t = std::time::Instant::now();
                let prepared = optimizer.prepare(self.graph_mut()).map_err(|source| {
                    ProblemError::Optimize {
                        name: self.name.clone(),
                        source,
                    }
                })?;
                prepare_seconds = t.elapsed().as_secs_f64();
                let (system, _) = &*prepared_system.insert(prepared);
                let structure = system.structure();
                let symbolic = system.solver().block_symbolic();
                let analysis = (structure.pattern.num_kept_blocks
                    == structure.pattern.num_blocks())
                .then(|| Analysis {
                    rank: &structure.block_of,
                    block_symbolic: symbolic.as_ref(),
                });
                self.start_ordered(guess, analysis.as_ref())?
            }
            (guess, _, _) => self.start(guess)?,
        };
        if let Some(r) = &start {
            notify(Event::Start(r.clone()));
        }
        let robust_edges = match &settings.robust {
            Some(r) => {
                let edges = self.set_robust(r);
                notify(Event::Robust {
                    kernel: r.kernel.name().to_string(),
                    edges,
                    total: self.graph().num_edges(),
                });
                edges
            }
            None => 0,
        };
        let name = self.name.clone();
        let fail = |source| ProblemError::Optimize {
            name: name.clone(),
            source,
        };
        let started = std::time::Instant::now();
        let (mut summary, gnc) = match (&gnc_settings, &mut self.model) {
            (Some(gnc), Model::Graph(g)) => {
                self.system = None;
                let ids = &g.file_ids;
                let r = optimizer
                    .optimize_gnc(
                        &mut g.graph,
                        gnc,
                        graphopt_core::gnc::sequential_inliers(ids),
                    )
                    .map_err(fail)?;
                (r.summary.clone(), Some(r))
            }
            _ => {
                let (mut system, gauge) = match prepared_system {
                    Some(p) => p,
                    None => optimizer.prepare(self.graph_mut()).map_err(fail)?,
                };
                let run = optimizer.optimize_system(self.graph_mut(), &mut system);
                self.system = Some(Mutex::new(system));
                let mut summary = run.map_err(fail)?;
                summary.gauge_fixed = gauge;
                (summary, None)
            }
        };
        summary.seconds = started.elapsed().as_secs_f64() + prepare_seconds;
        // The time to converge includes computing the start.
        summary.seconds += start.as_ref().map_or(0.0, |s| s.seconds);
        Ok(Outcome {
            summary,
            gauge_fixed,
            start,
            robust_edges,
            gnc,
        })
    }

    /// Marginal covariances of the vertices with these ids at the current estimate, in each
    /// vertex's tangent (`oplus`) coordinates ([`graphopt_core::marginals`]), from the same
    /// system and factorization as the last [`optimize`](Self::optimize) (while the graph's
    /// topology is unchanged; an iterative solver's are only approximate, so after PCG a direct
    /// one is built), else from a system built by the solver policy.
    pub fn marginals(&mut self, ids: &[i64]) -> Result<Vec<DMatrix<f64>>, ProblemError> {
        let vs = self.vertices_of(ids, "marginals of")?;
        let fail = |name: &str, source| ProblemError::Marginals {
            name: name.to_string(),
            source,
        };
        let current = unlocked(&mut self.system).is_some_and(|s| {
            s.structure().is_current(graph_of(&self.model)) && s.solver().name() != "pcg"
        });
        if !current {
            let solver = self.default_solver();
            if solver == SolverKind::Schur {
                self.mark_eliminated();
            }
            let built = System::new(self.graph(), solver.build_with(Precision::Double))
                .map_err(|e| fail(&self.name, MarginalsError::Structure(e)))?;
            self.system = Some(Mutex::new(built));
        }
        let system = unlocked(&mut self.system).expect("built above");
        graphopt_core::marginals::covariances_in(system, graph_of(&self.model), &vs, &[])
            .map(|c| c.blocks)
            .map_err(|source| fail(&self.name, source))
    }

    /// The file ids of the vertices of each of these edges (indices in the order of
    /// [`Graph::edge_vertex_lists`], as [`GncSummary::rejected`] gives them).
    pub fn edge_file_ids(&self, edges: &[usize]) -> Vec<Vec<i64>> {
        let lists: Vec<Vec<AnyVertexId>> = self.graph().edge_vertex_lists().collect();
        edges
            .iter()
            .map(|&k| lists[k].iter().map(|&v| self.id_of(v)).collect())
            .collect()
    }

    /// Removes the edges that graduated non-convexity rejected (weight below
    /// [`graphopt_core::gnc::REJECTED_BELOW`]), so that writing leaves them out; returns how
    /// many were removed.
    pub fn drop_rejected(&mut self, gnc: &GncSummary) -> usize {
        let keep: Vec<bool> = gnc
            .weights
            .iter()
            .map(|&w| w >= graphopt_core::gnc::REJECTED_BELOW)
            .collect();
        self.system = None;
        self.graph_mut().retain_edges(&keep)
    }

    /// The lines whose information matrix was repaired on reading
    /// ([`ReadOptions::repair_information`]); empty for BAL problems.
    pub fn repaired_information(&self) -> &[usize] {
        match &self.model {
            Model::Graph(g) => &g.repaired_information,
            Model::Bal(_) => &[],
        }
    }

    /// The text of the problem in its format.
    pub fn to_text(&self) -> Result<WrittenText, ProblemError> {
        match (&self.model, self.format) {
            (Model::Graph(g), Format::Toro) => Ok(WrittenText {
                text: toro::to_text(g)
                    .map_err(|e| ProblemError::Unsupported(format!("{}: {e}", self.name)))?,
                unwritten_edges: 0,
            }),
            (Model::Graph(g), _) => {
                let (text, unwritten_edges) = g.to_text(&Tags::standard());
                Ok(WrittenText {
                    text,
                    unwritten_edges,
                })
            }
            (Model::Bal(p), _) => Ok(WrittenText {
                text: p.to_text().ok_or_else(|| {
                    ProblemError::Unsupported(format!(
                        "{}: this BAL problem's observations cannot be written back",
                        self.name
                    ))
                })?,
                unwritten_edges: 0,
            }),
        }
    }

    /// Writes the problem in its format, atomically (a failed write leaves any existing file
    /// intact); returns the number of edges whose type the format cannot hold (not written).
    pub fn write(&self, path: &Path) -> Result<usize, ProblemError> {
        let w = self.to_text()?;
        write_atomic(path, w.text.as_bytes())?;
        Ok(w.unwritten_edges)
    }

    /// Counts, components, fixed vertices, gauge and solver policy, chi2.
    pub fn describe(&self) -> Description {
        let graph = self.graph();
        let fixed = (0..graph.num_vertices())
            .filter_map(|v| graph.any_vertex(v))
            .filter(|&v| graph.is_fixed(v))
            .map(|v| self.id_of(v))
            .collect();
        let (skipped, behind) = match &self.model {
            Model::Graph(g) => (
                g.skipped.iter().map(|(t, n)| (t.clone(), *n)).collect(),
                None,
            ),
            Model::Bal(p) => (Vec::new(), Some(p.num_behind())),
        };
        Description {
            format: self.format,
            vertex_counts: graph.vertex_counts(),
            edge_counts: graph.edge_counts(),
            skipped,
            components: graph.connected_components().len(),
            fixed,
            anchored: is_anchored(graph),
            default_gauge: self.default_gauge(),
            default_solver: self.default_solver(),
            chi2: graph.chi2(),
            behind,
        }
    }
}

/// The text of a problem and what it left out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WrittenText {
    /// The file's content.
    pub text: String,
    /// Edges whose type the format cannot hold (not written).
    pub unwritten_edges: usize,
}

/// BAL: the camera index of a camera, or the point index of a point.
/// The graph a model holds (a free function, so that it borrows the model field alone).
fn graph_of(model: &Model) -> &Graph {
    match model {
        Model::Graph(g) => &g.graph,
        Model::Bal(p) => &p.graph,
    }
}

/// The kept system, reached through `&mut` (never locked; see [`Problem`]'s field).
fn unlocked(slot: &mut Option<Mutex<System>>) -> Option<&mut System> {
    slot.as_mut()
        .map(|m| m.get_mut().unwrap_or_else(|poisoned| poisoned.into_inner()))
}

fn bal_index(p: &BalProblem, v: AnyVertexId) -> usize {
    let i = v.index();
    let nc = p.cameras.len();
    // BAL files list the cameras, then the points: insertion order is the index.
    if p.cameras.get(i).is_some_and(|c| c.index() == i) {
        return i;
    }
    if i >= nc && p.points.get(i - nc).is_some_and(|q| q.index() == i) {
        return i - nc;
    }
    match p.cameras.iter().position(|c| c.index() == i) {
        Some(c) => c,
        None => p.points.iter().position(|q| q.index() == i).unwrap_or(i),
    }
}
