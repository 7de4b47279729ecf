//! 2D edges, with g2o's error definitions and analytic Jacobians.
//!
//! Each error is written once, over any scalar (`residual::<T>`): `Edge::error` runs it on
//! `f64`, `linearize_autodiff` on jets (the autodiff Jacobian of that very function, which the
//! analytic `Edge::linearize` is tested against, and which `benches/jacobians.rs` times).

use graphopt_core::autodiff::{jacobian1, jacobian2};
use graphopt_core::{AutoDiffVertex, Edge, Real, VertexId};
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};

use super::{VertexPointXY, VertexSE2};
use crate::se2::SE2;

/// `diag(R(θ), 1)` from `(sin θ, cos θ)`: how a frame rotated by `θ` acts on an `(x, y, θ)`
/// tangent vector.
#[inline(always)]
fn rotation_block((s, c): (f64, f64)) -> Matrix3<f64> {
    #[rustfmt::skip]
    let m = Matrix3::new(
        c, -s, 0.0,
        s, c, 0.0,
        0.0, 0.0, 1.0,
    );
    m
}

/// Relative pose between two poses (odometry, loop closure).
///
/// Error (g2o's `EdgeSE2`): `e = t2v(Z⁻¹ (Xᵢ⁻¹ Xⱼ))`, the angle normalized.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE2 {
    /// The two poses `(i, j)`.
    pub ids: (VertexId<VertexSE2>, VertexId<VertexSE2>),
    /// Measured `Xᵢ⁻¹ Xⱼ`.
    pub measurement: SE2,
    /// Information matrix, tangent order `(x, y, θ)`.
    pub information: Matrix3<f64>,
    inv_measurement: SE2,
    /// `(sin, cos)` of `inv_measurement`'s angle: computed once, not at every error.
    inv_sin_cos: (f64, f64),
}

impl EdgeSE2 {
    /// A relative-pose edge.
    pub fn new(
        i: VertexId<VertexSE2>,
        j: VertexId<VertexSE2>,
        measurement: SE2,
        information: Matrix3<f64>,
    ) -> Self {
        let inv_measurement = measurement.inverse();
        Self {
            ids: (i, j),
            measurement,
            information,
            inv_measurement,
            inv_sin_cos: inv_measurement.theta.sin_cos(),
        }
    }

    /// The error `t2v(Z⁻¹ (Xᵢ⁻¹ Xⱼ))` with any scalar (`Z⁻¹` stays `f64`).
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &SE2<T>, b: &SE2<T>) -> Vector3<T> {
        let rel = SE2 {
            t: a.inverse_transform(&b.t),
            theta: b.theta - a.theta,
        };
        self.inv_measurement
            .compose_lifted_with(self.inv_sin_cos, &rel)
            .to_vector()
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE2::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (a, b): (&VertexSE2, &VertexSE2),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 6>) {
        jacobian2::<_, _, 3, 3, 3, 6, true>(
            a,
            b,
            #[inline(always)]
            |a, b| self.residual(a, b),
        )
    }
}

impl Edge<3, 6> for EdgeSE2 {
    type Vertices = (VertexSE2, VertexSE2);
    fn vertices(&self) -> (VertexId<VertexSE2>, VertexId<VertexSE2>) {
        self.ids
    }
    fn information(&self) -> &Matrix3<f64> {
        &self.information
    }
    fn error(&self, (a, b): (&VertexSE2, &VertexSE2)) -> Vector3<f64> {
        self.residual(a.as_lifted(), b.as_lifted())
    }
    fn linearize(
        &self,
        x: (&VertexSE2, &VertexSE2),
    ) -> (Vector3<f64>, nalgebra::SMatrix<f64, 3, 6>) {
        let (a, b) = x;
        let (si, ci) = a.0.theta.sin_cos();
        let dt = b.0.t - a.0.t;
        #[rustfmt::skip]
        let ji = Matrix3::new(
            -ci, -si, -si * dt.x + ci * dt.y,
             si, -ci, -ci * dt.x - si * dt.y,
            0.0, 0.0, -1.0,
        );
        let jj = rotation_block((-si, ci));
        let z = rotation_block(self.inv_sin_cos);
        let mut jac = nalgebra::SMatrix::<f64, 3, 6>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&(z * ji));
        jac.fixed_view_mut::<3, 3>(0, 3).copy_from(&(z * jj));
        (self.error(x), jac)
    }
}

/// A landmark observed from a pose: `e = Xᵢ⁻¹ p − z` (g2o's `EdgeSE2PointXY`).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE2PointXY {
    /// The pose and the landmark.
    pub ids: (VertexId<VertexSE2>, VertexId<VertexPointXY>),
    /// Measured position of the landmark in the pose's frame.
    pub measurement: Vector2<f64>,
    /// Information matrix.
    pub information: Matrix2<f64>,
}

