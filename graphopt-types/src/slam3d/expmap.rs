//! The exponential-map parameterization of g2o's `types_six_dof_expmap`:
//! `VertexSE3Expmap` (`VERTEX_SE3:EXPMAP`) and `EdgeSE3Expmap` (`EDGE_SE3:EXPMAP`).
//!
//! Estimates are **world-to-camera** transforms `T` (a world point `p` is `T p` in the camera
//! frame). g2o's files store the inverse, camera-to-world, as `tx ty tz qx qy qz qw`: its
//! `VertexSE3Expmap::read` sets the estimate to `SE3Quat(file).inverse()`, and
//! `EdgeSE3Expmap::read` sets the measurement to `SE3Quat(file).inverse()`. The I/O of this crate
//! does the same inversions, so files are exchanged with g2o unchanged.

use graphopt_core::{Edge, Vertex, VertexId};
use nalgebra::{Isometry3, Matrix6, SMatrix, UnitQuaternion, Vector6};

use crate::manifold::Manifold;
use crate::se3::{left_jacobian_inv, SE3};

/// A 3D pose with the exponential chart, g2o's `VertexSE3Expmap` (tag `VERTEX_SE3:EXPMAP`).
///
/// The estimate is the world-to-camera transform. Update (left): `T ⊞ ξ = exp(ξ) · T` with
/// `ξ = [ω; υ]`, rotation then translation ([`SE3::exp`]). `⊟`: `T ⊟ T₀ = log(T · T₀⁻¹)`.
/// The rotation is re-normalized after every update.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE3Expmap(pub SE3);

impl Vertex for VertexSE3Expmap {
    const DIM: usize = 6;
    fn oplus(&mut self, d: &[f64]) {
        let xi = Vector6::from_column_slice(d);
        let mut next = (SE3::exp(&xi) * self.0).0;
        next.rotation = UnitQuaternion::new_normalize(next.rotation.into_inner());
        self.0 = SE3(next);
    }
}

impl Manifold for VertexSE3Expmap {
    fn ominus(&self, base: &Self) -> Vec<f64> {
        (self.0 * base.0.inverse()).log().as_slice().to_vec()
    }
}

impl From<Isometry3<f64>> for VertexSE3Expmap {
    fn from(iso: Isometry3<f64>) -> Self {
        Self(SE3(iso))
    }
}

impl From<VertexSE3Expmap> for Isometry3<f64> {
    fn from(v: VertexSE3Expmap) -> Self {
        v.0 .0
    }
}

/// Relative pose between two world-to-camera poses, g2o's `EdgeSE3Expmap` (tag
/// `EDGE_SE3:EXPMAP`).
///
/// The measurement `C` predicts `Tⱼ ≈ C Tᵢ` (it maps camera-`i` coordinates to camera-`j`
/// coordinates). Error, as g2o's `computeError`: `e = log(Tⱼ⁻¹ · C · Tᵢ)`, ordered `[ω; υ]`.
///
/// Jacobians: exact, `∂e/∂ξᵢ = 𝒥⁻¹(e) Ad(Tⱼ⁻¹ C)` and `∂e/∂ξⱼ = −𝒥⁻¹(e) Ad(Tⱼ⁻¹)`, with
/// `𝒥⁻¹` the inverse left Jacobian of SE(3). g2o drops the `𝒥⁻¹(e)` factor (its
/// `linearizeOplus` returns `Ad(Tⱼ⁻¹ C)` and `−Ad(Tᵢ⁻¹ C⁻¹)`), which is exact only at `e = 0`;
/// both give the same minimizer, this one also passes the finite-difference check everywhere.
/// g2o's `SE3Quat::log` uses a first-order `Log(R)` for angles below ≈ 4.5·10⁻³ rad (relative
/// error up to ≈ 3·10⁻⁶ there); ours is exact, so chi2 of expmap edges may differ from g2o's in
/// the sixth digit for nearly zero rotations.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSE3Expmap {
    /// The two poses `(i, j)`.
    pub ids: (VertexId<VertexSE3Expmap>, VertexId<VertexSE3Expmap>),
    /// The measurement `C ≈ Tⱼ Tᵢ⁻¹`.
    pub measurement: SE3,
    /// Information matrix, tangent order `[ω; υ]`.
    pub information: Matrix6<f64>,
}

impl EdgeSE3Expmap {
    /// A relative-pose edge with measurement `C ≈ Tⱼ Tᵢ⁻¹`.
    pub fn new(
        i: VertexId<VertexSE3Expmap>,
        j: VertexId<VertexSE3Expmap>,
        measurement: SE3,
        information: Matrix6<f64>,
    ) -> Self {
        Self {
            ids: (i, j),
            measurement,
            information,
        }
    }
}

impl Edge<6, 12> for EdgeSE3Expmap {
    type Vertices = (VertexSE3Expmap, VertexSE3Expmap);
    fn vertices(&self) -> (VertexId<VertexSE3Expmap>, VertexId<VertexSE3Expmap>) {
        self.ids
    }
    fn information(&self) -> &Matrix6<f64> {
        &self.information
    }
    fn error(&self, (a, b): (&VertexSE3Expmap, &VertexSE3Expmap)) -> Vector6<f64> {
        (b.0.inverse() * self.measurement * a.0).log()
    }
    fn linearize(
        &self,
        (a, b): (&VertexSE3Expmap, &VertexSE3Expmap),
    ) -> (Vector6<f64>, SMatrix<f64, 6, 12>) {
        let inv_j = b.0.inverse();
        let inv_j_c = inv_j * self.measurement;
        let e = (inv_j_c * a.0).log();
        let jinv = left_jacobian_inv(&e);
        let mut jac = SMatrix::<f64, 6, 12>::zeros();
        jac.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&(jinv * inv_j_c.adjoint()));
        jac.fixed_view_mut::<6, 6>(0, 6)
            .copy_from(&(-(jinv * inv_j.adjoint())));
        (e, jac)
    }
}
