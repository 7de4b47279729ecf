//! A loop of Sim(3) keyframe poses whose odometry drifts in scale, closed by one loop
//! closure: the problem ORB-SLAM's loop closing solves ([`VertexSim3Expmap`], [`EdgeSim3`]).
//!
//! The true camera centres lie on a circle, the cameras looking outwards; each keyframe's
//! true similarity (world-to-camera) carries its own scale `sₖ = e^{k·c}` (`c` =
//! [`Sim3LoopConfig::true_scale_change`]), as the keyframes of a monocular map do. Every
//! measurement is the true relative similarity `Sⱼ Sᵢ⁻¹` moved by `exp(ν)`,
//! `ν ~ N(0, diag(σᵣ², σᵣ², σᵣ², σₜ², σₜ², σₜ², σₛ²))`, with that covariance's inverse as
//! information (at the truth the error is exactly `ν`). Odometry joins consecutive keyframes
//! and, like monocular visual odometry, drifts in scale: each odometry measurement's log-scale
//! is also off by [`Sim3LoopConfig::drift`] (×1.8 around the default loop). One loop
//! closure, without that bias, joins the last keyframe to the first. The initial estimate
//! chains the odometry from the true first pose, which is fixed.
//!
//! With drift, the optimum is not the truth: linearized, the log-scales form a chain whose
//! odometry residuals all equal `r` and whose closure residual is `(n − 1)(b + r)`, so with
//! equal weights the largest remaining scale error is about `b (n − 1)/n`, one step's drift
//! instead of `(n − 1) b`. Without drift and noise the optimum is the truth. Deterministic for
//! a given seed.

use graphopt_core::nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::io::g2o::G2oGraph;
use crate::sim3::{EdgeSim3, Sim3, VertexSim3Expmap};

/// Settings of the scale-drifting loop.
#[derive(Clone, Debug)]
pub struct Sim3LoopConfig {
    /// Number of keyframes around the loop (at least 3).
    pub keyframes: usize,
    /// Radius of the circle of camera centres (metres).
    pub radius: f64,
    /// Log-scale change of the true similarity from one keyframe to the next.
    pub true_scale_change: f64,
    /// Systematic log-scale error of every odometry measurement (not of the loop closure).
    pub drift: f64,
    /// Rotation noise per axis (radians).
    pub sigma_rotation: f64,
    /// Translation noise per axis (in the measurement's units).
    pub sigma_translation: f64,
    /// Log-scale noise of every measurement.
    pub sigma_scale: f64,
}

impl Default for Sim3LoopConfig {
    /// 60 keyframes on a circle of radius 10, true scales changing by 0.5 % per keyframe,
    /// odometry drifting by 1 % per keyframe (×1.8 around the loop), noise 0.005 rad, 0.02 m
    /// and 0.01 in log-scale.
    fn default() -> Self {
        Self {
            keyframes: 60,
            radius: 10.0,
            true_scale_change: 0.005,
            drift: 0.01,
            sigma_rotation: 0.005,
            sigma_translation: 0.02,
            sigma_scale: 0.01,
        }
    }
}

/// The simulated loop.
pub struct Sim3Loop {
    /// The graph, file ids `0..n`, initial estimate from noisy odometry, vertex 0 fixed.
    pub graph: G2oGraph,
    /// The true world-to-camera similarity of each keyframe, by insertion index.
    pub ground_truth: Vec<Sim3>,
}

/// The scale-drifting loop (see the module docs).
pub fn scale_drifting_loop(config: &Sim3LoopConfig, seed: u64) -> Sim3Loop {
    let n = config.keyframes.max(3);
    let truth: Vec<Sim3> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let centre = Vector3::new(a.cos(), a.sin(), 0.0) * config.radius;
            // Camera-to-world rotation: optical axis (z) outwards, y down.
            let cw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
            let s = (config.true_scale_change * k as f64).exp();
            let rot = cw.inverse();
            Sim3::new(rot, -(rot * centre) * s, s)
        })
        .collect();

    let mut rng = StdRng::seed_from_u64(seed);
    let sigmas = [
        config.sigma_rotation,
        config.sigma_rotation,
        config.sigma_rotation,
        config.sigma_translation,
        config.sigma_translation,
        config.sigma_translation,
        config.sigma_scale,
    ];
    let normals = sigmas.map(|s| Normal::new(0.0, s.max(0.0)).expect("finite sigma"));
    let mut noisy = |rel: Sim3| -> Sim3 {
        let nu = SVector::<f64, 7>::from_fn(|r, _| normals[r].sample(&mut rng));
        Sim3::exp(&nu).compose(&rel).normalized()
    };
    let info = SMatrix::<f64, 7, 7>::from_diagonal(&SVector::<f64, 7>::from_fn(|r, _| {
        1.0 / sigmas[r].max(1e-4).powi(2)
    }));

    let mut g = G2oGraph::new();
    let mut ids = Vec::with_capacity(n);
    let mut odometry = Vec::with_capacity(n);
    let mut estimate = truth[0];
    for k in 0..n {
        if k > 0 {
            let mut z = noisy(truth[k].compose(&truth[k - 1].inverse()));
            z.scale *= config.drift.exp();
            estimate = z.compose(&estimate).normalized();
            odometry.push(z);
        }
        ids.push(g.add_vertex(k as i64, VertexSim3Expmap::new(estimate)));
    }
    g.graph.set_fixed(ids[0], true);
    for k in 1..n {
        g.graph
            .add_edge(EdgeSim3::new(ids[k - 1], ids[k], odometry[k - 1], info))
            .expect("vertices exist");
    }
    let closure = noisy(truth[0].compose(&truth[n - 1].inverse()));
    g.graph
        .add_edge(EdgeSim3::new(ids[n - 1], ids[0], closure, info))
        .expect("vertices exist");
    Sim3Loop {
        graph: g,
        ground_truth: truth,
    }
}

impl Sim3Loop {
    /// Per keyframe, `log(Ŝₖ Sₖ⁻¹)`: the estimate's deviation from the truth in the tangent of
    /// its own update (`[ω; υ; σ]`).
    pub fn deviations(&self) -> Vec<SVector<f64, 7>> {
        self.graph
            .graph
            .vertices_of::<VertexSim3Expmap>()
            .iter()
            .zip(&self.ground_truth)
            .map(|(v, t)| v.estimate.compose(&t.inverse()).log())
            .collect()
    }

    /// The largest `|log ŝₖ − log sₖ|`: how far the estimated scales are from the truth.
    pub fn max_scale_error(&self) -> f64 {
        self.deviations()
            .iter()
            .fold(0.0f64, |m, d| m.max(d[6].abs()))
    }

    /// The largest distance between an estimated and a true camera centre (`−Rᵀt/s`, the translation of `S⁻¹`).
    pub fn max_centre_error(&self) -> f64 {
        let centre = |s: &Sim3| s.inverse().translation;
        self.graph
            .graph
            .vertices_of::<VertexSim3Expmap>()
            .iter()
            .zip(&self.ground_truth)
            .map(|(v, t)| (centre(&v.estimate) - centre(t)).norm())
            .fold(0.0f64, f64::max)
    }
}
