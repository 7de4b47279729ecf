//! Graduated non-convexity (GNC): outlier rejection without a kernel width to tune.
//!
//! Yang, Antonante, Tzoumas, Carlone, "Graduated Non-Convexity for Robust Spatial Perception:
//! From Non-Minimal Solvers to Global Outlier Rejection", RA-L 2020, as GTSAM's `GncOptimizer`
//! implements it. The robust objective is a truncated least squares (TLS) or Geman-McClure (GM)
//! cost on each edge's squared whitened error `s_k = e_kᵀ Ω_k e_k`,
//!
//! ```text
//! TLS: ρ(s) = min(s, c̄²)            GM: ρ(s) = c̄² s / (c̄² + s)
//! ```
//!
//! with `c̄²` the inlier threshold: the χ² quantile of the edge's error dimension at
//! [`GncOptions::inlier_probability`] (0.999): an inlier's `s` is below it with that
//! probability, so nothing is tuned to the data. GNC minimizes a surrogate `ρ_μ` that is convex
//! at the first `μ` and becomes `ρ` as `μ` moves on (TLS: `μ ↑ ∞`; GM: `μ ↓ 1`), each stage by
//! the Black-Rangarajan duality: with the weights `w_k` fixed, a weighted least-squares solve
//! `min Σ w_k s_k`; with the estimate fixed, the weights in closed form
//!
//! ```text
//! TLS, linear schedule:       w = 1 if s ≤ μ/(μ+1)·c̄²,  0 if s ≥ (μ+1)/μ·c̄²,  else √(c̄² μ(μ+1)/s) − μ
//! TLS, superlinear schedule:  w = 1 if s ≤ c̄²,  0 if s ≥ ((μ+1)/μ)²·c̄²,  else (μ+1)√(c̄²/s) − μ
//! GM:                         w = (μ c̄² / (s + μ c̄²))²
//! ```
//!
//! Schedule (paper, remark 5, and GTSAM): a first unweighted solve; then
//! `μ₀ = c̄²/(2 s_max − c̄²)` (TLS, at least 1e-6) or `μ₀ = 2 s_max / c̄²` (GM), `s_max` the
//! largest residual of an edge whose weight is to be decided; after each stage `μ ← 1.4 √μ`
//! while `μ < 1`, then `μ ← 1.4 μ` (TLS, [`GncSchedule::SuperLinear`], the default here; GTSAM's
//! default is [`GncSchedule::Linear`], `μ ← 1.4 μ`) or `μ ← max(1, μ / 1.4)` (GM), until the
//! weighted cost changes by less than 1e-5 relative, the TLS weights are all within 1e-4 of 0
//! or 1, or GM reaches `μ = 1`.
//!
//! Known inliers (a predicate over an edge's vertices; by default in the CLI the odometry,
//! edges between consecutive ids, and unary edges) keep weight 1 throughout.
//!
//! **What is reused.** Every stage runs on one [`System`](crate::System) from
//! [`Optimizer::prepare`]: the structure of `H`, the ordering and the symbolic factorization are
//! computed once; a stage only changes the per-edge weights ([`Graph::set_edge_weights`]) and
//! warm-starts from the previous stage's estimate. (GTSAM builds a new graph and optimizer per
//! stage, solves each to convergence and starts each from the initial values.) A stage's inner
//! solve stops once an iteration lowers the weighted cost by less than 10 %
//! ([`GncOptions::stage_relative_tolerance`]); once the weights are final, a solve with the
//! optimizer's own stopping rules polishes the estimate.
//!
//! **Measured** (README, `scripts/gnc-compare.py`): a 3000-pose Manhattan world from odometry
//! with 5 %, 20 %, 50 % false closures: 7 to 11 stages, 13 to 20 inner iterations in all.

use std::time::Instant;

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::OptimizeError;
use crate::graph::Graph;
use crate::optimizer::{Optimizer, Summary};
use crate::vertex::AnyVertexId;

/// Weight below which an edge counts as rejected.
pub const REJECTED_BELOW: f64 = 0.5;

/// The robust cost GNC graduates towards.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GncLoss {
    /// Truncated least squares, `min(s, c̄²)`: an edge beyond the threshold costs a constant
    /// (weights end at 0 or 1).
    #[default]
    Tls,
    /// Geman-McClure, `c̄² s / (c̄² + s)`.
    GemanMcClure,
}

