//! The Schur complement solver equals the full sparse Cholesky on problems with landmarks.

use graphopt::core::solver::{Precision, Schur, SchurInner};
use graphopt::core::{Graph, LinearSolver, Optimizer, Options, SolverKind, SparseCholesky, System};
use graphopt::types::{EdgeSE2, EdgeSE2PointXY, VertexPointXY, VertexSE2, SE2};
use nalgebra::{Matrix2, Matrix3, Vector2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Poses along a curve observing landmarks scattered around it, with noisy initial guesses.
fn landmark_world(poses: usize, landmarks: usize, seed: u64, marginalize: bool) -> Graph {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut g = Graph::new();
    let truth: Vec<SE2> = (0..poses)
        .map(|i| SE2::new(i as f64, (i as f64 * 0.3).sin(), 0.1 * i as f64))
        .collect();
    let ids: Vec<_> = truth
        .iter()
        .map(|t| {
            g.add_vertex(VertexSE2(SE2::new(
                t.t.x + rng.gen_range(-0.1..0.1),
                t.t.y + rng.gen_range(-0.1..0.1),
                t.theta + rng.gen_range(-0.05..0.05),
            )))
        })
        .collect();
    g.set_fixed(ids[0], true);
    for i in 1..poses {
        let z = truth[i - 1].inverse() * truth[i];
        g.add_edge(EdgeSE2::new(
            ids[i - 1],
            ids[i],
            z,
            Matrix3::identity() * 50.0,
        ))
        .unwrap();
    }
    for _ in 0..landmarks {
        let p = Vector2::new(rng.gen_range(0.0..poses as f64), rng.gen_range(-3.0..3.0));
        let l = g.add_vertex(VertexPointXY(
            p + Vector2::new(rng.gen_range(-0.2..0.2), rng.gen_range(-0.2..0.2)),
        ));
        if marginalize {
            g.set_marginalized(l, true);
        }
        let mut seen = 0;
        for (i, t) in truth.iter().enumerate() {
            if (t.t - p).norm() < 3.0 || (seen < 2 && i + 2 >= poses) {
                let z = t.inverse_transform(&p);
                g.add_edge(EdgeSE2PointXY::new(
                    ids[i],
                    l,
                    z,
                    Matrix2::identity() * 20.0,
                ))
                .unwrap();
                seen += 1;
            }
        }
    }
    g
}

fn solve_with(g: &mut Graph, solver: Box<dyn LinearSolver>, lambda: f64) -> Vec<f64> {
    let mut sys = System::new(g, solver).unwrap();
    sys.build(g);
    sys.set_lambda(lambda);
    let mut dx = vec![0.0; sys.dim()];
    sys.solve(&mut dx).unwrap();
    dx
}

#[test]
fn schur_step_equals_full_cholesky_step() {
    for (seed, lambda) in [(1, 0.0), (2, 1e-3), (3, 10.0)] {
        let mut g = landmark_world(15, 25, seed, true);
        // The reference in double precision: whichever factorization the fill picks, a
        // mixed-precision one refines only to a 1e-6 relative residual.
        let mut reference = SparseCholesky::default();
        reference.precision = Precision::Double;
        let full = solve_with(&mut g, Box::new(reference), lambda);
        let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for inner in [SchurInner::Cholesky, SchurInner::Dense, SchurInner::Pcg] {
            let schur = solve_with(&mut g, Box::new(Schur::new(inner)), lambda);
            let tol = if inner == SchurInner::Pcg { 1e-6 } else { 1e-9 };
            for (a, b) in full.iter().zip(&schur) {
                assert!(
                    (a - b).abs() <= tol * scale,
                    "{inner:?} λ={lambda}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn schur_reduced_system_is_the_camera_block() {
    let g = landmark_world(10, 12, 4, true);
    let sys = System::new(&g, Box::new(Schur::default())).unwrap();
    let p = &sys.structure().pattern;
    assert_eq!(p.num_kept_blocks, 9); // 10 poses, the first fixed
    let mut schur = Schur::default();
    schur.analyze(p).unwrap();
    assert_eq!(schur.reduced_pattern().dim(), 27);
}

#[test]
fn optimizing_with_schur_matches_cholesky() {
    let mut a = landmark_world(30, 40, 5, true);
    let mut b = landmark_world(30, 40, 5, true);
    let sa = Optimizer::new(Options::default()).optimize(&mut a).unwrap();
    let sb = Optimizer::new(Options {
        solver: SolverKind::Schur,
        ..Options::default()
    })
    .optimize(&mut b)
    .unwrap();
    assert!(
        (sa.final_chi2 - sb.final_chi2).abs() <= 1e-9 * sa.final_chi2.max(1e-12),
        "{} vs {}",
        sa.final_chi2,
        sb.final_chi2
    );
    assert!(sb.final_chi2 < 1e-6 * sb.initial_chi2);
}

#[test]
fn schur_rejects_connected_marginalized_vertices() {
    let mut g = Graph::new();
    let a = g.add_vertex(VertexSE2::new(0.0, 0.0, 0.0));
    let b = g.add_vertex(VertexSE2::new(1.0, 0.0, 0.0));
    g.set_fixed(a, true);
    g.add_edge(EdgeSE2::new(
        a,
        b,
        SE2::new(1.0, 0.0, 0.0),
        Matrix3::identity(),
    ))
    .unwrap();
    let c = g.add_vertex(VertexSE2::new(2.0, 0.0, 0.0));
    g.add_edge(EdgeSE2::new(
        b,
        c,
        SE2::new(1.0, 0.0, 0.0),
        Matrix3::identity(),
    ))
    .unwrap();
    g.set_marginalized(b, true);
    g.set_marginalized(c, true);
    let err = System::new(&g, Box::new(Schur::default()))
        .err()
        .expect("must refuse");
    assert!(err.to_string().contains("block diagonal"), "{err}");
}

#[test]
fn cli_schur_on_a_landmark_file_matches_cholesky() {
    let dir = std::env::var("GRAPHOPT_DATASETS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets")
        });
    let file = dir.join("simulation-pose-landmark.g2o");
    if !file.exists() {
        eprintln!(
            "SKIPPED: {} not found (set GRAPHOPT_DATASETS)",
            file.display()
        );
        return;
    }
    let tmp = std::env::temp_dir().join(format!("graphopt-cli-schur-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let mut finals = Vec::new();
    for solver in ["cholesky", "schur"] {
        let stats = tmp.join(format!("{solver}.json"));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_graphopt"))
            .args([
                "optimize",
                file.to_str().unwrap(),
                "--quiet",
                "--solver",
                solver,
                "--stats",
            ])
            .arg(&stats)
            .status()
            .unwrap();
        assert!(status.success());
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        if solver == "schur" {
            let details = json["solver_details"].as_str().unwrap();
            assert!(details.starts_with("36 marginalized blocks"), "{details}");
        }
        finals.push(json["final_chi2"].as_f64().unwrap());
    }
    assert!(
        (finals[0] - finals[1]).abs() < 1e-9 * finals[0],
        "{finals:?}"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn schur_with_mixed_block_sizes_equals_full_cholesky() {
    // One landmark kept in the reduced system: kept blocks of 3 and 2 take the general path.
    let mut g = landmark_world(15, 25, 6, true);
    let first = g.vertex_ids_of::<VertexPointXY>()[0];
    g.set_marginalized(first, false);
    // Both in double precision (see `schur_step_equals_full_cholesky_step`): a mixed-precision
    // factor refines only to a 1e-6 relative residual, whichever order its fill picks.
    let mut reference = SparseCholesky::default();
    reference.precision = Precision::Double;
    let full = solve_with(&mut g, Box::new(reference), 1e-3);
    let schur = Schur::with_precision(SchurInner::Cholesky, Precision::Double);
    let schur = solve_with(&mut g, Box::new(schur), 1e-3);
    let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in full.iter().zip(&schur) {
        assert!((a - b).abs() <= 1e-9 * scale, "{a} vs {b}");
    }
}

#[test]
fn schur_on_bundle_adjustment_equals_full_cholesky() {
    // BAL cameras (9) and points (3): the fixed-size elimination.
    use graphopt::types::sim::ba::{simulate, BaConfig};
    let mut g = simulate(
        &BaConfig {
            num_cameras: 6,
            num_points: 60,
            ..Default::default()
        },
        3,
    )
    .problem
    .graph;
    let first = g.any_vertex(0).unwrap();
    g.set_fixed(first, true);
    let full = solve_with(&mut g, Box::new(SparseCholesky::default()), 1e-2);
    let schur = solve_with(&mut g, Box::new(Schur::default()), 1e-2);
    let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in full.iter().zip(&schur) {
        assert!((a - b).abs() <= 1e-8 * scale, "{a} vs {b}");
    }
}

/// The precision asked of the Schur solver reaches the factorization of its reduced camera
/// system (a permuted, supernodal pattern): in `Mixed` it tries the `f32` factor and, as a BA
/// camera system's unknowns differ in scale by orders of magnitude (focal length, distortion),
/// says it fell back to `f64`; in `Double` it never tries. Both then give the same step.
#[test]
fn schur_precision_reaches_the_reduced_system() {
    use graphopt::core::solver::{Precision, SolverKind};
    use graphopt::types::sim::ba::{simulate, BaConfig};
    let mut g = simulate(
        &BaConfig {
            num_cameras: 40,
            num_points: 400,
            ..Default::default()
        },
        5,
    )
    .problem
    .graph;
    let first = g.any_vertex(0).unwrap();
    g.set_fixed(first, true);
    let mut steps = Vec::new();
    for precision in [Precision::Mixed, Precision::Double] {
        let mut sys = System::new(&g, SolverKind::Schur.build_with(precision)).unwrap();
        sys.build(&mut g);
        sys.set_lambda(1e-3);
        let mut dx = vec![0.0; sys.dim()];
        sys.solve(&mut dx).unwrap();
        let details = sys.solver().details();
        assert!(details.contains("supernodal"), "{details}");
        assert_eq!(
            details.contains("f32"),
            precision == Precision::Mixed,
            "{details}"
        );
        steps.push(dx);
    }
    let scale = steps[1].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in steps[0].iter().zip(&steps[1]) {
        assert!((a - b).abs() <= 1e-10 * scale, "{a} vs {b}");
    }
}

/// The Schur complement's forming is split over threads by ranges of the reduced system's
/// block columns, each entry receiving its terms in point order: the step is bit-for-bit the
/// same for any thread count (here on a street scene, whose points see a few consecutive
/// cameras, so that most points fall within one thread's range and some across two).
#[test]
fn schur_step_does_not_depend_on_thread_count() {
    use graphopt::types::sim::ba::{simulate, BaConfig, BaLayout};
    let step = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut g = simulate(
                &BaConfig {
                    layout: BaLayout::Street,
                    num_cameras: 12,
                    num_points: 400,
                    ..Default::default()
                },
                5,
            )
            .problem
            .graph;
            solve_with(&mut g, Box::new(Schur::default()), 1e-4)
        })
    };
    let one = step(1);
    assert!(one.iter().any(|v| *v != 0.0));
    for t in [2, 3] {
        let many = step(t);
        assert!(
            one.iter()
                .zip(&many)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{t} threads give another step"
        );
    }
}

/// A reduced system whose factor would exceed `factor_limit` is solved iteratively (PCG on
/// `S`, block-Jacobi), the switch and its reason in the details, with the direct solver's step
/// to the conjugate gradients' tolerance; under the limit the direct solver stays.
#[test]
fn schur_switches_to_conjugate_gradients_above_the_factor_limit() {
    use graphopt::types::sim::ba::{simulate, BaConfig, BaLayout};
    let problem = || {
        simulate(
            &BaConfig {
                layout: BaLayout::Street,
                num_cameras: 10,
                num_points: 300,
                ..Default::default()
            },
            9,
        )
        .problem
        .graph
    };
    let mut g = problem();
    let direct = solve_with(&mut g, Box::new(Schur::default()), 1e-3);
    let mut limited = Schur::default();
    limited.factor_limit = 100;
    let mut sys = System::new(&g, Box::new(limited)).unwrap();
    sys.build(&mut g);
    sys.set_lambda(1e-3);
    let mut dx = vec![0.0; sys.dim()];
    sys.solve(&mut dx).unwrap();
    let details = sys.solver().details();
    assert!(
        details.contains("iterative: the factor would hold") && details.contains("pcg"),
        "{details}"
    );
    let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = direct
        .iter()
        .zip(&dx)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    // (BA camera systems are ill-conditioned: a relative residual of 1e-6 leaves the step
    // within a few 1e-3.)
    assert!(err <= 1e-2 * scale, "{err} against {scale}");
    // The default limit keeps the direct solver.
    let sys = System::new(&g, Box::new(Schur::default())).unwrap();
    assert!(!sys.solver().details().contains("iterative"));
}

/// The marginalized blocks (landmarks) are laid out by the first kept block (pose) that sees
/// them, whatever their insertion order: the order in which the Schur complement visits them.
#[test]
fn marginalized_blocks_follow_their_first_kept_neighbour() {
    let g = landmark_world(15, 25, 9, true);
    let structure = graphopt::core::Structure::build(&g).unwrap();
    let p = &structure.pattern;
    let nk = p.num_kept_blocks;
    let first: Vec<usize> = (nk..p.num_blocks())
        .map(|j| p.block_row_idx[p.block_col_ptr[j]])
        .collect();
    assert!(
        first.iter().all(|&i| i < nk),
        "every landmark is seen by a pose"
    );
    assert!(first.windows(2).all(|w| w[0] <= w[1]), "{first:?}");
    // The landmarks were added at random places along the trajectory: the order is not theirs.
    let mut by_insertion: Vec<(u32, usize)> = g
        .vertex_ids_of::<VertexPointXY>()
        .iter()
        .map(|v| (structure.block_of[v.index()], v.index()))
        .collect();
    by_insertion.sort_by_key(|&(_, v)| v);
    assert!(by_insertion.windows(2).any(|w| w[0].0 > w[1].0));
}

/// A structure built for the Schur complement has no scalar row indices, and everything that
/// reads the pattern without them agrees with the full one: the column pointers, the entry
/// count, and `H x` from the block level.
#[test]
fn structure_without_scalar_rows_agrees_with_the_full_one() {
    use graphopt::core::Structure;
    let g = landmark_world(15, 25, 4, true);
    let (full, lean) = (
        Structure::build(&g).unwrap(),
        Structure::build_with(&g, false).unwrap(),
    );
    let (f, l) = (&full.pattern, &lean.pattern);
    assert!(l.row_idx.is_empty() && !f.row_idx.is_empty());
    assert_eq!(f.col_ptr, l.col_ptr);
    assert_eq!(f.nnz(), l.nnz());
    assert_eq!(f.nnz(), f.row_idx.len());
    let values: Vec<f64> = (0..f.nnz()).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
    let x: Vec<f64> = (0..f.dim()).map(|i| (i as f64 * 0.7).sin()).collect();
    let (mut yf, mut yl) = (vec![0.0; f.dim()], vec![0.0; f.dim()]);
    f.sym_matvec(&values, &x, &mut yf);
    l.sym_matvec(&values, &x, &mut yl);
    // Against a dense product from the full pattern's row indices.
    let n = f.dim();
    let mut dense = vec![0.0; n * n];
    for j in 0..n {
        for p in f.col_ptr[j]..f.col_ptr[j + 1] {
            let i = f.row_idx[p];
            dense[i * n + j] = values[p];
            dense[j * n + i] = values[p];
        }
    }
    for i in 0..n {
        let want: f64 = (0..n).map(|j| dense[i * n + j] * x[j]).sum();
        assert!(
            (yf[i] - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{} vs {want}",
            yf[i]
        );
        assert_eq!(yf[i], yl[i]);
    }
    // The Schur solver asks for the lean one.
    assert!(!Schur::default().reads_scalar_rows());
}
