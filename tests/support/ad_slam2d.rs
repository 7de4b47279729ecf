//! The 2D SLAM vertices and edges of `graphopt-types` (and `EdgePointXYZ`), declared again with the derives and
//! autodiff, from a scalar-generic SE2. Shared by `tests/derive_jacobians.rs` and
//! `benches/jacobians.rs` (included with `#[path]`).
#![allow(dead_code)]

use graphopt::core::nalgebra::{Matrix2, Matrix3, SVector, Vector2, Vector3};
use graphopt::core::{Lift, Real, VertexId};
use graphopt::{Edge, Vertex};

/// A pose with g2o's `VertexSE2` update: translation added in the world frame, angle added
/// and normalized; tangent order `(x, y, θ)`.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 3, oplus = pose_oplus)]
pub struct AdPose<T = f64> {
    pub t: Vector2<T>,
    pub theta: T,
}

pub fn pose_oplus<T: Real>(p: &mut AdPose<T>, d: &[T]) {
    p.t.x += d[0];
    p.t.y += d[1];
    p.theta = (p.theta + d[2]).normalize_angle();
}

/// A 2D point, `p ⊞ δ = p + δ`.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 2, oplus = point_oplus)]
pub struct AdPoint<T = f64> {
    pub p: Vector2<T>,
}

pub fn point_oplus<T: Real>(p: &mut AdPoint<T>, d: &[T]) {
    p.p.x += d[0];
    p.p.y += d[1];
}

/// `R(θ)ᵀ`.
pub fn rot_t<T: Real>(theta: T) -> Matrix2<T> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, s, -s, c)
}

/// `t2v(A⁻¹ B)` for poses `A`, `B` generic over the scalar, the angle normalized.
pub fn between<T: Real>(a: &AdPose<T>, b: &AdPose<T>) -> Vector3<T> {
    let t = rot_t(a.theta) * (b.t - a.t);
    Vector3::new(t.x, t.y, (b.theta - a.theta).normalize_angle())
}

/// g2o's `EdgeSE2`: `e = t2v(Z⁻¹ (Xᵢ⁻¹ Xⱼ))`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPose, AdPose), dim = 3, error = Self::residual)]
pub struct AdEdgeSE2 {
    #[edge(ids)]
    pub ids: (VertexId<AdPose>, VertexId<AdPose>),
    #[edge(measurement)]
    pub z: AdPose,
    #[edge(information)]
    pub info: Matrix3<f64>,
}

impl AdEdgeSE2 {
    /// `Z⁻¹ (Xᵢ⁻¹ Xⱼ)` with the constant `Z` kept in `f64`: mixing `T` with `f64` costs half
    /// of a jet-by-jet product.
    fn residual<T: Real>(&self, a: &AdPose<T>, b: &AdPose<T>) -> SVector<T, 3> {
        let t = rot_t(a.theta) * (b.t - a.t);
        let (s, c) = self.z.theta.sin_cos();
        let (dx, dy) = (t.x - self.z.t.x, t.y - self.z.t.y);
        SVector::<T, 3>::new(
            dx * c + dy * s,
            dy * c - dx * s,
            (b.theta - a.theta - self.z.theta).normalize_angle(),
        )
    }
}

/// g2o's `EdgeSE2PointXY`: `e = Xᵢ⁻¹ p − z`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPose, AdPoint), dim = 2, error = Self::residual)]
pub struct AdEdgeSE2PointXY {
    #[edge(ids)]
    pub ids: (VertexId<AdPose>, VertexId<AdPoint>),
    #[edge(measurement)]
    pub z: Vector2<f64>,
    #[edge(information)]
    pub info: Matrix2<f64>,
}

impl AdEdgeSE2PointXY {
    fn residual<T: Real>(&self, a: &AdPose<T>, p: &AdPoint<T>) -> SVector<T, 2> {
        rot_t(a.theta) * (p.p - a.t) - self.z.lift::<T>()
    }
}

