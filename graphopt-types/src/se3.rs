//! SE(3): rigid motions of space, with the exponential map and g2o's quaternion charts,
//! generic over the scalar.
//!
//! A transform is `T = (R, t)`, acting as `T p = R p + t`; composition
//! `T₁T₂ = (R₁R₂, t₁ + R₁t₂)`; inverse `T⁻¹ = (Rᵀ, −Rᵀt)`. [`SE3<T>`] wraps
//! [`nalgebra::Isometry3<T>`] (rotation as a unit quaternion) and converts to and from it freely.
//!
//! ## One geometry for values and derivatives
//!
//! Everything here is written once over [`Real`]: `SE3` (= `SE3<f64>`) for estimates and
//! measurements, `SE3<Jet<N>>` inside autodiff, so the error of an edge runs unchanged on both.
//! nalgebra's own `Isometry3`/`UnitQuaternion` operations need `T: RealField`, which the jets
//! do not implement (it needs simba's `SimdValue`, whose lane accessors are `unsafe fn`, and
//! some sixty more functions), and which could not mix an `f64` constant into a jet product
//! anyway. So the quaternion arithmetic ([`quat_mul`], [`quat_rotate`], …) is written out here
//! on the quaternion's coordinates `(x, y, z, w)`, with mixed variants for constant operands
//! ([`SE3::compose_lifted`], [`SE3::compose_const`], [`SE3::transform_lifted`]): a
//! `Jet × f64` product costs `N` multiplications, a `Jet × Jet` one `2N`. nalgebra's types
//! stay the storage (`SE3.0` is an `Isometry3`), so `f64` users keep all of nalgebra.
//!
//! ## Tangent space (the exponential chart)
//!
//! Tangent vectors are ordered `ξ = [ω; υ]`, rotation then translation, as g2o's `SE3Quat`:
//!
//! ```text
//! exp([ω; υ]) = (Exp(ω), V(ω) υ),   V(ω) = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×²,
//! log(R, t)   = [ω; V(ω)⁻¹ t],      ω = Log(R), θ = ‖ω‖ ∈ [0, π].
//! ```
//!
//! Every coefficient switches to its Taylor series below `θ = 10⁻²`, so `exp` and `log` are
//! accurate to rounding at and near the identity; the series are written in `θ²` only, so no
//! `√0` (whose derivative is infinite) is taken on a jet at the identity. `V(ω)` is also the
//! left Jacobian of SO(3). The left Jacobian of SE(3) is `𝒥(ξ) = [[J(ω), 0], [Q(ω, υ), J(ω)]]`
//! (Barfoot's `Q`, in this component order); [`left_jacobian_inv`] gives `𝒥⁻¹`, used by exact
//! Jacobians of log-based errors: `log(exp(η) T) ≈ log(T) + 𝒥⁻¹(log T) η`. The adjoint, with
//! `T exp(ξ) T⁻¹ = exp(Ad_T ξ)`, is `Ad_T = [[R, 0], [[t]× R, R]]`.
//!
//! ## Minimal quaternion chart (g2o's `VertexSE3`)
//!
//! g2o's `internal::fromVectorMQT` maps `(tx, ty, tz, qx, qy, qz)` to the transform with that
//! translation and the unit quaternion `(qw, qx, qy, qz)`, `qw = √(1 − ‖q‖²)` (the identity
//! rotation when `‖q‖ > 1`); `toVectorMQT` is its inverse, choosing the quaternion sign with
//! `qw ≥ 0`. See [`SE3::from_vector_mqt`] and [`SE3::to_vector_mqt`].

use graphopt_core::Real;
use nalgebra::{
    Isometry3, Matrix3, Matrix6, Quaternion, Translation3, Unit, UnitQuaternion, Vector3, Vector4,
    Vector6,
};

/// Below this rotation angle the coefficients of `exp`, `log` and the Jacobians use their
/// Taylor series (four terms: truncation below `10⁻²⁰`).
pub const SMALL_ANGLE: f64 = 1e-2;

