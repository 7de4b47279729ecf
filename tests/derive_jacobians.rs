//! The shipped 2D edges of `graphopt-types` (`EdgeSE2`, `EdgeSE2PointXY`, `EdgeSE2Prior`,
//! `EdgePointXYZ`): the analytic Jacobian (`Edge::linearize`) agrees with the autodiff of the
//! very same error function (`linearize_autodiff`, jets through `residual::<T>`) to 1e-10
//! (relative), and both agree with central differences to 1e-6, on random states. The same
//! error used by user edges declared with `#[derive(Edge)]` on the shipped vertices, in all
//! three Jacobian modes, gives the same linearization. The SE3 and bundle-adjustment edges are
//! checked the same way in `tests/derive_jacobians_3d.rs`.

use graphopt::core::nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};
use graphopt::core::{numeric_jacobian, Graph, Real, VertexId};
use graphopt::types::se2::SE2 as GenericSE2;
use graphopt::types::{
    EdgePointXYZ, EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexPointXYZ, VertexSE2,
    SE2,
};
use graphopt::Edge;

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
    fn pose(&mut self) -> (f64, f64, f64) {
        (
            self.uniform(-10.0, 10.0),
            self.uniform(-10.0, 10.0),
            self.uniform(-3.1, 3.1),
        )
    }
}

fn rel_diff<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    (a - b).abs().max() / a.abs().max().max(1.0)
}

#[track_caller]
fn check<const R: usize, const C: usize>(
    analytic: &SMatrix<f64, R, C>,
    autodiff: &SMatrix<f64, R, C>,
    numeric: &SMatrix<f64, R, C>,
) {
    assert!(
        rel_diff(analytic, autodiff) < 1e-10,
        "analytic vs autodiff\n{analytic}{autodiff}"
    );
    assert!(
        rel_diff(analytic, numeric) < 1e-6,
        "analytic vs numeric\n{analytic}{numeric}"
    );
    assert!(
        rel_diff(autodiff, numeric) < 1e-6,
        "autodiff vs numeric\n{autodiff}{numeric}"
    );
}

fn info3(rng: &mut Rng) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(
        rng.uniform(1.0, 100.0),
        rng.uniform(1.0, 100.0),
        rng.uniform(1.0, 100.0),
    ))
}

const SAMPLES: usize = 500;

/// A user's autodiff edge on the shipped `VertexSE2`, reusing the shipped error.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE2, VertexSE2), dim = 3, error = Self::residual)]
struct UserSE2 {
    #[edge(ids)]
    ids: (VertexId<VertexSE2>, VertexId<VertexSE2>),
    #[edge(measurement)]
    z: EdgeSE2,
    #[edge(information)]
    info: Matrix3<f64>,
}

impl UserSE2 {
    fn residual<T: Real>(&self, a: &GenericSE2<T>, b: &GenericSE2<T>) -> SVector<T, 3> {
        self.z.residual(a, b)
    }
}

/// The same edge on block-sparse jets (`jacobian = "autodiff-sparse"`).
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE2, VertexSE2), dim = 3, error = Self::residual, jacobian = "autodiff-sparse")]
struct UserSE2Sparse {
    #[edge(ids)]
    ids: (VertexId<VertexSE2>, VertexId<VertexSE2>),
    #[edge(measurement)]
    z: EdgeSE2,
    #[edge(information)]
    info: Matrix3<f64>,
}

impl UserSE2Sparse {
    #[inline(always)]
    fn residual<T: Real>(&self, a: &GenericSE2<T>, b: &GenericSE2<T>) -> SVector<T, 3> {
        self.z.residual(a, b)
    }
}

/// The same edge with `jacobian = "numeric"`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE2, VertexSE2), dim = 3, error = Self::residual, jacobian = "numeric")]
struct NumSE2 {
    #[edge(ids)]
    ids: (VertexId<VertexSE2>, VertexId<VertexSE2>),
    #[edge(measurement)]
    z: EdgeSE2,
    #[edge(information)]
    info: Matrix3<f64>,
}

impl NumSE2 {
    fn residual(&self, a: &VertexSE2, b: &VertexSE2) -> SVector<f64, 3> {
        self.z.residual(&a.0, &b.0)
    }
}

