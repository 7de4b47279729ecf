//! A custom vertex and edge, end to end: fit the curve `y = a·exp(b·x) + c` to noisy samples.
//!
//! The vertex is the parameter vector `(a, b, c)`; each sample is a unary edge whose error
//! `a·exp(b·x) + c − y` is written once, generic over the scalar, and differentiated by the
//! derive with dual numbers.
//!
//! Run with `cargo run --example custom_edge`.

use graphopt::core::nalgebra::{Matrix1, SVector};
use graphopt::core::{Optimizer, Options, Real};
use graphopt::{Edge, Graph, Vertex, VertexId};

/// Curve parameters `(a, b, c)`, Euclidean update.
#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 3, oplus = add)]
struct Curve<T = f64> {
    a: T,
    b: T,
    c: T,
}

fn add<T: Real>(p: &mut Curve<T>, d: &[T]) {
    p.a += d[0];
    p.b += d[1];
    p.c += d[2];
}

/// One sample `(x, y)`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(Curve), dim = 1, error = Self::residual, jacobian = "autodiff")]
struct Sample {
    #[edge(ids)]
    ids: (VertexId<Curve>,),
    #[edge(measurement)]
    xy: [f64; 2],
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Sample {
    fn residual<T: Real>(&self, p: &Curve<T>) -> SVector<T, 1> {
        let [x, y] = self.xy;
        SVector::<T, 1>::new(p.a * (p.b * x).exp() + p.c - y)
    }
}

fn main() {
    let (a, b, c) = (2.0, -0.7, 0.5);
    let sigma = 0.01;
    let mut g = Graph::new();
    let curve = g.add_vertex(Curve {
        a: 1.0,
        b: 0.0,
        c: 0.0,
    });
    // Deterministic pseudo-noise in [−σ, σ].
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    for k in 0..50 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let noise = sigma * ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
        let x = k as f64 * 0.1;
        g.add_edge(Sample {
            ids: (curve,),
            xy: [x, a * (b * x).exp() + c + noise],
            info: Matrix1::new(1.0 / (sigma * sigma)),
        })
        .expect("the curve vertex is in the graph");
    }
    let summary = Optimizer::new(Options::default())
        .optimize(&mut g)
        .expect("optimization runs");
    let fit = g.vertex(curve);
    println!(
        "chi2 {:.3e} -> {:.3e} in {} iterations ({})",
        summary.initial_chi2, summary.final_chi2, summary.iterations, summary.stop_reason
    );
    println!("fit   a = {:.4}, b = {:.4}, c = {:.4}", fit.a, fit.b, fit.c);
    println!("truth a = {a:.4}, b = {b:.4}, c = {c:.4}");
    assert!((fit.a - a).abs() < 0.05 && (fit.b - b).abs() < 0.05 && (fit.c - c).abs() < 0.05);
}
