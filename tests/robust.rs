//! Robust kernels from a user's point of view: the built-in kernels' math and width
//! convention, a kernel defined outside the crate, per-type / per-edge / predicate settings,
//! the IRLS weighting of the system, the reported statistics, thread-count independence, and
//! recovery of a simulated world with false loop closures.

use std::sync::Arc;

use graphopt::core::robust::{
    parse_kernel, Cauchy, Dcs, Huber, KernelKind, RobustKernel, DEFAULT_WIDTH,
};
use graphopt::core::{Graph, Optimizer, Options, SparseCholesky, System, VertexId};
use graphopt::types::sim::world2d::{rms_position_error, World2d, World2dConfig};
use graphopt::types::EdgeSE2;
use nalgebra::SMatrix;

#[path = "support/scalar.rs"]
mod scalar;
use scalar::{Difference, Scalar};

/// A user-defined kernel: `ρ(s) = s/4`, a constant weight ¼ (scales the whole problem).
struct Quarter;
impl RobustKernel for Quarter {
    fn robustify(&self, s: f64) -> [f64; 3] {
        [0.25 * s, 0.25, 0.0]
    }
    fn name(&self) -> &str {
        "quarter"
    }
}

/// A user-defined kernel: the truncated quadratic `min(s, 9)`, i.e. edges beyond three
/// standard deviations are ignored.
struct Truncated;
impl RobustKernel for Truncated {
    fn robustify(&self, s: f64) -> [f64; 3] {
        if s <= 9.0 {
            [s, 1.0, 0.0]
        } else {
            [9.0, 0.0, 0.0]
        }
    }
}

fn kernels(width: f64) -> Vec<(KernelKind, Arc<dyn RobustKernel>)> {
    KernelKind::ALL
        .iter()
        .map(|&k| (k, k.build(width)))
        .collect()
}

#[test]
fn kernels_start_as_least_squares_and_bound_the_cost() {
    for width in [0.5, 1.0, 3.0] {
        for (kind, k) in kernels(width) {
            let [r0, w0, _] = k.robustify(0.0);
            assert_eq!(r0, 0.0, "{kind:?}");
            assert_eq!(w0, 1.0, "{kind:?}: ρ'(0) = 1");
            let mut prev = 0.0;
            for i in 1..400 {
                let s = 0.05 * i as f64 * width * width;
                let [r, w, _] = k.robustify(s);
                assert!(r >= prev, "{kind:?}: ρ non-decreasing at s = {s}");
                assert!(r <= s * (1.0 + 1e-12), "{kind:?}: ρ(s) ≤ s at s = {s}");
                assert!(
                    (0.0..=1.0).contains(&w),
                    "{kind:?}: weight in [0, 1] at s = {s}"
                );
                prev = r;
            }
        }
    }
}

#[test]
fn kernel_derivatives_match_finite_differences() {
    for width in [0.5, 1.0, 3.0] {
        for (kind, k) in kernels(width) {
            // Away from each kernel's breakpoint at √s = δ.
            for x in [0.1, 0.37, 0.8, 1.3, 2.2, 4.0, 9.0] {
                let s = x * width * width;
                let h = 1e-6 * s;
                let [_, w, second] = k.robustify(s);
                let [rp, wp, _] = k.robustify(s + h);
                let [rm, wm, _] = k.robustify(s - h);
                let dr = (rp - rm) / (2.0 * h);
                let dw = (wp - wm) / (2.0 * h);
                assert!(
                    (dr - w).abs() <= 1e-6 * (1.0 + w.abs()),
                    "{kind:?} δ={width} s={s}: ρ' {w} vs {dr}"
                );
                assert!(
                    (dw - second).abs() <= 1e-5 * (1.0 + second.abs()) / (width * width),
                    "{kind:?} δ={width} s={s}: ρ'' {second} vs {dw}"
                );
            }
        }
    }
}