impl GncLoss {
    /// The short name (`tls`, `gm`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Tls => "tls",
            Self::GemanMcClure => "gm",
        }
    }
}

impl std::str::FromStr for GncLoss {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "tls" | "truncated" | "truncated-least-squares" => Ok(Self::Tls),
            "gm" | "geman-mcclure" | "gemanmcclure" => Ok(Self::GemanMcClure),
            other => Err(format!("unknown GNC loss '{other}': expected tls or gm")),
        }
    }
}

impl std::fmt::Display for GncLoss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How `μ` moves from stage to stage (TLS; GM always divides `μ` by the step down to 1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GncSchedule {
    /// `μ ← step·μ`, with the weights of the paper's equation (14) (GTSAM's default).
    Linear,
    /// `μ ← step·√μ` while `μ < 1`, then `μ ← step·μ`, with the matching weights `w = 1` for
    /// `s ≤ c̄²`, `0` for `s ≥ ((μ+1)/μ)² c̄²`, else `(μ+1)√(c̄²/s) − μ` (Peng et al., "On the
    /// Convergence of IRLS and Its Variants in Outlier-Robust Estimation", CVPR 2023; GTSAM's
    /// `GncScheduler::SuperLinear`): far fewer stages from a small `μ₀`.
    #[default]
    SuperLinear,
}

impl GncSchedule {
    /// The TLS `μ` of the stage after one at `mu`, moved by `step` (at most 1e16).
    pub fn next_tls_mu(self, mu: f64, step: f64) -> f64 {
        match self {
            Self::SuperLinear if mu < 1.0 => mu.sqrt() * step,
            Self::Linear | Self::SuperLinear => mu * step,
        }
        .min(1e16)
    }
}

/// TLS's first `μ` (the paper's remark 5, as GTSAM): `c̄²/(2 s_max − c̄²)` from the edges whose
/// weight is to be decided, given as `(s, c̄²)` pairs (the smallest over those with
/// `2 s > c̄²`), at least 1e-6; `None` when no residual exceeds half its threshold.
///
/// ```
/// use graphopt_core::gnc::tls_initial_mu;
/// assert_eq!(tls_initial_mu([(1.0, 4.0), (6.0, 4.0)]), Some(0.5));
/// assert_eq!(tls_initial_mu([(1.0, 4.0)]), None);
/// ```
pub fn tls_initial_mu(residuals: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let m = residuals
        .into_iter()
        .filter(|&(s, c2)| 2.0 * s > c2)
        .map(|(s, c2)| c2 / (2.0 * s - c2))
        .fold(f64::INFINITY, f64::min);
    m.is_finite().then(|| m.max(1e-6))
}

/// Settings of graduated non-convexity. The defaults are the paper's and GTSAM's unless said.
#[derive(Clone, Debug, PartialEq)]
pub struct GncOptions {
    /// The robust cost.
    pub loss: GncLoss,
    /// How `μ` moves (TLS).
    pub schedule: GncSchedule,
    /// The inlier threshold of an edge is the χ² quantile of its error dimension at this
    /// probability (0.999; GTSAM's default is 0.99). At 0.99 about one genuine loop closure in
    /// a hundred whose loop is held by little else has a loop misclosure beyond the threshold,
    /// and the TLS optimum itself rejects it: on a simulated 3000-pose world with 5 % false
    /// closures, 3 genuine closures rejected with the 130 false ones (precision 0.977); at
    /// 0.999, none (see the README's table).
    pub inlier_probability: f64,
    /// An explicit threshold on `s = eᵀΩe` for every edge instead of the quantile.
    pub threshold: Option<f64>,
    /// Factor by which `μ` moves after each stage (1.4).
    pub mu_step: f64,
    /// Stages at most (100), the first unweighted solve not counted.
    pub max_stages: usize,
    /// Stop when the weighted cost `Σ w s` of a stage differs from the previous stage's by less
    /// than this fraction (1e-5).
    pub cost_tolerance: f64,
    /// TLS: stop when every weight is within this of 0 or 1 (1e-4).
    pub weight_tolerance: f64,
    /// Iterations of the inner solve of each stage at most (100, and never more than the
    /// optimizer's own limit).
    pub stage_iterations: usize,
    /// Iterations of the first, unweighted solve at most (`None`: as a stage). `Some(0)` skips
    /// it: the first weights come from the residuals of the estimate given, which is what a
    /// start that already left the false closures out wants
    /// (`graphopt_types::init::start_gnc`).
    pub initial_iterations: Option<usize>,
    /// A stage's inner solve, and the first unweighted one, stop at an iteration that lowers
    /// the weighted cost by less than this fraction (0.1; GTSAM solves each stage to its
    /// convergence, 1e-5). A stage is to follow the path of `μ`, not to converge: one moves the
    /// weights a little from the optimum of the previous weights, and 1 to 4 iterations reach
    /// that point. The first solve especially must not converge: the least-squares optimum of a
    /// graph with false closures, from an odometry start, is a distorted local minimum from which
    /// GNC can fail (a 120-pose sphere with 5 % false closures: 76 iterations to it, then 17
    /// genuine closures rejected with the 5 false ones; stopped after 3, none). The final polish
    /// uses the optimizer's own `relative_tolerance`.
    pub stage_relative_tolerance: f64,
    /// TLS: after the stages, try to re-admit the rejected edges whose residual is below
    /// `readmit_below · c̄²` (100: a whitened error within ten times the inlier radius), all
    /// at once, keeping the result only if it lowers the TLS cost (not in GTSAM; see
    /// [`Optimizer::optimize_gnc`]). 0 turns it off.
    pub readmit_below: f64,
}

impl Default for GncOptions {
    fn default() -> Self {
        Self {
            loss: GncLoss::Tls,
            schedule: GncSchedule::default(),
            inlier_probability: 0.999,
            threshold: None,
            mu_step: 1.4,
            max_stages: 100,
            cost_tolerance: 1e-5,
            weight_tolerance: 1e-4,
            stage_iterations: 100,
            initial_iterations: None,
            stage_relative_tolerance: 0.1,
            readmit_below: 100.0,
        }
    }
}

/// Why GNC stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GncStop {
    /// Every residual was below its threshold after the first solve (or no edge had its
    /// weight to decide): the least-squares solution is the answer.
    AllInliers,
    /// The weighted cost stopped changing between stages.
    CostConverged,
    /// The TLS weights are all (numerically) 0 or 1.
    WeightsConverged,
    /// GM reached `μ = 1`, the Geman-McClure cost itself.
    MuConverged,
    /// [`GncOptions::max_stages`] stages were run.
    MaxStages,
}

