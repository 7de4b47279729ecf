//! Levenberg-Marquardt with Nielsen's damping update, as g2o's `OptimizationAlgorithmLevenberg`.
//!
//! Solve `(H + λI) Δx = −b`. The gain ratio `ρ = (χ²(x) − χ²(x ⊞ Δx)) / (Δxᵀ(λΔx − b))`
//! compares the actual to the predicted decrease. If `ρ > 0` the step is accepted and
//! `λ ← λ · max(1/3, 1 − (2ρ − 1)³)`; otherwise the estimate is restored and `λ ← λν, ν ← 2ν`.
//! A factorization failure (non-positive pivot) is a rejected step, never a panic.
//! The initial `λ` is `τ · max diag(H)`.

use super::{dot, inf_norm, Algorithm, StepOutcome};
use crate::error::OptimizeError;
use crate::graph::Graph;
use crate::system::System;
use crate::StopReason;

/// How the damping enters the system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Damping {
    /// `H + λI`, as g2o. `λ₀ = τ · max diag(H)`.
    Identity,
    /// `H + λ·diag(H)` (Marquardt's scaling, as Ceres), which makes the step invariant to the
    /// scale of each unknown. `λ` is then relative: `λ₀ = τ · max diag(H) / max diag(H) = τ`
    /// applied through each entry's own diagonal, i.e. the largest entry is damped by
    /// `τ · max diag(H)` exactly as with [`Damping::Identity`].
    Diagonal,
}

/// Levenberg-Marquardt.
pub struct LevenbergMarquardt {
    /// How the damping enters the system.
    pub damping: Damping,
    /// Initial damping relative to the largest diagonal entry of `H` (g2o: `1e-5`).
    pub tau: f64,
    /// Damped solves tried per iteration before giving up (g2o: 10).
    pub max_trials: usize,
    /// A damping this large means no step can be found.
    pub max_lambda: f64,
    lambda: Option<f64>,
    nu: f64,
    dx: Vec<f64>,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self {
            damping: Damping::Diagonal,
            tau: 1e-5,
            max_trials: 10,
            max_lambda: 1e32,
            lambda: None,
            nu: 2.0,
            dx: Vec::new(),
        }
    }
}

impl LevenbergMarquardt {
    /// The current damping, once the first iteration has set it.
    pub fn lambda(&self) -> Option<f64> {
        self.lambda
    }
}

impl Algorithm for LevenbergMarquardt {
    fn name(&self) -> &str {
        "lm"
    }
    fn iterate(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
        chi2: f64,
    ) -> Result<StepOutcome, OptimizeError> {
        self.dx.resize(system.dim(), 0.0);
        let mut lambda = match (self.lambda, self.damping) {
            (Some(l), _) => l,
            (None, Damping::Identity) => {
                let m = system.max_diagonal();
                self.tau * if m > 0.0 { m } else { 1.0 }
            }
            (None, Damping::Diagonal) => self.tau,
        };
        let saved = graph.snapshot();
        let mut trials = 0;
        while trials < self.max_trials {
            trials += 1;
            match self.damping {
                Damping::Identity => system.set_lambda(lambda),
                Damping::Diagonal => system.set_scaled_lambda(lambda),
            }
            let solved = system.solve(&mut self.dx);
            system.restore_diagonal();
            if solved.is_ok() {
                system.apply(graph, &self.dx);
                let new_chi2 = graph.chi2();
                let damped = match self.damping {
                    Damping::Identity => dot(&self.dx, &self.dx),
                    Damping::Diagonal => system.scaled_norm_squared(&self.dx),
                };
                let predicted = lambda * damped - dot(&self.dx, system.gradient());
                let rho = (chi2 - new_chi2) / predicted;
                if new_chi2.is_finite() && rho > 0.0 && predicted > 0.0 {
                    let alpha = (1.0 - (2.0 * rho - 1.0).powi(3)).min(2.0 / 3.0);
                    lambda *= alpha.max(1.0 / 3.0);
                    self.nu = 2.0;
                    self.lambda = Some(lambda);
                    return Ok(StepOutcome {
                        chi2: new_chi2,
                        lambda,
                        accepted: true,
                        step_norm: inf_norm(&self.dx),
                        trials,
                        stop: None,
                    });
                }
                graph.restore(&saved);
            }
            lambda *= self.nu;
            self.nu *= 2.0;
            if lambda.is_nan() || lambda >= self.max_lambda {
                break;
            }
        }
        self.lambda = Some(lambda);
        Ok(StepOutcome {
            chi2,
            lambda,
            accepted: false,
            step_norm: 0.0,
            trials,
            stop: Some(StopReason::NoDecrease),
        })
    }
}