/// g2o's `EdgeSE2Prior`: `e = t2v(Z⁻¹ X)`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPose), dim = 3, error = Self::residual)]
pub struct AdEdgeSE2Prior {
    #[edge(ids)]
    pub ids: (VertexId<AdPose>,),
    #[edge(measurement)]
    pub z: AdPose,
    #[edge(information)]
    pub info: Matrix3<f64>,
}

impl AdEdgeSE2Prior {
    /// Written with the generic helper on the lifted measurement (all-jet arithmetic).
    fn residual<T: Real>(&self, a: &AdPose<T>) -> SVector<T, 3> {
        between(&self.z.lift::<T>(), a)
    }
}

/// `EdgeSE2PointXY` again with `jacobian = "analytic"`, to test that mode of the derive.
#[derive(Clone, Debug, Edge)]
#[edge(
    vertices(AdPose, AdPoint),
    dim = 2,
    error = Self::residual,
    jacobian = "analytic",
    jacobians = Self::jacobians
)]
pub struct AnEdgeSE2PointXY {
    #[edge(ids)]
    pub ids: (VertexId<AdPose>, VertexId<AdPoint>),
    #[edge(measurement)]
    pub z: Vector2<f64>,
    #[edge(information)]
    pub info: Matrix2<f64>,
}

impl AnEdgeSE2PointXY {
    fn residual(&self, a: &AdPose, p: &AdPoint) -> SVector<f64, 2> {
        rot_t(a.theta) * (p.p - a.t) - self.z
    }
    fn jacobians(
        &self,
        a: &AdPose,
        p: &AdPoint,
    ) -> (
        graphopt::core::nalgebra::SMatrix<f64, 2, 3>,
        graphopt::core::nalgebra::SMatrix<f64, 2, 2>,
    ) {
        let rt = rot_t(a.theta);
        let (s, c) = a.theta.sin_cos();
        let d = p.p - a.t;
        let mut ja = graphopt::core::nalgebra::SMatrix::<f64, 2, 3>::zeros();
        ja.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-rt));
        ja[(0, 2)] = -s * d.x + c * d.y;
        ja[(1, 2)] = -c * d.x - s * d.y;
        (ja, rt)
    }
}

/// `EdgeSE2` with `jacobian = "numeric"`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPose, AdPose), dim = 3, error = Self::residual, jacobian = "numeric")]
pub struct NumEdgeSE2 {
    #[edge(ids)]
    pub ids: (VertexId<AdPose>, VertexId<AdPose>),
    #[edge(measurement)]
    pub z: AdPose,
    #[edge(information)]
    pub info: Matrix3<f64>,
}

impl NumEdgeSE2 {
    fn residual(&self, a: &AdPose, b: &AdPose) -> SVector<f64, 3> {
        let rel = between(a, b);
        let rel = AdPose {
            t: Vector2::new(rel.x, rel.y),
            theta: rel.z,
        };
        between(&self.z, &rel)
    }
}

/// A 3D point, `p ⊞ δ = p + δ`.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 3, oplus = point3_oplus)]
pub struct AdPoint3<T = f64> {
    pub p: Vector3<T>,
}

pub fn point3_oplus<T: Real>(p: &mut AdPoint3<T>, d: &[T]) {
    p.p.x += d[0];
    p.p.y += d[1];
    p.p.z += d[2];
}

/// g2o's `EdgePointXYZ`: `e = (pⱼ − pᵢ) − z`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPoint3, AdPoint3), dim = 3, error = Self::residual)]
pub struct AdEdgePointXYZ {
    #[edge(ids)]
    pub ids: (VertexId<AdPoint3>, VertexId<AdPoint3>),
    #[edge(measurement)]
    pub z: Vector3<f64>,
    #[edge(information)]
    pub info: Matrix3<f64>,
}

impl AdEdgePointXYZ {
    fn residual<T: Real>(&self, a: &AdPoint3<T>, b: &AdPoint3<T>) -> SVector<T, 3> {
        b.p - a.p - self.z.lift::<T>()
    }
}