/// `SMALL_ANGLE²`: the series switch tested on `θ²`.
const SMALL_ANGLE2: f64 = SMALL_ANGLE * SMALL_ANGLE;

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[inline(always)]
pub fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -v.z, v.y, v.z, z, -v.x, -v.y, v.x, z)
}

// ---------------------------------------------------------------------------------------------
// Unit quaternions over any scalar, on the coordinates `(x, y, z, w)`
// ---------------------------------------------------------------------------------------------

/// The unit quaternion with coordinates `c = (x, y, z, w)`, taken as unit.
#[inline(always)]
pub fn quat<T>(c: Vector4<T>) -> UnitQuaternion<T> {
    Unit::new_unchecked(Quaternion { coords: c })
}

/// The coordinates `(x, y, z, w)` of a quaternion.
#[inline(always)]
pub fn quat_coords<T>(q: &UnitQuaternion<T>) -> &Vector4<T> {
    &q.as_ref().coords
}

/// The Hamilton product `a ⊗ b`.
#[inline(always)]
pub fn quat_mul<T: Real>(a: &UnitQuaternion<T>, b: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    let (a, b) = (quat_coords(a), quat_coords(b));
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    quat(Vector4::new(
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ))
}

/// `a ⊗ b` with a constant left factor (every product is `T × f64`).
#[inline(always)]
pub fn quat_mul_const_left<T: Real>(
    a: &UnitQuaternion<f64>,
    b: &UnitQuaternion<T>,
) -> UnitQuaternion<T> {
    let (a, b) = (quat_coords(a), quat_coords(b));
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    quat(Vector4::new(
        bx * aw + bw * ax + bz * ay - by * az,
        by * aw - bz * ax + bw * ay + bx * az,
        bz * aw + by * ax - bx * ay + bw * az,
        bw * aw - bx * ax - by * ay - bz * az,
    ))
}

/// `a ⊗ b` with a constant right factor (every product is `T × f64`).
#[inline(always)]
pub fn quat_mul_const_right<T: Real>(
    a: &UnitQuaternion<T>,
    b: &UnitQuaternion<f64>,
) -> UnitQuaternion<T> {
    let (a, b) = (quat_coords(a), quat_coords(b));
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    quat(Vector4::new(
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ))
}

/// The conjugate `(−x, −y, −z, w)`, the inverse of a unit quaternion.
#[inline(always)]
pub fn quat_conj<T: Real>(q: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    let c = quat_coords(q);
    quat(Vector4::new(-c[0], -c[1], -c[2], c[3]))
}

/// `q / ‖q‖`.
#[inline(always)]
pub fn quat_normalize<T: Real>(q: &Vector4<T>) -> UnitQuaternion<T> {
    let n = q.dot(q).sqrt();
    quat(Vector4::new(q[0] / n, q[1] / n, q[2] / n, q[3] / n))
}

/// `R(q) v` for a unit quaternion `q = (u, w)`: `w t + u × t + v`, `t = 2 u × v` (in
/// nalgebra's order of operations, so `f64` results are bit-identical to its
/// `UnitQuaternion * Vector3`). Written out component by component: nalgebra's generic
/// products would multiply jets by `1` and `2` as jets.
#[inline(always)]
pub fn quat_rotate<T: Real>(q: &UnitQuaternion<T>, v: &Vector3<T>) -> Vector3<T> {
    let c = quat_coords(q);
    let (ux, uy, uz, w) = (c[0], c[1], c[2], c[3]);
    let (cx, cy, cz) = (
        uy * v.z - uz * v.y,
        uz * v.x - ux * v.z,
        ux * v.y - uy * v.x,
    );
    let (tx, ty, tz) = (cx + cx, cy + cy, cz + cz);
    Vector3::new(
        tx * w + (uy * tz - uz * ty) + v.x,
        ty * w + (uz * tx - ux * tz) + v.y,
        tz * w + (ux * ty - uy * tx) + v.z,
    )
}

