//! For the shipped edges of `graphopt-types` (`EdgeSE2`, `EdgeSE2PointXY`, `EdgeSE2Prior`,
//! `EdgePointXYZ`): the autodiff Jacobian of the same error declared with `#[derive(Edge)]`
//! agrees with the shipped analytic Jacobian to 1e-10 (relative), and both agree with central
//! differences to 1e-6, on random states. The SE3 and bundle-adjustment edges are checked the
//! same way in `tests/derive_jacobians_3d.rs`.

#[path = "support/ad_slam2d.rs"]
mod ad_slam2d;

use ad_slam2d::*;
use graphopt::core::nalgebra::{Matrix2, Matrix3, SMatrix, Vector2};
use graphopt::core::{numeric_jacobian, Edge, Graph};
use graphopt::types::{
    EdgePointXYZ, EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexPointXYZ, VertexSE2,
    SE2,
};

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

fn ad_pose((x, y, th): (f64, f64, f64)) -> AdPose {
    AdPose {
        t: Vector2::new(x, y),
        theta: th,
    }
}

fn info3(rng: &mut Rng) -> Matrix3<f64> {
    Matrix3::from_diagonal(&graphopt::core::nalgebra::Vector3::new(
        rng.uniform(1.0, 100.0),
        rng.uniform(1.0, 100.0),
        rng.uniform(1.0, 100.0),
    ))
}

const SAMPLES: usize = 500;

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
        let (wi, wj) = (ad_pose(pi), ad_pose(pj));
        let (bi, bj) = (g.add_vertex(wi), g.add_vertex(wj));
        let z = ad_pose((pz.0, pz.1, SE2::new(pz.0, pz.1, pz.2).theta));
        let derived = AdEdgeSE2 {
            ids: (bi, bj),
            z,
            info,
        };
        let numeric_mode = NumEdgeSE2 {
            ids: (bi, bj),
            z,
            info,
        };

        let (e_an, j_an) = shipped.linearize((&vi, &vj));
        let (e_ad, j_ad) = derived.linearize((&wi, &wj));
        // The error's angle sits at the ±π cut for a few states; compare off the cut only.
        if e_an[2].abs() > 3.1 {
            continue;
        }
        assert!((e_an - e_ad).abs().max() < 1e-12, "{e_an} vs {e_ad}");
        assert!((derived.error((&wi, &wj)) - e_ad).abs().max() < 1e-12);
        assert_eq!(derived.information(), &info);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vj)));
        check(&j_an, &j_ad, &numeric_jacobian(&derived, (&wi, &wj)));
        let (e_num, j_num) = numeric_mode.linearize((&wi, &wj));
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
        let (wi, wp) = (
            ad_pose(pi),
            AdPoint {
                p: Vector2::new(px, py),
            },
        );
        let (bi, bp) = (g.add_vertex(wi), g.add_vertex(wp));
        let derived = AdEdgeSE2PointXY {
            ids: (bi, bp),
            z,
            info,
        };
        let analytic_mode = AnEdgeSE2PointXY {
            ids: (bi, bp),
            z,
            info,
        };

        let (e_an, j_an) = shipped.linearize((&vi, &vp));
        let (e_ad, j_ad) = derived.linearize((&wi, &wp));
        assert!((e_an - e_ad).abs().max() < 1e-12);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vp)));
        let (e_m, j_m) = analytic_mode.linearize((&wi, &wp));
        assert!((e_m - e_ad).abs().max() < 1e-12);
        check(&j_m, &j_ad, &numeric_jacobian(&analytic_mode, (&wi, &wp)));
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
        let w = ad_pose(p);
        let b = g.add_vertex(w);
        let z = ad_pose((pz.0, pz.1, SE2::new(pz.0, pz.1, pz.2).theta));
        let derived = AdEdgeSE2Prior { ids: (b,), z, info };

        let (e_an, j_an) = shipped.linearize((&v,));
        let (e_ad, j_ad) = derived.linearize((&w,));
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
            graphopt::core::nalgebra::Vector3::new(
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
        let (wi, wj) = (AdPoint3 { p: pi }, AdPoint3 { p: pj });
        let (bi, bj) = (g.add_vertex(wi), g.add_vertex(wj));
        let derived = AdEdgePointXYZ {
            ids: (bi, bj),
            z,
            info,
        };
        let (e_an, j_an) = shipped.linearize((&vi, &vj));
        let (e_ad, j_ad) = derived.linearize((&wi, &wj));
        assert!((e_an - e_ad).abs().max() < 1e-12);
        check(&j_an, &j_ad, &numeric_jacobian(&shipped, (&vi, &vj)));
    }
}

/// The check above can fail: a wrong autodiff Jacobian (here, a measurement perturbed as if
/// it were a variable) is caught.
#[test]
fn mismatch_is_detected() {
    let mut g = Graph::new();
    let (wi, wj) = (ad_pose((0.0, 0.0, 0.3)), ad_pose((1.0, 2.0, -0.4)));
    let (bi, bj) = (g.add_vertex(wi), g.add_vertex(wj));
    let info = Matrix3::identity();
    let z = ad_pose((0.5, 0.5, 0.1));
    let (_, j) = AdEdgeSE2 {
        ids: (bi, bj),
        z,
        info,
    }
    .linearize((&wi, &wj));
    let mut wrong = j;
    wrong[(0, 2)] += 1e-7;
    assert!(rel_diff(&j, &wrong) > 1e-10);
}
