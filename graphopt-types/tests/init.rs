//! Initial guesses (`graphopt_types::init`): exact on noise-free simulated graphs (2D, 3D,
//! with landmarks), convergence from all-origin estimates and from edges-only files, and the
//! Intel dataset (g2o with its spanning-tree guess reaches chi2 215.8).

use std::path::{Path, PathBuf};

use graphopt_core::nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector2, Vector3};
use graphopt_core::{Graph, Optimizer, Options};
use graphopt_types::init::{self, Guess};
use graphopt_types::io::g2o::{ReadOptions, Tags};
use graphopt_types::se3::SE3;
use graphopt_types::sim::world2d::{World2d, World2dConfig};
use graphopt_types::sim::world3d::{self, Grid3dConfig, Sphere3dConfig};
use graphopt_types::{
    EdgeSE2PointXY, EdgeSE3PointXYZ, G2oGraph, VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3,
    SE2,
};

fn datasets() -> PathBuf {
    match std::env::var_os("GRAPHOPT_DATASETS") {
        Some(p) => PathBuf::from(p),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/datasets"),
    }
}

fn noise_free_2d(poses: usize) -> World2d {
    let config = World2dConfig {
        poses,
        sigma_translation: 0.0,
        sigma_rotation: 0.0,
        ..World2dConfig::default()
    };
    World2d::simulate(&config, 3)
}

/// Every free vertex of every pose/landmark type back to the identity/origin.
fn reset_to_origin(graph: &mut Graph) {
    for v in graph.vertex_ids_of::<VertexSE2>() {
        if !graph.is_fixed(v) {
            *graph.vertex_mut(v) = VertexSE2::default();
        }
    }
    for v in graph.vertex_ids_of::<VertexPointXY>() {
        *graph.vertex_mut(v) = VertexPointXY::default();
    }
    for v in graph.vertex_ids_of::<VertexSE3>() {
        if !graph.is_fixed(v) {
            *graph.vertex_mut(v) = VertexSE3::default();
        }
    }
    for v in graph.vertex_ids_of::<VertexPointXYZ>() {
        *graph.vertex_mut(v) = VertexPointXYZ::default();
    }
}

fn max_pose_error_2d(graph: &Graph, truth: &[SE2]) -> f64 {
    graph
        .vertices_of::<VertexSE2>()
        .iter()
        .zip(truth)
        .map(|(e, t)| {
            let d = t.inverse() * e.0;
            d.t.norm().max(d.theta.abs())
        })
        .fold(0.0, f64::max)
}

/// Adds landmarks on a lattice next to the poses, each seen (exactly) from every pose within
/// 1.5 m; returns their true positions.
fn add_landmarks_2d(world: &mut World2d) -> Vec<Vector2<f64>> {
    let g = &mut world.graph;
    let poses = g.graph.vertex_ids_of::<VertexSE2>();
    let mut truth = Vec::new();
    for k in 0..20 {
        let p = Vector2::new((k % 5) as f64 * 2.0 + 0.5, (k / 5) as f64 * 2.0 - 0.5);
        let id = g.add_vertex(10_000 + k, VertexPointXY(p));
        for (v, x) in poses.iter().zip(&world.ground_truth) {
            if (x.t - p).norm() < 1.5 {
                let z = x.inverse_transform(&p);
                g.graph
                    .add_edge(EdgeSE2PointXY::new(*v, id, z, Matrix2::identity() * 100.0))
                    .unwrap();
            }
        }
        truth.push(p);
    }
    truth
}

#[test]
fn global_2d_and_spanning_tree_are_exact_without_noise() {
    for guess in [Guess::Global, Guess::SpanningTree] {
        let mut world = noise_free_2d(400);
        assert!(world.loop_closures > 20);
        let landmarks = add_landmarks_2d(&mut world);
        let g = &mut world.graph.graph;
        reset_to_origin(g);
        assert!(g.chi2() > 1e3);
        let set = init::initialize(g, guess).unwrap();
        assert!(set >= 399 + 10, "{guess}: {set} vertices set");
        let err = max_pose_error_2d(g, &world.ground_truth);
        assert!(err < 1e-9, "{guess}: pose error {err}");
        let points = g.vertices_of::<VertexPointXY>();
        for (p, t) in points.iter().zip(&landmarks) {
            if p.0 != Vector2::zeros() {
                assert!(
                    (p.0 - t).norm() < 1e-9,
                    "{guess}: landmark {:?} vs {t:?}",
                    p.0
                );
            }
        }
        assert!(g.chi2() < 1e-12, "{guess}: chi2 {}", g.chi2());
    }
}