/// `R(q) v` for a constant rotation and any `v` (every product is `T × f64`).
#[inline(always)]
pub fn quat_rotate_const<T: Real>(q: &UnitQuaternion<f64>, v: &Vector3<T>) -> Vector3<T> {
    let c = quat_coords(q);
    let (ux, uy, uz, w) = (c[0], c[1], c[2], c[3]);
    // t = 2 u × v, with the constants doubled first
    let (dx, dy, dz) = (2.0 * ux, 2.0 * uy, 2.0 * uz);
    let t = Vector3::new(
        v.z * dy - v.y * dz,
        v.x * dz - v.z * dx,
        v.y * dx - v.x * dy,
    );
    Vector3::new(
        t.x * w + (t.z * uy - t.y * uz) + v.x,
        t.y * w + (t.x * uz - t.z * ux) + v.y,
        t.z * w + (t.y * ux - t.x * uy) + v.z,
    )
}

/// The rotation matrix of a unit quaternion (nalgebra's homogeneous form).
#[inline(always)]
pub fn quat_to_matrix<T: Real>(q: &UnitQuaternion<T>) -> Matrix3<T> {
    let c = quat_coords(q);
    let (i, j, k, w) = (c[0], c[1], c[2], c[3]);
    let (ww, ii, jj, kk) = (w * w, i * i, j * j, k * k);
    let two = T::from_f64(2.0);
    let (ij, wk, wj, ik, jk, wi) = (
        i * j * two,
        w * k * two,
        w * j * two,
        i * k * two,
        j * k * two,
        w * i * two,
    );
    Matrix3::new(
        ww + ii - jj - kk,
        ij - wk,
        wj + ik,
        wk + ij,
        ww - ii + jj - kk,
        jk - wi,
        ik - wj,
        wi + jk,
        ww - ii - jj + kk,
    )
}

// ---------------------------------------------------------------------------------------------
// SO(3) and the SE(3) Jacobians
// ---------------------------------------------------------------------------------------------

/// `(1 − cos θ)/θ²`, `(θ − sin θ)/θ³` for the squared angle `θ2 = θ²`.
#[inline(always)]
fn v_coefficients<T: Real>(theta2: T) -> (T, T) {
    if theta2.value() < SMALL_ANGLE2 {
        let t4 = theta2 * theta2;
        (
            T::from_f64(0.5) - theta2 / 24.0 + t4 / 720.0 - t4 * theta2 / 40320.0,
            T::from_f64(1.0 / 6.0) - theta2 / 120.0 + t4 / 5040.0 - t4 * theta2 / 362880.0,
        )
    } else {
        let theta = theta2.sqrt();
        let s = (theta * 0.5).sin();
        (
            s * s * 2.0 / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    }
}

/// `(1 − θ sin θ / (2(1 − cos θ)))/θ²`, the `[ω]×²` coefficient of `V(ω)⁻¹` (`θ2 = θ²`).
#[inline(always)]
fn v_inv_coefficient<T: Real>(theta2: T) -> T {
    if theta2.value() < SMALL_ANGLE2 {
        let t4 = theta2 * theta2;
        T::from_f64(1.0 / 12.0) + theta2 / 720.0 + t4 / 30240.0 + t4 * theta2 / 1209600.0
    } else {
        // θ sin θ / (2(1 − cos θ)) = (θ/2) / tan(θ/2)
        let half = theta2.sqrt() * 0.5;
        (T::one() - half / half.tan()) / theta2
    }
}

/// The rotation `Exp(ω)`: angle `‖ω‖` about `ω/‖ω‖`.
pub fn so3_exp<T: Real>(omega: &Vector3<T>) -> UnitQuaternion<T> {
    let theta2 = omega.dot(omega);
    let (w, k) = if theta2.value() < SMALL_ANGLE2 {
        // cos(θ/2), sin(θ/2)/θ
        let t4 = theta2 * theta2;
        (
            T::one() - theta2 / 8.0 + t4 / 384.0 - t4 * theta2 / 46080.0,
            T::from_f64(0.5) - theta2 / 48.0 + t4 / 3840.0 - t4 * theta2 / 645120.0,
        )
    } else {
        let theta = theta2.sqrt();
        let (s, c) = (theta * 0.5).sin_cos();
        (c, s / theta)
    };
    quat_normalize(&Vector4::new(omega.x * k, omega.y * k, omega.z * k, w))
}

/// The rotation vector `Log(q)`, of norm in `[0, π]`.
pub fn so3_log<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let c = quat_coords(q);
    let (w, v) = if c[3].value() < 0.0 {
        (-c[3], Vector3::new(-c[0], -c[1], -c[2]))
    } else {
        (c[3], Vector3::new(c[0], c[1], c[2]))
    };
    let n2 = v.dot(&v);
    let small = SMALL_ANGLE * 0.5;
    if n2.value() < small * small {
        // θ/n = 2 atan(n/w)/n = (2/w)(1 − x/3 + x²/5 − x³/7), x = n²/w²
        let x = n2 / (w * w);
        v * ((T::one() - x / 3.0 + x * x / 5.0 - x * x * x / 7.0) * 2.0 / w)
    } else {
        let n = n2.sqrt();
        v * (n.atan2(w) * 2.0 / n)
    }
}

