//! `graphopt optimize`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use graphopt_core::{AlgorithmKind, Optimizer, Options, SolverKind, Summary};
use graphopt_types::init::{Guess, StartReport};
use graphopt_types::io::g2o::G2oGraph;
use graphopt_types::io::write_atomic;
use graphopt_types::sim::world2d::{World2d, World2dConfig};

use super::{Failure, EXIT_INPUT, EXIT_OPTIMIZE, EXIT_OUTPUT};

#[derive(clap::Args)]
pub struct Args {
    /// Input graph: g2o, or a BAL bundle-adjustment problem (detected by content). Without it,
    /// a simulated 2D world is optimized.
    input: Option<PathBuf>,
    /// Input format; detected from the content when not given.
    #[arg(long, value_enum)]
    format: Option<Format>,
    /// Write the optimized graph here (in the input's format: g2o or BAL).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Maximum number of iterations.
    #[arg(short = 'i', long = "iterations", default_value_t = 100)]
    max_iterations: usize,
    /// Step policy: gn, lm or dogleg.
    #[arg(long, default_value = "lm")]
    algorithm: AlgorithmKind,
    /// Linear solver: cholesky, dense, pcg or schur (Schur complement on the points, then sparse
    /// Cholesky). Default: schur for BAL problems, cholesky otherwise.
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Precision of the sparse Cholesky's supernodal factorization (3D graphs): `mixed` factors
    /// in f32 and refines each step in f64 to a 1e-6 relative residual, falling back to f64 when
    /// that does not converge; `double` factors in f64.
    #[arg(long, default_value = "mixed")]
    precision: graphopt_core::solver::Precision,
    /// Hold these vertex ids (file ids) fixed, comma-separated.
    #[arg(long, value_delimiter = ',')]
    fix: Vec<i64>,
    /// Threads for linearization (results do not depend on it). Default: all cores.
    #[arg(long)]
    threads: Option<usize>,
    /// Write statistics (chi2 per iteration, timings) as JSON here.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Levenberg-Marquardt's damping schedule: nielsen, ceres, ceres-nonmonotonic, gtsam or
    /// undamped-first (see the README's table). Default: the library's.
    #[arg(long, value_name = "SCHEDULE")]
    lm_schedule: Option<graphopt_core::LmSchedule>,
    /// Function tolerance (Ceres' function_tolerance): stop ("converged") when an accepted step
    /// changes chi2 by less than this fraction of it. Default: the library's.
    #[arg(long = "function-tolerance", visible_aliases = ["tolerance", "rel-tol"], value_name = "X")]
    function_tolerance: Option<f64>,
    /// Gradient tolerance: stop ("small_gradient") when the largest gradient entry is below
    /// this. Default: the library's.
    #[arg(long, value_name = "X")]
    gradient_tolerance: Option<f64>,
    /// Parameter tolerance: stop ("small_step") when an accepted step's largest entry (in
    /// tangent coordinates) is below this. Default: the library's.
    #[arg(long, value_name = "X")]
    parameter_tolerance: Option<f64>,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
    /// Also draw the graph before and after optimizing, as an SVG picture (see `graphopt plot`).
    #[arg(long, value_name = "SVG")]
    plot: Option<PathBuf>,
    /// Initial estimate: `auto` (the default for pose graphs) computes the global
    /// initialization and starts from whichever of it and the file's estimate has the lower
    /// chi2; `none` keeps the file's estimate; `global` (rotation-first: orientations, then
    /// positions, each by a linear least-squares solve) and `spanning-tree` (compose
    /// measurements along a shortest-path tree from the fixed poses, as g2o's -guess) always
    /// start from that guess. `--guess` alone means `global`; write it after the input file, or
    /// as `--guess=KIND`. With `global` or `spanning-tree`, edges-only files load too: vertices
    /// that no line defines are created at the origin. The stats JSON says which start was used.
    #[arg(long, value_name = "KIND", num_args = 0..=1, default_value = "auto", default_missing_value = "global")]
    guess: graphopt_types::init::Guess,
    /// Robust kernel on every edge: huber, pseudohuber, cauchy, gemanmcclure, welsch, fair,
    /// tukey, saturated or dcs (case-insensitive), e.g. `cauchy:2`. WIDTH is in units of the
    /// whitened error norm √(eᵀΩe) (standard deviations), default 1 as g2o.
    #[arg(long, value_name = "NAME[:WIDTH]", value_parser = graphopt_core::robust::parse_kernel)]
    robust_kernel: Option<std::sync::Arc<dyn graphopt_core::RobustKernel>>,
    /// Apply --robust-kernel only to edges between non-consecutive ids, |i − j| ≠ 1 (loop
    /// closures, landmarks; not odometry nor priors), as g2o's -nonSequential.
    #[arg(long, requires = "robust_kernel")]
    robust_non_sequential: bool,
    /// Marginal covariances of these vertex ids (file ids), comma-separated, at the solution, in
    /// each vertex's tangent (oplus) coordinates: in the stats JSON as "marginals", else printed.
    #[arg(long, value_delimiter = ',', value_name = "ID,...")]
    marginals: Vec<i64>,
    /// Reject outliers by graduated non-convexity, with no width to tune: `tls` (truncated least
    /// squares, the default for `--gnc` alone) or `gm` (Geman-McClure). Odometry (edges between
    /// consecutive ids) and priors are known inliers; the inlier threshold of an edge is the
    /// 0.999 chi-square quantile of its dimension. The stats JSON then reports `rejected_edges`
    /// (weight < 0.5) and `rejected_edge_ids`; `-o` keeps every edge unless --drop-rejected.
    /// Write it after the input file, or as `--gnc=LOSS`. With --gnc, `--guess auto` keeps the
    /// file's estimate (a global initialization would be distorted by the false closures).
    #[arg(long, value_name = "LOSS", num_args = 0..=1, default_missing_value = "tls",
          conflicts_with = "robust_kernel")]
    gnc: Option<graphopt_core::GncLoss>,
    /// With --gnc: the inlier threshold of an edge is the chi-square quantile of its dimension
    /// at this probability (default 0.999).
    #[arg(long, value_name = "P", requires = "gnc", value_parser = probability)]
    gnc_probability: Option<f64>,
    /// With --gnc: write the output without the rejected edges.
    #[arg(long, requires = "gnc")]
    drop_rejected: bool,
    /// Replace each information matrix that is not positive definite by the nearest positive
    /// definite one (eigenvalues raised to at least 1e-6 of the largest) instead of stopping
    /// with an error; `-o` writes the repaired matrices, the stats report `repaired_information`.
    #[arg(long)]
    repair_information: bool,
}

