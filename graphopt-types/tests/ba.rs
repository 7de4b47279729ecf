//! Bundle-adjustment types: analytic Jacobians of every projection edge against central
//! differences at random states, the manifold laws of `VertexBalCamera`, and the g2o tags
//! `PARAMS_CAMERAPARAMETERS`, `EDGE_PROJECT_XYZ2UV:EXPMAP`, `EDGE_PROJECT_XYZ2UVU:EXPMAP`.

use graphopt_core::{numeric_jacobian, Edge, Graph, Vertex};
use graphopt_types::io::g2o::Tags;
use graphopt_types::sba::{rodrigues, set_camera_parameters};
use graphopt_types::se3::{so3_exp, SE3};
use graphopt_types::testing::{
    check_edge_jacobian, check_manifold, random_se3, random_unit_vector,
};
use graphopt_types::{
    CameraParameters, EdgeBalProjection, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU, G2oGraph, Manifold,
    VertexBalCamera, VertexPointXYZ, VertexSE3Expmap,
};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Number of random states of every Jacobian check.
const STATES: usize = 200;

fn random_bal_camera(rng: &mut impl Rng) -> VertexBalCamera {
    let r = random_unit_vector(rng) * rng.gen_range(0.0..3.0);
    let t = Vector3::new(
        rng.gen_range(-5.0..5.0),
        rng.gen_range(-5.0..5.0),
        rng.gen_range(-5.0..5.0),
    );
    VertexBalCamera::new(
        r,
        t,
        rng.gen_range(300.0..1000.0),
        rng.gen_range(-0.3..0.3),
        rng.gen_range(-0.1..0.1),
    )
}

/// A world point at depth 2..10 in front of the camera (`Pz < 0`), within a 60° cone.
fn point_in_front(rng: &mut impl Rng, cam: &VertexBalCamera) -> VertexPointXYZ {
    let z = -rng.gen_range(2.0..10.0);
    let pc = Vector3::new(
        rng.gen_range(-0.6..0.6) * z,
        rng.gen_range(-0.6..0.6) * z,
        z,
    );
    VertexPointXYZ(cam.rotation_matrix().transpose() * (pc - cam.translation()))
}

#[test]
fn rodrigues_matches_the_quaternion_exponential() {
    let mut rng = StdRng::seed_from_u64(1);
    for k in 0..200 {
        let angle = if k < 20 {
            1e-9 * k as f64
        } else {
            rng.gen_range(0.0..3.1)
        };
        let r = random_unit_vector(&mut rng) * angle;
        let a = rodrigues(&r);
        let b = so3_exp(&r).to_rotation_matrix().into_inner();
        assert!((a - b).amax() < 1e-14, "r = {r:?}: {a} vs {b}");
        assert!((a.transpose() * a - Matrix3::identity()).amax() < 1e-14);
    }
}

#[test]
fn bal_camera_manifold_laws() {
    let mut rng = StdRng::seed_from_u64(2);
    let samples: Vec<VertexBalCamera> = (0..30).map(|_| random_bal_camera(&mut rng)).collect();
    let deltas = graphopt_types::testing::random_deltas(&mut rng, 9, 20, 0.3);
    check_manifold(&samples, &deltas, 1e-9);
}

#[test]
fn bal_camera_update_is_left_multiplicative_on_the_rotation() {
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..50 {
        let c = random_bal_camera(&mut rng);
        let d: Vec<f64> = (0..9).map(|_| rng.gen_range(-0.2..0.2)).collect();
        let mut n = c;
        n.oplus(&d);
        let expect = rodrigues(&Vector3::new(d[0], d[1], d[2])) * c.rotation_matrix();
        assert!((n.rotation_matrix() - expect).amax() < 1e-13);
        assert!(n.rotation_vector().norm() <= std::f64::consts::PI + 1e-12);
        let (p, q) = (c.params(), n.params());
        for k in 3..9 {
            assert_eq!(q[k], p[k] + d[k], "parameter {k} is additive");
        }
        assert_eq!(VertexBalCamera::from_params(&n.params()), n);
    }
}

