//! Property suites, written once and run for every type (in this crate's tests and in users'):
//!
//! - [`check_manifold`]: `x ⊞ 0 = x`, `(x ⊞ δ) ⊟ x = δ`, `x ⊞ (y ⊟ x) = y`;
//! - [`check_exp_log`]: `log(exp(ξ)) = ξ` and `exp(log(T)) = T` on SE(3);
//! - [`check_edge_jacobian`]: an edge's `linearize` against central differences
//!   ([`graphopt_core::numeric_jacobian`]).
//!
//! Each check panics with a message naming the sample and the largest deviation, so it can be
//! called directly from a `#[test]`. Random samples come from [`random_se3`] with a seeded
//! generator, so failures reproduce.

use std::fmt::Debug;

use graphopt_core::{numeric_jacobian, Edge, VertexSet};
use nalgebra::{Vector3, Vector6};
use rand::Rng;

use crate::manifold::Manifold;
use crate::se3::{so3_exp, SE3};

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// Checks the manifold laws of `V` at every sample `x` and every increment `δ` (each of length
/// `V::DIM`, small enough to lie inside the chart), to absolute tolerance `tol` scaled by
/// `1 + ‖δ‖∞`:
///
/// 1. `(x ⊞ 0) ⊟ x = 0` (identity);
/// 2. `(x ⊞ δ) ⊟ x = δ` (`⊟` inverts `⊞`);
/// 3. `x ⊞ ((x ⊞ δ) ⊟ x) = x ⊞ δ`, compared through `⊟` (round trip through the chart);
/// 4. `(x ⊞ δ) ⊟ x ≠ 0` for `δ ≠ 0` (`⊞` moves the estimate).
///
/// # Panics
/// On the first violated law, with the sample, the increment and the deviation.
pub fn check_manifold<V: Manifold + Debug>(samples: &[V], deltas: &[Vec<f64>], tol: f64) {
    assert!(
        !samples.is_empty(),
        "check_manifold needs at least one sample"
    );
    let zero = vec![0.0; V::DIM];
    for x in samples {
        let mut x0 = x.clone();
        x0.oplus(&zero);
        let d0 = x0.ominus(x);
        let d0 = d0.as_ref();
        assert_eq!(
            d0.len(),
            V::DIM,
            "ominus returned {} values, DIM is {}",
            d0.len(),
            V::DIM
        );
        assert!(
            max_abs(d0) <= tol,
            "x ⊞ 0 ≠ x for x = {x:?}: (x ⊞ 0) ⊟ x = {d0:?}"
        );
        for d in deltas {
            assert_eq!(d.len(), V::DIM, "increment {d:?} has the wrong length");
            let scale = 1.0 + max_abs(d);
            let mut y = x.clone();
            y.oplus(d);
            let back = y.ominus(x);
            let back = back.as_ref();
            let err = max_diff(back, d);
            assert!(
                err <= tol * scale,
                "(x ⊞ δ) ⊟ x ≠ δ for x = {x:?}, δ = {d:?}: got {back:?} (deviation {err:e})"
            );
            let mut z = x.clone();
            z.oplus(back);
            let gap = z.ominus(&y);
            assert!(
                max_abs(gap.as_ref()) <= tol * scale,
                "x ⊞ (y ⊟ x) ≠ y for x = {x:?}, δ = {d:?}: deviation {gap:?}"
            );
            if max_abs(d) > 1e3 * tol {
                assert!(
                    max_abs(back) > 0.0,
                    "x ⊞ δ = x for x = {x:?}, δ = {d:?}: oplus ignored the increment"
                );
            }
        }
    }
}

/// Checks `log(exp(ξ)) = ξ` for every `ξ` (rotation angle below π) and `exp(log(T)) = T` for
/// every `T`, to tolerance `tol` (relative to `1 + ‖·‖∞`). `T` is compared through its action
/// on the unit axes, so `q` and `−q` are the same rotation.
///
/// # Panics
/// On the first violation.
pub fn check_exp_log(xis: &[Vector6<f64>], transforms: &[SE3], tol: f64) {
    for xi in xis {
        assert!(
            xi.fixed_rows::<3>(0).norm() < std::f64::consts::PI,
            "ξ = {xi:?}: rotation angle must be below π for log(exp(ξ)) = ξ"
        );
        let back = SE3::exp(xi).log();
        let err = (back - xi).amax();
        assert!(
            err <= tol * (1.0 + xi.amax()),
            "log(exp(ξ)) ≠ ξ for ξ = {xi:?}: got {back:?} (deviation {err:e})"
        );
    }
    for t in transforms {
        let back = SE3::exp(&t.log());
        let scale = 1.0 + t.translation().amax();
        let mut err = (back.translation() - t.translation()).amax() / scale;
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            let a = back.rotation() * axis;
            let b = t.rotation() * axis;
            err = err.max((a - b).amax());
        }
        assert!(
            err <= tol,
            "exp(log(T)) ≠ T for T = {t:?}: got {back:?} (deviation {err:e})"
        );
    }
}

/// Checks an edge's [`Edge::linearize`] against central differences at the estimates `x`:
/// the error must equal [`Edge::error`] and every Jacobian entry must match
/// [`numeric_jacobian`] to `tol · (1 + ‖J‖∞)`. Returns the largest deviation.
///
/// # Panics
/// If the error or the Jacobian differ beyond the tolerance, with both matrices.
pub fn check_edge_jacobian<Ed, const E: usize, const D: usize>(
    edge: &Ed,
    x: <Ed::Vertices as VertexSet>::Refs<'_>,
    tol: f64,
) -> f64
where
    Ed: Edge<E, D> + Debug,
{
    let (e, jac) = edge.linearize(x);
    let e_ref = edge.error(x);
    let e_err = (e - e_ref).amax();
    assert!(
        e_err <= tol * (1.0 + e_ref.amax()),
        "linearize's error {e:?} differs from error() {e_ref:?} for {edge:?}"
    );
    let num = numeric_jacobian(edge, x);
    let dev = (jac - num).amax();
    assert!(
        dev <= tol * (1.0 + num.amax()),
        "analytic Jacobian differs from central differences by {dev:e} for {edge:?}\n\
         analytic: {jac}\nnumeric: {num}"
    );
    dev
}

/// A random rigid transform: translation uniform in `[−translation, translation]³`, rotation
/// about a uniformly random axis by an angle uniform in `[0, max_angle]`.
pub fn random_se3(rng: &mut impl Rng, translation: f64, max_angle: f64) -> SE3 {
    let t = Vector3::new(
        rng.gen_range(-1.0..=1.0),
        rng.gen_range(-1.0..=1.0),
        rng.gen_range(-1.0..=1.0),
    ) * translation;
    SE3::new(
        t,
        so3_exp(&(random_unit_vector(rng) * rng.gen_range(0.0..=max_angle))),
    )
}

/// A uniformly random unit vector.
pub fn random_unit_vector(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.gen_range(-1.0..=1.0),
            rng.gen_range(-1.0..=1.0),
            rng.gen_range(-1.0..=1.0),
        );
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// `count` random increments of length `dim` with entries uniform in `[−scale, scale]`,
/// plus the unit-direction increments `scale · eₖ`.
pub fn random_deltas(rng: &mut impl Rng, dim: usize, count: usize, scale: f64) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = (0..dim)
        .map(|k| {
            let mut d = vec![0.0; dim];
            d[k] = scale;
            d
        })
        .collect();
    out.extend((0..count).map(|_| (0..dim).map(|_| rng.gen_range(-scale..=scale)).collect()));
    out
}
