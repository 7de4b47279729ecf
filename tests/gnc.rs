//! Graduated non-convexity from a user's point of view: the closed-form weights and the χ²
//! thresholds, per-edge weights in the system, one symbolic analysis for the whole run, and the
//! issue's acceptance test: simulated 2D and 3D worlds (several seeds) with 5 %, 20 % and 50 %
//! false loop closures end within 1.05× the RMS error of the outlier-free optimum, with
//! precision and recall of the rejected edges ≥ 0.98, from the odometry start, through the
//! library's policy (`Problem::optimize` with `Settings::gnc`: 3D worlds start from the robust
//! global initialization).

use std::collections::HashSet;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use graphopt::core::gnc::{
    chi2_quantile, sequential_inliers, weight, weight_with, GncSchedule, GncStop,
};
use graphopt::core::{
    BlockPattern, GncLoss, GncOptions, Graph, LinearSolver, Optimizer, Options, SolverError,
    SolverKind,
};
use graphopt::problem::{Model, Problem, Settings, Start};
use graphopt::types::init;
use graphopt::types::io::g2o::G2oGraph;
use graphopt::types::sim::world2d::{self, World2d, World2dConfig};
use graphopt::types::sim::world3d::{self, Grid3dConfig, Sphere3dConfig, World3d};
use nalgebra::SMatrix;

#[path = "support/scalar.rs"]
mod scalar;
use scalar::{Difference, Scalar};

#[test]
fn chi2_thresholds_are_the_quantiles() {
    // MATLAB chi2inv(0.99, k).
    for (k, q) in [(1, 6.634897), (2, 9.210340), (3, 11.344867), (6, 16.811894)] {
        assert!((chi2_quantile(0.99, k) - q).abs() < 1e-5, "{k}");
    }
    assert!((chi2_quantile(0.95, 3) - 7.814728).abs() < 1e-5);
}

#[test]
fn closed_form_weights() {
    let c2 = 10.0;
    // TLS: 1 inside μ/(μ+1)·c̄², 0 beyond (μ+1)/μ·c̄², continuous in between.
    for mu in [1e-3, 0.5, 1.0, 7.0, 1e4] {
        let lo = mu / (mu + 1.0) * c2;
        let hi = (mu + 1.0) / mu * c2;
        assert_eq!(weight(GncLoss::Tls, 0.0, c2, mu), 1.0);
        assert_eq!(weight(GncLoss::Tls, lo * 0.999, c2, mu), 1.0);
        assert_eq!(weight(GncLoss::Tls, hi * 1.001, c2, mu), 0.0);
        // Continuous at both ends (the slope grows with μ).
        let tol = 1e-5 * (mu + 1.0);
        assert!((weight(GncLoss::Tls, lo * 1.000001, c2, mu) - 1.0).abs() < tol);
        assert!(weight(GncLoss::Tls, hi * 0.999999, c2, mu) < tol);
        let mid = weight(GncLoss::Tls, c2, c2, mu);
        assert!((mid - ((mu * (mu + 1.0)).sqrt() - mu)).abs() < 1e-12);
    }
    // Superlinear TLS: 1 up to c̄², 0 beyond ((μ+1)/μ)²·c̄², continuous in between.
    for mu in [1e-3, 0.5, 1.0, 7.0, 1e4] {
        let w = |s: f64| weight_with(GncLoss::Tls, GncSchedule::SuperLinear, s, c2, mu);
        let hi = ((mu + 1.0) / mu).powi(2) * c2;
        assert_eq!(w(c2), 1.0);
        assert!((w(c2 * 1.000001) - 1.0).abs() < 1e-5 * (mu + 1.0));
        assert_eq!(w(hi * 1.001), 0.0);
        assert!(w(hi * 0.999999) < 1e-5 * (mu + 1.0));
        assert!(w(0.5 * (c2 + hi)) > 0.0 && w(0.5 * (c2 + hi)) < 1.0);
    }
    // GM: (μc̄²/(s + μc̄²))², ¼ at s = μc̄².
    assert_eq!(weight(GncLoss::GemanMcClure, 0.0, c2, 3.0), 1.0);
    assert!((weight(GncLoss::GemanMcClure, 30.0, c2, 3.0) - 0.25).abs() < 1e-15);
}

/// x₀ fixed at 0; x₁ measured at 1 by two edges (information 1 each) and at 11 by a third.
fn line() -> Graph {
    let mut g = Graph::new();
    let a = g.add_vertex(Scalar(0.0));
    let b = g.add_vertex(Scalar(0.0));
    g.set_fixed(a, true);
    let info = SMatrix::<f64, 1, 1>::new(1.0);
    for z in [1.0, 1.0, 11.0] {
        g.add_edge(Difference {
            ids: (a, b),
            z,
            info,
        })
        .unwrap();
    }
    g
}

