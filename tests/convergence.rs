//! How fast the default step policy converges, in iterations (counts, never times): on small
//! simulated worlds it takes at most Gauss-Newton's count + 1 and ends within 1e-6 relative of
//! the strict optimum; the stopping rules report what stopped them; the default start
//! (`Guess::Auto`) never starts worse than the given estimate.

#[path = "support/datasets.rs"]
mod datasets;
use datasets::dataset;
use graphopt::core::{
    AlgorithmKind, Graph, LmSchedule, Optimizer, Options, SolverKind, StopReason,
};
use graphopt::types::init::{self, Guess, Start};
use graphopt::types::sim::ba::{simulate, BaConfig};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::sim::world3d::{grid, sphere, Grid3dConfig, Sphere3dConfig};
use graphopt::types::G2oGraph;

fn optimize(graph: &mut Graph, options: Options) -> graphopt::core::Summary {
    Optimizer::new(options).optimize(graph).unwrap()
}

/// Runs `f` on the graph, then puts its estimate back (graphs are not `Clone`).
fn from_here<T>(graph: &mut Graph, f: impl FnOnce(&mut Graph) -> T) -> T {
    let saved = graph.snapshot();
    let out = f(graph);
    graph.restore(&saved);
    out
}

/// The strict optimum: Gauss-Newton then LM to a tolerance of 1e-15.
fn strict_optimum(graph: &mut Graph, free_gauge: bool) -> f64 {
    let mut best = f64::INFINITY;
    for algorithm in [
        AlgorithmKind::GaussNewton,
        AlgorithmKind::LevenbergMarquardt,
    ] {
        let options = Options {
            algorithm,
            max_iterations: 200,
            relative_tolerance: 1e-15,
            predicted_stop: false,
            lm_schedule: LmSchedule::Nielsen,
            gauge: if free_gauge {
                graphopt_core::Gauge::Free
            } else {
                graphopt_core::Gauge::FixOne
            },
            solver: if free_gauge {
                SolverKind::Schur
            } else {
                SolverKind::Cholesky
            },
            ..Options::default()
        };
        if let Ok(s) = from_here(graph, |g| Optimizer::new(options).optimize(g)) {
            best = best.min(s.final_chi2);
        }
    }
    best
}

/// Default LM against Gauss-Newton on a pose graph, from its estimate: (LM, GN) iterations.
fn counts(name: &str, graph: &mut Graph) -> (usize, usize) {
    let best = strict_optimum(graph, false);
    let gn = from_here(graph, |g| {
        optimize(
            g,
            Options {
                algorithm: AlgorithmKind::GaussNewton,
                ..Options::default()
            },
        )
    });
    let lm = from_here(graph, |g| optimize(g, Options::default()));
    assert_eq!(lm.stop_reason, StopReason::Converged, "{name}: {lm:?}");
    assert!(
        lm.final_chi2 <= best * (1.0 + 1e-6),
        "{name}: {} against the strict optimum {best}",
        lm.final_chi2
    );
    assert!(
        lm.iterations <= gn.iterations + 1,
        "{name}: LM {} iterations, GN {}",
        lm.iterations,
        gn.iterations
    );
    (lm.iterations, gn.iterations)
}

/// Both starts of a world: the file's (noisy odometry) and the default (`Guess::Auto`).
fn both_starts(name: &str, g: &mut G2oGraph) -> [(usize, usize); 2] {
    let file = counts(&format!("{name}, from odometry"), &mut g.graph);
    let r = init::start(&mut g.graph, Guess::Auto).unwrap();
    assert_eq!(r.start, Start::Global, "{name}: {r:?}");
    assert!(r.start_chi2 < r.file_chi2);
    [file, counts(&format!("{name}, global start"), &mut g.graph)]
}