/// `EdgeSE2PointXY` with `jacobian = "analytic"` on the shipped vertices, its blocks taken
/// from the shipped analytic Jacobian.
#[derive(Clone, Debug, Edge)]
#[edge(
    vertices(VertexSE2, VertexPointXY),
    dim = 2,
    error = Self::residual,
    jacobian = "analytic",
    jacobians = Self::jacobians
)]
struct AnSE2PointXY {
    #[edge(ids)]
    ids: (VertexId<VertexSE2>, VertexId<VertexPointXY>),
    #[edge(measurement)]
    z: EdgeSE2PointXY,
    #[edge(information)]
    info: Matrix2<f64>,
}

impl AnSE2PointXY {
    fn residual(&self, a: &VertexSE2, p: &VertexPointXY) -> SVector<f64, 2> {
        self.z.residual(&a.0, &p.0)
    }
    fn jacobians(&self, a: &VertexSE2, p: &VertexPointXY) -> (SMatrix<f64, 2, 3>, Matrix2<f64>) {
        let (_, j) = self.z.linearize((a, p));
        (
            j.fixed_columns::<3>(0).into_owned(),
            j.fixed_columns::<2>(3).into_owned(),
        )
    }
}

#[test]
fn edge_se2_autodiff_matches_analytic_and_numeric() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for _ in 0..SAMPLES {
        let (pi, pj, pz) = (rng.pose(), rng.pose(), rng.pose());
        let info = info3(&mut rng);
        let mut g = Graph::new();
        let (vi, vj) = (
            VertexSE2::new(pi.0, pi.1, pi.2),
            VertexSE2::new(pj.0, pj.1, pj.2),
        );
        let (ai, aj) = (g.add_vertex(vi), g.add_vertex(vj));
        let shipped = EdgeSE2::new(ai, aj, SE2::new(pz.0, pz.1, pz.2), info);
        let user = UserSE2 {
            ids: (ai, aj),
            z: shipped.clone(),
            info,
        };
        let numeric_mode = NumSE2 {
            ids: (ai, aj),
            z: shipped.clone(),
            info,
        };
        let (e_an, j_an) = shipped.linearize((&vi, &vj));
        let (e_ad, j_ad) = shipped.linearize_autodiff((&vi, &vj));
        // The error's angle sits at the ±π cut for a few states; compare off the cut only.
        if e_an[2].abs() > 3.1 {
            continue;
        }
        assert!((e_an - e_ad).abs().max() < 1e-12, "{e_an} vs {e_ad}");
        assert_eq!(user.information(), &info);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vj)));
        let (e_user, j_user) = user.linearize((&vi, &vj));
        assert!((e_user - e_ad).abs().max() < 1e-12);
        assert!(rel_diff(&j_user, &j_ad) < 1e-14, "{j_user}{j_ad}");
        let sparse = UserSE2Sparse {
            ids: (ai, aj),
            z: shipped.clone(),
            info,
        };
        let (e_sparse, j_sparse) = sparse.linearize((&vi, &vj));
        assert_eq!(e_sparse, e_user);
        assert!(rel_diff(&j_sparse, &j_user) < 1e-14, "{j_sparse}{j_user}");
        let (e_num, j_num) = numeric_mode.linearize((&vi, &vj));
        assert!((e_num - e_ad).abs().max() < 1e-12);
        check(&j_an, &j_ad, &j_num);
    }
}

#[test]
fn edge_se2_point_xy_autodiff_matches_analytic_and_numeric() {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    for _ in 0..SAMPLES {
        let pi = rng.pose();
        let (px, py) = (rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0));
        let z = Vector2::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
        let info = Matrix2::new(4.0, 0.5, 0.5, 2.0);
        let mut g = Graph::new();
        let (vi, vp) = (VertexSE2::new(pi.0, pi.1, pi.2), VertexPointXY::new(px, py));
        let (ai, ap) = (g.add_vertex(vi), g.add_vertex(vp));
        let shipped = EdgeSE2PointXY::new(ai, ap, z, info);
        let analytic_mode = AnSE2PointXY {
            ids: (ai, ap),
            z: shipped.clone(),
            info,
        };
        let (e_an, j_an) = shipped.linearize((&vi, &vp));
        let (e_ad, j_ad) = shipped.linearize_autodiff((&vi, &vp));
        assert!((e_an - e_ad).abs().max() < 1e-12);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vp)));
        let (e_m, j_m) = analytic_mode.linearize((&vi, &vp));
        assert!((e_m - e_ad).abs().max() < 1e-12);
        check(&j_m, &j_ad, &numeric_jacobian(&analytic_mode, (&vi, &vp)));
    }
}

