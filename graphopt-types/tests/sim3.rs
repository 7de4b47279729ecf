//! Sim(3): the group's `exp`/`log` against an independent quadrature, the manifold laws of
//! `VertexSim3Expmap`, the autodiff Jacobian of `EdgeSim3` against central differences, the
//! g2o lines, and the scale-drifting loop optimized back to its ground truth.

use graphopt_core::nalgebra::{SMatrix, SVector, Vector3};
use graphopt_core::{Edge, Optimizer, Options, Vertex};
use graphopt_types::io::g2o::{G2oGraph, Tags};
use graphopt_types::se3::{quat_rotate, so3_exp};
use graphopt_types::sim::sim3::{scale_drifting_loop, Sim3LoopConfig};
use graphopt_types::sim3::group::w_coefficients;
use graphopt_types::testing::{check_edge_jacobian, check_manifold, random_deltas, random_se3};
use graphopt_types::{EdgeSim3, Manifold, Sim3, VertexSim3Expmap};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_sim3(rng: &mut StdRng, translation: f64, max_angle: f64, max_log_scale: f64) -> Sim3 {
    let p = random_se3(rng, translation, max_angle);
    Sim3::new(
        *p.rotation(),
        p.translation(),
        rng.gen_range(-max_log_scale..=max_log_scale).exp(),
    )
}

fn random_xi(rng: &mut StdRng, angle: f64, translation: f64, log_scale: f64) -> SVector<f64, 7> {
    let axis = graphopt_types::testing::random_unit_vector(rng);
    let w = axis * rng.gen_range(0.0..=angle);
    SVector::<f64, 7>::from_column_slice(&[
        w.x,
        w.y,
        w.z,
        rng.gen_range(-translation..=translation),
        rng.gen_range(-translation..=translation),
        rng.gen_range(-translation..=translation),
        rng.gen_range(-log_scale..=log_scale),
    ])
}

/// `W(ω, σ) υ = ∫₀¹ e^{στ} Exp(τω) υ dτ` by composite Simpson quadrature (2000 panels), an
/// independent check of the closed forms and series.
fn w_times_by_quadrature(omega: &Vector3<f64>, sigma: f64, v: &Vector3<f64>) -> Vector3<f64> {
    let n = 2000;
    let h = 1.0 / n as f64;
    let f = |tau: f64| quat_rotate(&so3_exp(&(omega * tau)), v) * (sigma * tau).exp();
    let mut sum = f(0.0) + f(1.0);
    for k in 1..n {
        let w = if k % 2 == 1 { 4.0 } else { 2.0 };
        sum += f(k as f64 * h) * w;
    }
    sum * (h / 3.0)
}

#[test]
fn exp_matches_its_defining_integral_in_every_regime() {
    let mut rng = StdRng::seed_from_u64(3);
    // (angle, log-scale) regimes: both tiny, one tiny, both large, and the series/closed-form
    // boundaries.
    let regimes = [
        (0.0, 0.0),
        (1e-9, 1e-9),
        (1e-4, 2.0),
        (2.0, 1e-6),
        (0.49, 0.49),
        (0.51, 0.51),
        (3.0, -3.0),
        (1.0, 6.0),
        (0.1, -8.0),
    ];
    for (angle, log_scale) in regimes {
        for _ in 0..5 {
            let axis = graphopt_types::testing::random_unit_vector(&mut rng);
            let omega = axis * angle;
            let upsilon = Vector3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0;
            let xi = SVector::<f64, 7>::from_column_slice(&[
                omega.x, omega.y, omega.z, upsilon.x, upsilon.y, upsilon.z, log_scale,
            ]);
            let s = Sim3::exp(&xi);
            let want = w_times_by_quadrature(&omega, log_scale, &upsilon);
            let err = (s.translation - want).amax() / (1.0 + want.amax());
            assert!(
                err < 1e-12,
                "ξ = {xi:?}: W υ = {} vs quadrature {want} ({err:e})",
                s.translation
            );
            assert!((s.scale - log_scale.exp()).abs() <= 1e-15 * s.scale);
            // log inverts exp.
            let back = s.log();
            let err = (back - xi).amax() / (1.0 + xi.amax());
            assert!(
                err < 1e-12,
                "log(exp(ξ)) = {back:?} for ξ = {xi:?} ({err:e})"
            );
        }
    }
}

