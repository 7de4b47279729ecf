//! Forward-mode dual numbers ("jets") with a fixed number of derivative lanes, on the stack.
//!
//! A [`Jet<N, S>`] is `a + Σᵢ bᵢ εᵢ` with `εᵢ εⱼ = 0`: evaluating a function on jets whose lanes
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
//! In `benches/jacobians.rs` (pinned, one thread) the shipped edges' autodiff, on block-sparse
//! jets, costs 0.94-0.99× their hand-written analytic Jacobian for `EdgeSE2` (M3500), 2.0-2.6×
//! for `EdgeSE3` (sphere2500) and 1.4-1.7× for the BAL projection (Ladybug-49); central
//! differences cost 4.4×, 18× and 125× (the README's table).
//!
//! ## nalgebra
//!
//! `Jet<N, S>` is a nalgebra `Scalar` with `Zero`, `One` and closed `+ − × ÷` (also against
//! `f64`), so fixed-size matrix arithmetic works: `Matrix2<Jet<6>> * Vector2<Jet<6>>`,
//! `transpose`, `dot`, `cross`, scaling. The elementary functions (`sin`, `cos`, `atan2`,
//! `sqrt`, `exp`, …) come from [`Real`](crate::autodiff::Real), implemented by both `f64` and
//! `Jet<N, S>`, which is the bound user error functions are written against. `Jet` does not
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
///
/// ## Which lanes can be nonzero
///
/// A block-sparse jet (`S = true`, `Jet<N, true>`) also records which chunks of lanes may be
/// nonzero (single lanes up to `N = 6`, else pairs `2c, 2c + 1`: one SSE register); the others
/// are exactly zero and no operation reads or computes them. A dense jet (`S = false`, the
/// default) counts every lane as nonzero and carries no branches at all. An
/// edge's jets start as its vertices' seeded lifts, each nonzero only on its own vertex's
/// lanes, so that a product of a term of `Xᵢ` by a term of `Xⱼ` costs one product per lane,
/// not two and a sum, and a term of `Xᵢ` alone touches none of `Xⱼ`'s lanes. Inside one
/// inlined error function these masks are compile-time constants: the branches on them fold
/// away, and what remains is the block-sparse arithmetic the edge's structure allows, written
/// once for any `N`. The masks are only ever conservative (a set bit may cover zeros), so the
/// lanes are those of a dense jet; beyond 128 lanes every chunk counts as nonzero. Where the
/// error function is not inlined into the Jacobian's loop, the masks are runtime values and
/// every operation branches on them: that is why the derive's default stays dense and
/// `jacobian = "autodiff-sparse"` opts in (measured in the README).
#[derive(Clone, Copy)]
pub struct Jet<const N: usize, const S: bool = false> {
    /// The value.
    pub re: f64,
    /// The partial derivatives with respect to the `N` seeded inputs (read with
    /// [`Jet::eps`], written with [`Jet::new`], [`Jet::seeded`], [`Jet::set_lane`]).
    eps: [f64; N],
    /// Bit `c` set: the lanes of chunk `c` may be nonzero; clear: they are zero.
    nz: u64,
}

impl<const N: usize, const S: bool> Jet<N, S> {
    /// Lanes per chunk of the nonzero mask: one SSE register, or one lane for jets of up to
    /// six lanes (two 3-dimensional vertices: SE2 poses, points), whose chunks would
    /// straddle the vertices. Finer chunks for larger jets unroll into code too large for
    /// the masks to fold (measured: `EdgeSE3` 1284 instructions with pairs, 6762 with lanes).
    const CHUNK: usize = if N <= 6 { 1 } else { 2 };
    /// Number of chunks; above 64 the mask is not used (every chunk counts as nonzero).
    const CHUNKS: usize = N.div_ceil(Self::CHUNK);
    /// Whether the mask is used: block-sparse jets of at most 128 lanes.
    const MASKED: bool = S && Self::CHUNKS <= 64;
    /// The mask with every chunk set.
    const ALL: u64 = if Self::CHUNKS >= 64 {
        u64::MAX
    } else {
        (1u64 << Self::CHUNKS) - 1
    };

    /// The mask bit of lane `i`.
    #[inline(always)]
    const fn bit(i: usize) -> u64 {
        if Self::MASKED {
            1u64 << (i / Self::CHUNK)
        } else {
            u64::MAX
        }
    }

