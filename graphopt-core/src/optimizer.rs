//! The optimization loop: build the system, take a step, check the stopping rules.

use std::time::Instant;

use crate::algorithm::{inf_norm, Algorithm, AlgorithmKind, LmSchedule};
use crate::error::OptimizeError;
use crate::gauge::{gauge_vertex, Gauge};
use crate::graph::Graph;
use crate::solver::{LinearSolver, SolverKind};
use crate::system::{PhaseTimes, System};
use crate::AnyVertexId;

/// Why an optimization stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The iteration limit was reached.
    MaxIterations,
    /// The function tolerance: an accepted step changed chi2 by less than
    /// [`Options::relative_tolerance`] of it (or chi2 is zero).
    Converged,
    /// The gradient tolerance: `‖b‖∞` fell below [`Options::gradient_tolerance`].
    SmallGradient,
    /// The parameter tolerance: an accepted step had `‖Δx‖∞` below
    /// [`Options::step_tolerance`].
    SmallStep,
    /// No step reducing chi2 could be found (LM: damping exhausted; dogleg: radius collapsed).
    NoDecrease,
    /// A step produced a non-finite chi2 and was undone, or the gradient at the current
    /// estimate is not finite (a Jacobian that is NaN or infinite there). The graph holds the
    /// last estimate with a finite chi2.
    NumericalFailure,
}

impl StopReason {
    /// A stable snake_case name (used in the stats JSON).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::MaxIterations => "max_iterations",
            Self::Converged => "converged",
            Self::SmallGradient => "small_gradient",
            Self::SmallStep => "small_step",
            Self::NoDecrease => "no_decrease",
            Self::NumericalFailure => "numerical_failure",
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Settings of an optimization run.
#[derive(Clone, Debug)]
pub struct Options {
    /// Step policy.
    pub algorithm: AlgorithmKind,
    /// Linear solver (ignored when one is given with [`Optimizer::with_solver`]).
    pub solver: SolverKind,
    /// Precision of the sparse Cholesky's supernodal factorization.
    pub precision: crate::solver::Precision,
    /// Levenberg-Marquardt's damping schedule (used when `algorithm` is LM).
    pub lm_schedule: LmSchedule,
    /// Iteration limit.
    pub max_iterations: usize,
    /// The function tolerance (Ceres' `function_tolerance`, GTSAM's `relativeErrorTol`): stop
    /// ([`StopReason::Converged`]) when an accepted step changes chi2 by less than this
    /// fraction, `|χ²ₖ₋₁ − χ²ₖ| < tol · χ²ₖ₋₁`, or, with [`predicted_stop`](Self::predicted_stop),
    /// when the next Gauss-Newton step is predicted to change it by less. The default is chosen so that the final chi2 is
    /// within `1e-6` relative of the strict optimum on every shared dataset and simulated world
    /// (README: *Stopping rules*).
    #[doc(alias = "function_tolerance")]
    pub relative_tolerance: f64,
    /// The gradient tolerance (Ceres' `gradient_tolerance`): stop
    /// ([`StopReason::SmallGradient`]) when `‖b‖∞ < tol`, `b = Σ Jᵀ Ω e` at the current estimate.
    pub gradient_tolerance: f64,
    /// The parameter tolerance (Ceres' `parameter_tolerance`, absolute here since estimates
    /// on manifolds have no norm): stop ([`StopReason::SmallStep`]) when an accepted step has
    /// `‖Δx‖∞ < tol` in tangent coordinates.
    #[doc(alias = "parameter_tolerance")]
    pub step_tolerance: f64,
    /// What to do when nothing anchors the graph (see [`Gauge`]): by default fix the first
    /// vertex of the largest dimension and report it in the summary.
    pub gauge: Gauge,
    /// The function tolerance applied one step ahead (on by default): after an accepted
    /// undamped step that decreased chi2 by less than [`PREDICTED_STOP_BELOW`] of it, the
    /// next Gauss-Newton step's decrease `bᵀ H⁻¹ b` is computed with the factorization
    /// already at hand (the previous linearization's: a solve, not a factorization), and the
    /// optimization stops ([`StopReason::Converged`]) when it is below
    /// `relative_tolerance · χ²`. The function tolerance alone needs that step taken to see
    /// that it gained nothing: near the optimum Gauss-Newton's last iteration only confirms
    /// convergence (the 10,000-pose 2D world: 27,865.1135024 → 27,865.1135003), and it costs
    /// a factorization. (Boyd & Vandenberghe's stopping rule for Newton's method, `λ²/2 ≤ ε`,
    /// on the Gauss-Newton model, with the last factor.)
    pub predicted_stop: bool,
}

/// The last step's relative decrease under which [`Options::predicted_stop`] spends a solve
/// on the next step's predicted decrease (far from the optimum it would only cost).
pub const PREDICTED_STOP_BELOW: f64 = 1e-2;

impl Default for Options {
    fn default() -> Self {
        Self {
            algorithm: AlgorithmKind::LevenbergMarquardt,
            solver: SolverKind::Cholesky,
            precision: crate::solver::Precision::default(),
            lm_schedule: LmSchedule::default(),
            max_iterations: 100,
            relative_tolerance: Self::DEFAULT_FUNCTION_TOLERANCE,
            gradient_tolerance: Self::DEFAULT_GRADIENT_TOLERANCE,
            step_tolerance: Self::DEFAULT_PARAMETER_TOLERANCE,
            gauge: Gauge::FixOne,
            predicted_stop: true,
        }
    }
}

impl Options {
    /// Default of [`Options::relative_tolerance`].
    pub const DEFAULT_FUNCTION_TOLERANCE: f64 = 1e-7;
    /// Default of [`Options::gradient_tolerance`] (Ceres' default).
    pub const DEFAULT_GRADIENT_TOLERANCE: f64 = 1e-10;
    /// Default of [`Options::step_tolerance`].
    pub const DEFAULT_PARAMETER_TOLERANCE: f64 = 1e-12;
}

/// Statistics of one iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationStats {
    /// 1-based iteration number.
    pub iteration: usize,
    /// The objective after the iteration: chi2, or with robust kernels the robust cost
    /// `Σ ρ(eᵀ Ω e)` (see [`Summary::final_robust_chi2`]).
    pub chi2: f64,
    /// LM damping, dogleg radius, 0 for GN.
    pub lambda: f64,
    /// Wall time of the iteration in seconds.
    pub seconds: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Damped solves tried.
    pub trials: usize,
}

