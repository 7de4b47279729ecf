//! The inverse of `⊞`: `y ⊟ x`, the increment that takes `x` to `y`.
//!
//! The core only needs `⊞` ([`Vertex::oplus`]). `⊟` is what tests, simulators and
//! initialisation code need to compare two estimates in tangent coordinates, so it lives here,
//! next to the types, and every vertex type of this crate implements it with the chart its
//! `oplus` uses: `x ⊞ (y ⊟ x) = y` and `(x ⊞ δ) ⊟ x = δ` for small `δ`.

use std::fmt::Debug;

use graphopt_core::Vertex;

use crate::se2::normalize_angle;
use crate::slam2d::{VertexPointXY, VertexSE2};

/// A vertex type whose `⊞` can be inverted.
pub trait Manifold: Vertex {
    /// A tangent vector: `[f64; DIM]` for every type of this crate (fixed size, on the stack).
    type Tangent: AsRef<[f64]> + Copy + Debug + PartialEq;
    /// `self ⊟ base`: the increment `δ` (of length [`Vertex::DIM`]) with `base ⊞ δ = self`,
    /// in the same tangent order as [`Vertex::oplus`].
    fn ominus(&self, base: &Self) -> Self::Tangent;
}

/// `(x, y, θ) ⊟ (x₀, y₀, θ₀) = (x − x₀, y − y₀, normalize(θ − θ₀))`.
impl Manifold for VertexSE2 {
    type Tangent = [f64; 3];
    fn ominus(&self, base: &Self) -> [f64; 3] {
        let d = self.0.t - base.0.t;
        [d.x, d.y, normalize_angle(self.0.theta - base.0.theta)]
    }
}

/// `p ⊟ p₀ = p − p₀`.
impl Manifold for VertexPointXY {
    type Tangent = [f64; 2];
    fn ominus(&self, base: &Self) -> [f64; 2] {
        (self.0 - base.0).into()
    }
}