/// The left Jacobian of SO(3), `J(ω) = V(ω)`.
pub fn so3_left_jacobian<T: Real>(omega: &Vector3<T>) -> Matrix3<T> {
    let (b, c) = v_coefficients(omega.dot(omega));
    let w = skew(omega);
    Matrix3::identity() + w * b + w * w * c
}

/// The inverse left Jacobian of SO(3), `J(ω)⁻¹ = I − ½[ω]× + d(θ)[ω]×²` (valid for `θ < 2π`).
pub fn so3_left_jacobian_inv<T: Real>(omega: &Vector3<T>) -> Matrix3<T> {
    let d = v_inv_coefficient(omega.dot(omega));
    let w = skew(omega);
    Matrix3::identity() - w * T::from_f64(0.5) + w * w * d
}

/// Barfoot's `Q(ω, υ)`, the lower-left block of the left Jacobian of SE(3).
fn se3_q<T: Real>(omega: &Vector3<T>, upsilon: &Vector3<T>) -> Matrix3<T> {
    let theta2 = omega.dot(omega);
    let (a, b, c) = if theta2.value() < SMALL_ANGLE2 {
        let t4 = theta2 * theta2;
        (
            T::from_f64(1.0 / 6.0) - theta2 / 120.0 + t4 / 5040.0 - t4 * theta2 / 362880.0,
            T::from_f64(1.0 / 24.0) - theta2 / 720.0 + t4 / 40320.0 - t4 * theta2 / 3628800.0,
            T::from_f64(1.0 / 120.0) - theta2 / 2520.0 + t4 / 120960.0 - t4 * theta2 / 9979200.0,
        )
    } else {
        let theta = theta2.sqrt();
        let (s, co) = theta.sin_cos();
        let t4 = theta2 * theta2;
        (
            (theta - s) / (theta2 * theta),
            (theta2 + co * 2.0 - 2.0) / (t4 * 2.0),
            (theta * 2.0 - s * 3.0 + theta * co) / (t4 * theta * 2.0),
        )
    };
    let w = skew(omega);
    let r = skew(upsilon);
    let wr = w * r;
    let rw = r * w;
    let wrw = wr * w;
    let ww = w * w;
    r * T::from_f64(0.5)
        + (wr + rw + wrw) * a
        + (ww * r + rw * w - wrw * T::from_f64(3.0)) * b
        + (wrw * w + w * wrw) * c
}

/// The left Jacobian of SE(3) at `ξ = [ω; υ]`: `exp(ξ + δ) ≈ exp(𝒥(ξ) δ) exp(ξ)`.
pub fn left_jacobian<T: Real>(xi: &Vector6<T>) -> Matrix6<T> {
    let omega = xi.fixed_rows::<3>(0).into_owned();
    let upsilon = xi.fixed_rows::<3>(3).into_owned();
    let j = so3_left_jacobian(&omega);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&se3_q(&omega, &upsilon));
    out
}

