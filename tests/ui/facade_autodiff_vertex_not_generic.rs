// With the facade's paths only: an autodiff edge on a vertex that is not generic over its
// scalar is the mistake left once the derive finds the core by itself.
#![allow(unused_imports, dead_code)]
use graphopt::core::nalgebra::{Matrix1, SVector};
use graphopt::{Edge, Vertex, VertexId};

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = Height::add)]
struct Height(f64);

impl Height {
    fn add(&mut self, d: &[f64]) {
        self.0 += d[0];
    }
}

#[derive(Clone, Debug, Edge)]
#[edge(vertices(Height), dim = 1, error = Self::residual)]
struct Altimeter {
    #[edge(ids)]
    ids: (VertexId<Height>,),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Altimeter {
    fn residual(&self, h: &Height) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(h.0 - self.z)
    }
}

fn main() {}
