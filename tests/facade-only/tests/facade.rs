//! A user's test, with `graphopt` as the only dependency: derived vertices and edges (one on
//! the built-in `VertexSE2`) beside built-in edges, optimized back to a known world.

use graphopt::core::nalgebra::{Matrix1, Matrix2, Matrix3, Vector2};
use graphopt::core::{numeric_jacobian, Edge as _, Optimizer, Options, StopReason};
use graphopt::types::{EdgeSE2, VertexSE2, SE2};
use graphopt::Graph;
use graphopt_facade_only::{Beacon, BeaconBaseline, BeaconPrior, Range};

/// The true poses: 24 steps around a circle of radius 5 m.
fn true_poses() -> Vec<SE2> {
    (0..24)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 24.0;
            SE2::new(
                5.0 * a.cos(),
                5.0 * a.sin(),
                a + std::f64::consts::FRAC_PI_2,
            )
        })
        .collect()
}

const BEACONS: [[f64; 2]; 4] = [[0.0, 0.0], [8.0, 1.0], [-3.0, 7.0], [1.0, -9.0]];

#[test]
fn facade_only_crate_optimizes_a_world_of_derived_and_built_in_types() {
    let poses = true_poses();
    let mut g = Graph::new();
    // Initial estimate: every pose off by a few decimetres and degrees, beacons by a metre.
    let ids: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let s = if k == 0 { 0.0 } else { 1.0 };
            let w = k as f64;
            g.add_vertex(VertexSE2::new(
                p.t.x + s * 0.3 * w.sin(),
                p.t.y - s * 0.2 * w.cos(),
                p.theta + s * 0.05 * (1.7 * w).sin(),
            ))
        })
        .collect();
    g.set_fixed(ids[0], true);
    let beacons: Vec<_> = BEACONS
        .iter()
        .map(|b| {
            g.add_vertex(Beacon {
                p: Vector2::new(b[0] + 0.8, b[1] - 0.6),
            })
        })
        .collect();
    for k in 0..poses.len() {
        let j = (k + 1) % poses.len();
        let z = poses[k].inverse().compose(&poses[j]);
        g.add_edge(EdgeSE2::new(ids[k], ids[j], z, Matrix3::identity() * 100.0))
            .unwrap();
        for (b, at) in beacons.iter().zip(BEACONS) {
            let r = (Vector2::new(at[0], at[1]) - poses[k].t).norm();
            g.add_edge(Range {
                ids: (ids[k], *b),
                range: r,
                info: Matrix1::new(400.0),
            })
            .unwrap();
        }
    }
    for (b, at) in beacons.iter().zip(BEACONS).take(2) {
        g.add_edge(BeaconPrior {
            ids: (*b,),
            at: Vector2::new(at[0], at[1]),
            info: Matrix2::identity(),
        })
        .unwrap();
    }
    let d = Vector2::new(BEACONS[3][0] - BEACONS[2][0], BEACONS[3][1] - BEACONS[2][1]);
    g.add_edge(BeaconBaseline {
        ids: (beacons[2], beacons[3]),
        length: d.norm(),
        info: Matrix1::new(100.0),
    })
    .unwrap();

    let summary = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!(
        summary.initial_chi2 > 1e3,
        "the initial estimate is off: {}",
        summary.initial_chi2
    );
    assert!(summary.final_chi2 < 1e-12, "{summary:?}");
    assert!(matches!(
        summary.stop_reason,
        StopReason::Converged | StopReason::SmallStep | StopReason::SmallGradient
    ));
    for (id, p) in ids.iter().zip(&poses) {
        let v = g.vertex(*id);
        assert!((v.0.t - p.t).norm() < 1e-6, "{:?} vs {:?}", v.0, p);
        let dtheta = graphopt::types::se2::normalize_angle(v.0.theta - p.theta);
        assert!(dtheta.abs() < 1e-6);
    }
    for (id, at) in beacons.iter().zip(BEACONS) {
        let p = g.vertex(*id).p;
        assert!(
            (p - Vector2::new(at[0], at[1])).norm() < 1e-6,
            "{p:?} vs {at:?}"
        );
    }
}

#[test]
fn derived_jacobians_match_central_differences() {
    let mut g = Graph::new();
    let x = g.add_vertex(VertexSE2::new(0.4, -1.2, 0.7));
    let a = g.add_vertex(Beacon {
        p: Vector2::new(3.0, 2.0),
    });
    let b = g.add_vertex(Beacon {
        p: Vector2::new(-1.0, 4.5),
    });
    let range = Range {
        ids: (x, a),
        range: 4.0,
        info: Matrix1::identity(),
    };
    let (_, j) = range.linearize((g.vertex(x), g.vertex(a)));
    let n = numeric_jacobian(&range, (g.vertex(x), g.vertex(a)));
    assert!((j - n).abs().max() < 1e-7, "{j} vs {n}");

    let prior = BeaconPrior {
        ids: (a,),
        at: Vector2::new(2.5, 2.5),
        info: Matrix2::identity(),
    };
    let (e, j) = prior.linearize((g.vertex(a),));
    assert_eq!(e, Vector2::new(0.5, -0.5));
    assert_eq!(j, Matrix2::identity());

    let base = BeaconBaseline {
        ids: (a, b),
        length: 4.0,
        info: Matrix1::identity(),
    };
    let (_, j) = base.linearize((g.vertex(a), g.vertex(b)));
    let n = numeric_jacobian(&base, (g.vertex(a), g.vertex(b)));
    assert!((j - n).abs().max() < 1e-8, "{j} vs {n}");
}
