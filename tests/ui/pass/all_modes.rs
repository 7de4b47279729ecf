//! All three Jacobian modes, one to six vertices, tuple structs and non-f64 fields.
use graphopt_core::nalgebra::{Matrix1, Matrix2, SMatrix, SVector, Vector2};
use graphopt_core::{Edge as _, Graph};
use graphopt_core::{Lift, Real, VertexId};
use graphopt_derive::{Edge, Vertex};

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 2, oplus = add2)]
struct P<T = f64>(Vector2<T>, &'static str);

fn add2<T: Real>(x: &mut P<T>, d: &[T]) {
    x.0.x += d[0];
    x.0.y += d[1];
}

#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = add1)]
struct S<T = f64> {
    v: [T; 1],
    label: u32,
}

fn add1<T: Real>(x: &mut S<T>, d: &[T]) {
    x.v[0] += d[0];
}

#[derive(Clone, Edge)]
#[edge(vertices(P, S, S, S, S, P), dim = 2, error = Self::residual)]
struct Six {
    #[edge(ids)]
    ids: (
        VertexId<P>,
        VertexId<S>,
        VertexId<S>,
        VertexId<S>,
        VertexId<S>,
        VertexId<P>,
    ),
    #[edge(measurement)]
    z: Vector2<f64>,
    #[edge(information)]
    info: SMatrix<f64, 2, 2>,
}

impl Six {
    fn residual<T: Real>(
        &self,
        a: &P<T>,
        b: &S<T>,
        c: &S<T>,
        d: &S<T>,
        e: &S<T>,
        f: &P<T>,
    ) -> SVector<T, 2> {
        let s = b.v[0] * c.v[0] + d.v[0].sin() * e.v[0].exp();
        (a.0 - f.0) * s - self.z.lift::<T>()
    }
}

#[derive(Clone, Edge)]
#[edge(vertices(S), dim = 1, error = Self::residual, jacobian = "analytic", jacobians = Self::jac)]
struct Prior(
    #[edge(ids)] (VertexId<S>,),
    #[edge(measurement)] f64,
    #[edge(information)] Matrix1<f64>,
);

impl Prior {
    fn residual(&self, a: &S) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(a.v[0] - self.1)
    }
    fn jac(&self, _: &S) -> (Matrix1<f64>,) {
        (Matrix1::identity(),)
    }
}

#[derive(Clone, Edge)]
#[edge(vertices(P, P), dim = 2, error = Self::residual, jacobian = "numeric")]
struct Between {
    #[edge(ids)]
    ids: (VertexId<P>, VertexId<P>),
    #[edge(measurement)]
    z: Vector2<f64>,
    #[edge(information)]
    info: Matrix2<f64>,
}

impl Between {
    fn residual(&self, a: &P, b: &P) -> SVector<f64, 2> {
        b.0 - a.0 - self.z
    }
}

fn main() {
    let mut g = Graph::new();
    let p = g.add_vertex(P(Vector2::new(1.0, 2.0), "p"));
    let q = g.add_vertex(P(Vector2::new(0.0, 1.0), "q"));
    let s: Vec<_> = (0..4)
        .map(|k| {
            g.add_vertex(S {
                v: [0.1 * k as f64],
                label: k,
            })
        })
        .collect();
    let six = Six {
        ids: (p, s[0], s[1], s[2], s[3], q),
        z: Vector2::new(0.5, 0.5),
        info: Matrix2::identity(),
    };
    let x = (
        g.vertex(p),
        g.vertex(s[0]),
        g.vertex(s[1]),
        g.vertex(s[2]),
        g.vertex(s[3]),
        g.vertex(q),
    );
    let (_, j) = six.linearize(x);
    let n = graphopt_core::numeric_jacobian(&six, x);
    assert!((j - n).abs().max() < 1e-7);
    g.add_edge(six).unwrap();
    g.add_edge(Prior((s[0],), 1.0, Matrix1::identity()))
        .unwrap();
    g.add_edge(Between {
        ids: (p, q),
        z: Vector2::new(1.0, 1.0),
        info: Matrix2::identity(),
    })
    .unwrap();
}
