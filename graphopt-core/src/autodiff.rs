//! Support for forward-mode automatic differentiation of edge errors.
//!
//! An autodiff edge writes its error once, generic over a scalar `T: `[`Real`]. The generated
//! `Edge::error` calls it with `T = f64`; the generated `Edge::linearize` calls it with
//! `T = `[`Jet<D>`](crate::dual::Jet), `D` the sum of the vertices' tangent dimensions, after
//! lifting every vertex to jets and moving it by its own `oplus` with a seeded increment:
//!
//! ```text
//! x̃_k = lift(x_k) ⊞ (ε_{o_k}, …, ε_{o_k + d_k − 1}),   e(x̃) = e(x) + J ε
//! ```
//!
//! so lane `o_k + c` of the result is column `c` of the block of vertex `k`:
//! `J = ∂e(x ⊞ δ)/∂δ |_{δ=0}`, exactly what [`Edge::linearize`](crate::Edge::linearize) returns.
//!
//! [`AutoDiffVertex`] is what a vertex needs for that: a generic-scalar view of its estimate
//! ([`Lift`]) and an `oplus` written for any [`Real`]. `#[derive(Vertex)]` implements both for
//! a struct generic over its scalar (`struct Pose<T = f64> { x: T, y: T, theta: T }`).

use std::fmt::{Debug, Display};
use std::ops::{Add, Div, Mul, Neg, Sub};

use nalgebra::{ClosedAddAssign, ClosedDivAssign, ClosedMulAssign, ClosedSubAssign};
use nalgebra::{SMatrix, SVector};
use num_traits::{One, Zero};

use crate::dual::Jet;
use crate::vertex::Vertex;

