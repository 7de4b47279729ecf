//! The bundle-adjustment edges of `graphopt-types` (`EdgeProjectXYZ2UV`, `EdgeProjectXYZ2UVU`,
//! `EdgeBalProjection` with `VertexBalCamera`), declared again with the derives and autodiff,
//! on the scalar-generic SE(3) helpers of `ad_slam3d.rs` (which must be included as the sibling
//! module `ad_slam3d`).
//!
//! [`AdVertexBalCamera`] updates as the shipped `VertexBalCamera`: left-multiplicative on the
//! rotation, `r ← Log(Exp(δω) Exp(r))`, additive on `t`, `f`, `k₁`, `k₂`. Unlike the shipped
//! `oplus` it never skips the rotation update for `δω = 0`: with jets the value is zero while
//! the derivative lanes are not.
#![allow(dead_code)]

use graphopt::core::nalgebra::{Matrix2, Matrix3, SVector, Vector2, Vector3};
use graphopt::core::{Real, VertexId};
use graphopt::types::se3::SMALL_ANGLE;
use graphopt::types::{CameraParameters, VertexBalCamera};
use graphopt::{Edge, Vertex};

use super::ad_slam3d::{qmul, so3_exp, so3_log, AdPointXYZ, AdVertexSE3Expmap};

/// `(x, y)` of the pinhole image of a camera-frame point: `(fx x/z + cx, fy y/z + cy)`.
#[inline(always)]
fn pinhole<T: Real>(c: &CameraParameters, p: &Vector3<T>) -> (T, T) {
    let iz = T::one() / p.z;
    (p.x * iz * c.fx + c.cx, p.y * iz * c.fy + c.cy)
}

/// g2o's `EdgeProjectXYZ2UV`: `e = z − π(T X)`, vertices `(point, world-to-camera pose)`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPointXYZ, AdVertexSE3Expmap), dim = 2, error = Self::residual)]
pub struct AdEdgeProjectXYZ2UV {
    /// The point and the pose.
    #[edge(ids)]
    pub ids: (VertexId<AdPointXYZ>, VertexId<AdVertexSE3Expmap>),
    /// The observed pixel `(u, v)`.
    #[edge(measurement)]
    pub z: Vector2<f64>,
    /// Information (pixels⁻²).
    #[edge(information)]
    pub info: Matrix2<f64>,
    /// The intrinsics.
    pub camera: CameraParameters,
}

impl AdEdgeProjectXYZ2UV {
    fn residual<T: Real>(&self, x: &AdPointXYZ<T>, t: &AdVertexSE3Expmap<T>) -> SVector<T, 2> {
        let (u, v) = pinhole(&self.camera, &t.iso().transform(&x.p));
        SVector::<T, 2>::new(-u + self.z.x, -v + self.z.y)
    }
}

/// g2o's `EdgeProjectXYZ2UVU`: `e = z − (u, v, u_right)(T X)`, the right camera at
/// `x = baseline`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdPointXYZ, AdVertexSE3Expmap), dim = 3, error = Self::residual)]
pub struct AdEdgeProjectXYZ2UVU {
    /// The point and the (left) pose.
    #[edge(ids)]
    pub ids: (VertexId<AdPointXYZ>, VertexId<AdVertexSE3Expmap>),
    /// The observed `(u, v, u_right)`.
    #[edge(measurement)]
    pub z: Vector3<f64>,
    /// Information (pixels⁻²).
    #[edge(information)]
    pub info: Matrix3<f64>,
    /// The intrinsics and baseline.
    pub camera: CameraParameters,
}

impl AdEdgeProjectXYZ2UVU {
    fn residual<T: Real>(&self, x: &AdPointXYZ<T>, t: &AdVertexSE3Expmap<T>) -> SVector<T, 3> {
        let p = t.iso().transform(&x.p);
        let (u, v) = pinhole(&self.camera, &p);
        let ur = (p.x - self.camera.baseline) / p.z * self.camera.fx + self.camera.cx;
        SVector::<T, 3>::new(-u + self.z.x, -v + self.z.y, -ur + self.z.z)
    }
}