#[test]
fn bal_projection_is_the_published_model() {
    // P = R X + t, p = −P.xy/P.z, ρ = 1 + k1 |p|² + k2 |p|⁴, π = f ρ p: checked by hand.
    let c = VertexBalCamera::new(
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        Vector3::new(1.0, 2.0, -3.0),
        100.0,
        0.1,
        0.01,
    );
    let x = Vector3::new(1.0, 0.0, -1.0);
    // R = rotation by 90° about z: (1, 0, -1) -> (0, 1, -1); P = (1, 3, -4).
    let (px, py) = (1.0 / 4.0, 3.0 / 4.0);
    let r2: f64 = px * px + py * py;
    let rho = 1.0 + 0.1 * r2 + 0.01 * r2 * r2;
    let expect = Vector2::new(100.0 * rho * px, 100.0 * rho * py);
    assert!((c.project(&x) - expect).amax() < 1e-12);
    assert!((c.center() - (-(c.rotation_matrix().transpose() * c.translation()))).amax() < 1e-15);
    let mut g = Graph::new();
    let ci = g.add_vertex(c);
    let xi = g.add_vertex(VertexPointXYZ(x));
    let z = Vector2::new(3.0, -4.0);
    let e = EdgeBalProjection::new(ci, xi, z);
    assert_eq!(e.error((&c, &VertexPointXYZ(x))), expect - z);
    assert_eq!(*e.information(), Matrix2::identity());
    g.add_edge(e).unwrap();
    assert!((g.chi2() - (expect - z).norm_squared()).abs() < 1e-9);
}

#[test]
fn bal_projection_jacobian_matches_central_differences() {
    let mut rng = StdRng::seed_from_u64(4);
    let mut g = Graph::new();
    let ci = g.add_vertex(VertexBalCamera::default());
    let xi = g.add_vertex(VertexPointXYZ::default());
    let mut worst_abs = 0.0f64;
    let mut worst_rel = 0.0f64;
    for _ in 0..STATES {
        let c = random_bal_camera(&mut rng);
        let x = point_in_front(&mut rng, &c);
        let z = c.project(&x.0) + Vector2::new(rng.gen_range(-5.0..5.0), rng.gen_range(-5.0..5.0));
        let e = EdgeBalProjection::new(ci, xi, z);
        let dev = check_edge_jacobian(&e, (&c, &x), 1e-6);
        let num = numeric_jacobian(&e, (&c, &x));
        worst_abs = worst_abs.max(dev);
        worst_rel = worst_rel.max(dev / num.amax());
    }
    eprintln!(
        "EdgeBalProjection: {STATES} states, max |J − J_num| = {worst_abs:.2e} \
         ({worst_rel:.2e} relative to max |J_num|)"
    );
    assert!(worst_rel < 1e-7);
}

#[test]
fn bal_projection_jacobian_handles_points_behind_and_near_identity() {
    // Behind the camera (Pz > 0), and rotations near zero (the Taylor branch of Rodrigues).
    let mut rng = StdRng::seed_from_u64(5);
    let mut g = Graph::new();
    let ci = g.add_vertex(VertexBalCamera::default());
    let xi = g.add_vertex(VertexPointXYZ::default());
    for k in 0..STATES {
        let mut c = random_bal_camera(&mut rng);
        if k % 2 == 0 {
            let p = c.params();
            c = VertexBalCamera::new(
                random_unit_vector(&mut rng) * 1e-4,
                Vector3::new(p[3], p[4], p[5]),
                p[6],
                p[7],
                p[8],
            );
        }
        let mut x = point_in_front(&mut rng, &c);
        if k % 3 == 0 {
            // Mirror through the camera centre: now Pz > 0.
            x = VertexPointXYZ(2.0 * c.center() - x.0);
            assert!(c.to_camera(&x.0).z > 0.0);
        }
        let e = EdgeBalProjection::new(ci, xi, Vector2::new(10.0, -20.0));
        check_edge_jacobian(&e, (&c, &x), 1e-6);
    }
}

