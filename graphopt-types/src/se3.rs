//! SE(3): rigid motions of space, with the exponential map and g2o's quaternion charts.
//!
//! A transform is `T = (R, t)`, acting as `T p = R p + t`; composition
//! `T₁T₂ = (R₁R₂, t₁ + R₁t₂)`; inverse `T⁻¹ = (Rᵀ, −Rᵀt)`. [`SE3`] wraps
//! [`nalgebra::Isometry3`] (rotation as a unit quaternion) and converts to and from it freely.
//!
//! ## Tangent space (the exponential chart)
//!
//! Tangent vectors are ordered `ξ = [ω; υ]`, rotation then translation, as g2o's `SE3Quat`:
//!
//! ```text
//! exp([ω; υ]) = (Exp(ω), V(ω) υ),   V(ω) = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×²,
//! log(R, t)   = [ω; V(ω)⁻¹ t],      ω = Log(R), θ = ‖ω‖ ∈ [0, π].
//! ```
//!
//! Every coefficient switches to its Taylor series below `θ = 10⁻²`, so `exp` and `log` are
//! accurate to rounding at and near the identity. `V(ω)` is also the left Jacobian of SO(3).
//! The left Jacobian of SE(3) is `𝒥(ξ) = [[J(ω), 0], [Q(ω, υ), J(ω)]]` (Barfoot's `Q`, in this
//! component order); [`left_jacobian_inv`] gives `𝒥⁻¹`, used by exact Jacobians of
//! log-based errors: `log(exp(η) T) ≈ log(T) + 𝒥⁻¹(log T) η`. The adjoint, with
//! `T exp(ξ) T⁻¹ = exp(Ad_T ξ)`, is `Ad_T = [[R, 0], [[t]× R, R]]`.
//!
//! ## Minimal quaternion chart (g2o's `VertexSE3`)
//!
//! g2o's `internal::fromVectorMQT` maps `(tx, ty, tz, qx, qy, qz)` to the transform with that
//! translation and the unit quaternion `(qw, qx, qy, qz)`, `qw = √(1 − ‖q‖²)` (the identity
//! rotation when `‖q‖ > 1`); `toVectorMQT` is its inverse, choosing the quaternion sign with
//! `qw ≥ 0`. See [`SE3::from_vector_mqt`] and [`SE3::to_vector_mqt`].

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Point3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// Below this rotation angle the coefficients of `exp`, `log` and the Jacobians use their
/// Taylor series (four terms: truncation below `10⁻²⁰`).
pub const SMALL_ANGLE: f64 = 1e-2;

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `(1 − cos θ)/θ²`, `(θ − sin θ)/θ³` for the angle `θ` (`θ2 = θ²`).
fn v_coefficients(theta: f64, theta2: f64) -> (f64, f64) {
    if theta < SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            0.5 - theta2 / 24.0 + t4 / 720.0 - t4 * theta2 / 40320.0,
            1.0 / 6.0 - theta2 / 120.0 + t4 / 5040.0 - t4 * theta2 / 362880.0,
        )
    } else {
        let s = (0.5 * theta).sin();
        (
            2.0 * s * s / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    }
}

/// `(1 − θ sin θ / (2(1 − cos θ)))/θ²`, the `[ω]×²` coefficient of `V(ω)⁻¹`.
fn v_inv_coefficient(theta: f64, theta2: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t4 = theta2 * theta2;
        1.0 / 12.0 + theta2 / 720.0 + t4 / 30240.0 + t4 * theta2 / 1209600.0
    } else {
        // θ sin θ / (2(1 − cos θ)) = (θ/2) / tan(θ/2)
        (1.0 - 0.5 * theta / (0.5 * theta).tan()) / theta2
    }
}

/// The rotation `Exp(ω)`: angle `‖ω‖` about `ω/‖ω‖`.
pub fn so3_exp(omega: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta2 = omega.norm_squared();
    let theta = theta2.sqrt();
    let (w, k) = if theta < SMALL_ANGLE {
        // cos(θ/2), sin(θ/2)/θ
        let t4 = theta2 * theta2;
        (
            1.0 - theta2 / 8.0 + t4 / 384.0 - t4 * theta2 / 46080.0,
            0.5 - theta2 / 48.0 + t4 / 3840.0 - t4 * theta2 / 645120.0,
        )
    } else {
        let (s, c) = (0.5 * theta).sin_cos();
        (c, s / theta)
    };
    UnitQuaternion::new_normalize(Quaternion::new(w, k * omega.x, k * omega.y, k * omega.z))
}