    /// A constant: value `re`, zero derivatives.
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        Self {
            re,
            eps: [0.0; N],
            nz: 0,
        }
    }

    /// A jet with these partials (every lane counted as possibly nonzero).
    #[inline(always)]
    pub const fn new(re: f64, eps: [f64; N]) -> Self {
        Self {
            re,
            eps,
            nz: Self::ALL,
        }
    }

    /// The `i`-th input variable: value `re`, derivative `1` in lane `i`.
    #[inline(always)]
    pub fn variable(re: f64, i: usize) -> Self {
        let mut j = Self::constant(re);
        j.set_lane(i, 1.0);
        j
    }

    /// Value `re` with lanes `offset..offset + K` set to `lanes`, the others zero: a vertex's
    /// seeded lift, whose mask covers its own lanes only.
    #[inline(always)]
    pub fn seeded<const K: usize>(re: f64, offset: usize, lanes: [f64; K]) -> Self {
        let mut j = Self::constant(re);
        for (k, l) in lanes.into_iter().enumerate() {
            j.set_lane(offset + k, l);
        }
        j
    }

    /// Sets lane `i` to `v` (and marks its chunk as possibly nonzero).
    #[inline(always)]
    pub fn set_lane(&mut self, i: usize, v: f64) {
        self.eps[i] = v;
        self.nz |= Self::bit(i);
    }

    /// The partial derivatives.
    #[inline(always)]
    pub fn eps(&self) -> &[f64; N] {
        &self.eps
    }

    /// `f(self)` given `f(re)` and `f'(re)`: the chain rule on every lane.
    #[inline(always)]
    pub fn chain(self, f: f64, df: f64) -> Self {
        let mut eps = [0.0; N];
        if !Self::MASKED {
            for i in 0..N {
                eps[i] = self.eps[i] * df;
            }
            return Self {
                re: f,
                eps,
                nz: self.nz,
            };
        }
        for c in 0..Self::CHUNKS {
            if self.nz >> c & 1 != 0 {
                for i in c * Self::CHUNK..N.min(c * Self::CHUNK + Self::CHUNK) {
                    eps[i] = self.eps[i] * df;
                }
            }
        }
        Self {
            re: f,
            eps,
            nz: self.nz,
        }
    }

    /// `f(self, other)` given its value and partials `∂f/∂self`, `∂f/∂other`.
    #[inline(always)]
    pub fn chain2(self, other: Self, f: f64, dfa: f64, dfb: f64) -> Self {
        let mut eps = [0.0; N];
        if !Self::MASKED {
            for i in 0..N {
                eps[i] = dfa * self.eps[i] + dfb * other.eps[i];
            }
            return Self {
                re: f,
                eps,
                nz: self.nz | other.nz,
            };
        }
        for c in 0..Self::CHUNKS {
            let (a, b) = (self.nz >> c & 1 != 0, other.nz >> c & 1 != 0);
            let lanes = c * Self::CHUNK..N.min(c * Self::CHUNK + Self::CHUNK);
            if a && b {
                for i in lanes {
                    eps[i] = dfa * self.eps[i] + dfb * other.eps[i];
                }
            } else if a {
                for i in lanes {
                    eps[i] = dfa * self.eps[i];
                }
            } else if b {
                for i in lanes {
                    eps[i] = dfb * other.eps[i];
                }
            }
        }
        Self {
            re: f,
            eps,
            nz: self.nz | other.nz,
        }
    }

    /// Sine.
    #[inline(always)]
    pub fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c)
    }
    /// Cosine.
    #[inline(always)]
    pub fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s)
    }
    /// Sine and cosine, sharing one evaluation.
    #[inline(always)]
    pub fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    /// Tangent.
    #[inline(always)]
    pub fn tan(self) -> Self {
        let t = self.re.tan();
        self.chain(t, 1.0 + t * t)
    }
    /// Arcsine.
    #[inline(always)]
    pub fn asin(self) -> Self {
        self.chain(self.re.asin(), 1.0 / (1.0 - self.re * self.re).sqrt())
    }
    /// Arccosine.
    #[inline(always)]
    pub fn acos(self) -> Self {
        self.chain(self.re.acos(), -1.0 / (1.0 - self.re * self.re).sqrt())
    }
    /// Arctangent.
    #[inline(always)]
    pub fn atan(self) -> Self {
        self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
    }
    /// Four-quadrant arctangent of `self / x` (`self` is `y`).
    #[inline(always)]
    pub fn atan2(self, x: Self) -> Self {
        let d = self.re * self.re + x.re * x.re;
        self.chain2(x, self.re.atan2(x.re), x.re / d, -self.re / d)
    }
    /// Square root.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        self.chain(s, 0.5 / s)
    }
    /// Reciprocal `1 / self`.
    #[inline(always)]
    pub fn recip(self) -> Self {
        let inv = 1.0 / self.re;
        self.chain(inv, -inv * inv)
    }
    /// Cube root.
    #[inline(always)]
    pub fn cbrt(self) -> Self {
        let c = self.re.cbrt();
        self.chain(c, 1.0 / (3.0 * c * c))
    }
    /// Exponential.
    #[inline(always)]
    pub fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    /// Natural logarithm.
    #[inline(always)]
    pub fn ln(self) -> Self {
        self.chain(self.re.ln(), 1.0 / self.re)
    }
    /// Integer power.
    #[inline(always)]
    pub fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Self::constant(1.0);
        }
        self.chain(self.re.powi(n), n as f64 * self.re.powi(n - 1))
    }
    /// Real power with a constant exponent.
    #[inline(always)]
    pub fn powf(self, n: f64) -> Self {
        self.chain(self.re.powf(n), n * self.re.powf(n - 1.0))
    }
    /// Hyperbolic sine.
    #[inline(always)]
    pub fn sinh(self) -> Self {
        self.chain(self.re.sinh(), self.re.cosh())
    }
    /// Hyperbolic cosine.
    #[inline(always)]
    pub fn cosh(self) -> Self {
        self.chain(self.re.cosh(), self.re.sinh())
    }
    /// Hyperbolic tangent.
    #[inline(always)]
    pub fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, 1.0 - t * t)
    }
    /// Absolute value (derivative `sign(re)`, `0` at `0`).
    #[inline(always)]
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
    #[inline(always)]
    pub fn hypot(self, other: Self) -> Self {
        let h = self.re.hypot(other.re);
        if h == 0.0 {
            return Self::constant(0.0);
        }
        self.chain2(other, h, self.re / h, other.re / h)
    }
}

