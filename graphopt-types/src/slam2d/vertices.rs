//! 2D vertices, autodiff-ready: their `⊞` is written once over the scalar.

use graphopt_core::{AutoDiffVertex, Jet, Lift, Real, Vertex};
use nalgebra::Vector2;

use crate::se2::{wrap_angle, SE2};

/// A 2D pose `(x, y, θ)`.
///
/// Update (g2o's `VertexSE2`): `x ⊞ δ = (x + δx, y + δy, normalize(θ + δθ))`: the translation
/// increment is in the world frame, tangent order `(x, y, θ)`. For autodiff the pose lifts to
/// [`SE2<T>`](SE2) (`Lifted<T> = SE2<T>`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE2(pub SE2);

/// `x ⊞ δ` of [`VertexSE2`] with any scalar.
#[inline(always)]
fn se2_oplus<T: Real>(x: &mut SE2<T>, d: &[T]) {
    x.t.x += d[0];
    x.t.y += d[1];
    x.theta = wrap_angle(x.theta + d[2]);
}

impl Vertex for VertexSE2 {
    const DIM: usize = 3;
    fn oplus(&mut self, d: &[f64]) {
        se2_oplus(&mut self.0, d);
    }
}

impl Lift for VertexSE2 {
    type Lifted<T: Real> = SE2<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> SE2<T> {
        SE2 {
            t: self.0.t.lift::<T>(),
            theta: T::from_f64(self.0.theta),
        }
    }
}

impl AutoDiffVertex for VertexSE2 {
    #[inline(always)]
    fn as_lifted(&self) -> &SE2 {
        &self.0
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut SE2<T>, delta: &[T]) {
        se2_oplus(x, delta);
    }
    /// Every coordinate is its own chart: lane `offset + c` is coordinate `c`.
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        offset: usize,
    ) -> SE2<Jet<N, S>> {
        SE2 {
            t: Vector2::new(
                Jet::variable(self.0.t.x, offset),
                Jet::variable(self.0.t.y, offset + 1),
            ),
            theta: Jet::variable(self.0.theta, offset + 2),
        }
    }
}

impl VertexSE2 {
    /// The pose `(x, y, θ)`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self(SE2::new(x, y, theta))
    }
}

/// A 2D point landmark. Update: `p ⊞ δ = p + δ`. Lifts to `Vector2<T>`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexPointXY(pub Vector2<f64>);

impl Vertex for VertexPointXY {
    const DIM: usize = 2;
    fn oplus(&mut self, d: &[f64]) {
        <Self as AutoDiffVertex>::oplus_lifted(&mut self.0, d);
    }
}

impl Lift for VertexPointXY {
    type Lifted<T: Real> = Vector2<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> Vector2<T> {
        self.0.lift::<T>()
    }
}

impl AutoDiffVertex for VertexPointXY {
    #[inline(always)]
    fn as_lifted(&self) -> &Vector2<f64> {
        &self.0
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut Vector2<T>, d: &[T]) {
        x.x += d[0];
        x.y += d[1];
    }
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        offset: usize,
    ) -> Vector2<Jet<N, S>> {
        Vector2::new(
            Jet::variable(self.0.x, offset),
            Jet::variable(self.0.y, offset + 1),
        )
    }
}

impl VertexPointXY {
    /// The point `(x, y)`.
    pub fn new(x: f64, y: f64) -> Self {
        Self(Vector2::new(x, y))
    }
}
