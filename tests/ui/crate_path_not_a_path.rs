// `crate = "..."` must hold a path to the core crate.
#![allow(unused_imports, dead_code)]
use graphopt::core::Real;
use graphopt::Vertex;

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = add, crate = "graphopt core")]
struct X<T = f64> {
    v: T,
}

fn add<T: Real>(x: &mut X<T>, d: &[T]) {
    x.v += d[0];
}

fn main() {}
