//! g2o's pinhole projection edges of `types_six_dof_expmap`: `EdgeProjectXYZ2UV` (monocular)
//! and `EdgeProjectXYZ2UVU` (rectified stereo), between a [`VertexPointXYZ`] and a
//! world-to-camera [`VertexSE3Expmap`] (in that order, as g2o's
//! `BaseBinaryEdge<2, Vector2, VertexPointXYZ, VertexSE3Expmap>`).
//!
//! With `P = T X = (x, y, z)` the point in camera coordinates, the left image is
//! `π(P) = (fx x/z + cx, fy y/z + cy)` and the right one `u_r = fx (x − b)/z + cx`. Errors are
//! g2o's `measurement − prediction`. Jacobians (the left update `T ← exp([ω; υ]) T` gives
//! `∂P/∂ω = −[P]×`, `∂P/∂υ = I`, `∂P/∂X = R`):
//!
//! ```text
//! K = ∂π/∂P = [[fx/z, 0, −fx x/z²], [0, fy/z, −fy y/z²]],  ∂u_r/∂P = [fx/z, 0, −fx (x − b)/z²],
//! ∂e/∂X = −K R,   ∂e/∂[ω; υ] = −K [−[P]× | I],
//! ```
//!
//! which is g2o's `linearizeOplus` for `EdgeProjectXYZ2UV` (there `fx = fy`); g2o differentiates
//! `EdgeProjectXYZ2UVU` numerically, this crate analytically.

//!
//! Each error is written once over any scalar (`residual::<T>`); `linearize_autodiff` is the
//! forward-mode autodiff of that very function, which the analytic Jacobians are tested against.

use graphopt_core::autodiff::jacobian2;
use graphopt_core::{AutoDiffVertex, Edge, Real, VertexId};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x6, SMatrix, Vector2, Vector3};

use crate::se3::{skew, SE3};
use crate::slam3d::{VertexPointXYZ, VertexSE3Expmap};

/// Pinhole intrinsics and stereo baseline, g2o's `CameraParameters`
/// (`PARAMS_CAMERAPARAMETERS id f cx cy baseline`, which has one focal length: `fx = fy = f`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraParameters {
    /// Horizontal focal length (pixels).
    pub fx: f64,
    /// Vertical focal length (pixels).
    pub fy: f64,
    /// Principal point, x (pixels).
    pub cx: f64,
    /// Principal point, y (pixels).
    pub cy: f64,
    /// Stereo baseline: the right camera sits at `x = baseline` in the left camera's frame.
    pub baseline: f64,
}

impl Default for CameraParameters {
    /// g2o's defaults: `f = 1`, principal point `(0, 0)`, baseline `0.5`.
    fn default() -> Self {
        Self::new(1.0, 0.0, 0.0, 0.5)
    }
}

impl CameraParameters {
    /// g2o's camera: focal length `f` (both axes), principal point `(cx, cy)`, stereo baseline.
    pub fn new(f: f64, cx: f64, cy: f64, baseline: f64) -> Self {
        Self {
            fx: f,
            fy: f,
            cx,
            cy,
            baseline,
        }
    }

    /// The left-image pixel of a camera-frame point, g2o's `cam_map`, with any scalar (the
    /// intrinsics stay `f64`).
    #[inline(always)]
    pub fn project<T: Real>(&self, p: &Vector3<T>) -> Vector2<T> {
        let iz = T::one() / p.z;
        Vector2::new(p.x * iz * self.fx + self.cx, p.y * iz * self.fy + self.cy)
    }

    /// `(u, v, u_right)` of a camera-frame point, g2o's `stereocam_uvu_map`, with any scalar.
    #[inline(always)]
    pub fn project_stereo<T: Real>(&self, p: &Vector3<T>) -> Vector3<T> {
        let iz = T::one() / p.z;
        Vector3::new(
            p.x * iz * self.fx + self.cx,
            p.y * iz * self.fy + self.cy,
            (p.x - self.baseline) * iz * self.fx + self.cx,
        )
    }

    /// `∂π/∂P` of the left image.
    fn d_project(&self, p: &Vector3<f64>) -> Matrix2x3<f64> {
        let iz = 1.0 / p.z;
        Matrix2x3::new(
            self.fx * iz,
            0.0,
            -self.fx * p.x * iz * iz,
            0.0,
            self.fy * iz,
            -self.fy * p.y * iz * iz,
        )
    }
}

/// `∂P/∂[ω; υ] = [−[P]× | I]` for the left update of a world-to-camera pose.
fn d_point_d_pose(p: &Vector3<f64>) -> Matrix3x6<f64> {
    let mut m = Matrix3x6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(p)));
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    m
}

/// A monocular observation, g2o's `EdgeProjectXYZ2UV` (tag `EDGE_PROJECT_XYZ2UV:EXPMAP`).
///
/// Vertices `(point, camera pose)`; error `z − π(T X)`; Jacobian columns `[δX | δω, δυ]`
/// (2 × 9), see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeProjectXYZ2UV {
    /// The point and the world-to-camera pose.
    pub ids: (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>),
    /// The observed pixel `(u, v)`.
    pub measurement: Vector2<f64>,
    /// Information matrix (pixels⁻²).
    pub information: Matrix2<f64>,
    /// File id of the `PARAMS_CAMERAPARAMETERS` block.
    pub camera_id: i64,
    /// The intrinsics (a copy of that block).
    pub camera: CameraParameters,
}