#[test]
fn edge_weights_scale_cost_and_system() {
    let mut g = line();
    assert_eq!(g.chi2(), 1.0 + 1.0 + 121.0);
    g.set_edge_weights(Some(&[1.0, 1.0, 0.0]));
    assert!(g.has_edge_weights());
    assert_eq!(g.chi2(), 2.0);
    assert_eq!(g.plain_chi2(), 123.0);
    let mut s = Vec::new();
    g.edge_squared_errors(&mut s);
    assert_eq!(s, [1.0, 1.0, 121.0]);
    // Weight 0: the optimum ignores the edge (x₁ = 1); weight ½ on it: (1 + 1 + ½·11)/2.5.
    let summary = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!((g.vertices_of::<Scalar>()[1].0 - 1.0).abs() < 1e-9);
    assert!(summary.final_robust_chi2 < 1e-12);
    assert!((summary.final_chi2 - 100.0).abs() < 1e-6);
    g.set_edge_weights(Some(&[1.0, 1.0, 0.5]));
    Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!((g.vertices_of::<Scalar>()[1].0 - 7.5 / 2.5).abs() < 1e-9);
    g.set_edge_weights(None);
    assert!(!g.has_edge_weights());
    assert_eq!(g.retain_edges(&[true, false, false]), 2);
    assert_eq!(g.num_edges(), 1);
}

#[test]
fn gnc_rejects_the_odd_measurement_of_a_line() {
    for loss in [GncLoss::Tls, GncLoss::GemanMcClure] {
        let mut g = line();
        let gnc = GncOptions {
            loss,
            ..Default::default()
        };
        let r = Optimizer::new(Options::default())
            .optimize_gnc(&mut g, &gnc, |_| false)
            .unwrap();
        assert_eq!(r.rejected(), [2], "{loss}: weights {:?}", r.weights);
        assert!(
            r.weights[0] > 0.99 && r.weights[1] > 0.99,
            "{:?}",
            r.weights
        );
        // TLS ends at 1; GM leaves the outlier a weight of (c̄²/(s + c̄²))² ≈ 0.01.
        let tol = if loss == GncLoss::Tls { 1e-6 } else { 0.1 };
        assert!((g.vertices_of::<Scalar>()[1].0 - 1.0).abs() < tol, "{loss}");
        assert!(r.stage_iterations.len() >= r.stages + 2);
        // The threshold of a 1-dof edge: the 0.999 quantile.
        assert!((r.thresholds[0] - 10.827566).abs() < 1e-5);
    }
    // Nothing to decide: every edge a known inlier, the least-squares answer (x₁ = 13/3).
    let mut g = line();
    let r = Optimizer::new(Options::default())
        .optimize_gnc(&mut g, &GncOptions::default(), |_| true)
        .unwrap();
    assert_eq!(r.stop, GncStop::AllInliers);
    assert!(r.rejected().is_empty());
    assert!((g.vertices_of::<Scalar>()[1].0 - 13.0 / 3.0).abs() < 1e-9);
}

/// A sparse Cholesky that counts its symbolic analyses.
struct Counting(Box<dyn LinearSolver>, Arc<AtomicUsize>);
impl LinearSolver for Counting {
    fn name(&self) -> &str {
        "counting"
    }
    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError> {
        self.1.fetch_add(1, Ordering::SeqCst);
        self.0.analyze(pattern)
    }
    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        self.0.factor(pattern, values)
    }
    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        self.0.solve(rhs)
    }
}

#[test]
fn every_stage_reuses_one_symbolic_analysis() {
    let mut w = world_2d(300, 0.2, 5);
    let count = Arc::new(AtomicUsize::new(0));
    let solver = Counting(SolverKind::Cholesky.build(), count.clone());
    let ids = w.graph.file_ids.clone();
    let r = Optimizer::new(Options::default())
        .with_solver(Box::new(solver))
        .optimize_gnc(
            &mut w.graph.graph,
            &GncOptions::default(),
            sequential_inliers(&ids),
        )
        .unwrap();
    assert!(r.stages > 3, "{} stages", r.stages);
    assert_eq!(count.load(Ordering::SeqCst), 1);
    // Known inliers (odometry) keep weight 1.
    let known = r.known_inlier.iter().filter(|&&k| k).count();
    assert_eq!(known, 299);
    assert!(r
        .weights
        .iter()
        .zip(&r.known_inlier)
        .all(|(&w, &k)| !k || w == 1.0));
}

