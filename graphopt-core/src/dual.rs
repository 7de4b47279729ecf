//! Forward-mode dual numbers ("jets") with a fixed number of derivative lanes, on the stack.
//!
//! A [`Jet<N>`] is `a + Σᵢ bᵢ εᵢ` with `εᵢ εⱼ = 0`: evaluating a function on jets whose lanes
//! are seeded with the unit vectors gives its value and its gradient in one pass,
//! `f(x + ε) = f(x) + ∇f(x)·ε`. `#[derive(Edge)]` seeds one lane per tangent coordinate of the
//! edge's vertices (`N` = the sum of their dimensions, a compile-time literal in the generated
//! code), so one evaluation of the error yields the whole `E × N` Jacobian.
//!
//! ## Why our own type and not `num-dual`
//!
//! Measured on the SE2 edge error `t2v(Z⁻¹ Xᵢ⁻¹ Xⱼ)` with 6 lanes (release, this machine,
//! 200 000 edges, inside nalgebra `Matrix2`/`Vector2` arithmetic): `Jet<6>` 231 ns/edge,
//! `num_dual::DualSVec64<6>` (0.13.7, the last release on nalgebra 0.34) 337 ns/edge, plain
//! `f64` error 87 ns/edge. `num-dual` stores the derivative as `Option<SVector>` (a branch per
//! operation) and its current release moved to nalgebra 0.35, which would pin two nalgebra
//! versions in the workspace. A plain `[f64; N]` is 1.46× faster and has no dependency.
//!
//! In `benches/jacobians.rs` (5453 `EdgeSE2` of M3500, criterion) linearizing with the
//! derive's autodiff costs 1.30× the hand-written analytic Jacobian (77 vs 59 ns/edge) and
//! central differences 2.40× (141 ns/edge).
//!
//! ## nalgebra
//!
//! `Jet<N>` is a nalgebra `Scalar` with `Zero`, `One` and closed `+ − × ÷` (also against
//! `f64`), so fixed-size matrix arithmetic works: `Matrix2<Jet<6>> * Vector2<Jet<6>>`,
//! `transpose`, `dot`, `cross`, scaling. The elementary functions (`sin`, `cos`, `atan2`,
//! `sqrt`, `exp`, …) come from [`Real`](crate::autodiff::Real), implemented by both `f64` and
//! `Jet<N>`, which is the bound user error functions are written against. `Jet` does not
//! implement simba's `RealField`: that trait requires implementing `SimdValue`'s `unsafe fn`s,
//! and the workspace forbids `unsafe_code`. Decompositions (`try_inverse`, `norm`) are therefore
//! unavailable on jet matrices; write them out (`v.dot(&v).sqrt()`).

use std::fmt;
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

use num_traits::{Num, One, Zero};

/// A dual number with `N` derivative lanes: value [`Jet::re`] and partials [`Jet::eps`].
///
/// Comparisons (`PartialEq`, `PartialOrd`) look at the value only, so code that branches on a
/// jet takes the same path as the `f64` code.
#[derive(Clone, Copy)]
pub struct Jet<const N: usize> {
    /// The value.
    pub re: f64,
    /// The partial derivatives with respect to the `N` seeded inputs.
    pub eps: [f64; N],
}

