//! Reading input graphs, with a progress indicator on stderr for large files.
//!
//! Files larger than [`PROGRESS_BYTES`] show `reading FILE: NN %` while being parsed, updated
//! in place, when stderr is a terminal (never in pipes, logs or tests).

use std::io::{IsTerminal, Write};
use std::path::Path;

use graphopt_types::io::g2o::{G2oGraph, ReadOptions};

use super::{Failure, EXIT_INPUT};

/// Files above this size show progress while read.
pub const PROGRESS_BYTES: u64 = 5 * 1024 * 1024;

/// Reads a g2o file; errors are `file:line:col: expected …, found `tok`` with exit code 3.
pub fn read_graph(path: &Path) -> Result<G2oGraph, Failure> {
    read_graph_with(path, ReadOptions::default())
}

/// [`read_graph`] with reading options.
pub fn read_graph_with(path: &Path, options: ReadOptions) -> Result<G2oGraph, Failure> {
    let large = std::fs::metadata(path).is_ok_and(|m| m.len() > PROGRESS_BYTES);
    let result = if large && std::io::stderr().is_terminal() {
        let mut shown = u64::MAX;
        let name = path.display().to_string();
        let r = G2oGraph::read_with_options_progress(path, options, &mut |done, total| {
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
        r
    } else {
        G2oGraph::read_with(path, options)
    };
    result.map_err(|e| (EXIT_INPUT, e.to_string()))
}
