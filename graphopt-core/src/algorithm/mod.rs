//! Step policies: Gauss-Newton, Levenberg-Marquardt and Powell's dogleg.
//!
//! Each minimizes `χ²(x) = Σ_k e_k(x)ᵀ Ω_k e_k(x)` by repeatedly linearizing it at the current
//! estimate, `χ²(x ⊞ Δx) ≈ χ² + 2 bᵀΔx + Δxᵀ H Δx`, and choosing a step from that model. They
//! talk only to a [`System`] (build, damp, solve, apply) and the graph's estimates.

mod dogleg;
mod gauss_newton;
mod levenberg;

pub use dogleg::Dogleg;
pub use gauss_newton::GaussNewton;
pub use levenberg::{Damping, LevenbergMarquardt, LmSchedule};

use crate::error::OptimizeError;
use crate::graph::Graph;
use crate::system::System;

/// What one iteration did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// chi2 after the iteration (at the accepted estimate).
    pub chi2: f64,
    /// Damping (LM) or trust-region radius (dogleg) after the iteration; 0 for GN.
    pub lambda: f64,
    /// Whether the estimate changed.
    pub accepted: bool,
    /// Infinity norm of the accepted step (0 if none).
    pub step_norm: f64,
    /// Inner trials (damped solves) used.
    pub trials: usize,
    /// Set when the algorithm cannot make progress any more.
    pub stop: Option<crate::StopReason>,
}

/// A step policy.
pub trait Algorithm: Send {
    /// Short name ("gn", "lm", "dogleg").
    fn name(&self) -> &str;
    /// One iteration from the current estimate, whose system has just been built with
    /// chi2 `chi2`. On return the graph holds the accepted estimate.
    fn iterate(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
        chi2: f64,
    ) -> Result<StepOutcome, OptimizeError>;
    /// Called once when the optimization stops, with the objective at the graph's estimate;
    /// returns the objective at the estimate it leaves (a policy that accepted non-monotonic
    /// steps restores the best one it saw). The default leaves the estimate as it is.
    fn finish(&mut self, graph: &mut Graph, chi2: f64) -> f64 {
        let _ = graph;
        chi2
    }
    /// Whether the solver's factorization, after the last accepted step, is of the undamped
    /// `H` at the estimate before that step (an undamped step, kept outright). The optimizer
    /// then estimates the next Gauss-Newton step's decrease with it, a solve instead of a
    /// factorization ([`Options::predicted_stop`](crate::Options::predicted_stop)). The
    /// default, `false`, never allows that.
    fn last_factor_undamped(&self) -> bool {
        false
    }
}

/// The built-in algorithms, by name (what the CLI's `--algorithm` takes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlgorithmKind {
    /// Gauss-Newton.
    GaussNewton,
    /// Levenberg-Marquardt.
    LevenbergMarquardt,
    /// Powell's dogleg.
    Dogleg,
}

impl AlgorithmKind {
    /// A new algorithm of this kind with default settings.
    pub fn build(self) -> Box<dyn Algorithm> {
        self.build_with(LmSchedule::default())
    }

    /// A new algorithm of this kind; Levenberg-Marquardt follows `schedule`.
    pub fn build_with(self, schedule: LmSchedule) -> Box<dyn Algorithm> {
        match self {
            Self::GaussNewton => Box::new(GaussNewton::default()),
            Self::LevenbergMarquardt => Box::new(LevenbergMarquardt::with_schedule(schedule)),
            Self::Dogleg => Box::new(Dogleg::default()),
        }
    }
}

impl std::str::FromStr for AlgorithmKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "gn" | "gauss-newton" => Ok(Self::GaussNewton),
            "lm" | "levenberg" | "levenberg-marquardt" => Ok(Self::LevenbergMarquardt),
            "dogleg" | "dl" => Ok(Self::Dogleg),
            other => Err(format!(
                "unknown algorithm '{other}': expected gn, lm or dogleg"
            )),
        }
    }
}

pub(crate) fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
