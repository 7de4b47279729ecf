//! The camera model of the BAL ("Bundle Adjustment in the Large") datasets.
//!
//! A camera has 9 parameters, in the file's order: the Rodrigues rotation vector `r` (3), the
//! translation `t` (3), the focal length `f`, and the radial distortion `k₁`, `k₂`. A world
//! point `X` maps to
//!
//! ```text
//! P = R(r) X + t,   p = −(Px, Py) / Pz,   ρ = 1 + k₁‖p‖² + k₂‖p‖⁴,   π = f ρ p,
//! ```
//!
//! with `R(r) = Exp(r)` (angle `‖r‖` about `r/‖r‖`). The camera looks down its −z axis: a
//! point is in front of it when `Pz < 0`.

use graphopt_core::autodiff::jacobian2;
use graphopt_core::{AutoDiffVertex, Edge, Jet, Lift, Real, Vertex, VertexId};
use nalgebra::{ArrayStorage, Matrix2, Matrix2x3, Matrix3, SMatrix, Vector2, Vector3};

use crate::manifold::Manifold;
use crate::se3::{quat_conj, quat_mul, skew, so3_exp, so3_left_jacobian_inv, so3_log, SMALL_ANGLE};
use crate::slam3d::VertexPointXYZ;

/// The rotation matrix `Exp(r) = I + (sin θ/θ)[r]× + ((1 − cos θ)/θ²)[r]×²`, `θ = ‖r‖`
/// (Rodrigues' formula; Taylor series in `θ²` below `θ = 10⁻²`), with any scalar.
pub fn rodrigues<T: Real>(r: &Vector3<T>) -> Matrix3<T> {
    let theta2 = r.dot(r);
    let (a, b) = if theta2.value() < SMALL_ANGLE * SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            T::one() - theta2 / 6.0 + t4 / 120.0,
            T::from_f64(0.5) - theta2 / 24.0 + t4 / 720.0,
        )
    } else {
        let theta = theta2.sqrt();
        let (s, c) = theta.sin_cos();
        (s / theta, (T::one() - c) / theta2)
    };
    let w = skew(r);
    Matrix3::identity() + w * a + w * w * b
}

/// A BAL camera (see the module docs) with scalar `T` (`f64` unless said otherwise), with its
/// rotation matrix cached.
///
/// Tangent (9, in the parameter order): `δ = [δω (3), δt (3), δf, δk₁, δk₂]`. Update:
/// **left-multiplicative on the rotation**, `R ← Exp(δω) · R` (the stored Rodrigues vector
/// becomes `Log(Exp(δω) Exp(r))`, of norm at most π), additive on `t`, `f`, `k₁`, `k₂`.
/// The left update makes `∂P/∂δω = −[R X]×` exact and cheap, with no derivative through the
/// Rodrigues formula, and never meets its singularity at `‖r‖ = 2π`. Ceres' BAL example adds
/// `δ` to `r` instead; both have the same minimizers.
///
/// `⊟`: `[Log(R R₀ᵀ), t − t₀, f − f₀, k₁ − k₁₀, k₂ − k₂₀]`.
///
/// Autodiff: lifts to `VertexBalCamera<T>`; the seeded lift sets `R + [ε]× R`,
/// `r + J_l(r)⁻¹ ε` (`J_l` the left Jacobian of SO(3)) and the additive parameters lane by
/// lane. `J_l(r)⁻¹` is cached with the rotation matrix, on every update: a camera is seen by
/// hundreds of points (650 per camera in Ladybug-49), and computing it in every edge's seeded
/// lift (a `tan`, a square root and two 3×3 products) cost more than a tenth of a BAL
/// linearization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexBalCamera<T = f64> {
    r: Vector3<T>,
    t: Vector3<T>,
    f: T,
    k1: T,
    k2: T,
    rot: Matrix3<T>,
    /// `J_l(r)⁻¹` at the value of `r` (`f64` whatever `T`: only the seeded lift reads it).
    jl_inv: Matrix3<f64>,
}

/// `J_l(r)⁻¹` at the value of `r`.
#[inline(always)]
fn jl_inv_of<T: Real>(r: &Vector3<T>) -> Matrix3<f64> {
    so3_left_jacobian_inv(&r.map(Real::value))
}