fn random_pose_and_point(rng: &mut impl Rng) -> (VertexSE3Expmap, VertexPointXYZ) {
    let t = random_se3(rng, 5.0, 3.0);
    let pc = Vector3::new(
        rng.gen_range(-2.0..2.0),
        rng.gen_range(-2.0..2.0),
        rng.gen_range(2.0..10.0),
    );
    (VertexSE3Expmap(t), VertexPointXYZ(t.inverse_transform(&pc)))
}

#[test]
fn pinhole_jacobians_match_central_differences() {
    let mut rng = StdRng::seed_from_u64(6);
    let mut g = Graph::new();
    let xi = g.add_vertex(VertexPointXYZ::default());
    let ti = g.add_vertex(VertexSE3Expmap::default());
    let (mut worst_mono, mut worst_stereo) = (0.0f64, 0.0f64);
    for k in 0..STATES {
        let (t, x) = random_pose_and_point(&mut rng);
        let mut cam = CameraParameters::new(
            rng.gen_range(300.0..800.0),
            rng.gen_range(200.0..400.0),
            rng.gen_range(150.0..300.0),
            rng.gen_range(0.05..0.5),
        );
        if k % 2 == 1 {
            cam.fy = cam.fx * rng.gen_range(0.9..1.1);
        }
        let mono = EdgeProjectXYZ2UV::new(
            xi,
            ti,
            Vector2::new(320.0, 240.0),
            Matrix2::identity(),
            0,
            cam,
        );
        let dev = check_edge_jacobian(&mono, (&x, &t), 1e-6);
        worst_mono = worst_mono.max(dev / numeric_jacobian(&mono, (&x, &t)).amax());
        let stereo = EdgeProjectXYZ2UVU::new(
            xi,
            ti,
            Vector3::new(320.0, 240.0, 300.0),
            Matrix3::identity(),
            0,
            cam,
        );
        let dev = check_edge_jacobian(&stereo, (&x, &t), 1e-6);
        worst_stereo = worst_stereo.max(dev / numeric_jacobian(&stereo, (&x, &t)).amax());
    }
    eprintln!(
        "{STATES} states: EdgeProjectXYZ2UV max relative deviation {worst_mono:.2e}, \
         EdgeProjectXYZ2UVU {worst_stereo:.2e}"
    );
    assert!(worst_mono < 1e-7 && worst_stereo < 1e-7);
}

#[test]
fn pinhole_errors_follow_g2o() {
    // A camera at the origin (identity world-to-camera) looking down +z.
    let cam = CameraParameters::new(500.0, 320.0, 240.0, 0.1);
    let mut g = Graph::new();
    let x = VertexPointXYZ::new(0.2, -0.1, 2.0);
    let t = VertexSE3Expmap::default();
    let xi = g.add_vertex(x);
    let ti = g.add_vertex(t);
    let z = Vector2::new(370.0, 215.0);
    let e = EdgeProjectXYZ2UV::new(xi, ti, z, Matrix2::identity(), 0, cam);
    // u = 500·0.1 + 320 = 370, v = 500·(−0.05) + 240 = 215: zero error.
    assert!(e.error((&x, &t)).amax() < 1e-12);
    let s = EdgeProjectXYZ2UVU::new(
        xi,
        ti,
        Vector3::new(371.0, 215.0, 345.0),
        Matrix3::identity(),
        0,
        cam,
    );
    // u_right = 500·(0.2 − 0.1)/2 + 320 = 345; error = measurement − prediction.
    let err = s.error((&x, &t));
    assert!((err - Vector3::new(1.0, 0.0, 0.0)).amax() < 1e-12, "{err}");
}