/// What an optimization run did.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// chi2 at the initial estimate: `Σ eᵀ Ω e`, as g2o reports it, whatever robust kernels
    /// are set.
    pub initial_chi2: f64,
    /// chi2 at the final estimate: `Σ eᵀ Ω e`, as g2o reports it, whatever robust kernels are
    /// set.
    pub final_chi2: f64,
    /// The objective minimized, at the initial estimate: the robust cost `Σ ρ(eᵀ Ω e)`
    /// ([`crate::robust`]); equal to `initial_chi2` without robust kernels.
    pub initial_robust_chi2: f64,
    /// The objective minimized, at the final estimate; equal to `final_chi2` without robust
    /// kernels. Convergence tests and step acceptance use this one.
    pub final_robust_chi2: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Wall time of the whole run (structure, iterations), in seconds.
    pub seconds: f64,
    /// Per-iteration statistics.
    pub per_iteration: Vec<IterationStats>,
    /// Time per phase.
    pub times: PhaseTimes,
    /// The vertex fixed automatically to remove the gauge freedom, if any.
    pub gauge_fixed: Option<AnyVertexId>,
    /// Number of scalar unknowns.
    pub unknowns: usize,
    /// Name of the linear solver.
    pub solver: String,
    /// Name of the algorithm.
    pub algorithm: String,
    /// What the linear solver chose (see [`LinearSolver::details`]).
    pub solver_details: String,
}

type Observer = Box<dyn FnMut(&IterationStats) + Send>;