/// The width is on the whitened error norm: `ρ_δ(s) = δ² ρ_1(s/δ²)`, `ρ'_δ(s) = ρ'_1(s/δ²)`,
/// and the weight at `√s = δ` is each kernel's documented value.
#[test]
fn width_is_in_units_of_the_whitened_error_norm() {
    for (kind, unit) in kernels(1.0) {
        for delta in [0.3, 2.0, 7.5] {
            let k = kind.build(delta);
            for x in [0.2, 0.9, 1.7, 5.0] {
                let [r, w, _] = k.robustify(x * delta * delta);
                let [r1, w1, _] = unit.robustify(x);
                assert!(
                    (r - delta * delta * r1).abs() <= 1e-12 * r.abs().max(1.0),
                    "{kind:?}"
                );
                assert!((w - w1).abs() <= 1e-12, "{kind:?}");
            }
        }
        let w_at_width = unit.robustify(1.0)[1];
        let expected = match kind {
            KernelKind::Huber | KernelKind::Saturated | KernelKind::Dcs => 1.0,
            KernelKind::PseudoHuber => 0.5f64.sqrt(),
            KernelKind::Cauchy | KernelKind::Fair => 0.5,
            KernelKind::GemanMcClure => 0.25,
            KernelKind::Welsch => (-1.0f64).exp(),
            KernelKind::Tukey => 0.0,
        };
        assert!(
            (w_at_width - expected).abs() < 1e-15,
            "{kind:?}: {w_at_width}"
        );
    }
    // Known values.
    assert_eq!(Huber::new(1.0).robustify(9.0)[0], 5.0);
    assert!((Cauchy::new(2.0).robustify(4.0)[0] - 4.0 * 2f64.ln()).abs() < 1e-15);
    // DCS (Φ = δ² = 1) scales the information by (2Φ/(Φ + s))²: ¼ at s = 3.
    assert_eq!(Dcs::new(1.0).robustify(3.0)[1], 0.25);
}

#[test]
fn kernels_parse_from_the_command_line_syntax() {
    assert_eq!(parse_kernel("cauchy").unwrap().name(), "cauchy");
    assert_eq!(parse_kernel("Cauchy").unwrap().robustify(1.0)[1], 0.5);
    assert_eq!(parse_kernel("CAUCHY:2").unwrap().robustify(4.0)[1], 0.5);
    assert_eq!(parse_kernel("DCS").unwrap().name(), "dcs");
    assert_eq!(
        parse_kernel("pseudo-huber:0.5").unwrap().name(),
        "pseudohuber"
    );
    assert_eq!(
        parse_kernel("Geman_McClure").unwrap().name(),
        "gemanmcclure"
    );
    for kind in KernelKind::ALL {
        let k = parse_kernel(kind.as_str()).unwrap();
        assert_eq!(k.name(), kind.as_str());
        // Default width: g2o's 1.
        assert_eq!(
            k.robustify(2.0),
            kind.build(DEFAULT_WIDTH).robustify(2.0),
            "{kind:?}"
        );
    }
    for bad in [
        "",
        "l2",
        "huber:",
        "huber:x",
        "huber:-1",
        "huber:0",
        "huber:inf",
    ] {
        assert!(parse_kernel(bad).is_err(), "{bad:?} should not parse");
    }
    let msg = parse_kernel("bisquare").err().unwrap();
    assert!(msg.contains("bisquare") && msg.contains("cauchy"), "{msg}");
}

/// `a` fixed at 0, `b` free; edges `b − a = z` for each `z`, information `info`.
fn line(zs: &[f64], info: f64) -> (Graph, VertexId<Scalar>, VertexId<Scalar>) {
    let mut g = Graph::new();
    let a = g.add_vertex(Scalar(0.0));
    let b = g.add_vertex(Scalar(0.0));
    g.set_fixed(a, true);
    for &z in zs {
        g.add_edge(Difference {
            ids: (a, b),
            z,
            info: SMatrix::<f64, 1, 1>::new(info),
        })
        .unwrap();
    }
    (g, a, b)
}

/// `H`, `b` and the cost of the system built at the current estimate (one unknown).
fn system_1d(g: &mut Graph) -> (f64, f64, f64) {
    let mut sys = System::new(g, Box::new(SparseCholesky::default())).unwrap();
    let chi2 = sys.build(g);
    (sys.hessian_values()[0], sys.gradient()[0], chi2)
}

