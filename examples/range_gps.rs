//! A robotics user's own factors on the built-in 3D poses: a drone flies a loop with drifting
//! odometry (built-in `EdgeSE3`), measures its range to four UWB anchors and, now and then,
//! gets a GPS fix. The range-only edge and the GPS-like position prior are two structs with
//! `#[derive(Edge)]`: each error is written once, generic over the scalar, on the lifted
//! pose `SE3<T>`, and differentiated automatically through `VertexSE3`'s own update.
//!
//! Run with `cargo run --release --example range_gps`; `tests/examples.rs` runs the same
//! world and checks the optimum against the ground truth.

use graphopt::core::nalgebra::{
    Matrix1, Matrix3, Matrix6, SVector, UnitQuaternion, Vector3, Vector6,
};
use graphopt::core::{Lift, Optimizer, Options, Real, Summary};
use graphopt::types::se3::so3_exp;
use graphopt::types::{EdgeSE3, VertexPointXYZ, VertexSE3, SE3};
use graphopt::{Edge, Graph, VertexId};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A UWB range from the drone's antenna (at `lever` in the body frame) to an anchor.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE3, VertexPointXYZ), dim = 1, error = Self::residual)]
pub struct Range {
    /// `(pose, anchor)`.
    #[edge(ids)]
    pub ids: (VertexId<VertexSE3>, VertexId<VertexPointXYZ>),
    /// The measured distance, metres.
    #[edge(measurement)]
    pub range: f64,
    /// `1/σ²`.
    #[edge(information)]
    pub info: Matrix1<f64>,
    /// The antenna in the body frame.
    pub lever: Vector3<f64>,
}

impl Range {
    /// `‖anchor − T·lever‖ − range`, for `f64` and for jets alike.
    fn residual<T: Real>(&self, pose: &SE3<T>, anchor: &Vector3<T>) -> SVector<T, 1> {
        let d = anchor - pose.transform(&self.lever.lift::<T>());
        SVector::<T, 1>::new(d.dot(&d).sqrt() - self.range)
    }
}

/// A GPS fix of the antenna at `lever` in the body frame: `T·lever − position`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE3), dim = 3, error = Self::residual)]
pub struct GpsPrior {
    /// The pose.
    #[edge(ids)]
    pub ids: (VertexId<VertexSE3>,),
    /// The measured antenna position (world frame), metres.
    #[edge(measurement)]
    pub position: Vector3<f64>,
    /// Inverse covariance of the fix.
    #[edge(information)]
    pub info: Matrix3<f64>,
    /// The GPS antenna in the body frame.
    pub lever: Vector3<f64>,
}

impl GpsPrior {
    fn residual<T: Real>(&self, pose: &SE3<T>) -> SVector<T, 3> {
        pose.transform(&self.lever.lift::<T>()) - self.position.lift::<T>()
    }
}

/// Noise levels of the simulated sensors.
pub const SIGMA_ODOMETRY_TRANSLATION: f64 = 0.05;
/// Per axis, radians.
pub const SIGMA_ODOMETRY_ROTATION: f64 = 0.01;
/// UWB range noise, metres.
pub const SIGMA_RANGE: f64 = 0.1;
/// GPS noise per axis, metres.
pub const SIGMA_GPS: f64 = 1.0;
/// Every how many poses a GPS fix arrives.
pub const GPS_EVERY: usize = 10;

/// The simulated flight: the graph (initial estimate from odometry) and the true poses.
pub struct World {
    /// Poses, anchors (fixed) and the three kinds of edges.
    pub graph: Graph,
    /// The pose handles, in flight order.
    pub poses: Vec<VertexId<VertexSE3>>,
    /// The true pose of each of them.
    pub truth: Vec<SE3>,
    /// Number of range and GPS edges.
    pub ranges: usize,
    /// See [`World::ranges`].
    pub fixes: usize,
}

