//! 2D vertices.

use graphopt_core::Vertex;
use nalgebra::Vector2;

use crate::se2::{normalize_angle, SE2};

/// A 2D pose `(x, y, θ)`.
///
/// Update (g2o's `VertexSE2`): `x ⊞ δ = (x + δx, y + δy, normalize(θ + δθ))`: the translation
/// increment is in the world frame, tangent order `(x, y, θ)`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE2(pub SE2);

impl Vertex for VertexSE2 {
    const DIM: usize = 3;
    fn oplus(&mut self, d: &[f64]) {
        self.0.t.x += d[0];
        self.0.t.y += d[1];
        self.0.theta = normalize_angle(self.0.theta + d[2]);
    }
}

impl VertexSE2 {
    /// The pose `(x, y, θ)`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self(SE2::new(x, y, theta))
    }
}

/// A 2D point landmark. Update: `p ⊞ δ = p + δ`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexPointXY(pub Vector2<f64>);

impl Vertex for VertexPointXY {
    const DIM: usize = 2;
    fn oplus(&mut self, d: &[f64]) {
        self.0.x += d[0];
        self.0.y += d[1];
    }
}

impl VertexPointXY {
    /// The point `(x, y)`.
    pub fn new(x: f64, y: f64) -> Self {
        Self(Vector2::new(x, y))
    }
}
