//! Linearize throughput of SE2 and SE3 edges: the shipped analytic Jacobian (`graphopt-types`
//! `EdgeSE2`, `EdgeSE3`), the same error with `#[derive(Edge)]` autodiff (`Jet<6>`, `Jet<12>`,
//! the mirrors of `tests/support/ad_slam2d.rs` and `ad_slam3d.rs`), and central differences
//! (`numeric_jacobian` of the shipped edge, 12 or 24 error evaluations).
//!
//! Uses M3500 from `${GRAPHOPT_DATASETS:-../shared/datasets}/input_M3500_g2o.g2o` and
//! sphere2500 from `.../sphere2500.g2o` when present, a simulated chain of relative poses and
//! the simulated sphere world (`graphopt_types::sim::world3d::sphere`) otherwise. Run with
//! `cargo bench --bench jacobians -- --quick`.
#![allow(missing_docs)] // criterion_group! emits an undocumented fn

#[path = "../tests/support/ad_slam2d.rs"]
mod ad_slam2d;
#[path = "../tests/support/ad_slam3d.rs"]
mod ad_slam3d;

use std::hint::black_box;
use std::path::PathBuf;

use ad_slam2d::{AdEdgeSE2, AdPose};
use ad_slam3d::{AdEdgeSE3, AdVertexSE3};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use graphopt::core::nalgebra::Matrix3;
use graphopt::core::{numeric_jacobian, Edge, Graph};
use graphopt::types::sim::world3d::{sphere, Sphere3dConfig};
use graphopt::types::{EdgeSE2, EdgeSE3, G2oGraph, VertexSE2, VertexSE3, SE2};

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

fn dataset(name: &str) -> PathBuf {
    let dir = std::env::var("GRAPHOPT_DATASETS").unwrap_or_else(|_| "../shared/datasets".into());
    PathBuf::from(dir).join(name)
}

fn load() -> Problem {
    let path = dataset("input_M3500_g2o.g2o");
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

/// Pairs of 3D poses and their edges, shipped and derived.
struct Problem3d {
    source: String,
    shipped: Vec<(VertexSE3, VertexSE3, EdgeSE3)>,
    derived: Vec<(AdVertexSE3, AdVertexSE3, AdEdgeSE3)>,
}

fn load_3d() -> Problem3d {
    let path = dataset("sphere2500.g2o");
    let (source, graph) = match G2oGraph::read(&path) {
        Ok(g) => (path.display().to_string(), g.graph),
        Err(_) => (
            "simulated sphere (50 × 50 poses)".to_string(),
            sphere(&Sphere3dConfig::default(), 1).graph.graph,
        ),
    };
    let mut ids = Graph::new();
    let mut shipped = Vec::new();
    let mut derived = Vec::new();
    for e in graph.edges_of::<EdgeSE3, 6, 12>() {
        let (a, b) = (*graph.vertex(e.ids.0), *graph.vertex(e.ids.1));
        let (wa, wb) = (AdVertexSE3::from(&a), AdVertexSE3::from(&b));
        let ab = (ids.add_vertex(wa), ids.add_vertex(wb));
        derived.push((wa, wb, AdEdgeSE3::new(ab, e.measurement, e.information)));
        shipped.push((a, b, e.clone()));
    }
    Problem3d {
        source,
        shipped,
        derived,
    }
}

fn bench_se3(c: &mut Criterion) {
    let p = load_3d();
    eprintln!("jacobians: {} SE3 edges from {}", p.shipped.len(), p.source);
    let mut group = c.benchmark_group("linearize_se3");
    group.throughput(Throughput::Elements(p.shipped.len() as u64));
    group.bench_function("analytic", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (a, v, e) in &p.shipped {
                let (err, jac) = e.linearize((a, v));
                acc += err[0] + jac[(3, 4)];
            }
            black_box(acc)
        })
    });
    group.bench_function("autodiff", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (a, v, e) in &p.derived {
                let (err, jac) = e.linearize((a, v));
                acc += err[0] + jac[(3, 4)];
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
                acc += err[0] + jac[(3, 4)];
            }
            black_box(acc)
        })
    });
    group.finish();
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

criterion_group!(benches, bench, bench_se3);
criterion_main!(benches);