impl EdgeProjectXYZ2UV {
    /// An observation of `point` by `pose` at pixel `measurement`, with the intrinsics of
    /// parameter block `camera_id`.
    pub fn new(
        point: VertexId<VertexPointXYZ>,
        pose: VertexId<VertexSE3Expmap>,
        measurement: Vector2<f64>,
        information: Matrix2<f64>,
        camera_id: i64,
        camera: CameraParameters,
    ) -> Self {
        Self {
            ids: (point, pose),
            measurement,
            information,
            camera_id,
            camera,
        }
    }

    /// The error `z − π(T X)` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, x: &Vector3<T>, t: &SE3<T>) -> Vector2<T> {
        let uv = self.camera.project(&t.transform(x));
        Vector2::new(-uv.x + self.measurement.x, -uv.y + self.measurement.y)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeProjectXYZ2UV::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (x, t): (&VertexPointXYZ, &VertexSE3Expmap),
    ) -> (Vector2<f64>, SMatrix<f64, 2, 9>) {
        jacobian2::<_, _, 2, 3, 6, 9, true>(
            x,
            t,
            #[inline(always)]
            |x, t| self.residual(x, t),
        )
    }
}

impl Edge<2, 9> for EdgeProjectXYZ2UV {
    type Vertices = (VertexPointXYZ, VertexSE3Expmap);
    fn vertices(&self) -> (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>) {
        self.ids
    }
    fn information(&self) -> &Matrix2<f64> {
        &self.information
    }
    fn error(&self, (x, t): (&VertexPointXYZ, &VertexSE3Expmap)) -> Vector2<f64> {
        self.residual(x.as_lifted(), t.as_lifted())
    }
    fn linearize(
        &self,
        (x, t): (&VertexPointXYZ, &VertexSE3Expmap),
    ) -> (Vector2<f64>, SMatrix<f64, 2, 9>) {
        let p = t.0.transform(&x.0);
        let e = self.measurement - self.camera.project(&p);
        let k = -self.camera.d_project(&p);
        let mut jac = SMatrix::<f64, 2, 9>::zeros();
        jac.fixed_view_mut::<2, 3>(0, 0)
            .copy_from(&(k * t.0.rotation_matrix()));
        jac.fixed_view_mut::<2, 6>(0, 3)
            .copy_from(&(k * d_point_d_pose(&p)));
        (e, jac)
    }
}

/// A rectified stereo observation, g2o's `EdgeProjectXYZ2UVU` (tag
/// `EDGE_PROJECT_XYZ2UVU:EXPMAP`).
///
/// Vertices `(point, left camera pose)`; error `z − (u, v, u_right)(T X)`; Jacobian columns
/// `[δX | δω, δυ]` (3 × 9), see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeProjectXYZ2UVU {
    /// The point and the world-to-(left-)camera pose.
    pub ids: (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>),
    /// The observed `(u, v, u_right)`.
    pub measurement: Vector3<f64>,
    /// Information matrix (pixels⁻²).
    pub information: Matrix3<f64>,
    /// File id of the `PARAMS_CAMERAPARAMETERS` block.
    pub camera_id: i64,
    /// The intrinsics and baseline (a copy of that block).
    pub camera: CameraParameters,
}

impl EdgeProjectXYZ2UVU {
    /// A stereo observation of `point` by `pose`, with the intrinsics of parameter block
    /// `camera_id`.
    pub fn new(
        point: VertexId<VertexPointXYZ>,
        pose: VertexId<VertexSE3Expmap>,
        measurement: Vector3<f64>,
        information: Matrix3<f64>,
        camera_id: i64,
        camera: CameraParameters,
    ) -> Self {
        Self {
            ids: (point, pose),
            measurement,
            information,
            camera_id,
            camera,
        }
    }

    /// The error `z − (u, v, u_right)(T X)` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, x: &Vector3<T>, t: &SE3<T>) -> Vector3<T> {
        let p = self.camera.project_stereo(&t.transform(x));
        let z = &self.measurement;
        Vector3::new(-p.x + z.x, -p.y + z.y, -p.z + z.z)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeProjectXYZ2UVU::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (x, t): (&VertexPointXYZ, &VertexSE3Expmap),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 9>) {
        jacobian2::<_, _, 3, 3, 6, 9, true>(
            x,
            t,
            #[inline(always)]
            |x, t| self.residual(x, t),
        )
    }
}

impl Edge<3, 9> for EdgeProjectXYZ2UVU {
    type Vertices = (VertexPointXYZ, VertexSE3Expmap);
    fn vertices(&self) -> (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>) {
        self.ids
    }
    fn information(&self) -> &Matrix3<f64> {
        &self.information
    }
    fn error(&self, (x, t): (&VertexPointXYZ, &VertexSE3Expmap)) -> Vector3<f64> {
        self.residual(x.as_lifted(), t.as_lifted())
    }
    fn linearize(
        &self,
        (x, t): (&VertexPointXYZ, &VertexSE3Expmap),
    ) -> (Vector3<f64>, SMatrix<f64, 3, 9>) {
        let p = t.0.transform(&x.0);
        let e = self.measurement - self.camera.project_stereo(&p);
        let k2 = self.camera.d_project(&p);
        let iz = 1.0 / p.z;
        let mut k = Matrix3::zeros();
        k.fixed_view_mut::<2, 3>(0, 0).copy_from(&k2);
        k[(2, 0)] = self.camera.fx * iz;
        k[(2, 2)] = -self.camera.fx * (p.x - self.camera.baseline) * iz * iz;
        let k = -k;
        let mut jac = SMatrix::<f64, 3, 9>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(k * t.0.rotation_matrix()));
        jac.fixed_view_mut::<3, 6>(0, 3)
            .copy_from(&(k * d_point_d_pose(&p)));
        (e, jac)
    }
}
