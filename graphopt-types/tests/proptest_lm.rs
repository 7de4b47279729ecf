//! Property test: Levenberg-Marquardt never increases chi2 across accepted steps, on random
//! small simulated worlds (2D pose graphs, 3D spheres) with randomly perturbed initial
//! estimates. No robust kernels are set, so the per-iteration objective is the plain chi2.

use graphopt_core::{AlgorithmKind, Graph, Optimizer, Options, Summary};
use graphopt_types::sim::world2d::{World2d, World2dConfig};
use graphopt_types::sim::world3d::{sphere, Sphere3dConfig};
use proptest::prelude::*;

/// Cases per property: enough to explore, few enough for debug builds.
const CASES: u32 = 64;

fn lm() -> Optimizer {
    Optimizer::new(Options {
        algorithm: AlgorithmKind::LevenbergMarquardt,
        max_iterations: 15,
        ..Options::default()
    })
}

/// Adds `deltas[k % len]` to the free vertex `k` (each delta cut to the vertex's dimension).
fn perturb(g: &mut Graph, deltas: &[Vec<f64>]) {
    for k in 0..g.num_vertices() {
        let v = g.any_vertex(k).unwrap();
        if g.is_fixed(v) || deltas.is_empty() {
            continue;
        }
        let d = &deltas[k % deltas.len()];
        let dim = g.vertex_dim(v);
        g.oplus(v, &d[..dim]);
    }
}

/// Rounding slack between two evaluations of the same chi2: LM compares a trial's chi2 with
/// the one summed while building the system, which may add the same terms in another order.
const ROUNDING: f64 = 1e-12;

fn check_monotone(s: &Summary) -> Result<(), TestCaseError> {
    prop_assert!(s.initial_chi2.is_finite());
    let mut prev = s.initial_chi2;
    for it in &s.per_iteration {
        prop_assert!(it.chi2.is_finite(), "{:?}", it);
        if it.accepted {
            prop_assert!(
                it.chi2 <= prev * (1.0 + ROUNDING),
                "accepted step {} raised chi2 from {} to {}",
                it.iteration,
                prev,
                it.chi2
            );
            prev = it.chi2;
        }
    }
    prop_assert!(s.final_chi2 <= s.initial_chi2 * (1.0 + ROUNDING), "{:?}", s);
    prop_assert!(
        (s.final_chi2 - prev).abs() <= ROUNDING * prev,
        "final chi2 {} is not the last accepted one, {}",
        s.final_chi2,
        prev
    );
    Ok(())
}

fn delta6() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-0.3..0.3f64, 6)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn lm_chi2_never_increases_on_2d_worlds(
        poses in 5usize..60,
        seed in any::<u64>(),
        closures in 0usize..3,
        deltas in prop::collection::vec(delta6(), 0..5),
    ) {
        let config = World2dConfig {
            poses,
            closures_per_pose: closures,
            closure_min_gap: 3,
            ..World2dConfig::default()
        };
        let mut w = World2d::simulate(&config, seed);
        perturb(&mut w.graph.graph, &deltas);
        let s = lm().optimize(&mut w.graph.graph).map_err(|e| TestCaseError::fail(e.to_string()))?;
        check_monotone(&s)?;
    }

    #[test]
    fn lm_chi2_never_increases_on_3d_spheres(
        rings in 2usize..5,
        per_ring in 3usize..8,
        radius in 2.0..30.0f64,
        seed in any::<u64>(),
        deltas in prop::collection::vec(delta6(), 0..5),
    ) {
        let config = Sphere3dConfig {
            rings,
            poses_per_ring: per_ring,
            radius,
            ..Sphere3dConfig::default()
        };
        let mut w = sphere(&config, seed);
        perturb(&mut w.graph.graph, &deltas);
        let s = lm().optimize(&mut w.graph.graph).map_err(|e| TestCaseError::fail(e.to_string()))?;
        check_monotone(&s)?;
    }
}