#[test]
fn default_lm_takes_at_most_gauss_newtons_iterations_plus_one_on_simulated_worlds() {
    let mut seen = Vec::new();
    for seed in [1, 2, 3] {
        let mut w = World2d::simulate(&World2dConfig::for_poses(400), seed);
        seen.push(both_starts(&format!("2D world, seed {seed}"), &mut w.graph));
    }
    let mut w = grid(
        &Grid3dConfig {
            size: [4, 4, 4],
            ..Grid3dConfig::default()
        },
        5,
    );
    seen.push(both_starts("3D grid", &mut w.graph));
    let mut w = sphere(
        &Sphere3dConfig {
            rings: 12,
            poses_per_ring: 12,
            ..Sphere3dConfig::default()
        },
        5,
    );
    seen.push(both_starts("3D sphere", &mut w.graph));
    // Absolute counts too, so that a slower policy that GN matched would show: these worlds
    // take 4 to 6 iterations from odometry and 2 to 4 from the global start today.
    for (k, [file, auto]) in seen.iter().enumerate() {
        assert!(file.0 <= 7, "world {k}: {file:?} from odometry");
        assert!(auto.0 <= 5, "world {k}: {auto:?} from the global start");
        assert!(auto.0 <= file.0, "world {k}: the global start took longer");
    }
}

#[test]
fn the_predicted_stop_spares_the_iteration_that_only_confirms_convergence() {
    // From the global start Gauss-Newton converges in two or three steps; the function
    // tolerance alone takes one more, which gains nothing: the predicted decrease of that
    // step (a solve with the last factor) stops first, at the same optimum.
    let mut worlds: Vec<(String, Graph)> = [1, 2, 3]
        .into_iter()
        .map(|seed| {
            let w = World2d::simulate(&World2dConfig::for_poses(400), seed);
            (format!("2D world, seed {seed}"), w.graph.graph)
        })
        .collect();
    let sphere_world = sphere(
        &Sphere3dConfig {
            rings: 12,
            poses_per_ring: 12,
            ..Sphere3dConfig::default()
        },
        5,
    );
    worlds.push(("3D sphere".into(), sphere_world.graph.graph));
    for (name, g) in &mut worlds {
        init::start(g, Guess::Auto).unwrap();
        let best = strict_optimum(g, false);
        let on = from_here(g, |g| optimize(g, Options::default()));
        let off = from_here(g, |g| {
            optimize(
                g,
                Options {
                    predicted_stop: false,
                    ..Options::default()
                },
            )
        });
        assert_eq!(on.stop_reason, StopReason::Converged, "{name}: {on:?}");
        assert!(
            on.final_chi2 <= best * (1.0 + 1e-6),
            "{name}: {} against the strict optimum {best}",
            on.final_chi2
        );
        assert_eq!(
            on.iterations + 1,
            off.iterations,
            "{name}: {} iterations with the predicted stop, {} without",
            on.iterations,
            off.iterations
        );
    }
}

#[test]
fn default_lm_converges_on_simulated_bundle_adjustment() {
    let mut p = simulate(
        &BaConfig {
            num_cameras: 8,
            num_points: 200,
            ..BaConfig::default()
        },
        4,
    )
    .problem;
    let best = strict_optimum(&mut p.graph, true);
    let s = optimize(
        &mut p.graph,
        Options {
            solver: SolverKind::Schur,
            gauge: graphopt_core::Gauge::Free,
            ..Options::default()
        },
    );
    assert_eq!(s.stop_reason, StopReason::Converged, "{s:?}");
    assert!(
        s.final_chi2 <= best * (1.0 + 1e-6),
        "{} vs {best}",
        s.final_chi2
    );
    // The free gauge makes the undamped system singular: one failed undamped solve, then
    // damped steps only.
    let solves: usize = s.per_iteration.iter().map(|i| i.trials).sum();
    assert!(s.iterations <= 8, "{s:?}");
    assert!(
        solves <= s.iterations + 2,
        "{solves} solves in {} iterations",
        s.iterations
    );
}

