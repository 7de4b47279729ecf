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

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = Plain::add)]
struct Plain(f64);

impl Plain {
    fn add(&mut self, d: &[f64]) {
        self.0 += d[0];
    }
}

#[derive(Clone, Edge)]
#[edge(vertices(Plain), dim = 1, error = Self::residual)]
struct Prior {
    #[edge(ids)]
    ids: (VertexId<Plain>,),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Prior {
    fn residual(&self, a: &Plain) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(a.0 - self.z)
    }
}

fn main() {}
