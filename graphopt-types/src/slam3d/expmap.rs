//! The exponential-map parameterization of g2o's `types_six_dof_expmap`:
//! `VertexSE3Expmap` (`VERTEX_SE3:EXPMAP`) and `EdgeSE3Expmap` (`EDGE_SE3:EXPMAP`).
//!
//! Estimates are **world-to-camera** transforms `T` (a world point `p` is `T p` in the camera
//! frame). g2o's files store the inverse, camera-to-world, as `tx ty tz qx qy qz qw`: its
//! `VertexSE3Expmap::read` sets the estimate to `SE3Quat(file).inverse()`, and
//! `EdgeSE3Expmap::read` sets the measurement to `SE3Quat(file).inverse()`. The I/O of this crate
//! does the same inversions, so files are exchanged with g2o unchanged.

use graphopt_core::autodiff::jacobian2;
use graphopt_core::{AutoDiffVertex, Edge, Jet, Lift, Real, Vertex, VertexId};
use nalgebra::{Isometry3, Matrix6, SMatrix, Vector3, Vector4, Vector6};

use super::vertices::{jet3, lift_se3};
use crate::manifold::Manifold;
use crate::se3::{
    left_jacobian_inv, quat, quat_coords, quat_mul, quat_normalize, quat_rotate, SE3,
};

/// A 3D pose with the exponential chart, g2o's `VertexSE3Expmap` (tag `VERTEX_SE3:EXPMAP`).
///
/// The estimate is the world-to-camera transform. Update (left): `T ⊞ ξ = exp(ξ) · T` with
/// `ξ = [ω; υ]`, rotation then translation ([`SE3::exp`]). `⊟`: `T ⊟ T₀ = log(T · T₀⁻¹)`.
/// The rotation is re-normalized after every update.
///
/// Autodiff: lifts to [`SE3<T>`](SE3); the seeded lift is the first-order expansion
/// `exp(ε) T ≈ (q + ½(0, ω) ⊗ q, t + ω × t + υ)`, set lane by lane.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE3Expmap(pub SE3);

/// `T ← exp(ξ) · T`, re-normalized, with any scalar.
#[inline(always)]
fn se3_expmap_oplus<T: Real>(x: &mut SE3<T>, d: &[T]) {
    let xi = Vector6::new(d[0], d[1], d[2], d[3], d[4], d[5]);
    let e = SE3::exp(&xi);
    *x = SE3::new(
        quat_rotate(e.rotation(), &x.translation()) + e.translation(),
        quat_normalize(quat_coords(&quat_mul(e.rotation(), x.rotation()))),
    );
}

impl Vertex for VertexSE3Expmap {
    const DIM: usize = 6;
    fn oplus(&mut self, d: &[f64]) {
        se3_expmap_oplus(&mut self.0, d);
    }
}

impl Lift for VertexSE3Expmap {
    type Lifted<T: Real> = SE3<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> SE3<T> {
        lift_se3(&self.0)
    }
}

impl AutoDiffVertex for VertexSE3Expmap {
    #[inline(always)]
    fn as_lifted(&self) -> &SE3 {
        &self.0
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut SE3<T>, delta: &[T]) {
        se3_expmap_oplus(x, delta);
    }
    /// `t + ω × t + υ`: lanes of `t` are `−[t]×` (rotation) and `I` (translation);
    /// `(½ω, 1) ⊗ (v, w)`: lanes of `v` are `½(w I − [v]×)`, of `w` are `−½vᵀ`.
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        o: usize,
    ) -> SE3<Jet<N, S>> {
        let t = self.0.translation();
        let q = quat_coords(self.0.rotation());
        let (vx, vy, vz, w) = (q[0] * 0.5, q[1] * 0.5, q[2] * 0.5, q[3] * 0.5);
        let mut tj = Vector3::new(
            jet3(t.x, o, [0.0, t.z, -t.y]),
            jet3(t.y, o, [-t.z, 0.0, t.x]),
            jet3(t.z, o, [t.y, -t.x, 0.0]),
        );
        for c in 0..3 {
            tj[c].set_lane(o + 3 + c, 1.0);
        }
        let qj = Vector4::new(
            jet3(q[0], o, [w, vz, -vy]),
            jet3(q[1], o, [-vz, w, vx]),
            jet3(q[2], o, [vy, -vx, w]),
            jet3(q[3], o, [-vx, -vy, -vz]),
        );
        SE3::new(tj, quat(qj))
    }
}

impl Manifold for VertexSE3Expmap {
    type Tangent = [f64; 6];
    fn ominus(&self, base: &Self) -> [f64; 6] {
        self.0.compose(&base.0.inverse()).log().into()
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

    /// The error `log(Tⱼ⁻¹ · C · Tᵢ)` with any scalar (`C` stays `f64`).
    #[inline(always)]
    pub fn residual<T: Real>(&self, a: &SE3<T>, b: &SE3<T>) -> Vector6<T> {
        b.inverse_compose(&self.measurement.compose_lifted(a)).log()
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeSE3Expmap::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (a, b): (&VertexSE3Expmap, &VertexSE3Expmap),
    ) -> (Vector6<f64>, SMatrix<f64, 6, 12>) {
        jacobian2::<_, _, 6, 6, 6, 12, true>(
            a,
            b,
            #[inline(always)]
            |a, b| self.residual(a, b),
        )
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
        self.residual(a.as_lifted(), b.as_lifted())
    }
    fn linearize(
        &self,
        (a, b): (&VertexSE3Expmap, &VertexSE3Expmap),
    ) -> (Vector6<f64>, SMatrix<f64, 6, 12>) {
        let inv_j = b.0.inverse();
        let inv_j_c = inv_j * self.measurement;
        let e = self.residual(&a.0, &b.0);
        let jinv = left_jacobian_inv(&e);
        let mut jac = SMatrix::<f64, 6, 12>::zeros();
        jac.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&(jinv * inv_j_c.adjoint()));
        jac.fixed_view_mut::<6, 6>(0, 6)
            .copy_from(&(-(jinv * inv_j.adjoint())));
        (e, jac)
    }
}