#[test]
fn irls_weights_the_information_by_rho_prime() {
    // b = 0, z = 3, Ω = 2: s = 18, √s = 4.24 > δ = 1 → Huber weight δ/√s.
    let (mut g, _, _) = line(&[3.0], 2.0);
    let (h0, b0, c0) = system_1d(&mut g);
    assert_eq!((h0, b0, c0), (2.0, -6.0, 18.0));
    g.set_robust_kernel::<Difference, 1, 2>(Some(Arc::new(Huber::new(1.0))));
    let (h, b, c) = system_1d(&mut g);
    let w = 1.0 / 18f64.sqrt();
    assert!((h - w * h0).abs() < 1e-15, "{h}");
    assert!((b - w * b0).abs() < 1e-15, "{b}");
    assert!((c - (2.0 * 18f64.sqrt() - 1.0)).abs() < 1e-12, "{c}");
    assert_eq!(g.chi2(), c);
    assert_eq!(g.plain_chi2(), 18.0);
}

#[test]
fn a_kernel_defined_outside_the_crate_plugs_in() {
    let (mut g, _, b) = line(&[1.0, 2.0, 6.0], 1.0);
    let (h0, b0, c0) = system_1d(&mut g);
    g.set_robust_kernel::<Difference, 1, 2>(Some(Arc::new(Quarter)));
    assert_eq!(
        g.robust_kernel::<Difference, 1, 2>(1).unwrap().name(),
        "quarter"
    );
    let (h, bb, c) = system_1d(&mut g);
    assert_eq!((h, bb, c), (h0 / 4.0, b0 / 4.0, c0 / 4.0));
    // A constant weight does not move the minimizer: the mean of the measurements.
    let s = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!((g.vertex(b).0 - 3.0).abs() < 1e-9);
    assert!((s.final_robust_chi2 - s.final_chi2 / 4.0).abs() < 1e-9);

    // A trimming kernel ignores the measurement 6 once the estimate is near the other two.
    let (mut g, _, b) = line(&[1.0, 1.2, 0.8, 6.0], 4.0);
    g.vertex_mut(b).0 = 1.0;
    g.set_robust_kernel::<Difference, 1, 2>(Some(Arc::new(Truncated)));
    Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!((g.vertex(b).0 - 1.0).abs() < 1e-9, "{}", g.vertex(b).0);
}

#[test]
fn kernels_are_set_per_type_per_edge_and_by_predicate() {
    let (mut g, a, b) = line(&[1.0, 2.0, 3.0], 1.0);
    assert!(!g.has_robust_kernels());
    let cauchy: Arc<dyn RobustKernel> = Arc::new(Cauchy::new(1.0));
    g.set_robust_kernel::<Difference, 1, 2>(Some(cauchy.clone()));
    assert!(g.has_robust_kernels());
    // Edges added later get the type's kernel.
    g.add_edge(Difference {
        ids: (a, b),
        z: 4.0,
        info: SMatrix::<f64, 1, 1>::new(1.0),
    })
    .unwrap();
    for e in 0..4 {
        assert!(Arc::ptr_eq(
            g.robust_kernel::<Difference, 1, 2>(e).unwrap(),
            &cauchy
        ));
    }
    // Per-edge override.
    g.set_edge_robust_kernel::<Difference, 1, 2>(0, None);
    g.set_edge_robust_kernel::<Difference, 1, 2>(3, Some(Arc::new(Quarter)));
    assert!(g.robust_kernel::<Difference, 1, 2>(0).is_none());
    assert_eq!(
        g.robust_kernel::<Difference, 1, 2>(3).unwrap().name(),
        "quarter"
    );
    // b = 0: s = z².
    let expected = 1.0 + (1.0 + 4.0f64).ln() + (1.0 + 9.0f64).ln() + 16.0 / 4.0;
    assert!((g.chi2() - expected).abs() < 1e-12);
    assert_eq!(g.plain_chi2(), 1.0 + 4.0 + 9.0 + 16.0);
    let (_, _, c) = system_1d(&mut g);
    assert!((c - expected).abs() < 1e-12);

    // Predicate over the vertices of each edge, of every type.
    let n = g.set_robust_kernel_where(None, |vs| vs.len() == 2);
    assert_eq!(n, 4);
    assert!(!g.has_robust_kernels());
    assert_eq!(g.chi2(), g.plain_chi2());
    let n = g.set_robust_kernel_where(Some(cauchy.clone()), |vs| vs[0] == a.into());
    assert_eq!(n, 4);
    assert!(g.has_robust_kernels());
    assert_eq!(g.set_robust_kernel_where(None, |vs| vs.len() == 1), 0);
    // Removing the type's kernel removes every per-edge kernel.
    g.set_robust_kernel::<Difference, 1, 2>(None);
    assert!(!g.has_robust_kernels());
    assert!(g.robust_kernel::<Difference, 1, 2>(0).is_none());
}

