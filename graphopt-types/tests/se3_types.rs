//! The 3D types from outside the crate, as a user sees them: manifold laws for every vertex
//! type, every analytic Jacobian against central differences, g2o I/O round trips and errors.

use graphopt_core::{Edge, Graph, Optimizer, Options, Vertex};
use graphopt_types::sim::world3d;
use graphopt_types::slam3d::set_se3_offset;
use graphopt_types::testing::{
    check_edge_jacobian, check_exp_log, check_manifold, random_deltas, random_se3,
};
use graphopt_types::{
    EdgePointXYZ, EdgeSE3, EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior, G2oGraph, Manifold, Tags,
    VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, VertexSE3Expmap, SE3,
};
use nalgebra::{Isometry3, Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn rng() -> StdRng {
    StdRng::seed_from_u64(20240611)
}

fn spd6(rng: &mut StdRng) -> Matrix6<f64> {
    let a = Matrix6::from_fn(|_, _| rng.gen_range(-1.0..1.0));
    a * a.transpose() + Matrix6::identity()
}

fn spd3(rng: &mut StdRng) -> Matrix3<f64> {
    let a = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
    a * a.transpose() + Matrix3::identity()
}

#[test]
fn manifold_laws_hold_for_every_vertex_type() {
    let mut r = rng();
    let poses: Vec<SE3> = (0..20).map(|_| random_se3(&mut r, 10.0, 3.1)).collect();
    // Increments well inside the charts, including tiny ones across the series thresholds.
    let mut d6 = random_deltas(&mut r, 6, 20, 0.3);
    d6.extend(random_deltas(&mut r, 6, 5, 1e-7));
    check_manifold(
        &poses.iter().map(|p| VertexSE3(*p)).collect::<Vec<_>>(),
        &d6,
        1e-12,
    );
    check_manifold(
        &poses
            .iter()
            .map(|p| VertexSE3Expmap(*p))
            .collect::<Vec<_>>(),
        &d6,
        1e-12,
    );
    let points: Vec<VertexPointXYZ> = (0..10)
        .map(|_| VertexPointXYZ::new(r.gen_range(-9.0..9.0), r.gen(), r.gen()))
        .collect();
    check_manifold(&points, &random_deltas(&mut r, 3, 10, 2.0), 1e-12);
    let se2: Vec<VertexSE2> = (0..10)
        .map(|_| VertexSE2::new(r.gen(), r.gen(), r.gen_range(-3.0..3.0)))
        .collect();
    check_manifold(&se2, &random_deltas(&mut r, 3, 10, 0.5), 1e-12);
    let xy: Vec<VertexPointXY> = (0..5)
        .map(|_| VertexPointXY::new(r.gen(), r.gen()))
        .collect();
    check_manifold(&xy, &random_deltas(&mut r, 2, 5, 1.0), 1e-12);
}

#[test]
fn se3_oplus_conventions() {
    // VertexSE3: right update in the body frame, half-angle quaternion coordinates.
    let x = VertexSE3::from(Isometry3::new(
        Vector3::new(1.0, 2.0, 3.0),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    ));
    let mut y = x;
    y.oplus(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((y.0.translation() - Vector3::new(1.0, 3.0, 3.0)).amax() < 1e-12);
    let mut z = x;
    let h = (0.1f64).sin();
    z.oplus(&[0.0, 0.0, 0.0, 0.0, 0.0, h]);
    let angle = z.0.rotation().angle_to(x.0.rotation());
    assert!((angle - 0.2).abs() < 1e-12, "{angle}");
    // VertexSE3Expmap: left update exp([ω; υ]) T.
    let mut e = VertexSE3Expmap(x.0);
    e.oplus(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    assert!((e.0.translation() - Vector3::new(2.0, 2.0, 3.0)).amax() < 1e-12);
    let mut e = VertexSE3Expmap(x.0);
    e.oplus(&[0.0, 0.0, std::f64::consts::PI, 0.0, 0.0, 0.0]);
    assert!((e.0.translation() - Vector3::new(-1.0, -2.0, 3.0)).amax() < 1e-12);
    // Re-normalization keeps the rotation unit after many updates.
    let mut w = x;
    for k in 0..10_000 {
        let s = if k % 2 == 0 { 0.3 } else { -0.29 };
        w.oplus(&[0.0, 0.0, 0.0, s, -s, 0.5 * s]);
    }
    assert!((w.0.rotation().quaternion().norm() - 1.0).abs() < 1e-15);
}

#[test]
fn exp_and_log_are_inverse() {
    let mut r = rng();
    let mut xis: Vec<Vector6<f64>> = (0..50)
        .map(|_| {
            let w = graphopt_types::testing::random_unit_vector(&mut r) * r.gen_range(0.0..3.1);
            let u = Vector3::new(r.gen(), r.gen(), r.gen()) * 5.0;
            Vector6::new(w.x, w.y, w.z, u.x, u.y, u.z)
        })
        .collect();
    for s in [
        0.0,
        1e-14,
        1e-9,
        1e-5,
        9.99e-3,
        1.001e-2,
        std::f64::consts::PI - 1e-6,
    ] {
        xis.push(
            Vector6::new(0.48, -0.6, 0.64, 1.0, 2.0, 3.0)
                .component_mul(&Vector6::new(s, s, s, 1.0, 1.0, 1.0)),
        );
    }
    let ts: Vec<SE3> = (0..50)
        .map(|_| random_se3(&mut r, 20.0, std::f64::consts::PI - 1e-6))
        .collect();
    check_exp_log(&xis, &ts, 1e-12);
}

#[test]
fn analytic_jacobians_match_central_differences() {
    let mut r = rng();
    let mut g = Graph::new();
    let a = g.add_vertex(VertexSE3::default());
    let b = g.add_vertex(VertexSE3::default());
    let p = g.add_vertex(VertexPointXYZ::default());
    let q = g.add_vertex(VertexPointXYZ::default());
    let ea = g.add_vertex(VertexSE3Expmap::default());
    let eb = g.add_vertex(VertexSE3Expmap::default());
    let mut worst = 0.0f64;
    for trial in 0..200 {
        // Poses with large and tiny relative rotations, measurements far from and close to
        // the estimates (errors large and small).
        let angle = if trial % 4 == 0 { 1e-4 } else { 3.0 };
        let xa = VertexSE3(random_se3(&mut r, 5.0, 3.1));
        let xb = VertexSE3(xa.0 * random_se3(&mut r, 3.0, angle));
        let z = if trial % 3 == 0 {
            xa.0.inverse() * xb.0 * random_se3(&mut r, 0.01, 1e-3)
        } else {
            random_se3(&mut r, 3.0, 2.5)
        };
        let edge = EdgeSE3::new(a, b, z, spd6(&mut r));
        worst = worst.max(check_edge_jacobian(&edge, (&xa, &xb), 1e-7));

        let off = random_se3(&mut r, 0.5, 1.5);
        let prior = EdgeSE3Prior::new(a, random_se3(&mut r, 5.0, 3.0), spd6(&mut r), 3, off);
        worst = worst.max(check_edge_jacobian(&prior, (&xa,), 1e-7));

        let pt = VertexPointXYZ(xa.0.transform(&Vector3::new(r.gen(), r.gen(), 4.0)));
        let obs = EdgeSE3PointXYZ::new(
            a,
            p,
            Vector3::new(r.gen(), r.gen(), r.gen()),
            spd3(&mut r),
            0,
            off,
        );
        worst = worst.max(check_edge_jacobian(&obs, (&xa, &pt), 1e-7));

        let pt2 = VertexPointXYZ::new(r.gen(), r.gen(), r.gen());
        let diff = EdgePointXYZ::new(p, q, Vector3::new(r.gen(), r.gen(), r.gen()), spd3(&mut r));
        worst = worst.max(check_edge_jacobian(&diff, (&pt, &pt2), 1e-7));

        let ta = VertexSE3Expmap(xa.0);
        let tb = VertexSE3Expmap(xb.0);
        // Keep log(Tⱼ⁻¹ C Tᵢ) away from a rotation of π, where log is not differentiable.
        let c = tb.0 * random_se3(&mut r, 1.0, 2.0) * ta.0.inverse();
        let ex = EdgeSE3Expmap::new(ea, eb, c, spd6(&mut r));
        worst = worst.max(check_edge_jacobian(&ex, (&ta, &tb), 1e-7));
    }
    eprintln!("largest Jacobian deviation from central differences: {worst:e}");
}

#[test]
fn edge_errors_follow_g2o_definitions() {
    let mut r = rng();
    let mut g = Graph::new();
    let a = g.add_vertex(VertexSE3::default());
    let b = g.add_vertex(VertexSE3::default());
    let xa = VertexSE3(random_se3(&mut r, 5.0, 3.0));
    let xb = VertexSE3(random_se3(&mut r, 5.0, 3.0));
    // Zero at the measured relative pose, and the sign convention qw ≥ 0 on D.
    let exact = EdgeSE3::new(a, b, xa.0.inverse() * xb.0, Matrix6::identity());
    assert!(exact.error((&xa, &xb)).amax() < 1e-12);
    let z = random_se3(&mut r, 1.0, 3.0);
    let edge = EdgeSE3::new(a, b, z, Matrix6::identity());
    let d = z.inverse() * xa.0.inverse() * xb.0;
    let e = edge.error((&xa, &xb));
    let q = d.rotation();
    let s = q.w.signum();
    let expect = Vector6::new(
        d.translation().x,
        d.translation().y,
        d.translation().z,
        s * q.i,
        s * q.j,
        s * q.k,
    );
    assert!((e - expect).amax() < 1e-12);
    // Expmap: g2o's log(Tⱼ⁻¹ C Tᵢ).
    let ta = VertexSE3Expmap(xa.0);
    let tb = VertexSE3Expmap(xb.0);
    let c = random_se3(&mut r, 1.0, 1.0);
    let ex = EdgeSE3Expmap::new(g.add_vertex(ta), g.add_vertex(tb), c, Matrix6::identity());
    assert!((ex.error((&ta, &tb)) - (tb.0.inverse() * c * ta.0).log()).amax() < 1e-12);
}

const SAMPLE: &str = "\
PARAMS_SE3OFFSET 0 0 0 0 0 0 0 1
PARAMS_SE3OFFSET 7 0.1 -0.2 0.3 0.0 0.0 0.382683432365 0.923879532511
VERTEX_SE3:QUAT 10 0 0 0 0 0 0 1
VERTEX_SE3:QUAT 11 1 0.5 -0.25 0.1 0.2 0.3 0.927361849549
VERTEX_TRACKXYZ 20 1 2 3
VERTEX_TRACKXYZ 21 -1 2 5
VERTEX_SE3:EXPMAP 30 1 2 3 0 0 0.6 0.8
VERTEX_SE3:EXPMAP 31 0 1 0 0.1 0 0 0.994987437107
FIX 10
EDGE_SE3:QUAT 10 11 1 0.5 -0.25 0.1 0.2 0.3 0.927361849549 10 0 0 0 0 0 10 0 0 0 0 10 0 0 0 40 0 0 40 0 40
EDGE_SE3_PRIOR 11 7 1 0.4 -0.2 0.1 0.2 0.3 0.927361849549 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
EDGE_SE3_TRACKXYZ 10 20 0 1.1 2 3 1 0 0 1 0 1
EDGE_SE3_TRACKXYZ 11 21 7 -2 1 5 2 0.5 0 2 0 2
EDGE_POINTXYZ 20 21 -2 0 2 1 0 0 1 0 1
EDGE_SE3:EXPMAP 30 31 0.5 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
";

#[test]
fn g2o_round_trip_of_every_3d_tag() {
    let tags = Tags::standard();
    let g = G2oGraph::parse(SAMPLE).expect("sample parses");
    assert!(g.skipped.is_empty(), "{:?}", g.skipped);
    assert_eq!(g.graph.num_vertices(), 6);
    assert_eq!(g.graph.num_edges(), 6);
    assert_eq!(g.context.params.len(), 2);
    assert!(g.graph.is_fixed(g.by_id[&10]));
    let prior = &g.graph.edges_of::<EdgeSE3Prior, 6, 6>()[0];
    assert_eq!(prior.offset_id, 7);
    assert!((prior.offset.translation() - Vector3::new(0.1, -0.2, 0.3)).amax() < 1e-15);
    let (text, unwritten) = g.to_text(&tags);
    assert_eq!(unwritten, 0);
    let h = G2oGraph::parse(&text).expect("written text parses");
    let (text2, _) = h.to_text(&tags);
    // Bit for bit, except the expmap lines: their poses are inverted on read and on write (the
    // file holds camera-to-world), which is exact only to rounding; they are compared below.
    let exact = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| !l.contains(":EXPMAP"))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(exact(&text).len(), 12);
    assert_eq!(
        exact(&text),
        exact(&text2),
        "write(read(write(g))) differs from write(g)"
    );
    // read(write(g)) == g, element by element.
    assert_eq!(g.file_ids, h.file_ids);
    assert_eq!(g.context.params, h.context.params);
    assert_eq!(
        g.graph.vertices_of::<VertexSE3>(),
        h.graph.vertices_of::<VertexSE3>()
    );
    assert_eq!(
        g.graph.vertices_of::<VertexPointXYZ>(),
        h.graph.vertices_of::<VertexPointXYZ>()
    );
    assert_eq!(
        g.graph.edges_of::<EdgeSE3, 6, 12>(),
        h.graph.edges_of::<EdgeSE3, 6, 12>()
    );
    assert_eq!(
        g.graph.edges_of::<EdgeSE3Prior, 6, 6>(),
        h.graph.edges_of::<EdgeSE3Prior, 6, 6>()
    );
    assert_eq!(
        g.graph.edges_of::<EdgeSE3PointXYZ, 3, 9>(),
        h.graph.edges_of::<EdgeSE3PointXYZ, 3, 9>()
    );
    assert_eq!(
        g.graph.edges_of::<EdgePointXYZ, 3, 6>(),
        h.graph.edges_of::<EdgePointXYZ, 3, 6>()
    );
    // Expmap poses are inverted on read and write (the file holds camera-to-world): equal to
    // rounding.
    for (a, b) in g
        .graph
        .vertices_of::<VertexSE3Expmap>()
        .iter()
        .zip(h.graph.vertices_of::<VertexSE3Expmap>())
    {
        assert!(a.ominus(b).iter().all(|v| v.abs() < 1e-15));
    }
    let (ea, eb) = (
        &g.graph.edges_of::<EdgeSE3Expmap, 6, 12>()[0],
        &h.graph.edges_of::<EdgeSE3Expmap, 6, 12>()[0],
    );
    assert_eq!(ea.information, eb.information);
    assert!((ea.measurement.inverse() * eb.measurement).log().amax() < 1e-15);
    assert!((g.graph.chi2() - h.graph.chi2()).abs() <= 1e-12 * g.graph.chi2());
    // VERTEX_SE3:EXPMAP stores camera-to-world: the estimate is its inverse.
    let cam = g.graph.vertices_of::<VertexSE3Expmap>()[0];
    assert!((cam.0.inverse().translation() - Vector3::new(1.0, 2.0, 3.0)).amax() < 1e-12);
}

#[test]
fn quaternions_are_normalized_and_bad_ones_rejected() {
    let g = G2oGraph::parse("VERTEX_SE3:QUAT 0 1 2 3 0 0 0 1.0004\n").expect("near-unit is fine");
    let v = g.graph.vertices_of::<VertexSE3>()[0];
    assert!((v.0.rotation().quaternion().norm() - 1.0).abs() < 1e-15);
    for (text, line, token) in [
        ("VERTEX_SE3:QUAT 0 1 2 3 0 0 0 1.01\n", 1, "0"),
        ("\nVERTEX_SE3:QUAT 0 1 2 3 0 0 0 0\n", 2, "0"),
        (
            "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 0 0 0 0 0 0 1\n\
             EDGE_SE3:QUAT 0 1 0 0 0 2 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n",
            3,
            "2",
        ),
        ("PARAMS_SE3OFFSET 0 0 0 0 0.5 0.5 0.5 0.1\n", 1, "0.5"),
        ("VERTEX_SE3:EXPMAP 0 1 2 3 nan 0 0 1\n", 1, "nan"),
    ] {
        let err = match G2oGraph::parse(text) {
            Ok(_) => panic!("accepted {text:?}"),
            Err(e) => e,
        };
        assert_eq!(err.line, line, "{text:?}: {err}");
        assert_eq!(err.token, token, "{text:?}: {err}");
    }
}

#[test]
fn parameter_errors_name_the_line_and_token() {
    let base = "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_TRACKXYZ 1 1 2 3\n";
    let undefined = format!("{base}EDGE_SE3_TRACKXYZ 0 1 4 1 2 3 1 0 0 1 0 1\n");
    let err = G2oGraph::parse(&undefined)
        .err()
        .expect("undefined parameter");
    assert_eq!((err.line, err.token.as_str()), (3, "4"));
    assert!(err.expected.contains("PARAMS_SE3OFFSET"), "{err}");
    let dup = "PARAMS_SE3OFFSET 0 0 0 0 0 0 0 1\nPARAMS_SE3OFFSET 0 0 0 0 0 0 0 1\n";
    let err = G2oGraph::parse(dup).err().expect("duplicate parameter");
    assert_eq!((err.line, err.token.as_str()), (2, "0"));
    let not_psd = format!(
        "PARAMS_SE3OFFSET 0 0 0 0 0 0 0 1\n{base}EDGE_SE3_TRACKXYZ 0 1 0 1 2 3 1 0 0 -1 0 1\n"
    );
    let err = G2oGraph::parse(&not_psd).err().expect("not PSD");
    assert_eq!(err.line, 4);
}

#[test]
fn edges_built_in_code_write_their_parameters() {
    let mut g = G2oGraph::new();
    let x = g.add_vertex(0, VertexSE3::default());
    let p = g.add_vertex(1, VertexPointXYZ::new(1.0, 2.0, 3.0));
    let off = SE3::new(
        Vector3::new(0.0, 0.0, 0.5),
        UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
    );
    set_se3_offset(&mut g, 5, &off);
    let e = EdgeSE3PointXYZ::new(
        x,
        p,
        Vector3::new(1.0, 2.0, 2.0),
        Matrix3::identity(),
        5,
        off,
    );
    g.graph.add_edge(e).unwrap();
    let (text, _) = g.to_text(&Tags::standard());
    assert!(text.starts_with("PARAMS_SE3OFFSET 5 "), "{text}");
    let h = G2oGraph::parse(&text).unwrap();
    assert_eq!(
        g.graph.edges_of::<EdgeSE3PointXYZ, 3, 9>(),
        h.graph.edges_of::<EdgeSE3PointXYZ, 3, 9>()
    );
}

#[test]
fn landmarks_with_offsets_and_priors_converge_to_the_truth() {
    // A small SLAM problem with every 3D edge type, noise-free measurements and a perturbed
    // initial estimate: LM must drive chi2 to zero and recover the truth.
    let mut r = rng();
    let mut g = G2oGraph::new();
    let off = random_se3(&mut r, 0.3, 0.5);
    set_se3_offset(&mut g, 1, &off);
    let truth: Vec<SE3> = (0..6)
        .map(|k| SE3::exp(&Vector6::new(0.0, 0.0, 0.3 * k as f64, k as f64, 0.0, 0.0)))
        .collect();
    let points: Vec<Vector3<f64>> = (0..8)
        .map(|_| {
            Vector3::new(
                r.gen_range(0.0..5.0),
                r.gen_range(-2.0..2.0),
                r.gen_range(1.0..3.0),
            )
        })
        .collect();
    let poses: Vec<_> = truth
        .iter()
        .enumerate()
        .map(|(k, t)| g.add_vertex(k as i64, VertexSE3(*t * random_se3(&mut r, 0.2, 0.1))))
        .collect();
    let pts: Vec<_> = points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            g.add_vertex(
                100 + k as i64,
                VertexPointXYZ(p + Vector3::new(0.1, -0.1, 0.2)),
            )
        })
        .collect();
    let info6 = Matrix6::identity() * 10.0;
    g.graph
        .add_edge(EdgeSE3Prior::new(poses[0], truth[0] * off, info6, 1, off))
        .unwrap();
    for k in 1..poses.len() {
        let z = truth[k - 1].inverse() * truth[k];
        g.graph
            .add_edge(EdgeSE3::new(poses[k - 1], poses[k], z, info6))
            .unwrap();
    }
    for (k, &x) in poses.iter().enumerate() {
        for (j, &p) in pts.iter().enumerate() {
            let z = (truth[k] * off).inverse_transform(&points[j]);
            g.graph
                .add_edge(EdgeSE3PointXYZ::new(x, p, z, Matrix3::identity(), 1, off))
                .unwrap();
        }
    }
    for j in 1..pts.len() {
        let z = points[j] - points[j - 1];
        g.graph
            .add_edge(EdgePointXYZ::new(
                pts[j - 1],
                pts[j],
                z,
                Matrix3::identity(),
            ))
            .unwrap();
    }
    let before = g.graph.chi2();
    let summary = Optimizer::new(Options {
        max_iterations: 50,
        ..Default::default()
    })
    .optimize(&mut g.graph)
    .expect("optimizes");
    assert!(before > 1.0, "{before}");
    assert!(
        summary.final_chi2 < 1e-16 * before.max(1.0) + 1e-18,
        "{summary:?}"
    );
    for (k, &x) in poses.iter().enumerate() {
        let d = VertexSE3(truth[k]).ominus(g.graph.vertex(x));
        assert!(d.iter().all(|v| v.abs() < 1e-8), "pose {k}: {d:?}");
    }
}

