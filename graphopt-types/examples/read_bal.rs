//! Times reading one BAL file into a [`BalProblem`] (what `graphopt optimize FILE.bal` pays
//! before optimizing), and prints the file's size, the seconds and the MB/s (10^6 bytes).
//!
//! ```text
//! cargo build --release -p graphopt-types --example read_bal
//! taskset -c 1 target/release/examples/read_bal /tmp/bal/street.bal
//! /usr/bin/time -v target/release/examples/read_bal /tmp/bal/street.bal   # peak RSS
//! ```

use std::path::PathBuf;
use std::time::Instant;

use graphopt_types::io::bal::BalProblem;

fn main() {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: read_bal FILE.bal");
        std::process::exit(2);
    };
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    let start = Instant::now();
    let problem = match BalProblem::read(&path) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{}: {} bytes, {} cameras, {} points, {} observations: {seconds:.3} s, {:.1} MB/s",
        path.display(),
        bytes,
        problem.cameras.len(),
        problem.points.len(),
        problem.num_observations(),
        bytes as f64 / seconds / 1e6
    );
}
