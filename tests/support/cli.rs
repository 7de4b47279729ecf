//! Running the `graphopt` binary from the integration tests, and their scratch directories.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `graphopt ARGS` (the binary cargo built for these tests) and returns what it printed.
pub fn graphopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graphopt"))
        .args(args)
        .output()
        .expect("run graphopt")
}

/// A fresh, empty directory for one test of one suite (named by both and the process id, so
/// that parallel tests and runs never share one).
pub fn temp_dir(suite: &str, test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("graphopt-{suite}-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
