//! `graphopt simulate`.

use std::path::PathBuf;

use graphopt_problem::types::sim::world2d::{World2d, World2dConfig};
use graphopt_problem::types::sim::world3d::{self, Grid3dConfig, Sphere3dConfig};

use graphopt_problem::write_atomic;

use super::{Failure, EXIT_OUTPUT};

#[derive(clap::Subcommand)]
pub enum Command {
    /// A Manhattan-like 2D pose graph: odometry and loop closures with noise.
    #[command(
        after_help = "Example:\n  graphopt simulate 2d --poses 5000 --seed 7 -o world.g2o --ground-truth truth.g2o"
    )]
    #[command(name = "2d")]
    TwoD(TwoD),
    /// A 3D pose graph (SE3:QUAT): poses on a sphere (as sphere2500) or on a 3D grid.
    #[command(
        after_help = "Examples:\n  graphopt simulate 3d -o sphere.g2o --ground-truth truth.g2o\n  graphopt simulate 3d --world grid --size 10 -o grid.g2o"
    )]
    #[command(name = "3d")]
    ThreeD(ThreeD),
    /// A bundle-adjustment problem (BAL format): cameras on a circle around a point cloud, or
    /// (`--layout street`) along a street with points on the facades, each seen by a few
    /// consecutive cameras, as in the BAL city problems.
    #[command(
        after_help = "Example:\n  graphopt simulate ba --cameras 32 --points 2000 -o ba.txt --ground-truth ba-truth.txt\n  graphopt optimize ba.txt -o ba-opt.txt\n  graphopt simulate ba --layout street --cameras 1778 --points 1000000 -o venice-like.txt"
    )]
    #[command(name = "ba")]
    Ba(BaArgs),
}

