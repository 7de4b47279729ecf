//! A load-independent companion to `benches/jacobians.rs`: linearizes every edge of one shipped
//! type `REPS` times, analytically or by autodiff, in a function of its own, so that
//! `valgrind --tool=callgrind --toggle-collect=<that function>` counts the instructions of that
//! work alone (a shared machine skews wall-clock timings; instruction counts do not move).
//!
//! ```text
//! cargo build --release -p graphopt-types --example jacobian_cost
//! valgrind --tool=callgrind --toggle-collect='*run_autodiff*' \
//!     target/release/examples/jacobian_cost se3 autodiff
//! ```
//!
//! Arguments: `se2 | se3 | bal`, then `analytic | autodiff`. Datasets (M3500, sphere2500,
//! Ladybug-49) from `${GRAPHOPT_DATASETS:-../shared/datasets}`. Every result goes through
//! `black_box` whole, as in the bench, so that no lane of a jet can be optimized away. It
//! prints the ns per edge.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use graphopt_core::nalgebra::{SMatrix, SVector};
use graphopt_core::{Edge, Graph, Vertex};
use graphopt_types::io::bal::BalProblem;
use graphopt_types::{EdgeBalProjection, EdgeSE2, EdgeSE3, G2oGraph};

const REPS: usize = 20;

fn dataset(name: &str) -> PathBuf {
    let dir = std::env::var("GRAPHOPT_DATASETS").unwrap_or_else(|_| "../shared/datasets".into());
    PathBuf::from(dir).join(name)
}

type Items<A, B, Ed> = Vec<(A, B, Ed)>;

fn items<
    A: Vertex,
    B: Vertex,
    Ed: Edge<E, D, Vertices = (A, B)>,
    const E: usize,
    const D: usize,
>(
    graph: &Graph,
) -> Items<A, B, Ed> {
    graph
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
        .collect()
}

#[inline(never)]
fn run_analytic<
    A: Vertex,
    B: Vertex,
    Ed: Edge<E, D, Vertices = (A, B)>,
    const E: usize,
    const D: usize,
>(
    items: &Items<A, B, Ed>,
) {
    for _ in 0..REPS {
        for (a, b, e) in items {
            black_box(&e.linearize((a, b)));
        }
    }
}

#[inline(never)]
fn run_autodiff<A: Vertex, B: Vertex, Ed, const E: usize, const D: usize>(
    items: &Items<A, B, Ed>,
    f: impl Fn(&Ed, (&A, &B)) -> (SVector<f64, E>, SMatrix<f64, E, D>),
) {
    for _ in 0..REPS {
        for (a, b, e) in items {
            black_box(&f(e, (a, b)));
        }
    }
}

fn run<A: Vertex, B: Vertex, Ed: Edge<E, D, Vertices = (A, B)>, const E: usize, const D: usize>(
    items: &Items<A, B, Ed>,
    mode: &str,
    ad: impl Fn(&Ed, (&A, &B)) -> (SVector<f64, E>, SMatrix<f64, E, D>),
) -> Result<(), String> {
    let t = Instant::now();
    match mode {
        "analytic" => run_analytic(items),
        "autodiff" => run_autodiff(items, ad),
        _ => return Err(format!("unknown mode {mode:?} (analytic | autodiff)")),
    }
    let ns = t.elapsed().as_nanos() as f64 / (REPS * items.len()) as f64;
    println!("{} edges, {ns:.1} ns/edge", items.len());
    Ok(())
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(kind), Some(mode)) = (args.get(1), args.get(2)) else {
        return Err("usage: jacobian_cost se2|se3|bal analytic|autodiff".into());
    };
    match kind.as_str() {
        "se2" => {
            let g = G2oGraph::read(&dataset("input_M3500_g2o.g2o")).map_err(|e| e.to_string())?;
            let it = items::<_, _, EdgeSE2, 3, 6>(&g.graph);
            run(&it, mode, |e, x| e.linearize_autodiff(x))
        }
        "se3" => {
            let g = G2oGraph::read(&dataset("sphere2500.g2o")).map_err(|e| e.to_string())?;
            let it = items::<_, _, EdgeSE3, 6, 12>(&g.graph);
            run(&it, mode, |e, x| e.linearize_autodiff(x))
        }
        "bal" => {
            let p =
                BalProblem::read(&dataset("problem-49-7776-pre.txt")).map_err(|e| e.to_string())?;
            let it = items::<_, _, EdgeBalProjection, 2, 12>(&p.graph);
            run(&it, mode, |e, x| e.linearize_autodiff(x))
        }
        _ => Err(format!("unknown edge type {kind:?} (se2 | se3 | bal)")),
    }
}
