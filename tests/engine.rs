//! The core engine from a user's point of view: known answers, gauge handling, solvers,
//! thread-count independence, and the shared datasets when they are present.

#[path = "support/datasets.rs"]
mod datasets;
use datasets::dataset;
use graphopt::core::solver::SupernodalChoice;
use graphopt::core::{
    AlgorithmKind, DenseCholesky, Edge, Graph, OptimizeError, Optimizer, Options, Pcg, SolverError,
    SolverKind, SparseCholesky, System, VertexId,
};
use graphopt::types::sim::world2d::{rms_position_error, World2d, World2dConfig};
use graphopt::types::{G2oGraph, VertexPointXY};
use nalgebra::{SMatrix, SVector};

#[path = "support/scalar.rs"]
mod scalar;
use scalar::{Difference, Scalar};

fn lecture_graph() -> (Graph, VertexId<Scalar>, VertexId<Scalar>) {
    let mut g = Graph::new();
    let a = g.add_vertex(Scalar(0.0));
    let b = g.add_vertex(Scalar(0.0));
    g.add_edge(Difference {
        ids: (a, b),
        z: 1.0,
        info: SMatrix::<f64, 1, 1>::new(2.0),
    })
    .unwrap();
    (g, a, b)
}

#[test]
fn lecture_example_singular_until_first_node_fixed() {
    // Two nodes, z12 = 1, Ω = 2: H = [[2, −2], [−2, 2]] is singular.
    let (mut g, a, b) = lecture_graph();
    let mut sys = System::new(&g, Box::new(SparseCholesky::default())).unwrap();
    let chi2 = sys.build(&mut g);
    assert_eq!(chi2, 2.0);
    let mut dx = vec![0.0; 2];
    assert!(matches!(
        sys.solve(&mut dx),
        Err(SolverError::NotPositiveDefinite { .. })
    ));
    // So does the supernodal factorization, and dense Cholesky.
    for choice in [
        SupernodalChoice::Supernodal,
        SupernodalChoice::Simplicial,
        SupernodalChoice::Measure,
        SupernodalChoice::Block,
    ] {
        let mut sys = System::new(&g, Box::new(SparseCholesky::new(choice))).unwrap();
        sys.build(&mut g);
        assert!(sys.solve(&mut dx).is_err(), "{choice:?}");
    }
    let mut sys = System::new(&g, Box::new(DenseCholesky::default())).unwrap();
    sys.build(&mut g);
    assert!(sys.solve(&mut dx).is_err());

    // Fixing the first node: one GN step gives dx = (0, 1).
    g.set_fixed(a, true);
    let mut sys = System::new(&g, Box::new(SparseCholesky::default())).unwrap();
    sys.build(&mut g);
    let mut dx = vec![0.0; 1];
    sys.solve(&mut dx).unwrap();
    assert!((dx[0] - 1.0).abs() < 1e-15, "dx = {dx:?}");
    sys.apply(&mut g, &dx);
    assert_eq!(g.vertex(a).0, 0.0);
    assert!((g.vertex(b).0 - 1.0).abs() < 1e-15);
    assert!(g.chi2() < 1e-28);
}

#[test]
fn lecture_example_gauss_newton_end_to_end() {
    let (mut g, a, b) = lecture_graph();
    g.set_fixed(a, true);
    let s = Optimizer::new(Options {
        algorithm: AlgorithmKind::GaussNewton,
        ..Options::default()
    })
    .optimize(&mut g)
    .unwrap();
    assert!((g.vertex(b).0 - 1.0).abs() < 1e-12);
    assert_eq!(s.initial_chi2, 2.0);
    assert!(s.final_chi2 < 1e-20);
}