/// The rotation vector `Log(q)`, of norm in `[0, π]`.
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n2 = v.norm_squared();
    let n = n2.sqrt();
    if n < SMALL_ANGLE * 0.5 {
        // θ/n = 2 atan(n/w)/n = (2/w)(1 − x/3 + x²/5 − x³/7), x = n²/w²
        let x = n2 / (w * w);
        v * (2.0 / w * (1.0 - x / 3.0 + x * x / 5.0 - x * x * x / 7.0))
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

/// The left Jacobian of SO(3), `J(ω) = V(ω)`.
pub fn so3_left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let (b, c) = v_coefficients(theta2.sqrt(), theta2);
    let w = skew(omega);
    Matrix3::identity() + w * b + w * w * c
}

/// The inverse left Jacobian of SO(3), `J(ω)⁻¹ = I − ½[ω]× + d(θ)[ω]×²` (valid for `θ < 2π`).
pub fn so3_left_jacobian_inv(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let d = v_inv_coefficient(theta2.sqrt(), theta2);
    let w = skew(omega);
    Matrix3::identity() - w * 0.5 + w * w * d
}

/// Barfoot's `Q(ω, υ)`, the lower-left block of the left Jacobian of SE(3).
fn se3_q(omega: &Vector3<f64>, upsilon: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let theta = theta2.sqrt();
    let (a, b, c) = if theta < SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            1.0 / 6.0 - theta2 / 120.0 + t4 / 5040.0 - t4 * theta2 / 362880.0,
            1.0 / 24.0 - theta2 / 720.0 + t4 / 40320.0 - t4 * theta2 / 3628800.0,
            1.0 / 120.0 - theta2 / 2520.0 + t4 / 120960.0 - t4 * theta2 / 9979200.0,
        )
    } else {
        let (s, co) = theta.sin_cos();
        let t4 = theta2 * theta2;
        (
            (theta - s) / (theta2 * theta),
            (theta2 + 2.0 * co - 2.0) / (2.0 * t4),
            (2.0 * theta - 3.0 * s + theta * co) / (2.0 * t4 * theta),
        )
    };
    let w = skew(omega);
    let r = skew(upsilon);
    let wr = w * r;
    let rw = r * w;
    let wrw = wr * w;
    let ww = w * w;
    r * 0.5 + (wr + rw + wrw) * a + (ww * r + rw * w - wrw * 3.0) * b + (wrw * w + w * wrw) * c
}

/// The left Jacobian of SE(3) at `ξ = [ω; υ]`: `exp(ξ + δ) ≈ exp(𝒥(ξ) δ) exp(ξ)`.
pub fn left_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
    let omega = xi.fixed_rows::<3>(0).into_owned();
    let upsilon = xi.fixed_rows::<3>(3).into_owned();
    let j = so3_left_jacobian(&omega);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&se3_q(&omega, &upsilon));
    out
}

/// The inverse left Jacobian of SE(3) at `ξ = [ω; υ]` (rotation angle below `2π`):
/// `log(exp(η) exp(ξ)) ≈ ξ + 𝒥(ξ)⁻¹ η`.
pub fn left_jacobian_inv(xi: &Vector6<f64>) -> Matrix6<f64> {
    let omega = xi.fixed_rows::<3>(0).into_owned();
    let upsilon = xi.fixed_rows::<3>(3).into_owned();
    let ji = so3_left_jacobian_inv(&omega);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&ji);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&ji);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-(ji * se3_q(&omega, &upsilon) * ji)));
    out
}

/// A 3D rigid transform: a thin wrapper over [`Isometry3<f64>`] with the exponential map and
/// g2o's vector charts. Convert with `SE3::from(iso)` / `Isometry3::from(se3)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SE3(pub Isometry3<f64>);

impl Default for SE3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl From<Isometry3<f64>> for SE3 {
    fn from(iso: Isometry3<f64>) -> Self {
        Self(iso)
    }
}

impl From<SE3> for Isometry3<f64> {
    fn from(t: SE3) -> Self {
        t.0
    }
}

impl SE3 {
    /// The identity.
    pub fn identity() -> Self {
        Self(Isometry3::identity())
    }

    /// From a translation and a rotation.
    pub fn new(translation: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self(Isometry3::from_parts(
            Translation3::from(translation),
            rotation,
        ))
    }

    /// The translation `t`.
    pub fn translation(&self) -> Vector3<f64> {
        self.0.translation.vector
    }

    /// The rotation as a unit quaternion.
    pub fn rotation(&self) -> &UnitQuaternion<f64> {
        &self.0.rotation
    }

