// The facade's paths, with the core named explicitly in both accepted spellings.
#![allow(unused_imports, dead_code)]
use graphopt::core::nalgebra::{Matrix1, SVector};
use graphopt::core::Real;
use graphopt::{Edge, Vertex, VertexId};

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = add, crate = graphopt::core)]
struct X<T = f64> {
    v: T,
}

fn add<T: Real>(x: &mut X<T>, d: &[T]) {
    x.v += d[0];
}

#[derive(Clone, Debug, Edge)]
#[edge(vertices(X), dim = 1, error = Self::residual, crate = "::graphopt::core")]
struct Prior {
    #[edge(ids)]
    ids: (VertexId<X>,),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Prior {
    fn residual<T: Real>(&self, x: &X<T>) -> SVector<T, 1> {
        SVector::<T, 1>::new(x.v - self.z)
    }
}

fn main() {}