#[test]
fn every_schedule_reaches_the_optimum_of_a_small_world() {
    let mut w = World2d::simulate(&World2dConfig::for_poses(300), 8);
    let g = &mut w.graph.graph;
    let best = strict_optimum(g, false);
    for schedule in [
        "gn-first",
        "undamped-first",
        "nielsen",
        "ceres",
        "ceres-nonmonotonic",
        "gtsam",
    ] {
        let schedule: LmSchedule = schedule.parse().unwrap();
        assert_eq!(schedule.to_string().parse::<LmSchedule>(), Ok(schedule));
        let (s, chi2) = from_here(g, |g| {
            let s = optimize(
                g,
                Options {
                    lm_schedule: schedule,
                    ..Options::default()
                },
            );
            (s, g.chi2())
        });
        assert!(
            s.final_chi2 <= best * (1.0 + 1e-6),
            "{schedule}: {} vs {best}",
            s.final_chi2
        );
        assert_eq!(
            chi2, s.final_chi2,
            "{schedule}: the graph holds the reported estimate"
        );
    }
}

#[test]
fn each_stopping_rule_is_reported() {
    let mut w = World2d::simulate(&World2dConfig::for_poses(200), 3);
    let mut run = |options: Options| from_here(&mut w.graph.graph, |g| optimize(g, options));
    let s = run(Options::default());
    assert_eq!(s.stop_reason, StopReason::Converged);
    let s = run(Options {
        gradient_tolerance: 1e30,
        ..Options::default()
    });
    assert_eq!(
        (s.stop_reason, s.iterations),
        (StopReason::SmallGradient, 0)
    );
    let s = run(Options {
        step_tolerance: 1e30,
        ..Options::default()
    });
    assert_eq!((s.stop_reason, s.iterations), (StopReason::SmallStep, 1));
    let s = run(Options {
        max_iterations: 1,
        ..Options::default()
    });
    assert_eq!(s.stop_reason, StopReason::MaxIterations);
    // A looser function tolerance stops no later.
    let strict = run(Options {
        relative_tolerance: 1e-12,
        ..Options::default()
    });
    let loose = run(Options {
        relative_tolerance: 1e-3,
        ..Options::default()
    });
    assert!(loose.iterations <= strict.iterations);
    assert!(loose.final_chi2 >= strict.final_chi2);
}

#[test]
fn the_default_start_keeps_a_better_file_estimate() {
    // At the optimum already: the global initialization is worse, the file's estimate stays.
    let mut w = World2d::simulate(&World2dConfig::for_poses(300), 4);
    let g = &mut w.graph.graph;
    optimize(g, Options::default());
    let at_optimum = g.chi2();
    let r = init::start(g, Guess::Auto).unwrap();
    assert_eq!(r.start, Start::File, "{r:?}");
    assert!(r.guess_chi2.unwrap() > at_optimum);
    assert_eq!(
        g.chi2(),
        at_optimum,
        "the file's estimate is restored exactly"
    );
    // `none` keeps it without computing anything; `global` always replaces it.
    let r = init::start(g, Guess::None).unwrap();
    assert_eq!((r.start, r.guess_chi2), (Start::File, None));
    let r = init::start(g, Guess::Global).unwrap();
    assert_eq!(r.start, Start::Global);
    assert!(g.chi2() > at_optimum);
    // Bundle adjustment has no pose to initialize: the given estimate stays.
    let mut p = simulate(&BaConfig::default(), 1).problem;
    let before = p.graph.chi2();
    let r = init::start(&mut p.graph, Guess::Auto).unwrap();
    assert_eq!((r.start, p.graph.chi2()), (Start::File, before));
}

#[test]
fn shared_pose_graphs_converge_as_fast_as_gauss_newton_from_the_default_start() {
    // Intel and parking-garage: the first Gauss-Newton step from the global start raises chi2,
    // which the watchdog allows.
    for name in [
        "input_INTEL_g2o.g2o",
        "input_M3500_g2o.g2o",
        "parking-garage.g2o",
    ] {
        let Some(path) = dataset(name) else { continue };
        let mut g = G2oGraph::read(&path).unwrap();
        let first = g.graph.any_vertex(0).unwrap();
        g.graph.set_fixed(first, true);
        let r = init::start(&mut g.graph, Guess::Auto).unwrap();
        assert_eq!(r.start, Start::Global, "{name}");
        counts(name, &mut g.graph);
    }
}
