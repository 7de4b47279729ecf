//! The linear system of one iteration: `H Δx = −b` with `H = Σ Jᵀ Ω J`, `b = Σ Jᵀ Ω e`.
//!
//! The [`System`] owns the values of `H` (in the fixed pattern of the [`Structure`]) and `b`,
//! applies Levenberg-Marquardt damping in place on the diagonal (`H + λI`) and undoes it, and
//! hands the values to a [`LinearSolver`]. The symbolic analysis is done once per topology.

use std::time::Instant;

use crate::error::{OptimizeError, SolverError};
use crate::family::Accumulator;
use crate::graph::Graph;
use crate::solver::LinearSolver;
use crate::structure::Structure;
use crate::AnyVertexId;

/// Lower clamp of a diagonal entry used as a damping scale (as Ceres).
pub const MIN_SCALED_DIAGONAL: f64 = 1e-6;
/// Upper clamp of a diagonal entry used as a damping scale (as Ceres).
pub const MAX_SCALED_DIAGONAL: f64 = 1e32;

/// Relative residual to which [`System::predicted_decrease`] refines its solve: `bᵀx` is then
/// within about this fraction of `bᵀH̃⁻¹b` (the error of `x` enters it only through the
/// residual), and the stopping rule's threshold is a tolerance, not a digit.
pub const PREDICTED_DECREASE_TOLERANCE: f64 = 1e-3;

/// Accumulated wall time of each phase, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Linearizing every edge and accumulating `H` and `b`.
    pub linearize: f64,
    /// Numeric factorization (or preconditioner set-up).
    pub factor: f64,
    /// Triangular solves (or iterations of an iterative solver).
    pub solve: f64,
    /// Structure, ordering and symbolic analysis (once per topology).
    pub analyze: f64,
}

/// The normal equations of a graph at its current estimate.
pub struct System {
    structure: Structure,
    h: Vec<f64>,
    b: Vec<f64>,
    diag: Vec<usize>,
    diag_backup: Vec<f64>,
    solver: Box<dyn LinearSolver>,
    /// Phase timings since the system was created.
    pub times: PhaseTimes,
    /// Use several threads for linearization (the result does not depend on it).
    pub parallel: bool,
}

impl System {
    /// Builds the structure of `H` for `graph` and analyzes its pattern with `solver`.
    pub fn new(graph: &Graph, mut solver: Box<dyn LinearSolver>) -> Result<Self, OptimizeError> {
        let t = Instant::now();
        let structure = Structure::build_with(graph, solver.reads_scalar_rows())?;
        solver
            .analyze(&structure.pattern)
            .map_err(OptimizeError::Solver)?;
        let p = &structure.pattern;
        let diag: Vec<usize> = (0..p.dim()).map(|j| p.diag_index(j)).collect();
        Ok(Self {
            h: vec![0.0; p.nnz()],
            b: vec![0.0; p.dim()],
            diag_backup: vec![0.0; diag.len()],
            diag,
            structure,
            solver,
            times: PhaseTimes {
                analyze: t.elapsed().as_secs_f64(),
                ..Default::default()
            },
            parallel: rayon::current_num_threads() > 1,
        })
    }

    /// The structure of `H`.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// Number of scalar unknowns.
    pub fn dim(&self) -> usize {
        self.b.len()
    }

    /// Values of `H` (upper triangle, in pattern order), including any damping.
    pub fn hessian_values(&self) -> &[f64] {
        &self.h
    }

    /// The gradient `b = Σ Jᵀ Ω e` (half the gradient of chi2).
    pub fn gradient(&self) -> &[f64] {
        &self.b
    }

    /// The linear solver.
    pub fn solver(&self) -> &dyn LinearSolver {
        self.solver.as_ref()
    }

    /// Linearizes every edge at the current estimate and fills `H` and `b`; returns chi2.
    pub fn build(&mut self, graph: &mut Graph) -> f64 {
        let t = self.clear();
        let mut acc = Accumulator {
            col_ptr: &self.structure.pattern.col_ptr,
            h: &mut self.h,
            b: &mut self.b,
        };
        let stores = &graph.stores;
        let mut chi2 = 0.0;
        for (fam, layout) in graph.families.iter_mut().zip(&self.structure.layouts) {
            chi2 += fam.linearize(stores, layout, &mut acc, self.parallel);
        }
        self.finish_build(t);
        chi2
    }

    /// As [`build`](Self::build), sequentially and without mutable access to the graph (edges
    /// keep no linearization cache): what [`marginals`](crate::marginals) uses at an estimate.
    pub fn build_shared(&mut self, graph: &Graph) -> f64 {
        let t = self.clear();
        let mut acc = Accumulator {
            col_ptr: &self.structure.pattern.col_ptr,
            h: &mut self.h,
            b: &mut self.b,
        };
        let mut chi2 = 0.0;
        for (fam, layout) in graph.families.iter().zip(&self.structure.layouts) {
            chi2 += fam.linearize_shared(&graph.stores, layout, &mut acc);
        }
        self.finish_build(t);
        chi2
    }