#[test]
fn global_2d_resolves_the_angle_wrap_around() {
    // A robot turning left around a square 5 times: the unwrapped heading reaches 10π.
    let mut g = G2oGraph::new();
    let z = SE2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
    let info = Matrix3::identity();
    let ids: Vec<_> = (0..21)
        .map(|i| g.add_vertex(i, VertexSE2::default()))
        .collect();
    g.graph.set_fixed(ids[0], true);
    for i in 1..21 {
        let e = graphopt_types::EdgeSE2::new(ids[i - 1], ids[i], z, info);
        g.graph.add_edge(e).unwrap();
        if i >= 4 {
            // Loop closure: back at the same corner, same heading.
            let e = graphopt_types::EdgeSE2::new(ids[i - 4], ids[i], SE2::identity(), info);
            g.graph.add_edge(e).unwrap();
        }
    }
    init::global_2d(&mut g.graph).unwrap();
    assert!(g.graph.chi2() < 1e-20, "chi2 {}", g.graph.chi2());
    let corner = g.graph.vertex(ids[17]).0;
    assert!((corner.t - Vector2::new(1.0, 0.0)).norm() < 1e-9);
}

fn max_pose_error_3d(graph: &Graph, truth: &[graphopt_core::nalgebra::Isometry3<f64>]) -> f64 {
    graph
        .vertices_of::<VertexSE3>()
        .iter()
        .zip(truth)
        .map(|(e, t)| {
            let d = t.inverse() * e.0 .0;
            d.translation.vector.norm().max(d.rotation.angle())
        })
        .fold(0.0, f64::max)
}

#[test]
fn global_3d_and_spanning_tree_are_exact_without_noise() {
    let sphere = Sphere3dConfig {
        rings: 10,
        poses_per_ring: 12,
        radius: 10.0,
        sigma_translation: 0.0,
        sigma_rotation: 0.0,
        ..Sphere3dConfig::default()
    };
    let grid = Grid3dConfig {
        size: [5, 4, 3],
        sigma_translation: 0.0,
        sigma_rotation: 0.0,
        ..Grid3dConfig::default()
    };
    for guess in [Guess::Global, Guess::SpanningTree] {
        for mut world in [world3d::sphere(&sphere, 5), world3d::grid(&grid, 5)] {
            assert!(world.loop_closures > 10);
            // Landmarks seen through a sensor offset.
            let offset = SE3::new(
                Vector3::new(0.1, 0.0, 0.3),
                UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            );
            let poses = world.graph.graph.vertex_ids_of::<VertexSE3>();
            let mut landmarks = Vec::new();
            for k in 0..6 {
                let p = Vector3::new(k as f64, 1.0, 0.5 * k as f64);
                let id = world.graph.add_vertex(10_000 + k, VertexPointXYZ(p));
                for (v, x) in poses.iter().zip(&world.ground_truth).step_by(7) {
                    let z = offset.inverse_transform(&x.inverse_transform_point(&p.into()).coords);
                    let e = EdgeSE3PointXYZ::new(*v, id, z, Matrix3::identity(), 0, offset);
                    world.graph.graph.add_edge(e).unwrap();
                }
                landmarks.push(p);
            }
            let g = &mut world.graph.graph;
            reset_to_origin(g);
            assert!(g.chi2() > 1.0);
            init::initialize(g, guess).unwrap();
            let err = max_pose_error_3d(g, &world.ground_truth);
            assert!(err < 1e-8, "{guess}: pose error {err}");
            for (p, t) in g.vertices_of::<VertexPointXYZ>().iter().zip(&landmarks) {
                assert!(
                    (p.0 - t).norm() < 1e-8,
                    "{guess}: landmark {:?} vs {t:?}",
                    p.0
                );
            }
            assert!(g.chi2() < 1e-12, "{guess}: chi2 {}", g.chi2());
        }
    }
}

