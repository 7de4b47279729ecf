//! The 3D SLAM vertices and edges of `graphopt-types` (`VertexSE3`, `VertexSE3Expmap`,
//! `VertexPointXYZ`; `EdgeSE3`, `EdgeSE3Prior`, `EdgeSE3PointXYZ`, `EdgeSE3Expmap`), declared
//! again with the derives and autodiff, from scalar-generic SE(3) helpers written here.
//!
//! `Jet` has no nalgebra `RealField`, so nalgebra's `UnitQuaternion`/`Isometry3` cannot carry
//! jets; the helpers below work on plain `Vector3<T>` / `Vector4<T>` with `T: Real`:
//!
//! - a quaternion is a `Vector4<T>` in nalgebra's coordinate order `(x, y, z, w)`;
//!   [`qmul`] is the Hamilton product, [`qrot`] rotates a vector
//!   (`v + w·2(u×v) + u×2(u×v)`, `u` the vector part);
//! - a rigid transform is an [`Iso<T>`] `(t, q)`, `T p = R(q) p + t`; constants (measurements,
//!   sensor offsets) stay in `f64` as a [`Rigid`] with their rotation matrix cached, and enter
//!   products through the mixed helpers ([`Rigid::then`], [`Iso::then_const`]), which cost
//!   half of a jet-by-jet product;
//! - [`so3_exp`], [`so3_log`], [`se3_exp_left`] and [`se3_log`] follow `graphopt_types::se3`
//!   term by term, including the switch to Taylor series below `SMALL_ANGLE`; the series are
//!   written in `θ²` only, so that no `√0` (whose derivative is infinite) is ever taken on a
//!   jet at the identity.
//!
//! The mirror vertices update through the same charts as the shipped ones: [`AdVertexSE3`]
//! `T ← T · Δ(δ)` with g2o's `fromVectorMQT`, [`AdVertexSE3Expmap`] `T ← exp([ω; υ]) · T`,
//! both re-normalizing the quaternion as the shipped vertices do, so their Jacobians are
//! comparable column by column. Shared by `tests/derive_jacobians_3d.rs` and
//! `benches/jacobians.rs` (included with `#[path]`).
#![allow(dead_code)]

use graphopt::core::nalgebra::{Matrix3, Matrix6, SVector, Vector3, Vector4, Vector6};
use graphopt::core::{Lift, Real, VertexId};
use graphopt::types::se3::SMALL_ANGLE;
use graphopt::types::{VertexPointXYZ, VertexSE3, VertexSE3Expmap, SE3};
use graphopt::{Edge, Vertex};

// ---------------------------------------------------------------------------------------------
// Quaternions and rigid transforms over `T: Real`
// ---------------------------------------------------------------------------------------------

/// The Hamilton product `a ⊗ b` of quaternions stored `(x, y, z, w)`.
#[inline(always)]
pub fn qmul<T: Real>(a: &Vector4<T>, b: &Vector4<T>) -> Vector4<T> {
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    Vector4::new(
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )
}

/// `a ⊗ b` with a constant left factor (every product is `T × f64`).
#[inline(always)]
pub fn qmul_const_left<T: Real>(a: &Vector4<f64>, b: &Vector4<T>) -> Vector4<T> {
    let (ax, ay, az, aw) = (a[0], a[1], a[2], a[3]);
    let (bx, by, bz, bw) = (b[0], b[1], b[2], b[3]);
    Vector4::new(
        bx * aw + bw * ax + bz * ay - by * az,
        by * aw - bz * ax + bw * ay + bx * az,
        bz * aw + by * ax - bx * ay + bw * az,
        bw * aw - bx * ax - by * ay - bz * az,
    )
}

/// The conjugate `(−x, −y, −z, w)`, the inverse of a unit quaternion.
#[inline(always)]
pub fn qconj<T: Real>(q: &Vector4<T>) -> Vector4<T> {
    Vector4::new(-q[0], -q[1], -q[2], q[3])
}

