//! The group Sim(3), written once over the scalar `T: Real` (`f64` for values, `Jet<N>` for
//! autodiff).
//!
//! `S = (R, t, s)` acts as `S p = s R p + t`; `S₁S₂ = (R₁R₂, s₁R₁t₂ + t₁, s₁s₂)`;
//! `S⁻¹ = (Rᵀ, −Rᵀt / s, 1/s)`. The rotation is a unit quaternion `(w, x, y, z)`.
//!
//! Tangent vectors are ordered `ξ = [ω; υ; σ]` (rotation, translation, log-scale), as g2o's
//! `Sim3(const Vector7&)`:
//!
//! ```text
//! exp([ω; υ; σ]) = (Exp(ω), W(ω, σ) υ, e^σ),
//! W(ω, σ) = ∫₀¹ e^{στ} Exp(τω) dτ = C I + A [ω]× + B [ω]×²,
//! ```
//!
//! The quaternion arithmetic is SE(3)'s, written once over the scalar in [`crate::se3`]
//! ([`quat_mul`], [`quat_rotate`], [`so3_exp`], [`so3_log`]).
//!
//! with, for `z = σ + iθ`, `θ = ‖ω‖`, `F(z) = (e^z − 1)/z`: `C = F(σ)`, `A = Im F(z) / θ`,
//! `B = (C − Re F(z)) / θ²` (g2o's closed forms). The closed forms cancel badly for small `θ`
//! (and `C` for small `σ`), where g2o switches to first-order approximations below `10⁻⁵`;
//! here they come instead from the power series `F(z) = Σ zⁿ/(n+1)!`, split into real and
//! imaginary parts by a recurrence in `σ` and `θ²` (no division by `θ`, no square root at
//! `ω = 0`, so jets keep exact derivatives there), summed until the terms vanish. `log` inverts
//! `exp` with `W⁻¹ = I/C + y [ω]× + z [ω]×²` in closed form (`[ω]×³ = −θ²[ω]×`).
//!
//! The series needs about `e·|σ|` terms (at most 100 are summed: it converges up to
//! `|σ| ≈ 25`) and, for `σ < 0`, loses about `e^{|σ|}·10⁻¹⁶` of relative accuracy to
//! cancellation: within 10⁻¹² of the defining integral at `σ = −8` and `σ = 6` (tested). The g2o reader
//! rejects lines whose similarity overflows.

use graphopt_core::{Lift, Real};
use nalgebra::{SVector, UnitQuaternion, Vector3};

use crate::se3::{
    quat, quat_conj, quat_coords, quat_mul, quat_normalize, quat_rotate, so3_exp, so3_log,
};

/// Below this `θ = ‖ω‖` (and `|σ|` for `C`), the coefficients of `W` come from their power
/// series; above it, from g2o's closed forms (whose cancellation then loses at most a factor
/// of about 25 in relative accuracy).
pub const SERIES_BELOW: f64 = 0.5;

/// A similarity transform of space, `p ↦ s R p + t`.
#[derive(Clone, Copy, Debug)]
pub struct Sim3<T = f64> {
    /// Rotation.
    pub rotation: UnitQuaternion<T>,
    /// Translation.
    pub translation: Vector3<T>,
    /// Scale, positive.
    pub scale: T,
}

impl<T: Real> Default for Sim3<T> {
    fn default() -> Self {
        Self::identity()
    }
}

impl Lift for Sim3<f64> {
    type Lifted<S: Real> = Sim3<S>;
    fn lift<S: Real>(&self) -> Sim3<S> {
        Sim3 {
            rotation: quat(quat_coords(&self.rotation).lift()),
            translation: self.translation.lift(),
            scale: S::from_f64(self.scale),
        }
    }
}

/// `[ω]×` applied twice to `p` and once: `(ω × p, ω × (ω × p))`.
fn cross_twice<T: Real>(omega: &Vector3<T>, p: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    let a = omega.cross(p);
    let b = omega.cross(&a);
    (a, b)
}

/// The coefficients `(A, B, C)` of `W(ω, σ) = C I + A [ω]× + B [ω]×²`, `θ² = ‖ω‖²`.
pub fn w_coefficients<T: Real>(theta2: T, sigma: T) -> (T, T, T) {
    let small_theta = theta2.value() < SERIES_BELOW * SERIES_BELOW;
    let c = if sigma.value().abs() < SERIES_BELOW {
        // F(σ) = Σ σⁿ/(n+1)!
        let mut term = T::one();
        let mut sum = T::one();
        for n in 1..40 {
            term = term * sigma / (n as f64 + 1.0);
            sum += term;
            if term.value().abs() < 1e-18 * sum.value().abs() {
                break;
            }
        }
        sum
    } else {
        (sigma.exp() - 1.0) / sigma
    };
    if small_theta {
        // zⁿ = pₙ + iθ qₙ and (σⁿ − pₙ)/θ² = rₙ, with p₀ = 1, q₀ = r₀ = 0:
        // pₙ₊₁ = σpₙ − θ²qₙ, qₙ₊₁ = pₙ + σqₙ, rₙ₊₁ = σrₙ + qₙ;
        // A = Σ qₙ/(n+1)!, B = Σ rₙ/(n+1)!.
        let (mut p, mut q, mut r) = (T::one(), T::zero(), T::zero());
        let (mut a, mut b) = (T::zero(), T::zero());
        let mut inv_fact = 1.0; // 1/(n+1)!
                                // |qₙ| ≤ n|z|ⁿ⁻¹ and |rₙ| ≤ n²|z|ⁿ⁻²: stop once such a term is below rounding.
        let m = (sigma.value().abs() + theta2.value().sqrt()).max(1.0);
        for n in 1..100 {
            (p, q, r) = (p * sigma - theta2 * q, p + q * sigma, r * sigma + q);
            inv_fact /= n as f64 + 1.0;
            a += q * inv_fact;
            b += r * inv_fact;
            let nf = n as f64;
            if n >= 4 && nf * nf * m.powi(n) * inv_fact < 1e-18 {
                break;
            }
        }
        (a, b, c)
    } else {
        let theta = theta2.sqrt();
        let (sin, cos) = theta.sin_cos();
        let es = sigma.exp();
        let (ea, eb) = (es * sin, es * cos);
        let z2 = theta2 + sigma * sigma;
        let a = (ea * sigma + (T::one() - eb) * theta) / (theta * z2);
        let b = (c - ((eb - 1.0) * sigma + ea * theta) / z2) / theta2;
        (a, b, c)
    }
}