fn optimize(graph: &mut Graph, iterations: usize) -> f64 {
    let options = Options {
        max_iterations: iterations,
        ..Options::default()
    };
    Optimizer::new(options).optimize(graph).unwrap().final_chi2
}

#[test]
fn from_all_vertices_at_the_origin_the_guess_reaches_the_optimum() {
    let config = World2dConfig {
        poses: 600,
        ..World2dConfig::default()
    };
    let mut reference = World2d::simulate(&config, 11);
    let best = optimize(&mut reference.graph.graph, 100);
    for guess in [Guess::Global, Guess::SpanningTree] {
        let mut world = World2d::simulate(&config, 11);
        reset_to_origin(&mut world.graph.graph);
        init::initialize(&mut world.graph.graph, guess).unwrap();
        let chi2 = optimize(&mut world.graph.graph, 100);
        assert!(
            chi2 <= best * (1.0 + 1e-6),
            "{guess}: chi2 {chi2} against {best} from the odometry"
        );
    }
}

/// The text of `g` without its `VERTEX_*` and `FIX` lines.
fn edges_only(g: &G2oGraph) -> String {
    let (text, _) = g.to_text(&Tags::standard());
    text.lines()
        .filter(|l| !l.starts_with("VERTEX") && !l.starts_with("FIX"))
        .map(|l| format!("{l}\n"))
        .collect()
}

#[test]
fn edges_only_files_load_and_optimize_with_the_guess() {
    let options = ReadOptions {
        create_missing_vertices: true,
        ..Default::default()
    };
    // 2D.
    let config = World2dConfig {
        poses: 300,
        ..World2dConfig::default()
    };
    let mut reference = World2d::simulate(&config, 2);
    let text = edges_only(&reference.graph);
    assert!(!text.contains("VERTEX"));
    let best = optimize(&mut reference.graph.graph, 100);
    let err = G2oGraph::parse(&text)
        .err()
        .expect("undefined vertices are an error");
    assert!(err.expected.contains("is not defined"), "{err}");
    let mut g = G2oGraph::parse_bytes_with(text.as_bytes(), &Tags::standard(), options).unwrap();
    assert_eq!(g.graph.num_vertices(), 300);
    assert_eq!(g.created_vertices.len(), 300);
    assert_eq!(g.graph.num_fixed(), 1);
    assert!(g.graph.is_fixed(g.by_id[&0]));
    init::initialize(&mut g.graph, Guess::Global).unwrap();
    let chi2 = optimize(&mut g.graph, 100);
    assert!(chi2 <= best * (1.0 + 1e-6), "2D: {chi2} against {best}");

    // 3D.
    let sphere = Sphere3dConfig {
        rings: 8,
        poses_per_ring: 10,
        radius: 10.0,
        ..Sphere3dConfig::default()
    };
    let mut reference = world3d::sphere(&sphere, 4);
    let text = edges_only(&reference.graph);
    let best = optimize(&mut reference.graph.graph, 100);
    let mut g = G2oGraph::parse_bytes_with(text.as_bytes(), &Tags::standard(), options).unwrap();
    assert_eq!(g.graph.num_vertices(), 80);
    assert!(g.graph.is_type::<VertexSE3>(g.by_id[&0]));
    init::initialize(&mut g.graph, Guess::Global).unwrap();
    let chi2 = optimize(&mut g.graph, 100);
    assert!(chi2 <= best * (1.0 + 1e-6), "3D: {chi2} against {best}");
}

#[test]
fn created_vertices_respect_fix_lines_and_defined_vertices() {
    let text =
        "VERTEX_SE2 5 1 2 0\nEDGE_SE2 5 6 1 0 0 1 0 0 1 0 1\nEDGE_SE2 6 7 1 0 0 1 0 0 1 0 1\n\
                FIX 7\n";
    let options = ReadOptions {
        create_missing_vertices: true,
        ..Default::default()
    };
    let mut g = G2oGraph::parse_bytes_with(text.as_bytes(), &Tags::standard(), options).unwrap();
    assert_eq!(g.created_vertices, [6, 7]);
    assert!(g.graph.is_fixed(g.by_id[&7]));
    assert!(!g.graph.is_fixed(g.by_id[&6]));
    assert_eq!(g.graph.num_fixed(), 1);
    init::spanning_tree(&mut g.graph);
    let v5 = g.id::<VertexSE2>(5).unwrap();
    assert!((g.graph.vertex(v5).0.t - Vector2::new(-2.0, 0.0)).norm() < 1e-12);
}