/// The inverse left Jacobian of SE(3) at `ξ = [ω; υ]` (rotation angle below `2π`):
/// `log(exp(η) exp(ξ)) ≈ ξ + 𝒥(ξ)⁻¹ η`.
pub fn left_jacobian_inv<T: Real>(xi: &Vector6<T>) -> Matrix6<T> {
    let omega = xi.fixed_rows::<3>(0).into_owned();
    let upsilon = xi.fixed_rows::<3>(3).into_owned();
    let ji = so3_left_jacobian_inv(&omega);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&ji);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&ji);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-(ji * se3_q(&omega, &upsilon) * ji)));
    out
}

// ---------------------------------------------------------------------------------------------
// SE(3)
// ---------------------------------------------------------------------------------------------

/// A 3D rigid transform with scalar `T` (`f64` unless said otherwise): a thin wrapper over
/// [`Isometry3<T>`] with the exponential map and g2o's vector charts. Convert with
/// `SE3::from(iso)` / `Isometry3::from(se3)`.
#[derive(Clone, Copy, Debug)]
pub struct SE3<T = f64>(pub Isometry3<T>);

impl PartialEq for SE3<f64> {
    fn eq(&self, other: &Self) -> bool {
        self.0 == other.0
    }
}

impl<T: Real> Default for SE3<T> {
    fn default() -> Self {
        Self::identity()
    }
}

impl<T> From<Isometry3<T>> for SE3<T> {
    fn from(iso: Isometry3<T>) -> Self {
        Self(iso)
    }
}

impl<T> From<SE3<T>> for Isometry3<T> {
    fn from(t: SE3<T>) -> Self {
        t.0
    }
}

impl<T: Real> SE3<T> {
    /// The identity.
    pub fn identity() -> Self {
        Self::new(
            Vector3::zeros(),
            quat(Vector4::new(T::zero(), T::zero(), T::zero(), T::one())),
        )
    }

    /// From a translation and a rotation.
    #[inline(always)]
    pub fn new(translation: Vector3<T>, rotation: UnitQuaternion<T>) -> Self {
        Self(Isometry3 {
            rotation,
            translation: Translation3 {
                vector: translation,
            },
        })
    }

    /// The translation `t`.
    #[inline(always)]
    pub fn translation(&self) -> Vector3<T> {
        self.0.translation.vector
    }

    /// The rotation as a unit quaternion.
    #[inline(always)]
    pub fn rotation(&self) -> &UnitQuaternion<T> {
        &self.0.rotation
    }

    /// The rotation matrix `R`.
    #[inline(always)]
    pub fn rotation_matrix(&self) -> Matrix3<T> {
        quat_to_matrix(&self.0.rotation)
    }

    /// `T⁻¹ = (Rᵀ, −Rᵀt)`.
    #[inline(always)]
    pub fn inverse(&self) -> Self {
        let qc = quat_conj(&self.0.rotation);
        Self::new(-quat_rotate(&qc, &self.translation()), qc)
    }

    /// `self · other`.
    #[inline(always)]
    pub fn compose(&self, other: &SE3<T>) -> Self {
        Self::new(
            self.translation() + quat_rotate(&self.0.rotation, &other.translation()),
            quat_mul(&self.0.rotation, &other.0.rotation),
        )
    }

    /// `self⁻¹ · other = (Rᵀ(t' − t), q* ⊗ q')`, one rotation fewer than
    /// `self.inverse().compose(other)`.
    #[inline(always)]
    pub fn inverse_compose(&self, other: &SE3<T>) -> Self {
        let qc = quat_conj(&self.0.rotation);
        Self::new(
            quat_rotate(&qc, &(other.translation() - self.translation())),
            quat_mul(&qc, &other.0.rotation),
        )
    }

    /// `self · c` for a constant `c` (every product is `T × f64`).
    #[inline(always)]
    pub fn compose_const(&self, c: &SE3<f64>) -> Self {
        Self::new(
            self.translation() + quat_rotate(&self.0.rotation, &c.translation().map(T::from_f64)),
            quat_mul_const_right(&self.0.rotation, &c.0.rotation),
        )
    }

    /// `T p = R p + t`.
    #[inline(always)]
    pub fn transform(&self, p: &Vector3<T>) -> Vector3<T> {
        quat_rotate(&self.0.rotation, p) + self.translation()
    }

