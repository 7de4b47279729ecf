//! `graphopt optimize`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use graphopt_problem::{
    AlgorithmKind, Event, Format, Guess, LmSchedule, Problem, ReadOptions, Robust, RobustKernel,
    Settings, SolverKind, SolverPrecision, StartReport, Summary,
};

use super::{failure, Failure, EXIT_OPTIMIZE};

#[derive(clap::Args)]
pub struct Args {
    /// Input graph: g2o, TORO, or a BAL bundle-adjustment problem (detected by content, plain or
    /// gzip-compressed). Without it,
    /// a simulated 2D world is optimized.
    input: Option<PathBuf>,
    /// Input format: g2o, toro or bal; detected from the content when not given.
    #[arg(long)]
    format: Option<Format>,
    /// Write the optimized graph here (in the input's format: g2o, TORO or BAL).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Maximum number of iterations.
    #[arg(short = 'i', long = "iterations", default_value_t = 100)]
    max_iterations: usize,
    /// Step policy: gn, lm or dogleg.
    #[arg(long, default_value = "lm")]
    algorithm: AlgorithmKind,
    /// Linear solver: cholesky, dense, pcg or schur (Schur complement on the points, then sparse
    /// Cholesky). Default: schur for bundle adjustment (BAL, or g2o projection edges),
    /// cholesky otherwise.
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Precision of the sparse Cholesky's supernodal factorization (3D graphs, and the reduced
    /// system of the Schur complement): `mixed` factors
    /// in f32 and refines each step in f64 to a 1e-6 relative residual, falling back to f64 when
    /// that does not converge; `double` factors in f64.
    #[arg(long, default_value = "mixed")]
    precision: SolverPrecision,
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
    lm_schedule: Option<LmSchedule>,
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
    /// Take the step that only confirms convergence: by default, after a small undamped
    /// step, the next Gauss-Newton step's predicted decrease (a solve with the last factor)
    /// is held to the function tolerance, and stops ("converged") when below it.
    #[arg(long)]
    no_predicted_stop: bool,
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
    guess: Guess,
    /// Robust kernel on every edge: huber, pseudohuber, cauchy, gemanmcclure, welsch, fair,
    /// tukey, saturated or dcs (case-insensitive), e.g. `cauchy:2`. WIDTH is in units of the
    /// whitened error norm √(eᵀΩe) (standard deviations), default 1 as g2o.
    #[arg(long, value_name = "NAME[:WIDTH]", value_parser = graphopt_problem::parse_kernel)]
    robust_kernel: Option<std::sync::Arc<dyn RobustKernel>>,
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
    /// 0.999 chi-square quantile of its dimension; `--guess auto` starts 3D pose graphs from the
    /// robust global initialization (GNC on the rotations first) when its truncated cost is lower,
    /// and keeps the file's estimate otherwise and in 2D. The
    /// stats JSON then reports `rejected_edges` (weight < 0.5) and `rejected_edge_ids`; `-o`
    /// keeps every edge unless --drop-rejected.
    #[arg(long, value_name = "LOSS", num_args = 0..=1, default_missing_value = "tls",
          conflicts_with = "robust_kernel")]
    gnc: Option<graphopt_problem::GncLoss>,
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

