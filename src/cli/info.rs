//! `graphopt info`.

use std::path::PathBuf;

use super::Failure;

#[derive(clap::Args)]
pub struct Args {
    /// Graph file (g2o).
    input: PathBuf,
}

fn short(name: &str) -> &str {
    name.rsplit("::").next().unwrap_or(name)
}

pub fn run(args: Args) -> Result<(), Failure> {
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