/// `--gnc-probability`: a probability strictly between 0 and 1.
fn probability(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(p) if p > 0.0 && p < 1.0 => Ok(p),
        _ => Err(format!(
            "expected a probability strictly between 0 and 1, found '{s}'"
        )),
    }
}

/// File formats `optimize` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// g2o text format.
    G2o,
    /// Bundle Adjustment in the Large (`problem-*.txt`).
    Bal,
}

pub fn run(args: Args) -> Result<(), Failure> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.threads {
        pool = pool.num_threads(n.max(1));
    }
    let pool = pool
        .build()
        .map_err(|e| (EXIT_OPTIMIZE, format!("cannot start threads: {e}")))?;
    pool.install(|| run_inner(&args))
}

fn load(args: &Args) -> Result<(G2oGraph, String), Failure> {
    match &args.input {
        Some(path) => {
            let t = Instant::now();
            let g = if creates_vertices(args.guess) {
                read_for_guess(path, args)?
            } else {
                super::progress::read_graph_with(
                    path,
                    graphopt_types::io::g2o::ReadOptions {
                        repair_information: args.repair_information,
                        ..Default::default()
                    },
                )?
            };
            if !args.quiet {
                eprintln!(
                    "read {}: {} vertices, {} edges in {:.3} s",
                    path.display(),
                    g.graph.num_vertices(),
                    g.graph.num_edges(),
                    t.elapsed().as_secs_f64()
                );
                for (tag, n) in &g.skipped {
                    eprintln!("warning: skipped {n} line(s) with unknown tag {tag}");
                }
                if !g.repaired_information.is_empty() {
                    let first: Vec<String> = g
                        .repaired_information
                        .iter()
                        .take(5)
                        .map(|l| l.to_string())
                        .collect();
                    eprintln!(
                        "note: repaired {} information matrices that were not positive definite (lines {}{})",
                        g.repaired_information.len(),
                        first.join(", "),
                        if g.repaired_information.len() > 5 { ", ..." } else { "" }
                    );
                }
            }
            Ok((g, path.display().to_string()))
        }
        None => {
            let world = World2d::simulate(&World2dConfig::default(), 42);
            if !args.quiet {
                eprintln!(
                    "no input file: optimizing a simulated 2D world ({} poses, {} odometry edges, {} loop closures; seed 42)",
                    world.graph.graph.num_vertices(),
                    world.odometry_edges,
                    world.loop_closures
                );
            }
            Ok((world.graph, "simulated-2d".into()))
        }
    }
}

