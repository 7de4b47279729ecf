//! SE(2): rigid motions of the plane, as `(x, y, θ)`, generic over the scalar.
//!
//! `T = [R(θ) t; 0 1]`; composition `T₁T₂ = (t₁ + R₁t₂, θ₁ + θ₂)`; angles are kept in `(−π, π]`.
//!
//! [`SE2<T>`] is written once for any [`Real`] scalar: `SE2` (= `SE2<f64>`) for estimates and
//! measurements, `SE2<Jet<N>>` inside autodiff, so an error function written over `T: Real`
//! runs unchanged on both. Wrapping an angle moves its value by a multiple of `2π` and keeps
//! its derivative ([`Real::with_value`]).

use graphopt_core::Real;
use nalgebra::{Matrix2, Vector2, Vector3};

/// Normalizes an angle to `(−π, π]`.
pub fn normalize_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * std::f64::consts::PI);
    if r > std::f64::consts::PI {
        r -= 2.0 * std::f64::consts::PI;
    }
    r
}

/// [`normalize_angle`] for any scalar: the value wrapped to `(−π, π]`, the derivative kept.
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let v = a.value();
    if v > -std::f64::consts::PI && v <= std::f64::consts::PI {
        return a;
    }
    a.with_value(normalize_angle(v))
}

/// A 2D rigid transform with scalar `T` (`f64` unless said otherwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SE2<T = f64> {
    /// Translation.
    pub t: Vector2<T>,
    /// Rotation angle in radians, in `(−π, π]`.
    pub theta: T,
}

impl<T: Real> Default for SE2<T> {
    fn default() -> Self {
        Self::identity()
    }
}

impl<T: Real> SE2<T> {
    /// The transform `(x, y, θ)`; θ is normalized.
    #[inline(always)]
    pub fn new(x: T, y: T, theta: T) -> Self {
        Self {
            t: Vector2::new(x, y),
            theta: wrap_angle(theta),
        }
    }
    /// The identity.
    pub fn identity() -> Self {
        Self {
            t: Vector2::zeros(),
            theta: T::zero(),
        }
    }
    /// From the vector `(x, y, θ)` (g2o's `v2t`).
    pub fn from_vector(v: &Vector3<T>) -> Self {
        Self::new(v[0], v[1], v[2])
    }
    /// To the vector `(x, y, θ)` (g2o's `t2v`).
    #[inline(always)]
    pub fn to_vector(&self) -> Vector3<T> {
        Vector3::new(self.t.x, self.t.y, self.theta)
    }
    /// The rotation matrix `R(θ)`.
    #[inline(always)]
    pub fn rotation(&self) -> Matrix2<T> {
        let (s, c) = self.theta.sin_cos();
        Matrix2::new(c, -s, s, c)
    }
    /// `T⁻¹ = (−Rᵀt, −θ)`.
    pub fn inverse(&self) -> Self {
        Self {
            // −Rᵀt = Rᵀ(0 − t)
            t: self.inverse_transform(&Vector2::zeros()),
            theta: wrap_angle(-self.theta),
        }
    }
    /// `self · other`.
    #[inline(always)]
    pub fn compose(&self, other: &SE2<T>) -> Self {
        Self {
            t: self.t + self.rotate(&other.t),
            theta: wrap_angle(self.theta + other.theta),
        }
    }
    /// `R v` (written out: nalgebra's generic product would multiply jets by `1` as jets).
    #[inline(always)]
    pub fn rotate(&self, v: &Vector2<T>) -> Vector2<T> {
        let (s, c) = self.theta.sin_cos();
        Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
    }
    /// `self⁻¹ · other = (Rᵀ(t' − t), θ' − θ)`, without forming the inverse.
    #[inline(always)]
    pub fn inverse_compose(&self, other: &SE2<T>) -> Self {
        Self {
            t: self.inverse_transform(&other.t),
            theta: wrap_angle(other.theta - self.theta),
        }
    }
    /// `T p = R p + t`.
    #[inline(always)]
    pub fn transform(&self, p: &Vector2<T>) -> Vector2<T> {
        self.rotate(p) + self.t
    }
    /// `T⁻¹ p = Rᵀ(p − t)`.
    #[inline(always)]
    pub fn inverse_transform(&self, p: &Vector2<T>) -> Vector2<T> {
        let (s, c) = self.theta.sin_cos();
        let d = p - self.t;
        Vector2::new(c * d.x + s * d.y, c * d.y - s * d.x)
    }
}

impl SE2<f64> {
    /// `self · x` for a constant `self` and any scalar `x`: every product is `T × f64`, half
    /// the cost of lifting `self` first when `T` is a jet.
    #[inline(always)]
    pub fn compose_lifted<T: Real>(&self, x: &SE2<T>) -> SE2<T> {
        self.compose_lifted_with(self.theta.sin_cos(), x)
    }

    /// [`compose_lifted`](Self::compose_lifted) with `(sin θ, cos θ)` of `self` given: an edge
    /// keeps them for its constant measurement, sparing a sine and cosine per evaluation.
    #[inline(always)]
    pub(crate) fn compose_lifted_with<T: Real>(&self, (s, c): (f64, f64), x: &SE2<T>) -> SE2<T> {
        SE2 {
            t: Vector2::new(
                x.t.x * c - x.t.y * s + self.t.x,
                x.t.x * s + x.t.y * c + self.t.y,
            ),
            theta: wrap_angle(x.theta + self.theta),
        }
    }
}

impl<T: Real> std::ops::Mul for SE2<T> {
    type Output = SE2<T>;
    fn mul(self, rhs: SE2<T>) -> SE2<T> {
        self.compose(&rhs)
    }
}