impl Default for VertexBalCamera {
    /// The identity pose, unit focal length, no distortion.
    fn default() -> Self {
        Self::new(Vector3::zeros(), Vector3::zeros(), 1.0, 0.0, 0.0)
    }
}

impl VertexBalCamera {
    /// A camera from its 9 parameters in BAL order `r[3] t[3] f k1 k2`.
    pub fn from_params(p: &[f64; 9]) -> Self {
        Self::new(
            Vector3::new(p[0], p[1], p[2]),
            Vector3::new(p[3], p[4], p[5]),
            p[6],
            p[7],
            p[8],
        )
    }
}

impl<T: Real> VertexBalCamera<T> {
    /// A camera with Rodrigues rotation `r`, translation `t`, focal length `f` and radial
    /// distortion `k1`, `k2`.
    pub fn new(r: Vector3<T>, t: Vector3<T>, f: T, k1: T, k2: T) -> Self {
        Self {
            r,
            t,
            f,
            k1,
            k2,
            rot: rodrigues(&r),
            jl_inv: jl_inv_of(&r),
        }
    }

    /// The 9 parameters in BAL order `r[3] t[3] f k1 k2`.
    pub fn params(&self) -> [T; 9] {
        [
            self.r.x, self.r.y, self.r.z, self.t.x, self.t.y, self.t.z, self.f, self.k1, self.k2,
        ]
    }

    /// The Rodrigues rotation vector `r`.
    pub fn rotation_vector(&self) -> Vector3<T> {
        self.r
    }

    /// The rotation matrix `R(r)`.
    pub fn rotation_matrix(&self) -> &Matrix3<T> {
        &self.rot
    }

    /// The translation `t`.
    pub fn translation(&self) -> Vector3<T> {
        self.t
    }

    /// The focal length `f`.
    pub fn focal_length(&self) -> T {
        self.f
    }

    /// The radial distortion coefficients `(k₁, k₂)`.
    pub fn distortion(&self) -> (T, T) {
        (self.k1, self.k2)
    }

    /// The camera centre in world coordinates, `−Rᵀ t`.
    pub fn center(&self) -> Vector3<T> {
        -(self.rot.transpose() * self.t)
    }

    /// The point in camera coordinates, `P = R X + t` (in front of the camera iff `Pz < 0`).
    /// Written out: nalgebra's generic product would multiply jets by `1` as jets, and on
    /// `Jet<12>` a `from_fn` over the rows (or a closure per row) is not inlined, which keeps the
    /// lifted camera in memory: written out, a BAL autodiff linearization takes 582 instructions
    /// instead of 1294 (callgrind, Ladybug-49).
    #[inline(always)]
    pub fn to_camera(&self, x: &Vector3<T>) -> Vector3<T> {
        let (r, t) = (&self.rot, &self.t);
        Vector3::new(
            r[(0, 0)] * x.x + r[(0, 1)] * x.y + r[(0, 2)] * x.z + t.x,
            r[(1, 0)] * x.x + r[(1, 1)] * x.y + r[(1, 2)] * x.z + t.y,
            r[(2, 0)] * x.x + r[(2, 1)] * x.y + r[(2, 2)] * x.z + t.z,
        )
    }

    /// The predicted pixel `f ρ(p) p` of a world point.
    #[inline(always)]
    pub fn project(&self, x: &Vector3<T>) -> Vector2<T> {
        let pc = self.to_camera(x);
        // Constants enter as `f64` (`+ 1.0`, `* -1.0`): a constant jet would add zero lanes.
        let iz = (pc.z * -1.0).recip();
        let (px, py) = (pc.x * iz, pc.y * iz);
        let r2 = px * px + py * py;
        let frho = self.f * (r2 * (self.k1 + self.k2 * r2) + 1.0);
        Vector2::new(frho * px, frho * py)
    }
}

/// `R ← Exp(δω) R`, the rest additive, with any scalar.
#[inline(always)]
fn bal_oplus<T: Real>(c: &mut VertexBalCamera<T>, d: &[T]) {
    let dw = Vector3::new(d[0], d[1], d[2]);
    c.r = so3_log(&quat_mul(&so3_exp(&dw), &so3_exp(&c.r)));
    c.rot = rodrigues(&c.r);
    c.jl_inv = jl_inv_of(&c.r);
    c.t += Vector3::new(d[3], d[4], d[5]);
    c.f += d[6];
    c.k1 += d[7];
    c.k2 += d[8];
}