fn world(poses: usize, outliers: f64, seed: u64) -> World2d {
    World2d::simulate(
        &World2dConfig {
            poses,
            outlier_fraction: outliers,
            ..Default::default()
        },
        seed,
    )
}

#[test]
fn robust_result_does_not_depend_on_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut w = world(1500, 0.05, 3);
            w.graph
                .graph
                .set_robust_kernel::<EdgeSE2, 3, 6>(Some(Arc::new(Cauchy::new(1.0))));
            let s = Optimizer::new(Options {
                max_iterations: 6,
                ..Options::default()
            })
            .optimize(&mut w.graph.graph)
            .unwrap();
            let est: Vec<_> = w
                .graph
                .graph
                .vertices_of::<graphopt::types::VertexSE2>()
                .iter()
                .map(|v| (v.0.t.x, v.0.t.y, v.0.theta))
                .collect();
            (s, est)
        })
    };
    let (s1, e1) = run(1);
    let (s2, e2) = run(2);
    assert_eq!(s1.final_robust_chi2, s2.final_robust_chi2);
    assert_eq!(s1.final_chi2, s2.final_chi2);
    assert_eq!(s1.initial_robust_chi2, s2.initial_robust_chi2);
    assert_eq!(e1, e2);
    // The statistics report both costs.
    assert!(s1.final_robust_chi2 < s1.final_chi2);
    assert!(s1.initial_robust_chi2 < s1.initial_chi2);
}

/// Plain LM, or LM with `kernel` on every edge, on a world; RMS position error after.
fn solve(mut w: World2d, kernel: Option<Arc<dyn RobustKernel>>) -> f64 {
    if let Some(k) = kernel {
        w.graph.graph.set_robust_kernel::<EdgeSE2, 3, 6>(Some(k));
    }
    Optimizer::new(Options::default())
        .optimize(&mut w.graph.graph)
        .unwrap();
    rms_position_error(&w.graph.graph, &w.ground_truth)
}

/// The acceptance test: 5% false loop closures (random pose pairs, random
/// measurements, the same information as true closures) ruin plain LM (RMS 30-60x the
/// outlier-free run); Cauchy and DCS on every edge recover the trajectory to within 2x of the
/// outlier-free run, on three seeds.
///
/// The width is δ = 2 (DCS: Φ = δ² = 4) for both. With g2o's default δ = 1 the kernels
/// down-weight typical inliers too (a 3-dof inlier has E[eᵀΩe] = 3 > δ²): from the drifted
/// odometry guess LM then stalls within the 100-iteration budget: RMS 12x the outlier-free
/// run for DCS on seed 42, 1.0x-2.2x otherwise (Cauchy on seed 1 misses the 2x bound).
#[test]
fn cauchy_and_dcs_recover_a_world_with_false_loop_closures() {
    let width = 2.0;
    for seed in [42, 1, 7] {
        let poses = 1000;
        let clean = solve(world(poses, 0.0, seed), None);
        let w = world(poses, 0.05, seed);
        assert!(w.outliers > 0);
        let plain = solve(world(poses, 0.05, seed), None);
        let cauchy = solve(world(poses, 0.05, seed), Some(Arc::new(Cauchy::new(width))));
        let dcs = solve(world(poses, 0.05, seed), Some(Arc::new(Dcs::new(width))));
        eprintln!(
            "seed {seed}: {poses} poses, {} closures, {} false: RMS outlier-free {clean:.4}, plain {plain:.4}, cauchy {cauchy:.4}, dcs {dcs:.4}",
            w.loop_closures, w.outliers
        );
        assert!(
            plain > 10.0 * clean,
            "plain LM should fail: {plain} vs {clean}"
        );
        assert!(
            cauchy <= 2.0 * clean,
            "cauchy {cauchy} vs outlier-free {clean}"
        );
        assert!(dcs <= 2.0 * clean, "dcs {dcs} vs outlier-free {clean}");
    }
}