impl<const N: usize> Jet<N> {
    /// A constant: value `re`, zero derivatives.
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        Self { re, eps: [0.0; N] }
    }

    /// The `i`-th input variable: value `re`, derivative `1` in lane `i`.
    #[inline(always)]
    pub fn variable(re: f64, i: usize) -> Self {
        let mut eps = [0.0; N];
        eps[i] = 1.0;
        Self { re, eps }
    }

    /// `f(self)` given `f(re)` and `f'(re)`: the chain rule on every lane.
    #[inline(always)]
    pub fn chain(self, f: f64, df: f64) -> Self {
        let mut eps = self.eps;
        for e in &mut eps {
            *e *= df;
        }
        Self { re: f, eps }
    }

    /// `f(self, other)` given its value and partials `∂f/∂self`, `∂f/∂other`.
    #[inline(always)]
    pub fn chain2(self, other: Self, f: f64, dfa: f64, dfb: f64) -> Self {
        let mut eps = [0.0; N];
        for i in 0..N {
            eps[i] = dfa * self.eps[i] + dfb * other.eps[i];
        }
        Self { re: f, eps }
    }

    /// Sine.
    #[inline]
    pub fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c)
    }
    /// Cosine.
    #[inline]
    pub fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s)
    }
    /// Sine and cosine, sharing one evaluation.
    #[inline]
    pub fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    /// Tangent.
    #[inline]
    pub fn tan(self) -> Self {
        let t = self.re.tan();
        self.chain(t, 1.0 + t * t)
    }
    /// Arcsine.
    #[inline]
    pub fn asin(self) -> Self {
        self.chain(self.re.asin(), 1.0 / (1.0 - self.re * self.re).sqrt())
    }
    /// Arccosine.
    #[inline]
    pub fn acos(self) -> Self {
        self.chain(self.re.acos(), -1.0 / (1.0 - self.re * self.re).sqrt())
    }
    /// Arctangent.
    #[inline]
    pub fn atan(self) -> Self {
        self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
    }
    /// Four-quadrant arctangent of `self / x` (`self` is `y`).
    #[inline]
    pub fn atan2(self, x: Self) -> Self {
        let d = self.re * self.re + x.re * x.re;
        self.chain2(x, self.re.atan2(x.re), x.re / d, -self.re / d)
    }
    /// Square root.
    #[inline]
    pub fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        self.chain(s, 0.5 / s)
    }
    /// Reciprocal `1 / self`.
    #[inline]
    pub fn recip(self) -> Self {
        let inv = 1.0 / self.re;
        self.chain(inv, -inv * inv)
    }
    /// Cube root.
    #[inline]
    pub fn cbrt(self) -> Self {
        let c = self.re.cbrt();
        self.chain(c, 1.0 / (3.0 * c * c))
    }
    /// Exponential.
    #[inline]
    pub fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    /// Natural logarithm.
    #[inline]
    pub fn ln(self) -> Self {
        self.chain(self.re.ln(), 1.0 / self.re)
    }
    /// Integer power.
    #[inline]
    pub fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Self::constant(1.0);
        }
        self.chain(self.re.powi(n), n as f64 * self.re.powi(n - 1))
    }
    /// Real power with a constant exponent.
    #[inline]
    pub fn powf(self, n: f64) -> Self {
        self.chain(self.re.powf(n), n * self.re.powf(n - 1.0))
    }
    /// Hyperbolic sine.
    #[inline]
    pub fn sinh(self) -> Self {
        self.chain(self.re.sinh(), self.re.cosh())
    }
    /// Hyperbolic cosine.
    #[inline]
    pub fn cosh(self) -> Self {
        self.chain(self.re.cosh(), self.re.sinh())
    }
    /// Hyperbolic tangent.
    #[inline]
    pub fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, 1.0 - t * t)
    }
    /// Absolute value (derivative `sign(re)`, `0` at `0`).
    #[inline]
    pub fn abs(self) -> Self {
        let s = if self.re > 0.0 {
            1.0
        } else if self.re < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.chain(self.re.abs(), s)
    }
    /// `√(self² + other²)`.
    #[inline]
    pub fn hypot(self, other: Self) -> Self {
        let h = self.re.hypot(other.re);
        if h == 0.0 {
            return Self::constant(0.0);
        }
        self.chain2(other, h, self.re / h, other.re / h)
    }
}

impl<const N: usize> Default for Jet<N> {
    fn default() -> Self {
        Self::constant(0.0)
    }
}

impl<const N: usize> From<f64> for Jet<N> {
    fn from(re: f64) -> Self {
        Self::constant(re)
    }
}

impl<const N: usize> PartialEq for Jet<N> {
    fn eq(&self, other: &Self) -> bool {
        self.re == other.re
    }
}

impl<const N: usize> PartialOrd for Jet<N> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<const N: usize> fmt::Debug for Jet<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Jet({:?}, {:?})", self.re, self.eps)
    }
}

impl<const N: usize> fmt::Display for Jet<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.re)?;
        for (i, e) in self.eps.iter().enumerate() {
            if *e != 0.0 {
                write!(f, " {:+}ε{}", e, i)?;
            }
        }
        Ok(())
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.re, -1.0)
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for i in 0..N {
            self.eps[i] += o.eps[i];
        }
        self
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for i in 0..N {
            self.eps[i] -= o.eps[i];
        }
        self
    }
}

impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.chain2(o, self.re * o.re, o.re, self.re)
    }
}

impl<const N: usize> Div for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        self.chain2(o, q, inv, -q * inv)
    }
}

impl<const N: usize> Rem for Jet<N> {
    type Output = Self;
    /// `a % b = a − trunc(a / b)·b`, with the truncation treated as locally constant.
    #[inline]
    fn rem(self, o: Self) -> Self {
        let k = (self.re / o.re).trunc();
        self - o * Self::constant(k)
    }
}

impl<const N: usize> Add<f64> for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}

impl<const N: usize> Sub<f64> for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}