    /// `T⁻¹ p = Rᵀ(p − t)`.
    #[inline(always)]
    pub fn inverse_transform(&self, p: &Vector3<T>) -> Vector3<T> {
        quat_rotate(&quat_conj(&self.0.rotation), &(p - self.translation()))
    }

    /// `exp([ω; υ]) = (Exp(ω), V(ω) υ)` (see the module docs).
    pub fn exp(xi: &Vector6<T>) -> Self {
        let omega = Vector3::new(xi[0], xi[1], xi[2]);
        let upsilon = Vector3::new(xi[3], xi[4], xi[5]);
        let (b, c) = v_coefficients(omega.dot(&omega));
        let wu = omega.cross(&upsilon);
        Self::new(upsilon + wu * b + omega.cross(&wu) * c, so3_exp(&omega))
    }

    /// `log(T) = [ω; V(ω)⁻¹ t]` with `‖ω‖ ∈ [0, π]` (see the module docs).
    pub fn log(&self) -> Vector6<T> {
        let omega = so3_log(&self.0.rotation);
        let d = v_inv_coefficient(omega.dot(&omega));
        let t = self.translation();
        let wt = omega.cross(&t);
        let u = t - wt * T::from_f64(0.5) + omega.cross(&wt) * d;
        Vector6::new(omega.x, omega.y, omega.z, u.x, u.y, u.z)
    }

    /// The adjoint `Ad_T = [[R, 0], [[t]× R, R]]` in the `[ω; υ]` order:
    /// `T exp(ξ) T⁻¹ = exp(Ad_T ξ)`.
    pub fn adjoint(&self) -> Matrix6<T> {
        let r = self.rotation_matrix();
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        out.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(skew(&self.translation()) * r));
        out
    }

    /// To `(tx, ty, tz, qx, qy, qz, qw)` (g2o's `toVectorQT`), the quaternion as stored.
    pub fn to_vector_qt(&self) -> [T; 7] {
        let t = self.translation();
        let q = quat_coords(&self.0.rotation);
        [t.x, t.y, t.z, q[0], q[1], q[2], q[3]]
    }

    /// From the minimal `(tx, ty, tz, qx, qy, qz)` with `qw = √(1 − ‖q‖²)`, the identity
    /// rotation when `‖q‖ > 1` (g2o's `fromVectorMQT`).
    #[inline(always)]
    pub fn from_vector_mqt(v: &[T]) -> Self {
        let n2 = v[3] * v[3] + v[4] * v[4] + v[5] * v[5];
        let q = if n2.value() > 1.0 {
            Vector4::new(T::zero(), T::zero(), T::zero(), T::one())
        } else {
            Vector4::new(v[3], v[4], v[5], (T::one() - n2).sqrt())
        };
        Self::new(Vector3::new(v[0], v[1], v[2]), quat(q))
    }

    /// To the minimal `(tx, ty, tz, qx, qy, qz)`, the quaternion sign chosen so that `qw ≥ 0`
    /// (g2o's `toVectorMQT`).
    #[inline(always)]
    pub fn to_vector_mqt(&self) -> Vector6<T> {
        let t = self.translation();
        let q = compact_quaternion(&self.0.rotation);
        Vector6::new(t.x, t.y, t.z, q.x, q.y, q.z)
    }
}

impl SE3<f64> {
    /// From `(tx, ty, tz, qx, qy, qz, qw)` (g2o's `fromVectorQT`); the quaternion is
    /// normalized. A zero quaternion gives the identity rotation.
    pub fn from_vector_qt(v: &[f64; 7]) -> Self {
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        let rot = UnitQuaternion::try_new(q, 0.0).unwrap_or_else(UnitQuaternion::identity);
        Self::new(Vector3::new(v[0], v[1], v[2]), rot)
    }

    /// `self · x` for a constant `self` and any scalar `x` (every product is `T × f64`).
    #[inline(always)]
    pub fn compose_lifted<T: Real>(&self, x: &SE3<T>) -> SE3<T> {
        SE3::new(
            self.transform_lifted(&x.translation()),
            quat_mul_const_left(&self.0.rotation, &x.0.rotation),
        )
    }

