//! The examples' logic, run as tests: `examples/range_gps.rs` (a range-only edge and a
//! GPS-like prior, both derived with autodiff on the built-in `VertexSE3`) optimized on its
//! simulated flight and checked against the ground truth.

#[allow(dead_code)]
#[path = "../examples/range_gps.rs"]
mod range_gps;

use graphopt::core::Edge as _;
use graphopt::types::testing::check_edge_jacobian;
use range_gps::{GpsPrior, Range};

#[test]
fn range_and_gps_edges_bring_the_drifting_flight_back_to_its_ground_truth() {
    let mut w = range_gps::simulate(7);
    let before = w.rms_position_error();
    let summary = w.optimize();
    let after = w.rms_position_error();
    // Chained odometry drifts by metres over 120 poses.
    assert!(before > 1.0, "odometry alone: {before} m");
    // Ranges of σ = 0.1 m to four anchors from every pose, all anchors below the drone (so
    // height is the weak direction), GPS of σ = 1 m every 10 poses: 0.099 m for this seed.
    assert!(
        after < 0.15,
        "after optimization: {after} m (before {before} m)"
    );
    assert!(before > 20.0 * after, "{before} m -> {after} m");
    // chi2 at the optimum is χ² with (residuals − unknowns) degrees of freedom: within 5σ.
    let residuals = 6 * (w.poses.len() - 1) + w.ranges + 3 * w.fixes;
    let dof = (residuals - 6 * w.poses.len()) as f64;
    assert!(
        (summary.final_chi2 - dof).abs() < 5.0 * (2.0 * dof).sqrt(),
        "chi2 {} for {dof} degrees of freedom",
        summary.final_chi2
    );
}

#[test]
fn derived_range_and_gps_jacobians_match_central_differences() {
    let w = range_gps::simulate(3);
    let g = &w.graph;
    for e in g.edges_of::<Range, 1, 9>().iter().step_by(37) {
        let (p, a) = e.vertices();
        check_edge_jacobian(e, (g.vertex(p), g.vertex(a)), 1e-6);
    }
    for e in g.edges_of::<GpsPrior, 3, 6>() {
        let (p,) = e.vertices();
        check_edge_jacobian(e, (g.vertex(p),), 1e-6);
    }
}