    /// The rotation matrix `R`.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        self.0.rotation.to_rotation_matrix().into_inner()
    }

    /// `T⁻¹`.
    pub fn inverse(&self) -> Self {
        Self(self.0.inverse())
    }

    /// `self · other`.
    pub fn compose(&self, other: &SE3) -> Self {
        Self(self.0 * other.0)
    }

    /// `T p = R p + t`.
    pub fn transform(&self, p: &Vector3<f64>) -> Vector3<f64> {
        (self.0 * Point3::from(*p)).coords
    }

    /// `T⁻¹ p = Rᵀ(p − t)`.
    pub fn inverse_transform(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.0.inverse_transform_point(&Point3::from(*p)).coords
    }

    /// `exp([ω; υ]) = (Exp(ω), V(ω) υ)` (see the module docs).
    pub fn exp(xi: &Vector6<f64>) -> Self {
        let omega = xi.fixed_rows::<3>(0).into_owned();
        let upsilon = xi.fixed_rows::<3>(3).into_owned();
        Self::new(so3_left_jacobian(&omega) * upsilon, so3_exp(&omega))
    }

    /// `log(T) = [ω; V(ω)⁻¹ t]` with `‖ω‖ ∈ [0, π]` (see the module docs).
    pub fn log(&self) -> Vector6<f64> {
        let omega = so3_log(&self.0.rotation);
        let upsilon = so3_left_jacobian_inv(&omega) * self.translation();
        Vector6::new(omega.x, omega.y, omega.z, upsilon.x, upsilon.y, upsilon.z)
    }

    /// The adjoint `Ad_T = [[R, 0], [[t]× R, R]]` in the `[ω; υ]` order:
    /// `T exp(ξ) T⁻¹ = exp(Ad_T ξ)`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let r = self.rotation_matrix();
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        out.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(skew(&self.translation()) * r));
        out
    }

    /// From `(tx, ty, tz, qx, qy, qz, qw)` (g2o's `fromVectorQT`); the quaternion is
    /// normalized. A zero quaternion gives the identity rotation.
    pub fn from_vector_qt(v: &[f64; 7]) -> Self {
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        let rot = UnitQuaternion::try_new(q, 0.0).unwrap_or_else(UnitQuaternion::identity);
        Self::new(Vector3::new(v[0], v[1], v[2]), rot)
    }

    /// To `(tx, ty, tz, qx, qy, qz, qw)` (g2o's `toVectorQT`), the quaternion as stored.
    pub fn to_vector_qt(&self) -> [f64; 7] {
        let t = self.translation();
        let q = self.0.rotation.quaternion();
        [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
    }

    /// From the minimal `(tx, ty, tz, qx, qy, qz)` with `qw = √(1 − ‖q‖²)`, the identity
    /// rotation when `‖q‖ > 1` (g2o's `fromVectorMQT`).
    pub fn from_vector_mqt(v: &[f64]) -> Self {
        let n2 = v[3] * v[3] + v[4] * v[4] + v[5] * v[5];
        let rot = if n2 > 1.0 {
            UnitQuaternion::identity()
        } else {
            UnitQuaternion::new_unchecked(Quaternion::new((1.0 - n2).sqrt(), v[3], v[4], v[5]))
        };
        Self::new(Vector3::new(v[0], v[1], v[2]), rot)
    }

    /// To the minimal `(tx, ty, tz, qx, qy, qz)`, the quaternion sign chosen so that `qw ≥ 0`
    /// (g2o's `toVectorMQT`).
    pub fn to_vector_mqt(&self) -> Vector6<f64> {
        let t = self.translation();
        let q = compact_quaternion(&self.0.rotation);
        Vector6::new(t.x, t.y, t.z, q.x, q.y, q.z)
    }
}

/// The vector part of a unit quaternion with the sign chosen so that `w ≥ 0` (g2o's
/// `toCompactQuaternion`).
pub fn compact_quaternion(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    if q.w < 0.0 {
        -q.imag()
    } else {
        q.imag()
    }
}