#[test]
fn intel_with_the_guess_reaches_g2o_figure() {
    let path = datasets().join("input_INTEL_g2o.g2o");
    if !path.exists() {
        eprintln!(
            "SKIPPED: {} not found (set GRAPHOPT_DATASETS)",
            path.display()
        );
        return;
    }
    let mut g = G2oGraph::read(&path).unwrap();
    g.graph.set_fixed(g.by_id[&0], true);
    init::initialize(&mut g.graph, Guess::Global).unwrap();
    let chi2 = optimize(&mut g.graph, 100);
    // g2o with its spanning-tree guess: 215.84; from the odometry chain LM stalls far above.
    assert!(chi2 <= 215.84, "chi2 {chi2}");
}

/// Every vertex's estimate as a flat vector (2D: x y θ; 3D: x y z and the rotation matrix;
/// points: their coordinates).
fn estimates(graph: &Graph) -> Vec<f64> {
    let mut out = Vec::new();
    for v in graph.vertices_of::<VertexSE2>() {
        out.extend([v.0.t.x, v.0.t.y, v.0.theta]);
    }
    for p in graph.vertices_of::<VertexPointXY>() {
        out.extend(p.0.iter());
    }
    for v in graph.vertices_of::<VertexSE3>() {
        out.extend(v.0.translation().iter());
        out.extend(v.0.rotation_matrix().iter());
    }
    for p in graph.vertices_of::<VertexPointXYZ>() {
        out.extend(p.0.iter());
    }
    out
}

#[test]
fn the_optimizers_block_order_gives_the_same_global_initialization() {
    // Noisy worlds, so that the least-squares solutions are not trivially exact: 2D with
    // landmarks (poses and points ranked together), 3D.
    let mut world2d = World2d::simulate(
        &World2dConfig {
            poses: 300,
            ..World2dConfig::default()
        },
        11,
    );
    add_landmarks_2d(&mut world2d);
    let sphere = Sphere3dConfig {
        rings: 8,
        poses_per_ring: 10,
        radius: 10.0,
        ..Sphere3dConfig::default()
    };
    let world3d = world3d::sphere(&sphere, 6);
    let mut shared = 0;
    for mut graph in [world2d.graph.graph, world3d.graph.graph] {
        let given = graph.snapshot();
        init::initialize(&mut graph, Guess::Global).unwrap();
        let reference = estimates(&graph);
        let structure = graphopt_core::Structure::build(&graph).unwrap();
        let mut optimizers = graphopt_core::SparseCholesky::default();
        graphopt_core::LinearSolver::analyze(&mut optimizers, &structure.pattern).unwrap();
        let symbolic = graphopt_core::LinearSolver::block_symbolic(&optimizers);
        shared += usize::from(symbolic.is_some());
        let rank = structure.block_of;
        // The optimizer's order (with its block symbolic factor, when it chose the block
        // factorization, and without), and one that leaves a vertex unranked (the solves then
        // order themselves): all the same solution as the solves' own AMD order, to rounding.
        let mut partial = rank.clone();
        *partial.iter_mut().rfind(|r| **r != u32::MAX).unwrap() = u32::MAX;
        let analyses = [
            init::Analysis {
                rank: &rank,
                block_symbolic: symbolic.as_ref(),
            },
            init::Analysis {
                rank: &rank,
                block_symbolic: None,
            },
            init::Analysis {
                rank: &partial,
                block_symbolic: symbolic.as_ref(),
            },
        ];
        for analysis in &analyses {
            graph.restore(&given);
            init::initialize_ordered(&mut graph, Guess::Global, Some(analysis)).unwrap();
            for (a, b) in estimates(&graph).iter().zip(&reference) {
                assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
            }
        }
    }
    assert!(
        shared > 0,
        "no world exercised the shared block symbolic factor"
    );
}