fn world_2d(poses: usize, outliers: f64, seed: u64) -> World2d {
    World2d::simulate(
        &World2dConfig {
            outlier_fraction: outliers,
            ..World2dConfig::for_poses(poses)
        },
        seed,
    )
}

/// Precision and recall of the rejected edges against the false ones, by file-id pairs.
fn precision_recall(g: &G2oGraph, rejected: &[usize], false_edges: &[(i64, i64)]) -> (f64, f64) {
    let lists: Vec<_> = g.graph.edge_vertex_lists().collect();
    let rejected: HashSet<(i64, i64)> = rejected
        .iter()
        .map(|&k| {
            (
                g.file_ids[lists[k][0].index()],
                g.file_ids[lists[k][1].index()],
            )
        })
        .collect();
    let truth: HashSet<(i64, i64)> = false_edges.iter().copied().collect();
    let hits = rejected.intersection(&truth).count() as f64;
    let precision = if rejected.is_empty() {
        1.0
    } else {
        hits / rejected.len() as f64
    };
    let recall = if truth.is_empty() {
        1.0
    } else {
        hits / truth.len() as f64
    };
    (precision, recall)
}

/// GNC (TLS) on `noisy` through the library's policy (`Problem::optimize`, default settings
/// and `gnc`), and plain LM on `clean` (the same world without its false closures) from the
/// odometry start; returns (RMS ratio, precision, recall) and where GNC started.
fn check(
    what: &str,
    noisy: G2oGraph,
    mut clean: G2oGraph,
    false_edges: &[(i64, i64)],
    rms: impl Fn(&Graph) -> f64,
) -> ((f64, f64, f64), Start) {
    Optimizer::new(Options::default())
        .optimize(&mut clean.graph)
        .unwrap();
    let mut problem = Problem::from_graph(noisy, what);
    let settings = Settings {
        gnc: Some(GncOptions::default()),
        ..Settings::default()
    };
    let outcome = problem.optimize(&settings, |_| {}).unwrap();
    let r = outcome.gnc.expect("gnc ran");
    let start = outcome.start.expect("a pose graph reports its start").start;
    let Model::Graph(noisy) = problem.model() else {
        unreachable!("a graph")
    };
    let (precision, recall) = precision_recall(noisy, &r.rejected(), false_edges);
    let ratio = rms(&noisy.graph) / rms(&clean.graph);
    eprintln!(
        "{what}: {} false of {} edges, start {start}, {} rejected, {} stages ({:?}), {} iterations: RMS ratio {ratio:.4}, precision {precision:.4}, recall {recall:.4}",
        false_edges.len(),
        noisy.graph.num_edges(),
        r.rejected().len(),
        r.stages,
        r.stop,
        r.summary.iterations
    );
    ((ratio, precision, recall), start)
}

fn assert_met(what: &str, (ratio, precision, recall): (f64, f64, f64)) {
    assert!(ratio <= 1.05, "{what}: RMS ratio {ratio}");
    assert!(precision >= 0.98, "{what}: precision {precision}");
    assert!(recall >= 0.98, "{what}: recall {recall}");
}

/// 5 %, 20 %, 50 % false closures per genuine closure, and 100 % (half of all closures false).
const FRACTIONS: [f64; 4] = [0.05, 0.2, 0.5, 1.0];

#[test]
fn gnc_recovers_2d_worlds_with_false_loop_closures() {
    for seed in [1, 2, 3] {
        for f in FRACTIONS {
            let noisy = world_2d(600, f, seed);
            assert!(noisy.outliers > 0);
            let clean = world_2d(600, 0.0, seed);
            let truth = noisy.ground_truth.clone();
            let (r, start) = check(
                &format!("2d seed {seed}, {f}"),
                noisy.graph,
                clean.graph,
                &noisy.false_edges,
                |g| world2d::rms_position_error(g, &truth),
            );
            assert_eq!(start, Start::File, "2D keeps the odometry start");
            assert_met(&format!("2d seed {seed}, fraction {f}"), r);
        }
    }
}

/// A 3D world with a fraction of false closures, from a seed.
type MakeWorld = fn(f64, u64) -> World3d;

fn sphere(outliers: f64, seed: u64) -> World3d {
    world3d::sphere(
        &Sphere3dConfig {
            rings: 10,
            poses_per_ring: 12,
            outlier_fraction: outliers,
            ..Default::default()
        },
        seed,
    )
}