impl std::ops::Mul for SE3 {
    type Output = SE3;
    fn mul(self, rhs: SE3) -> SE3 {
        self.compose(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close6(a: &Vector6<f64>, b: &Vector6<f64>, tol: f64) -> bool {
        (a - b).amax() <= tol * (1.0 + b.amax())
    }

    #[test]
    fn exp_matches_nalgebra_rotation() {
        for w in [
            Vector3::new(0.3, -0.2, 1.1),
            Vector3::new(1e-3, 2e-3, -5e-3),
            Vector3::new(0.0, 0.0, 3.1),
        ] {
            let q = so3_exp(&w);
            let r = UnitQuaternion::from_scaled_axis(w);
            assert!(q.angle_to(&r) < 1e-14, "{w:?}");
        }
    }

    #[test]
    fn exp_log_round_trip_across_the_series_threshold() {
        for scale in [
            0.0,
            1e-12,
            1e-6,
            0.5 * SMALL_ANGLE,
            SMALL_ANGLE,
            2.0 * SMALL_ANGLE,
            0.7,
        ] {
            let xi = Vector6::new(0.6, -0.48, 0.64, 1.0, -2.0, 0.5) * scale
                + Vector6::new(0.0, 0.0, 0.0, 0.3, 0.1, -0.2);
            let t = SE3::exp(&xi);
            assert!(close6(&t.log(), &xi, 1e-13), "scale {scale}: {:?}", t.log());
        }
    }

    #[test]
    fn series_and_closed_forms_agree_at_the_threshold() {
        let below = SMALL_ANGLE * (1.0 - 1e-9);
        let above = SMALL_ANGLE * (1.0 + 1e-9);
        let (b1, c1) = v_coefficients(below, below * below);
        let (b2, c2) = v_coefficients(above, above * above);
        assert!((b1 - b2).abs() < 1e-12 && (c1 - c2).abs() < 1e-11);
        let d1 = v_inv_coefficient(below, below * below);
        let d2 = v_inv_coefficient(above, above * above);
        assert!((d1 - d2).abs() < 1e-10, "{d1} {d2}");
        let u = Vector3::new(0.3, -1.0, 2.0);
        let q1 = se3_q(&(Vector3::new(0.6, 0.0, 0.8) * below), &u);
        let q2 = se3_q(&(Vector3::new(0.6, 0.0, 0.8) * above), &u);
        assert!((q1 - q2).amax() < 1e-9, "{}", (q1 - q2).amax());
    }

    #[test]
    fn left_jacobian_is_the_derivative_of_exp() {
        // exp(ξ + h e_k) exp(ξ)⁻¹ ≈ exp(h 𝒥 e_k)
        for xi in [
            Vector6::new(0.4, -0.3, 0.9, 1.0, 2.0, -0.5),
            Vector6::new(1e-4, 2e-4, -1e-4, 1.0, 2.0, -0.5),
        ] {
            let j = left_jacobian(&xi);
            let jinv = left_jacobian_inv(&xi);
            assert!((j * jinv - Matrix6::identity()).amax() < 1e-12);
            let base = SE3::exp(&xi).inverse();
            let h = 1e-6;
            for k in 0..6 {
                let mut d = Vector6::zeros();
                d[k] = h;
                let p = (SE3::exp(&(xi + d)) * base).log();
                let m = (SE3::exp(&(xi - d)) * base).log();
                let col = (p - m) / (2.0 * h);
                assert!((col - j.column(k)).amax() < 1e-8, "column {k}: {col:?}");
            }
        }
    }

    #[test]
    fn log_near_pi_and_quaternion_sign() {
        let w = Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-9);
        let t = SE3::exp(&Vector6::new(w.x, w.y, w.z, 1.0, 0.0, 0.0));
        assert!((so3_log(t.rotation()) - w).amax() < 1e-12);
        let neg = UnitQuaternion::new_unchecked(-*t.rotation().quaternion());
        assert!((so3_log(&neg) - w).amax() < 1e-12);
    }

    #[test]
    fn adjoint_conjugates_exp() {
        let t = SE3::exp(&Vector6::new(0.3, 0.2, -0.4, 1.0, -1.0, 2.0));
        let xi = Vector6::new(0.05, -0.02, 0.03, 0.1, 0.2, -0.1);
        let lhs = (t * SE3::exp(&xi) * t.inverse()).log();
        assert!(close6(&lhs, &(t.adjoint() * xi), 1e-13));
    }

    #[test]
    fn minimal_quaternion_chart() {
        let v = [1.0, 2.0, 3.0, 0.1, -0.2, 0.3];
        let t = SE3::from_vector_mqt(&v);
        let back = t.to_vector_mqt();
        for k in 0..6 {
            assert!((back[k] - v[k]).abs() < 1e-15);
        }
        assert_eq!(
            SE3::from_vector_mqt(&[0.0, 0.0, 0.0, 1.0, 1.0, 0.0]).rotation(),
            &UnitQuaternion::identity()
        );
        let iso: Isometry3<f64> = t.into();
        assert_eq!(SE3::from(iso), t);
    }
}
