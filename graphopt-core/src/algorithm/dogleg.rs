//! Powell's dogleg: a trust region mixing the Gauss-Newton and steepest-descent steps.
//!
//! With `g = b`, the Cauchy point is `h_sd = −α g`, `α = gᵀg / gᵀHg`; the Gauss-Newton step
//! solves `H h_gn = −b`. Inside a radius `Δ` the step is `h_gn` if it fits, the scaled `h_sd` if
//! even that does not, else the point where the segment `h_sd → h_gn` leaves the region. The
//! model decrease is `−(2bᵀh + hᵀHh)`; the radius grows on good agreement (`ρ > 3/4`) and halves
//! on poor (`ρ < 1/4`). If `H` is not positive definite, the GN step is taken from `H + μI`
//! with `μ` increased until it factors.

use super::{dot, inf_norm, Algorithm, StepOutcome};
use crate::error::OptimizeError;
use crate::graph::Graph;
use crate::system::System;
use crate::StopReason;

/// Powell's dogleg.
pub struct Dogleg {
    /// Initial trust-region radius (g2o: `1e4`).
    pub initial_radius: f64,
    /// Radius updates tried per iteration before giving up.
    pub max_trials: usize,
    radius: f64,
    hgn: Vec<f64>,
    hsd: Vec<f64>,
    h: Vec<f64>,
    tmp: Vec<f64>,
}

impl Default for Dogleg {
    fn default() -> Self {
        Self {
            initial_radius: 1e4,
            max_trials: 10,
            radius: 0.0,
            hgn: Vec::new(),
            hsd: Vec::new(),
            h: Vec::new(),
            tmp: Vec::new(),
        }
    }
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

impl Algorithm for Dogleg {
    fn name(&self) -> &str {
        "dogleg"
    }
    fn iterate(
        &mut self,
        graph: &mut Graph,
        system: &mut System,
        chi2: f64,
    ) -> Result<StepOutcome, OptimizeError> {
        let n = system.dim();
        if self.radius == 0.0 {
            self.radius = self.initial_radius;
        }
        for v in [&mut self.hgn, &mut self.hsd, &mut self.h, &mut self.tmp] {
            v.resize(n, 0.0);
        }
        let g = system.gradient().to_vec();
        system.hessian_times(&g, &mut self.tmp);
        let gg = dot(&g, &g);
        let ghg = dot(&g, &self.tmp);
        let alpha = if ghg > 0.0 { gg / ghg } else { 0.0 };
        for i in 0..n {
            self.hsd[i] = -alpha * g[i];
        }
        // Gauss-Newton step, damped only if H is not positive definite.
        let mut mu = 0.0;
        let mut solved = false;
        for _ in 0..12 {
            system.set_lambda(mu);
            let r = system.solve(&mut self.hgn);
            system.restore_diagonal();
            if r.is_ok() {
                solved = true;
                break;
            }
            mu = if mu == 0.0 {
                1e-7 * system.max_diagonal().max(1e-12)
            } else {
                mu * 10.0
            };
        }
        let (n_gn, n_sd) = (
            if solved {
                norm(&self.hgn)
            } else {
                f64::INFINITY
            },
            norm(&self.hsd),
        );
        let saved = graph.snapshot();
        let mut trials = 0;
        while trials < self.max_trials {
            trials += 1;
            if solved && n_gn <= self.radius {
                self.h.copy_from_slice(&self.hgn);
            } else if n_sd >= self.radius || !solved {
                let s = if n_sd > 0.0 { self.radius / n_sd } else { 0.0 };
                for i in 0..n {
                    self.h[i] = s * self.hsd[i];
                }
            } else {
                // Find beta in [0, 1] with |hsd + beta (hgn - hsd)| = radius.
                for i in 0..n {
                    self.tmp[i] = self.hgn[i] - self.hsd[i];
                }
                let a = dot(&self.tmp, &self.tmp);
                let b = 2.0 * dot(&self.hsd, &self.tmp);
                let c = n_sd * n_sd - self.radius * self.radius;
                let beta = (-b + (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a);
                for i in 0..n {
                    self.h[i] = self.hsd[i] + beta * self.tmp[i];
                }
            }
            system.hessian_times(&self.h, &mut self.tmp);
            let predicted = -(2.0 * dot(&g, &self.h) + dot(&self.h, &self.tmp));
            system.apply(graph, &self.h);
            let new_chi2 = graph.chi2();
            let rho = (chi2 - new_chi2) / predicted;
            let step = norm(&self.h);
            if new_chi2.is_finite() && predicted > 0.0 && rho > 0.0 {
                if rho > 0.75 {
                    self.radius = self.radius.max(3.0 * step);
                } else if rho < 0.25 {
                    self.radius *= 0.5;
                }
                return Ok(StepOutcome {
                    chi2: new_chi2,
                    lambda: self.radius,
                    accepted: true,
                    step_norm: inf_norm(&self.h),
                    trials,
                    stop: None,
                });
            }
            graph.restore(&saved);
            self.radius = 0.5 * step.min(self.radius);
            if self.radius < 1e-30 {
                break;
            }
        }
        Ok(StepOutcome {
            chi2,
            lambda: self.radius,
            accepted: false,
            step_norm: 0.0,
            trials,
            stop: Some(StopReason::NoDecrease),
        })
    }
}
