//! For the shipped 3D and bundle-adjustment edges of `graphopt-types` (`EdgeSE3`,
//! `EdgeSE3Prior`, `EdgeSE3PointXYZ`, `EdgeSE3Expmap`, `EdgeProjectXYZ2UV`,
//! `EdgeProjectXYZ2UVU`, `EdgeBalProjection`): the analytic Jacobian (`Edge::linearize`) agrees
//! with the autodiff of the very same error function (`linearize_autodiff`: jets through the
//! edge's `residual::<T>`, the vertices lifted by their seeded `⊞`) to 1e-10 (relative to
//! `max(1, max |J|)`), and both agree with central differences to 1e-6, on 500 random states
//! per edge. A user edge derived with `#[derive(Edge)]` on the shipped `VertexSE3` gives the
//! same linearization, and the seeded lifts of every shipped 3D vertex equal the generic
//! default (`lift`, then `oplus_lifted` on jets).
//!
//! Half of the states are fully random; the other half are near-consistent (the measurement
//! equals the prediction up to `exp(ξ)`, `|ξᵢ| ≤ s`, or a BAL rotation vector of norm `s`), with
//! `s` cycling through `0`, `1e-7`, `1e-4`, `4e-3`, `2e-2`, `0.3`, so that both sides of the
//! Taylor-series switch of `exp`/`log` (at `SMALL_ANGLE = 1e-2`) are exercised: states near
//! convergence are the ones an optimizer linearizes most.
//!
//! Skipped states, as the 2D test skips the ±π cut of the angle:
//! - quaternion-chart errors (`EdgeSE3`, `EdgeSE3Prior`): `|D.q.w| < 1e-3`, where the sign
//!   choice `D.q.w ≥ 0` flips the error (a rotation of `D` within ≈ 2·10⁻³ rad of π);
//! - `EdgeSE3Expmap`: an error rotation angle above `π − 1e-2`, where `log` jumps to the
//!   antipodal rotation vector;
//! - `EdgeBalProjection`: a camera rotation vector of norm above `π − 1e-2` (the same cut of
//!   `Log` in the camera update).
//!
//! Projection states put the point in front of the camera (`z ∈ [1, 10]` for the pinhole,
//! `Pz ∈ [−10, −2]` for BAL's camera looking down −z).

use std::cell::Cell;

use graphopt::core::autodiff::lift_seeded_default;
use graphopt::core::nalgebra::{
    Matrix2, Matrix3, Matrix6, Quaternion, SMatrix, SVector, UnitQuaternion, Vector2, Vector3,
    Vector6,
};
use graphopt::core::{numeric_jacobian, AutoDiffVertex, Graph, Jet, Real, VertexId};
use graphopt::types::se3::so3_log as so3_log_f64;
use graphopt::types::se3::{quat_coords, SE3 as GenericSE3};
use graphopt::types::{
    CameraParameters, EdgeBalProjection, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU, EdgeSE3,
    EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior, VertexBalCamera, VertexPointXYZ, VertexSE3,
    VertexSE3Expmap, SE3,
};
use graphopt::Edge;

const SAMPLES: usize = 500;
/// Analytic vs autodiff, relative.
const TOL_AD: f64 = 1e-10;
/// Either vs central differences, relative.
const TOL_NUM: f64 = 1e-6;

/// xorshift64*: deterministic states with no extra dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
    fn vec3(&mut self, lo: f64, hi: f64) -> Vector3<f64> {
        Vector3::new(
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        )
    }
    /// A rotation uniform on SO(3) (rejection sampling in the unit 4-ball).
    fn rotation(&mut self) -> UnitQuaternion<f64> {
        loop {
            let q = Quaternion::new(
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            );
            let n = q.norm();
            if (0.1..=1.0).contains(&n) {
                return UnitQuaternion::new_normalize(q);
            }
        }
    }
    fn pose(&mut self) -> SE3 {
        SE3::new(self.vec3(-10.0, 10.0), self.rotation())
    }
    fn info6(&mut self) -> Matrix6<f64> {
        Matrix6::from_diagonal(&Vector6::from_fn(|_, _| self.uniform(1.0, 100.0)))
    }
}

