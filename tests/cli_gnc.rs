//! `graphopt simulate --outliers --ground-truth`, `optimize --gnc [--drop-rejected]` and
//! `optimize --repair-information` as a user runs them.

#[path = "support/cli.rs"]
mod support_cli;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Output;
use support_cli::graphopt;

use graphopt::types::io::g2o::G2oGraph;
use graphopt::types::sim::read_false_edges;
use graphopt::types::EdgeSE2;

fn ok(args: &[&str]) -> Output {
    let out = graphopt(args);
    assert!(
        out.status.success(),
        "graphopt {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn temp_dir(test: &str) -> PathBuf {
    support_cli::temp_dir("gnc", test)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stats(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn gnc_reports_the_false_closures_the_simulator_recorded() {
    let dir = temp_dir("report");
    let world = dir.join("world.g2o");
    let truth = dir.join("truth.g2o");
    for (dim, extra) in [
        ("2d", vec!["--poses", "400"]),
        ("3d", vec!["--world", "grid", "--size", "5"]),
    ] {
        let mut args = vec!["simulate", dim, "--seed", "3", "--outliers", "0.2"];
        args.extend(extra);
        args.extend(["-o", s(&world), "--ground-truth", s(&truth)]);
        ok(&args);
        let false_edges: HashSet<(i64, i64)> =
            read_false_edges(&truth).unwrap().into_iter().collect();
        assert!(false_edges.len() > 5, "{dim}: {}", false_edges.len());
        let out = dir.join("out.g2o");
        let st = dir.join("stats.json");
        ok(&[
            "optimize",
            s(&world),
            "--gnc",
            "-o",
            s(&out),
            "--stats",
            s(&st),
            "--quiet",
        ]);
        let json = stats(&st);
        let rejected: HashSet<(i64, i64)> = json["rejected_edge_ids"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_i64().unwrap(), p[1].as_i64().unwrap()))
            .collect();
        assert_eq!(
            json["rejected_edges"].as_u64().unwrap() as usize,
            rejected.len()
        );
        assert_eq!(rejected, false_edges, "{dim}");
        assert_eq!(json["gnc"]["loss"], "tls");
        // -o keeps every edge; --drop-rejected leaves the rejected ones out.
        let n = G2oGraph::read(&world).unwrap().graph.num_edges();
        assert_eq!(G2oGraph::read(&out).unwrap().graph.num_edges(), n);
        ok(&[
            "optimize",
            s(&world),
            "--gnc=tls",
            "--drop-rejected",
            "-o",
            s(&out),
            "--quiet",
        ]);
        assert_eq!(
            G2oGraph::read(&out).unwrap().graph.num_edges(),
            n - false_edges.len()
        );
    }
    // Usage errors: --drop-rejected needs --gnc; --gnc and --robust-kernel exclude each other.
    assert_eq!(
        graphopt(&["optimize", s(&world), "--drop-rejected"])
            .status
            .code(),
        Some(2)
    );
    assert_eq!(
        graphopt(&["optimize", s(&world), "--gnc", "--robust-kernel", "cauchy"])
            .status
            .code(),
        Some(2)
    );
    assert_eq!(
        graphopt(&["simulate", "2d", "--outliers", "-1", "-o", s(&world)])
            .status
            .code(),
        Some(2)
    );
}

/// Edge lines of a g2o text: `(line index, tokens)`.
fn edge_lines(text: &str) -> Vec<(usize, Vec<String>)> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.starts_with("EDGE_SE2 "))
        .map(|(i, l)| (i, l.split_whitespace().map(str::to_string).collect()))
        .collect()
}

#[test]
fn repair_information_makes_indefinite_matrices_positive_definite() {
    let dir = temp_dir("repair");
    let world = dir.join("world.g2o");
    ok(&[
        "simulate",
        "2d",
        "--poses",
        "200",
        "--seed",
        "4",
        "-o",
        s(&world),
    ]);
    // Make every seventh edge's information indefinite: I12 larger than √(I11·I22).
    let text = std::fs::read_to_string(&world).unwrap();
    let mut broken_lines = Vec::new();
    let mut out_text = String::new();
    let mut k = 0;
    for (i, line) in text.lines().enumerate() {
        if line.starts_with("EDGE_SE2 ") {
            k += 1;
            if k % 7 == 0 {
                let mut t: Vec<String> = line.split_whitespace().map(str::to_string).collect();
                let i11: f64 = t[6].parse().unwrap();
                t[7] = format!("{}", 3.0 * i11);
                out_text.push_str(&t.join(" "));
                out_text.push('\n');
                broken_lines.push(i + 1);
                continue;
            }
        }
        out_text.push_str(line);
        out_text.push('\n');
    }
    let broken = dir.join("broken.g2o");
    std::fs::write(&broken, &out_text).unwrap();
    // The default stays a clear error, and names the way out.
    let out = graphopt(&["optimize", s(&broken), "--quiet"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--repair-information"), "{err}");
    assert!(
        err.contains(&format!("broken.g2o:{}:", broken_lines[0])),
        "{err}"
    );
    // Repaired: converges, counts, notes the first lines, writes the repaired matrices.
    let fixed = dir.join("fixed.g2o");
    let st = dir.join("stats.json");
    let out = ok(&[
        "optimize",
        s(&broken),
        "--repair-information",
        "-o",
        s(&fixed),
        "--stats",
        s(&st),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "repaired {} information matrices",
            broken_lines.len()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!("lines {}, ", broken_lines[0])),
        "{err}"
    );
    let json = stats(&st);
    assert_eq!(
        json["repaired_information"].as_u64().unwrap() as usize,
        broken_lines.len()
    );
    let stop = json["stop_reason"].as_str().unwrap();
    assert!(
        !["max_iterations", "numerical_failure", "no_decrease"].contains(&stop),
        "{stop}"
    );
    assert!(json["final_chi2"].as_f64().unwrap() < json["initial_chi2"].as_f64().unwrap());
    let g = G2oGraph::read(&fixed).unwrap();
    for e in g.graph.edges_of::<EdgeSE2, 3, 6>() {
        assert!(e.information.cholesky().is_some(), "{}", e.information);
    }
    // Unchanged where they were positive definite, repaired where not.
    let before = edge_lines(&out_text);
    let after = edge_lines(&std::fs::read_to_string(&fixed).unwrap());
    assert_eq!(before.len(), after.len());
    let broken_set: HashSet<usize> = broken_lines.iter().map(|l| l - 1).collect();
    for ((line, b), (_, a)) in before.iter().zip(&after) {
        let (bi, ai): (Vec<f64>, Vec<f64>) = (
            b[6..].iter().map(|t| t.parse().unwrap()).collect(),
            a[6..].iter().map(|t| t.parse().unwrap()).collect(),
        );
        if broken_set.contains(line) {
            assert_ne!(bi, ai, "line {}", line + 1);
        } else {
            assert_eq!(bi, ai, "line {}", line + 1);
        }
    }
}