#[test]
fn w_coefficients_agree_with_g2o_closed_forms_where_those_are_accurate() {
    for (theta, sigma) in [(0.7, 0.3), (1.5, -1.2), (2.5, 2.0), (0.6, -0.8)] {
        let (a, b, c) = w_coefficients(theta * theta, sigma);
        let s = f64::exp(sigma);
        let (sa, sb) = (s * f64::sin(theta), s * f64::cos(theta));
        let z2 = theta * theta + sigma * sigma;
        let c_ref = (s - 1.0) / sigma;
        let a_ref = (sa * sigma + (1.0 - sb) * theta) / (theta * z2);
        let b_ref = (c_ref - ((sb - 1.0) * sigma + sa * theta) / z2) / (theta * theta);
        for (x, y) in [(a, a_ref), (b, b_ref), (c, c_ref)] {
            assert!((x - y).abs() < 1e-13 * y.abs().max(1.0), "{x} vs {y}");
        }
    }
    // At the identity: W = I + ½[ω]× + ⅙[ω]×², as SE(3)'s V.
    let (a, b, c) = w_coefficients(0.0, 0.0);
    assert_eq!((a, b, c), (0.5, 1.0 / 6.0, 1.0));
}

#[test]
fn group_laws() {
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..50 {
        let a = random_sim3(&mut rng, 5.0, 3.0, 1.0);
        let b = random_sim3(&mut rng, 5.0, 3.0, 1.0);
        let p = Vector3::new(rng.gen(), rng.gen(), rng.gen());
        // (ab)p = a(bp), a⁻¹a = id.
        let lhs = a.compose(&b).map(&p);
        let rhs = a.map(&b.map(&p));
        assert!((lhs - rhs).amax() < 1e-12 * (1.0 + rhs.amax()));
        let id = a.inverse().compose(&a);
        assert!(id.map(&p).metric_distance(&p) < 1e-12);
        assert!((id.scale - 1.0).abs() < 1e-14);
        // exp(log(S)) = S (compared through its action).
        let back = Sim3::exp(&a.log());
        assert!(back.map(&p).metric_distance(&a.map(&p)) < 1e-11 * (1.0 + a.map(&p).amax()));
    }
}

fn sample_vertices(rng: &mut StdRng) -> Vec<VertexSim3Expmap> {
    (0..10)
        .map(|_| VertexSim3Expmap::new(random_sim3(rng, 10.0, 3.0, 1.5)))
        .collect()
}

#[test]
fn vertex_manifold_laws() {
    let mut rng = StdRng::seed_from_u64(7);
    let samples = sample_vertices(&mut rng);
    let deltas = random_deltas(&mut rng, 7, 20, 0.3);
    check_manifold(&samples, &deltas, 1e-10);
}

#[test]
fn fixed_scale_ignores_the_scale_increment() {
    let mut v = VertexSim3Expmap::new(Sim3::identity());
    v.fix_scale = true;
    v.oplus(&[0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5]);
    assert_eq!(v.estimate.scale, 1.0);
    assert!((v.estimate.translation.x - 1.0).abs() < 0.1);
    let mut free = VertexSim3Expmap::new(Sim3::identity());
    free.oplus(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]);
    assert!((free.estimate.scale - 0.5f64.exp()).abs() < 1e-15);
}

#[test]
fn autodiff_jacobian_matches_central_differences() {
    let mut rng = StdRng::seed_from_u64(11);
    let mut g = graphopt_core::Graph::new();
    let mut worst = 0.0f64;
    for k in 0..40 {
        let a = random_sim3(&mut rng, 5.0, 3.0, 1.0);
        // Half near the optimum (small error), half anywhere.
        let z = if k % 2 == 0 {
            random_sim3(&mut rng, 5.0, 3.0, 1.0)
        } else {
            Sim3::exp(&random_xi(&mut rng, 0.05, 0.05, 0.05))
        };
        let b = if k % 2 == 0 {
            random_sim3(&mut rng, 5.0, 2.0, 1.0)
        } else {
            // Sⱼ ≈ Sⱼᵢ Sᵢ, off by a little.
            Sim3::exp(&random_xi(&mut rng, 0.05, 0.05, 0.05)).compose(&z.compose(&a))
        };
        let (va, vb) = (VertexSim3Expmap::new(a), VertexSim3Expmap::new(b));
        let ia = g.add_vertex(va);
        let ib = g.add_vertex(vb);
        let info = SMatrix::<f64, 7, 7>::identity();
        let e = EdgeSim3::new(ia, ib, z, info);
        worst = worst.max(check_edge_jacobian(&e, (&va, &vb), 1e-6));
        // The error is g2o's: log(Sⱼᵢ Sᵢ Sⱼ⁻¹).
        let want = z.compose(&a).compose(&b.inverse()).log();
        assert!((e.error((&va, &vb)) - want).amax() < 1e-12 * (1.0 + want.amax()));
    }
    assert!(worst < 1e-6);
}

