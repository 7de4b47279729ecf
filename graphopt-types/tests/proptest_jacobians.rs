//! Property tests: every edge type's analytic Jacobian agrees with central differences
//! ([`check_edge_jacobian`], against [`graphopt_core::numeric_jacobian`]) at states drawn by
//! proptest strategies. States avoid only the points where an error is not differentiable
//! (a relative rotation of π, a point on a camera's image plane).

use graphopt_core::{Graph, VertexId};
use graphopt_types::se3::so3_exp;
use graphopt_types::testing::check_edge_jacobian;
use graphopt_types::{
    CameraParameters, EdgeBalProjection, EdgePointXYZ, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU,
    EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, EdgeSE3, EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior,
    VertexBalCamera, VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, VertexSE3Expmap, SE2,
    SE3,
};
use nalgebra::{SMatrix, Vector2, Vector3};
use proptest::prelude::*;

/// Cases per property: enough to explore, few enough for debug builds.
const CASES: u32 = 64;

fn vec2(r: f64) -> impl Strategy<Value = Vector2<f64>> {
    (-r..=r, -r..=r).prop_map(|(x, y)| Vector2::new(x, y))
}

fn vec3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..=r, -r..=r, -r..=r).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A rotation vector of angle below `max_angle`.
fn rotation_vector(max_angle: f64) -> impl Strategy<Value = Vector3<f64>> {
    vec3(max_angle).prop_filter("angle below the bound", move |w| w.norm() < max_angle)
}

/// A rigid transform: translation in `[−t, t]³`, rotation angle below `max_angle`.
fn se3(t: f64, max_angle: f64) -> impl Strategy<Value = SE3> {
    (vec3(t), rotation_vector(max_angle)).prop_map(|(t, w)| SE3::new(t, so3_exp(&w)))
}

/// A rotation of any size or a tiny one (the series branches near the identity).
fn se3_any_or_tiny(t: f64) -> impl Strategy<Value = SE3> {
    prop_oneof![3 => se3(t, 3.0), 1 => se3(t, 1e-4)]
}

fn se2(t: f64, max_angle: f64) -> impl Strategy<Value = SE2> {
    (-t..=t, -t..=t, -max_angle..=max_angle).prop_map(|(x, y, th)| SE2::new(x, y, th))
}

/// A symmetric positive-definite matrix `A Aᵀ + I`, `A` with entries in `[−1, 1]`.
fn spd<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    prop::collection::vec(-1.0..=1.0f64, N * N).prop_map(|v| {
        let a = SMatrix::<f64, N, N>::from_column_slice(&v);
        a * a.transpose() + SMatrix::<f64, N, N>::identity()
    })
}

/// Handles for the edges (only `vertices()` reads them; the check takes the estimates).
struct Ids {
    se2: [VertexId<VertexSE2>; 2],
    xy: VertexId<VertexPointXY>,
    se3: [VertexId<VertexSE3>; 2],
    xyz: [VertexId<VertexPointXYZ>; 2],
    expmap: [VertexId<VertexSE3Expmap>; 2],
    bal: VertexId<VertexBalCamera>,
}

fn ids() -> Ids {
    let mut g = Graph::new();
    Ids {
        se2: [
            g.add_vertex(VertexSE2::default()),
            g.add_vertex(VertexSE2::default()),
        ],
        xy: g.add_vertex(VertexPointXY::default()),
        se3: [
            g.add_vertex(VertexSE3::default()),
            g.add_vertex(VertexSE3::default()),
        ],
        xyz: [
            g.add_vertex(VertexPointXYZ::default()),
            g.add_vertex(VertexPointXYZ::default()),
        ],
        expmap: [
            g.add_vertex(VertexSE3Expmap::default()),
            g.add_vertex(VertexSE3Expmap::default()),
        ],
        bal: g.add_vertex(VertexBalCamera::default()),
    }
}

