//! 3D edges of g2o's `types_slam3d`, with g2o's error definitions and analytic Jacobians.
//!
//! All pose Jacobians are with respect to [`VertexSE3`]'s right update `X ← X · Δ(δ)`,
//! `δ = (δt, δq)`, whose rotation is `I + 2[δq]×` to first order. For a right perturbation of a
//! transform `D ← D · (τ, I + 2[σ]×)`, the error `[D.t, D.q.xyz]` (sign with `D.q.w ≥ 0`)
//! moves by `[D.R τ; (w I + [v]×) σ]` where `(w, v)` is `D.q`, because
//! `vec((w, v) ⊗ (1, σ)) = v + (w I + [v]×) σ`. For a left perturbation
//! `D ← (τ, I − 2[ρ]×) · D` it moves by `[τ + 2[D.t]× ρ; (−w I + [v]×) ρ]`. The Jacobians below
//! follow from these two rules; they equal g2o's generated `computeEdgeSE3Gradient` and
//! `computeEdgeSE3PriorGradient` (both are the exact derivative of the same function) and are
//! checked against central differences in the tests.

//!
//! Each error is written once over any scalar (`residual::<T>`); `linearize_autodiff` is the
//! forward-mode autodiff of that very function, which the analytic Jacobians are tested against.

use graphopt_core::autodiff::{jacobian1, jacobian2};
use graphopt_core::{AutoDiffVertex, Edge, Real, VertexId};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use super::{VertexPointXYZ, VertexSE3};
use crate::se3::{quat_coords, skew, SE3};

/// `[D.t, D.q.xyz]` with `D.q.w ≥ 0`, and `w` of that quaternion.
#[inline(always)]
fn mqt_error<T: Real>(d: &SE3<T>) -> (Vector6<T>, T) {
    let q = quat_coords(d.rotation());
    let t = d.translation();
    if q[3].value() < 0.0 {
        (Vector6::new(t.x, t.y, t.z, -q[0], -q[1], -q[2]), -q[3])
    } else {
        (Vector6::new(t.x, t.y, t.z, q[0], q[1], q[2]), q[3])
    }
}

/// Relative pose between two 3D poses (odometry, loop closure): g2o's `EdgeSE3`, tag
/// `EDGE_SE3:QUAT`.
///
/// Error: `e = [D.t, D.q.xyz]` with `D = Z⁻¹ Xᵢ⁻¹ Xⱼ` and the quaternion sign chosen so that
/// `D.q.w ≥ 0` (g2o's `toVectorMQT`), so chi2 equals g2o's on the same file. The rotational
/// components are quaternion vector parts (≈ half the rotation angle), which is why
/// information matrices of such files weigh them about 4× the squared inverse angle sigma.
///
/// Jacobians, with `A = Xᵢ⁻¹ Xⱼ`, `(w, v) = D.q`:
/// `∂e/∂δⱼ = [[D.R, 0], [0, w I + [v]×]]`,
/// `∂e/∂δᵢ = [[−Zᵀ_R, 2 Zᵀ_R [A.t]×], [0, (−w I + [v]×) Zᵀ_R]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE3 {
    /// The two poses `(i, j)`.
    pub ids: (VertexId<VertexSE3>, VertexId<VertexSE3>),
    /// Measured `Xᵢ⁻¹ Xⱼ`. Build with [`EdgeSE3::new`], which caches its inverse.
    pub measurement: SE3,
    /// Information matrix, tangent order `(t, q.xyz)`.
    pub information: Matrix6<f64>,
    inv_measurement: SE3,
    inv_rotation: Matrix3<f64>,
}

impl EdgeSE3 {
    /// A relative-pose edge measuring `Xᵢ⁻¹ Xⱼ`.
    pub fn new(
        i: VertexId<VertexSE3>,
        j: VertexId<VertexSE3>,
        measurement: SE3,
        information: Matrix6<f64>,
    ) -> Self {
        let inv_measurement = measurement.inverse();
        Self {
            ids: (i, j),
            measurement,
            information,
            inv_measurement,
            inv_rotation: inv_measurement.rotation_matrix(),
        }
    }

    /// The error `toVectorMQT(Z⁻¹ Xᵢ⁻¹ Xⱼ)` with any scalar (`Z⁻¹` stays `f64`).
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &SE3<T>, b: &SE3<T>) -> Vector6<T> {
        mqt_error(&self.inv_measurement.compose_between(a, b)).0
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE3::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (a, b): (&VertexSE3, &VertexSE3),
    ) -> (Vector6<f64>, SMatrix<f64, 6, 12>) {
        jacobian2::<_, _, 6, 6, 6, 12, true>(
            a,
            b,
            #[inline(always)]
            |a, b| self.residual(a, b),
        )
    }
}

