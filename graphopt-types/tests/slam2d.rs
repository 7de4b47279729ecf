//! 2D types: analytic Jacobians against central differences, on random states.

use graphopt_core::{numeric_jacobian, Edge, Graph, Vertex};
use graphopt_types::{EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexSE2, SE2};
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn pose(rng: &mut StdRng) -> VertexSE2 {
    VertexSE2::new(
        rng.gen_range(-10.0..10.0),
        rng.gen_range(-10.0..10.0),
        rng.gen_range(-3.1..3.1),
    )
}

fn assert_close<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    n: &SMatrix<f64, R, C>,
    what: &str,
) {
    let scale = n.amax().max(1.0);
    let diff = (a - n).amax();
    assert!(
        diff <= 1e-6 * scale,
        "{what}: analytic\n{a}numeric\n{n}diff {diff}"
    );
}

#[test]
fn edge_se2_jacobians_match_numeric() {
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..200 {
        let mut g = Graph::new();
        let a = g.add_vertex(pose(&mut rng));
        let b = g.add_vertex(pose(&mut rng));
        let z = SE2::new(
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-3.0..3.0),
        );
        let e = EdgeSE2::new(a, b, z, Matrix3::identity());
        let x = (g.vertex(a), g.vertex(b));
        let (err, jac) = e.linearize(x);
        assert_eq!(err, e.error(x));
        // Skip states where the error angle sits on the ±π cut (the derivative jumps there).
        if err[2].abs() > 3.1 {
            continue;
        }
        assert_close(&jac, &numeric_jacobian(&e, x), "EdgeSE2");
    }
}

#[test]
fn edge_se2_point_xy_jacobians_match_numeric() {
    let mut rng = StdRng::seed_from_u64(2);
    for _ in 0..200 {
        let mut g = Graph::new();
        let a = g.add_vertex(pose(&mut rng));
        let p = g.add_vertex(VertexPointXY::new(
            rng.gen_range(-10.0..10.0),
            rng.gen_range(-10.0..10.0),
        ));
        let e = EdgeSE2PointXY::new(a, p, Vector2::new(1.0, -2.0), Matrix2::identity());
        let x = (g.vertex(a), g.vertex(p));
        let (_, jac) = e.linearize(x);
        assert_close(&jac, &numeric_jacobian(&e, x), "EdgeSE2PointXY");
    }
}

#[test]
fn edge_se2_prior_jacobians_match_numeric() {
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..200 {
        let mut g = Graph::new();
        let a = g.add_vertex(pose(&mut rng));
        let z = SE2::new(
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-3.0..3.0),
        );
        let e = EdgeSE2Prior::new(a, z, Matrix3::identity());
        let x = (g.vertex(a),);
        let (err, jac) = e.linearize(x);
        if err[2].abs() > 3.1 {
            continue;
        }
        assert_close(&jac, &numeric_jacobian(&e, x), "EdgeSE2Prior");
    }
}

#[test]
fn se2_group_laws() {
    let mut rng = StdRng::seed_from_u64(4);
    for _ in 0..100 {
        let a = pose(&mut rng).0;
        let b = pose(&mut rng).0;
        let id = a * a.inverse();
        assert!(id.to_vector().amax() < 1e-12);
        let ab = a * b;
        let back = a.inverse() * ab;
        assert!((back.to_vector() - b.to_vector()).amax() < 1e-9);
        let p = Vector2::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
        assert!((a.inverse_transform(&a.transform(&p)) - p).amax() < 1e-12);
    }
}

#[test]
fn vertex_se2_update_is_gs_convention() {
    // Translation added in the world frame, angle added and normalized.
    let mut v = VertexSE2::new(1.0, 2.0, 3.0);
    v.oplus(&[0.5, -0.5, 0.5]);
    assert_eq!(v.0.t, Vector2::new(1.5, 1.5));
    assert!((v.0.theta - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
}
