//! The command line as a user meets it: exit codes (0 ok, 2 usage, 3 bad input, 4 optimization
//! failed, 5 cannot write output), compiler-style error messages, outputs never half-written,
//! and `--help` with an example for every subcommand.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn graphopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graphopt"))
        .args(args)
        .output()
        .expect("run graphopt")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("graphopt-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A small valid graph: three poses, odometry, pose 0 fixed.
const GOOD: &str = "\
VERTEX_SE2 0 0 0 0
VERTEX_SE2 1 1 0 0
VERTEX_SE2 2 2 0 0
FIX 0
EDGE_SE2 0 1 1 0 0 100 0 0 100 0 100
EDGE_SE2 1 2 1 0 0 100 0 0 100 0 100
";

/// Line 3, column 12: an edge to a vertex that does not exist.
const BAD: &str = "\
VERTEX_SE2 0 0 0 0
VERTEX_SE2 1 1 0 0
EDGE_SE2 0 7 1 0 0 100 0 0 100 0 100
";

#[test]
fn bad_input_exits_3_with_file_line_column_and_writes_nothing() {
    let dir = temp_dir("bad-input");
    let bad = dir.join("bad.g2o");
    std::fs::write(&bad, BAD).unwrap();
    let out_g2o = dir.join("out.g2o");
    let out_svg = dir.join("out.svg");
    let stats = dir.join("stats.json");
    let runs: Vec<Vec<&str>> = vec![
        vec![
            "optimize",
            s(&bad),
            "-o",
            s(&out_g2o),
            "--stats",
            s(&stats),
            "--plot",
            s(&out_svg),
        ],
        vec!["info", s(&bad)],
        vec!["plot", s(&bad), "-o", s(&out_svg)],
    ];
    for args in &runs {
        let out = graphopt(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(3), "{args:?}: {err}");
        assert!(
            err.contains(&format!(
                "error: {}:3:12: expected the id of a defined vertex",
                s(&bad)
            )),
            "{args:?}: {err}"
        );
        assert!(err.contains("found `7`"), "{args:?}: {err}");
    }
    // plot --after with a bad optimized file.
    let good = dir.join("good.g2o");
    std::fs::write(&good, GOOD).unwrap();
    let out = graphopt(&["plot", s(&good), "--after", s(&bad), "-o", s(&out_svg)]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("bad.g2o:3:12:"));
    for p in [&out_g2o, &out_svg, &stats] {
        assert!(!p.exists(), "{} written after a bad input", p.display());
    }
    // A file that does not exist.
    let missing = dir.join("missing.g2o");
    for args in [
        vec!["optimize", s(&missing)],
        vec!["info", s(&missing)],
        vec!["plot", s(&missing), "-o", s(&out_svg)],
    ] {
        let out = graphopt(&args);
        assert_eq!(out.status.code(), Some(3), "{args:?}");
        assert!(
            stderr(&out).contains("missing.g2o"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs graphopt with a directory in the way of its temporary output file (`.NAME.tmpPID`
/// beside `target`: the shell creates it with its own pid, then `exec`s graphopt, which keeps
/// that pid), so the atomic write must fail.
fn with_blocked_output(target: &Path, args: &[&str]) -> Output {
    let dir = target.parent().unwrap();
    let name = target.file_name().unwrap().to_str().unwrap();
    Command::new("sh")
        .arg("-c")
        .arg(r#"mkdir "$0/.$1.tmp$$" && shift && exec "$@""#)
        .arg(dir)
        .arg(name)
        .arg(env!("CARGO_BIN_EXE_graphopt"))
        .args(args)
        .output()
        .expect("run sh")
}

#[test]
fn unwritable_output_exits_5_and_leaves_an_existing_file_untouched() {
    let dir = temp_dir("unwritable");
    let good = dir.join("good.g2o");
    std::fs::write(&good, GOOD).unwrap();
    let keep = dir.join("keep.out");
    let cases: Vec<Vec<&str>> = vec![
        vec!["optimize", s(&good), "-q", "-o", s(&keep)],
        vec!["optimize", s(&good), "-q", "--stats", s(&keep)],
        vec!["optimize", s(&good), "-q", "--plot", s(&keep)],
        vec!["plot", s(&good), "-o", s(&keep)],
        vec!["simulate", "2d", "--poses", "20", "-o", s(&keep)],
    ];
    for args in &cases {
        std::fs::write(&keep, "precious").unwrap();
        let out = with_blocked_output(&keep, args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(5), "{args:?}: {err}");
        assert!(err.contains("error: cannot write"), "{args:?}: {err}");
        assert!(err.contains("keep.out"), "{args:?}: {err}");
        assert_eq!(
            std::fs::read_to_string(&keep).unwrap(),
            "precious",
            "{args:?}"
        );
        // Remove the blocker (a directory named after the pid of that run).
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                std::fs::remove_dir_all(p).unwrap();
            }
        }
    }
    // An output in a folder that does not exist.
    let nowhere = dir.join("no/such/folder/out.g2o");
    for args in [
        vec!["optimize", s(&good), "-q", "-o", s(&nowhere)],
        vec!["plot", s(&good), "-o", s(&nowhere)],
        vec!["simulate", "2d", "--poses", "20", "-o", s(&nowhere)],
    ] {
        let out = graphopt(&args);
        assert_eq!(out.status.code(), Some(5), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains("cannot write"), "{args:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        vec!["frobnicate"],
        vec!["optimize", "--iterations", "many"],
        vec!["plot"],
        vec!["plot", "x.g2o"],
        vec!["plot", "x.g2o", "--stats", "s.json", "-o", "y.svg"],
        vec!["plot", "x.g2o", "--projection", "diagonal", "-o", "y.svg"],
        vec!["simulate", "4d"],
        vec!["optimize", "--precision", "single"],
    ] {
        let out = graphopt(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    }
}

#[test]
fn optimization_failure_exits_4() {
    let dir = temp_dir("fail");
    // Pose 1 is fixed and nothing constrains pose 2: the system is singular for Gauss-Newton.
    let file = dir.join("loose.g2o");
    std::fs::write(
        &file,
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nVERTEX_SE2 2 5 5 0\nFIX 0\nEDGE_SE2 0 1 1 0 0 100 0 0 100 0 100\n",
    )
    .unwrap();
    let out_g2o = dir.join("out.g2o");
    let out = graphopt(&[
        "optimize",
        s(&file),
        "-q",
        "--algorithm",
        "gn",
        "-o",
        s(&out_g2o),
    ]);
    assert_eq!(out.status.code(), Some(4), "{}", stderr(&out));
    assert!(stderr(&out).starts_with("error: "), "{}", stderr(&out));
    assert!(!out_g2o.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn help_for_every_subcommand_has_an_example() {
    let top = graphopt(&["--help"]);
    assert!(top.status.success());
    let text = String::from_utf8_lossy(&top.stdout);
    assert!(
        text.contains("Exit codes: 0 ok, 2 usage, 3 bad input"),
        "{text}"
    );
    for sub in [
        vec!["optimize"],
        vec!["simulate", "2d"],
        vec!["info"],
        vec!["plot"],
    ] {
        let mut args = sub.clone();
        args.push("--help");
        let out = graphopt(&args);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}");
        assert!(text.contains("Example"), "{args:?}: {text}");
        assert!(
            text.contains(&format!("graphopt {}", sub.join(" "))),
            "{args:?}: {text}"
        );
    }
    let out = graphopt(&["simulate", "--help"]);
    assert!(out.status.success());
}

#[test]
fn mixed_and_double_precision_reach_the_same_optimum_on_a_3d_world() {
    let dir = temp_dir("precision");
    let world = dir.join("sphere.g2o");
    let out = graphopt(&["simulate", "3d", "--rings", "32", "-o", s(&world)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut chi2 = Vec::new();
    for precision in ["mixed", "double"] {
        let stats = dir.join(format!("{precision}.json"));
        let out = graphopt(&[
            "optimize",
            s(&world),
            "--precision",
            precision,
            "--stats",
            s(&stats),
            "-q",
        ]);
        assert!(out.status.success(), "{precision}: {}", stderr(&out));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let details = json["solver_details"].as_str().unwrap().to_string();
        assert_eq!(details.contains("f32"), precision == "mixed", "{details}");
        assert_eq!(json["stop_reason"], "converged", "{precision}");
        chi2.push(json["final_chi2"].as_f64().unwrap());
    }
    assert!(
        (chi2[0] - chi2[1]).abs() <= 1e-9 * chi2[1],
        "mixed {} vs double {}",
        chi2[0],
        chi2[1]
    );
}