fn run_inner(args: &Args) -> Result<(), Failure> {
    if let Some(path) = &args.input {
        if input_format(args, path)? == Format::Bal {
            if args.gnc.is_some() || args.repair_information {
                return Err((
                    super::EXIT_USAGE,
                    "--gnc and --repair-information work on g2o graphs, not on BAL problems".into(),
                ));
            }
            return run_bal(args, path);
        }
    }
    let (mut g, name) = load(args)?;
    for id in &args.fix {
        let v = *g.by_id.get(id).ok_or_else(|| {
            (
                EXIT_INPUT,
                format!("--fix {id}: no vertex with this id in {name}"),
            )
        })?;
        g.graph.set_fixed(v, true);
    }
    // Gauge: as g2o, hold the pose (a vertex of the largest dimension) with the smallest id
    // when nothing anchors the graph.
    let has_prior = g.graph.edge_vertex_lists().any(|vs| vs.len() == 1);
    if g.graph.num_fixed() == 0 && !has_prior {
        let max_dim = g
            .by_id
            .values()
            .map(|&v| g.graph.vertex_dim(v))
            .max()
            .unwrap_or(0);
        let gauge = g
            .by_id
            .iter()
            .filter(|(_, &v)| g.graph.vertex_dim(v) == max_dim)
            .min_by_key(|(id, _)| **id);
        if let Some((&id, &v)) = gauge {
            g.graph.set_fixed(v, true);
            if !args.quiet {
                eprintln!("note: no vertex is fixed; fixing vertex {id} (the pose with the smallest id) to remove the gauge freedom");
            }
        }
    }
    // With --gnc, `auto` keeps the file's estimate: a global initialization solves with every
    // edge, the false closures included, and GNC starts from what they distort.
    let guess = match (args.gnc, args.guess) {
        (Some(_), Guess::Auto) => Guess::None,
        (_, guess) => guess,
    };
    let start = apply_guess(&mut g, guess, &name, args.quiet)?;
    if let Some(kernel) = &args.robust_kernel {
        // g2o's -nonSequential: edges of two or more vertices whose first two ids differ by
        // other than 1.
        let (ids, non_seq) = (&g.file_ids, args.robust_non_sequential);
        let n = g.graph.set_robust_kernel_where(Some(kernel.clone()), |vs| {
            !non_seq || (vs.len() >= 2 && (ids[vs[0].index()] - ids[vs[1].index()]).abs() != 1)
        });
        if !args.quiet {
            eprintln!(
                "robust kernel {} on {n} of {} edges",
                kernel.name(),
                g.graph.num_edges()
            );
        }
    }
    let options = Options {
        algorithm: args.algorithm,
        solver: choose_solver(args, &mut g.graph),
        precision: args.precision,
        ..stopping(args)
    };
    // --plot: the initial estimate, kept before optimizing.
    let plot_before = args
        .plot
        .as_ref()
        .map(|_| super::plot::MapView::new(&g, super::plot::Projection::Xy));
    let (summary, gnc) = match args.gnc {
        Some(loss) => {
            let (summary, gnc) = gnc_and_report(args, options, loss, &mut g, &name)?;
            (summary, Some(gnc))
        }
        None => (
            optimize_and_report(args, options, &mut g.graph, &name, Some(&start))?,
            None,
        ),
    };
    let marginals = marginals_json(&g, &args.marginals, &name)?;
    if let (Some(m), None, false) = (&marginals, &args.stats, args.quiet) {
        let text = serde_json::to_string_pretty(m).expect("json");
        println!("marginal covariances: {text}");
    }
    let mut extra = serde_json::Map::new();
    if let Some(m) = marginals {
        extra.insert("marginals".into(), m);
    }
    if args.repair_information {
        extra.insert(
            "repaired_information".into(),
            serde_json::json!(g.repaired_information.len()),
        );
        extra.insert(
            "repaired_information_lines".into(),
            serde_json::json!(g.repaired_information),
        );
    }
    if let Some(gnc) = &gnc {
        for (k, v) in gnc_json(&g, gnc) {
            extra.insert(k, v);
        }
    }
    write_stats(args, &g.graph, &summary, Some(&start), extra)?;
    if let Some(path) = &args.output {
        if let (Some(gnc), true) = (&gnc, args.drop_rejected) {
            let keep: Vec<bool> = gnc
                .weights
                .iter()
                .map(|&w| w >= graphopt_core::gnc::REJECTED_BELOW)
                .collect();
            let dropped = g.graph.retain_edges(&keep);
            if !args.quiet {
                eprintln!("--drop-rejected: writing without the {dropped} rejected edges");
            }
        }
        write_output(&g, path, args.quiet)?;
    }
    if let (Some(path), Some(before)) = (&args.plot, &plot_before) {
        let after = super::plot::MapView::new(&g, super::plot::Projection::Xy);
        super::plot::write_map(path, &after, Some(before), &name)?;
        if !args.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// The library's defaults with the step schedule and stopping rules given on the command line.
fn stopping(args: &Args) -> Options {
    let d = Options::default();
    Options {
        max_iterations: args.max_iterations,
        lm_schedule: args.lm_schedule.unwrap_or(d.lm_schedule),
        relative_tolerance: args.function_tolerance.unwrap_or(d.relative_tolerance),
        gradient_tolerance: args.gradient_tolerance.unwrap_or(d.gradient_tolerance),
        step_tolerance: args.parameter_tolerance.unwrap_or(d.step_tolerance),
        ..d
    }
}

/// The solver for a g2o graph: `--solver`, else the Schur complement for bundle adjustment
/// (projection edges present), else sparse Cholesky. With the Schur complement, landmark points
/// (`VERTEX_TRACKXYZ`, `VERTEX_XY`) are marked for elimination.
fn choose_solver(args: &Args, graph: &mut graphopt_core::Graph) -> SolverKind {
    use graphopt_types::{EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU, VertexPointXY, VertexPointXYZ};
    let is_ba = !graph.edges_of::<EdgeProjectXYZ2UV, 2, 9>().is_empty()
        || !graph.edges_of::<EdgeProjectXYZ2UVU, 3, 9>().is_empty();
    let solver = args.solver.unwrap_or(if is_ba {
        SolverKind::Schur
    } else {
        SolverKind::Cholesky
    });
    if solver == SolverKind::Schur {
        for id in graph.vertex_ids_of::<VertexPointXYZ>() {
            graph.set_marginalized(id, true);
        }
        for id in graph.vertex_ids_of::<VertexPointXY>() {
            graph.set_marginalized(id, true);
        }
    }
    solver
}

/// The format of the input: `--format`, or detected from the first line.
fn input_format(args: &Args, path: &Path) -> Result<Format, Failure> {
    if let Some(f) = args.format {
        return Ok(f);
    }
    use std::io::Read;
    let mut head = vec![0u8; 4096];
    let mut n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| (EXIT_INPUT, format!("{}: {e}", path.display())))?;
    if graphopt_types::io::is_gzip(&head[..n]) {
        // Compressed (BAL files are distributed as .bz2/.gz): look at the decompressed text.
        head = graphopt_types::io::read_file(path).map_err(|e| (EXIT_INPUT, e.to_string()))?;
        n = head.len().min(4096);
    }
    Ok(if graphopt_types::io::bal::looks_like_bal(&head[..n]) {
        Format::Bal
    } else {
        Format::G2o
    })
}

/// Runs the optimizer with per-iteration lines and a summary line.
fn optimize_and_report(
    args: &Args,
    options: Options,
    graph: &mut graphopt_core::Graph,
    name: &str,
    start: Option<&StartReport>,
) -> Result<Summary, Failure> {
    let quiet = args.quiet;
    let mut optimizer = Optimizer::new(options).on_iteration(move |s| {
        if !quiet {
            println!(
                "iteration {:>4}  chi2 {:>20.6}  lambda {:>10.3e}  time {:>8.4} s{}",
                s.iteration,
                s.chi2,
                s.lambda,
                s.seconds,
                if s.accepted { "" } else { "  (rejected)" }
            );
        }
    });
    let mut summary = optimizer
        .optimize(graph)
        .map_err(|e| (EXIT_OPTIMIZE, format!("{name}: {e}")))?;
    // The time to converge includes computing the start.
    summary.seconds += start.map_or(0.0, |s| s.seconds);
    if !args.quiet {
        println!(
            "{}: {} after {} iterations: chi2 {:.6} -> {:.6} in {:.3} s ({} unknowns, {} + {})",
            name,
            summary.stop_reason,
            summary.iterations,
            summary.initial_chi2,
            summary.final_chi2,
            summary.seconds,
            summary.unknowns,
            summary.algorithm,
            summary.solver
        );
        if graph.has_robust_kernels() {
            println!(
                "robust chi2 (the objective) {:.6} -> {:.6}",
                summary.initial_robust_chi2, summary.final_robust_chi2
            );
        }
    }
    Ok(summary)
}

/// `--marginals`: `{"ID": [[row], ...]}`, the covariance blocks at the current estimate.
fn marginals_json(
    g: &G2oGraph,
    ids: &[i64],
    name: &str,
) -> Result<Option<serde_json::Value>, Failure> {
    if ids.is_empty() {
        return Ok(None);
    }
    let vs = ids
        .iter()
        .map(|id| {
            g.by_id.get(id).copied().ok_or_else(|| {
                (
                    EXIT_INPUT,
                    format!("--marginals {id}: no vertex with this id in {name}"),
                )
            })
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    let cov = graphopt_core::marginals::covariances(&g.graph, &vs, &[])
        .map_err(|e| (EXIT_OPTIMIZE, format!("{name}: --marginals: {e}")))?;
    let mut map = serde_json::Map::new();
    for (id, m) in ids.iter().zip(&cov.blocks) {
        let rows: Vec<Vec<f64>> = m.row_iter().map(|r| r.iter().copied().collect()).collect();
        map.insert(id.to_string(), serde_json::json!(rows));
    }
    Ok(Some(serde_json::Value::Object(map)))
}

/// `--gnc`: graduated non-convexity with odometry (consecutive file ids) and priors as known
/// inliers; prints the iterations as `optimize` does, then what was rejected.
fn gnc_and_report(
    args: &Args,
    options: Options,
    loss: graphopt_core::GncLoss,
    g: &mut G2oGraph,
    name: &str,
) -> Result<(Summary, graphopt_core::GncSummary), Failure> {
    let quiet = args.quiet;
    let mut optimizer = Optimizer::new(options).on_iteration(move |s| {
        if !quiet {
            println!(
                "iteration {:>4}  chi2 {:>20.6}  lambda {:>10.3e}  time {:>8.4} s{}",
                s.iteration,
                s.chi2,
                s.lambda,
                s.seconds,
                if s.accepted { "" } else { "  (rejected)" }
            );
        }
    });
    let mut gnc_options = graphopt_core::GncOptions {
        loss,
        ..Default::default()
    };
    if let Some(p) = args.gnc_probability {
        gnc_options.inlier_probability = p;
    }
    let ids = &g.file_ids;
    let gnc = optimizer
        .optimize_gnc(
            &mut g.graph,
            &gnc_options,
            graphopt_core::gnc::sequential_inliers(ids),
        )
        .map_err(|e| (EXIT_OPTIMIZE, format!("{name}: {e}")))?;
    let summary = gnc.summary.clone();
    if !args.quiet {
        let known = gnc.known_inlier.iter().filter(|&&k| k).count();
        println!(
            "{}: gnc {} {} after {} stages ({} iterations, {} + {}): rejected {} of {} edges ({} known inliers); chi2 {:.6} -> {:.6}, weighted {:.6}, in {:.3} s",
            name,
            loss,
            gnc.stop.as_str(),
            gnc.stages,
            summary.iterations,
            summary.algorithm,
            summary.solver,
            gnc.rejected().len(),
            gnc.weights.len(),
            known,
            summary.initial_chi2,
            summary.final_chi2,
            summary.final_robust_chi2,
            summary.seconds
        );
    }
    Ok((summary, gnc))
}

/// The stats fields of a GNC run: `rejected_edges` (count), `rejected_edge_ids` (`[id_i, id_j]`
/// file ids of each rejected edge, in file order of edge types) and `gnc` (loss, stages, ...).
fn gnc_json(g: &G2oGraph, gnc: &graphopt_core::GncSummary) -> Vec<(String, serde_json::Value)> {
    let rejected = gnc.rejected();
    let lists: Vec<Vec<graphopt_core::AnyVertexId>> = g.graph.edge_vertex_lists().collect();
    let ids: Vec<Vec<i64>> = rejected
        .iter()
        .map(|&k| lists[k].iter().map(|v| g.file_ids[v.index()]).collect())
        .collect();
    vec![
        ("rejected_edges".into(), serde_json::json!(rejected.len())),
        ("rejected_edge_ids".into(), serde_json::json!(ids)),
        (
            "gnc".into(),
            serde_json::json!({
                "loss": gnc.loss.as_str(),
                "stages": gnc.stages,
                "stop": gnc.stop.as_str(),
                "mu": gnc.mu,
                "known_inliers": gnc.known_inlier.iter().filter(|&&k| k).count(),
                "stage_iterations": gnc.stage_iterations,
                "readmitted": gnc.readmitted,
            }),
        ),
    ]
}

fn write_stats(
    args: &Args,
    graph: &graphopt_core::Graph,
    summary: &Summary,
    start: Option<&StartReport>,
    extra: serde_json::Map<String, serde_json::Value>,
) -> Result<(), Failure> {
    if let Some(path) = &args.stats {
        let mut json = stats_json(graph, summary, start);
        for (k, v) in extra {
            json[k] = v;
        }
        write_atomic(
            path,
            serde_json::to_string_pretty(&json)
                .expect("json")
                .as_bytes(),
        )
        .map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
    }
    Ok(())
}

/// A BAL problem: points are marginalized (Schur complement by default), chi2 is the sum of
/// squared reprojection errors, `-o` writes BAL.
fn run_bal(args: &Args, path: &Path) -> Result<(), Failure> {
    let t = Instant::now();
    let mut p =
        graphopt_types::io::bal::BalProblem::read(path).map_err(|e| (EXIT_INPUT, e.to_string()))?;
    let name = path.display().to_string();
    if !args.quiet {
        eprintln!(
            "read {name} (BAL): {} cameras, {} points, {} observations in {:.3} s",
            p.cameras.len(),
            p.points.len(),
            p.num_observations(),
            t.elapsed().as_secs_f64()
        );
    }
    if !args.fix.is_empty() {
        for &c in &args.fix {
            let id = usize::try_from(c)
                .ok()
                .and_then(|c| p.cameras.get(c).copied())
                .ok_or_else(|| {
                    (
                        EXIT_INPUT,
                        format!("--fix {c}: no camera with this index in {name}"),
                    )
                })?;
            p.graph.set_fixed(id, true);
        }
    }
    let options = Options {
        algorithm: args.algorithm,
        solver: args.solver.unwrap_or(SolverKind::Schur),
        precision: args.precision,
        // BAL has no gauge-fixing convention: the scene floats, as in Ceres and GTSAM; LM's
        // damping handles the 7 free directions.
        fix_gauge: false,
        free_gauge: true,
        ..stopping(args)
    };
    let summary = optimize_and_report(args, options, &mut p.graph, &name, None)?;
    write_stats(args, &p.graph, &summary, None, serde_json::Map::new())?;
    if let Some(out) = &args.output {
        p.write(out).map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
        if !args.quiet {
            eprintln!("wrote {}", out.display());
        }
    }
    Ok(())
}

/// `--guess`: reads `path` creating the vertices that edges refer to but no line defines.
fn read_for_guess(path: &Path, args: &Args) -> Result<G2oGraph, Failure> {
    let quiet = args.quiet;
    let options = graphopt_types::io::g2o::ReadOptions {
        create_missing_vertices: true,
        repair_information: args.repair_information,
    };
    let g = G2oGraph::read_with(path, options).map_err(|e| (EXIT_INPUT, e.to_string()))?;
    if !g.created_vertices.is_empty() && !quiet {
        eprintln!(
            "note: created {} vertices at the origin that edges refer to but no line defines",
            g.created_vertices.len()
        );
    }
    Ok(g)
}

/// Whether `guess` reads edges-only files (creating the vertices no line defines): the explicit
/// guesses do, as they place every vertex; `auto` and `none` read strictly.
fn creates_vertices(guess: Guess) -> bool {
    matches!(guess, Guess::Global | Guess::SpanningTree)
}

/// `--guess`: chooses the starting estimate (after the gauge is fixed), see
/// [`graphopt_types::init::start`].
fn apply_guess(
    g: &mut G2oGraph,
    guess: Guess,
    name: &str,
    quiet: bool,
) -> Result<StartReport, Failure> {
    let r = graphopt_types::init::start(&mut g.graph, guess)
        .map_err(|e| (EXIT_OPTIMIZE, format!("{name}: {e}")))?;
    if !quiet {
        if let Some(e) = &r.failure {
            eprintln!("note: {e}; starting from the file's estimate");
        }
        match (guess, r.guess_chi2) {
            (Guess::Global | Guess::SpanningTree, _) => eprintln!(
                "initial guess ({guess}): {} vertices set, chi2 {:.6} -> {:.6} in {:.3} s",
                r.vertices_set, r.file_chi2, r.start_chi2, r.seconds
            ),
            (Guess::Auto, Some(chi2)) => eprintln!(
                "start: {} (file chi2 {:.6}, global initialization {chi2:.6}, {:.3} s)",
                r.start, r.file_chi2, r.seconds
            ),
            _ => {}
        }
    }
    Ok(r)
}

fn write_output(g: &G2oGraph, path: &Path, quiet: bool) -> Result<(), Failure> {
    let unwritten = g.write(path).map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
    if unwritten > 0 && !quiet {
        eprintln!("warning: {unwritten} edge(s) of types without a g2o tag were not written");
    }
    if !quiet {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// The stats JSON read by `../shared/bench/py/run_graphopt.py`: keep these field names.
/// `initial_chi2` is the chi2 the iterations started from (after any guess, so equal to
/// `start_chi2`); `file_chi2` is the file's; `seconds` includes `start_seconds`.
fn stats_json(
    graph: &graphopt_core::Graph,
    s: &Summary,
    start: Option<&StartReport>,
) -> serde_json::Value {
    let (kind, file_chi2, start_chi2, start_seconds) = match start {
        Some(r) => (r.start.as_str(), r.file_chi2, r.start_chi2, r.seconds),
        None => ("file", s.initial_chi2, s.initial_chi2, 0.0),
    };
    serde_json::json!({
        "start": kind,
        "start_chi2": start_chi2,
        "file_chi2": file_chi2,
        "start_seconds": start_seconds,
        "vertices": graph.num_vertices(),
        "edges": graph.num_edges(),
        "initial_chi2": s.initial_chi2,
        "final_chi2": s.final_chi2,
        "initial_robust_chi2": s.initial_robust_chi2,
        "final_robust_chi2": s.final_robust_chi2,
        "iterations": s.iterations,
        "stop_reason": s.stop_reason.as_str(),
        "seconds": s.seconds,
        "algorithm": s.algorithm,
        "solver": s.solver,
        "solver_details": s.solver_details,
        "unknowns": s.unknowns,
        "threads": rayon::current_num_threads(),
        "phase_seconds": {
            "analyze": s.times.analyze,
            "linearize": s.times.linearize,
            "factor": s.times.factor,
            "solve": s.times.solve,
        },
        "per_iteration": s.per_iteration.iter().map(|it| serde_json::json!({
            "iteration": it.iteration,
            "chi2": it.chi2,
            "lambda": it.lambda,
            "seconds": it.seconds,
            "accepted": it.accepted,
            "trials": it.trials,
        })).collect::<Vec<_>>(),
    })
}