    /// `self · a⁻¹ · b` for a constant `self` and any scalar `a`, `b`: the relative pose of
    /// `b` seen from `a`, then moved by `self` (`Z⁻¹ Xᵢ⁻¹ Xⱼ` of a relative-pose error).
    ///
    /// The constant rotation is folded into `a`'s first, `q' = q ⊗ q_a*` (`T × f64`), so that
    /// what remains is one rotation `R(q') (t_b − t_a)` and one product `q' ⊗ q_b`;
    /// `self.compose_lifted(&a.inverse_compose(b))` is the same transform with one more
    /// rotation and one more product (each `T × f64`): on `EdgeSE3`'s `Jet<12>` it takes a
    /// quarter fewer instructions (callgrind, 2235 → 1708 per edge over sphere2500).
    #[inline(always)]
    pub fn compose_between<T: Real>(&self, a: &SE3<T>, b: &SE3<T>) -> SE3<T> {
        let q = quat_mul_const_left(&self.0.rotation, &quat_conj(&a.0.rotation));
        let r = quat_rotate(&q, &(b.translation() - a.translation()));
        let t = self.translation();
        SE3::new(
            Vector3::new(r.x + t.x, r.y + t.y, r.z + t.z),
            quat_mul(&q, &b.0.rotation),
        )
    }

    /// `self p` for a constant `self` and any scalar `p` (every product is `T × f64`).
    #[inline(always)]
    pub fn transform_lifted<T: Real>(&self, p: &Vector3<T>) -> Vector3<T> {
        let t = self.translation();
        let r = quat_rotate_const(&self.0.rotation, p);
        Vector3::new(r.x + t.x, r.y + t.y, r.z + t.z)
    }
}

/// The vector part of a unit quaternion with the sign chosen so that `w ≥ 0` (g2o's
/// `toCompactQuaternion`).
#[inline(always)]
pub fn compact_quaternion<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let c = quat_coords(q);
    if c[3].value() < 0.0 {
        Vector3::new(-c[0], -c[1], -c[2])
    } else {
        Vector3::new(c[0], c[1], c[2])
    }
}