impl Edge<6, 12> for EdgeSE3 {
    type Vertices = (VertexSE3, VertexSE3);
    fn vertices(&self) -> (VertexId<VertexSE3>, VertexId<VertexSE3>) {
        self.ids
    }
    fn information(&self) -> &Matrix6<f64> {
        &self.information
    }
    fn error(&self, (a, b): (&VertexSE3, &VertexSE3)) -> Vector6<f64> {
        self.residual(a.as_lifted(), b.as_lifted())
    }
    fn linearize(&self, (a, b): (&VertexSE3, &VertexSE3)) -> (Vector6<f64>, SMatrix<f64, 6, 12>) {
        let rel = a.0.inverse_compose(&b.0);
        let d = self.inv_measurement.compose(&rel);
        let (e, w) = mqt_error(&d);
        let v = Vector3::new(e[3], e[4], e[5]);
        let rz_t = &self.inv_rotation;
        let sv = skew(&v);
        let wi = Matrix3::from_diagonal_element(w);
        let mut jac = SMatrix::<f64, 6, 12>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-rz_t));
        jac.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(rz_t * skew(&rel.translation()) * 2.0));
        jac.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&((sv - wi) * rz_t));
        jac.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&d.rotation_matrix());
        jac.fixed_view_mut::<3, 3>(3, 9).copy_from(&(sv + wi));
        (e, jac)
    }
}

/// A prior on a 3D pose through a sensor offset: g2o's `EdgeSE3Prior`, tag `EDGE_SE3_PRIOR`
/// (`id param_id x y z qx qy qz qw info₂₁`, `param_id` naming a `PARAMS_SE3OFFSET`).
///
/// Error: `e = [D.t, D.q.xyz]` (sign with `D.q.w ≥ 0`), `D = Z⁻¹ X P` with `P` the offset.
/// Jacobian: `[[D.R Pᵀ_R, −2 D.R Pᵀ_R [P.t]×], [0, (w I + [v]×) Pᵀ_R]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE3Prior {
    /// The pose.
    pub id: (VertexId<VertexSE3>,),
    /// The prior mean of `X P`. Build with [`EdgeSE3Prior::new`].
    pub measurement: SE3,
    /// Information matrix, tangent order `(t, q.xyz)`.
    pub information: Matrix6<f64>,
    /// File id of the `PARAMS_SE3OFFSET` the offset came from.
    pub offset_id: i64,
    /// The sensor offset `P` (pose of the sensor in the body frame).
    pub offset: SE3,
    inv_measurement: SE3,
    offset_rot_t: Matrix3<f64>,
}

impl EdgeSE3Prior {
    /// A prior on `X · offset`; `offset_id` is the parameter id written to files.
    pub fn new(
        id: VertexId<VertexSE3>,
        measurement: SE3,
        information: Matrix6<f64>,
        offset_id: i64,
        offset: SE3,
    ) -> Self {
        Self {
            id: (id,),
            measurement,
            information,
            offset_id,
            offset,
            inv_measurement: measurement.inverse(),
            offset_rot_t: offset.rotation_matrix().transpose(),
        }
    }

