//! Linearize throughput of SE2 edges: the shipped analytic Jacobian (`graphopt-types`
//! `EdgeSE2`), the same error with `#[derive(Edge)]` autodiff (`Jet<6>`), and central
//! differences (`numeric_jacobian` of the shipped edge, 12 error evaluations).
//!
//! Uses M3500 from `${GRAPHOPT_DATASETS:-../shared/datasets}/input_M3500_g2o.g2o` when present,
//! a simulated chain of relative poses otherwise. Run with
//! `cargo bench --bench jacobians -- --quick`.
#![allow(missing_docs)] // criterion_group! emits an undocumented fn

#[path = "../tests/support/ad_slam2d.rs"]
mod ad_slam2d;

use std::hint::black_box;
use std::path::PathBuf;

use ad_slam2d::{AdEdgeSE2, AdPose};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use graphopt::core::nalgebra::Matrix3;
use graphopt::core::{numeric_jacobian, Edge, Graph};
use graphopt::types::{EdgeSE2, G2oGraph, VertexSE2, SE2};

/// Pairs of poses and their edges, in the three forms.
struct Problem {
    source: String,
    shipped: Vec<(VertexSE2, VertexSE2, EdgeSE2)>,
    derived: Vec<(AdPose, AdPose, AdEdgeSE2)>,
}

fn ad(v: &VertexSE2) -> AdPose {
    AdPose {
        t: v.0.t,
        theta: v.0.theta,
    }
}

fn load() -> Problem {
    let dir = std::env::var("GRAPHOPT_DATASETS").unwrap_or_else(|_| "../shared/datasets".into());
    let path = PathBuf::from(dir).join("input_M3500_g2o.g2o");
    let (source, graph) = match G2oGraph::read(&path) {
        Ok(g) => (path.display().to_string(), g.graph),
        Err(_) => ("simulated chain of 3500 poses".to_string(), simulate(3500)),
    };
    let mut ids = Graph::new();
    let mut shipped = Vec::new();
    let mut derived = Vec::new();
    for e in graph.edges_of::<EdgeSE2, 3, 6>() {
        let (a, b) = (*graph.vertex(e.ids.0), *graph.vertex(e.ids.1));
        let (ia, ib) = (ids.add_vertex(ad(&a)), ids.add_vertex(ad(&b)));
        let z = AdPose {
            t: e.measurement.t,
            theta: e.measurement.theta,
        };
        derived.push((
            ad(&a),
            ad(&b),
            AdEdgeSE2 {
                ids: (ia, ib),
                z,
                info: e.information,
            },
        ));
        shipped.push((a, b, e.clone()));
    }
    Problem {
        source,
        shipped,
        derived,
    }
}

fn simulate(n: usize) -> Graph {
    let mut g = Graph::new();
    let mut prev = g.add_vertex(VertexSE2::new(0.0, 0.0, 0.0));
    for k in 1..n {
        let f = k as f64;
        let v = g.add_vertex(VertexSE2::new(f.cos() * f, f.sin() * f, (0.1 * f).sin()));
        let z = SE2::new(1.0, 0.1 * (0.3 * f).sin(), 0.05 * (0.7 * f).cos());
        g.add_edge(EdgeSE2::new(prev, v, z, Matrix3::identity()))
            .expect("vertices in graph");
        prev = v;
    }
    g
}

fn bench(c: &mut Criterion) {
    let p = load();
    eprintln!("jacobians: {} SE2 edges from {}", p.shipped.len(), p.source);
    let mut group = c.benchmark_group("linearize_se2");
    group.throughput(Throughput::Elements(p.shipped.len() as u64));
    group.bench_function("analytic", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (a, v, e) in &p.shipped {
                let (err, jac) = e.linearize((a, v));
                acc += err[0] + jac[(0, 2)];
            }
            black_box(acc)
        })
    });
    group.bench_function("autodiff", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (a, v, e) in &p.derived {
                let (err, jac) = e.linearize((a, v));
                acc += err[0] + jac[(0, 2)];
            }
            black_box(acc)
        })
    });
    group.bench_function("numeric", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (a, v, e) in &p.shipped {
                let err = e.error((a, v));
                let jac = numeric_jacobian(e, (a, v));
                acc += err[0] + jac[(0, 2)];
            }
            black_box(acc)
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
