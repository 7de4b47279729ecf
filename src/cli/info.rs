//! `graphopt info`.

use std::path::PathBuf;

use super::Failure;

#[derive(clap::Args)]
pub struct Args {
    /// Graph file (g2o, or BAL detected by content).
    input: PathBuf,
}

fn short(name: &str) -> &str {
    name.rsplit("::").next().unwrap_or(name)
}

/// A BAL problem: cameras, points, observations, chi2 (sum of squared reprojection errors).
fn run_bal(args: &Args) -> Result<(), Failure> {
    let p = graphopt_types::io::bal::BalProblem::read(&args.input)
        .map_err(|e| (super::EXIT_INPUT, e.to_string()))?;
    println!("{} (BAL)", args.input.display());
    println!("  cameras: {}", p.cameras.len());
    println!(
        "  points: {} (eliminated by the Schur complement when optimizing)",
        p.points.len()
    );
    println!("  observations: {}", p.num_observations());
    println!(
        "  connected components: {}",
        p.graph.connected_components().len()
    );
    println!("  gauge: free (7 directions: rotation, translation, scale), left to LM's damping");
    println!(
        "  initial chi2: {:.6} ({} observations behind their camera)",
        p.chi2(),
        p.num_behind()
    );
    Ok(())
}

pub fn run(args: Args) -> Result<(), Failure> {
    let head = std::fs::read(&args.input)
        .map(|b| b[..b.len().min(4096)].to_vec())
        .unwrap_or_default();
    if graphopt_types::io::bal::looks_like_bal(&head) {
        return run_bal(&args);
    }
    let g = super::progress::read_graph(&args.input)?;
    let graph = &g.graph;
    println!("{}", args.input.display());
    println!("  vertices: {}", graph.num_vertices());
    for (t, n) in graph.vertex_counts() {
        println!("    {:<24} {n}", short(t));
    }
    println!("  edges: {}", graph.num_edges());
    for (t, n) in graph.edge_counts() {
        println!("    {:<24} {n}", short(t));
    }
    for (tag, n) in &g.skipped {
        println!("  skipped (unknown tag): {tag} x{n}");
    }
    let comps = graph.connected_components();
    println!("  connected components: {}", comps.len());
    let fixed: Vec<i64> = (0..graph.num_vertices())
        .filter(|&v| graph.is_fixed(graph.any_vertex(v).expect("in range")))
        .map(|v| g.file_ids[v])
        .collect();
    println!(
        "  fixed vertices: {} {:?}",
        fixed.len(),
        &fixed[..fixed.len().min(10)]
    );
    let priors = graph.edge_vertex_lists().filter(|v| v.len() == 1).count();
    let gauge = if fixed.is_empty() && priors == 0 {
        "free: no fixed vertex and no prior (optimize fixes the smallest id)"
    } else {
        "fixed"
    };
    println!("  gauge: {gauge}");
    println!("  initial chi2: {:.6}", graph.chi2());
    Ok(())
}