/// Sizes of the small transforms of near-consistent states: exactly consistent, then across
/// the series switch of `exp`/`log` at `SMALL_ANGLE = 10⁻²` (and `½ SMALL_ANGLE` for the
/// quaternion norm of `Log`), up to a plain random-walk residual.
const SMALL_SCALES: [f64; 6] = [0.0, 1e-7, 1e-4, 4e-3, 2e-2, 0.3];

impl Rng {
    /// `exp(ξ)` with every coordinate of `ξ` uniform in `[−s, s]`.
    fn near_identity(&mut self, s: f64) -> SE3 {
        SE3::exp(&Vector6::from_fn(|_, _| self.uniform(-s, s)))
    }
    /// The size of the small transform for sample `k`: `None` (a fully random state) for even
    /// `k`, one of [`SMALL_SCALES`] in turn for odd `k`.
    fn small_scale(k: usize) -> Option<f64> {
        (k % 2 == 1).then(|| SMALL_SCALES[(k / 2) % SMALL_SCALES.len()])
    }
}

fn rel_diff<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    (a - b).abs().max() / a.abs().max().max(1.0)
}

/// The largest deviations seen by one test, printed at its end (`--nocapture`).
struct Worst {
    name: &'static str,
    checked: Cell<usize>,
    skipped: Cell<usize>,
    an_ad: Cell<f64>,
    an_num: Cell<f64>,
    ad_num: Cell<f64>,
}

impl Worst {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            checked: Cell::new(0),
            skipped: Cell::new(0),
            an_ad: Cell::new(0.0),
            an_num: Cell::new(0.0),
            ad_num: Cell::new(0.0),
        }
    }

    fn bump(cell: &Cell<f64>, v: f64) -> f64 {
        cell.set(cell.get().max(v));
        v
    }

    /// Errors equal; analytic ≈ autodiff to [`TOL_AD`]; both ≈ each numeric Jacobian to
    /// [`TOL_NUM`].
    #[track_caller]
    fn check<const E: usize, const D: usize>(
        &self,
        (e_an, j_an): &(SVector<f64, E>, SMatrix<f64, E, D>),
        (e_ad, j_ad): &(SVector<f64, E>, SMatrix<f64, E, D>),
        numeric: &[SMatrix<f64, E, D>],
    ) {
        let de = (e_an - e_ad).abs().max() / e_an.abs().max().max(1.0);
        assert!(de < 1e-12, "errors differ\n{e_an}{e_ad}");
        let d = Self::bump(&self.an_ad, rel_diff(j_an, j_ad));
        assert!(d < TOL_AD, "analytic vs autodiff: {d:e}\n{j_an}{j_ad}");
        for n in numeric {
            let d = Self::bump(&self.an_num, rel_diff(j_an, n));
            assert!(d < TOL_NUM, "analytic vs numeric: {d:e}\n{j_an}{n}");
            let d = Self::bump(&self.ad_num, rel_diff(j_ad, n));
            assert!(d < TOL_NUM, "autodiff vs numeric: {d:e}\n{j_ad}{n}");
        }
        self.checked.set(self.checked.get() + 1);
    }

    fn skip(&self) {
        self.skipped.set(self.skipped.get() + 1);
    }
}

impl Drop for Worst {
    fn drop(&mut self) {
        if std::thread::panicking() {
            return;
        }
        eprintln!(
            "{}: {} states ({} skipped), max rel. deviation analytic–autodiff {:.1e}, \
             analytic–numeric {:.1e}, autodiff–numeric {:.1e}",
            self.name,
            self.checked.get(),
            self.skipped.get(),
            self.an_ad.get(),
            self.an_num.get(),
            self.ad_num.get()
        );
        assert!(
            self.checked.get() >= SAMPLES * 9 / 10,
            "{}: too many states skipped",
            self.name
        );
    }
}

/// `|w|` of the quaternion of a transform.
fn abs_w(t: &SE3) -> f64 {
    t.rotation().w.abs()
}