impl Vertex for VertexBalCamera {
    const DIM: usize = 9;
    fn oplus(&mut self, d: &[f64]) {
        bal_oplus(self, d);
    }
}

impl Lift for VertexBalCamera {
    type Lifted<T: Real> = VertexBalCamera<T>;
    #[inline(always)]
    fn lift<T: Real>(&self) -> VertexBalCamera<T> {
        VertexBalCamera {
            r: self.r.lift(),
            t: self.t.lift(),
            f: T::from_f64(self.f),
            k1: T::from_f64(self.k1),
            k2: T::from_f64(self.k2),
            rot: self.rot.lift(),
            jl_inv: self.jl_inv,
        }
    }
}

impl AutoDiffVertex for VertexBalCamera {
    #[inline(always)]
    fn as_lifted(&self) -> &VertexBalCamera {
        self
    }
    #[inline(always)]
    fn oplus_lifted<T: Real>(x: &mut VertexBalCamera<T>, delta: &[T]) {
        bal_oplus(x, delta);
    }
    #[inline(always)]
    fn lift_seeded<const N: usize, const K: usize, const S: bool>(
        &self,
        o: usize,
    ) -> VertexBalCamera<Jet<N, S>> {
        let jet = |re: f64, lanes: [f64; 3]| Jet::<N, S>::seeded(re, o, lanes);
        let rr = &self.rot;
        let rot = Matrix3::from_fn(|i, j| match i {
            0 => jet(rr[(0, j)], [0.0, rr[(2, j)], -rr[(1, j)]]),
            1 => jet(rr[(1, j)], [-rr[(2, j)], 0.0, rr[(0, j)]]),
            _ => jet(rr[(2, j)], [rr[(1, j)], -rr[(0, j)], 0.0]),
        });
        let ji = &self.jl_inv;
        let r = Vector3::from_fn(|i, _| jet(self.r[i], [ji[(i, 0)], ji[(i, 1)], ji[(i, 2)]]));
        VertexBalCamera {
            r,
            t: Vector3::from_fn(|i, _| Jet::variable(self.t[i], o + 3 + i)),
            f: Jet::variable(self.f, o + 6),
            k1: Jet::variable(self.k1, o + 7),
            k2: Jet::variable(self.k2, o + 8),
            rot,
            jl_inv: self.jl_inv,
        }
    }
}

impl Manifold for VertexBalCamera {
    type Tangent = [f64; 9];
    fn ominus(&self, base: &Self) -> [f64; 9] {
        let dq = quat_mul(&so3_exp(&self.r), &quat_conj(&so3_exp(&base.r)));
        let dw = so3_log(&dq);
        let dt = self.t - base.t;
        [
            dw.x,
            dw.y,
            dw.z,
            dt.x,
            dt.y,
            dt.z,
            self.f - base.f,
            self.k1 - base.k1,
            self.k2 - base.k2,
        ]
    }
}

/// The 2×2 identity: the information of every BAL observation.
const UNIT_INFORMATION: Matrix2<f64> =
    SMatrix::from_array_storage(ArrayStorage([[1.0, 0.0], [0.0, 1.0]]));

/// One BAL observation: the pixel `z` at which camera `c` sees point `X`.
///
/// Error `e = f ρ(p) p − z` (predicted minus observed, as BAL and Ceres), information `I₂`,
/// so `chi2 = Σ ‖e‖²`. Vertices `(camera, point)`; Jacobian columns
/// `[δω, δt, δf, δk₁, δk₂ | δX]` (2 × 12), analytic:
///
/// ```text
/// ∂π/∂p = f (ρ I + 2(k₁ + 2k₂‖p‖²) p pᵀ),   ∂p/∂P = (1/Pz) [[−1, 0, −px], [0, −1, −py]],
/// M = ∂π/∂P,   ∂e/∂δω = −M [R X]×,   ∂e/∂δt = M,   ∂e/∂X = M R,
/// ∂e/∂f = ρ p,   ∂e/∂k₁ = f ‖p‖² p,   ∂e/∂k₂ = f ‖p‖⁴ p.
/// ```
///
/// A point behind the camera (`Pz ≥ 0`) is projected all the same (as BAL's reference chi2);
/// at `Pz = 0` the error is not finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeBalProjection {
    /// The camera and the point.
    pub ids: (VertexId<VertexBalCamera>, VertexId<VertexPointXYZ>),
    /// The observed pixel `z`.
    pub measurement: Vector2<f64>,
}

