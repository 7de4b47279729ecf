#![allow(unused_imports, dead_code)]
//! Every mistake is reported at once.
use graphopt_core::nalgebra::{Matrix2, SVector};
use graphopt_core::VertexId;
use graphopt_derive::Edge;

#[derive(Clone, Edge)]
#[edge(vertices(), dim = 0, jacobian = "symbolic")]
struct Bad {
    #[edge(ids)]
    ids: (),
    #[edge(information)]
    info: Matrix2<f64>,
    #[edge(information)]
    info2: Matrix2<f64>,
}

fn main() {}