/// Runs a step policy with a linear solver on a graph.
///
/// ```
/// use graphopt_core::{Optimizer, Options};
/// let opt = Optimizer::new(Options { max_iterations: 20, ..Options::default() });
/// # let _ = opt;
/// ```
pub struct Optimizer {
    /// Settings.
    pub options: Options,
    algorithm: Box<dyn Algorithm>,
    solver: Option<Box<dyn LinearSolver>>,
    observer: Option<Observer>,
}

impl Optimizer {
    /// An optimizer with the built-in algorithm and solver named in `options`.
    pub fn new(options: Options) -> Self {
        Self {
            algorithm: options.algorithm.build_with(options.lm_schedule),
            solver: None,
            options,
            observer: None,
        }
    }

    /// Uses a custom linear solver instead of `options.solver`.
    pub fn with_solver(mut self, solver: Box<dyn LinearSolver>) -> Self {
        self.solver = Some(solver);
        self
    }

    /// Uses a custom step policy instead of `options.algorithm`.
    pub fn with_algorithm(mut self, algorithm: Box<dyn Algorithm>) -> Self {
        self.algorithm = algorithm;
        self
    }

    /// Calls `f` after every iteration (for progress output).
    pub fn on_iteration(mut self, f: impl FnMut(&IterationStats) + Send + 'static) -> Self {
        self.observer = Some(Box::new(f));
        self
    }

    /// Checks that every connected component is anchored by a fixed vertex or a unary edge;
    /// fixes one ([`gauge_vertex`]) when nothing anchors the graph and the gauge is
    /// [`Gauge::FixOne`].
    fn anchor(&self, graph: &mut Graph) -> Result<Option<AnyVertexId>, OptimizeError> {
        let mut anchored = vec![false; graph.num_vertices()];
        for (v, a) in anchored.iter_mut().enumerate() {
            *a = graph.entry(v).fixed;
        }
        for vs in graph.edge_vertex_lists() {
            if vs.len() == 1 {
                anchored[vs[0].index()] = true;
            }
        }
        let mut gauge_fixed = None;
        if self.options.gauge == Gauge::FixOne && !anchored.iter().any(|&a| a) {
            // The one rule (`gauge::gauge_vertex`), keyed by insertion order here: a graph
            // built in code has no file ids.
            if let Some(id) = gauge_vertex(graph, |v| v.index() as i64) {
                graph.set_fixed(id, true);
                anchored[id.index()] = true;
                gauge_fixed = Some(id);
            }
        }
        for comp in graph.connected_components() {
            if !comp.iter().any(|v| anchored[v.index()]) {
                if let Some(fixed) = gauge_fixed {
                    graph.set_fixed(fixed, false);
                }
                return Err(OptimizeError::Unanchored {
                    vertex: comp[0].index(),
                    size: comp.len(),
                });
            }
        }
        Ok(gauge_fixed)
    }

    /// Optimizes the graph in place.
    pub fn optimize(&mut self, graph: &mut Graph) -> Result<Summary, OptimizeError> {
        let start = Instant::now();
        let (mut system, gauge_fixed) = self.prepare(graph)?;
        let mut summary = self.optimize_system(graph, &mut system)?;
        summary.gauge_fixed = gauge_fixed;
        summary.seconds = start.elapsed().as_secs_f64();
        Ok(summary)
    }

    /// What [`optimize`](Self::optimize) does before iterating: checks the graph, anchors its
    /// gauge (returning the vertex fixed for it, if any) and builds the [`System`]: the
    /// structure of `H` and the solver's symbolic analysis. Run several solves of the same
    /// topology on it with [`optimize_system`](Self::optimize_system) (as graduated
    /// non-convexity does, one per stage) to do that work once.
    pub fn prepare(
        &mut self,
        graph: &mut Graph,
    ) -> Result<(System, Option<AnyVertexId>), OptimizeError> {
        if graph.num_edges() == 0 {
            return Err(OptimizeError::NoEdges);
        }
        let gauge_fixed = if self.options.gauge == Gauge::Free {
            None
        } else {
            self.anchor(graph)?
        };
        let solver = self
            .solver
            .take()
            .unwrap_or_else(|| self.options.solver.build_with(self.options.precision));
        Ok((System::new(graph, solver)?, gauge_fixed))
    }

