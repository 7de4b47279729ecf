//! A custom vertex and custom edges declared with the derives from outside the crates, as a
//! user would, and optimized to a known answer.

use graphopt::core::nalgebra::{Matrix1, SVector};
use graphopt::core::{Lift, Measured, Optimizer, Options, Real};
use graphopt::{Edge, Graph, Vertex, VertexId};

/// A circle `(cx, cy, r)`, Euclidean update.
#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 3, oplus = circle_oplus)]
struct Circle<T = f64> {
    center: [T; 2],
    r: T,
}

fn circle_oplus<T: Real>(c: &mut Circle<T>, d: &[T]) {
    c.center[0] += d[0];
    c.center[1] += d[1];
    c.r += d[2];
}

/// A measured point lies on the circle: `e = ‖p − c‖ − r`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(Circle), dim = 1, error = Self::residual)]
struct OnCircle {
    #[edge(ids)]
    ids: (VertexId<Circle>,),
    #[edge(measurement)]
    point: [f64; 2],
    #[edge(information)]
    info: Matrix1<f64>,
}

impl OnCircle {
    fn residual<T: Real>(&self, c: &Circle<T>) -> SVector<T, 1> {
        let p = self.point.lift::<T>();
        let (dx, dy) = (p[0] - c.center[0], p[1] - c.center[1]);
        SVector::<T, 1>::new(dx.hypot(dy) - c.r)
    }
}

#[test]
fn fits_a_circle_through_exact_points() {
    let (cx, cy, r) = (1.5, -2.0, 3.0);
    let mut g = Graph::new();
    let c = g.add_vertex(Circle {
        center: [0.0, 0.0],
        r: 1.0,
    });
    for k in 0..12 {
        let a = k as f64 * 0.5 + 0.1;
        g.add_edge(OnCircle {
            ids: (c,),
            point: [cx + r * a.cos(), cy + r * a.sin()],
            info: Matrix1::identity(),
        })
        .unwrap();
    }
    let summary = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    let fit = g.vertex(c);
    assert!(summary.final_chi2 < 1e-16, "{summary:?}");
    assert!((fit.center[0] - cx).abs() < 1e-8, "{fit:?}");
    assert!((fit.center[1] - cy).abs() < 1e-8, "{fit:?}");
    assert!((fit.r - r).abs() < 1e-8, "{fit:?}");
}

/// A scalar on the real line, not generic: `Vertex` only (for numeric and analytic edges).
#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 1, oplus = Scalar::add)]
struct Scalar(f64);

impl Scalar {
    fn add(&mut self, d: &[f64]) {
        self.0 += d[0];
    }
}

/// `x_j − x_i = z`, central differences.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(Scalar, Scalar), dim = 1, error = Self::residual, jacobian = "numeric")]
struct Step {
    #[edge(ids)]
    ids: (VertexId<Scalar>, VertexId<Scalar>),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Step {
    fn residual(&self, a: &Scalar, b: &Scalar) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(b.0 - a.0 - self.z)
    }
}

/// `x = z`, analytic Jacobian.
#[derive(Clone, Debug, Edge)]
#[edge(
    vertices(Scalar),
    dim = 1,
    error = Self::residual,
    jacobian = "analytic",
    jacobians = Self::jacobians
)]
struct Anchor {
    #[edge(ids)]
    ids: (VertexId<Scalar>,),
    #[edge(measurement)]
    z: f64,
    #[edge(information)]
    info: Matrix1<f64>,
}

impl Anchor {
    fn residual(&self, a: &Scalar) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(a.0 - self.z)
    }
    fn jacobians(&self, _: &Scalar) -> (Matrix1<f64>,) {
        (Matrix1::identity(),)
    }
}

/// A 1D chain with an anchor at 0 and steps of 1, 2, 3, …: the least-squares solution is the
/// exact one, `x_k = k(k+1)/2`, since the measurements are consistent.
#[test]
fn solves_a_1d_chain_exactly() {
    let mut g = Graph::new();
    let ids: Vec<_> = (0..10)
        .map(|k| g.add_vertex(Scalar(k as f64 * 0.3)))
        .collect();
    g.add_edge(Anchor {
        ids: (ids[0],),
        z: 0.0,
        info: Matrix1::new(10.0),
    })
    .unwrap();
    for k in 1..ids.len() {
        g.add_edge(Step {
            ids: (ids[k - 1], ids[k]),
            z: k as f64,
            info: Matrix1::identity(),
        })
        .unwrap();
    }
    Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    for (k, id) in ids.iter().enumerate() {
        let want = (k * (k + 1) / 2) as f64;
        assert!(
            (g.vertex(*id).0 - want).abs() < 1e-6,
            "x{k} = {:?}",
            g.vertex(*id)
        );
    }
}

#[test]
fn measurement_accessors_are_generated() {
    let mut g = Graph::new();
    let a = g.add_vertex(Scalar(0.0));
    let mut e = Anchor {
        ids: (a,),
        z: 1.0,
        info: Matrix1::identity(),
    };
    assert_eq!(*e.measurement(), 1.0);
    e.set_measurement(2.5);
    assert_eq!(e.z, 2.5);
}
