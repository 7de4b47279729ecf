//! Per-phase cost of one iteration — linearize+accumulate, numeric factorization, solve — on the
//! shared datasets (when present) and on simulated worlds of growing size.
//!
//! `cargo bench --bench phases`; datasets from `$GRAPHOPT_DATASETS` or `../shared/datasets`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use graphopt::core::{Graph, LinearSolver, SparseCholesky, System};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::G2oGraph;

fn datasets() -> PathBuf {
    std::env::var("GRAPHOPT_DATASETS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets"))
}

fn problems() -> Vec<(String, Graph)> {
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
            Ok(g) => out.push((name.trim_end_matches(".g2o").to_string(), g.graph)),
            Err(e) => eprintln!("SKIPPED {name}: {e}"),
        }
    }
    // Growing simulated worlds, to see how the cost of each phase grows with size.
    for poses in [1_000, 10_000, 100_000] {
        let w = World2d::simulate(&World2dConfig::for_poses(poses), 1);
        out.push((format!("sim2d-{poses}"), w.graph.graph));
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
    for (name, mut g) in problems() {
        anchor(&mut g);
        let mut sys = System::new(&g, Box::new(SparseCholesky::default())).expect("structure");
        sys.build(&mut g);
        // LM-like damping so every dataset factors at its initial estimate.
        sys.set_lambda(1e-5 * sys.max_diagonal());
        let pattern = sys.structure().pattern.clone();
        let values = sys.hessian_values().to_vec();
        let rhs: Vec<f64> = sys.gradient().iter().map(|b| -b).collect();
        let mut chol = SparseCholesky::default();
        chol.analyze(&pattern).unwrap();
        chol.factor(&pattern, &values).unwrap();
        eprintln!(
            "{name}: n = {}, nnz(H) = {}, nnz(L) = {:?}, supernodal = {:?}",
            pattern.dim(),
            pattern.nnz(),
            chol.factor_nnz(),
            chol.is_supernodal()
        );
        group.bench_function(BenchmarkId::new("linearize", &name), |b| {
            b.iter(|| sys.build(&mut g))
        });
        group.bench_function(BenchmarkId::new("factor", &name), |b| {
            b.iter(|| chol.factor(&pattern, &values).unwrap())
        });
        group.bench_function(BenchmarkId::new("solve", &name), |b| {
            b.iter(|| {
                let mut x = rhs.clone();
                chol.solve(&mut x).unwrap();
                x
            })
        });
        group.bench_function(BenchmarkId::new("analyze", &name), |b| {
            b.iter(|| {
                let mut s = SparseCholesky::default();
                s.analyze(&pattern).unwrap();
                s
            })
        });
    }
    group.finish();
}

criterion_group!(benches, phases);
criterion_main!(benches);
