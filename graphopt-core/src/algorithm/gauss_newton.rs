//! Gauss-Newton: solve `H Δx = −b` and take the full step.

use super::{inf_norm, Algorithm, StepOutcome};
use crate::error::{OptimizeError, SolverError};
use crate::graph::Graph;
use crate::system::System;
use crate::StopReason;

/// Gauss-Newton. Fast near the optimum, no safeguard far from it: a singular or indefinite `H`
/// is an error (usually an unfixed gauge), and a step to a non-finite chi2 is undone.
#[derive(Default)]
pub struct GaussNewton {
    dx: Vec<f64>,
}

impl Algorithm for GaussNewton {
    fn name(&self) -> &str {
        "gn"
    }
    /// Every step factors the undamped `H` (a failed one ends the optimization).
    fn last_factor_undamped(&self) -> bool {
        true
    }
    fn iterate(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
        chi2: f64,
    ) -> Result<StepOutcome, OptimizeError> {
        self.dx.resize(system.dim(), 0.0);
        system.restore_diagonal();
        match system.solve(&mut self.dx) {
            Ok(()) => {}
            Err(e @ (SolverError::NotPositiveDefinite { .. } | SolverError::NonFinite)) => {
                return Err(OptimizeError::Singular { source: e })
            }
            Err(e) => return Err(OptimizeError::Solver(e)),
        }
        let saved = graph.snapshot();
        system.apply(graph, &self.dx);
        let new_chi2 = graph.chi2();
        if !new_chi2.is_finite() {
            graph.restore(&saved);
            return Ok(StepOutcome {
                chi2,
                lambda: 0.0,
                accepted: false,
                step_norm: 0.0,
                trials: 1,
                stop: Some(StopReason::NumericalFailure),
            });
        }
        Ok(StepOutcome {
            chi2: new_chi2,
            lambda: 0.0,
            accepted: true,
            step_norm: inf_norm(&self.dx),
            trials: 1,
            stop: None,
        })
    }
}