#[test]
fn edge_se2_prior_autodiff_matches_analytic_and_numeric() {
    let mut rng = Rng(0x94D0_49BB_1331_11EB);
    for _ in 0..SAMPLES {
        let (p, pz) = (rng.pose(), rng.pose());
        let info = info3(&mut rng);
        let mut g = Graph::new();
        let v = VertexSE2::new(p.0, p.1, p.2);
        let a = g.add_vertex(v);
        let shipped = EdgeSE2Prior::new(a, SE2::new(pz.0, pz.1, pz.2), info);
        let (e_an, j_an) = shipped.linearize((&v,));
        let (e_ad, j_ad) = shipped.linearize_autodiff((&v,));
        if e_an[2].abs() > 3.1 {
            continue;
        }
        assert!((e_an - e_ad).abs().max() < 1e-12, "{e_an} vs {e_ad}");
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&v,)));
    }
}

#[test]
fn edge_point_xyz_autodiff_matches_analytic_and_numeric() {
    let mut rng = Rng(0xBF58_476D_1CE4_E5B9);
    for _ in 0..SAMPLES {
        let mut v3 = || {
            Vector3::new(
                rng.uniform(-9.0, 9.0),
                rng.uniform(-9.0, 9.0),
                rng.uniform(-9.0, 9.0),
            )
        };
        let (pi, pj, z) = (v3(), v3(), v3());
        let info = Matrix3::new(3.0, 0.1, 0.2, 0.1, 2.0, 0.3, 0.2, 0.3, 1.0);
        let mut g = Graph::new();
        let (vi, vj) = (VertexPointXYZ(pi), VertexPointXYZ(pj));
        let (ai, aj) = (g.add_vertex(vi), g.add_vertex(vj));
        let shipped = EdgePointXYZ::new(ai, aj, z, info);
        let (e_an, j_an) = shipped.linearize((&vi, &vj));
        let (e_ad, j_ad) = shipped.linearize_autodiff((&vi, &vj));
        assert!((e_an - e_ad).abs().max() < 1e-12);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vj)));
    }
}

/// The seeded lifts of the 2D vertices (set lane by lane) equal the generic default
/// (`lift`, then `oplus_lifted` on seeded jets).
#[test]
fn seeded_lifts_match_the_generic_default() {
    use graphopt::core::autodiff::lift_seeded_default;
    use graphopt::core::AutoDiffVertex;
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    for _ in 0..100 {
        let p = rng.pose();
        let v = VertexSE2::new(p.0, p.1, p.2);
        let (a, b) = (
            v.lift_seeded::<7, 3, true>(2),
            lift_seeded_default::<_, 7, 3, true>(&v, 2),
        );
        for (x, y) in a.to_vector().iter().zip(b.to_vector().iter()) {
            assert_eq!(x.re, y.re);
            assert_eq!(x.eps(), y.eps());
        }
        let q = VertexPointXY::new(p.0, p.1);
        let (a, b) = (
            q.lift_seeded::<4, 2, true>(1),
            lift_seeded_default::<_, 4, 2, true>(&q, 1),
        );
        for (x, y) in a.iter().zip(b.iter()) {
            assert_eq!((x.re, x.eps()), (y.re, y.eps()));
        }
    }
}

/// The check above can fail: a wrong autodiff Jacobian (one entry off by 1e-7) is caught.
#[test]
fn mismatch_is_detected() {
    let mut g = Graph::new();
    let (wi, wj) = (
        VertexSE2::new(0.0, 0.0, 0.3),
        VertexSE2::new(1.0, 2.0, -0.4),
    );
    let (bi, bj) = (g.add_vertex(wi), g.add_vertex(wj));
    let e = EdgeSE2::new(bi, bj, SE2::new(0.5, 0.5, 0.1), Matrix3::identity());
    let (_, j) = e.linearize_autodiff((&wi, &wj));
    let mut wrong = j;
    wrong[(0, 2)] += 1e-7;
    assert!(rel_diff(&j, &wrong) > 1e-10);
}