/// Relative tolerance of the 2D and 3D pose edges.
const TOL: f64 = 1e-7;
/// Relative tolerance of the projection edges (larger pixel-scale Jacobians).
const TOL_PROJECTION: f64 = 1e-6;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn edge_se2(xi in se2(20.0, 3.1), rel in se2(5.0, 3.1), noise in se2(1.0, 1.0),
                info in spd::<3>()) {
        let (a, b) = (VertexSE2(xi), VertexSE2(xi * rel));
        let id = ids();
        let e = EdgeSE2::new(id.se2[0], id.se2[1], rel * noise, info);
        check_edge_jacobian(&e, (&a, &b), TOL);
    }

    #[test]
    fn edge_se2_point_xy(x in se2(20.0, 3.1), p in vec2(30.0), z in vec2(10.0),
                         info in spd::<2>()) {
        let id = ids();
        let e = EdgeSE2PointXY::new(id.se2[0], id.xy, z, info);
        check_edge_jacobian(&e, (&VertexSE2(x), &VertexPointXY(p)), TOL);
    }

    #[test]
    fn edge_se2_prior(x in se2(20.0, 3.1), noise in se2(1.0, 1.0), info in spd::<3>()) {
        let id = ids();
        let e = EdgeSE2Prior::new(id.se2[0], x * noise, info);
        check_edge_jacobian(&e, (&VertexSE2(x),), TOL);
    }

    #[test]
    fn edge_se3(xa in se3(5.0, 3.1), rel in se3_any_or_tiny(3.0), near in any::<bool>(),
                noise in se3(0.01, 1e-3), far in se3(3.0, 2.5), info in spd::<6>()) {
        let (a, b) = (VertexSE3(xa), VertexSE3(xa * rel));
        let z = if near { rel * noise } else { far };
        let id = ids();
        let e = EdgeSE3::new(id.se3[0], id.se3[1], z, info);
        check_edge_jacobian(&e, (&a, &b), TOL);
    }

    #[test]
    fn edge_se3_prior(x in se3(5.0, 3.1), z in se3(5.0, 3.0), offset in se3(0.5, 1.5),
                      info in spd::<6>()) {
        let id = ids();
        let e = EdgeSE3Prior::new(id.se3[0], z, info, 3, offset);
        check_edge_jacobian(&e, (&VertexSE3(x),), TOL);
    }

    #[test]
    fn edge_se3_point_xyz(x in se3(5.0, 3.1), local in vec3(4.0), z in vec3(1.0),
                          offset in se3(0.5, 1.5), info in spd::<3>()) {
        let id = ids();
        let p = VertexPointXYZ(x.transform(&local));
        let e = EdgeSE3PointXYZ::new(id.se3[0], id.xyz[0], z, info, 0, offset);
        check_edge_jacobian(&e, (&VertexSE3(x), &p), TOL);
    }

    #[test]
    fn edge_point_xyz(p in vec3(10.0), q in vec3(10.0), z in vec3(5.0), info in spd::<3>()) {
        let id = ids();
        let e = EdgePointXYZ::new(id.xyz[0], id.xyz[1], z, info);
        check_edge_jacobian(&e, (&VertexPointXYZ(p), &VertexPointXYZ(q)), TOL);
    }

    #[test]
    fn edge_se3_expmap(ta in se3(5.0, 3.1), tb in se3(5.0, 3.1), mid in se3(1.0, 2.0),
                       info in spd::<6>()) {
        // The measurement keeps log(Tⱼ⁻¹ C Tᵢ) away from a rotation of π.
        let c = tb * mid * ta.inverse();
        let id = ids();
        let e = EdgeSE3Expmap::new(id.expmap[0], id.expmap[1], c, info);
        check_edge_jacobian(&e, (&VertexSE3Expmap(ta), &VertexSE3Expmap(tb)), TOL);
    }

    #[test]
    fn edge_project_xyz2uv(t in se3(5.0, 3.0), xy in vec2(2.0), depth in 2.0..10.0f64,
                           f in 300.0..800.0f64, c in vec2(100.0), aspect in 0.9..1.1f64,
                           info in spd::<2>()) {
        let point = VertexPointXYZ(t.inverse_transform(&Vector3::new(xy.x, xy.y, depth)));
        let mut cam = CameraParameters::new(f, 300.0 + c.x, 200.0 + c.y, 0.1);
        cam.fy = f * aspect;
        let id = ids();
        let e = EdgeProjectXYZ2UV::new(id.xyz[0], id.expmap[0], Vector2::new(320.0, 240.0),
                                       info, 0, cam);
        check_edge_jacobian(&e, (&point, &VertexSE3Expmap(t)), TOL_PROJECTION);
    }

    #[test]
    fn edge_project_xyz2uvu(t in se3(5.0, 3.0), xy in vec2(2.0), depth in 2.0..10.0f64,
                            f in 300.0..800.0f64, baseline in 0.05..0.5f64,
                            info in spd::<3>()) {
        let point = VertexPointXYZ(t.inverse_transform(&Vector3::new(xy.x, xy.y, depth)));
        let cam = CameraParameters::new(f, 320.0, 240.0, baseline);
        let id = ids();
        let e = EdgeProjectXYZ2UVU::new(id.xyz[0], id.expmap[0],
                                        Vector3::new(320.0, 240.0, 300.0), info, 0, cam);
        check_edge_jacobian(&e, (&point, &VertexSE3Expmap(t)), TOL_PROJECTION);
    }

    #[test]
    fn edge_bal_projection(r in rotation_vector(3.0), t in vec3(5.0), f in 300.0..1000.0f64,
                           k1 in -0.3..0.3f64, k2 in -0.1..0.1f64, xy in vec2(0.6),
                           depth in 2.0..10.0f64, behind in any::<bool>(), z in vec2(500.0)) {
        let cam = VertexBalCamera::new(r, t, f, k1, k2);
        // In front of the camera (Pz < 0) within a cone, or mirrored behind it.
        let pc = Vector3::new(xy.x * depth, xy.y * depth, -depth);
        let mut p = cam.rotation_matrix().transpose() * (pc - cam.translation());
        if behind {
            p = 2.0 * cam.center() - p;
        }
        let id = ids();
        let e = EdgeBalProjection::new(id.bal, id.xyz[0], z);
        check_edge_jacobian(&e, (&cam, &VertexPointXYZ(p)), TOL_PROJECTION);
    }
}
