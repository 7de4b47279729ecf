//! A scalar vertex and the difference edge between two of them, written out by hand (no
//! derive): the smallest problems with known answers (the lecture's 1D example). Shared by
//! the integration tests that include it with `#[path]`.
#![allow(dead_code)]

use graphopt::core::nalgebra::{SMatrix, SVector};
use graphopt::core::{Edge, Vertex, VertexId};

/// A real number, `oplus` is addition.
#[derive(Clone, Debug)]
pub struct Scalar(pub f64);
impl Vertex for Scalar {
    const DIM: usize = 1;
    fn oplus(&mut self, d: &[f64]) {
        self.0 += d[0];
    }
}

/// `e = x_j − x_i − z`, analytic Jacobian `[−1, 1]`.
#[derive(Clone, Debug)]
pub struct Difference {
    pub ids: (VertexId<Scalar>, VertexId<Scalar>),
    pub z: f64,
    pub info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 2> for Difference {
    type Vertices = (Scalar, Scalar);
    fn vertices(&self) -> (VertexId<Scalar>, VertexId<Scalar>) {
        self.ids
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (a, b): (&Scalar, &Scalar)) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(b.0 - a.0 - self.z)
    }
    fn linearize(&self, x: (&Scalar, &Scalar)) -> (SVector<f64, 1>, SMatrix<f64, 1, 2>) {
        (self.error(x), SMatrix::<f64, 1, 2>::new(-1.0, 1.0))
    }
}