impl EdgeSE2PointXY {
    /// A pose-landmark edge.
    pub fn new(
        pose: VertexId<VertexSE2>,
        point: VertexId<VertexPointXY>,
        measurement: Vector2<f64>,
        information: Matrix2<f64>,
    ) -> Self {
        Self {
            ids: (pose, point),
            measurement,
            information,
        }
    }

    /// The error `Xᵢ⁻¹ p − z` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &SE2<T>, p: &Vector2<T>) -> Vector2<T> {
        let q = a.inverse_transform(p);
        Vector2::new(q.x - self.measurement.x, q.y - self.measurement.y)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE2PointXY::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (a, p): (&VertexSE2, &VertexPointXY),
    ) -> (Vector2<f64>, SMatrix<f64, 2, 5>) {
        jacobian2::<_, _, 2, 3, 2, 5, true>(
            a,
            p,
            #[inline(always)]
            |a, p| self.residual(a, p),
        )
    }
}

impl Edge<2, 5> for EdgeSE2PointXY {
    type Vertices = (VertexSE2, VertexPointXY);
    fn vertices(&self) -> (VertexId<VertexSE2>, VertexId<VertexPointXY>) {
        self.ids
    }
    fn information(&self) -> &Matrix2<f64> {
        &self.information
    }
    fn error(&self, (a, p): (&VertexSE2, &VertexPointXY)) -> Vector2<f64> {
        self.residual(a.as_lifted(), p.as_lifted())
    }
    fn linearize(
        &self,
        x: (&VertexSE2, &VertexPointXY),
    ) -> (Vector2<f64>, nalgebra::SMatrix<f64, 2, 5>) {
        let (a, p) = x;
        let (s, c) = a.0.theta.sin_cos();
        let d = p.0 - a.0.t;
        let rt = Matrix2::new(c, s, -s, c);
        // ∂(Rᵀ d)/∂θ = [−s c; −c −s] d
        let dtheta = Vector2::new(-s * d.x + c * d.y, -c * d.x - s * d.y);
        let mut jac = nalgebra::SMatrix::<f64, 2, 5>::zeros();
        jac.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-rt));
        jac.fixed_view_mut::<2, 1>(0, 2).copy_from(&dtheta);
        jac.fixed_view_mut::<2, 2>(0, 3).copy_from(&rt);
        (self.error(x), jac)
    }
}

/// A prior on a pose: `e = t2v(Z⁻¹ X)` (g2o's `EdgeSE2Prior`, tag `EDGE_PRIOR_SE2`).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE2Prior {
    /// The pose.
    pub id: (VertexId<VertexSE2>,),
    /// The prior mean.
    pub measurement: SE2,
    /// Information matrix.
    pub information: Matrix3<f64>,
    inv_measurement: SE2,
    /// `(sin, cos)` of `inv_measurement`'s angle: computed once, not at every error.
    inv_sin_cos: (f64, f64),
}

impl EdgeSE2Prior {
    /// A pose prior.
    pub fn new(id: VertexId<VertexSE2>, measurement: SE2, information: Matrix3<f64>) -> Self {
        let inv_measurement = measurement.inverse();
        Self {
            id: (id,),
            measurement,
            information,
            inv_measurement,
            inv_sin_cos: inv_measurement.theta.sin_cos(),
        }
    }

    /// The error `t2v(Z⁻¹ X)` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &SE2<T>) -> Vector3<T> {
        self.inv_measurement
            .compose_lifted_with(self.inv_sin_cos, a)
            .to_vector()
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE2Prior::residual`].
    #[inline]
    pub fn linearize_autodiff(&self, (a,): (&VertexSE2,)) -> (Vector3<f64>, Matrix3<f64>) {
        jacobian1::<_, 3, 3, true>(
            a,
            #[inline(always)]
            |a| self.residual(a),
        )
    }
}

impl Edge<3, 3> for EdgeSE2Prior {
    type Vertices = (VertexSE2,);
    fn vertices(&self) -> (VertexId<VertexSE2>,) {
        self.id
    }
    fn information(&self) -> &Matrix3<f64> {
        &self.information
    }
    fn error(&self, (a,): (&VertexSE2,)) -> Vector3<f64> {
        self.residual(a.as_lifted())
    }
    fn linearize(&self, x: (&VertexSE2,)) -> (Vector3<f64>, Matrix3<f64>) {
        (self.error(x), rotation_block(self.inv_sin_cos))
    }
}
