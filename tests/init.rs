//! `graphopt optimize --guess`: edges-only files load and optimize, the default guess is
//! `global`, a bad kind is a usage error, and without `--guess` an edges-only file is still
//! rejected with the position of the undefined vertex.

use std::path::PathBuf;
use std::process::{Command, Output};

use graphopt_types::io::g2o::Tags;
use graphopt_types::sim::world2d::{World2d, World2dConfig};

fn graphopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graphopt"))
        .args(args)
        .output()
        .expect("run graphopt")
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("graphopt-init-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A simulated world written without its vertex and FIX lines; and the chi2 LM reaches from
/// the world's odometry estimate.
fn edges_only_world(dir: &std::path::Path) -> (PathBuf, f64) {
    let config = World2dConfig {
        poses: 300,
        ..World2dConfig::default()
    };
    let mut world = World2d::simulate(&config, 9);
    let (text, _) = world.graph.to_text(&Tags::standard());
    let edges: String = text
        .lines()
        .filter(|l| !l.starts_with("VERTEX") && !l.starts_with("FIX"))
        .map(|l| format!("{l}\n"))
        .collect();
    let path = dir.join("edges.g2o");
    std::fs::write(&path, edges).unwrap();
    let best = graphopt_core::Optimizer::new(graphopt_core::Options::default())
        .optimize(&mut world.graph.graph)
        .unwrap()
        .final_chi2;
    (path, best)
}

fn final_chi2(stats: &std::path::Path) -> f64 {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stats).unwrap()).unwrap();
    json["final_chi2"].as_f64().unwrap()
}

#[test]
fn edges_only_file_optimizes_with_each_guess() {
    let dir = temp_dir("edges-only");
    let (path, best) = edges_only_world(&dir);
    let stats = dir.join("stats.json");
    for guess in ["--guess", "--guess=global", "--guess=spanning-tree"] {
        let p = path.to_str().unwrap();
        let out = graphopt(&["optimize", p, guess, "--stats", stats.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{guess}: {err}");
        assert!(err.contains("created 300 vertices"), "{guess}: {err}");
        let expected = if guess == "--guess=spanning-tree" {
            "initial guess (spanning-tree)"
        } else {
            "initial guess (global)"
        };
        assert!(err.contains(expected), "{guess}: {err}");
        let chi2 = final_chi2(&stats);
        assert!(
            chi2 <= best * (1.0 + 1e-6),
            "{guess}: {chi2} against {best}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_guess_an_edges_only_file_is_an_input_error_and_bad_kinds_are_usage_errors() {
    let dir = temp_dir("errors");
    let (path, _) = edges_only_world(&dir);
    let p = path.to_str().unwrap();
    let out = graphopt(&["optimize", p, "-q"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("edges.g2o:1:") && err.contains("is not defined"),
        "{err}"
    );
    let out = graphopt(&["optimize", p, "--guess=magic"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("spanning-tree or global"));
    let _ = std::fs::remove_dir_all(&dir);
}
