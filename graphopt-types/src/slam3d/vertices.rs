//! 3D vertices: g2o's `VertexSE3` (quaternion chart, right update) and `VertexPointXYZ`,
//! autodiff-ready (their `⊞` is written once over the scalar).

use graphopt_core::{AutoDiffVertex, Jet, Lift, Real, Vertex};
use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector4};

use crate::manifold::Manifold;
use crate::se3::{quat, quat_coords, quat_normalize, SE3};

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
///
/// Autodiff: lifts to [`SE3<T>`](SE3). The seeded lift is the first-order expansion of the
/// update at `δ = 0`, `t + R δt` and `q ⊗ (δq, 1)`, set lane by lane (no jet arithmetic, no
/// re-normalization: its derivative at a unit quaternion is zero).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexSE3(pub SE3);

/// `T ← T · fromVectorMQT(δ)`, re-normalized, with any scalar.
#[inline(always)]
fn se3_quat_oplus<T: Real>(x: &mut SE3<T>, d: &[T]) {
    let next = x.compose(&SE3::from_vector_mqt(d));
    *x = SE3::new(
        next.translation(),
        quat_normalize(quat_coords(next.rotation())),
    );
}

impl Vertex for VertexSE3 {
    const DIM: usize = 6;
    fn oplus(&mut self, d: &[f64]) {
        se3_quat_oplus(&mut self.0, d);
    }
}

impl Lift for VertexSE3 {
    type Lifted<T: Real> = SE3<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> SE3<T> {
        lift_se3(&self.0)
    }
}

/// `x` with scalar `T`.
#[inline(always)]
pub(crate) fn lift_se3<T: Real>(x: &SE3) -> SE3<T> {
    SE3::new(
        x.translation().map(T::from_f64),
        quat(quat_coords(x.rotation()).map(T::from_f64)),
    )
}

/// A jet with value `re` and lanes `offset..offset + 3` set to `d`.
#[inline(always)]
pub(crate) fn jet3<const N: usize, const S: bool>(
    re: f64,
    offset: usize,
    d: [f64; 3],
) -> Jet<N, S> {
    Jet::seeded(re, offset, d)
}

impl AutoDiffVertex for VertexSE3 {
    #[inline(always)]
    fn as_lifted(&self) -> &SE3 {
        &self.0
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut SE3<T>, delta: &[T]) {
        se3_quat_oplus(x, delta);
    }
    /// `t + R δt`: lane `c` of `tᵢ` is `R[i][c]`; `q ⊗ (δq, 1)` with `q = (v, w)`: lanes of
    /// `v` are `w I + [v]×`, of `w` are `−vᵀ`.
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        o: usize,
    ) -> SE3<Jet<N, S>> {
        let t = self.0.translation();
        let r = self.0.rotation_matrix();
        let q = quat_coords(self.0.rotation());
        let (vx, vy, vz, w) = (q[0], q[1], q[2], q[3]);
        let tj = Vector3::new(
            jet3(t.x, o, [r[(0, 0)], r[(0, 1)], r[(0, 2)]]),
            jet3(t.y, o, [r[(1, 0)], r[(1, 1)], r[(1, 2)]]),
            jet3(t.z, o, [r[(2, 0)], r[(2, 1)], r[(2, 2)]]),
        );
        let o = o + 3;
        let qj = Vector4::new(
            jet3(vx, o, [w, -vz, vy]),
            jet3(vy, o, [vz, w, -vx]),
            jet3(vz, o, [-vy, vx, w]),
            jet3(w, o, [-vx, -vy, -vz]),
        );
        SE3::new(tj, quat(qj))
    }
}

impl Manifold for VertexSE3 {
    type Tangent = [f64; 6];
    fn ominus(&self, base: &Self) -> [f64; 6] {
        base.0.inverse_compose(&self.0).to_vector_mqt().into()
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
/// Update: `p ⊞ δ = p + δ`; `p ⊟ p₀ = p − p₀`. Lifts to `Vector3<T>`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VertexPointXYZ(pub Vector3<f64>);

impl Vertex for VertexPointXYZ {
    const DIM: usize = 3;
    fn oplus(&mut self, d: &[f64]) {
        <Self as AutoDiffVertex>::oplus_lifted(&mut self.0, d);
    }
}

impl Lift for VertexPointXYZ {
    type Lifted<T: Real> = Vector3<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> Vector3<T> {
        self.0.lift::<T>()
    }
}

impl AutoDiffVertex for VertexPointXYZ {
    #[inline(always)]
    fn as_lifted(&self) -> &Vector3<f64> {
        &self.0
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut Vector3<T>, d: &[T]) {
        x.x += d[0];
        x.y += d[1];
        x.z += d[2];
    }
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        o: usize,
    ) -> Vector3<Jet<N, S>> {
        Vector3::new(
            Jet::variable(self.0.x, o),
            Jet::variable(self.0.y, o + 1),
            Jet::variable(self.0.z, o + 2),
        )
    }
}

impl Manifold for VertexPointXYZ {
    type Tangent = [f64; 3];
    fn ominus(&self, base: &Self) -> [f64; 3] {
        (self.0 - base.0).into()
    }
}

impl VertexPointXYZ {
    /// The point `(x, y, z)`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self(Vector3::new(x, y, z))
    }
}