#[test]
fn unanchored_graph_is_a_clear_error() {
    let (mut g, _, _) = lecture_graph();
    let err = Optimizer::new(Options {
        gauge: graphopt_core::Gauge::Anchored,
        ..Options::default()
    })
    .optimize(&mut g)
    .unwrap_err();
    assert!(
        matches!(err, OptimizeError::Unanchored { size: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("not anchored"));
}

#[test]
fn gauge_is_fixed_automatically_and_reported() {
    let (mut g, a, b) = lecture_graph();
    let s = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert_eq!(s.gauge_fixed, Some(a.untyped()));
    assert!((g.vertex(b).0 - g.vertex(a).0 - 1.0).abs() < 1e-9);
}

#[test]
fn disconnected_graph_is_a_clear_error() {
    let (mut g, a, _) = lecture_graph();
    let c = g.add_vertex(Scalar(0.0));
    let d = g.add_vertex(Scalar(0.0));
    g.add_edge(Difference {
        ids: (c, d),
        z: 1.0,
        info: SMatrix::<f64, 1, 1>::new(1.0),
    })
    .unwrap();
    g.set_fixed(a, true);
    let err = Optimizer::new(Options::default())
        .optimize(&mut g)
        .unwrap_err();
    assert!(
        matches!(err, OptimizeError::Unanchored { vertex: 2, size: 2 }),
        "{err}"
    );
}

/// Range to a 2D point from the origin: one equation for two unknowns.
#[derive(Clone, Debug)]
struct Range {
    id: (VertexId<VertexPointXY>,),
    z: f64,
    info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 2> for Range {
    type Vertices = (VertexPointXY,);
    fn vertices(&self) -> (VertexId<VertexPointXY>,) {
        self.id
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (p,): (&VertexPointXY,)) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(p.0.norm() - self.z)
    }
}

#[test]
fn under_constrained_vertex_is_singular_for_gauss_newton_and_safe_for_lm() {
    let mut g = Graph::new();
    let p = g.add_vertex(VertexPointXY::new(3.0, 4.0));
    g.add_edge(Range {
        id: (p,),
        z: 6.0,
        info: SMatrix::<f64, 1, 1>::new(1.0),
    })
    .unwrap();
    let err = Optimizer::new(Options {
        algorithm: AlgorithmKind::GaussNewton,
        ..Options::default()
    })
    .optimize(&mut g)
    .unwrap_err();
    assert!(matches!(err, OptimizeError::Singular { .. }), "{err}");
    // LM damps the singular direction: it converges to a point at range 6, never NaN.
    let s = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    let q = g.vertex(p).0;
    assert!(q.iter().all(|v| v.is_finite()));
    assert!((q.norm() - 6.0).abs() < 1e-6, "{q}");
    assert!(s.final_chi2 < 1e-10);
}

fn world(poses: usize, seed: u64) -> World2d {
    World2d::simulate(
        &World2dConfig {
            poses,
            ..Default::default()
        },
        seed,
    )
}

#[test]
fn every_algorithm_recovers_a_simulated_world() {
    let mut finals = Vec::new();
    for alg in [
        AlgorithmKind::GaussNewton,
        AlgorithmKind::LevenbergMarquardt,
        AlgorithmKind::Dogleg,
    ] {
        let mut w = world(300, 3);
        let before = rms_position_error(&w.graph.graph, &w.ground_truth);
        let s = Optimizer::new(Options {
            algorithm: alg,
            ..Options::default()
        })
        .optimize(&mut w.graph.graph)
        .unwrap();
        let after = rms_position_error(&w.graph.graph, &w.ground_truth);
        assert!(s.final_chi2 < s.initial_chi2, "{alg:?}");
        eprintln!("{alg:?}: rms {before} -> {after}, chi2 {}", s.final_chi2);
        assert!(after < 0.5 * before, "{alg:?}: rms {before} -> {after}");
        finals.push(s.final_chi2);
        // At the optimum chi2 is about the number of residuals (3 per edge), not far above.
        let m = 3.0 * w.graph.graph.num_edges() as f64;
        assert!(
            s.final_chi2 < 1.5 * m,
            "{alg:?}: chi2 {} for {m} residuals",
            s.final_chi2
        );
    }
    // The same optimum whatever the step policy.
    for f in &finals {
        assert!((f - finals[0]).abs() < 1e-6 * finals[0], "{finals:?}");
    }
}

#[test]
fn solvers_agree_on_the_step() {
    let mut w = world(120, 5);
    let g = &mut w.graph.graph;
    let mut steps = Vec::new();
    for solver in [SolverKind::Cholesky, SolverKind::Dense, SolverKind::Pcg] {
        let mut sys = System::new(g, solver.build()).unwrap();
        sys.build(g);
        let mut dx = vec![0.0; sys.dim()];
        sys.solve(&mut dx).unwrap();
        steps.push(dx);
    }
    let scale = steps[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for other in &steps[1..] {
        for (a, b) in steps[0].iter().zip(other) {
            assert!((a - b).abs() <= 1e-6 * scale, "{a} vs {b}");
        }
    }
    // Dense and sparse Cholesky agree much more tightly.
    for (a, b) in steps[0].iter().zip(&steps[1]) {
        assert!((a - b).abs() <= 1e-10 * scale);
    }
}

#[test]
fn pcg_reports_non_convergence() {
    let mut w = world(200, 9);
    let g = &mut w.graph.graph;
    let mut pcg = Pcg::default();
    pcg.max_iterations = Some(2);
    pcg.tolerance = 1e-14;
    let mut sys = System::new(g, Box::new(pcg)).unwrap();
    sys.build(g);
    let mut dx = vec![0.0; sys.dim()];
    assert!(matches!(
        sys.solve(&mut dx),
        Err(SolverError::NotConverged { .. })
    ));
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut w = world(2000, 11);
            let s = Optimizer::new(Options {
                max_iterations: 5,
                ..Options::default()
            })
            .optimize(&mut w.graph.graph)
            .unwrap();
            (s.initial_chi2, s.final_chi2, w.graph.graph.chi2())
        })
    };
    let one = run(1);
    for t in [2, 3] {
        let many = run(t);
        for (a, b) in [(one.0, many.0), (one.1, many.1), (one.2, many.2)] {
            assert!((a - b).abs() <= 1e-12 * a.abs(), "{t} threads: {a} vs {b}");
        }
    }
}