/// `a ⊗ b` with a constant right factor: `(b* ⊗ a*)*`.
#[inline(always)]
pub fn qmul_const_right<T: Real>(a: &Vector4<T>, b: &Vector4<f64>) -> Vector4<T> {
    qconj(&qmul_const_left(&qconj(b), &qconj(a)))
}

/// `q / ‖q‖`.
#[inline(always)]
pub fn qnormalize<T: Real>(q: &Vector4<T>) -> Vector4<T> {
    let inv = T::one() / q.dot(q).sqrt();
    q * inv
}

/// `R(q) v` for a unit quaternion `q`: `v + w t + u × t`, `t = 2 u × v`.
#[inline(always)]
pub fn qrot<T: Real>(q: &Vector4<T>, v: &Vector3<T>) -> Vector3<T> {
    let u = Vector3::new(q[0], q[1], q[2]);
    let t = scale(&u.cross(v), 2.0);
    v + t * q[3] + u.cross(&t)
}

/// `M v` for a constant matrix `M`.
#[inline(always)]
pub fn mat_const<T: Real>(m: &Matrix3<f64>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        v.x * m[(0, 0)] + v.y * m[(0, 1)] + v.z * m[(0, 2)],
        v.x * m[(1, 0)] + v.y * m[(1, 1)] + v.z * m[(1, 2)],
        v.x * m[(2, 0)] + v.y * m[(2, 1)] + v.z * m[(2, 2)],
    )
}

/// `s v` for a constant `s`.
#[inline(always)]
pub fn scale<T: Real>(v: &Vector3<T>, s: f64) -> Vector3<T> {
    Vector3::new(v.x * s, v.y * s, v.z * s)
}

/// `a + b` for a constant `b`.
#[inline(always)]
pub fn add_const<T: Real>(a: &Vector3<T>, b: &Vector3<f64>) -> Vector3<T> {
    Vector3::new(a.x + b.x, a.y + b.y, a.z + b.z)
}

/// A rigid transform `(t, q)` with scalar `T`: `T p = R(q) p + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iso<T> {
    /// Translation.
    pub t: Vector3<T>,
    /// Unit rotation quaternion `(x, y, z, w)`.
    pub q: Vector4<T>,
}

impl<T: Real> Iso<T> {
    /// `self · other`.
    #[inline(always)]
    pub fn then(&self, other: &Iso<T>) -> Iso<T> {
        Iso {
            t: self.t + qrot(&self.q, &other.t),
            q: qmul(&self.q, &other.q),
        }
    }
    /// `self · c` for a constant `c`.
    #[inline(always)]
    pub fn then_const(&self, c: &Rigid) -> Iso<T> {
        Iso {
            t: self.t + qrot(&self.q, &c.t.lift::<T>()),
            q: qmul_const_right(&self.q, &c.q),
        }
    }
    /// `self⁻¹ = (−Rᵀ t, q*)`.
    #[inline(always)]
    pub fn inverse(&self) -> Iso<T> {
        let q = qconj(&self.q);
        Iso {
            t: -qrot(&q, &self.t),
            q,
        }
    }
    /// `self⁻¹ · other = (Rᵀ (t' − t), q* ⊗ q')`, one rotation fewer than
    /// `self.inverse().then(other)`.
    #[inline(always)]
    pub fn inverse_then(&self, other: &Iso<T>) -> Iso<T> {
        let qc = qconj(&self.q);
        Iso {
            t: qrot(&qc, &(other.t - self.t)),
            q: qmul(&qc, &other.q),
        }
    }
    /// `T p`.
    #[inline(always)]
    pub fn transform(&self, p: &Vector3<T>) -> Vector3<T> {
        qrot(&self.q, p) + self.t
    }
    /// `T⁻¹ p = Rᵀ (p − t)`.
    #[inline(always)]
    pub fn inverse_transform(&self, p: &Vector3<T>) -> Vector3<T> {
        qrot(&qconj(&self.q), &(p - self.t))
    }
}

