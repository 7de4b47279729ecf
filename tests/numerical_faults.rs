//! Numerical faults mid-optimization, with custom edges defined here as a user would: errors
//! that become NaN or infinite outside a region of the state (`ln x` and `√x` for `x < 0`,
//! `1/x` at 0), and a Jacobian that is NaN where the error is finite. Levenberg-Marquardt must
//! reject steps into the bad region and end at finite estimates with a chi2 no larger than the
//! initial one; Gauss-Newton must stop with [`StopReason::NumericalFailure`] and keep the last
//! good estimate; a non-finite initial chi2 is [`OptimizeError::NonFiniteInitial`].

use std::sync::atomic::{AtomicUsize, Ordering};

use graphopt::core::{
    AlgorithmKind, Edge, Graph, OptimizeError, Optimizer, Options, StopReason, Summary, VertexId,
};
use nalgebra::{SMatrix, SVector};

/// Number of error evaluations (by any edge of this file) that were not finite.
static NON_FINITE_ERRORS: AtomicUsize = AtomicUsize::new(0);

fn counted<const E: usize>(e: SVector<f64, E>) -> SVector<f64, E> {
    if !e.iter().all(|v| v.is_finite()) {
        NON_FINITE_ERRORS.fetch_add(1, Ordering::Relaxed);
    }
    e
}

#[path = "support/scalar.rs"]
mod scalar;
use scalar::Scalar;

fn one() -> SMatrix<f64, 1, 1> {
    SMatrix::<f64, 1, 1>::identity()
}

