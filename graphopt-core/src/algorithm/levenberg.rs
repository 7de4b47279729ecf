//! Levenberg-Marquardt: damped Gauss-Newton steps under a damping schedule.
//!
//! Solve `(H + λD) Δx = −b` (`D = I`, or Marquardt's `D = clamp(diag(H))`). The gain ratio
//! `ρ = (χ²(x) − χ²(x ⊞ Δx)) / (λ ΔxᵀDΔx − bᵀΔx)` compares the actual to the predicted decrease
//! (both without the ½ of the model; `bᵀΔx < 0`). A step with `ρ` above the schedule's
//! acceptance threshold is kept, else the estimate is restored and `λ` raised. A factorization
//! failure (non-positive pivot) is a rejected step, never a panic.
//!
//! The [`LmSchedule`]s, measured against each other in the README's table:
//! - **Nielsen** (g2o; Ceres' trust-region radius update is the same rule on `μ = 1/λ`):
//!   accepted: `λ ← λ · max(1/3, 1 − (2ρ − 1)³)` (capped at `2/3`); rejected: `λ ← λν, ν ← 2ν`.
//! - **Ceres**: Nielsen's rule from `λ₀ = 10⁻⁴` (initial radius `10⁴`), steps accepted when
//!   `ρ > 10⁻³`, optionally *non-monotonic* (Ceres' `use_nonmonotonic_steps`): `ρ` is also
//!   measured against a reference cost up to 5 steps old, so a step may raise chi2 a little;
//!   the best estimate seen is restored at the end.
//! - **GTSAM**: `λ₀ = 10⁻⁵`, accepted: `λ ← λ/10`, rejected: `λ ← 10λ`.
//! - **Undamped first**: each iteration first tries the Gauss-Newton step (`λ = 0`) while the
//!   damped steps agree well with their model; a poor or failed undamped trial falls back to
//!   Nielsen's damped trials at the kept `λ`, and undamped trials resume after an accepted damped
//!   step with `ρ > 3/4`.
//! - **Gauss-Newton first** (the default): undamped first, as above, and with a *watchdog*
//!   (Chamberlain et al., 1982): an undamped step that raises chi2 by at most half is taken
//!   tentatively, the estimate before it kept; the next undamped step must then end below that
//!   estimate's chi2, else it is restored (and the system rebuilt there) and damped steps take
//!   over. From rotation-first starts the first Gauss-Newton step often rises a little before
//!   the second lands at the optimum (parking-garage: 1.410 → 1.558 → 1.2387), which a
//!   monotone policy refuses and then creeps towards in tiny damped steps. A singular undamped
//!   system (a free gauge, as in bundle adjustment) switches the undamped trials off for good,
//!   and a graph that nothing anchors (no fixed vertex, no prior) never tries one;
//!   each other failure doubles the number of well-modelled (`ρ > 3/4`) damped steps awaited
//!   before the next undamped trial, so a problem where Gauss-Newton fails (Intel from its
//!   odometry) costs few wasted solves.

use super::{dot, inf_norm, Algorithm, StepOutcome};
use crate::error::OptimizeError;
use crate::graph::{Graph, Snapshot};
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

/// How `λ` moves between iterations (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LmSchedule {
    /// Nielsen's gain-ratio rule from `λ₀ = τ`, any decrease accepted (g2o's).
    Nielsen,
    /// Ceres' Levenberg-Marquardt trust-region strategy (Nielsen's rule on the radius,
    /// `λ₀ = 10⁻⁴`, `ρ > 10⁻³`), with or without non-monotonic steps.
    Ceres {
        /// Ceres' `use_nonmonotonic_steps` (at most 5 consecutive).
        nonmonotonic: bool,
    },
    /// GTSAM's: `λ₀ = 10⁻⁵`, divided by 10 on success, multiplied by 10 on failure.
    Gtsam,
    /// An undamped (Gauss-Newton) trial first while the model is trusted, then Nielsen's rule.
    UndampedFirst,
    /// Undamped first with a watchdog allowing one rising Gauss-Newton step (the default).
    #[default]
    GaussNewtonFirst,
}