#[test]
fn custom_linear_solver_plugs_in() {
    struct Counting(
        SparseCholesky,
        std::sync::Arc<std::sync::atomic::AtomicUsize>,
    );
    impl graphopt::core::LinearSolver for Counting {
        fn name(&self) -> &str {
            "counting"
        }
        fn analyze(&mut self, p: &graphopt::core::BlockPattern) -> Result<(), SolverError> {
            self.0.analyze(p)
        }
        fn factor(
            &mut self,
            p: &graphopt::core::BlockPattern,
            v: &[f64],
        ) -> Result<(), SolverError> {
            self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            self.0.factor(p, v)
        }
        fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
            self.0.solve(rhs)
        }
    }
    let count = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let mut w = world(100, 2);
    let s = Optimizer::new(Options::default())
        .with_solver(Box::new(Counting(SparseCholesky::default(), count.clone())))
        .optimize(&mut w.graph.graph)
        .unwrap();
    assert_eq!(s.solver, "counting");
    assert!(count.load(std::sync::atomic::Ordering::Relaxed) >= s.iterations);
}

#[test]
fn m3500_reaches_the_best_known_chi2_with_every_algorithm() {
    let Some(path) = dataset("input_M3500_g2o.g2o") else {
        return;
    };
    for alg in [
        AlgorithmKind::LevenbergMarquardt,
        AlgorithmKind::GaussNewton,
        AlgorithmKind::Dogleg,
    ] {
        let mut g = G2oGraph::read(&path).unwrap();
        let s = Optimizer::new(Options {
            algorithm: alg,
            max_iterations: 100,
            ..Options::default()
        })
        .optimize(&mut g.graph)
        .unwrap();
        assert!(
            (s.final_chi2 - 137.913).abs() < 1e-3,
            "{alg:?}: {}",
            s.final_chi2
        );
    }
}

#[test]
fn landmark_dataset_converges_and_round_trips() {
    let Some(path) = dataset("simulation-pose-landmark.g2o") else {
        return;
    };
    let mut g = G2oGraph::read(&path).unwrap();
    let s = Optimizer::new(Options::default())
        .optimize(&mut g.graph)
        .unwrap();
    // g2o's LM stands at 533.98 after 20 iterations; LM here converges to 474.0995 (the same
    // value chi2_ref.py gives for the written estimate).
    assert!(s.final_chi2 < 474.1, "{}", s.final_chi2);
    let (text, unwritten) = g.to_text(&graphopt::types::Tags::standard());
    assert_eq!(unwritten, 0);
    let back = G2oGraph::parse(&text).unwrap();
    assert_eq!(back.graph.num_vertices(), g.graph.num_vertices());
    assert_eq!(back.graph.num_edges(), g.graph.num_edges());
    assert_eq!(back.graph.chi2(), g.graph.chi2());
}

/// Levenberg-Marquardt's undamped first trial is skipped where nothing anchors the graph (a
/// free gauge: `H` is singular and that trial could only fail), and tried where something does:
/// the same world, unanchored, takes one trial in its first iteration, not a failed undamped
/// one and then a damped one, and ends at the same chi2.
#[test]
fn lm_skips_the_undamped_trial_of_an_unanchored_graph() {
    let run = |anchored: bool| {
        let mut w = world(200, 5);
        let g = &mut w.graph.graph;
        for v in 0..g.num_vertices() {
            g.set_fixed(g.any_vertex(v).unwrap(), false);
        }
        if anchored {
            g.set_fixed(g.any_vertex(0).unwrap(), true);
        }
        Optimizer::new(Options {
            gauge: graphopt::core::Gauge::Free,
            max_iterations: 30,
            ..Options::default()
        })
        .optimize(g)
        .unwrap()
    };
    let free = run(false);
    assert_eq!(
        free.per_iteration[0].trials, 1,
        "{:?}",
        free.per_iteration[0]
    );
    let anchored = run(true);
    assert_eq!(anchored.per_iteration[0].trials, 1);
    assert!(
        (free.final_chi2 - anchored.final_chi2).abs() <= 1e-6 * anchored.final_chi2,
        "{} vs {}",
        free.final_chi2,
        anchored.final_chi2
    );
}