impl<T: Real> Sim3<T> {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            rotation: quat(nalgebra::Vector4::new(
                T::zero(),
                T::zero(),
                T::zero(),
                T::one(),
            )),
            translation: Vector3::zeros(),
            scale: T::one(),
        }
    }

    /// `exp([ω; υ; σ])` (g2o's `Sim3(const Vector7&)`).
    pub fn exp(xi: &SVector<T, 7>) -> Self {
        let omega = Vector3::new(xi[0], xi[1], xi[2]);
        let upsilon = Vector3::new(xi[3], xi[4], xi[5]);
        let sigma = xi[6];
        let (a, b, c) = w_coefficients(omega.dot(&omega), sigma);
        let (wu, wwu) = cross_twice(&omega, &upsilon);
        Self {
            rotation: so3_exp(&omega),
            translation: upsilon * c + wu * a + wwu * b,
            scale: sigma.exp(),
        }
    }

    /// `log(S) = [ω; υ; σ]`, the inverse of [`Sim3::exp`] for rotation angles below π.
    pub fn log(&self) -> SVector<T, 7> {
        let omega = so3_log(&self.rotation);
        let sigma = self.scale.ln();
        let theta2 = omega.dot(&omega);
        let (a, b, c) = w_coefficients(theta2, sigma);
        // W⁻¹ = x I + y [ω]× + z [ω]×² with x = 1/C, d = C − θ²B, det = d² + θ²A²,
        // y = −A / det, z = (A² − B d) / (C det).
        let d = c - theta2 * b;
        let det = d * d + theta2 * a * a;
        let y = -a / det;
        let z = (a * a - b * d) / (c * det);
        let (wt, wwt) = cross_twice(&omega, &self.translation);
        let upsilon = self.translation / c + wt * y + wwt * z;
        SVector::<T, 7>::from_column_slice(&[
            omega.x, omega.y, omega.z, upsilon.x, upsilon.y, upsilon.z, sigma,
        ])
    }

    /// `S⁻¹ = (Rᵀ, −Rᵀt / s, 1/s)`.
    pub fn inverse(&self) -> Self {
        let r = quat_conj(&self.rotation);
        let inv_s = T::one() / self.scale;
        Self {
            translation: -quat_rotate(&r, &self.translation) * inv_s,
            rotation: r,
            scale: inv_s,
        }
    }

    /// `self · other`.
    pub fn compose(&self, other: &Self) -> Self {
        Self {
            rotation: quat_mul(&self.rotation, &other.rotation),
            translation: quat_rotate(&self.rotation, &other.translation) * self.scale
                + self.translation,
            scale: self.scale * other.scale,
        }
    }

    /// `S p = s R p + t` (g2o's `map`).
    pub fn map(&self, p: &Vector3<T>) -> Vector3<T> {
        quat_rotate(&self.rotation, p) * self.scale + self.translation
    }

    /// The same transform with the quaternion scaled back to unit norm.
    pub fn normalized(&self) -> Self {
        Self {
            rotation: quat_normalize(quat_coords(&self.rotation)),
            ..*self
        }
    }
}

impl<T: Real> Sim3<T> {
    /// From a rotation, a translation and a positive scale.
    pub fn new(rotation: UnitQuaternion<T>, translation: Vector3<T>, scale: T) -> Self {
        Self {
            rotation,
            translation,
            scale,
        }
    }
}

impl PartialEq for Sim3<f64> {
    fn eq(&self, other: &Self) -> bool {
        quat_coords(&self.rotation) == quat_coords(&other.rotation)
            && self.translation == other.translation
            && self.scale == other.scale
    }
}

impl Sim3<f64> {
    /// All eight numbers are finite and the scale is positive.
    pub fn is_valid(&self) -> bool {
        quat_coords(&self.rotation).iter().all(|x| x.is_finite())
            && self.translation.iter().all(|x| x.is_finite())
            && self.scale.is_finite()
            && self.scale > 0.0
    }
}

impl<T: Real> std::ops::Mul for Sim3<T> {
    type Output = Sim3<T>;
    fn mul(self, rhs: Sim3<T>) -> Sim3<T> {
        self.compose(&rhs)
    }
}
