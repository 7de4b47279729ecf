//! Linearize throughput of the shipped edges, per edge type: the analytic Jacobian
//! (`Edge::linearize`), the forward-mode autodiff of the very same error function
//! (`linearize_autodiff`: the edge's `residual::<Jet<N>>` on the vertices' seeded lifts, what
//! `#[derive(Edge)]` generates for a user edge), and central differences (`numeric_jacobian`,
//! 2 error evaluations per tangent coordinate).
//!
//! - `linearize_se2`: the `EdgeSE2` of M3500 (`input_M3500_g2o.g2o`), or a simulated chain;
//! - `linearize_se3`: the `EdgeSE3` (quaternion chart) of sphere2500 (`sphere2500.g2o`), or the
//!   simulated sphere;
//! - `linearize_bal`: the `EdgeBalProjection` of Ladybug-49 (`problem-49-7776-pre.txt`), or a
//!   simulated BA problem.
//!
//! Datasets from `${GRAPHOPT_DATASETS:-../shared/datasets}`. Run pinned, one thread:
//! `taskset -c 1 cargo bench --bench jacobians -- --quick`.
#![allow(missing_docs)] // criterion_group! emits an undocumented fn

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use graphopt::core::nalgebra::{SMatrix, SVector};
use graphopt::core::{numeric_jacobian, Edge, Graph, Vertex};
use graphopt::types::io::bal::BalProblem;
use graphopt::types::sim::ba::{self, BaConfig};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::sim::world3d::{sphere, Sphere3dConfig};
use graphopt::types::{EdgeBalProjection, EdgeSE2, EdgeSE3, G2oGraph};

fn dataset(name: &str) -> PathBuf {
    let dir = std::env::var("GRAPHOPT_DATASETS").unwrap_or_else(|_| "../shared/datasets".into());
    PathBuf::from(dir).join(name)
}

fn g2o_or(name: &str, simulated: impl FnOnce() -> (String, Graph)) -> (String, Graph) {
    let path = dataset(name);
    match G2oGraph::read(&path) {
        Ok(g) => (path.display().to_string(), g.graph),
        Err(_) => simulated(),
    }
}

/// Benchmarks the three Jacobians of every edge of type `Ed` (between an `A` and a `B`) in
/// `graph`, on copies of the vertex pairs laid out next to the edges.
fn bench_edges<A: Vertex, B: Vertex, Ed, const E: usize, const D: usize>(
    c: &mut Criterion,
    group_name: &str,
    source: &str,
    graph: &Graph,
    autodiff: impl Fn(&Ed, (&A, &B)) -> (SVector<f64, E>, SMatrix<f64, E, D>),
) where
    Ed: Edge<E, D, Vertices = (A, B)>,
{
    let items: Vec<(A, B, Ed)> = graph
        .edges_of::<Ed, E, D>()
        .iter()
        .map(|e| {
            let (ia, ib) = e.vertices();
            (
                graph.vertex(ia).clone(),
                graph.vertex(ib).clone(),
                e.clone(),
            )
        })
        .collect();
    eprintln!(
        "jacobians: {} edges ({group_name}) from {source}",
        items.len()
    );
    let mut group = c.benchmark_group(group_name);
    group.throughput(Throughput::Elements(items.len() as u64));
    // Every result goes through `black_box` whole: reading one entry would let the compiler
    // drop the lanes of the jets (or the Jacobian entries) nobody reads.
    group.bench_function("analytic", |b| {
        b.iter(|| {
            for (va, vb, e) in &items {
                black_box(&e.linearize((va, vb)));
            }
        })
    });
    group.bench_function("autodiff", |b| {
        b.iter(|| {
            for (va, vb, e) in &items {
                black_box(&autodiff(e, (va, vb)));
            }
        })
    });
    group.bench_function("numeric", |b| {
        b.iter(|| {
            for (va, vb, e) in &items {
                black_box(&(e.error((va, vb)), numeric_jacobian(e, (va, vb))));
            }
        })
    });
    group.finish();
}

fn bench_se2(c: &mut Criterion) {
    let (source, graph) = g2o_or("input_M3500_g2o.g2o", || {
        let w = World2d::simulate(&World2dConfig::for_poses(3500), 1);
        ("simulated 2D world of 3500 poses".into(), w.graph.graph)
    });
    bench_edges::<_, _, EdgeSE2, 3, 6>(c, "linearize_se2", &source, &graph, |e, x| {
        e.linearize_autodiff(x)
    });
}

fn bench_se3(c: &mut Criterion) {
    let (source, graph) = g2o_or("sphere2500.g2o", || {
        let w = sphere(&Sphere3dConfig::default(), 1);
        ("simulated sphere (50 × 50 poses)".into(), w.graph.graph)
    });
    bench_edges::<_, _, EdgeSE3, 6, 12>(c, "linearize_se3", &source, &graph, |e, x| {
        e.linearize_autodiff(x)
    });
}

fn bench_bal(c: &mut Criterion) {
    let path = dataset("problem-49-7776-pre.txt");
    let (source, graph) = match BalProblem::read(&path) {
        Ok(p) => (path.display().to_string(), p.graph),
        Err(_) => (
            "simulated BA problem".to_string(),
            ba::simulate(&BaConfig::default(), 1).problem.graph,
        ),
    };
    bench_edges::<_, _, EdgeBalProjection, 2, 12>(c, "linearize_bal", &source, &graph, |e, x| {
        e.linearize_autodiff(x)
    });
}

criterion_group!(benches, bench_se2, bench_se3, bench_bal);
criterion_main!(benches);
