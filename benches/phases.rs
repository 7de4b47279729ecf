//! Per-phase cost of one iteration — linearize+accumulate, numeric factorization, solve — on the
//! shared datasets (when present) and on simulated worlds of growing size.
//!
//! `cargo bench --bench phases`; datasets from `$GRAPHOPT_DATASETS` or `../shared/datasets`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use graphopt::core::{Graph, LinearSolver, Schur, SchurInner, SparseCholesky, System};
use graphopt::types::io::bal::BalProblem;
use graphopt::types::sim::ba::{self, BaConfig};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::sim::world3d::{self, Sphere3dConfig};
use graphopt::types::G2oGraph;

/// Which solver a problem is measured with: sparse Cholesky of `H`, or (bundle adjustment) the
/// Schur complement on the points with a sparse Cholesky of the reduced camera system.
#[derive(Clone, Copy)]
enum Kind {
    Full,
    Schur,
}

impl Kind {
    fn solver(self) -> Box<dyn LinearSolver> {
        match self {
            Kind::Full => Box::new(SparseCholesky::default()),
            Kind::Schur => Box::new(Schur::new(SchurInner::Cholesky)),
        }
    }
}

fn datasets() -> PathBuf {
    std::env::var("GRAPHOPT_DATASETS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets"))
}

fn problems() -> Vec<(String, Graph, Kind)> {
    let mut out = Vec::new();
    for name in [
        "input_INTEL_g2o.g2o",
        "input_M3500_g2o.g2o",
        "sphere2500.g2o",
        "parking-garage.g2o",
        "simulation-pose-landmark.g2o",
    ] {
        let path = datasets().join(name);
        match G2oGraph::read(&path) {
            Ok(g) => out.push((
                name.trim_end_matches(".g2o").to_string(),
                g.graph,
                Kind::Full,
            )),
            Err(e) => eprintln!("SKIPPED {name}: {e}"),
        }
    }
    let bal = datasets().join("problem-49-7776-pre.txt");
    match BalProblem::read(&bal) {
        Ok(p) => out.push(("ladybug-49".to_string(), p.graph, Kind::Schur)),
        Err(e) => eprintln!("SKIPPED {}: {e}", bal.display()),
    }
    // Growing simulated worlds, to see how the cost of each phase grows with size.
    for poses in [1_000, 10_000, 100_000] {
        let w = World2d::simulate(&World2dConfig::for_poses(poses), 1);
        out.push((format!("sim2d-{poses}"), w.graph.graph, Kind::Full));
    }
    // 3D spheres of about 1k and 10k poses.
    for rings in [32, 100] {
        let w = world3d::sphere(
            &Sphere3dConfig {
                rings,
                poses_per_ring: rings,
                ..Default::default()
            },
            1,
        );
        out.push((
            format!("sim3d-{}", rings * rings),
            w.graph.graph,
            Kind::Full,
        ));
    }
    // Bundle adjustment with growing point counts.
    for (cameras, points) in [(16, 500), (32, 2_000), (64, 8_000)] {
        let w = ba::simulate(
            &BaConfig {
                num_cameras: cameras,
                num_points: points,
                ..Default::default()
            },
            1,
        );
        out.push((format!("simba-{points}"), w.problem.graph, Kind::Schur));
    }
    out
}

fn anchor(g: &mut Graph) {
    if g.num_fixed() == 0 {
        let first = g.any_vertex(0).expect("non-empty");
        g.set_fixed(first, true);
    }
}

fn phases(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase");
    group.sample_size(20);
    for (name, mut g, kind) in problems() {
        anchor(&mut g);
        let mut sys = System::new(&g, kind.solver()).expect("structure");
        sys.build(&mut g);
        // LM-like damping so every dataset factors at its initial estimate.
        sys.set_lambda(1e-5 * sys.max_diagonal());
        let pattern = sys.structure().pattern.clone();
        let values = sys.hessian_values().to_vec();
        let rhs: Vec<f64> = sys.gradient().iter().map(|b| -b).collect();
        let mut solver = kind.solver();
        solver.analyze(&pattern).unwrap();
        solver.factor(&pattern, &values).unwrap();
        eprintln!(
            "{name}: n = {}, nnz(H) = {}, {}: {}",
            pattern.dim(),
            pattern.nnz(),
            solver.name(),
            solver.details()
        );
        group.bench_function(BenchmarkId::new("linearize", &name), |b| {
            b.iter(|| sys.build(&mut g))
        });
        group.bench_function(BenchmarkId::new("factor", &name), |b| {
            b.iter(|| solver.factor(&pattern, &values).unwrap())
        });
        group.bench_function(BenchmarkId::new("solve", &name), |b| {
            b.iter(|| {
                let mut x = rhs.clone();
                solver.solve(&mut x).unwrap();
                x
            })
        });
        group.bench_function(BenchmarkId::new("analyze", &name), |b| {
            b.iter(|| {
                let mut s = kind.solver();
                s.analyze(&pattern).unwrap();
                s
            })
        });
    }
    group.finish();
}

criterion_group!(benches, phases);
criterion_main!(benches);