fn grid(outliers: f64, seed: u64) -> World3d {
    world3d::grid(
        &Grid3dConfig {
            size: [5, 5, 3],
            outlier_fraction: outliers,
            ..Default::default()
        },
        seed,
    )
}

#[test]
fn gnc_recovers_3d_worlds_with_false_loop_closures() {
    for seed in [1, 2] {
        for f in FRACTIONS {
            // The sphere's loop closures are its only links between rings, and its odometry
            // start drifts far: from the odometry, GNC (ours and GTSAM's) rejected genuine
            // closures too from 20 % false ones on; from the robust global start it does not.
            let worlds: &[(&str, MakeWorld)] = &[("sphere", sphere), ("grid", grid)];
            for &(name, make) in worlds {
                let noisy = make(f, seed);
                assert!(noisy.outliers > 0);
                let clean = make(0.0, seed);
                let truth = noisy.ground_truth.clone();
                let (r, start) = check(
                    &format!("3d {name} seed {seed}, {f}"),
                    noisy.graph,
                    clean.graph,
                    &noisy.false_edges,
                    |g| world3d::rms_position_error(g, &truth),
                );
                assert_eq!(start, Start::GlobalRobust, "3d {name} seed {seed}, {f}");
                assert_met(&format!("3d {name} seed {seed}, fraction {f}"), r);
            }
        }
    }
}

/// The robust global initialization alone: GNC on the chordal rotations decides every false
/// closure of a sphere world (random rotations) and keeps the genuine ones, and its start
/// beats the odometry on the truncated cost.
#[test]
fn robust_global_start_rejects_the_false_rotations() {
    for seed in [1, 2, 3] {
        for f in [0.2, 0.5, 1.0] {
            let mut w = sphere(f, seed);
            let g = &mut w.graph;
            let ids = g.file_ids.clone();
            let inlier = sequential_inliers(&ids);
            let known: Vec<bool> = g.graph.edge_vertex_lists().map(|vs| inlier(&vs)).collect();
            let odometry = g.graph.snapshot();
            let r = init::global_3d_robust(&mut g.graph, &known, 0.999).unwrap();
            assert!(r.stages > 0);
            assert!(known.iter().zip(&r.weights).all(|(&k, &w)| !k || w == 1.0));
            let rejected: Vec<usize> = (0..r.weights.len())
                .filter(|&k| r.weights[k] < 0.5)
                .collect();
            let (precision, recall) = precision_recall(g, &rejected, &w.false_edges);
            assert!(
                precision >= 0.98 && recall >= 0.98,
                "seed {seed}, {f}: {} rejected for {} false: precision {precision}, recall {recall}",
                rejected.len(),
                w.false_edges.len()
            );
            // Without the outlier model, the false closures bend the rotations: the robust start
            // is far closer to the truth.
            let truth = &w.ground_truth;
            let robust = world3d::rms_position_error(&g.graph, truth);
            g.graph.restore(&odometry);
            init::global_3d(&mut g.graph).unwrap();
            let bent = world3d::rms_position_error(&g.graph, truth);
            assert!(
                robust < 0.5 * bent,
                "seed {seed}, {f}: RMS {robust} against {bent}"
            );
        }
    }
}

#[test]
fn simulated_false_edges_are_recorded_and_distinct() {
    let w = world_2d(400, 0.5, 9);
    assert_eq!(w.false_edges.len(), w.outliers);
    let text = w.ground_truth_text();
    assert_eq!(
        graphopt::types::sim::parse_false_edges(&text),
        w.false_edges
    );
    // The ground truth still reads as a g2o file (the marks are comments).
    let gt = G2oGraph::parse(&text).unwrap();
    assert_eq!(gt.graph.num_vertices(), 400);
    // No false edge duplicates another edge or joins consecutive poses.
    let mut pairs = HashSet::new();
    for vs in w.graph.graph.edge_vertex_lists() {
        let (a, b) = (
            w.graph.file_ids[vs[0].index()],
            w.graph.file_ids[vs[1].index()],
        );
        assert!(pairs.insert((a.min(b), a.max(b))), "duplicate edge {a} {b}");
    }
    for &(i, j) in &w.false_edges {
        assert!(j - i >= 2);
    }
    // The genuine part of the world does not depend on the outliers.
    let clean = world_2d(400, 0.0, 9);
    assert_eq!(
        clean.graph.graph.num_edges() + w.outliers,
        w.graph.graph.num_edges()
    );
    let w3 = sphere(0.2, 4);
    assert_eq!(w3.false_edges.len(), w3.outliers);
    assert_eq!(
        sphere(0.0, 4).graph.graph.num_edges() + w3.outliers,
        w3.graph.graph.num_edges()
    );
}
