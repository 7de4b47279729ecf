//! The 3D pose-graph benchmarks (sphere2500, parking-garage): chi2 at the initial estimate
//! equals the g2o-convention reference of `bench/py/chi2_ref.py`, and Levenberg-Marquardt
//! decreases it.
//!
//! The datasets are read from `$GRAPHOPT_DATASETS` (default `../shared/datasets` relative to
//! the workspace root); when the folder or a file is absent the test prints a skip message.
//! The number of LM iterations is 5, or `$GRAPHOPT_SE3_LM_ITERATIONS`.

use std::path::{Path, PathBuf};
use std::process::Command;

use graphopt_core::{Optimizer, Options};
use graphopt_types::{EdgeSE3, G2oGraph, VertexSE3};

/// chi2 at the initial estimate, g2o convention, as printed by
/// `python3 bench/py/chi2_ref.py FILE` (`initial.g2o`).
const REFERENCE: [(&str, f64); 2] = [
    ("sphere2500.g2o", 2547810.899044726),
    ("parking-garage.g2o", 16720.01817051827),
];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the crate is in a workspace")
        .to_path_buf()
}

fn datasets() -> PathBuf {
    match std::env::var_os("GRAPHOPT_DATASETS") {
        Some(p) => PathBuf::from(p),
        None => workspace_root().join("../shared/datasets"),
    }
}

/// The `SECTION.g2o` value (`initial` or `final`) printed by the reference script for `file`
/// (scoring the estimate `estimate`, if given), if python3 and the script exist.
fn live_reference(file: &Path, estimate: Option<&Path>, section: &str) -> Option<f64> {
    let script = workspace_root().join("../shared/bench/py/chi2_ref.py");
    if !script.exists() {
        return None;
    }
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg(file);
    if let Some(e) = estimate {
        cmd.arg("--estimate").arg(e);
    }
    let out = cmd.output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?;
    let part = &text[text.find(&format!("\"{section}\""))?..];
    let rest = &part[part.find("\"g2o\":")? + 6..];
    let end = rest.find([',', '}'])?;
    rest[..end].trim().parse().ok()
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

fn check(name: &str, reference: f64) {
    let path = datasets().join(name);
    if !path.exists() {
        eprintln!(
            "SKIPPED: {} not found (set GRAPHOPT_DATASETS to the datasets folder)",
            path.display()
        );
        return;
    }
    let mut g = G2oGraph::read(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(g.skipped.is_empty(), "{name}: skipped tags {:?}", g.skipped);
    let poses = g.graph.vertices_of::<VertexSE3>().len();
    let edges = g.graph.edges_of::<EdgeSE3, 6, 12>().len();
    assert_eq!(poses, g.graph.num_vertices());
    assert_eq!(edges, g.graph.num_edges());

    let chi2 = g.graph.chi2();
    eprintln!("{name}: {poses} poses, {edges} edges, initial chi2 {chi2:.12e} (reference {reference:.12e})");
    assert!(
        relative(chi2, reference) < 1e-9,
        "{name}: initial chi2 {chi2} differs from the g2o reference {reference} by {:e} relative",
        relative(chi2, reference)
    );
    match live_reference(&path, None, "initial") {
        Some(live) => {
            eprintln!(
                "{name}: chi2_ref.py reports {live:.12e} (relative difference {:.1e})",
                relative(chi2, live)
            );
            assert!(
                relative(chi2, live) < 1e-9,
                "{name}: {chi2} vs chi2_ref.py {live}"
            );
        }
        None => eprintln!("{name}: chi2_ref.py not run (python3 or the script unavailable)"),
    }

    let iterations = std::env::var("GRAPHOPT_SE3_LM_ITERATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let summary = Optimizer::new(Options {
        max_iterations: iterations,
        ..Default::default()
    })
    .optimize(&mut g.graph)
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    eprintln!(
        "{name}: LM {} iterations ({}), chi2 {:.6e} -> {:.6e} in {:.2} s",
        summary.iterations,
        summary.stop_reason,
        summary.initial_chi2,
        summary.final_chi2,
        summary.seconds
    );
    for s in &summary.per_iteration {
        eprintln!(
            "  it {:>2} chi2 {:.9e} lambda {:.2e} accepted {}",
            s.iteration, s.chi2, s.lambda, s.accepted
        );
    }
    assert!(relative(summary.initial_chi2, chi2) < 1e-12);
    assert!(
        summary.final_chi2 < 0.5 * summary.initial_chi2,
        "{name}: LM did not decrease chi2 substantially: {summary:?}"
    );
    assert!((g.graph.chi2() - summary.final_chi2).abs() <= 1e-9 * summary.final_chi2);
    // The optimized estimate, scored independently by the reference script.
    let out = std::env::temp_dir().join(format!("graphopt-se3-test-{}-{name}", std::process::id()));
    g.write(&out).unwrap_or_else(|e| panic!("{e}"));
    let live = live_reference(&path, Some(&out), "final");
    let _ = std::fs::remove_file(&out);
    match live {
        Some(live) => {
            eprintln!(
                "{name}: chi2_ref.py scores the LM estimate {live:.12e} (relative difference {:.1e})",
                relative(summary.final_chi2, live)
            );
            assert!(
                relative(summary.final_chi2, live) < 1e-9,
                "{name}: final chi2 {} vs chi2_ref.py {live}",
                summary.final_chi2
            );
        }
        None => eprintln!("{name}: chi2_ref.py not run on the estimate"),
    }
}

#[test]
fn sphere2500_chi2_matches_g2o_and_lm_decreases_it() {
    check(REFERENCE[0].0, REFERENCE[0].1);
}

#[test]
fn parking_garage_chi2_matches_g2o_and_lm_decreases_it() {
    check(REFERENCE[1].0, REFERENCE[1].1);
}