impl<T: Real> std::ops::Mul for SE3<T> {
    type Output = SE3<T>;
    fn mul(self, rhs: SE3<T>) -> SE3<T> {
        self.compose(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close6(a: &Vector6<f64>, b: &Vector6<f64>, tol: f64) -> bool {
        (a - b).amax() <= tol * (1.0 + b.amax())
    }

    #[test]
    fn exp_matches_nalgebra_rotation() {
        for w in [
            Vector3::new(0.3, -0.2, 1.1),
            Vector3::new(1e-3, 2e-3, -5e-3),
            Vector3::new(0.0, 0.0, 3.1),
        ] {
            let q = so3_exp(&w);
            let r = UnitQuaternion::from_scaled_axis(w);
            assert!(q.angle_to(&r) < 1e-14, "{w:?}");
        }
    }

    #[test]
    fn exp_log_round_trip_across_the_series_threshold() {
        for scale in [
            0.0,
            1e-12,
            1e-6,
            0.5 * SMALL_ANGLE,
            SMALL_ANGLE,
            2.0 * SMALL_ANGLE,
            0.7,
        ] {
            let xi = Vector6::new(0.6, -0.48, 0.64, 1.0, -2.0, 0.5) * scale
                + Vector6::new(0.0, 0.0, 0.0, 0.3, 0.1, -0.2);
            let t = SE3::exp(&xi);
            assert!(close6(&t.log(), &xi, 1e-13), "scale {scale}: {:?}", t.log());
        }
    }

    #[test]
    fn series_and_closed_forms_agree_at_the_threshold() {
        let below = SMALL_ANGLE * (1.0 - 1e-9);
        let above = SMALL_ANGLE * (1.0 + 1e-9);
        let (b1, c1) = v_coefficients(below * below);
        let (b2, c2) = v_coefficients(above * above);
        assert!((b1 - b2).abs() < 1e-12 && (c1 - c2).abs() < 1e-11);
        let d1 = v_inv_coefficient(below * below);
        let d2 = v_inv_coefficient(above * above);
        assert!((d1 - d2).abs() < 1e-10, "{d1} {d2}");
        let u = Vector3::new(0.3, -1.0, 2.0);
        let q1 = se3_q(&(Vector3::new(0.6, 0.0, 0.8) * below), &u);
        let q2 = se3_q(&(Vector3::new(0.6, 0.0, 0.8) * above), &u);
        assert!((q1 - q2).amax() < 1e-9, "{}", (q1 - q2).amax());
    }

    #[test]
    fn left_jacobian_is_the_derivative_of_exp() {
        // exp(ξ + h e_k) exp(ξ)⁻¹ ≈ exp(h 𝒥 e_k)
        for xi in [
            Vector6::new(0.4, -0.3, 0.9, 1.0, 2.0, -0.5),
            Vector6::new(1e-4, 2e-4, -1e-4, 1.0, 2.0, -0.5),
        ] {
            let j = left_jacobian(&xi);
            let jinv = left_jacobian_inv(&xi);
            assert!((j * jinv - Matrix6::identity()).amax() < 1e-12);
            let base = SE3::exp(&xi).inverse();
            let h = 1e-6;
            for k in 0..6 {
                let mut d = Vector6::zeros();
                d[k] = h;
                let p = (SE3::exp(&(xi + d)) * base).log();
                let m = (SE3::exp(&(xi - d)) * base).log();
                let col = (p - m) / (2.0 * h);
                assert!((col - j.column(k)).amax() < 1e-8, "column {k}: {col:?}");
            }
        }
    }

    #[test]
    fn constant_factor_products_match_the_generic_ones() {
        let a = so3_exp(&Vector3::new(0.3, -1.2, 0.8));
        let b = so3_exp(&Vector3::new(-2.0, 0.4, 0.1));
        let left = quat_mul_const_left(&a, &b);
        assert!((quat_coords(&left) - quat_coords(&quat_mul(&a, &b))).amax() < 1e-15);
        let za = SE3::exp(&Vector6::new(0.1, 0.2, -0.3, 1.0, -2.0, 0.5));
        let xa = SE3::exp(&Vector6::new(-0.7, 0.4, 1.3, 0.3, 0.2, -1.0));
        let xb = SE3::exp(&Vector6::new(0.2, -0.9, 0.6, -1.5, 0.8, 2.0));
        let between = za.compose_between(&xa, &xb);
        let reference = za.compose(&xa.inverse_compose(&xb));
        assert!((between.translation() - reference.translation()).amax() < 1e-14);
        assert!(between.rotation().angle_to(reference.rotation()) < 1e-14);
    }

    #[test]
    fn log_near_pi_and_quaternion_sign() {
        let w = Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-9);
        let t = SE3::exp(&Vector6::new(w.x, w.y, w.z, 1.0, 0.0, 0.0));
        assert!((so3_log(t.rotation()) - w).amax() < 1e-12);
        let neg = UnitQuaternion::new_unchecked(-*t.rotation().quaternion());
        assert!((so3_log(&neg) - w).amax() < 1e-12);
    }

    #[test]
    fn adjoint_conjugates_exp() {
        let t = SE3::exp(&Vector6::new(0.3, 0.2, -0.4, 1.0, -1.0, 2.0));
        let xi = Vector6::new(0.05, -0.02, 0.03, 0.1, 0.2, -0.1);
        let lhs = (t * SE3::exp(&xi) * t.inverse()).log();
        assert!(close6(&lhs, &(t.adjoint() * xi), 1e-13));
    }

    #[test]
    fn minimal_quaternion_chart() {
        let v = [1.0, 2.0, 3.0, 0.1, -0.2, 0.3];
        let t = SE3::from_vector_mqt(&v);
        let back = t.to_vector_mqt();
        for k in 0..6 {
            assert!((back[k] - v[k]).abs() < 1e-15);
        }
        assert_eq!(
            SE3::from_vector_mqt(&[0.0, 0.0, 0.0, 1.0, 1.0, 0.0]).rotation(),
            &UnitQuaternion::identity()
        );
        let iso: Isometry3<f64> = t.into();
        assert_eq!(SE3::from(iso), t);
    }
}