/// A constant rigid transform in `f64`, with its rotation matrix cached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Translation.
    pub t: Vector3<f64>,
    /// Unit rotation quaternion `(x, y, z, w)`.
    pub q: Vector4<f64>,
    /// `R(q)`.
    pub r: Matrix3<f64>,
}

impl Rigid {
    /// The transform `x`.
    pub fn new(x: &SE3) -> Self {
        Self {
            t: x.translation(),
            q: x.rotation().quaternion().coords,
            r: x.rotation_matrix(),
        }
    }
    /// `self · x`.
    #[inline(always)]
    pub fn then<T: Real>(&self, x: &Iso<T>) -> Iso<T> {
        Iso {
            t: add_const(&mat_const(&self.r, &x.t), &self.t),
            q: qmul_const_left(&self.q, &x.q),
        }
    }
    /// `self p`.
    #[inline(always)]
    pub fn transform<T: Real>(&self, p: &Vector3<T>) -> Vector3<T> {
        add_const(&mat_const(&self.r, p), &self.t)
    }
}

/// The transform of g2o's `fromVectorMQT(δ)`: translation `δ[0..3]`, rotation
/// `(δ[3..6], √(1 − ‖δ[3..6]‖²))`, the identity rotation when `‖δ[3..6]‖ > 1`.
#[inline(always)]
pub fn from_vector_mqt<T: Real>(d: &[T]) -> Iso<T> {
    let n2 = d[3] * d[3] + d[4] * d[4] + d[5] * d[5];
    let q = if n2.value() > 1.0 {
        Vector4::new(T::zero(), T::zero(), T::zero(), T::one())
    } else {
        Vector4::new(d[3], d[4], d[5], (-n2 + 1.0).sqrt())
    };
    Iso {
        t: Vector3::new(d[0], d[1], d[2]),
        q,
    }
}

/// g2o's `toVectorMQT`: `[t, q.xyz]` with the quaternion sign chosen so that `q.w ≥ 0`.
#[inline(always)]
pub fn to_vector_mqt<T: Real>(d: &Iso<T>) -> Vector6<T> {
    let s = if d.q[3] < T::zero() { -1.0 } else { 1.0 };
    Vector6::new(d.t.x, d.t.y, d.t.z, d.q[0] * s, d.q[1] * s, d.q[2] * s)
}

/// `Exp(ω)` as a unit quaternion: `(sin(θ/2)/θ · ω, cos(θ/2))`, `θ = ‖ω‖`, normalized as
/// `graphopt_types::se3::so3_exp`; series in `θ²` below `SMALL_ANGLE`.
#[inline(always)]
pub fn so3_exp<T: Real>(omega: &Vector3<T>) -> Vector4<T> {
    let theta2 = omega.dot(omega);
    let (w, k) = if theta2.value() < SMALL_ANGLE * SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            -theta2 / 8.0 + t4 / 384.0 - t4 * theta2 / 46080.0 + 1.0,
            -theta2 / 48.0 + t4 / 3840.0 - t4 * theta2 / 645120.0 + 0.5,
        )
    } else {
        let theta = theta2.sqrt();
        let (s, c) = (theta * 0.5).sin_cos();
        (c, s / theta)
    };
    qnormalize(&Vector4::new(omega.x * k, omega.y * k, omega.z * k, w))
}

/// `Log(q)`, the rotation vector of norm in `[0, π]` (sign of `q` chosen with `w ≥ 0`), as
/// `graphopt_types::se3::so3_log`.
#[inline(always)]
pub fn so3_log<T: Real>(q: &Vector4<T>) -> Vector3<T> {
    let (w, v) = if q[3] < T::zero() {
        (-q[3], Vector3::new(-q[0], -q[1], -q[2]))
    } else {
        (q[3], Vector3::new(q[0], q[1], q[2]))
    };
    let n2 = v.dot(&v);
    let small = 0.5 * SMALL_ANGLE;
    if n2.value() < small * small {
        let x = n2 / (w * w);
        let k = (T::one() - x / 3.0 + x * x / 5.0 - x * x * x / 7.0) * 2.0 / w;
        v * k
    } else {
        let n = n2.sqrt();
        v * (n.atan2(w) * 2.0 / n)
    }
}

