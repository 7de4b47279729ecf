//! 3D vertices: g2o's `VertexSE3` (quaternion chart, right update) and `VertexPointXYZ`.

use graphopt_core::Vertex;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::manifold::Manifold;
use crate::se3::SE3;

/// A 3D pose, g2o's `VertexSE3` (tag `VERTEX_SE3:QUAT`).
///
/// Update (right, in the body frame): `T ⊞ δ = T · Δ(δ)` with `δ = (tx, ty, tz, qx, qy, qz)`
/// and `Δ(δ)` = g2o's `fromVectorMQT`: translation `(tx, ty, tz)`, rotation the unit
/// quaternion `(√(1 − ‖q‖²), qx, qy, qz)` ([`SE3::from_vector_mqt`]). To first order the
/// rotation increment is `I + 2[q]×`: the rotational tangent coordinates are half-angles.
/// The rotation is re-normalized after every update (g2o re-orthogonalizes every 1000
/// updates; normalizing a quaternion costs a few flops, so it is done each time).
///
/// `⊟`: `T ⊟ T₀ = toVectorMQT(T₀⁻¹ T)` (quaternion sign with `qw ≥ 0`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE3(pub SE3);

impl Vertex for VertexSE3 {
    const DIM: usize = 6;
    fn oplus(&mut self, d: &[f64]) {
        let inc = SE3::from_vector_mqt(d);
        let mut next = self.0 .0 * inc.0;
        next.rotation = UnitQuaternion::new_normalize(next.rotation.into_inner());
        self.0 = SE3(next);
    }
}

impl Manifold for VertexSE3 {
    fn ominus(&self, base: &Self) -> Vec<f64> {
        base.0
            .inverse()
            .compose(&self.0)
            .to_vector_mqt()
            .as_slice()
            .to_vec()
    }
}

impl VertexSE3 {
    /// The pose with this translation and rotation.
    pub fn new(translation: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self(SE3::new(translation, rotation))
    }
    /// The pose as an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        self.0 .0
    }
}

impl From<Isometry3<f64>> for VertexSE3 {
    fn from(iso: Isometry3<f64>) -> Self {
        Self(SE3(iso))
    }
}

impl From<VertexSE3> for Isometry3<f64> {
    fn from(v: VertexSE3) -> Self {
        v.0 .0
    }
}

/// A 3D point landmark, g2o's `VertexPointXYZ` (tag `VERTEX_TRACKXYZ`).
/// Update: `p ⊞ δ = p + δ`; `p ⊟ p₀ = p − p₀`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexPointXYZ(pub Vector3<f64>);

impl Vertex for VertexPointXYZ {
    const DIM: usize = 3;
    fn oplus(&mut self, d: &[f64]) {
        self.0.x += d[0];
        self.0.y += d[1];
        self.0.z += d[2];
    }
}

impl Manifold for VertexPointXYZ {
    fn ominus(&self, base: &Self) -> Vec<f64> {
        (self.0 - base.0).as_slice().to_vec()
    }
}

impl VertexPointXYZ {
    /// The point `(x, y, z)`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self(Vector3::new(x, y, z))
    }
}