impl GncStop {
    /// A stable snake_case name (used in the stats JSON).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::AllInliers => "all_inliers",
            Self::CostConverged => "cost_converged",
            Self::WeightsConverged => "weights_converged",
            Self::MuConverged => "mu_converged",
            Self::MaxStages => "max_stages",
        }
    }
}

/// What a GNC run did.
#[derive(Clone, Debug)]
pub struct GncSummary {
    /// The loss graduated towards.
    pub loss: GncLoss,
    /// The whole run as one optimization: every inner iteration in `per_iteration`, phase times
    /// summed, `initial_chi2` at the start, `final_chi2` the plain chi2 of all edges (rejected
    /// ones included) and `final_robust_chi2` the weighted cost `Σ w s` at the end.
    pub summary: Summary,
    /// The final weight of each edge, in the order of [`Graph::edge_vertex_lists`]. The graph
    /// keeps them ([`Graph::set_edge_weights`]).
    pub weights: Vec<f64>,
    /// Whether each edge was a known inlier (same order).
    pub known_inlier: Vec<bool>,
    /// The inlier threshold of each edge, on `s = eᵀΩe` (same order).
    pub thresholds: Vec<f64>,
    /// GNC stages run after the first unweighted solve.
    pub stages: usize,
    /// Inner iterations of each solve: the first unweighted one, each stage, the polish, and
    /// the re-admission's solves if they were kept.
    pub stage_iterations: Vec<usize>,
    /// Edges rejected by the stages and re-admitted after them (TLS).
    pub readmitted: usize,
    /// The last `μ` used.
    pub mu: f64,
    /// Why it stopped.
    pub stop: GncStop,
}