impl<const N: usize, const S: bool> Default for Jet<N, S> {
    fn default() -> Self {
        Self::constant(0.0)
    }
}

impl<const N: usize, const S: bool> From<f64> for Jet<N, S> {
    fn from(re: f64) -> Self {
        Self::constant(re)
    }
}

impl<const N: usize, const S: bool> PartialEq for Jet<N, S> {
    fn eq(&self, other: &Self) -> bool {
        self.re == other.re
    }
}

impl<const N: usize, const S: bool> PartialOrd for Jet<N, S> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<const N: usize, const S: bool> fmt::Debug for Jet<N, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Jet({:?}, {:?})", self.re, self.eps)
    }
}

impl<const N: usize, const S: bool> fmt::Display for Jet<N, S> {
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

impl<const N: usize, const S: bool> Neg for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.re, -1.0)
    }
}

impl<const N: usize, const S: bool> Add for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.chain2(o, self.re + o.re, 1.0, 1.0)
    }
}

impl<const N: usize, const S: bool> Sub for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.chain2(o, self.re - o.re, 1.0, -1.0)
    }
}

impl<const N: usize, const S: bool> Mul for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.chain2(o, self.re * o.re, o.re, self.re)
    }
}

impl<const N: usize, const S: bool> Div for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        self.chain2(o, q, inv, -q * inv)
    }
}

impl<const N: usize, const S: bool> Rem for Jet<N, S> {
    type Output = Self;
    /// `a % b = a − trunc(a / b)·b`, with the truncation treated as locally constant.
    #[inline(always)]
    fn rem(self, o: Self) -> Self {
        let k = (self.re / o.re).trunc();
        self - o * Self::constant(k)
    }
}

impl<const N: usize, const S: bool> Rem<f64> for Jet<N, S> {
    type Output = Self;
    /// `a % b = a − trunc(a / b)·b` for a constant `b`: the derivative passes through.
    #[inline(always)]
    fn rem(mut self, o: f64) -> Self {
        self.re %= o;
        self
    }
}

impl<const N: usize, const S: bool> Add<f64> for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}

impl<const N: usize, const S: bool> Sub<f64> for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}

impl<const N: usize, const S: bool> Mul<f64> for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        self.chain(self.re * o, o)
    }
}

impl<const N: usize, const S: bool> Div<f64> for Jet<N, S> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        self.chain(self.re * inv, inv)
    }
}

impl<const N: usize, const S: bool> Add<Jet<N, S>> for f64 {
    type Output = Jet<N, S>;
    #[inline(always)]
    fn add(self, o: Jet<N, S>) -> Jet<N, S> {
        o + self
    }
}

impl<const N: usize, const S: bool> Sub<Jet<N, S>> for f64 {
    type Output = Jet<N, S>;
    #[inline(always)]
    fn sub(self, o: Jet<N, S>) -> Jet<N, S> {
        o.chain(self - o.re, -1.0)
    }
}

impl<const N: usize, const S: bool> Mul<Jet<N, S>> for f64 {
    type Output = Jet<N, S>;
    #[inline(always)]
    fn mul(self, o: Jet<N, S>) -> Jet<N, S> {
        o * self
    }
}