#[test]
fn edge_se3_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeSE3");
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for k in 0..SAMPLES {
        let (xi, xj) = (rng.pose(), rng.pose());
        let z = match Rng::small_scale(k) {
            Some(s) => xi.inverse() * xj * rng.near_identity(s),
            None => rng.pose(),
        };
        let info = rng.info6();
        if abs_w(&(z.inverse() * xi.inverse() * xj)) < 1e-3 {
            worst.skip();
            continue;
        }
        let mut g = Graph::new();
        let (vi, vj) = (VertexSE3(xi), VertexSE3(xj));
        let shipped = EdgeSE3::new(g.add_vertex(vi), g.add_vertex(vj), z, info);
        let user = UserSE3 {
            ids: shipped.ids,
            z: shipped.clone(),
            info,
        };
        let ad = shipped.linearize_autodiff((&vi, &vj));
        let by_derive = user.linearize((&vi, &vj));
        assert_eq!(by_derive.0, ad.0);
        assert!(rel_diff(&by_derive.1, &ad.1) < 1e-14);
        worst.check(
            &shipped.linearize((&vi, &vj)),
            &ad,
            &[numeric_jacobian(&shipped, (&vi, &vj))],
        );
    }
}

#[test]
fn edge_se3_prior_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeSE3Prior");
    let mut rng = Rng(0x94D0_49BB_1331_11EB);
    for k in 0..SAMPLES {
        let (x, offset) = (rng.pose(), rng.pose());
        let z = match Rng::small_scale(k) {
            Some(s) => x * offset * rng.near_identity(s),
            None => rng.pose(),
        };
        let info = rng.info6();
        if abs_w(&(z.inverse() * x * offset)) < 1e-3 {
            worst.skip();
            continue;
        }
        let mut g = Graph::new();
        let v = VertexSE3(x);
        let shipped = EdgeSE3Prior::new(g.add_vertex(v), z, info, 0, offset);
        worst.check(
            &shipped.linearize((&v,)),
            &shipped.linearize_autodiff((&v,)),
            &[numeric_jacobian(&shipped, (&v,))],
        );
    }
}

#[test]
fn edge_se3_point_xyz_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeSE3PointXYZ");
    let mut rng = Rng(0xBF58_476D_1CE4_E5B9);
    for _ in 0..SAMPLES {
        let (x, offset) = (rng.pose(), rng.pose());
        let (p, z) = (rng.vec3(-20.0, 20.0), rng.vec3(-5.0, 5.0));
        let info = Matrix3::new(3.0, 0.1, 0.2, 0.1, 2.0, 0.3, 0.2, 0.3, 1.0);
        let mut g = Graph::new();
        let (v, vp) = (VertexSE3(x), VertexPointXYZ(p));
        let shipped = EdgeSE3PointXYZ::new(g.add_vertex(v), g.add_vertex(vp), z, info, 0, offset);
        worst.check(
            &shipped.linearize((&v, &vp)),
            &shipped.linearize_autodiff((&v, &vp)),
            &[numeric_jacobian(&shipped, (&v, &vp))],
        );
    }
}

#[test]
fn edge_se3_expmap_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeSE3Expmap");
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    for k in 0..SAMPLES {
        let (ti, tj) = (rng.pose(), rng.pose());
        let c = match Rng::small_scale(k) {
            Some(s) => tj * rng.near_identity(s) * ti.inverse(),
            None => rng.pose(),
        };
        let info = rng.info6();
        let (vi, vj) = (VertexSE3Expmap(ti), VertexSE3Expmap(tj));
        let mut g = Graph::new();
        let shipped = EdgeSE3Expmap::new(g.add_vertex(vi), g.add_vertex(vj), c, info);
        let e = shipped.error((&vi, &vj));
        if e.fixed_rows::<3>(0).norm() > std::f64::consts::PI - 1e-2 {
            worst.skip();
            continue;
        }
        worst.check(
            &shipped.linearize((&vi, &vj)),
            &shipped.linearize_autodiff((&vi, &vj)),
            &[numeric_jacobian(&shipped, (&vi, &vj))],
        );
    }
}

/// A pinhole with distinct focal lengths, so that `fx` and `fy` are not confused.
fn camera() -> CameraParameters {
    CameraParameters {
        fx: 520.0,
        fy: 480.0,
        cx: 320.0,
        cy: 240.0,
        baseline: 0.12,
    }
}

/// A world-to-camera pose and a world point in front of it (camera depth in `[1, 10]`).
fn pose_and_point(rng: &mut Rng) -> (SE3, Vector3<f64>) {
    let t = rng.pose();
    let pc = Vector3::new(
        rng.uniform(-3.0, 3.0),
        rng.uniform(-3.0, 3.0),
        rng.uniform(1.0, 10.0),
    );
    (t, t.inverse_transform(&pc))
}