/// The input file through the problem API, or the simulated world.
fn load(args: &Args) -> Result<Problem, Failure> {
    let Some(path) = &args.input else {
        let (problem, about) = Problem::simulated();
        if !args.quiet {
            eprintln!("no input file: optimizing {about}");
        }
        return Ok(problem);
    };
    let t = Instant::now();
    let options = ReadOptions {
        repair_information: args.repair_information,
        ..ReadOptions::for_guess(args.format, args.guess)
    };
    let p = super::progress::read_problem(path, &options)?;
    if !args.quiet {
        let secs = t.elapsed().as_secs_f64();
        match p.model() {
            graphopt_problem::Model::Bal(b) => eprintln!(
                "read {} (BAL): {} cameras, {} points, {} observations in {secs:.3} s",
                p.name(),
                b.cameras.len(),
                b.points.len(),
                b.num_observations(),
            ),
            graphopt_problem::Model::Graph(g) => {
                eprintln!(
                    "read {}: {} vertices, {} edges in {secs:.3} s",
                    p.name(),
                    g.graph.num_vertices(),
                    g.graph.num_edges(),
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
                if !g.created_vertices.is_empty() {
                    eprintln!(
                        "note: created {} vertices at the origin that edges refer to but no line defines",
                        g.created_vertices.len()
                    );
                }
            }
        }
    }
    Ok(p)
}

/// The problem API's settings from the command line.
fn settings(args: &Args) -> Settings {
    let d = Settings::default();
    Settings {
        algorithm: args.algorithm,
        solver: args.solver,
        precision: args.precision,
        lm_schedule: args.lm_schedule.unwrap_or(d.lm_schedule),
        max_iterations: args.max_iterations,
        relative_tolerance: args.function_tolerance.unwrap_or(d.relative_tolerance),
        gradient_tolerance: args.gradient_tolerance.unwrap_or(d.gradient_tolerance),
        step_tolerance: args.parameter_tolerance.unwrap_or(d.step_tolerance),
        predicted_stop: d.predicted_stop && !args.no_predicted_stop,
        guess: args.guess,
        robust: args.robust_kernel.as_ref().map(|k| Robust {
            kernel: k.clone(),
            non_sequential: args.robust_non_sequential,
        }),
        gnc: args.gnc.map(|loss| {
            let d = graphopt_problem::GncOptions::default();
            graphopt_problem::GncOptions {
                loss,
                inlier_probability: args.gnc_probability.unwrap_or(d.inlier_probability),
                ..d
            }
        }),
        ..Settings::default()
    }
}

/// Prints each step as the problem API reports it.
fn printer(quiet: bool, guess: Guess) -> impl FnMut(&Event) + Send + 'static {
    move |e| {
        if quiet {
            return;
        }
        match e {
            Event::GaugeFixed(id) => eprintln!("note: no vertex is fixed; fixing vertex {id} (the pose with the smallest id) to remove the gauge freedom"),
            Event::Start(r) => {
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
            Event::Robust { kernel, edges, total } => {
                eprintln!("robust kernel {kernel} on {edges} of {total} edges")
            }
            Event::Iteration(s) => println!(
                "iteration {:>4}  chi2 {:>20.6}  lambda {:>10.3e}  time {:>8.4} s{}",
                s.iteration,
                s.chi2,
                s.lambda,
                s.seconds,
                if s.accepted { "" } else { "  (rejected)" }
            ),
        }
    }
}

fn run_inner(args: &Args) -> Result<(), Failure> {
    let mut p = load(args)?;
    p.fix(&args.fix, "--fix").map_err(failure)?;
    // --plot: the initial estimate, kept before optimizing.
    let plot_before = match (&args.plot, p.model()) {
        (Some(_), graphopt_problem::Model::Graph(g)) => {
            Some(super::plot::MapView::new(g, super::plot::Projection::Xy))
        }
        _ => None,
    };
    let outcome = p
        .optimize(&settings(args), printer(args.quiet, args.guess))
        .map_err(failure)?;
    let summary = &outcome.summary;
    if !args.quiet {
        println!(
            "{}: {} after {} iterations: chi2 {:.6} -> {:.6} in {:.3} s ({} unknowns, {} + {})",
            p.name(),
            summary.stop_reason,
            summary.iterations,
            summary.initial_chi2,
            summary.final_chi2,
            summary.seconds,
            summary.unknowns,
            summary.algorithm,
            summary.solver
        );
        if p.graph().has_robust_kernels() {
            println!(
                "robust chi2 (the objective) {:.6} -> {:.6}",
                summary.initial_robust_chi2, summary.final_robust_chi2
            );
        }
    }
    let marginals = marginals_json(&mut p, &args.marginals)?;
    if let (Some(m), None, false) = (&marginals, &args.stats, args.quiet) {
        let text = serde_json::to_string_pretty(m).expect("json");
        println!("marginal covariances: {text}");
    }
    if let (Some(gnc), false) = (&outcome.gnc, args.quiet) {
        let known = gnc.known_inlier.iter().filter(|&&k| k).count();
        println!(
            "gnc {} {} after {} stages: rejected {} of {} edges ({} known inliers); weighted chi2 {:.6}",
            gnc.loss,
            gnc.stop.as_str(),
            gnc.stages,
            gnc.rejected().len(),
            gnc.weights.len(),
            known,
            summary.final_robust_chi2,
        );
    }
    let mut extra = serde_json::Map::new();
    if let Some(m) = marginals {
        extra.insert("marginals".into(), m);
    }
    if args.repair_information {
        let lines = p.repaired_information();
        extra.insert(
            "repaired_information".into(),
            serde_json::json!(lines.len()),
        );
        extra.insert(
            "repaired_information_lines".into(),
            serde_json::json!(lines),
        );
    }
    if let Some(gnc) = &outcome.gnc {
        let rejected = gnc.rejected();
        extra.insert("rejected_edges".into(), serde_json::json!(rejected.len()));
        extra.insert(
            "rejected_edge_ids".into(),
            serde_json::json!(p.edge_file_ids(&rejected)),
        );
        extra.insert(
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
        );
    }
    write_stats(args, &p, summary, outcome.start.as_ref(), extra)?;
    if let (Some(gnc), true, Some(_)) = (&outcome.gnc, args.drop_rejected, &args.output) {
        let dropped = p.drop_rejected(gnc);
        if !args.quiet {
            eprintln!("--drop-rejected: writing without the {dropped} rejected edges");
        }
    }
    if let Some(path) = &args.output {
        write_output(&p, path, args.quiet)?;
    }
    if let (Some(path), Some(before), graphopt_problem::Model::Graph(g)) =
        (&args.plot, &plot_before, p.model())
    {
        let after = super::plot::MapView::new(g, super::plot::Projection::Xy);
        super::plot::write_map(path, &after, Some(before), p.name())?;
        if !args.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// `--marginals`: `{"ID": [[row], ...]}`, the covariance blocks at the current estimate.
fn marginals_json(p: &mut Problem, ids: &[i64]) -> Result<Option<serde_json::Value>, Failure> {
    if ids.is_empty() {
        return Ok(None);
    }
    let blocks = p.marginals(ids).map_err(failure)?;
    let mut map = serde_json::Map::new();
    for (id, m) in ids.iter().zip(&blocks) {
        let rows: Vec<Vec<f64>> = m.row_iter().map(|r| r.iter().copied().collect()).collect();
        map.insert(id.to_string(), serde_json::json!(rows));
    }
    Ok(Some(serde_json::Value::Object(map)))
}

fn write_stats(
    args: &Args,
    p: &Problem,
    summary: &Summary,
    start: Option<&StartReport>,
    extra: serde_json::Map<String, serde_json::Value>,
) -> Result<(), Failure> {
    if let Some(path) = &args.stats {
        let mut json = stats_json(p, summary, start);
        for (k, v) in extra {
            json[k] = v;
        }
        super::write_json(path, &json)?;
    }
    Ok(())
}

fn write_output(p: &Problem, path: &Path, quiet: bool) -> Result<(), Failure> {
    let unwritten = p.write(path).map_err(failure)?;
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
fn stats_json(p: &Problem, s: &Summary, start: Option<&StartReport>) -> serde_json::Value {
    let (kind, file_chi2, start_chi2, start_seconds) = match start {
        Some(r) => (r.start.as_str(), r.file_chi2, r.start_chi2, r.seconds),
        None => ("file", s.initial_chi2, s.initial_chi2, 0.0),
    };
    serde_json::json!({
        "start": kind,
        "start_chi2": start_chi2,
        "file_chi2": file_chi2,
        "start_seconds": start_seconds,
        "vertices": p.graph().num_vertices(),
        "edges": p.graph().num_edges(),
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
