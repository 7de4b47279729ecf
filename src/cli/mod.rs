//! Command-line interface (clap).
//!
//! Exit codes: 0 success; 2 usage error; 3 the input could not be read or parsed; 4 the
//! optimization failed (singular system, unanchored graph…); 5 an output could not be written.

mod info;
mod optimize;
mod simulate;
// `graphopt plot` (SVG pictures) and reading large inputs with progress.
mod plot;
mod progress;
mod replay;

use clap::{Parser, Subcommand};

/// Exit code: the command line was wrong (clap also exits with it).
pub const EXIT_USAGE: i32 = 2;
/// Exit code: the input could not be read or parsed.
pub const EXIT_INPUT: i32 = 3;
/// Exit code: the optimization failed.
pub const EXIT_OPTIMIZE: i32 = 4;
/// Exit code: an output file could not be written.
pub const EXIT_OUTPUT: i32 = 5;

#[derive(Parser)]
#[command(
    name = "graphopt",
    version,
    about = "Least-squares optimization on graphs (pose graphs, landmarks, bundle adjustment)",
    after_help = "Exit codes: 0 ok, 2 usage, 3 bad input, 4 optimization failed, 5 cannot write output.\n\nStart with `graphopt optimize` (a built-in simulated world), then `graphopt optimize your.g2o -o out.g2o`."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Optimize a graph file (g2o, TORO, or BAL bundle adjustment), or a built-in simulated 2D world when no file is given.
    #[command(
        after_help = "Examples:\n  graphopt optimize\n  graphopt optimize input_M3500_g2o.g2o -i 20 -o out.g2o --stats stats.json\n  graphopt optimize sphere2500.g2o --algorithm dogleg --solver pcg"
    )]
    Optimize(optimize::Args),
    /// Write a simulated world with noise (and optionally its ground truth).
    #[command(subcommand)]
    Simulate(simulate::Command),
    /// Describe a graph file (g2o, TORO or BAL): counts by type, components, fixed vertices, initial chi2.
    #[command(after_help = "Example:\n  graphopt info input_INTEL_g2o.g2o")]
    Info(info::Args),
    /// Draw a graph (trajectory, loop closures, landmarks; before and after optimization) or
    /// chi2 per iteration, as SVG.
    #[command(
        after_help = "Examples:\n  graphopt plot world.g2o -o map.svg\n  graphopt plot world.g2o --after optimized.g2o -o map.svg\n  graphopt plot sphere2500.g2o --projection xz -o side.svg\n  graphopt plot --stats stats.json -o chi2.svg\n\nOdometry is every edge between poses with consecutive file ids; every other pose-pose edge is\ndrawn as a loop closure. 3D graphs are drawn top-down unless --projection says otherwise."
    )]
    Plot(plot::Args),
    /// Replay a graph file pose by pose through the incremental optimizer (as an online SLAM
    /// system would build it): per-update latency percentiles, total time, final chi2.
    #[command(
        after_help = "Example:\n  graphopt replay input_M3500_g2o.g2o --stats replay.json -o final.g2o\n\nVertices are added in increasing id; a pose starts at the current estimate of the one before\nit composed with the odometry edge between them; every edge enters with its last vertex; one\nupdate per vertex (as ../shared/bench/py/run_gtsam_isam2.py does with GTSAM's iSAM2)."
    )]
    Replay(replay::Args),
}

/// Runs the command line; returns the exit code.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Optimize(a) => optimize::run(a),
        Command::Simulate(c) => simulate::run(c),
        Command::Info(a) => info::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Replay(a) => replay::run(a),
    };
    match result {
        Ok(()) => 0,
        Err((code, msg)) => {
            eprintln!("error: {msg}");
            code
        }
    }
}

/// A failure: exit code and message.
pub type Failure = (i32, String);

/// The exit code and message of a problem API error, by the stage that failed.
pub fn failure(e: graphopt_problem::ProblemError) -> Failure {
    let code = match e.stage() {
        graphopt_problem::ErrorStage::Input => EXIT_INPUT,
        graphopt_problem::ErrorStage::Optimize => EXIT_OPTIMIZE,
        graphopt_problem::ErrorStage::Output => EXIT_OUTPUT,
    };
    (code, e.to_string())
}

/// Writes `json` (pretty-printed) to `path` atomically: the `--stats` files.
/// Writes a text file atomically (a failed write keeps an existing file).
pub fn write_text(path: &std::path::Path, text: &str) -> Result<(), Failure> {
    graphopt_problem::write_atomic(path, text.as_bytes()).map_err(|e| (EXIT_OUTPUT, e.to_string()))
}

pub fn write_json(path: &std::path::Path, json: &serde_json::Value) -> Result<(), Failure> {
    graphopt_problem::write_atomic(
        path,
        serde_json::to_string_pretty(json).expect("json").as_bytes(),
    )
    .map_err(|e| (EXIT_OUTPUT, e.to_string()))
}