const G2O_TEXT: &str = "\
PARAMS_CAMERAPARAMETERS 0 500 320 240 0.1
VERTEX_TRACKXYZ 10 0.2 -0.1 2
VERTEX_SE3:EXPMAP 20 0 0 0 0 0 0 1
VERTEX_SE3:EXPMAP 21 0.5 0 0 0 0 0.0998334166468282 0.995004165278026
FIX 20
EDGE_PROJECT_XYZ2UV:EXPMAP 10 20 0 371 215 1 0 1
EDGE_PROJECT_XYZ2UV:EXPMAP 10 21 0 300.5 230.25 2 0.5 3
EDGE_PROJECT_XYZ2UVU:EXPMAP 10 20 0 370 216 345 1 0 0 1 0 4
";

#[test]
fn g2o_tags_read_and_round_trip() {
    let tags = Tags::standard();
    let g = G2oGraph::parse(G2O_TEXT).unwrap_or_else(|e| panic!("{e}"));
    assert!(g.skipped.is_empty(), "{:?}", g.skipped);
    let mono = g.graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>();
    let stereo = g.graph.edges_of::<EdgeProjectXYZ2UVU, 3, 9>();
    assert_eq!((mono.len(), stereo.len()), (2, 1));
    assert_eq!(
        mono[0].camera,
        CameraParameters::new(500.0, 320.0, 240.0, 0.1)
    );
    assert_eq!(mono[1].information, Matrix2::new(2.0, 0.5, 0.5, 3.0));
    assert_eq!(
        stereo[0].information,
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 4.0))
    );
    // chi2: mono 0 has error (1, 0); stereo has error (0, 1, 0) with weight 1.
    let x = g.graph.vertex(g.id::<VertexPointXYZ>(10).unwrap());
    let t1 = g.graph.vertex(g.id::<VertexSE3Expmap>(21).unwrap());
    let e1 = mono[1].error((x, t1));
    let expect = 1.0 + e1.dot(&(mono[1].information * e1)) + 1.0;
    assert!((g.graph.chi2() - expect).abs() < 1e-9 * expect);

    let (text, unwritten) = g.to_text(&tags);
    assert_eq!(unwritten, 0);
    let back = G2oGraph::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back.graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>(), mono);
    assert_eq!(back.graph.edges_of::<EdgeProjectXYZ2UVU, 3, 9>(), stereo);
    assert_eq!(back.context.params, g.context.params);
    assert_eq!(back.to_text(&tags).0, text);
    assert!(
        text.starts_with("PARAMS_CAMERAPARAMETERS 0 500 320 240 0.1\n"),
        "{text}"
    );
}

#[test]
fn g2o_edges_built_in_code_round_trip() {
    let mut rng = StdRng::seed_from_u64(7);
    let mut g = G2oGraph::new();
    let cam = CameraParameters::new(450.5, 321.25, 239.75, 0.12);
    set_camera_parameters(&mut g, 3, &cam).unwrap();
    let mut odd = cam;
    odd.fy += 1.0;
    assert!(set_camera_parameters(&mut g, 4, &odd).is_err());
    assert!(!g.context.params.contains_key(&4));
    let poses: Vec<_> = (0..3)
        .map(|i| g.add_vertex(100 + i, VertexSE3Expmap(random_se3(&mut rng, 2.0, 1.0))))
        .collect();
    for j in 0..5 {
        let (_, x) = random_pose_and_point(&mut rng);
        let xi = g.add_vertex(j, x);
        for &p in &poses {
            let z = Vector2::new(rng.gen_range(0.0..640.0), rng.gen_range(0.0..480.0));
            g.graph
                .add_edge(EdgeProjectXYZ2UV::new(
                    xi,
                    p,
                    z,
                    Matrix2::identity() * 0.25,
                    3,
                    cam,
                ))
                .unwrap();
            let z3 = Vector3::new(z.x, z.y, z.x - 10.0 * rng.gen::<f64>());
            g.graph
                .add_edge(EdgeProjectXYZ2UVU::new(
                    xi,
                    p,
                    z3,
                    Matrix3::identity(),
                    3,
                    cam,
                ))
                .unwrap();
        }
    }
    let chi2 = g.graph.chi2();
    let tags = Tags::standard();
    let (text, unwritten) = g.to_text(&tags);
    assert_eq!(unwritten, 0);
    let back = G2oGraph::parse(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.graph.chi2(), chi2);
    assert_eq!(
        back.graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>(),
        g.graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>()
    );
    for p in &poses {
        let a = g.graph.vertex(*p).0;
        let b = back
            .graph
            .vertex(back.id::<VertexSE3Expmap>(g.file_id(*p)).unwrap())
            .0;
        assert!((a.translation() - b.translation()).amax() < 1e-12);
        assert!(a.rotation().angle_to(b.rotation()) < 1e-12);
    }
}