/// A real scalar that error functions can be written against: `f64` for values, [`Jet<N>`]
/// for derivatives.
///
/// It works in nalgebra fixed-size arithmetic (`Matrix2<T> * Vector2<T>`, `dot`, `transpose`)
/// and provides the elementary functions. Constants enter with [`Real::from_f64`] or by
/// mixing with `f64` directly (`x * 2.0`, `x - 1.0`); mixing is the cheaper of the two for
/// jets (`Jet × f64` costs `N` multiplications, `Jet × Jet` `2N`), so keep measurements in
/// `f64` where the arithmetic allows.
pub trait Real:
    nalgebra::Scalar
    + Copy
    + Zero
    + One
    + Neg<Output = Self>
    + ClosedAddAssign
    + ClosedSubAssign
    + ClosedMulAssign
    + ClosedDivAssign
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + PartialOrd
    + Display
    + Debug
    + Send
    + Sync
{
    /// A constant.
    fn from_f64(x: f64) -> Self;
    /// The value (the real part of a jet).
    fn value(self) -> f64;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine.
    fn sin_cos(self) -> (Self, Self);
    /// Tangent.
    fn tan(self) -> Self;
    /// Arcsine.
    fn asin(self) -> Self;
    /// Arccosine.
    fn acos(self) -> Self;
    /// Arctangent.
    fn atan(self) -> Self;
    /// Four-quadrant arctangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Cube root.
    fn cbrt(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Power with a constant real exponent.
    fn powf(self, n: f64) -> Self;
    /// Hyperbolic sine.
    fn sinh(self) -> Self;
    /// Hyperbolic cosine.
    fn cosh(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `√(self² + other²)`.
    fn hypot(self, other: Self) -> Self;
    /// `1 / self`. On jets this is one product per lane, where `one() / self` divides a
    /// constant jet (two products and a sum per lane, half of them on its zero lanes).
    fn recip(self) -> Self {
        Self::one() / self
    }
    /// The same derivative with the value replaced by `v` (`f64`: `v` itself). Wrapping an
    /// angle by a multiple of `2π` is such a change: the derivative passes through.
    fn with_value(self, v: f64) -> Self {
        self + (v - self.value())
    }
    /// The angle wrapped to `[−π, π)`; the derivative passes through unchanged.
    fn normalize_angle(self) -> Self {
        let v = self.value();
        if (-std::f64::consts::PI..std::f64::consts::PI).contains(&v) {
            return self;
        }
        let wrapped =
            (v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        self.with_value(wrapped)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn with_value(self, v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        f64::tan(self)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        f64::asin(self)
    }
    #[inline(always)]
    fn acos(self) -> Self {
        f64::acos(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn cbrt(self) -> Self {
        f64::cbrt(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, n: f64) -> Self {
        f64::powf(self, n)
    }
    #[inline(always)]
    fn sinh(self) -> Self {
        f64::sinh(self)
    }
    #[inline(always)]
    fn cosh(self) -> Self {
        f64::cosh(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn hypot(self, other: Self) -> Self {
        f64::hypot(self, other)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        f64::recip(self)
    }
}

macro_rules! forward_real {
    ($($m:ident),*) => {$(
        #[inline(always)]
        fn $m(self) -> Self {
            Jet::$m(self)
        }
    )*};
}

impl<const N: usize, const S: bool> Real for Jet<N, S> {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Jet::constant(x)
    }
    #[inline(always)]
    fn with_value(self, v: f64) -> Self {
        let mut j = self;
        j.re = v;
        j
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self.re
    }
    forward_real!(sin, cos, tan, asin, acos, atan, sqrt, cbrt, exp, ln, sinh, cosh, tanh, abs);
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        Jet::sin_cos(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        Jet::atan2(self, x)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        Jet::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, n: f64) -> Self {
        Jet::powf(self, n)
    }
    #[inline(always)]
    fn hypot(self, other: Self) -> Self {
        Jet::hypot(self, other)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        Jet::recip(self)
    }
}

/// A value made of `f64`s that can be re-expressed with any [`Real`] scalar.
///
/// Implemented for `f64`, `[f64; N]`, nalgebra fixed-size matrices, and by
/// `#[derive(Vertex)]` for vertex structs generic over their scalar. Error functions use it to
/// bring a measurement into the scalar they are evaluated with: `self.z.lift::<T>()`.
pub trait Lift {
    /// The same value with scalar `T`.
    type Lifted<T: Real>: Clone;
    /// Converts every `f64` to a constant `T`.
    fn lift<T: Real>(&self) -> Self::Lifted<T>;
}

impl Lift for f64 {
    type Lifted<T: Real> = T;
    #[inline(always)]
    fn lift<T: Real>(&self) -> T {
        T::from_f64(*self)
    }
}

impl<const N: usize> Lift for [f64; N] {
    type Lifted<T: Real> = [T; N];
    #[inline(always)]
    fn lift<T: Real>(&self) -> [T; N] {
        self.map(T::from_f64)
    }
}

impl<const R: usize, const C: usize> Lift for SMatrix<f64, R, C> {
    type Lifted<T: Real> = SMatrix<T, R, C>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> SMatrix<T, R, C> {
        self.map(T::from_f64)
    }
}

/// A vertex whose `oplus` can be evaluated with any [`Real`] scalar, so that edges on it can
/// use forward-mode autodiff. Implemented by `#[derive(Vertex)]` on scalar-generic structs.
///
/// `oplus_lifted` must agree with [`Vertex::oplus`] for `T = f64`.
#[diagnostic::on_unimplemented(
    message = "`{Self}` cannot be differentiated automatically: it does not implement `AutoDiffVertex`",
    label = "not an autodiff vertex",
    note = "derive it with `#[derive(Vertex)]` on a struct generic over its scalar (`struct V<T = f64>`), or give the edge `jacobian = \"numeric\"` or `jacobian = \"analytic\"`"
)]
pub trait AutoDiffVertex: Vertex + Lift {
    /// The estimate itself, seen as its `f64` lift (no copy).
    fn as_lifted(&self) -> &Self::Lifted<f64>;
    /// `x ← x ⊞ δ` with scalar `T`; `delta` has length [`Vertex::DIM`].
    fn oplus_lifted<T: Real>(x: &mut Self::Lifted<T>, delta: &[T]);

    /// `lift(x) ⊞ ε` with `ε_c` the jet whose lane `offset + c` is 1 (`c < K`, `K` =
    /// [`Vertex::DIM`]): the estimate and, in its lanes, the first derivatives of the chart at
    /// `δ = 0`. This is where every autodiff Jacobian starts ([`lift_perturbed`]).
    ///
    /// The default lifts the estimate and runs [`AutoDiffVertex::oplus_lifted`] on jets.
    /// A type may override it with the closed-form first-order expansion of its `⊞` at zero
    /// (for a rotation, `R ⊞ ε = R + R[ε]×`: lanes set from `R`, no jet arithmetic and no
    /// re-normalization, whose derivative at a unit quaternion is zero); the override must
    /// give the same value and lanes as the default, to rounding. The shipped types of
    /// `graphopt-types` do, and their tests compare the two.
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        offset: usize,
    ) -> Self::Lifted<Jet<N, S>> {
        let mut x = self.lift::<Jet<N, S>>();
        let delta: [Jet<N, S>; K] = std::array::from_fn(|c| Jet::variable(0.0, offset + c));
        Self::oplus_lifted(&mut x, &delta);
        x
    }
}

/// [`AutoDiffVertex::lift_seeded`] through the generic default (`lift`, then `oplus_lifted`
/// on seeded jets), whatever the type overrides: the reference that overrides are tested
/// against.
pub fn lift_seeded_default<V: AutoDiffVertex, const N: usize, const K: usize, const S: bool>(
    v: &V,
    offset: usize,
) -> V::Lifted<Jet<N, S>> {
    const { assert!(K == V::DIM, "seed count differs from the vertex dimension") };
    let mut x = v.lift::<Jet<N, S>>();
    let delta: [Jet<N, S>; K] = std::array::from_fn(|c| Jet::variable(0.0, offset + c));
    V::oplus_lifted(&mut x, &delta);
    x
}

/// Lifts `v` to jets with `N` lanes and moves it by the seeded increment whose coordinate `c`
/// is lane `offset + c`, for `c < K`. `K` must equal `V::DIM`.
///
/// Used by `#[derive(Edge)]`-generated `linearize`, which names `N` and `K` as concrete
/// constants.
#[inline(always)]
pub fn lift_perturbed<V: AutoDiffVertex, const N: usize, const K: usize, const S: bool>(
    v: &V,
    offset: usize,
) -> V::Lifted<Jet<N, S>> {
    const { assert!(K == V::DIM, "seed count differs from the vertex dimension") };
    v.lift_seeded::<N, K, S>(offset)
}

/// The error and Jacobian of `f` at `a` by forward-mode autodiff, `f` being an error written
/// over any [`Real`] and called here on jets (`N` = `A::DIM`).
///
/// What a hand-written [`Edge::linearize`](crate::Edge::linearize) calls to use autodiff, and
/// what analytic Jacobians are tested against.
#[inline(always)]
pub fn jacobian1<A: AutoDiffVertex, const E: usize, const N: usize, const S: bool>(
    a: &A,
    f: impl FnOnce(&A::Lifted<Jet<N, S>>) -> SVector<Jet<N, S>, E>,
) -> (SVector<f64, E>, SMatrix<f64, E, N>) {
    let ja = lift_perturbed::<A, N, N, S>(a, 0);
    split_jets(&f(&ja))
}

/// The error and Jacobian of `f` at `(a, b)` by forward-mode autodiff: `a` seeded on lanes
/// `0..DA`, `b` on `DA..N` (`N = DA + DB`), so the columns are grouped by vertex as
/// [`Edge::linearize`](crate::Edge::linearize) returns them.
#[inline(always)]
pub fn jacobian2<
    A: AutoDiffVertex,
    B: AutoDiffVertex,
    const E: usize,
    const DA: usize,
    const DB: usize,
    const N: usize,
    const S: bool,
>(
    a: &A,
    b: &B,
    f: impl FnOnce(&A::Lifted<Jet<N, S>>, &B::Lifted<Jet<N, S>>) -> SVector<Jet<N, S>, E>,
) -> (SVector<f64, E>, SMatrix<f64, E, N>) {
    const {
        assert!(
            DA + DB == N,
            "lane count differs from the sum of the dimensions"
        )
    };
    let ja = lift_perturbed::<A, N, DA, S>(a, 0);
    let jb = lift_perturbed::<B, N, DB, S>(b, DA);
    split_jets(&f(&ja, &jb))
}

/// Splits a vector of jets into its value and its `E × N` Jacobian (row `r` = lanes of `e[r]`).
#[inline(always)]
pub fn split_jets<const E: usize, const N: usize, const S: bool>(
    e: &SVector<Jet<N, S>, E>,
) -> (SVector<f64, E>, SMatrix<f64, E, N>) {
    let value = SVector::<f64, E>::from_fn(|r, _| e[r].re);
    let jac = SMatrix::<f64, E, N>::from_fn(|r, c| e[r].eps()[c]);
    (value, jac)
}

/// An edge with a measurement field (generated by `#[derive(Edge)]` from `#[edge(measurement)]`).
pub trait Measured {
    /// Type of the measurement.
    type Measurement;
    /// The measurement.
    fn measurement(&self) -> &Self::Measurement;
    /// Replaces the measurement.
    fn set_measurement(&mut self, m: Self::Measurement);
}