    /// Iterates from the graph's current estimate on a system from [`prepare`](Self::prepare)
    /// for the same graph (edge weights and kernels may have changed since, the topology must
    /// not). Phase times in the summary are the system's, accumulated since it was built.
    ///
    /// # Panics
    /// If the graph's topology changed since the system was built.
    pub fn optimize_system(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
    ) -> Result<Summary, OptimizeError> {
        let start = Instant::now();
        assert!(
            system.structure().is_current(graph),
            "the graph's topology changed since its system was built"
        );
        let solver_name = system.solver().name().to_string();
        let mut chi2 = system.build(graph);
        let initial_robust_chi2 = chi2;
        let robust = graph.has_robust_kernels() || graph.has_edge_weights();
        let initial_chi2 = if robust { graph.plain_chi2() } else { chi2 };
        if !chi2.is_finite() {
            return Err(OptimizeError::NonFiniteInitial(chi2));
        }
        let mut per_iteration = Vec::new();
        let mut stop_reason = StopReason::MaxIterations;
        let mut it = 0;
        while it < self.options.max_iterations {
            // A NaN or infinite gradient at a finite chi2 (a Jacobian that is not finite at
            // the current estimate): no step can be computed from it. Checked first, as
            // `inf_norm` would read NaN as zero and report a small gradient.
            if !system.gradient().iter().all(|g| g.is_finite()) {
                stop_reason = StopReason::NumericalFailure;
                break;
            }
            if inf_norm(system.gradient()) < self.options.gradient_tolerance {
                stop_reason = StopReason::SmallGradient;
                break;
            }
            let t = Instant::now();
            let out = self.algorithm.iterate(graph, system, chi2)?;
            it += 1;
            let prev = chi2;
            chi2 = out.chi2;
            let stats = IterationStats {
                iteration: it,
                chi2,
                lambda: out.lambda,
                seconds: t.elapsed().as_secs_f64(),
                accepted: out.accepted,
                trials: out.trials,
            };
            if let Some(f) = self.observer.as_mut() {
                f(&stats);
            }
            per_iteration.push(stats);
            if let Some(stop) = out.stop {
                stop_reason = stop;
                break;
            }
            if out.accepted {
                if prev > 0.0 && ((prev - chi2) / prev).abs() < self.options.relative_tolerance {
                    stop_reason = StopReason::Converged;
                    break;
                }
                if chi2 == 0.0 {
                    stop_reason = StopReason::Converged;
                    break;
                }
                if out.step_norm < self.options.step_tolerance {
                    stop_reason = StopReason::SmallStep;
                    break;
                }
            }
            if it < self.options.max_iterations {
                let t = Instant::now();
                chi2 = system.build(graph);
                let predicted_converged = self.options.predicted_stop
                    && out.accepted
                    && chi2 < prev
                    && prev - chi2 < PREDICTED_STOP_BELOW * prev
                    && self.algorithm.last_factor_undamped()
                    && system
                        .predicted_decrease()
                        .is_some_and(|d| d < self.options.relative_tolerance * chi2);
                // Building is part of the next iteration's time.
                if let Some(last) = per_iteration.last_mut() {
                    last.seconds += t.elapsed().as_secs_f64();
                }
                if predicted_converged {
                    stop_reason = StopReason::Converged;
                    break;
                }
            }
        }
        chi2 = self.algorithm.finish(graph, chi2);
        let times = system.times;
        let solver_details = system.solver().details();
        Ok(Summary {
            initial_chi2,
            final_chi2: if robust { graph.plain_chi2() } else { chi2 },
            initial_robust_chi2,
            final_robust_chi2: chi2,
            iterations: it,
            stop_reason,
            seconds: start.elapsed().as_secs_f64(),
            per_iteration,
            times,
            gauge_fixed: None,
            unknowns: system.dim(),
            solver: solver_name,
            algorithm: self.algorithm.name().to_string(),
            solver_details,
        })
    }
}
