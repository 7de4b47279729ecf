//! Reading input graphs, with a progress indicator on stderr for large files.
//!
//! Files larger than [`PROGRESS_BYTES`] show `reading FILE: NN %` while being parsed, updated
//! in place, when stderr is a terminal (never in pipes, logs or tests).

use std::io::{IsTerminal, Write};
use std::path::Path;

use graphopt_problem::G2oGraph;
use graphopt_problem::{Model, Problem, ReadOptions};

use super::{failure, Failure, EXIT_INPUT};

/// Files above this size show progress while read.
pub const PROGRESS_BYTES: u64 = 5 * 1024 * 1024;

/// Reads a file in any format (the problem API); errors are `file:line:col: expected …,
/// found `tok`` with exit code 3.
pub fn read_problem(path: &Path, options: &ReadOptions) -> Result<Problem, Failure> {
    let large = std::fs::metadata(path).is_ok_and(|m| m.len() > PROGRESS_BYTES);
    if !(large && std::io::stderr().is_terminal()) {
        return Problem::read_with(path, options, &mut |_, _| {}).map_err(failure);
    }
    let mut shown = u64::MAX;
    let name = path.display().to_string();
    let r = Problem::read_with(path, options, &mut |done, total| {
        let percent = (done * 100).checked_div(total).unwrap_or(100);
        if percent != shown {
            shown = percent;
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\rreading {name}: {percent:>3} %");
            let _ = err.flush();
        }
    });
    // Clear the progress line.
    eprint!("\r\x1b[2K");
    r.map_err(failure)
}

/// Reads a graph file (g2o or TORO) for drawing; a BAL problem is an input error.
pub fn read_graph(path: &Path) -> Result<G2oGraph, Failure> {
    match read_problem(path, &ReadOptions::default())?.into_model() {
        Model::Graph(g) => Ok(g),
        Model::Bal(_) => Err((
            EXIT_INPUT,
            format!("{}: a BAL problem has no graph to draw", path.display()),
        )),
    }
}