/// `(1 − cos θ)/θ²` and `(θ − sin θ)/θ³`, the coefficients of `V(ω)`.
#[inline(always)]
fn v_coefficients<T: Real>(theta2: T) -> (T, T) {
    if theta2.value() < SMALL_ANGLE * SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            -theta2 / 24.0 + t4 / 720.0 - t4 * theta2 / 40320.0 + 0.5,
            -theta2 / 120.0 + t4 / 5040.0 - t4 * theta2 / 362880.0 + 1.0 / 6.0,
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

/// `(1 − (θ/2) / tan(θ/2))/θ²`, the `[ω]×²` coefficient of `V(ω)⁻¹`.
#[inline(always)]
fn v_inv_coefficient<T: Real>(theta2: T) -> T {
    if theta2.value() < SMALL_ANGLE * SMALL_ANGLE {
        let t4 = theta2 * theta2;
        theta2 / 720.0 + t4 / 30240.0 + t4 * theta2 / 1209600.0 + 1.0 / 12.0
    } else {
        let half = theta2.sqrt() * 0.5;
        (T::one() - half / half.tan()) / theta2
    }
}

/// `exp([ω; υ]) · x`, the left update of `VertexSE3Expmap`: `exp(ξ) = (Exp(ω), V(ω) υ)`.
#[inline(always)]
pub fn se3_exp_left<T: Real>(xi: &[T], x: &Iso<T>) -> Iso<T> {
    let omega = Vector3::new(xi[0], xi[1], xi[2]);
    let upsilon = Vector3::new(xi[3], xi[4], xi[5]);
    let (b, c) = v_coefficients(omega.dot(&omega));
    let wu = omega.cross(&upsilon);
    let v_upsilon = upsilon + wu * b + omega.cross(&wu) * c;
    let qe = so3_exp(&omega);
    Iso {
        t: qrot(&qe, &x.t) + v_upsilon,
        q: qmul(&qe, &x.q),
    }
}

/// `log(x) = [ω; V(ω)⁻¹ t]`, `ω = Log(q)`.
#[inline(always)]
pub fn se3_log<T: Real>(x: &Iso<T>) -> Vector6<T> {
    let omega = so3_log(&x.q);
    let d = v_inv_coefficient(omega.dot(&omega));
    let wt = omega.cross(&x.t);
    let u = x.t - scale(&wt, 0.5) + omega.cross(&wt) * d;
    Vector6::new(omega.x, omega.y, omega.z, u.x, u.y, u.z)
}

// ---------------------------------------------------------------------------------------------
// Vertices
// ---------------------------------------------------------------------------------------------

/// g2o's `VertexSE3`: `T ⊞ δ = T · fromVectorMQT(δ)`, tangent `(tx, ty, tz, qx, qy, qz)`,
/// the quaternion re-normalized after the update.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 6, oplus = se3_quat_oplus)]
pub struct AdVertexSE3<T = f64> {
    /// Translation.
    pub t: Vector3<T>,
    /// Rotation quaternion `(x, y, z, w)`.
    pub q: Vector4<T>,
}

/// The right update of [`AdVertexSE3`].
pub fn se3_quat_oplus<T: Real>(x: &mut AdVertexSE3<T>, d: &[T]) {
    let next = x.iso().then(&from_vector_mqt(d));
    x.t = next.t;
    x.q = qnormalize(&next.q);
}

impl<T: Real> AdVertexSE3<T> {
    /// The pose as an [`Iso`].
    #[inline(always)]
    pub fn iso(&self) -> Iso<T> {
        Iso {
            t: self.t,
            q: self.q,
        }
    }
}

impl From<&VertexSE3> for AdVertexSE3 {
    fn from(v: &VertexSE3) -> Self {
        Self {
            t: v.0.translation(),
            q: v.0.rotation().quaternion().coords,
        }
    }
}

/// g2o's `VertexSE3Expmap` (world-to-camera): `T ⊞ ξ = exp([ω; υ]) · T`, the quaternion
/// re-normalized after the update.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 6, oplus = se3_expmap_oplus)]
pub struct AdVertexSE3Expmap<T = f64> {
    /// Translation.
    pub t: Vector3<T>,
    /// Rotation quaternion `(x, y, z, w)`.
    pub q: Vector4<T>,
}

/// The left update of [`AdVertexSE3Expmap`].
pub fn se3_expmap_oplus<T: Real>(x: &mut AdVertexSE3Expmap<T>, d: &[T]) {
    let next = se3_exp_left(d, &x.iso());
    x.t = next.t;
    x.q = qnormalize(&next.q);
}

impl<T: Real> AdVertexSE3Expmap<T> {
    /// The pose as an [`Iso`].
    #[inline(always)]
    pub fn iso(&self) -> Iso<T> {
        Iso {
            t: self.t,
            q: self.q,
        }
    }
}

impl From<&VertexSE3Expmap> for AdVertexSE3Expmap {
    fn from(v: &VertexSE3Expmap) -> Self {
        Self {
            t: v.0.translation(),
            q: v.0.rotation().quaternion().coords,
        }
    }
}

/// g2o's `VertexPointXYZ`: `p ⊞ δ = p + δ`.
#[derive(Clone, Copy, Debug, PartialEq, Vertex)]
#[vertex(dim = 3, oplus = point_xyz_oplus)]
pub struct AdPointXYZ<T = f64> {
    /// The point.
    pub p: Vector3<T>,
}

/// The additive update of [`AdPointXYZ`].
pub fn point_xyz_oplus<T: Real>(x: &mut AdPointXYZ<T>, d: &[T]) {
    x.p.x += d[0];
    x.p.y += d[1];
    x.p.z += d[2];
}

impl From<&VertexPointXYZ> for AdPointXYZ {
    fn from(v: &VertexPointXYZ) -> Self {
        Self { p: v.0 }
    }
}

// ---------------------------------------------------------------------------------------------
// Edges
// ---------------------------------------------------------------------------------------------

/// g2o's `EdgeSE3`: `e = toVectorMQT(Z⁻¹ Xᵢ⁻¹ Xⱼ)`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdVertexSE3, AdVertexSE3), dim = 6, error = Self::residual)]
pub struct AdEdgeSE3 {
    /// The two poses `(i, j)`.
    #[edge(ids)]
    pub ids: (VertexId<AdVertexSE3>, VertexId<AdVertexSE3>),
    /// Measured `Xᵢ⁻¹ Xⱼ`.
    #[edge(measurement)]
    pub z: SE3,
    /// Information, tangent order `(t, q.xyz)`.
    #[edge(information)]
    pub info: Matrix6<f64>,
    /// `Z⁻¹`, cached.
    pub z_inv: Rigid,
}

impl AdEdgeSE3 {
    /// The edge measuring `z` between `ids`.
    pub fn new(
        ids: (VertexId<AdVertexSE3>, VertexId<AdVertexSE3>),
        z: SE3,
        info: Matrix6<f64>,
    ) -> Self {
        Self {
            ids,
            z,
            info,
            z_inv: Rigid::new(&z.inverse()),
        }
    }

    fn residual<T: Real>(&self, a: &AdVertexSE3<T>, b: &AdVertexSE3<T>) -> SVector<T, 6> {
        let rel = a.iso().inverse_then(&b.iso());
        to_vector_mqt(&self.z_inv.then(&rel))
    }
}

/// g2o's `EdgeSE3Prior`: `e = toVectorMQT(Z⁻¹ X P)`, `P` the sensor offset.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdVertexSE3), dim = 6, error = Self::residual)]
pub struct AdEdgeSE3Prior {
    /// The pose.
    #[edge(ids)]
    pub ids: (VertexId<AdVertexSE3>,),
    /// The prior mean of `X P`.
    #[edge(measurement)]
    pub z: SE3,
    /// Information, tangent order `(t, q.xyz)`.
    #[edge(information)]
    pub info: Matrix6<f64>,
    /// `Z⁻¹`, cached.
    pub z_inv: Rigid,
    /// The sensor offset `P`.
    pub offset: Rigid,
}

impl AdEdgeSE3Prior {
    /// A prior `z` on `X · offset`.
    pub fn new(ids: (VertexId<AdVertexSE3>,), z: SE3, info: Matrix6<f64>, offset: &SE3) -> Self {
        Self {
            ids,
            z,
            info,
            z_inv: Rigid::new(&z.inverse()),
            offset: Rigid::new(offset),
        }
    }

    fn residual<T: Real>(&self, x: &AdVertexSE3<T>) -> SVector<T, 6> {
        to_vector_mqt(&self.z_inv.then(&x.iso()).then_const(&self.offset))
    }
}

/// g2o's `EdgeSE3PointXYZ`: `e = (X P)⁻¹ p − z`, `P` the sensor offset.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdVertexSE3, AdPointXYZ), dim = 3, error = Self::residual)]
pub struct AdEdgeSE3PointXYZ {
    /// The pose and the point.
    #[edge(ids)]
    pub ids: (VertexId<AdVertexSE3>, VertexId<AdPointXYZ>),
    /// The point measured in the sensor frame.
    #[edge(measurement)]
    pub z: Vector3<f64>,
    /// Information.
    #[edge(information)]
    pub info: Matrix3<f64>,
    /// `P⁻¹`, the inverse sensor offset.
    pub offset_inv: Rigid,
}

impl AdEdgeSE3PointXYZ {
    /// An observation `z` of the point through the sensor at `offset`.
    pub fn new(
        ids: (VertexId<AdVertexSE3>, VertexId<AdPointXYZ>),
        z: Vector3<f64>,
        info: Matrix3<f64>,
        offset: &SE3,
    ) -> Self {
        Self {
            ids,
            z,
            info,
            offset_inv: Rigid::new(&offset.inverse()),
        }
    }

    fn residual<T: Real>(&self, x: &AdVertexSE3<T>, p: &AdPointXYZ<T>) -> SVector<T, 3> {
        let y = x.iso().inverse_transform(&p.p);
        add_const(&self.offset_inv.transform(&y), &-self.z)
    }
}

/// g2o's `EdgeSE3Expmap`: `e = log(Tⱼ⁻¹ C Tᵢ)`, ordered `[ω; υ]`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(AdVertexSE3Expmap, AdVertexSE3Expmap), dim = 6, error = Self::residual)]
pub struct AdEdgeSE3Expmap {
    /// The two poses `(i, j)`.
    #[edge(ids)]
    pub ids: (VertexId<AdVertexSE3Expmap>, VertexId<AdVertexSE3Expmap>),
    /// The measurement `C ≈ Tⱼ Tᵢ⁻¹`.
    #[edge(measurement)]
    pub z: SE3,
    /// Information, tangent order `[ω; υ]`.
    #[edge(information)]
    pub info: Matrix6<f64>,
    /// `C` with its rotation matrix cached.
    pub c: Rigid,
}

impl AdEdgeSE3Expmap {
    /// The edge measuring `z ≈ Tⱼ Tᵢ⁻¹`.
    pub fn new(
        ids: (VertexId<AdVertexSE3Expmap>, VertexId<AdVertexSE3Expmap>),
        z: SE3,
        info: Matrix6<f64>,
    ) -> Self {
        Self {
            ids,
            z,
            info,
            c: Rigid::new(&z),
        }
    }

    fn residual<T: Real>(
        &self,
        a: &AdVertexSE3Expmap<T>,
        b: &AdVertexSE3Expmap<T>,
    ) -> SVector<T, 6> {
        se3_log(&b.iso().inverse_then(&self.c.then(&a.iso())))
    }
}
