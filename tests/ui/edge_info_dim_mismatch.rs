#![allow(unused_imports, dead_code)]
use graphopt_core::nalgebra::{Matrix1, Matrix2, Matrix3, SVector};
use graphopt_core::{Real, VertexId};
use graphopt_derive::{Edge, Vertex};

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = add)]
struct X<T = f64> {
    v: T,
}

fn add<T: Real>(x: &mut X<T>, d: &[T]) {
    x.v += d[0];
}

#[derive(Clone, Edge)]
#[edge(vertices(X, X), dim = 3, error = Self::residual)]
struct Diff {
    #[edge(ids)]
    ids: (VertexId<X>, VertexId<X>),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix2<f64>,
}

impl Diff {
    fn residual<T: Real>(&self, a: &X<T>, b: &X<T>) -> SVector<T, 3> {
        SVector::<T, 3>::new(b.v - a.v, a.v, b.v)
    }
}

fn main() {}