#[test]
fn edge_project_xyz2uv_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeProjectXYZ2UV");
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    for _ in 0..SAMPLES {
        let (t, x) = pose_and_point(&mut rng);
        let z = Vector2::new(rng.uniform(0.0, 640.0), rng.uniform(0.0, 480.0));
        let info = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let (vx, vt) = (VertexPointXYZ(x), VertexSE3Expmap(t));
        let mut g = Graph::new();
        let shipped =
            EdgeProjectXYZ2UV::new(g.add_vertex(vx), g.add_vertex(vt), z, info, 0, camera());
        worst.check(
            &shipped.linearize((&vx, &vt)),
            &shipped.linearize_autodiff((&vx, &vt)),
            &[numeric_jacobian(&shipped, (&vx, &vt))],
        );
    }
}

#[test]
fn edge_project_xyz2uvu_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeProjectXYZ2UVU");
    let mut rng = Rng(0x6A09_E667_F3BC_C909);
    for _ in 0..SAMPLES {
        let (t, x) = pose_and_point(&mut rng);
        let z = Vector3::new(
            rng.uniform(0.0, 640.0),
            rng.uniform(0.0, 480.0),
            rng.uniform(0.0, 640.0),
        );
        let info = Matrix3::new(2.0, 0.3, 0.1, 0.3, 1.0, 0.2, 0.1, 0.2, 1.5);
        let (vx, vt) = (VertexPointXYZ(x), VertexSE3Expmap(t));
        let mut g = Graph::new();
        let shipped =
            EdgeProjectXYZ2UVU::new(g.add_vertex(vx), g.add_vertex(vt), z, info, 0, camera());
        worst.check(
            &shipped.linearize((&vx, &vt)),
            &shipped.linearize_autodiff((&vx, &vt)),
            &[numeric_jacobian(&shipped, (&vx, &vt))],
        );
    }
}

#[test]
fn edge_bal_projection_autodiff_matches_analytic_and_numeric() {
    let worst = Worst::new("EdgeBalProjection");
    let mut rng = Rng(0xBB67_AE85_84CA_A73B);
    for k in 0..SAMPLES {
        let mut r = so3_log_f64(&rng.rotation());
        if let Some(s) = Rng::small_scale(k) {
            r = r.normalize() * s;
        }
        let rot = UnitQuaternion::from_scaled_axis(r);
        if r.norm() > std::f64::consts::PI - 1e-2 {
            worst.skip();
            continue;
        }
        let t = rng.vec3(-5.0, 5.0);
        let (f, k1, k2) = (
            rng.uniform(300.0, 800.0),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.1, 0.1),
        );
        let pc = Vector3::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(-10.0, -2.0),
        );
        let x = rot.inverse() * (pc - t);
        let z = Vector2::new(rng.uniform(-500.0, 500.0), rng.uniform(-500.0, 500.0));
        let (vc, vx) = (VertexBalCamera::new(r, t, f, k1, k2), VertexPointXYZ(x));
        let mut g = Graph::new();
        let shipped = EdgeBalProjection::new(g.add_vertex(vc), g.add_vertex(vx), z);
        assert_eq!(shipped.information(), &Matrix2::identity());
        worst.check(
            &shipped.linearize((&vc, &vx)),
            &shipped.linearize_autodiff((&vc, &vx)),
            &[numeric_jacobian(&shipped, (&vc, &vx))],
        );
    }
}