impl LmSchedule {
    /// The name the CLI takes.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Nielsen => "nielsen",
            Self::Ceres {
                nonmonotonic: false,
            } => "ceres",
            Self::Ceres { nonmonotonic: true } => "ceres-nonmonotonic",
            Self::Gtsam => "gtsam",
            Self::UndampedFirst => "undamped-first",
            Self::GaussNewtonFirst => "gn-first",
        }
    }
}

impl std::fmt::Display for LmSchedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for LmSchedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "nielsen" => Ok(Self::Nielsen),
            "ceres" => Ok(Self::Ceres {
                nonmonotonic: false,
            }),
            "ceres-nonmonotonic" | "nonmonotonic" => Ok(Self::Ceres { nonmonotonic: true }),
            "gtsam" => Ok(Self::Gtsam),
            "undamped-first" | "undamped" => Ok(Self::UndampedFirst),
            "gn-first" => Ok(Self::GaussNewtonFirst),
            other => Err(format!(
                "unknown LM schedule '{other}': expected gn-first, undamped-first, nielsen, ceres, ceres-nonmonotonic or gtsam"
            )),
        }
    }
}

/// Ceres' bookkeeping for non-monotonic steps (`TrustRegionStepEvaluator`).
struct Nonmonotonic {
    reference_cost: f64,
    candidate_cost: f64,
    minimum_cost: f64,
    accumulated_reference: f64,
    accumulated_candidate: f64,
    consecutive: usize,
    best: Option<Snapshot>,
}

impl Nonmonotonic {
    const MAX_CONSECUTIVE: usize = 5;

    fn new(cost: f64) -> Self {
        Self {
            reference_cost: cost,
            candidate_cost: cost,
            minimum_cost: cost,
            accumulated_reference: 0.0,
            accumulated_candidate: 0.0,
            consecutive: 0,
            best: None,
        }
    }

    /// The step's quality against the reference cost: `(ref − new) / (model decrease since)`.
    fn historical_ratio(&self, new_cost: f64, predicted: f64) -> f64 {
        (self.reference_cost - new_cost) / (self.accumulated_reference + predicted)
    }

    /// Bookkeeping of an accepted step from the estimate `before` to one of cost `cost`.
    fn accepted(&mut self, before: Snapshot, cost: f64, predicted: f64) {
        self.accumulated_candidate += predicted;
        self.accumulated_reference += predicted;
        if cost < self.minimum_cost {
            self.minimum_cost = cost;
            self.consecutive = 0;
            self.candidate_cost = cost;
            self.accumulated_candidate = 0.0;
            self.best = None;
        } else {
            // `best` is empty exactly when the estimate before this step was the minimum.
            if self.best.is_none() {
                self.best = Some(before);
            }
            self.consecutive += 1;
            if cost > self.candidate_cost {
                self.candidate_cost = cost;
                self.accumulated_candidate = 0.0;
            }
        }
        if self.consecutive == Self::MAX_CONSECUTIVE {
            self.reference_cost = self.candidate_cost;
            self.accumulated_reference = self.accumulated_candidate;
        }
    }
}

/// Levenberg-Marquardt.
pub struct LevenbergMarquardt {
    /// How the damping enters the system.
    pub damping: Damping,
    /// How `λ` moves between iterations.
    pub schedule: LmSchedule,
    /// Initial damping relative to the largest diagonal entry of `H` (g2o: `1e-5`); the Ceres
    /// and GTSAM schedules use their own.
    pub tau: f64,
    /// Damped solves tried per iteration before giving up (g2o: 10).
    pub max_trials: usize,
    /// A damping this large means no step can be found.
    pub max_lambda: f64,
    lambda: Option<f64>,
    nu: f64,
    undamped: bool,
    undamped_backoff: usize,
    undamped_wait: usize,
    singular: bool,
    watchdog: Option<(Snapshot, f64)>,
    nonmonotonic: Option<Nonmonotonic>,
    /// Whether the last iteration accepted an undamped step with no watchdog pending: the
    /// solver then holds the factor of the undamped `H` (see
    /// [`Algorithm::last_factor_undamped`]).
    last_undamped: bool,
    dx: Vec<f64>,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self::with_schedule(LmSchedule::default())
    }
}