impl GncSummary {
    /// Indices (in the order of [`Graph::edge_vertex_lists`]) of the edges whose final weight
    /// is below [`REJECTED_BELOW`].
    pub fn rejected(&self) -> Vec<usize> {
        (0..self.weights.len())
            .filter(|&k| self.weights[k] < REJECTED_BELOW)
            .collect()
    }
}

/// The χ² quantile of `dofs` degrees of freedom at probability `p` (MATLAB's `chi2inv`).
///
/// ```
/// let q = graphopt_core::gnc::chi2_quantile(0.99, 3);
/// assert!((q - 11.3449).abs() < 1e-4);
/// ```
pub fn chi2_quantile(p: f64, dofs: usize) -> f64 {
    ChiSquared::new(dofs.max(1) as f64)
        .expect("positive degrees of freedom")
        .inverse_cdf(p)
}

/// The truncated-least-squares cost GNC minimizes, `Σ_known s + Σ_other min(s, c̄²)`, of the
/// squared errors `s` ([`Graph::edge_squared_errors`]) with each edge's threshold and
/// known-inlier flag (all three in the order of [`Graph::edge_vertex_lists`]).
///
/// ```
/// let cost = graphopt_core::gnc::tls_cost(&[1.0, 50.0, 50.0], &[10.0; 3], &[false, false, true]);
/// assert_eq!(cost, 1.0 + 10.0 + 50.0);
/// ```
pub fn tls_cost(s: &[f64], thresholds: &[f64], known_inlier: &[bool]) -> f64 {
    s.iter()
        .zip(thresholds)
        .zip(known_inlier)
        .map(|((&s, &c2), &known)| if known { s } else { s.min(c2) })
        .sum()
}

/// The default known inliers of a pose graph: unary edges (priors) and edges whose first two
/// vertices have consecutive ids (odometry), as g2o's `-nonSequential` splits them. `ids[v]` is
/// the id of the vertex with index `v` (a g2o file's ids, `G2oGraph::file_ids`).
pub fn sequential_inliers(ids: &[i64]) -> impl Fn(&[AnyVertexId]) -> bool + '_ {
    move |vs| vs.len() < 2 || (ids[vs[0].index()] - ids[vs[1].index()]).abs() == 1
}

/// The closed-form weight of an edge with residual `s` and threshold `c2` at `mu` (the
/// linear schedule's TLS weights; see [`weight_with`] for the superlinear ones).
pub fn weight(loss: GncLoss, s: f64, c2: f64, mu: f64) -> f64 {
    weight_with(loss, GncSchedule::Linear, s, c2, mu)
}

/// The closed-form weight of an edge with residual `s` and threshold `c2` at `mu`, for the
/// TLS weights of `schedule` (GM has one form).
pub fn weight_with(loss: GncLoss, schedule: GncSchedule, s: f64, c2: f64, mu: f64) -> f64 {
    match (loss, schedule) {
        (GncLoss::Tls, GncSchedule::Linear) => {
            if s >= (mu + 1.0) / mu * c2 {
                0.0
            } else if s <= mu / (mu + 1.0) * c2 {
                1.0
            } else {
                ((c2 * mu * (mu + 1.0) / s).sqrt() - mu).clamp(0.0, 1.0)
            }
        }
        (GncLoss::Tls, GncSchedule::SuperLinear) => {
            let r = (mu + 1.0) / mu;
            if s >= r * r * c2 {
                0.0
            } else if s <= c2 {
                1.0
            } else {
                ((c2 / s).sqrt() * (mu + 1.0) - mu).clamp(0.0, 1.0)
            }
        }
        (GncLoss::GemanMcClure, _) => {
            let a = mu * c2;
            let r = a / (s + a);
            r * r
        }
    }
}