fn gaussian(rng: &mut StdRng, sigma: f64) -> f64 {
    // Box–Muller.
    let (u, v): (f64, f64) = (rng.gen_range(f64::EPSILON..1.0), rng.gen());
    sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn noise3(rng: &mut StdRng, sigma: f64) -> Vector3<f64> {
    Vector3::new(
        gaussian(rng, sigma),
        gaussian(rng, sigma),
        gaussian(rng, sigma),
    )
}

/// A drone flying 120 poses around a circle of radius 20 m at 8–12 m altitude, four anchors at
/// the corners of the field, deterministic for a seed.
pub fn simulate(seed: u64) -> World {
    let mut rng = StdRng::seed_from_u64(seed);
    let n = 120;
    let truth: Vec<SE3> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let t = Vector3::new(20.0 * a.cos(), 20.0 * a.sin(), 10.0 + 2.0 * (3.0 * a).sin());
            let yaw = a + std::f64::consts::FRAC_PI_2;
            let q = UnitQuaternion::from_euler_angles(0.05 * (5.0 * a).sin(), 0.03 * a.cos(), yaw);
            SE3::new(t, q)
        })
        .collect();
    let antenna_uwb = Vector3::new(0.2, 0.0, 0.1);
    let antenna_gps = Vector3::new(0.0, 0.0, 0.3);

    let mut g = Graph::new();
    let anchors: Vec<_> = [
        [-25.0, -25.0, 0.5],
        [25.0, -25.0, 3.0],
        [25.0, 25.0, 0.5],
        [-25.0, 25.0, 6.0],
    ]
    .iter()
    .map(|&[x, y, z]| {
        let id = g.add_vertex(VertexPointXYZ::new(x, y, z));
        g.set_fixed(id, true); // surveyed
        id
    })
    .collect();

    // Odometry: the true relative pose times a noise transform; the estimate chains it.
    let (st, sr) = (SIGMA_ODOMETRY_TRANSLATION, SIGMA_ODOMETRY_ROTATION);
    // The error's rotational part is a quaternion vector, about half the angle: 4/σᵣ².
    let odo_info = Matrix6::from_diagonal(&Vector6::new(
        1.0 / (st * st),
        1.0 / (st * st),
        1.0 / (st * st),
        4.0 / (sr * sr),
        4.0 / (sr * sr),
        4.0 / (sr * sr),
    ));
    let mut poses = Vec::with_capacity(n);
    let mut estimate = truth[0];
    let mut odometry = Vec::with_capacity(n);
    for k in 0..n {
        if k > 0 {
            let noise = SE3::new(noise3(&mut rng, st), so3_exp(&noise3(&mut rng, sr)));
            let z = truth[k - 1].inverse().compose(&truth[k]).compose(&noise);
            estimate = estimate.compose(&z);
            odometry.push(z);
        }
        poses.push(g.add_vertex(VertexSE3(estimate)));
    }
    for k in 1..n {
        g.add_edge(EdgeSE3::new(
            poses[k - 1],
            poses[k],
            odometry[k - 1],
            odo_info,
        ))
        .expect("poses exist");
    }
    let (mut ranges, mut fixes) = (0, 0);
    for (k, &pose) in poses.iter().enumerate() {
        let antenna = truth[k].transform(&antenna_uwb);
        for &anchor in &anchors {
            let at = g.vertex(anchor).0;
            g.add_edge(Range {
                ids: (pose, anchor),
                range: (at - antenna).norm() + gaussian(&mut rng, SIGMA_RANGE),
                info: Matrix1::new(1.0 / (SIGMA_RANGE * SIGMA_RANGE)),
                lever: antenna_uwb,
            })
            .expect("vertices exist");
            ranges += 1;
        }
        if k % GPS_EVERY == 0 {
            g.add_edge(GpsPrior {
                ids: (pose,),
                position: truth[k].transform(&antenna_gps) + noise3(&mut rng, SIGMA_GPS),
                info: Matrix3::identity() / (SIGMA_GPS * SIGMA_GPS),
                lever: antenna_gps,
            })
            .expect("the pose exists");
            fixes += 1;
        }
    }
    World {
        graph: g,
        poses,
        truth,
        ranges,
        fixes,
    }
}

impl World {
    /// Root-mean-square distance between estimated and true positions, metres.
    pub fn rms_position_error(&self) -> f64 {
        let sum: f64 = self
            .poses
            .iter()
            .zip(&self.truth)
            .map(|(&p, t)| (self.graph.vertex(p).0.translation() - t.translation()).norm_squared())
            .sum();
        (sum / self.poses.len() as f64).sqrt()
    }

    /// Optimizes the flight; returns the summary.
    pub fn optimize(&mut self) -> Summary {
        Optimizer::new(Options::default())
            .optimize(&mut self.graph)
            .expect("the anchors fix the gauge")
    }
}

#[allow(dead_code)] // the integration test includes this file as a module
fn main() {
    let mut world = simulate(7);
    let before = world.rms_position_error();
    let summary = world.optimize();
    println!(
        "{} poses, {} odometry edges, {} ranges to 4 anchors, {} GPS fixes",
        world.poses.len(),
        world.poses.len() - 1,
        world.ranges,
        world.fixes
    );
    println!(
        "chi2 {:.1} -> {:.1} in {} iterations ({})",
        summary.initial_chi2, summary.final_chi2, summary.iterations, summary.stop_reason
    );
    println!(
        "RMS position error against the ground truth: {before:.3} m (odometry) -> {:.3} m",
        world.rms_position_error()
    );
}