impl LevenbergMarquardt {
    /// Scaled damping under the given schedule.
    pub fn with_schedule(schedule: LmSchedule) -> Self {
        Self {
            damping: Damping::Diagonal,
            schedule,
            tau: 1e-5,
            max_trials: 10,
            max_lambda: 1e32,
            lambda: None,
            nu: 2.0,
            undamped: true,
            undamped_backoff: 0,
            undamped_wait: 0,
            singular: false,
            watchdog: None,
            nonmonotonic: None,
            last_undamped: false,
            dx: Vec::new(),
        }
    }

    /// How much a tentative undamped step may raise chi2 (a fraction of it), under
    /// [`LmSchedule::GaussNewtonFirst`].
    pub const WATCHDOG_RISE: f64 = 0.5;

    /// The current damping, once the first iteration has set it.
    pub fn lambda(&self) -> Option<f64> {
        self.lambda
    }

    fn initial_lambda(&self, system: &System) -> f64 {
        let tau = match self.schedule {
            LmSchedule::Ceres { .. } => 1e-4,
            LmSchedule::Gtsam => 1e-5,
            LmSchedule::Nielsen | LmSchedule::UndampedFirst | LmSchedule::GaussNewtonFirst => {
                self.tau
            }
        };
        match self.damping {
            Damping::Identity => {
                let m = system.max_diagonal();
                tau * if m > 0.0 { m } else { 1.0 }
            }
            Damping::Diagonal => tau,
        }
    }

    fn min_ratio(&self) -> f64 {
        match self.schedule {
            LmSchedule::Ceres { .. } => 1e-3,
            _ => 0.0,
        }
    }

    /// `λ` after an accepted step of gain ratio `rho`.
    fn decreased(&self, lambda: f64, rho: f64) -> f64 {
        match self.schedule {
            LmSchedule::Gtsam => lambda / 10.0,
            _ => {
                let alpha = (1.0 - (2.0 * rho - 1.0).powi(3)).min(2.0 / 3.0);
                lambda * alpha.max(1.0 / 3.0)
            }
        }
    }

    /// `λ` after a rejected step (updates `ν`).
    fn increased(&mut self, lambda: f64) -> f64 {
        match self.schedule {
            LmSchedule::Gtsam => lambda * 10.0,
            _ => {
                let l = lambda * self.nu;
                self.nu *= 2.0;
                l
            }
        }
    }

    /// One solve at damping `lambda` (0: undamped), applied to the graph; returns the new
    /// chi2 and the predicted decrease, or `None` if the system could not be solved.
    fn trial(&mut self, graph: &mut Graph, system: &mut System, lambda: f64) -> Option<(f64, f64)> {
        if lambda > 0.0 {
            match self.damping {
                Damping::Identity => system.set_lambda(lambda),
                Damping::Diagonal => system.set_scaled_lambda(lambda),
            }
        }
        let solved = system.solve(&mut self.dx);
        system.restore_diagonal();
        solved.ok()?;
        system.apply(graph, &self.dx);
        let new_chi2 = graph.chi2();
        let damped = if lambda > 0.0 {
            match self.damping {
                Damping::Identity => dot(&self.dx, &self.dx),
                Damping::Diagonal => system.scaled_norm_squared(&self.dx),
            }
        } else {
            0.0
        };
        let predicted = lambda * damped - dot(&self.dx, system.gradient());
        Some((new_chi2, predicted))
    }

    fn accept(&mut self, chi2: f64, lambda: f64, trials: usize) -> StepOutcome {
        StepOutcome {
            chi2,
            lambda,
            accepted: true,
            step_norm: inf_norm(&self.dx),
            trials,
            stop: None,
        }
    }
}