#[derive(clap::Args)]
pub struct BaArgs {
    /// Scene: `ring` (cameras around a point cloud: every camera sees most points) or `street`
    /// (cameras along a street, points on the facades, tracks of 2 to 12 views).
    #[arg(long, default_value = "ring")]
    layout: graphopt_problem::types::sim::ba::BaLayout,
    /// Number of cameras.
    #[arg(long, default_value_t = 16)]
    cameras: usize,
    /// Number of points generated (those seen by fewer than two cameras are dropped).
    #[arg(long, default_value_t = 500)]
    points: usize,
    /// Random seed (the same seed gives the same problem).
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Output file (BAL).
    #[arg(short = 'o', long, default_value = "simulated-ba.txt")]
    output: PathBuf,
    /// Also write the problem with the true cameras and points here (BAL).
    #[arg(long)]
    ground_truth: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum World3dKind {
    /// Rings of poses on a sphere, each ring linked to the previous one.
    Sphere,
    /// A boustrophedon path through a cubic lattice, linked to lattice neighbours.
    Grid,
}

#[derive(clap::Args)]
pub struct ThreeD {
    /// Which world.
    #[arg(long, value_enum, default_value = "sphere")]
    world: World3dKind,
    /// Sphere: number of rings (and poses per ring).
    #[arg(long, default_value_t = 50)]
    rings: usize,
    /// Grid: cells along each axis.
    #[arg(long, default_value_t = 8)]
    size: usize,
    /// Random seed (the same seed gives the same world).
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// False loop closures to add, as a fraction of the genuine ones (random pose pairs,
    /// random measurements, the information of a true closure).
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION")]
    outliers: f64,
    /// Output file (g2o).
    #[arg(short = 'o', long, default_value = "simulated-3d.g2o")]
    output: PathBuf,
    /// Also write the true poses here (g2o vertices), and one `# FALSE_EDGE i j` comment line
    /// per false loop closure.
    #[arg(long)]
    ground_truth: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct TwoD {
    /// Number of poses.
    #[arg(long, default_value_t = 1000)]
    poses: usize,
    /// Random seed (the same seed gives the same world).
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// False loop closures to add, as a fraction of the genuine ones (random pose pairs,
    /// random measurements, the information of a true closure).
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION")]
    outliers: f64,
    /// Output file (g2o).
    #[arg(short = 'o', long, default_value = "simulated-2d.g2o")]
    output: PathBuf,
    /// Also write the true poses here (g2o vertices), and one `# FALSE_EDGE i j` comment line
    /// per false loop closure.
    #[arg(long)]
    ground_truth: Option<PathBuf>,
}

pub fn run(cmd: Command) -> Result<(), Failure> {
    match cmd {
        Command::Ba(a) => {
            let config = graphopt_problem::types::sim::ba::BaConfig {
                num_cameras: a.cameras.max(2),
                num_points: a.points.max(1),
                layout: a.layout,
                ..Default::default()
            };
            let world = graphopt_problem::types::sim::ba::simulate(&config, a.seed);
            let what = format!(
                "{} cameras, {} points, {} observations",
                world.problem.cameras.len(),
                world.problem.points.len(),
                world.problem.num_observations()
            );
            write_world(&a.output, &what, |p| world.problem.write(p))?;
            if let Some(gt) = &a.ground_truth {
                write_world(gt, "ground truth", |p| world.ground_truth().write(p))?;
            }
            Ok(())
        }
        Command::ThreeD(a) => {
            let world = match a.world {
                World3dKind::Sphere => world3d::sphere(
                    &Sphere3dConfig {
                        rings: a.rings.max(2),
                        poses_per_ring: a.rings.max(2),
                        outlier_fraction: outliers_arg(a.outliers)?,
                        ..Default::default()
                    },
                    a.seed,
                ),
                World3dKind::Grid => world3d::grid(
                    &Grid3dConfig {
                        size: [a.size.max(1); 3],
                        outlier_fraction: outliers_arg(a.outliers)?,
                        ..Default::default()
                    },
                    a.seed,
                ),
            };
            let what = format!(
                "{} poses, {} odometry edges, {} loop closures, {} false closures",
                world.graph.graph.num_vertices(),
                world.odometry_edges,
                world.loop_closures,
                world.outliers
            );
            write_world(&a.output, &what, |p| world.graph.write(p).map(|_| ()))?;
            if let Some(gt) = &a.ground_truth {
                write_world(gt, "ground truth", |p| {
                    write_atomic(p, world.ground_truth_text().as_bytes())
                })?;
            }
            Ok(())
        }
        Command::TwoD(a) => {
            let config = World2dConfig {
                outlier_fraction: outliers_arg(a.outliers)?,
                ..World2dConfig::for_poses(a.poses)
            };
            let world = World2d::simulate(&config, a.seed);
            let what = format!(
                "{} poses, {} odometry edges, {} loop closures, {} false closures",
                world.graph.graph.num_vertices(),
                world.odometry_edges,
                world.loop_closures,
                world.outliers
            );
            write_world(&a.output, &what, |p| world.graph.write(p).map(|_| ()))?;
            if let Some(gt) = &a.ground_truth {
                write_world(gt, "ground truth", |p| {
                    write_atomic(p, world.ground_truth_text().as_bytes())
                })?;
            }
            Ok(())
        }
    }
}

/// `--outliers`: a finite, non-negative fraction.
fn outliers_arg(f: f64) -> Result<f64, Failure> {
    if f.is_finite() && f >= 0.0 {
        Ok(f)
    } else {
        Err((
            super::EXIT_USAGE,
            format!("--outliers {f}: expected a finite fraction >= 0 (0.2: one false loop closure per five genuine ones)"),
        ))
    }
}

/// Writes one simulated file (atomically, by `write`) and says what it holds.
fn write_world(
    path: &std::path::Path,
    what: &str,
    write: impl FnOnce(&std::path::Path) -> Result<(), graphopt_problem::types::io::WriteError>,
) -> Result<(), Failure> {
    write(path).map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
    eprintln!("wrote {}: {what}", path.display());
    Ok(())
}
