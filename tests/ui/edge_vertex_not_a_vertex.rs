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
#[edge(vertices(X, String), dim = 1, error = Self::residual, jacobian = "numeric")]
struct Wrong {
    #[edge(ids)]
    ids: (VertexId<X>, VertexId<String>),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Wrong {
    fn residual(&self, a: &X, _b: &String) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(a.v - self.z)
    }
}

fn main() {}
