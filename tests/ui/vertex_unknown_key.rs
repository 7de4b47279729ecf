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
#[vertex(dims = 2, oplus = add2)]
struct P<T = f64> {
    p: [T; 2],
}

fn add2<T: Real>(x: &mut P<T>, d: &[T]) {
    x.p[0] += d[0];
    x.p[1] += d[1];
}

fn main() {}