#[test]
fn simulated_sphere_optimizes_towards_the_truth() {
    let cfg = world3d::Sphere3dConfig {
        rings: 8,
        poses_per_ring: 12,
        radius: 10.0,
        ..Default::default()
    };
    let mut w = world3d::sphere(&cfg, 3);
    let before = world3d::rms_position_error(&w.graph.graph, &w.ground_truth);
    let summary = Optimizer::new(Options {
        max_iterations: 20,
        ..Default::default()
    })
    .optimize(&mut w.graph.graph)
    .expect("optimizes");
    let after = world3d::rms_position_error(&w.graph.graph, &w.ground_truth);
    assert!(summary.final_chi2 < summary.initial_chi2);
    // At the optimum chi2 is about the number of degrees of freedom (6 per edge minus 6 per
    // free pose), far below the dead-reckoning value.
    let dof = 6.0 * (w.odometry_edges + w.loop_closures) as f64 - 6.0 * 95.0;
    assert!(
        summary.final_chi2 < 2.0 * dof,
        "{} vs dof {dof}",
        summary.final_chi2
    );
    assert!(after < 0.5 * before, "rms {before} -> {after}");
    // The simulated file round-trips.
    let tags = Tags::standard();
    let (text, _) = w.graph.to_text(&tags);
    let back = G2oGraph::parse(&text).unwrap();
    assert_eq!(back.to_text(&tags).0, text);
    let mut grid = world3d::grid(&world3d::Grid3dConfig::default(), 5);
    let s = Optimizer::new(Options::default())
        .optimize(&mut grid.graph.graph)
        .unwrap();
    assert!(s.final_chi2 < 0.1 * s.initial_chi2, "{s:?}");
}