impl EdgeBalProjection {
    /// The observation of point `point` by camera `camera` at pixel `measurement`.
    pub fn new(
        camera: VertexId<VertexBalCamera>,
        point: VertexId<VertexPointXYZ>,
        measurement: Vector2<f64>,
    ) -> Self {
        Self {
            ids: (camera, point),
            measurement,
        }
    }

    /// The error `f ρ(p) p − z` with any scalar.
    #[inline(always)]
    pub fn residual<T: Real>(&self, c: &VertexBalCamera<T>, x: &Vector3<T>) -> Vector2<T> {
        let uv = c.project(x);
        Vector2::new(uv.x - self.measurement.x, uv.y - self.measurement.y)
    }

    /// The error and its Jacobian by forward-mode autodiff of [`EdgeBalProjection::residual`].
    #[inline]
    pub fn linearize_autodiff(
        &self,
        (c, x): (&VertexBalCamera, &VertexPointXYZ),
    ) -> (Vector2<f64>, SMatrix<f64, 2, 12>) {
        jacobian2::<_, _, 2, 9, 3, 12, true>(
            c,
            x,
            #[inline(always)]
            |c, x| self.residual(c, x),
        )
    }
}

impl Edge<2, 12> for EdgeBalProjection {
    type Vertices = (VertexBalCamera, VertexPointXYZ);
    fn vertices(&self) -> (VertexId<VertexBalCamera>, VertexId<VertexPointXYZ>) {
        self.ids
    }
    fn information(&self) -> &Matrix2<f64> {
        &UNIT_INFORMATION
    }
    fn error(&self, (c, x): (&VertexBalCamera, &VertexPointXYZ)) -> Vector2<f64> {
        self.residual(c, x.as_lifted())
    }
    fn linearize(
        &self,
        (c, x): (&VertexBalCamera, &VertexPointXYZ),
    ) -> (Vector2<f64>, SMatrix<f64, 2, 12>) {
        let rx = c.rot * x.0;
        let pc = rx + c.t;
        let iz = 1.0 / pc.z;
        let px = -pc.x * iz;
        let py = -pc.y * iz;
        let r2 = px * px + py * py;
        let rho = 1.0 + r2 * (c.k1 + c.k2 * r2);
        let frho = c.f * rho;
        let e = Vector2::new(frho * px, frho * py) - self.measurement;

        // ∂π/∂p = f ρ I + g p pᵀ
        let g = 2.0 * c.f * (c.k1 + 2.0 * c.k2 * r2);
        let a00 = frho + g * px * px;
        let a01 = g * px * py;
        let a11 = frho + g * py * py;
        // M = ∂π/∂p · ∂p/∂P
        let m = Matrix2x3::new(
            -a00 * iz,
            -a01 * iz,
            -(a00 * px + a01 * py) * iz,
            -a01 * iz,
            -a11 * iz,
            -(a01 * px + a11 * py) * iz,
        );
        let mut jac = SMatrix::<f64, 2, 12>::zeros();
        jac.fixed_view_mut::<2, 3>(0, 0)
            .copy_from(&(m * (-skew(&rx))));
        jac.fixed_view_mut::<2, 3>(0, 3).copy_from(&m);
        jac[(0, 6)] = rho * px;
        jac[(1, 6)] = rho * py;
        jac[(0, 7)] = c.f * r2 * px;
        jac[(1, 7)] = c.f * r2 * py;
        jac[(0, 8)] = c.f * r2 * r2 * px;
        jac[(1, 8)] = c.f * r2 * r2 * py;
        jac.fixed_view_mut::<2, 3>(0, 9).copy_from(&(m * c.rot));
        (e, jac)
    }
}
