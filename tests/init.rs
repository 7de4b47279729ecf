//! `graphopt optimize --guess`: edges-only files load and optimize, the default guess is
//! `global`, a bad kind is a usage error, and without `--guess` an edges-only file is still
//! rejected with the position of the undefined vertex.

#[path = "support/cli.rs"]
mod support_cli;
use std::path::PathBuf;
use support_cli::graphopt;

use graphopt_types::io::g2o::Tags;
use graphopt_types::sim::world2d::{World2d, World2dConfig};

fn temp_dir(test: &str) -> PathBuf {
    support_cli::temp_dir("init", test)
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

#[test]
fn the_default_start_is_reported_in_the_stats() {
    let dir = temp_dir("auto");
    let world = World2d::simulate(
        &World2dConfig {
            poses: 300,
            ..World2dConfig::default()
        },
        5,
    );
    let path = dir.join("world.g2o");
    world.graph.write(&path).unwrap();
    let file_chi2 = world.graph.graph.chi2();
    let stats = dir.join("stats.json");
    let (p, s) = (path.to_str().unwrap(), stats.to_str().unwrap());
    let read = |stats: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(stats).unwrap()).unwrap()
    };
    // Default: the global start (lower chi2 than the odometry), its chi2 reported.
    let out = graphopt(&["optimize", p, "--stats", s, "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let auto = read(&stats);
    assert_eq!(auto["start"], "global");
    let start_chi2 = auto["start_chi2"].as_f64().unwrap();
    assert!(start_chi2 < file_chi2);
    assert_eq!(auto["initial_chi2"].as_f64(), Some(start_chi2));
    assert!((auto["file_chi2"].as_f64().unwrap() - file_chi2).abs() <= 1e-9 * file_chi2);
    assert!(auto["start_seconds"].as_f64().unwrap() <= auto["seconds"].as_f64().unwrap());
    // --guess none: the file's estimate, and the same optimum.
    let out = graphopt(&["optimize", p, "--guess", "none", "--stats", s, "-q"]);
    assert!(out.status.success());
    let none = read(&stats);
    assert_eq!(none["start"], "file");
    assert_eq!(none["start_chi2"], none["file_chi2"]);
    let (a, b) = (
        auto["final_chi2"].as_f64().unwrap(),
        none["final_chi2"].as_f64().unwrap(),
    );
    assert!(
        a <= b * (1.0 + 1e-6),
        "auto {a} against the file's start {b}"
    );
    // Written back to the optimum, the file's estimate is kept by the default.
    let opt = dir.join("opt.g2o");
    let out = graphopt(&["optimize", p, "-o", opt.to_str().unwrap(), "-q"]);
    assert!(out.status.success());
    let out = graphopt(&["optimize", opt.to_str().unwrap(), "--stats", s, "-q"]);
    assert!(out.status.success());
    assert_eq!(read(&stats)["start"], "file");
    // Tolerances and schedules from the command line; a bad one is a usage error.
    let out = graphopt(&[
        "optimize",
        p,
        "--tolerance",
        "1e-3",
        "--gradient-tolerance",
        "1e-9",
        "--parameter-tolerance",
        "1e-9",
        "--lm-schedule",
        "nielsen",
        "--stats",
        s,
        "-q",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(read(&stats)["stop_reason"], "converged");
    let out = graphopt(&["optimize", p, "--lm-schedule", "fast"]);
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}
