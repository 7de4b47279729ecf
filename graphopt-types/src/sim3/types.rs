//! g2o's `VertexSim3Expmap` and `EdgeSim3`: one vertex generic over the scalar, one edge whose
//! error is written once and differentiated by `#[derive(Edge)]`.

use graphopt_core::nalgebra::{SMatrix, SVector};
use graphopt_core::{Lift, Real, VertexId};

use super::group::Sim3;
use crate::manifold::Manifold;

/// A similarity transform with the exponential chart, g2o's `VertexSim3Expmap` (tag
/// `VERTEX_SIM3:EXPMAP`), as ORB-SLAM's loop closing uses it for keyframe poses.
///
/// The estimate is the world-to-camera similarity `Sᵢ𝓌`. Update (left, g2o's `oplusImpl`):
/// `S ⊞ ξ = exp(ξ) · S`, `ξ = [ω; υ; σ]` ([`Sim3::exp`]); with [`fix_scale`](Self::fix_scale)
/// the scale increment `σ` is ignored (stereo and RGB-D cameras observe the scale). The
/// quaternion is re-normalized after every update. `⊟`: `S ⊟ S₀ = log(S · S₀⁻¹)`.
///
/// The focal lengths and principal point of the first camera (g2o's `_focal_length1`,
/// `_principle_point1`) are carried for the file format only: no edge here uses them.
#[derive(Clone, Copy, Debug, graphopt_derive::Vertex)]
#[vertex(dim = 7, oplus = sim3_oplus)]
pub struct VertexSim3Expmap<T = f64> {
    /// The world-to-camera similarity.
    pub estimate: Sim3<T>,
    /// Ignore the scale increment (g2o's `_fix_scale`).
    pub fix_scale: bool,
    /// `(fx, fy)` of the camera, as in the file (g2o's default `(1, 1)`).
    pub focal_length: [f64; 2],
    /// `(cx, cy)` of the camera, as in the file (g2o's default `(0, 0)`).
    pub principal_point: [f64; 2],
}

/// `S ← exp(ξ) S`, the quaternion re-normalized (for any scalar: the derive lifts it to jets).
fn sim3_oplus<T: Real>(v: &mut VertexSim3Expmap<T>, d: &[T]) {
    let mut xi = SVector::<T, 7>::from_column_slice(d);
    if v.fix_scale {
        xi[6] = T::zero();
    }
    v.estimate = Sim3::exp(&xi).compose(&v.estimate).normalized();
}

impl PartialEq for VertexSim3Expmap {
    fn eq(&self, other: &Self) -> bool {
        self.estimate == other.estimate
            && self.fix_scale == other.fix_scale
            && self.focal_length == other.focal_length
            && self.principal_point == other.principal_point
    }
}

impl Default for VertexSim3Expmap {
    fn default() -> Self {
        Self::new(Sim3::identity())
    }
}

impl VertexSim3Expmap {
    /// A vertex at `estimate` (world-to-camera), free scale, g2o's default intrinsics.
    pub fn new(estimate: Sim3) -> Self {
        Self {
            estimate,
            fix_scale: false,
            focal_length: [1.0, 1.0],
            principal_point: [0.0, 0.0],
        }
    }
}

impl Manifold for VertexSim3Expmap {
    type Tangent = [f64; 7];
    fn ominus(&self, base: &Self) -> [f64; 7] {
        self.estimate.compose(&base.estimate.inverse()).log().into()
    }
}

/// The relative similarity between two poses, g2o's `EdgeSim3` (tag `EDGE_SIM3:EXPMAP`).
///
/// The measurement `Sⱼᵢ` predicts `Sⱼ ≈ Sⱼᵢ Sᵢ` (it maps camera-`i` coordinates to camera-`j`
/// coordinates). Error, as g2o's `computeError`: `e = log(Sⱼᵢ · Sᵢ · Sⱼ⁻¹)`, ordered
/// `[ω; υ; σ]`. The Jacobian is forward-mode autodiff of that one function (g2o computes it
/// by central differences unless built with `G2O_SIM3_JACOBIAN`, whose formula is exact only
/// at `e = 0`).
#[derive(Clone, Debug, PartialEq, graphopt_derive::Edge)]
#[edge(vertices(VertexSim3Expmap, VertexSim3Expmap), dim = 7, error = Self::residual)]
pub struct EdgeSim3 {
    /// The two poses `(i, j)`.
    #[edge(ids)]
    pub ids: (VertexId<VertexSim3Expmap>, VertexId<VertexSim3Expmap>),
    /// The measurement `Sⱼᵢ ≈ Sⱼ Sᵢ⁻¹`.
    #[edge(measurement)]
    pub measurement: Sim3,
    /// Information matrix, tangent order `[ω; υ; σ]`.
    #[edge(information)]
    pub information: SMatrix<f64, 7, 7>,
}

impl EdgeSim3 {
    /// A relative-similarity edge with measurement `Sⱼᵢ ≈ Sⱼ Sᵢ⁻¹`.
    pub fn new(
        i: VertexId<VertexSim3Expmap>,
        j: VertexId<VertexSim3Expmap>,
        measurement: Sim3,
        information: SMatrix<f64, 7, 7>,
    ) -> Self {
        Self {
            ids: (i, j),
            measurement,
            information,
        }
    }

    /// `log(Sⱼᵢ · Sᵢ · Sⱼ⁻¹)`, for any scalar.
    fn residual<T: Real>(&self, a: &VertexSim3Expmap<T>, b: &VertexSim3Expmap<T>) -> SVector<T, 7> {
        self.measurement
            .lift::<T>()
            .compose(&a.estimate)
            .compose(&b.estimate.inverse())
            .log()
    }
}