    /// Zeroes `H` and `b` before a build; returns when it started.
    fn clear(&mut self) -> Instant {
        self.h.iter_mut().for_each(|v| *v = 0.0);
        self.b.iter_mut().for_each(|v| *v = 0.0);
        Instant::now()
    }

    /// Keeps the undamped diagonal and the build's time.
    fn finish_build(&mut self, started: Instant) {
        for (k, &d) in self.diag.iter().enumerate() {
            self.diag_backup[k] = self.h[d];
        }
        self.times.linearize += started.elapsed().as_secs_f64();
    }

    /// Largest diagonal entry of the undamped `H`.
    pub fn max_diagonal(&self) -> f64 {
        self.diag_backup.iter().fold(0.0, |m, &v| m.max(v))
    }

    /// Sets the diagonal to `diag(H) + λ` (Levenberg's damping), in place.
    pub fn set_lambda(&mut self, lambda: f64) {
        for (k, &d) in self.diag.iter().enumerate() {
            self.h[d] = self.diag_backup[k] + lambda;
        }
    }

    /// Sets the diagonal to `diag(H) + μ·clamp(diag(H))` (Marquardt's scaled damping), in
    /// place. The clamp to `[1e-6, 1e32]` keeps a zero or huge diagonal entry damped sanely.
    pub fn set_scaled_lambda(&mut self, mu: f64) {
        for (k, &d) in self.diag.iter().enumerate() {
            let v = self.diag_backup[k];
            self.h[d] = v + mu * v.clamp(MIN_SCALED_DIAGONAL, MAX_SCALED_DIAGONAL);
        }
    }

    /// `Σ dᵢ xᵢ²` for the scaled damping `d = clamp(diag(H))`: the damping's share of the
    /// model decrease of a step `x`.
    pub fn scaled_norm_squared(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(&self.diag_backup)
            .map(|(x, v)| x * x * v.clamp(MIN_SCALED_DIAGONAL, MAX_SCALED_DIAGONAL))
            .sum()
    }

    /// Undoes [`set_lambda`](Self::set_lambda) and [`set_scaled_lambda`](Self::set_scaled_lambda).
    pub fn restore_diagonal(&mut self) {
        self.set_lambda(0.0);
    }

    /// Factors the current `H` and solves `H Δx = −b` into `dx`.
    pub fn solve(&mut self, dx: &mut [f64]) -> Result<(), SolverError> {
        self.factor()?;
        for (x, b) in dx.iter_mut().zip(&self.b) {
            *x = -b;
        }
        self.solve_factored(dx)
    }

    /// Factors the current `H` (as it is: damped if damping was set).
    pub fn factor(&mut self) -> Result<(), SolverError> {
        let t = Instant::now();
        let r = self.solver.factor(&self.structure.pattern, &self.h);
        self.times.factor += t.elapsed().as_secs_f64();
        r
    }

    /// Overwrites `rhs` with `H⁻¹ rhs` for the last [`factor`](Self::factor)ed `H`.
    pub fn solve_factored(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        let t = Instant::now();
        let r = self.solver.solve(rhs);
        self.times.solve += t.elapsed().as_secs_f64();
        r
    }

    /// `bᵀ H̃⁻¹ b`, with `b` the current gradient and `H̃` the last factored matrix: when `H̃` is
    /// the undamped `H` (or close to it, as the previous linearization's near the optimum),
    /// the decrease of chi2 the Gauss-Newton model predicts for the full step `−H⁻¹ b` (the
    /// squared Newton decrement; chi2 carries no ½). One solve, no factorization. `None` if
    /// the solve fails or nothing was factored.
    ///
    /// The solve is refined only to [`PREDICTED_DECREASE_TOLERANCE`]
    /// ([`LinearSolver::solve_to`]): the stopping rule compares the decrease with a tolerance,
    /// and the model itself (a factor of the previous linearization) is no closer.
    pub fn predicted_decrease(&mut self) -> Option<f64> {
        let mut x = self.b.clone();
        let t = Instant::now();
        let r = self.solver.solve_to(&mut x, PREDICTED_DECREASE_TOLERANCE);
        self.times.solve += t.elapsed().as_secs_f64();
        r.ok()?;
        let d: f64 = x.iter().zip(&self.b).map(|(x, b)| x * b).sum();
        d.is_finite().then_some(d)
    }

    /// `Hx` with the undamped `H`.
    pub fn hessian_times(&mut self, x: &[f64], y: &mut [f64]) {
        self.restore_diagonal();
        self.structure.pattern.sym_matvec(&self.h, x, y);
    }

    /// Applies `x ← x ⊞ Δx` to every free vertex.
    pub fn apply(&self, graph: &mut Graph, dx: &[f64]) {
        let p = &self.structure.pattern;
        for (b, &v) in self.structure.vertex_of_block.iter().enumerate() {
            graph.oplus(AnyVertexId(v), &dx[p.block_start[b]..p.block_start[b + 1]]);
        }
    }
}