impl Optimizer {
    /// Optimizes the graph by graduated non-convexity (see [`crate::gnc`]): edges for which
    /// `known_inlier` (called with each edge's vertices) holds keep weight 1, every other edge
    /// gets the weight GNC decides. On return the graph holds the estimate and the final weights;
    /// [`GncSummary::rejected`] lists the edges rejected.
    ///
    /// Every stage runs on one system: the structure and the symbolic analysis are built once.
    /// Robust kernels already set on edges stay and are multiplied by the GNC weights (set none).
    ///
    /// **Re-admission (TLS).** GNC's continuation can reject a genuine edge whose residual is
    /// large only because the estimate does not use it: a loop closure whose loop is otherwise
    /// held by odometry alone has, at the odometry-only estimate, a residual of the loop's whole
    /// drift, and keeps it while its weight is small, so the stages never let it back in, although
    /// the TLS cost would be lower with it (at the estimate that uses it, its residual is
    /// small). So once the stages are done, the rejected edges within
    /// [`GncOptions::readmit_below`] of their threshold are put back with weight 1, the estimate
    /// re-solved and the TLS decisions (weight 1 iff `s ≤ c̄²`) iterated to a fixed point; the
    /// result is kept only if its TLS cost `Σ min(s, c̄²)` is lower, else everything is restored.
    pub fn optimize_gnc(
        &mut self,
        graph: &mut Graph,
        gnc: &GncOptions,
        mut known_inlier: impl FnMut(&[AnyVertexId]) -> bool,
    ) -> Result<GncSummary, OptimizeError> {
        let start = Instant::now();
        let known: Vec<bool> = graph
            .edge_vertex_lists()
            .map(|vs| known_inlier(&vs))
            .collect();
        let mut cache: Vec<(usize, f64)> = Vec::new();
        let thresholds: Vec<f64> = graph
            .edge_error_dims()
            .into_iter()
            .map(|d| match gnc.threshold {
                Some(t) => t,
                None => match cache.iter().find(|(k, _)| *k == d) {
                    Some(&(_, q)) => q,
                    None => {
                        let q = chi2_quantile(gnc.inlier_probability, d);
                        cache.push((d, q));
                        q
                    }
                },
            })
            .collect();
        let mut weights = vec![1.0; known.len()];
        graph.set_edge_weights(None);
        let (mut system, gauge_fixed) = self.prepare(graph)?;
        let user = (self.options.relative_tolerance, self.options.max_iterations);
        let converge = user;
        let stage = (
            gnc.stage_relative_tolerance,
            gnc.stage_iterations.clamp(1, user.1.max(1)),
        );
        let mut stage_iterations = Vec::new();
        let first = (
            gnc.stage_relative_tolerance,
            gnc.initial_iterations.unwrap_or(stage.1),
        );
        let mut total = self.solve_stage(graph, &mut system, first, user)?;
        stage_iterations.push(total.iterations);
        let initial_chi2 = total.initial_chi2;
        let initial_robust_chi2 = total.initial_robust_chi2;
        let add = |total: &mut Summary, part: Summary, its: &mut Vec<usize>| {
            its.push(part.iterations);
            total.iterations += part.iterations;
            total.per_iteration.extend(part.per_iteration);
            total.stop_reason = part.stop_reason;
            total.final_robust_chi2 = part.final_robust_chi2;
        };

        let mut s = Vec::new();
        graph.edge_squared_errors(&mut s);
        let undecided: Vec<usize> = (0..known.len()).filter(|&k| !known[k]).collect();
        let mut mu = match gnc.loss {
            GncLoss::Tls => {
                tls_initial_mu(undecided.iter().map(|&k| (s[k], thresholds[k]))).unwrap_or(-1.0)
            }
            GncLoss::GemanMcClure => undecided
                .iter()
                .map(|&k| 2.0 * s[k] / thresholds[k])
                .fold(0.0, f64::max),
        };
        let mut stop = GncStop::AllInliers;
        let mut stages = 0;
        if mu > 0.0 && !undecided.is_empty() {
            stop = GncStop::MaxStages;
            let mut prev_cost = total.final_robust_chi2;
            while stages < gnc.max_stages {
                stages += 1;
                for &k in &undecided {
                    weights[k] = weight_with(gnc.loss, gnc.schedule, s[k], thresholds[k], mu);
                }
                graph.set_edge_weights(Some(&weights));
                let part = self.solve_stage(graph, &mut system, stage, user)?;
                let cost = part.final_robust_chi2;
                add(&mut total, part, &mut stage_iterations);
                graph.edge_squared_errors(&mut s);
                if (cost - prev_cost).abs() / prev_cost.max(1e-7) < gnc.cost_tolerance {
                    stop = GncStop::CostConverged;
                    break;
                }
                if gnc.loss == GncLoss::Tls
                    && weights
                        .iter()
                        .all(|w| (w - w.round()).abs() <= gnc.weight_tolerance)
                {
                    stop = GncStop::WeightsConverged;
                    break;
                }
                if gnc.loss == GncLoss::GemanMcClure && (mu - 1.0).abs() < 1e-9 {
                    stop = GncStop::MuConverged;
                    break;
                }
                mu = match gnc.loss {
                    GncLoss::Tls => gnc.schedule.next_tls_mu(mu, gnc.mu_step),
                    GncLoss::GemanMcClure => (mu / gnc.mu_step).clamp(1.0, 1e16),
                };
                prev_cost = cost;
            }
        }
        // The weights are final: polish with the optimizer's own stopping rules.
        let part = self.solve_stage(graph, &mut system, converge, user)?;
        add(&mut total, part, &mut stage_iterations);
        let mut readmitted = 0;
        if gnc.loss == GncLoss::Tls && gnc.readmit_below > 0.0 && stages > 0 {
            graph.edge_squared_errors(&mut s);
            let tls_cost = |s: &[f64]| tls_cost(s, &thresholds, &known);
            let candidates: Vec<usize> = undecided
                .iter()
                .copied()
                .filter(|&k| {
                    weights[k] < REJECTED_BELOW && s[k] < gnc.readmit_below * thresholds[k]
                })
                .collect();
            if !candidates.is_empty() {
                let before = tls_cost(&s);
                let saved = graph.snapshot();
                let saved_weights = weights.clone();
                for &k in &candidates {
                    weights[k] = 1.0;
                }
                let mut parts = Vec::new();
                for _ in 0..5 {
                    graph.set_edge_weights(Some(&weights));
                    parts.push(self.solve_stage(graph, &mut system, stage, user)?);
                    graph.edge_squared_errors(&mut s);
                    let mut changed = false;
                    for &k in &undecided {
                        let w = if s[k] <= thresholds[k] { 1.0 } else { 0.0 };
                        changed |= w != weights[k];
                        weights[k] = w;
                    }
                    if !changed {
                        break;
                    }
                }
                graph.set_edge_weights(Some(&weights));
                parts.push(self.solve_stage(graph, &mut system, converge, user)?);
                graph.edge_squared_errors(&mut s);
                let after = tls_cost(&s);
                if after < before {
                    readmitted = candidates.iter().filter(|&&k| weights[k] == 1.0).count();
                    for part in parts {
                        add(&mut total, part, &mut stage_iterations);
                    }
                } else {
                    graph.restore(&saved);
                    weights = saved_weights;
                    graph.set_edge_weights(Some(&weights));
                    for part in parts {
                        total.iterations += part.iterations;
                        total.per_iteration.extend(part.per_iteration);
                    }
                    total.final_robust_chi2 = graph.chi2();
                }
            }
        }
        // Iteration numbers run on across the solves.
        for (i, it) in total.per_iteration.iter_mut().enumerate() {
            it.iteration = i + 1;
        }
        total.initial_chi2 = initial_chi2;
        total.initial_robust_chi2 = initial_robust_chi2;
        total.final_chi2 = graph.plain_chi2();
        total.times = system.times;
        total.gauge_fixed = gauge_fixed;
        total.seconds = start.elapsed().as_secs_f64();
        total.solver_details = system.solver().details();
        Ok(GncSummary {
            loss: gnc.loss,
            summary: total,
            weights,
            known_inlier: known,
            thresholds,
            stages,
            stage_iterations,
            readmitted,
            mu,
            stop,
        })
    }

    /// One inner solve on `system` with `(relative tolerance, iteration limit)` `limits`, the
    /// optimizer's own `user` limits restored afterwards.
    fn solve_stage(
        &mut self,
        graph: &mut Graph,
        system: &mut crate::System,
        limits: (f64, usize),
        user: (f64, usize),
    ) -> Result<Summary, OptimizeError> {
        (self.options.relative_tolerance, self.options.max_iterations) = limits;
        let r = self.optimize_system(graph, system);
        (self.options.relative_tolerance, self.options.max_iterations) = user;
        r
    }
}