impl Algorithm for LevenbergMarquardt {
    fn name(&self) -> &str {
        "lm"
    }
    fn last_factor_undamped(&self) -> bool {
        self.last_undamped
    }
    fn iterate(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
        chi2: f64,
    ) -> Result<StepOutcome, OptimizeError> {
        self.dx.resize(system.dim(), 0.0);
        self.last_undamped = false;
        let mut lambda = match self.lambda {
            Some(l) => l,
            None => self.initial_lambda(system),
        };
        if let (LmSchedule::Ceres { nonmonotonic: true }, None) =
            (self.schedule, &self.nonmonotonic)
        {
            self.nonmonotonic = Some(Nonmonotonic::new(chi2));
        }
        let saved = graph.snapshot();
        let mut trials = 0;
        let undamped_first = matches!(
            self.schedule,
            LmSchedule::UndampedFirst | LmSchedule::GaussNewtonFirst
        );
        let mut chi2 = chi2;
        let mut saved = saved;
        if undamped_first && self.lambda.is_none() && !crate::gauge::is_anchored(graph) {
            // Nothing holds the graph in place (a free gauge): relative measurements leave
            // `H` singular, so the undamped trial would only fail its factorization.
            self.singular = true;
        }
        if undamped_first && self.undamped && !self.singular {
            trials += 1;
            let result = self.trial(graph, system, 0.0);
            if result.is_none() {
                self.singular = true;
            }
            match self.watchdog.take() {
                Some((before, watch_chi2)) => {
                    if let Some((new_chi2, _)) = result {
                        if new_chi2.is_finite() && new_chi2 < watch_chi2 {
                            self.undamped_backoff = 0;
                            self.lambda = Some(lambda);
                            self.last_undamped = true;
                            return Ok(self.accept(new_chi2, lambda, trials));
                        }
                    }
                    // The tentative step did not pay off: back to the estimate before it.
                    graph.restore(&before);
                    chi2 = system.build(graph);
                    saved = before;
                }
                None => {
                    if let Some((new_chi2, predicted)) = result {
                        let rho = (chi2 - new_chi2) / predicted;
                        if new_chi2.is_finite() && predicted > 0.0 {
                            let threshold = if self.schedule == LmSchedule::UndampedFirst {
                                0.25
                            } else {
                                0.0
                            };
                            if rho > threshold {
                                self.undamped_backoff = 0;
                                self.lambda = Some(lambda);
                                self.last_undamped = true;
                                return Ok(self.accept(new_chi2, lambda, trials));
                            }
                            if self.schedule == LmSchedule::GaussNewtonFirst
                                && new_chi2 <= chi2 * (1.0 + Self::WATCHDOG_RISE)
                            {
                                self.watchdog = Some((saved, chi2));
                                self.lambda = Some(lambda);
                                return Ok(self.accept(new_chi2, lambda, trials));
                            }
                        }
                        graph.restore(&saved);
                    }
                }
            }
            // Each failure doubles the number of good damped steps before the next trial.
            self.undamped = false;
            self.undamped_backoff = (2 * self.undamped_backoff).max(1);
            self.undamped_wait = self.undamped_backoff;
        }
        while trials < self.max_trials {
            trials += 1;
            if let Some((new_chi2, predicted)) = self.trial(graph, system, lambda) {
                let mut rho = (chi2 - new_chi2) / predicted;
                if let Some(nm) = &self.nonmonotonic {
                    rho = rho.max(nm.historical_ratio(new_chi2, predicted));
                }
                if new_chi2.is_finite() && rho > self.min_ratio() && predicted > 0.0 {
                    if let Some(nm) = self.nonmonotonic.as_mut() {
                        nm.accepted(saved, new_chi2, predicted);
                    }
                    lambda = self.decreased(lambda, rho);
                    self.nu = 2.0;
                    if rho > 0.75 && !self.undamped {
                        self.undamped_wait = self.undamped_wait.saturating_sub(1);
                        self.undamped = self.undamped_wait == 0;
                    }
                    self.lambda = Some(lambda);
                    return Ok(self.accept(new_chi2, lambda, trials));
                }
                graph.restore(&saved);
            }
            lambda = self.increased(lambda);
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

    fn finish(&mut self, graph: &mut Graph, chi2: f64) -> f64 {
        if let Some((before, watch_chi2)) = self.watchdog.take() {
            if watch_chi2 < chi2 {
                graph.restore(&before);
                return watch_chi2;
            }
        }
        match self.nonmonotonic.take() {
            Some(Nonmonotonic {
                best: Some(best),
                minimum_cost,
                ..
            }) if minimum_cost < chi2 => {
                graph.restore(&best);
                minimum_cost
            }
            _ => chi2,
        }
    }
}