#[test]
fn g2o_lines_read_as_g2o_writes_them() {
    // g2o's VertexSim3Expmap::read: estimate = Sim3(v).inverse(); EdgeSim3::read:
    // measurement = Sim3(v).inverse().
    let text = "VERTEX_SIM3:EXPMAP 0 0 0 0 0 0 0 0 1 1 0 0\n\
                VERTEX_SIM3:EXPMAP 1 0.1 -0.2 0.3 1 2 3 0.2 500 510 320 240\n\
                VERTEX_SIM3:EXPMAP 2 0 0 0.5 0.5 0 0 -0.1\n\
                EDGE_SIM3:EXPMAP 0 1 0.1 -0.2 0.3 1 2 3 0.2 \
                1 0 0 0 0 0 0 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n\
                FIX 0\n";
    let g = G2oGraph::parse(text).unwrap();
    let v1 = g.graph.vertex(g.id::<VertexSim3Expmap>(1).unwrap());
    let xi = SVector::<f64, 7>::from_column_slice(&[0.1, -0.2, 0.3, 1.0, 2.0, 3.0, 0.2]);
    let want = Sim3::exp(&xi).inverse();
    let p = Vector3::new(0.3, -1.0, 2.0);
    assert!(v1.estimate.map(&p).metric_distance(&want.map(&p)) < 1e-14);
    assert_eq!(v1.focal_length, [500.0, 510.0]);
    assert_eq!(v1.principal_point, [320.0, 240.0]);
    // Seven numbers only: g2o's default intrinsics.
    let v2 = g.graph.vertex(g.id::<VertexSim3Expmap>(2).unwrap());
    assert_eq!(
        (v2.focal_length, v2.principal_point),
        ([1.0, 1.0], [0.0, 0.0])
    );
    let e = &g.graph.edges_of::<EdgeSim3, 7, 14>()[0];
    assert!(e.measurement.map(&p).metric_distance(&want.map(&p)) < 1e-14);
    assert_eq!(e.information, SMatrix::<f64, 7, 7>::identity());
    // The edge's error at these estimates: log(Sⱼᵢ S₀ S₁⁻¹) = log(exp(ξ)⁻¹ exp(ξ)) = 0.
    assert!(g.graph.chi2() < 1e-20, "{}", g.graph.chi2());
}

#[test]
fn g2o_round_trip_reproduces_the_graph_to_rounding() {
    let w = scale_drifting_loop(&Sim3LoopConfig::default(), 4);
    let tags = Tags::standard();
    let (text, unwritten) = w.graph.to_text(&tags);
    assert_eq!(unwritten, 0);
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("VERTEX_SIM3:EXPMAP"))
            .count(),
        60
    );
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("EDGE_SIM3:EXPMAP"))
            .count(),
        60
    );
    let back = G2oGraph::parse(&text).unwrap();
    assert_eq!(back.file_ids, w.graph.file_ids);
    assert!(back.graph.is_fixed(back.id::<VertexSim3Expmap>(0).unwrap()));
    let (a, b) = (
        w.graph.graph.vertices_of::<VertexSim3Expmap>(),
        back.graph.vertices_of::<VertexSim3Expmap>(),
    );
    for (x, y) in a.iter().zip(b) {
        let d = y.ominus(x);
        assert!(d.iter().all(|v| v.abs() < 1e-13), "{d:?}");
    }
    let (c1, c2) = (w.graph.graph.chi2(), back.graph.chi2());
    assert!((c1 - c2).abs() < 1e-8 * c1, "{c1} vs {c2}");
    // Writing again reads back again (the fuzz target's fixed-point property).
    let (again, _) = back.to_text(&tags);
    assert!(G2oGraph::parse(&again).is_ok());
}

