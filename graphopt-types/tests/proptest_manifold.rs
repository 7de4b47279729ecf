//! Property tests of the manifold laws ([`check_manifold`]) for every vertex type, with
//! proptest strategies for the states and the increments (shrunk to a minimal failing case).

use graphopt_types::se3::so3_exp;
use graphopt_types::testing::check_manifold;
use graphopt_types::{
    VertexBalCamera, VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, VertexSE3Expmap, SE3,
};
use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::PI;

/// Cases per property: enough to explore, few enough for debug builds.
const CASES: u32 = 64;

/// A vector with entries in `[−r, r]`.
fn vec3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..=r, -r..=r, -r..=r).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A rotation vector of angle below `max_angle` (< π).
fn rotation_vector(max_angle: f64) -> impl Strategy<Value = Vector3<f64>> {
    vec3(max_angle).prop_filter("angle below the bound", move |w| w.norm() < max_angle)
}

/// A rigid transform: translation in `[−10, 10]³`, rotation of any angle up to 3.1.
fn se3() -> impl Strategy<Value = SE3> {
    (vec3(10.0), rotation_vector(3.1)).prop_map(|(t, w)| SE3::new(t, so3_exp(&w)))
}

/// An increment of length `n`: entries in `[−scale, scale]`, or all tiny (across the series
/// thresholds of exp and log).
fn delta(n: usize, scale: f64) -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        3 => prop::collection::vec(-scale..=scale, n),
        1 => prop::collection::vec(-1e-7..=1e-7f64, n),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn se2(x in -50.0..50.0f64, y in -50.0..50.0f64, theta in -PI..PI,
           d in delta(3, 0.5)) {
        check_manifold(&[VertexSE2::new(x, y, theta)], &[d], 1e-12);
    }

    #[test]
    fn point_xy(x in -1e3..1e3f64, y in -1e3..1e3f64, d in delta(2, 10.0)) {
        check_manifold(&[VertexPointXY::new(x, y)], &[d], 1e-12);
    }

    #[test]
    fn se3_quat(t in se3(), d in delta(6, 0.3)) {
        check_manifold(&[VertexSE3(t)], &[d], 1e-12);
    }

    #[test]
    fn se3_expmap(t in se3(), d in delta(6, 0.3)) {
        check_manifold(&[VertexSE3Expmap(t)], &[d], 1e-12);
    }

    #[test]
    fn point_xyz(p in vec3(1e3), d in delta(3, 10.0)) {
        check_manifold(&[VertexPointXYZ(p)], &[d], 1e-12);
    }

    #[test]
    fn bal_camera(r in rotation_vector(3.0), t in vec3(5.0), f in 300.0..1000.0f64,
                  k1 in -0.3..0.3f64, k2 in -0.1..0.1f64, d in delta(9, 0.3)) {
        check_manifold(&[VertexBalCamera::new(r, t, f, k1, k2)], &[d], 1e-9);
    }
}