/// A BAL camera: Rodrigues rotation `r`, translation `t`, focal length `f`, distortion
/// `k₁`, `k₂`; tangent `[δω, δt, δf, δk₁, δk₂]`, `R ← Exp(δω) R`.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 9, oplus = bal_camera_oplus)]
pub struct AdVertexBalCamera<T = f64> {
    /// Rodrigues rotation vector.
    pub r: Vector3<T>,
    /// Translation.
    pub t: Vector3<T>,
    /// Focal length.
    pub f: T,
    /// Radial distortion, second order.
    pub k1: T,
    /// Radial distortion, fourth order.
    pub k2: T,
}

/// The update of [`AdVertexBalCamera`]: `r ← Log(Exp(δω) Exp(r))`, the rest additive.
pub fn bal_camera_oplus<T: Real>(c: &mut AdVertexBalCamera<T>, d: &[T]) {
    let dw = Vector3::new(d[0], d[1], d[2]);
    c.r = so3_log(&qmul(&so3_exp(&dw), &so3_exp(&c.r)));
    c.t += Vector3::new(d[3], d[4], d[5]);
    c.f += d[6];
    c.k1 += d[7];
    c.k2 += d[8];
}

impl From<&VertexBalCamera> for AdVertexBalCamera {
    fn from(c: &VertexBalCamera) -> Self {
        let (k1, k2) = c.distortion();
        Self {
            r: c.rotation_vector(),
            t: c.translation(),
            f: c.focal_length(),
            k1,
            k2,
        }
    }
}

/// `R(r) x = x + (sin θ/θ) r × x + ((1 − cos θ)/θ²) r × (r × x)` (Rodrigues), with the
/// series of `graphopt_types::sba::rodrigues` below `SMALL_ANGLE`, written in `θ²`.
#[inline(always)]
pub fn rodrigues_rotate<T: Real>(r: &Vector3<T>, x: &Vector3<T>) -> Vector3<T> {
    let theta2 = r.dot(r);
    let (a, b) = if theta2.value() < SMALL_ANGLE * SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            -theta2 / 6.0 + t4 / 120.0 + 1.0,
            -theta2 / 24.0 + t4 / 720.0 + 0.5,
        )
    } else {
        let theta = theta2.sqrt();
        let (s, c) = theta.sin_cos();
        (s / theta, (-c + 1.0) / theta2)
    };
    let rx = r.cross(x);
    x + rx * a + r.cross(&rx) * b
}

/// BAL's projection: `e = f ρ(p) p − z`, `P = R(r) X + t`, `p = −P.xy / P.z`,
/// `ρ = 1 + k₁‖p‖² + k₂‖p‖⁴`; unit information.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdVertexBalCamera, AdPointXYZ), dim = 2, error = Self::residual)]
pub struct AdEdgeBalProjection {
    /// The camera and the point.
    #[edge(ids)]
    pub ids: (VertexId<AdVertexBalCamera>, VertexId<AdPointXYZ>),
    /// The observed pixel.
    #[edge(measurement)]
    pub z: Vector2<f64>,
    /// The information, `I₂`.
    #[edge(information)]
    pub info: Matrix2<f64>,
}

impl AdEdgeBalProjection {
    /// The observation `z` of `ids.1` by `ids.0`, with BAL's unit information.
    pub fn new(ids: (VertexId<AdVertexBalCamera>, VertexId<AdPointXYZ>), z: Vector2<f64>) -> Self {
        Self {
            ids,
            z,
            info: Matrix2::identity(),
        }
    }

    fn residual<T: Real>(&self, c: &AdVertexBalCamera<T>, x: &AdPointXYZ<T>) -> SVector<T, 2> {
        let pc = rodrigues_rotate(&c.r, &x.p) + c.t;
        let iz = -T::one() / pc.z;
        let (px, py) = (pc.x * iz, pc.y * iz);
        let r2 = px * px + py * py;
        let frho = c.f * (T::one() + r2 * (c.k1 + c.k2 * r2));
        SVector::<T, 2>::new(frho * px - self.z.x, frho * py - self.z.y)
    }
}
