//! `graphopt replay`: a recorded graph through the incremental optimizer, one vertex at a time.

use std::path::PathBuf;

use graphopt_problem::{IncrementalOptions, ReadOptions, ReplayReport};

use super::{failure, Failure};

#[derive(clap::Args)]
pub struct Args {
    /// Graph file (g2o or TORO, detected by content; plain or gzip-compressed).
    input: PathBuf,
    /// Write the final estimate here (in the input's format).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Write the figures as JSON here (the field names of run_gtsam_isam2.py's output).
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Relinearize a vertex when an entry of its change since its linearization point reaches
    /// this (tangent units). Default: the library's (GTSAM's 0.1).
    #[arg(long, value_name = "X")]
    relinearize_threshold: Option<f64>,
    /// Check relinearization every this many updates. Default: the library's (GTSAM's 10).
    #[arg(long, value_name = "N")]
    relinearize_skip: Option<usize>,
    /// Back-substitution stops below vertices that changed by less than this. Default: the
    /// library's (GTSAM's 0.001).
    #[arg(long, value_name = "X")]
    wildfire_threshold: Option<f64>,
    /// Write one CSV line per update here (its wall time and what it redid: new edges,
    /// relinearized vertices, affected columns, in place or refactored, front entries,
    /// recomputed deltas), to see where the latency tail comes from.
    #[arg(long, value_name = "CSV")]
    trace: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
}

pub fn run(args: Args) -> Result<(), Failure> {
    let mut p = super::progress::read_problem(&args.input, &ReadOptions::default())?;
    let d = IncrementalOptions::default();
    let options = IncrementalOptions {
        relinearize_threshold: args
            .relinearize_threshold
            .unwrap_or(d.relinearize_threshold),
        relinearize_skip: args.relinearize_skip.unwrap_or(d.relinearize_skip),
        wildfire_threshold: args.wildfire_threshold.unwrap_or(d.wildfire_threshold),
        ..d
    };
    let quiet = args.quiet;
    let mut next = 0;
    let mut trace = String::new();
    if args.trace.is_some() {
        trace.push_str("update,seconds,new_edges,relinearized,linearized_edges,affected,in_place,full,split,refreshed,front_entries,recomputed,factor_entries,solve_seconds\n");
    }
    let report = p
        .replay(&options, |done, total, s| {
            if args.trace.is_some() {
                use std::fmt::Write;
                let _ = writeln!(
                    trace,
                    "{done},{:.6e},{},{},{},{},{},{},{},{},{},{},{},{:.6e}",
                    s.seconds,
                    s.new_edges,
                    s.relinearized,
                    s.linearized_edges,
                    s.affected,
                    s.in_place as u8,
                    s.full as u8,
                    s.split,
                    s.refreshed,
                    s.front_entries,
                    s.recomputed,
                    s.factor_entries,
                    s.solve_seconds
                );
            }
            // About twenty progress lines, and the last one.
            if !quiet && (done >= next || done == total) {
                eprintln!("replay: {done}/{total} updates");
                next = done + total.div_ceil(20);
            }
        })
        .map_err(failure)?;
    if let Some(id) = report.gauge_fixed {
        if !quiet {
            eprintln!("note: no vertex is fixed; fixed vertex {id} (the pose with the smallest id) to remove the gauge freedom");
        }
    }
    let ms = |p: f64| report.latency_percentile(p) * 1e3;
    if !quiet {
        println!(
            "{}: {} updates in {:.3} s; per update median {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms; final chi2 {:.6}",
            p.name(),
            report.updates,
            report.seconds_total,
            ms(50.0),
            ms(90.0),
            ms(99.0),
            ms(100.0),
            report.final_chi2
        );
    }
    if let Some(path) = &args.stats {
        super::write_json(path, &stats_json(&p, &report))?;
    }
    if let Some(path) = &args.trace {
        super::write_text(path, &trace)?;
    }
    if let Some(path) = &args.output {
        p.write(path).map_err(failure)?;
        if !quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// The figures, named as `../shared/bench/py/run_gtsam_isam2.py` names them (latencies in
/// seconds), plus the incremental optimizer's own counts.
fn stats_json(p: &graphopt_problem::Problem, r: &ReplayReport) -> serde_json::Value {
    serde_json::json!({
        "system": "graphopt-incremental",
        "dataset": p.name(),
        "vertices": p.graph().num_vertices(),
        "edges": p.graph().num_edges(),
        "updates": r.updates,
        "seconds_total": r.seconds_total,
        "latency_median": r.latency_percentile(50.0),
        "latency_p90": r.latency_percentile(90.0),
        "latency_p99": r.latency_percentile(99.0),
        "latency_max": r.latency_percentile(100.0),
        "final_chi2": r.final_chi2,
        "chi2_definition": "g2o (sum of e^T Omega e)",
        "gauge_fixed": r.gauge_fixed,
        "affected_columns": r.affected,
        "relinearized": r.relinearized,
        "full_refactors": r.full_refactors,
        "factor_entries": r.factor_entries,
        "front_entries": r.front_entries,
        "in_place_updates": r.in_place,
        "status": "ok",
    })
}
