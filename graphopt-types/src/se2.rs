//! SE(2): rigid motions of the plane, as `(x, y, θ)`.
//!
//! `T = [R(θ) t; 0 1]`; composition `T₁T₂ = (t₁ + R₁t₂, θ₁ + θ₂)`; angles are kept in `(−π, π]`.

use nalgebra::{Matrix2, Vector2, Vector3};

/// Normalizes an angle to `(−π, π]`.
pub fn normalize_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * std::f64::consts::PI);
    if r > std::f64::consts::PI {
        r -= 2.0 * std::f64::consts::PI;
    }
    r
}

/// A 2D rigid transform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SE2 {
    /// Translation.
    pub t: Vector2<f64>,
    /// Rotation angle in radians, in `(−π, π]`.
    pub theta: f64,
}

impl Default for SE2 {
    fn default() -> Self {
        Self::identity()
    }
}

impl SE2 {
    /// The transform `(x, y, θ)`; θ is normalized.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            t: Vector2::new(x, y),
            theta: normalize_angle(theta),
        }
    }
    /// The identity.
    pub fn identity() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
    /// From the vector `(x, y, θ)` (g2o's `v2t`).
    pub fn from_vector(v: &Vector3<f64>) -> Self {
        Self::new(v[0], v[1], v[2])
    }
    /// To the vector `(x, y, θ)` (g2o's `t2v`).
    pub fn to_vector(&self) -> Vector3<f64> {
        Vector3::new(self.t.x, self.t.y, self.theta)
    }
    /// The rotation matrix `R(θ)`.
    pub fn rotation(&self) -> Matrix2<f64> {
        let (s, c) = self.theta.sin_cos();
        Matrix2::new(c, -s, s, c)
    }
    /// `T⁻¹ = (−Rᵀt, −θ)`.
    pub fn inverse(&self) -> Self {
        let rt = self.rotation().transpose();
        Self {
            t: -(rt * self.t),
            theta: normalize_angle(-self.theta),
        }
    }
    /// `self · other`.
    pub fn compose(&self, other: &SE2) -> Self {
        Self {
            t: self.t + self.rotation() * other.t,
            theta: normalize_angle(self.theta + other.theta),
        }
    }
    /// `T p = R p + t`.
    pub fn transform(&self, p: &Vector2<f64>) -> Vector2<f64> {
        self.rotation() * p + self.t
    }
    /// `T⁻¹ p = Rᵀ(p − t)`.
    pub fn inverse_transform(&self, p: &Vector2<f64>) -> Vector2<f64> {
        self.rotation().transpose() * (p - self.t)
    }
}

impl std::ops::Mul for SE2 {
    type Output = SE2;
    fn mul(self, rhs: SE2) -> SE2 {
        self.compose(&rhs)
    }
}