    /// The error `toVectorMQT(Z⁻¹ X P)` with any scalar (`Z⁻¹`, `P` stay `f64`).
    #[inline(always)]
    pub fn residual<T: Real>(&self, x: &SE3<T>) -> Vector6<T> {
        mqt_error(
            &self
                .inv_measurement
                .compose_lifted(x)
                .compose_const(&self.offset),
        )
        .0
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE3Prior::residual`].
    #[inline]
    pub fn linearize_autodiff(&self, (x,): (&VertexSE3,)) -> (Vector6<f64>, Matrix6<f64>) {
        jacobian1::<_, 6, 6, true>(
            x,
            #[inline(always)]
            |x| self.residual(x),
        )
    }
}

impl Edge<6, 6> for EdgeSE3Prior {
    type Vertices = (VertexSE3,);
    fn vertices(&self) -> (VertexId<VertexSE3>,) {
        self.id
    }
    fn information(&self) -> &Matrix6<f64> {
        &self.information
    }
    fn error(&self, (x,): (&VertexSE3,)) -> Vector6<f64> {
        self.residual(x.as_lifted())
    }
    fn linearize(&self, (x,): (&VertexSE3,)) -> (Vector6<f64>, Matrix6<f64>) {
        let d = self.inv_measurement * x.0 * self.offset;
        let (e, w) = mqt_error(&d);
        let v = Vector3::new(e[3], e[4], e[5]);
        let drp = d.rotation_matrix() * self.offset_rot_t;
        let mut jac = Matrix6::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&drp);
        jac.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(drp * skew(&self.offset.translation()) * -2.0));
        jac.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&((skew(&v) + Matrix3::from_diagonal_element(w)) * self.offset_rot_t));
        (e, jac)
    }
}

/// A 3D point observed from a pose through a sensor offset: g2o's `EdgeSE3PointXYZ`, tag
/// `EDGE_SE3_TRACKXYZ` (`pose point param_id x y z info₆`).
///
/// Error: `e = (X P)⁻¹ p − z`. Jacobians, with `y = X⁻¹ p`:
/// `∂e/∂δ_X = Pᵀ_R [−I, 2[y]×]`, `∂e/∂p = Pᵀ_R Xᵀ_R`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE3PointXYZ {
    /// The pose and the point.
    pub ids: (VertexId<VertexSE3>, VertexId<VertexPointXYZ>),
    /// Measured position of the point in the sensor frame.
    pub measurement: Vector3<f64>,
    /// Information matrix.
    pub information: Matrix3<f64>,
    /// File id of the `PARAMS_SE3OFFSET` the offset came from.
    pub offset_id: i64,
    /// The sensor offset `P` (pose of the sensor in the body frame). Build with
    /// [`EdgeSE3PointXYZ::new`].
    pub offset: SE3,
    inv_offset: SE3,
    offset_rot_t: Matrix3<f64>,
}

impl EdgeSE3PointXYZ {
    /// A pose-point edge; `offset_id` is the parameter id written to files.
    pub fn new(
        pose: VertexId<VertexSE3>,
        point: VertexId<VertexPointXYZ>,
        measurement: Vector3<f64>,
        information: Matrix3<f64>,
        offset_id: i64,
        offset: SE3,
    ) -> Self {
        Self {
            ids: (pose, point),
            measurement,
            information,
            offset_id,
            offset,
            inv_offset: offset.inverse(),
            offset_rot_t: offset.rotation_matrix().transpose(),
        }
    }

    /// The error `(X P)⁻¹ p − z` with any scalar (`P⁻¹` stays `f64`).
    #[inline(always)]
    pub fn residual<T: Real>(&self, x: &SE3<T>, p: &Vector3<T>) -> Vector3<T> {
        let y = self.inv_offset.transform_lifted(&x.inverse_transform(p));
        let z = &self.measurement;
        Vector3::new(y.x - z.x, y.y - z.y, y.z - z.z)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE3PointXYZ::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (x, p): (&VertexSE3, &VertexPointXYZ),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 9>) {
        jacobian2::<_, _, 3, 6, 3, 9, true>(
            x,
            p,
            #[inline(always)]
            |x, p| self.residual(x, p),
        )
    }
}

impl Edge<3, 9> for EdgeSE3PointXYZ {
    type Vertices = (VertexSE3, VertexPointXYZ);
    fn vertices(&self) -> (VertexId<VertexSE3>, VertexId<VertexPointXYZ>) {
        self.ids
    }
    fn information(&self) -> &Matrix3<f64> {
        &self.information
    }
    fn error(&self, (x, p): (&VertexSE3, &VertexPointXYZ)) -> Vector3<f64> {
        self.residual(x.as_lifted(), p.as_lifted())
    }
    fn linearize(
        &self,
        (x, p): (&VertexSE3, &VertexPointXYZ),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 9>) {
        let y = x.0.inverse_transform(&p.0);
        let e = self.inv_offset.transform(&y) - self.measurement;
        let mut jac = SMatrix::<f64, 3, 9>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-self.offset_rot_t));
        jac.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(self.offset_rot_t * skew(&y) * 2.0));
        jac.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&(self.offset_rot_t * x.0.rotation_matrix().transpose()));
        (e, jac)
    }
}

/// The difference of two 3D points: g2o's `EdgePointXYZ`, tag `EDGE_POINTXYZ`
/// (`i j dx dy dz info₆`).
///
/// Error: `e = (pⱼ − pᵢ) − z`; Jacobians `[−I, I]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgePointXYZ {
    /// The two points `(i, j)`.
    pub ids: (VertexId<VertexPointXYZ>, VertexId<VertexPointXYZ>),
    /// Measured `pⱼ − pᵢ`.
    pub measurement: Vector3<f64>,
    /// Information matrix.
    pub information: Matrix3<f64>,
}

impl EdgePointXYZ {
    /// A point-difference edge.
    pub fn new(
        i: VertexId<VertexPointXYZ>,
        j: VertexId<VertexPointXYZ>,
        measurement: Vector3<f64>,
        information: Matrix3<f64>,
    ) -> Self {
        Self {
            ids: (i, j),
            measurement,
            information,
        }
    }

    /// The error `(pⱼ − pᵢ) − z` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &Vector3<T>, b: &Vector3<T>) -> Vector3<T> {
        let d = b - a;
        let z = &self.measurement;
        Vector3::new(d.x - z.x, d.y - z.y, d.z - z.z)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgePointXYZ::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (a, b): (&VertexPointXYZ, &VertexPointXYZ),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 6>) {
        jacobian2::<_, _, 3, 3, 3, 6, true>(
            a,
            b,
            #[inline(always)]
            |a, b| self.residual(a, b),
        )
    }
}

impl Edge<3, 6> for EdgePointXYZ {
    type Vertices = (VertexPointXYZ, VertexPointXYZ);
    fn vertices(&self) -> (VertexId<VertexPointXYZ>, VertexId<VertexPointXYZ>) {
        self.ids
    }
    fn information(&self) -> &Matrix3<f64> {
        &self.information
    }
    fn error(&self, (a, b): (&VertexPointXYZ, &VertexPointXYZ)) -> Vector3<f64> {
        self.residual(a.as_lifted(), b.as_lifted())
    }
    fn linearize(
        &self,
        x: (&VertexPointXYZ, &VertexPointXYZ),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 6>) {
        let mut jac = SMatrix::<f64, 3, 6>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-Matrix3::identity()));
        jac.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        (self.error(x), jac)
    }
}