/// Largest difference, relative to `max(1, |value|)`, between two jets' values and lanes.
fn jet_diff<const N: usize>(a: &Jet<N, true>, b: &Jet<N, true>) -> f64 {
    let scale = b.re.abs().max(1.0);
    a.eps()
        .iter()
        .zip(b.eps())
        .fold((a.re - b.re).abs(), |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn se3_jet_diff<const N: usize>(a: &GenericSE3<Jet<N, true>>, b: &GenericSE3<Jet<N, true>>) -> f64 {
    let (ta, tb) = (a.translation(), b.translation());
    let (qa, qb) = (quat_coords(a.rotation()), quat_coords(b.rotation()));
    (0..3)
        .map(|i| jet_diff(&ta[i], &tb[i]))
        .chain((0..4).map(|i| jet_diff(&qa[i], &qb[i])))
        .fold(0.0, f64::max)
}

/// The seeded lifts of the shipped 3D vertices (their first-order `⊞` at zero, set lane by
/// lane) equal the generic default: `lift`, then `oplus_lifted` (with its re-normalization) on
/// seeded jets, for random estimates, at a lane offset.
#[test]
fn seeded_lifts_match_the_generic_default() {
    let mut rng = Rng(0x3C6E_F372_FE94_F82B);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let x = rng.pose();
        let v = VertexSE3(x);
        let d = se3_jet_diff(
            &v.lift_seeded::<14, 6, true>(5),
            &lift_seeded_default::<_, 14, 6, true>(&v, 5),
        );
        worst = worst.max(d);
        let e = VertexSE3Expmap(x);
        let d = se3_jet_diff(
            &e.lift_seeded::<14, 6, true>(5),
            &lift_seeded_default::<_, 14, 6, true>(&e, 5),
        );
        worst = worst.max(d);
        let p = VertexPointXYZ(x.translation());
        let (a, b) = (
            p.lift_seeded::<5, 3, true>(2),
            lift_seeded_default::<_, 5, 3, true>(&p, 2),
        );
        worst = worst.max((0..3).map(|i| jet_diff(&a[i], &b[i])).fold(0.0, f64::max));

        let r = so3_log_f64(&rng.rotation()) * 0.95;
        let c = VertexBalCamera::new(r, x.translation(), 500.0, 0.1, 0.01);
        let (a, b) = (
            c.lift_seeded::<12, 9, true>(3),
            lift_seeded_default::<_, 12, 9, true>(&c, 3),
        );
        let mut d = 0.0f64;
        for i in 0..3 {
            d = d.max(jet_diff(&a.rotation_vector()[i], &b.rotation_vector()[i]));
            d = d.max(jet_diff(&a.translation()[i], &b.translation()[i]));
            for j in 0..3 {
                d = d.max(jet_diff(
                    &a.rotation_matrix()[(i, j)],
                    &b.rotation_matrix()[(i, j)],
                ));
            }
        }
        d = d.max(jet_diff(&a.focal_length(), &b.focal_length()));
        d = d.max(jet_diff(&a.distortion().0, &b.distortion().0));
        d = d.max(jet_diff(&a.distortion().1, &b.distortion().1));
        assert!(d < 1e-12, "BAL camera: seeded lift differs by {d:e}");
        worst = worst.max(d);
    }
    assert!(
        worst < 1e-12,
        "seeded lift differs from the default by {worst:e}"
    );
}

/// A user's autodiff edge on the shipped `VertexSE3`, reusing the shipped error.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE3, VertexSE3), dim = 6, error = Self::residual)]
struct UserSE3 {
    #[edge(ids)]
    ids: (VertexId<VertexSE3>, VertexId<VertexSE3>),
    #[edge(measurement)]
    z: EdgeSE3,
    #[edge(information)]
    info: Matrix6<f64>,
}

impl UserSE3 {
    fn residual<T: Real>(&self, a: &GenericSE3<T>, b: &GenericSE3<T>) -> SVector<T, 6> {
        self.z.residual(a, b)
    }
}

/// The check above can fail: the Jacobian of `EdgeSE3` with its two vertex blocks swapped (an
/// autodiff that ordered its vertices wrongly) is rejected.
#[test]
#[should_panic(expected = "analytic vs autodiff")]
fn mismatch_is_detected() {
    let worst = Worst::new("mismatch");
    let mut rng = Rng(0xA54F_F53A_5F1D_36F1);
    let (xi, xj, z) = (rng.pose(), rng.pose(), rng.pose());
    let mut g = Graph::new();
    let (vi, vj) = (VertexSE3(xi), VertexSE3(xj));
    let info = Matrix6::identity();
    let shipped = EdgeSE3::new(g.add_vertex(vi), g.add_vertex(vj), z, info);
    let (e, j) = shipped.linearize_autodiff((&vi, &vj));
    let mut swapped = j;
    swapped.columns_mut(0, 6).copy_from(&j.columns(6, 6));
    swapped.columns_mut(6, 6).copy_from(&j.columns(0, 6));
    worst.check(&shipped.linearize((&vi, &vj)), &(e, swapped), &[]);
}