impl<const N: usize> Mul<f64> for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        self.chain(self.re * o, o)
    }
}

impl<const N: usize> Div<f64> for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        self.chain(self.re * inv, inv)
    }
}

impl<const N: usize> Add<Jet<N>> for f64 {
    type Output = Jet<N>;
    #[inline(always)]
    fn add(self, o: Jet<N>) -> Jet<N> {
        o + self
    }
}

impl<const N: usize> Sub<Jet<N>> for f64 {
    type Output = Jet<N>;
    #[inline(always)]
    fn sub(self, o: Jet<N>) -> Jet<N> {
        o.chain(self - o.re, -1.0)
    }
}

impl<const N: usize> Mul<Jet<N>> for f64 {
    type Output = Jet<N>;
    #[inline(always)]
    fn mul(self, o: Jet<N>) -> Jet<N> {
        o * self
    }
}

impl<const N: usize> Div<Jet<N>> for f64 {
    type Output = Jet<N>;
    #[inline(always)]
    fn div(self, o: Jet<N>) -> Jet<N> {
        let inv = 1.0 / o.re;
        let q = self * inv;
        o.chain(q, -q * inv)
    }
}

macro_rules! assign_ops {
    ($($Tr:ident $m:ident $op:tt),*) => {$(
        impl<const N: usize> $Tr for Jet<N> {
            #[inline(always)]
            fn $m(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
        impl<const N: usize> $Tr<f64> for Jet<N> {
            #[inline(always)]
            fn $m(&mut self, o: f64) {
                *self = *self $op Jet::<N>::constant(o);
            }
        }
    )*};
}
assign_ops!(AddAssign add_assign +, SubAssign sub_assign -, MulAssign mul_assign *,
    DivAssign div_assign /, RemAssign rem_assign %);

impl<const N: usize> Zero for Jet<N> {
    #[inline(always)]
    fn zero() -> Self {
        Self::constant(0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.re == 0.0 && self.eps.iter().all(|e| *e == 0.0)
    }
}

impl<const N: usize> One for Jet<N> {
    #[inline(always)]
    fn one() -> Self {
        Self::constant(1.0)
    }
}

impl<const N: usize> Num for Jet<N> {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}

impl<const N: usize> std::iter::Sum for Jet<N> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |a, b| a + b)
    }
}

impl<const N: usize> std::iter::Product for Jet<N> {
    fn product<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |a, b| a * b)
    }
}

#[cfg(test)]
mod tests {
    use super::Jet;
    use nalgebra::{Matrix2, Vector2};

    type J = Jet<2>;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }

    #[test]
    fn derivatives_match_closed_forms() {
        let x = J::variable(0.7, 0);
        let y = J::variable(-1.3, 1);
        let f = (x * y).sin() + x.exp() / y - y.atan2(x) + (x * x + y * y).sqrt();
        let (xr, yr) = (0.7f64, -1.3f64);
        let r = (xr * xr + yr * yr).sqrt();
        let dx = (xr * yr).cos() * yr + xr.exp() / yr + yr / (r * r) + xr / r;
        let dy = (xr * yr).cos() * xr - xr.exp() / (yr * yr) - xr / (r * r) + yr / r;
        close(f.eps[0], dx);
        close(f.eps[1], dy);
        let g = 2.0 - x.powi(3) * 3.0 + x.tan().tanh() + x.hypot(y) + (1.0 / x).ln();
        let dg = -9.0 * xr * xr
            + (1.0 - xr.tan().tanh().powi(2)) * (1.0 + xr.tan().powi(2))
            + xr / xr.hypot(yr)
            - 1.0 / xr;
        close(g.eps[0], dg);
        let h = (x * y).recip();
        close(h.re, 1.0 / (xr * yr));
        close(h.eps[0], -1.0 / (xr * xr * yr));
        close(h.eps[1], -1.0 / (xr * yr * yr));
    }

    #[test]
    fn works_in_nalgebra_arithmetic() {
        let t = J::variable(0.3, 0);
        let (s, c) = t.sin_cos();
        let r = Matrix2::new(c, -s, s, c);
        let p = Vector2::new(J::constant(2.0), J::variable(1.0, 1));
        let q = r.transpose() * (r * p);
        close(q[0].re, 2.0);
        close(q[0].eps[0], 0.0);
        close(q[1].eps[1], 1.0);
        let rp = r * p;
        // d(R p)/dθ = [-s -c; c -s] p
        close(rp[0].eps[0], -0.3f64.sin() * 2.0 - 0.3f64.cos());
        close(rp.dot(&rp).re, 5.0);
    }
}