impl<const N: usize, const S: bool> Div<Jet<N, S>> for f64 {
    type Output = Jet<N, S>;
    #[inline(always)]
    fn div(self, o: Jet<N, S>) -> Jet<N, S> {
        let inv = 1.0 / o.re;
        let q = self * inv;
        o.chain(q, -q * inv)
    }
}

macro_rules! assign_ops {
    ($($Tr:ident $m:ident $op:tt),*) => {$(
        impl<const N: usize, const S: bool> $Tr for Jet<N, S> {
            #[inline(always)]
            fn $m(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
        impl<const N: usize, const S: bool> $Tr<f64> for Jet<N, S> {
            #[inline(always)]
            fn $m(&mut self, o: f64) {
                *self = *self $op o;
            }
        }
    )*};
}
assign_ops!(AddAssign add_assign +, SubAssign sub_assign -, MulAssign mul_assign *,
    DivAssign div_assign /, RemAssign rem_assign %);

impl<const N: usize, const S: bool> Zero for Jet<N, S> {
    #[inline(always)]
    fn zero() -> Self {
        Self::constant(0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.re == 0.0 && (self.nz == 0 || self.eps.iter().all(|e| *e == 0.0))
    }
}

impl<const N: usize, const S: bool> One for Jet<N, S> {
    #[inline(always)]
    fn one() -> Self {
        Self::constant(1.0)
    }
}

impl<const N: usize, const S: bool> Num for Jet<N, S> {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}

impl<const N: usize, const S: bool> std::iter::Sum for Jet<N, S> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |a, b| a + b)
    }
}

impl<const N: usize, const S: bool> std::iter::Product for Jet<N, S> {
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

    /// An expression over lifts seeded on disjoint lanes (as an edge's vertices are), on
    /// block-sparse and on dense jets: the same value and lanes (the skipped terms are exact
    /// zeros), for lane counts with one-lane chunks (6), pairs (12, 13: an odd tail) and the
    /// unmasked fallback (140).
    fn sparse_agrees_with_dense<const N: usize>() {
        fn eval<const N: usize, const S: bool>() -> Jet<N, S> {
            let a = Jet::<N, S>::seeded(0.7, 0, [1.0, -0.5, 0.25]);
            let b = Jet::<N, S>::seeded(-1.3, N - 3, [0.5, 2.0, -1.0]);
            let c = Jet::<N, S>::variable(0.4, N / 2);
            let k = Jet::<N, S>::constant(2.5);
            let mut x = (a * b - c / (b * b + 1.0)) * k + a.sin() * c.exp() - (a - b).atan2(c);
            x += 3.0;
            x -= k * a;
            x *= b.hypot(c);
            -(x % 1.5) + (c * c).sqrt() * 2.0 - 1.0 / (a * a + c * c)
        }
        let (s, d) = (eval::<N, true>(), eval::<N, false>());
        assert_eq!(s.re, d.re);
        for i in 0..N {
            assert!(
                (s.eps()[i] - d.eps()[i]).abs() <= 1e-15 * (1.0 + d.eps()[i].abs()),
                "N = {N}, lane {i}: {} vs {}",
                s.eps()[i],
                d.eps()[i]
            );
        }
        assert!(d.eps().iter().any(|e| *e != 0.0));
    }

    #[test]
    fn block_sparse_jets_agree_with_dense_ones() {
        sparse_agrees_with_dense::<6>();
        sparse_agrees_with_dense::<12>();
        sparse_agrees_with_dense::<13>();
        sparse_agrees_with_dense::<140>();
    }

    /// Lanes outside a jet's mask are zero, and the mask never loses a nonzero lane.
    #[test]
    fn masks_cover_every_nonzero_lane() {
        let a = Jet::<12, true>::seeded(0.5, 0, [1.0, 2.0, 3.0]);
        let b = Jet::<12, true>::seeded(2.0, 9, [1.0, 2.0, 3.0]);
        assert_eq!(a.nz, 0b11);
        assert_eq!(b.nz, 0b11_0000);
        let p = a * b;
        assert_eq!(p.nz, 0b11_0011);
        assert_eq!(&p.eps()[3..9], &[0.0; 6]);
        assert_eq!(p.eps()[0], 2.0);
        assert_eq!(p.eps()[11], 1.5);
        assert_eq!((a * 2.0).nz, a.nz);
        assert_eq!(Jet::<12, true>::constant(1.0).nz, 0);
        let mut j = Jet::<12, true>::constant(1.0);
        j.set_lane(7, 4.0);
        assert_eq!(j.nz, 0b1000);
    }
}