/// `e = ln x − ln t`: NaN for `x < 0`, −∞ at 0. Analytic Jacobian `1/x`.
#[derive(Clone, Debug)]
struct LogPrior {
    x: VertexId<Scalar>,
    target: f64,
    info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 1> for LogPrior {
    type Vertices = (Scalar,);
    fn vertices(&self) -> (VertexId<Scalar>,) {
        (self.x,)
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (x,): (&Scalar,)) -> SVector<f64, 1> {
        counted(SVector::<f64, 1>::new(x.0.ln() - self.target.ln()))
    }
    fn linearize(&self, x: (&Scalar,)) -> (SVector<f64, 1>, SMatrix<f64, 1, 1>) {
        (self.error(x), SMatrix::<f64, 1, 1>::new(1.0 / x.0 .0))
    }
}

/// `e = √(x_j − x_i) − √z`: NaN when `x_j < x_i`. Analytic Jacobian.
#[derive(Clone, Debug)]
struct SqrtGap {
    ids: (VertexId<Scalar>, VertexId<Scalar>),
    z: f64,
    info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 2> for SqrtGap {
    type Vertices = (Scalar, Scalar);
    fn vertices(&self) -> (VertexId<Scalar>, VertexId<Scalar>) {
        self.ids
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (a, b): (&Scalar, &Scalar)) -> SVector<f64, 1> {
        counted(SVector::<f64, 1>::new((b.0 - a.0).sqrt() - self.z.sqrt()))
    }
    fn linearize(&self, x: (&Scalar, &Scalar)) -> (SVector<f64, 1>, SMatrix<f64, 1, 2>) {
        let d = 0.5 / (x.1 .0 - x.0 .0).sqrt();
        (self.error(x), SMatrix::<f64, 1, 2>::new(-d, d))
    }
}

/// `e = 1/x − 1/t`: infinite at `x = 0`.
#[derive(Clone, Debug)]
struct Reciprocal {
    x: VertexId<Scalar>,
    target: f64,
    info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 1> for Reciprocal {
    type Vertices = (Scalar,);
    fn vertices(&self) -> (VertexId<Scalar>,) {
        (self.x,)
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (x,): (&Scalar,)) -> SVector<f64, 1> {
        counted(SVector::<f64, 1>::new(1.0 / x.0 - 1.0 / self.target))
    }
}

/// `e = √x − 1` with the default central-difference Jacobian: at `x = 0` the error is finite
/// (−1) but the difference quotient reads `√(−h)`, so the gradient is NaN.
#[derive(Clone, Debug)]
struct SqrtNumeric {
    x: VertexId<Scalar>,
    info: SMatrix<f64, 1, 1>,
}
impl Edge<1, 1> for SqrtNumeric {
    type Vertices = (Scalar,);
    fn vertices(&self) -> (VertexId<Scalar>,) {
        (self.x,)
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.info
    }
    fn error(&self, (x,): (&Scalar,)) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(x.0.sqrt() - 1.0)
    }
}

fn options(algorithm: AlgorithmKind) -> Options {
    Options {
        algorithm,
        max_iterations: 50,
        ..Options::default()
    }
}

/// One scalar at `x0` with the prior `ln x = ln 1`: the full Gauss-Newton step from 4 is
/// `−4 ln 4 ≈ −5.5`, into `x < 0`.
fn log_problem(x0: f64) -> (Graph, VertexId<Scalar>) {
    let mut g = Graph::new();
    let x = g.add_vertex(Scalar(x0));
    g.add_edge(LogPrior {
        x,
        target: 1.0,
        info: one(),
    })
    .unwrap();
    (g, x)
}

/// A chain `x₀ = 0 (fixed), x₁ … x₈` with gaps `√(x_{k+1} − x_k) = 1` and priors
/// `ln x_k = ln k`, started at `x_k = 10 k`: far enough that full steps leave the domain.
fn chain() -> (Graph, Vec<VertexId<Scalar>>) {
    let mut g = Graph::new();
    let xs: Vec<_> = (0..9)
        .map(|k| g.add_vertex(Scalar(10.0 * k as f64)))
        .collect();
    g.set_fixed(xs[0], true);
    for k in 0..8 {
        g.add_edge(SqrtGap {
            ids: (xs[k], xs[k + 1]),
            z: 1.0,
            info: one(),
        })
        .unwrap();
        g.add_edge(LogPrior {
            x: xs[k + 1],
            target: (k + 1) as f64,
            info: one(),
        })
        .unwrap();
    }
    (g, xs)
}

fn assert_finite_result(g: &Graph, xs: &[VertexId<Scalar>], s: &Summary) {
    assert!(s.final_chi2.is_finite(), "{s:?}");
    assert!(s.final_chi2 <= s.initial_chi2, "{s:?}");
    assert_eq!(
        g.chi2(),
        s.final_chi2,
        "the graph holds the reported estimate"
    );
    for &x in xs {
        assert!(g.vertex(x).0.is_finite(), "{:?}", g.vertex(x));
    }
    for it in &s.per_iteration {
        assert!(it.chi2.is_finite(), "{it:?}");
    }
}

#[test]
fn lm_rejects_steps_into_nan_and_keeps_decreasing() {
    let (mut g, x) = log_problem(4.0);
    let before = NON_FINITE_ERRORS.load(Ordering::Relaxed);
    let s = Optimizer::new(options(AlgorithmKind::LevenbergMarquardt))
        .optimize(&mut g)
        .unwrap();
    assert!(
        NON_FINITE_ERRORS.load(Ordering::Relaxed) > before,
        "the first trial steps land at x < 0"
    );
    assert!(s.per_iteration[0].trials > 1, "{s:?}");
    assert_finite_result(&g, &[x], &s);
    assert!(s.final_chi2 < 1e-12, "LM reaches the minimum: {s:?}");
    assert!((g.vertex(x).0 - 1.0).abs() < 1e-6, "{:?}", g.vertex(x));
}

#[test]
fn lm_on_a_chain_with_nan_regions_ends_finite_and_lower() {
    let (mut g, xs) = chain();
    let before = NON_FINITE_ERRORS.load(Ordering::Relaxed);
    let s = Optimizer::new(options(AlgorithmKind::LevenbergMarquardt))
        .optimize(&mut g)
        .unwrap();
    assert!(
        NON_FINITE_ERRORS.load(Ordering::Relaxed) > before,
        "some trial steps leave the domain"
    );
    assert_finite_result(&g, &xs, &s);
    assert!(s.final_chi2 < 1e-3 * s.initial_chi2, "{s:?}");
    // Accepted steps never increase chi2.
    let mut prev = s.initial_chi2;
    for it in s.per_iteration.iter().filter(|it| it.accepted) {
        assert!(it.chi2 <= prev, "{it:?} after {prev}");
        prev = it.chi2;
    }
}

#[test]
fn dogleg_on_a_chain_with_nan_regions_ends_finite_and_lower() {
    let (mut g, xs) = chain();
    let s = Optimizer::new(options(AlgorithmKind::Dogleg))
        .optimize(&mut g)
        .unwrap();
    assert_finite_result(&g, &xs, &s);
    assert!(s.final_chi2 < s.initial_chi2, "{s:?}");
}

#[test]
fn gauss_newton_stops_with_numerical_failure_and_restores() {
    let (mut g, x) = log_problem(4.0);
    let initial = g.chi2();
    let s = Optimizer::new(options(AlgorithmKind::GaussNewton))
        .optimize(&mut g)
        .unwrap();
    assert_eq!(s.stop_reason, StopReason::NumericalFailure, "{s:?}");
    assert_eq!(s.iterations, 1);
    assert!(!s.per_iteration[0].accepted);
    assert_eq!(
        g.vertex(x).0,
        4.0,
        "the estimate before the failed step, bit for bit"
    );
    assert_eq!(s.final_chi2, initial);
    assert_eq!(g.chi2(), initial);
}

#[test]
fn gauss_newton_on_a_chain_stops_at_its_last_good_estimate() {
    let (mut g, xs) = chain();
    let s = Optimizer::new(options(AlgorithmKind::GaussNewton))
        .optimize(&mut g)
        .unwrap();
    assert_eq!(s.stop_reason, StopReason::NumericalFailure, "{s:?}");
    assert_finite_result(&g, &xs, &s);
    let good = s
        .per_iteration
        .iter()
        .rev()
        .find(|it| it.accepted)
        .map_or(s.initial_chi2, |it| it.chi2);
    assert_eq!(s.final_chi2, good, "{s:?}");
}

#[test]
fn nan_gradient_at_a_finite_error_is_a_numerical_failure() {
    for algorithm in [
        AlgorithmKind::GaussNewton,
        AlgorithmKind::LevenbergMarquardt,
        AlgorithmKind::Dogleg,
    ] {
        let mut g = Graph::new();
        let x = g.add_vertex(Scalar(0.0));
        g.add_edge(SqrtNumeric { x, info: one() }).unwrap();
        let s = Optimizer::new(options(algorithm)).optimize(&mut g).unwrap();
        // Not `SmallGradient`: a NaN gradient is not a zero one.
        assert_eq!(
            s.stop_reason,
            StopReason::NumericalFailure,
            "{algorithm:?}: {s:?}"
        );
        assert_eq!(g.vertex(x).0, 0.0);
        assert_eq!(s.final_chi2, 1.0);
    }
}

#[test]
fn non_finite_initial_chi2_is_an_error() {
    for algorithm in [
        AlgorithmKind::GaussNewton,
        AlgorithmKind::LevenbergMarquardt,
    ] {
        let (mut g, x) = log_problem(-1.0);
        let e = Optimizer::new(options(algorithm))
            .optimize(&mut g)
            .unwrap_err();
        assert!(
            matches!(e, OptimizeError::NonFiniteInitial(v) if v.is_nan()),
            "{e:?}"
        );
        assert_eq!(g.vertex(x).0, -1.0, "the graph is left as it was");

        let mut g = Graph::new();
        let x = g.add_vertex(Scalar(0.0));
        g.add_edge(Reciprocal {
            x,
            target: 2.0,
            info: one(),
        })
        .unwrap();
        let e = Optimizer::new(options(algorithm))
            .optimize(&mut g)
            .unwrap_err();
        assert!(
            matches!(e, OptimizeError::NonFiniteInitial(v) if v == f64::INFINITY),
            "{e:?}"
        );
        assert!(e.to_string().contains("initial chi2 is not finite"), "{e}");
    }
}