#[test]
fn bad_sim3_lines_are_clear_errors() {
    for (line, want) in [
        ("VERTEX_SIM3:EXPMAP 0 0 0 0 0 0", "σ"),
        ("VERTEX_SIM3:EXPMAP 0 0 0 0 0 0 0 800", "overflows"),
        (
            "VERTEX_SIM3:EXPMAP 0 0 0 0 0 0 0 0 1 1 0",
            "principal point",
        ),
        ("VERTEX_SIM3:EXPMAP 0 0 0 0 1.7e308 0 0 0.5", "overflows"),
        (
            "VERTEX_SIM3:EXPMAP 0 0 0 0 0 0 0 0 1 1 0 0 7",
            "end of the line",
        ),
    ] {
        let err = G2oGraph::parse(line)
            .err()
            .unwrap_or_else(|| panic!("{line} parsed"));
        let msg = err.to_string();
        assert!(msg.contains(want), "{line}: {msg}");
        assert_eq!(err.line, 1);
    }
    let v = "VERTEX_SIM3:EXPMAP 0 0 0 0 0 0 0 0\nVERTEX_SIM3:EXPMAP 1 0 0 0 0 0 0 0\n";
    let info: String = (0..28).map(|k| if k == 0 { " -1" } else { " 0" }).collect();
    let Err(err) = G2oGraph::parse(&format!("{v}EDGE_SIM3:EXPMAP 0 1 0 0 0 0 0 0 0{info}")) else {
        panic!("an indefinite information matrix was accepted");
    };
    assert!(err.to_string().contains("positive semi-definite"), "{err}");
}

#[test]
fn noise_free_loop_is_recovered_exactly_from_a_drifted_start() {
    let cfg = Sim3LoopConfig {
        sigma_rotation: 0.0,
        sigma_translation: 0.0,
        sigma_scale: 0.0,
        drift: 0.0,
        ..Default::default()
    };
    let mut w = scale_drifting_loop(&cfg, 1);
    assert!(w.graph.graph.chi2() < 1e-12);
    // Start from an estimate whose scale drifts away by a further 1 % per keyframe (×1.8
    // at the end of the loop) and whose poses are off by up to 0.05 in every coordinate.
    let mut rng = StdRng::seed_from_u64(2);
    let ids = w.graph.graph.vertex_ids_of::<VertexSim3Expmap>();
    for (k, id) in ids.iter().enumerate().skip(1) {
        let mut d = random_xi(&mut rng, 0.05, 0.05, 0.0);
        d[6] = 0.01 * k as f64;
        w.graph.graph.vertex_mut(*id).oplus(d.as_slice());
    }
    let initial_scale_error = w.max_scale_error();
    assert!(initial_scale_error > 0.5, "{initial_scale_error}");
    let summary = Optimizer::new(Options::default())
        .optimize(&mut w.graph.graph)
        .unwrap();
    assert!(summary.final_chi2 < 1e-16, "{summary:?}");
    assert!(w.max_scale_error() < 1e-8, "{}", w.max_scale_error());
    assert!(w.max_centre_error() < 1e-7, "{}", w.max_centre_error());
}

#[test]
fn loop_closure_corrects_the_scale_drift_of_the_odometry() {
    let cfg = Sim3LoopConfig::default();
    let mut w = scale_drifting_loop(&cfg, 9);
    let (s0, c0) = (w.max_scale_error(), w.max_centre_error());
    let summary = Optimizer::new(Options::default())
        .optimize(&mut w.graph.graph)
        .unwrap();
    let (s1, c1) = (w.max_scale_error(), w.max_centre_error());
    // 59 biased odometry steps: the chained estimate ends ×e^{0.59} off in scale.
    assert!(s0 > 0.45, "initial scale error {s0}");
    // Afterwards about one step's drift (module docs) plus the noise, a Brownian bridge of
    // σ ≤ ½·σₛ·√59 ≈ 0.04 at its middle: within 0.01 + 3 × 0.04.
    assert!(
        s1 < cfg.drift + 3.0 * 0.5 * cfg.sigma_scale * 59f64.sqrt(),
        "scale error {s0} -> {s1}"
    );
    assert!(c1 < 0.25 * c0, "centre error {c0} -> {c1}");
    assert!(
        summary.final_chi2 < 0.05 * summary.initial_chi2,
        "{summary:?}"
    );
}