#[test]
fn g2o_edges_need_a_defined_camera() {
    let cases = [
        // Parameter id not defined.
        (
            "VERTEX_TRACKXYZ 1 0 0 1\nVERTEX_SE3:EXPMAP 2 0 0 0 0 0 0 1\n\
             EDGE_PROJECT_XYZ2UV:EXPMAP 1 2 7 1 2 1 0 1\n",
            3,
            "7",
            "not defined",
        ),
        // Parameter of another kind.
        (
            "PARAMS_SE3OFFSET 7 0 0 0 0 0 0 1\nVERTEX_TRACKXYZ 1 0 0 1\n\
             VERTEX_SE3:EXPMAP 2 0 0 0 0 0 0 1\nEDGE_PROJECT_XYZ2UV:EXPMAP 1 2 7 1 2 1 0 1\n",
            4,
            "7",
            "PARAMS_SE3OFFSET",
        ),
        // Vertices in the wrong order (g2o's order is point, pose).
        (
            "PARAMS_CAMERAPARAMETERS 0 1 0 0 0.5\nVERTEX_TRACKXYZ 1 0 0 1\n\
             VERTEX_SE3:EXPMAP 2 0 0 0 0 0 0 1\nEDGE_PROJECT_XYZ2UVU:EXPMAP 2 1 0 1 2 3 1 0 0 1 0 1\n",
            4,
            "2",
            "VertexPointXYZ",
        ),
        // Duplicate parameter id.
        (
            "PARAMS_CAMERAPARAMETERS 0 1 0 0 0.5\nPARAMS_CAMERAPARAMETERS 0 1 0 0 0.5\n",
            2,
            "0",
            "already defined",
        ),
        // Short parameter line.
        ("PARAMS_CAMERAPARAMETERS 0 1 0 0\n", 1, "", "baseline"),
        // Information not positive semi-definite.
        (
            "PARAMS_CAMERAPARAMETERS 0 1 0 0 0.5\nVERTEX_TRACKXYZ 1 0 0 1\n\
             VERTEX_SE3:EXPMAP 2 0 0 0 0 0 0 1\nEDGE_PROJECT_XYZ2UV:EXPMAP 1 2 0 1 2 1 5 1\n",
            4,
            "1",
            "positive semi-definite",
        ),
    ];
    for (text, line, token, what) in cases {
        let err = match G2oGraph::parse(text) {
            Err(e) => e,
            Ok(_) => panic!("accepted:\n{text}"),
        };
        assert_eq!(err.line, line, "{err}");
        assert_eq!(err.token, token, "{err}");
        assert!(err.expected.contains(what), "{err}");
    }
}

#[test]
fn bal_edge_round_trips_a_perturbation_through_se3() {
    // The BAL camera and an SE3 world-to-camera pose describe the same rigid motion.
    let mut rng = StdRng::seed_from_u64(8);
    for _ in 0..20 {
        let c = random_bal_camera(&mut rng);
        let t = SE3::new(c.translation(), so3_exp(&c.rotation_vector()));
        let x = Vector3::new(rng.gen(), rng.gen(), rng.gen());
        assert!((t.transform(&x) - c.to_camera(&x)).amax() < 1e-12);
    }
    let c = VertexBalCamera::default();
    assert_eq!(c.ominus(&c), [0.0; 9]);
}
