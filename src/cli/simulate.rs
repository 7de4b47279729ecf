//! `graphopt simulate`.

use std::path::PathBuf;

use graphopt_types::sim::world2d::{World2d, World2dConfig};

use super::{Failure, EXIT_OUTPUT};

#[derive(clap::Subcommand)]
pub enum Command {
    /// A Manhattan-like 2D pose graph: odometry and loop closures with noise.
    #[command(
        after_help = "Example:\n  graphopt simulate 2d --poses 5000 --seed 7 -o world.g2o --ground-truth truth.g2o"
    )]
    #[command(name = "2d")]
    TwoD(TwoD),
}

#[derive(clap::Args)]
pub struct TwoD {
    /// Number of poses.
    #[arg(long, default_value_t = 1000)]
    poses: usize,
    /// Random seed (the same seed gives the same world).
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Fraction of false loop closures to add (relative to the genuine ones).
    #[arg(long, default_value_t = 0.0)]
    outliers: f64,
    /// Output file (g2o).
    #[arg(short = 'o', long, default_value = "simulated-2d.g2o")]
    output: PathBuf,
    /// Also write the true poses here (g2o vertices only).
    #[arg(long)]
    ground_truth: Option<PathBuf>,
}

pub fn run(cmd: Command) -> Result<(), Failure> {
    match cmd {
        Command::TwoD(a) => {
            let config = World2dConfig {
                poses: a.poses,
                outlier_fraction: a.outliers.max(0.0),
                ..Default::default()
            };
            let world = World2d::simulate(&config, a.seed);
            world
                .graph
                .write(&a.output)
                .map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
            eprintln!(
                "wrote {}: {} poses, {} odometry edges, {} loop closures, {} false closures",
                a.output.display(),
                world.graph.graph.num_vertices(),
                world.odometry_edges,
                world.loop_closures,
                world.outliers
            );
            if let Some(gt) = a.ground_truth {
                world
                    .ground_truth_graph()
                    .write(&gt)
                    .map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
                eprintln!("wrote {}", gt.display());
            }
            Ok(())
        }
    }
}
