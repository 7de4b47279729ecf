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
#[edge(vertices(X), dim = 1, error = Self::residual, jacobian = "analytic")]
struct Prior {
    #[edge(ids)]
    ids: (VertexId<X>,),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Prior {
    fn residual(&self, a: &X) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(a.v - self.z)
    }
}

fn main() {}
